//! `skibot view DIR`: a run replayed in 3D in the browser, served on loopback. The page (three.js,
//! vendored in the binary: no network at view time) loads the run as glTF (written first if it
//! is missing), plays it with a time slider, play/pause and speed, shows the chase camera beside
//! a free view, and the run's summary and figures below.

use std::path::Path;

use anyhow::{Context, Result};

use crate::Invalid;

const PAGE: &str = include_str!("../web/view.html");
/// The scripts both pages load: three.js (vendored) and the pages' own probe for the browser
/// tests.
pub(crate) const VENDOR: [(&str, &[u8]); 5] = [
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
    ("/skibot/probe.js", include_bytes!("../web/probe.js")),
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

/// A listening socket on `127.0.0.1:port` (0: any free port), non-blocking for tokio, and its
/// address; a port that cannot be bound is refused naming `--port`.
pub(crate) fn loopback_listener(
    port: u16,
) -> Result<std::result::Result<(std::net::TcpListener, std::net::SocketAddr), Invalid>> {
    let listener = match std::net::TcpListener::bind(("127.0.0.1", port)) {
        Ok(l) => l,
        Err(e) => return Ok(Err(Invalid(format!("--port {port}: {e}")))),
    };
    let addr = listener.local_addr().context("the server's address")?;
    listener
        .set_nonblocking(true)
        .context("the server's socket")?;
    Ok(Ok((listener, addr)))
}

/// The answer to a request for `path`: the page, a vendored script, a file of the run or a
/// saved camera frame; `None` for anything else.
fn answer(dir: &Path, path: &str) -> Option<(Vec<u8>, &'static str)> {
    if path == "/" {
        Some((page(dir).into_bytes(), "text/html; charset=utf-8"))
    } else if let Some((_, b)) = VENDOR.iter().find(|(p, _)| *p == path) {
        Some((b.to_vec(), "text/javascript"))
    } else if let Some(n) = path.strip_prefix("/run/") {
        run_file(dir, n)
    } else {
        path.strip_prefix("/frames/")
            .filter(|n| n.ends_with(".png"))
            .and_then(|n| run_file(&dir.join("frames"), n))
    }
}

/// Serves the run in `dir` on `127.0.0.1:port` (0: any free port) until interrupted; prints
/// the address first. The server is hyper's, through axum (tiny_http left one of a browser's
/// parallel requests unanswered now and then).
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
    let (listener, addr) = match loopback_listener(port)? {
        Ok(v) => v,
        Err(e) => return Ok(Err(e)),
    };
    println!("http://{addr}/");
    let stop = crate::interrupt_flag();
    let dir = dir.to_path_buf();
    let app = axum::Router::new().fallback(move |uri: axum::http::Uri| {
        let dir = dir.clone();
        async move {
            use axum::http::{header, StatusCode};
            use axum::response::IntoResponse;
            match answer(&dir, uri.path()) {
                Some((body, kind)) => ([(header::CONTENT_TYPE, kind)], body).into_response(),
                None => (StatusCode::NOT_FOUND, "not found").into_response(),
            }
        }
    });
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_io()
        .enable_time()
        .build()
        .context("the server's runtime")?;
    rt.block_on(async move {
        let listener = tokio::net::TcpListener::from_std(listener)?;
        axum::serve(listener, app)
            .with_graceful_shutdown(async move {
                while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                    tokio::time::sleep(std::time::Duration::from_millis(200)).await;
                }
            })
            .await
    })
    .context("serving")?;
    Ok(Ok(()))
}
