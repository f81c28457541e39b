//! Runs a cross-check script of `tools/crosscheck` on a directory of cases (shared by the
//! cross-check of random states here and the replay of a run in skibot-sim).

use std::path::{Path, PathBuf};
use std::process::Command;

/// Whether the engine checks are to be skipped (`SKIBOT_SKIP_CROSSCHECK`; CI never sets it).
pub fn skipped(what: &str) -> bool {
    let skip = std::env::var_os("SKIBOT_SKIP_CROSSCHECK").is_some();
    if skip {
        eprintln!("SKIBOT_SKIP_CROSSCHECK set: {what} skipped");
    }
    skip
}

/// Runs `tools/crosscheck/<script> DIR ARGS...` (from `manifest_dir`, a crate of this
/// workspace), prints its report and panics, with it, when the check fails; removes `dir` when
/// it passes.
pub fn run(what: &str, manifest_dir: &str, script: &str, dir: &Path, args: &[&str]) {
    let script = PathBuf::from(manifest_dir)
        .join("../../tools/crosscheck")
        .join(script);
    let python = std::env::var("PYTHON").unwrap_or_else(|_| "python3".into());
    let out = Command::new(&python)
        .arg(&script)
        .arg(dir)
        .args(args)
        .output()
        .unwrap_or_else(|e| {
            panic!("cannot run {python}: {e} (set SKIBOT_SKIP_CROSSCHECK=1 to skip)")
        });
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    println!("{text}");
    assert!(out.status.success(), "{what} failed:\n{text}");
    let _ = std::fs::remove_dir_all(dir);
}
