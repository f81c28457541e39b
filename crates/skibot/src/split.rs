//! The two levels in two processes (`skibot lower`, `skibot upper`, `skibot run --split`):
//! the lower level's side is a run whose upper level answers over the UDP link
//! (`skibot_sim::split`).

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::{Child, Command};

use anyhow::{Context, Result};
use skibot_link::Key;
use skibot_sim::split::{RemoteUpper, SplitParams};
use skibot_sim::{Scenario, Simulation};

use crate::Invalid;

/// Where a run's upper level is.
#[derive(Debug, Clone)]
pub(crate) enum UpperSide {
    /// In this process (`skibot run`).
    Local,
    /// Another process that connects to this address (`skibot lower --listen`).
    Listen(SocketAddr),
    /// A child process started on loopback (`skibot run --split`), with the arguments that
    /// give it the same scenario.
    Split(Vec<String>),
}

/// The link's key: `--key-file` if given, else the scenario's `link.key_file` (relative to the
/// scenario file's folder); none when both are empty.
pub(crate) fn key(
    s: &Scenario,
    dir: &Path,
    flag: Option<&Path>,
) -> std::result::Result<Option<Key>, Invalid> {
    let path = match flag {
        Some(p) => p.to_path_buf(),
        None if s.link.key_file.is_empty() => return Ok(None),
        None => dir.join(&s.link.key_file),
    };
    Key::from_file(&path)
        .map(Some)
        .map_err(|e| Invalid(e.to_string()))
}

/// The absolute path of the key in use, for a child process.
fn key_path(s: &Scenario, dir: &Path, flag: Option<&Path>) -> Option<PathBuf> {
    let p = match flag {
        Some(p) => p.to_path_buf(),
        None if s.link.key_file.is_empty() => return None,
        None => dir.join(&s.link.key_file),
    };
    Some(std::path::absolute(&p).unwrap_or(p))
}

/// Puts the run's upper level where `side` says; returns the child process to wait for.
pub(crate) fn attach(
    sim: &mut Simulation,
    s: &Scenario,
    dir: &Path,
    key_flag: Option<&Path>,
    side: &UpperSide,
    asynchronous: bool,
) -> Result<std::result::Result<Option<Child>, Invalid>> {
    let addr = match side {
        UpperSide::Local => return Ok(Ok(None)),
        UpperSide::Listen(a) => *a,
        UpperSide::Split(_) => SocketAddr::from(([127, 0, 0, 1], 0)),
    };
    let key = match key(s, dir, key_flag) {
        Ok(k) => k,
        Err(e) => return Ok(Err(e)),
    };
    let ep = match RemoteUpper::bind(addr, key) {
        Ok(ep) => ep,
        Err(e) => return Ok(Err(Invalid(e.to_string()))),
    };
    let bound = ep.local_addr()?;
    let child = match side {
        UpperSide::Split(args) => {
            let exe = std::env::current_exe().context("finding skibot's own executable")?;
            let mut c = Command::new(exe);
            c.arg("upper").arg("--connect").arg(bound.to_string());
            c.args(args);
            if let Some(k) = key_path(s, dir, key_flag) {
                c.arg("--key-file").arg(k);
            }
            Some(c.spawn().context("starting the upper level")?)
        }
        _ => {
            eprintln!(
                "lower level listening on {bound}: start the upper level with `skibot upper --connect {bound}` and the same scenario"
            );
            None
        }
    };
    let params = SplitParams {
        asynchronous,
        ..Default::default()
    };
    let remote = RemoteUpper::accept(ep, s, params).context("linking the two levels")?;
    sim.set_upper(Box::new(remote));
    Ok(Ok(child))
}

/// Waits for the upper level's process to end.
pub(crate) fn wait(child: Option<Child>) -> Result<()> {
    if let Some(mut c) = child {
        let status = c.wait().context("waiting for the upper level")?;
        anyhow::ensure!(
            status.success(),
            "the upper level's process ended with {status}"
        );
    }
    Ok(())
}

/// `skibot upper --connect ADDR`: the scenario's upper level, answering the lower level.
pub(crate) fn upper(
    connect: &str,
    s: &Scenario,
    dir: &Path,
    key_flag: Option<&Path>,
) -> Result<std::result::Result<(), Invalid>> {
    let addr = match skibot_link::parse_addr(connect) {
        Ok(a) => a,
        Err(e) => return Ok(Err(Invalid(format!("--connect: {e}")))),
    };
    let key = match key(s, dir, key_flag) {
        Ok(k) => k,
        Err(e) => return Ok(Err(e)),
    };
    let report = skibot_sim::split::serve(addr, key, s, SplitParams::default())
        .with_context(|| format!("upper level linked to {addr}"))?;
    eprintln!(
        "upper level: {} steps answered ({} repeated inputs answered again); link: {}",
        report.steps,
        report.repeated,
        serde_json::to_string(&report.link)?
    );
    Ok(Ok(()))
}
