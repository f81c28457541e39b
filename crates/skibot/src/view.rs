//! `skibot view DIR`: a run replayed in 3D in the browser, served on loopback. The page (three.js,
//! vendored in the binary: no network at view time) loads the run as glTF (written first if it
//! is missing), plays it with a time slider, play/pause and speed, shows the chase camera beside
//! a free view, and the run's summary and figures below.

use std::path::Path;

use anyhow::{Context, Result};

use crate::Invalid;

const PAGE: &str = include_str!("../web/view.html");
pub(crate) const VENDOR: [(&str, &[u8]); 4] = [
    (
        "/vendor/three.module.min.js",
        include_bytes!("../web/vendor/three.module.min.js"),
    ),
    (
        "/vendor/addons/loaders/GLTFLoader.js",
        include_bytes!("../web/vendor/addons/loaders/GLTFLoader.js"),
    ),
    (
        "/vendor/addons/utils/BufferGeometryUtils.js",
        include_bytes!("../web/vendor/addons/utils/BufferGeometryUtils.js"),
    ),
    (
        "/vendor/addons/controls/OrbitControls.js",
        include_bytes!("../web/vendor/addons/controls/OrbitControls.js"),
    ),
];

/// The page for the run in `dir`.
fn page(dir: &Path) -> String {
    let title = dir.display().to_string();
    let esc = |s: &str| {
        s.replace('&', "&amp;")
            .replace('<', "&lt;")
            .replace('>', "&gt;")
    };
    let summary = std::fs::read_to_string(dir.join("summary.json")).unwrap_or_default();
    let figures: String = skibot_report::FIGURES
        .iter()
        .filter(|f| dir.join(format!("{f}.png")).exists())
        .map(|f| format!("<img src=\"/run/{f}.png\" alt=\"{f}\">\n"))
        .collect();
    PAGE.replace("__TITLE__", &esc(&title))
        .replace("__FRAMES__", &camera_frames(dir))
        .replace("__SUMMARY__", &skibot_report::summary_table(&summary))
        .replace("__FIGURES__", &figures)
}

/// The robot camera's saved frames as a JSON array of `[t, name]`, in time order (frame `N` is
/// upper step `N`).
fn camera_frames(dir: &Path) -> String {
    let Ok(s) = skibot_sim::Scenario::read(&dir.join("scenario.toml")) else {
        return "[]".into();
    };
    let frames: Vec<(f64, String)> = crate::saved_frames(&dir.join("frames"), &s)
        .into_iter()
        .filter(|f| f.camera == "camera")
        .map(|f| (f.t, f.name))
        .collect();
    serde_json::to_string(&frames).unwrap_or_else(|_| "[]".into())
}

/// A file of the run: only plain names directly in `dir` (no path separators, no dot files).
fn run_file(dir: &Path, name: &str) -> Option<(Vec<u8>, &'static str)> {
    if name.is_empty() || name.starts_with('.') || name.contains(['/', '\\']) {
        return None;
    }
    let kind = match name.rsplit('.').next()? {
        "glb" => "model/gltf-binary",
        "png" => "image/png",
        "svg" => "image/svg+xml",
        "json" => "application/json",
        "csv" => "text/csv",
        _ => return None,
    };
    std::fs::read(dir.join(name)).ok().map(|b| (b, kind))
}

/// An HTTP server on `127.0.0.1:port` (0: any free port) and its address; a port that cannot
/// be bound is refused naming `--port`.
pub(crate) fn loopback_server(
    port: u16,
) -> Result<std::result::Result<(tiny_http::Server, std::net::SocketAddr), Invalid>> {
    let server = match tiny_http::Server::http(("127.0.0.1", port)) {
        Ok(s) => s,
        Err(e) => return Ok(Err(Invalid(format!("--port {port}: {e}")))),
    };
    let addr = server
        .server_addr()
        .to_ip()
        .context("the server's address")?;
    Ok(Ok((server, addr)))
}

/// Serves the run in `dir` on `127.0.0.1:port` (0: any free port) until interrupted; prints
/// the address first.
pub(crate) fn serve(
    dir: &Path,
    port: u16,
    export: impl FnOnce(&Path) -> Result<std::result::Result<(), Invalid>>,
) -> Result<std::result::Result<(), Invalid>> {
    if !dir.join("scenario.toml").exists() {
        return Ok(Err(Invalid(format!(
            "{} holds no run (no scenario.toml)",
            dir.display()
        ))));
    }
    if !dir.join("run.glb").exists() {
        if let Err(e) = export(dir)? {
            return Ok(Err(e));
        }
    }
    let (server, addr) = match loopback_server(port)? {
        Ok(v) => v,
        Err(e) => return Ok(Err(e)),
    };
    println!("http://{addr}/");
    let header = |k: &str, v: &str| {
        tiny_http::Header::from_bytes(k.as_bytes(), v.as_bytes())
            .map_err(|_| anyhow::anyhow!("header {k}"))
    };
    let stop = crate::interrupt_flag();
    while !stop.load(std::sync::atomic::Ordering::Relaxed) {
        let Some(req) = server
            .recv_timeout(std::time::Duration::from_millis(200))
            .context("serving")?
        else {
            continue;
        };
        let url = req.url().split('?').next().unwrap_or("").to_string();
        let (body, kind): (Vec<u8>, &str) = if url == "/" {
            (page(dir).into_bytes(), "text/html; charset=utf-8")
        } else if let Some((_, b)) = VENDOR.iter().find(|(p, _)| *p == url) {
            (b.to_vec(), "text/javascript")
        } else if let Some(f) = url.strip_prefix("/run/").and_then(|n| run_file(dir, n)) {
            f
        } else if let Some(f) = url
            .strip_prefix("/frames/")
            .filter(|n| n.ends_with(".png"))
            .and_then(|n| run_file(&dir.join("frames"), n))
        {
            f
        } else {
            let _ =
                req.respond(tiny_http::Response::from_string("not found").with_status_code(404));
            continue;
        };
        let resp = tiny_http::Response::from_data(body).with_header(header("Content-Type", kind)?);
        // a browser that went away is not an error of the server
        let _ = req.respond(resp);
    }
    Ok(Ok(()))
}
