//! A run's output folder: claimed by one run at a time, and cleared of an earlier run's
//! outputs before a new run writes, so that a folder never mixes two runs.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};

use crate::Invalid;

/// The lock file a run holds in its folder while it writes.
const LOCK: &str = ".skibot-run.lock";

/// What a run writes at the top of its folder (besides the figures).
const OUTPUTS: [&str; 9] = [
    "log.csv",
    "run.glb",
    "estimates.json",
    "run.mcap",
    "summary.json",
    "optimal.json",
    "index.html",
    "scenario.toml",
    "optimal.png",
];

/// The folders a run writes.
const FOLDERS: [&str; 2] = ["frames", "locked"];

/// The claim on a run folder; released (the lock removed) when dropped or by
/// [`RunDir::release`].
#[derive(Debug)]
pub(crate) struct RunDir {
    lock: PathBuf,
}

impl RunDir {
    /// Claims `out` for one run or sweep: refuses it while another live one holds it, takes
    /// over a lock left by one that no longer exists, and (`clear_run`) removes an earlier
    /// run's outputs.
    pub(crate) fn claim(out: &Path, clear_run: bool) -> Result<std::result::Result<Self, Invalid>> {
        if out.exists() && !out.is_dir() {
            return Ok(Err(Invalid(format!(
                "--out {}: exists and is not a folder (a run writes a folder of files)",
                out.display()
            ))));
        }
        std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
        let lock = out.join(LOCK);
        for attempt in 0..2 {
            match std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(&lock)
            {
                Ok(mut f) => {
                    writeln!(f, "{}", std::process::id())
                        .with_context(|| format!("writing {}", lock.display()))?;
                    if clear_run {
                        clear(out)?;
                    }
                    return Ok(Ok(Self { lock }));
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists && attempt == 0 => {
                    let holder = std::fs::read_to_string(&lock)
                        .ok()
                        .and_then(|t| t.trim().parse::<u32>().ok());
                    match holder {
                        Some(pid) if alive(pid) => {
                            return Ok(Err(Invalid(format!(
                                "{} is being written by another skibot run (process {pid}); wait for it or choose another --out",
                                out.display()
                            ))))
                        }
                        // a lock left by a run that was killed: take it over
                        _ => {
                            let _ = std::fs::remove_file(&lock);
                        }
                    }
                }
                Err(e) => {
                    return Err(e).with_context(|| format!("creating {}", lock.display()));
                }
            }
        }
        Ok(Err(Invalid(format!(
            "{} is being claimed by another skibot run; try again",
            out.display()
        ))))
    }

    /// Releases the claim now (before `std::process::exit`, which does not run `Drop`).
    pub(crate) fn release(&self) {
        let _ = std::fs::remove_file(&self.lock);
    }
}

impl Drop for RunDir {
    fn drop(&mut self) {
        self.release();
    }
}

/// Removes what an earlier run wrote into `out`, and nothing else.
fn clear(out: &Path) -> Result<()> {
    let figures = skibot_report::FIGURES
        .iter()
        .flat_map(|f| [format!("{f}.png"), format!("{f}.svg")]);
    for name in OUTPUTS
        .iter()
        .map(|s| s.to_string())
        .chain(figures)
        .chain(["optimal.svg".to_string()])
    {
        let p = out.join(&name);
        if p.is_file() {
            std::fs::remove_file(&p).with_context(|| format!("removing {}", p.display()))?;
        }
    }
    for name in FOLDERS {
        let p = out.join(name);
        if p.is_dir() {
            std::fs::remove_dir_all(&p).with_context(|| format!("removing {}", p.display()))?;
        }
    }
    Ok(())
}

/// Whether process `pid` exists.
fn alive(pid: u32) -> bool {
    #[cfg(unix)]
    {
        // 0 and values beyond pid_t would name process groups, not a process
        let Ok(pid) = libc::pid_t::try_from(pid) else {
            return false;
        };
        if pid <= 0 {
            return false;
        }
        // SAFETY: signal 0 only checks that the process exists and may be signalled
        let r = unsafe { libc::kill(pid, 0) };
        r == 0 || std::io::Error::last_os_error().raw_os_error() == Some(libc::EPERM)
    }
    #[cfg(not(unix))]
    {
        let _ = pid;
        true
    }
}

/// Writes `bytes` to `path` as a whole: into a temporary name beside it, then renamed over
/// it, so that a reader (or a run stopped half way) never sees half a file.
pub(crate) fn write_atomic(path: impl AsRef<Path>, bytes: impl AsRef<[u8]>) -> std::io::Result<()> {
    let path = path.as_ref();
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.{}.tmp", std::process::id()));
    std::fs::write(&tmp, bytes)?;
    std::fs::rename(&tmp, path).inspect_err(|_| {
        let _ = std::fs::remove_file(&tmp);
    })
}
