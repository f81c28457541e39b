//! `skibot sweep`: one scenario over many seeds, in parallel on all cores.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// The largest sweep file read (`sweep.toml`, `runs.jsonl`): a million runs of about 1 kB.
const SWEEP_FILE_MAX: u64 = 2 << 30;

use anyhow::{Context, Result};
use rayon::prelude::*;
use serde::Serialize;
use skibot_sim::{Outcome, Scenario, Simulation, Summary};

use crate::{report, Invalid};

/// One run of the sweep.
#[derive(Serialize, serde::Deserialize)]
struct Row {
    seed: u64,
    summary: Option<Summary>,
    error: Option<String>,
}

#[derive(Serialize)]
struct SweepSummary {
    scenario: String,
    runs: u64,
    /// Stopped by SIGINT or SIGTERM: `runs` counts the runs made (the last ones `interrupted`).
    interrupted: bool,
    first_seed: u64,
    finished: u64,
    fell: u64,
    all_gates: u64,
    success_rate: f64,
    feasible_runs: u64,
    feasible_success_rate: Option<f64>,
    gates_passed_mean: f64,
    time_s_mean: f64,
    max_speed_mps_mean: f64,
    model_max_zmp_deviation_ratio_max: f64,
    max_zmp_deviation_ratio_mean: f64,
    time_beyond_half_fraction_mean: f64,
    min_clearance_m: Option<f64>,
    max_zmp_deviation_ratio_max: f64,
    time_vs_optimal_mean: Option<f64>,
    time_vs_optimal_max: Option<f64>,
    /// Mean share of each run with the target lost (navigation only).
    target_lost_fraction_mean: Option<f64>,
    /// Runs in which the lower level's watchdog held the robot, and of those the ones that did
    /// not fall (failed safe).
    watchdog_runs: u64,
    watchdog_runs_standing: u64,
    /// Sensor readings refused, over all runs.
    sensor_rejections: u64,
    invalid: u64,
}

fn one(base: &Scenario, dir: &Path, name: &str, seed: u64, stop: &Arc<AtomicBool>) -> Row {
    let mut s = base.clone();
    s.seed = seed;
    let (s, terrain) = match s.prepare(dir, name) {
        Ok(p) => (p.scenario, p.terrain),
        Err(e) => {
            return Row {
                seed,
                summary: None,
                error: Some(report(&e).0),
            }
        }
    };
    let mut sim = Simulation::new(&s, terrain);
    sim.set_interrupt(stop.clone());
    match sim.run::<std::fs::File>(None, |_| {}) {
        Ok(summary) => Row {
            seed,
            summary: Some(summary),
            error: None,
        },
        Err(e) => Row {
            seed,
            summary: None,
            error: Some(e.to_string()),
        },
    }
}

/// Runs `count` seeds from `first` and writes `runs.csv` and `sweep.json` into `out`.
pub(crate) fn sweep(
    loaded: std::result::Result<(Scenario, PathBuf, String), Invalid>,
    first: u64,
    count: u64,
    out: &Path,
    quiet: bool,
    resume: bool,
    shard: (u64, u64),
) -> Result<std::result::Result<(), Invalid>> {
    let (base, dir, name) = match loaded {
        Ok(v) => v,
        Err(e) => return Ok(Err(e)),
    };
    if first.checked_add(count).is_none() {
        return Ok(Err(Invalid(format!(
            "--first {first} with --seeds {count} runs past the largest seed, {}",
            u64::MAX
        ))));
    }
    // the first seed must be valid: report a bad scenario before spending any time
    let mut probe = base.clone();
    probe.seed = first;
    if let Err(e) = probe.prepare(&dir, &name) {
        return Ok(Err(report(&e)));
    }
    let claim = match crate::rundir::RunDir::claim(out, false)? {
        Ok(c) => c,
        Err(e) => return Ok(Err(e)),
    };
    // every finished run goes to the journal as it ends, so that a stopped sweep keeps them and
    // `--resume` makes only the others
    let journal_path = out.join("runs.jsonl");
    let scenario_path = out.join("sweep.toml");
    let text = base.to_toml();
    let mut done: std::collections::BTreeMap<u64, Row> = Default::default();
    if resume {
        match skibot_check::read_text_bounded(&scenario_path, SWEEP_FILE_MAX) {
            Ok(t) if t == text => {}
            Ok(_) => {
                return Ok(Err(Invalid(format!(
                    "--resume: {} is not this scenario; resume with the scenario and --set values the sweep was started with",
                    scenario_path.display()
                ))))
            }
            Err(_) => {
                return Ok(Err(Invalid(format!(
                    "--resume: {} has no sweep to resume (no sweep.toml)",
                    out.display()
                ))))
            }
        }
        if let Ok(j) = skibot_check::read_text_bounded(&journal_path, SWEEP_FILE_MAX) {
            for line in j.lines() {
                // a line cut by a kill, or a run that was interrupted, is made again
                if let Ok(r) = serde_json::from_str::<Row>(line) {
                    let complete = r
                        .summary
                        .as_ref()
                        .is_none_or(|s| s.outcome != Outcome::Interrupted);
                    let mine = (first..first + count).contains(&r.seed)
                        && (r.seed - first) % shard.1 == shard.0;
                    if complete && mine {
                        done.insert(r.seed, r);
                    }
                }
            }
        }
        // the journal again with the kept runs only, whole lines
        let mut kept_lines = String::new();
        for r in done.values() {
            kept_lines.push_str(&serde_json::to_string(r)?);
            kept_lines.push('\n');
        }
        crate::rundir::write_atomic(&journal_path, kept_lines)
            .with_context(|| format!("writing {}", journal_path.display()))?;
    } else {
        crate::rundir::write_atomic(&scenario_path, &text)
            .with_context(|| format!("writing {}", scenario_path.display()))?;
        std::fs::write(&journal_path, "")
            .with_context(|| format!("writing {}", journal_path.display()))?;
    }
    let journal = std::sync::Mutex::new(
        std::fs::OpenOptions::new()
            .append(true)
            .open(&journal_path)
            .with_context(|| format!("opening {}", journal_path.display()))?,
    );
    let kept = done.len();
    let bar = if quiet {
        indicatif::ProgressBar::hidden()
    } else {
        let b = indicatif::ProgressBar::new(count);
        b.set_style(
            indicatif::ProgressStyle::with_template("{spinner} [{bar:40}] {pos}/{len} runs  {eta}")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
                .progress_chars("=> "),
        );
        b
    };
    let started = std::time::Instant::now();
    let stop = crate::interrupt_flag();
    // runs not started when the sweep is interrupted are left out; those under way stop with
    // outcome `interrupted`
    bar.inc(kept as u64);
    let (k, n_shards) = shard;
    let todo: Vec<u64> = (first..first + count)
        .filter(|s| (s - first) % n_shards == k && !done.contains_key(s))
        .collect();
    let made: Vec<Row> = todo
        .into_par_iter()
        .filter_map(|seed| {
            if stop.load(Ordering::Relaxed) {
                return None;
            }
            let r = one(&base, &dir, &name, seed, &stop);
            let interrupted = r
                .summary
                .as_ref()
                .is_some_and(|s| s.outcome == Outcome::Interrupted);
            if !interrupted {
                if let Ok(line) = serde_json::to_string(&r) {
                    let mut j = journal.lock().unwrap_or_else(|e| e.into_inner());
                    // one write per line, flushed: a kill leaves whole lines but the last
                    let _ = j.write_all(format!("{line}\n").as_bytes());
                    let _ = j.flush();
                }
            }
            bar.inc(1);
            Some(r)
        })
        .collect();
    let mut rows: Vec<Row> = done.into_values().chain(made).collect();
    rows.sort_by_key(|r| r.seed);
    let interrupted = stop.load(Ordering::Relaxed);
    bar.finish_and_clear();
    let wall = started.elapsed().as_secs_f64();
    write_results(out, &base.name, first, &rows, interrupted)?;
    eprintln!(
        "{} runs in {wall:.1} s on {} threads (written to {})",
        rows.len(),
        rayon::current_num_threads(),
        out.display()
    );
    if interrupted {
        eprintln!("interrupted: {} of {count} runs made", rows.len());
        claim.release();
        std::process::exit(crate::INTERRUPTED.into());
    }
    Ok(Ok(()))
}

/// Writes `runs.csv` and `sweep.json` for `rows` (sorted by seed) into `out`, and prints the
/// summary.
fn write_results(
    out: &Path,
    scenario: &str,
    first: u64,
    rows: &[Row],
    interrupted: bool,
) -> Result<()> {
    // written under a temporary name and renamed when whole
    let path = out.join("runs.csv");
    let tmp = out.join(format!(".runs.csv.{}.tmp", std::process::id()));
    let mut w = std::io::BufWriter::new(
        std::fs::File::create(&tmp).with_context(|| format!("creating {}", tmp.display()))?,
    );
    writeln!(w, "seed,outcome,gates_passed,gates_total,course_feasible,time_s,distance_m,max_speed_mps,max_zmp_deviation_ratio,model_max_zmp_deviation_ratio,time_beyond_half_fraction,min_clearance_m,max_ski_force_n,optimal_time_s,time_vs_optimal,error")?;
    let mut n = SweepSummary {
        scenario: scenario.to_string(),
        runs: rows.len() as u64,
        interrupted,
        first_seed: first,
        finished: 0,
        fell: 0,
        all_gates: 0,
        success_rate: 0.0,
        feasible_runs: 0,
        feasible_success_rate: None,
        gates_passed_mean: 0.0,
        time_s_mean: 0.0,
        max_speed_mps_mean: 0.0,
        model_max_zmp_deviation_ratio_max: 0.0,
        max_zmp_deviation_ratio_mean: 0.0,
        time_beyond_half_fraction_mean: 0.0,
        min_clearance_m: None,
        max_zmp_deviation_ratio_max: 0.0,
        time_vs_optimal_mean: None,
        time_vs_optimal_max: None,
        target_lost_fraction_mean: None,
        watchdog_runs: 0,
        watchdog_runs_standing: 0,
        sensor_rejections: 0,
        invalid: 0,
    };
    let (mut feasible_ok, mut valid) = (0u64, 0u64);
    let mut vs_optimal = (0.0, 0u64);
    let mut lost = (0.0, 0u64);
    for r in rows {
        match &r.summary {
            Some(s) => {
                valid += 1;
                let clearance = s
                    .gates
                    .iter()
                    .map(|g| g.clearance_m)
                    .fold(f64::INFINITY, f64::min);
                let ok = s.outcome == Outcome::Finished;
                n.finished += u64::from(ok);
                n.fell += u64::from(s.outcome == Outcome::Fell);
                n.all_gates +=
                    u64::from(s.gates_passed == s.gates_total && s.gates.len() == s.gates_total);
                if s.course_feasible == Some(true) {
                    n.feasible_runs += 1;
                    feasible_ok += u64::from(ok);
                }
                n.gates_passed_mean += s.gates_passed as f64;
                n.time_s_mean += s.time_s;
                n.max_speed_mps_mean += s.max_speed_mps;
                n.model_max_zmp_deviation_ratio_max = n
                    .model_max_zmp_deviation_ratio_max
                    .max(s.model_max_zmp_deviation_ratio);
                n.max_zmp_deviation_ratio_mean += s.max_zmp_deviation_ratio;
                n.max_zmp_deviation_ratio_max =
                    n.max_zmp_deviation_ratio_max.max(s.max_zmp_deviation_ratio);
                if let Some(r) = s.time_vs_optimal {
                    vs_optimal.0 += r;
                    vs_optimal.1 += 1;
                    n.time_vs_optimal_max = Some(n.time_vs_optimal_max.map_or(r, |m| m.max(r)));
                }
                n.time_beyond_half_fraction_mean += s.time_beyond_half_fraction;
                if s.watchdog_held_s > 0.0 {
                    n.watchdog_runs += 1;
                    n.watchdog_runs_standing += u64::from(s.outcome != Outcome::Fell);
                }
                n.sensor_rejections += s.sensor_rejections;
                if let Some(l) = s.target_lost_fraction {
                    lost.0 += l;
                    lost.1 += 1;
                }
                if clearance.is_finite() {
                    n.min_clearance_m = Some(
                        n.min_clearance_m
                            .map_or(clearance, |m: f64| m.min(clearance)),
                    );
                }
                let outcome = serde_json::to_value(s.outcome)?;
                writeln!(
                    w,
                    "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},",
                    r.seed,
                    outcome.as_str().unwrap_or("?"),
                    s.gates_passed,
                    s.gates_total,
                    s.course_feasible.map_or("".into(), |f| f.to_string()),
                    s.time_s,
                    s.distance_m,
                    s.max_speed_mps,
                    s.max_zmp_deviation_ratio,
                    s.model_max_zmp_deviation_ratio,
                    s.time_beyond_half_fraction,
                    if clearance.is_finite() {
                        clearance.to_string()
                    } else {
                        String::new()
                    },
                    s.max_ski_force_n,
                    s.optimal_time_s.map_or(String::new(), |v| v.to_string()),
                    s.time_vs_optimal.map_or(String::new(), |v| v.to_string())
                )?;
            }
            None => {
                n.invalid += 1;
                let e = r
                    .error
                    .clone()
                    .unwrap_or_default()
                    .replace([',', '\n'], ";");
                writeln!(w, "{},invalid,,,,,,,,,,,,,,{e}", r.seed)?;
            }
        }
    }
    w.flush()?;
    drop(w);
    std::fs::rename(&tmp, &path).with_context(|| format!("writing {}", path.display()))?;
    let v = valid.max(1) as f64;
    n.success_rate = n.finished as f64 / (rows.len() as u64).max(1) as f64;
    n.feasible_success_rate =
        (n.feasible_runs > 0).then(|| feasible_ok as f64 / n.feasible_runs as f64);
    n.gates_passed_mean /= v;
    n.time_s_mean /= v;
    n.max_speed_mps_mean /= v;
    n.max_zmp_deviation_ratio_mean /= v;
    n.time_beyond_half_fraction_mean /= v;
    n.time_vs_optimal_mean = (vs_optimal.1 > 0).then(|| vs_optimal.0 / vs_optimal.1 as f64);
    n.target_lost_fraction_mean = (lost.1 > 0).then(|| lost.0 / lost.1 as f64);
    let json = serde_json::to_string_pretty(&n)?;
    crate::rundir::write_atomic(out.join("sweep.json"), format!("{json}\n"))?;
    println!("{json}");
    Ok(())
}

/// `--shard K/N` as `(K, N)`; none is `(0, 1)`.
pub(crate) fn parse_shard(text: Option<&str>) -> std::result::Result<(u64, u64), Invalid> {
    let Some(t) = text else {
        return Ok((0, 1));
    };
    let bad = || {
        Invalid(format!(
            "--shard {t}: expected K/N with 0 <= K < N <= 10000 (for example 0/4)"
        ))
    };
    let (k, n) = t.split_once('/').ok_or_else(bad)?;
    let (k, n): (u64, u64) = (
        k.trim().parse().map_err(|_| bad())?,
        n.trim().parse().map_err(|_| bad())?,
    );
    if n == 0 || n > 10_000 || k >= n {
        return Err(bad());
    }
    Ok((k, n))
}

/// `sweep merge DIR... --out OUT`: the sweeps' journals joined, as one sweep of all their
/// seeds.
pub(crate) fn merge(dirs: &[PathBuf], out: &Path) -> Result<std::result::Result<(), Invalid>> {
    let mut scenario: Option<(String, PathBuf)> = None;
    let mut rows: std::collections::BTreeMap<u64, (Row, String)> = Default::default();
    for d in dirs {
        let toml_path = d.join("sweep.toml");
        let text = match skibot_check::read_text_bounded(&toml_path, SWEEP_FILE_MAX) {
            Ok(t) => t,
            Err(e) => {
                return Ok(Err(Invalid(format!(
                    "{}: {e} (not a sweep directory)",
                    toml_path.display()
                ))))
            }
        };
        match &scenario {
            Some((t, first)) if *t != text => {
                return Ok(Err(Invalid(format!(
                    "{} is another scenario than {}: only sweeps of one scenario merge",
                    toml_path.display(),
                    first.display()
                ))))
            }
            Some(_) => {}
            None => scenario = Some((text, toml_path.clone())),
        }
        let journal = d.join("runs.jsonl");
        let j = skibot_check::read_text_bounded(&journal, SWEEP_FILE_MAX)
            .with_context(|| format!("reading {}", journal.display()))?;
        for (i, line) in j.lines().enumerate() {
            let r: Row = match serde_json::from_str(line) {
                Ok(r) => r,
                Err(e) => {
                    return Ok(Err(Invalid(format!(
                        "{} line {}: {e} (resume that sweep first)",
                        journal.display(),
                        i + 1
                    ))))
                }
            };
            if let Some((old, from)) = rows.get(&r.seed) {
                if serde_json::to_string(old)? != line {
                    return Ok(Err(Invalid(format!(
                        "seed {} differs between {from} and {}",
                        r.seed,
                        journal.display()
                    ))));
                }
                continue;
            }
            rows.insert(r.seed, (r, journal.display().to_string()));
        }
    }
    let Some((text, _)) = scenario else {
        return Ok(Err(Invalid("no sweep directories given".into())));
    };
    let base = match Scenario::from_toml(&text, "sweep.toml") {
        Ok(s) => s,
        Err(e) => return Ok(Err(Invalid(e.to_string()))),
    };
    let claim = match crate::rundir::RunDir::claim(out, false)? {
        Ok(c) => c,
        Err(e) => return Ok(Err(e)),
    };
    let rows: Vec<Row> = rows.into_values().map(|(r, _)| r).collect();
    let first = rows.first().map_or(0, |r| r.seed);
    let mut journal = String::new();
    for r in &rows {
        journal.push_str(&serde_json::to_string(r)?);
        journal.push('\n');
    }
    crate::rundir::write_atomic(out.join("sweep.toml"), &text)?;
    crate::rundir::write_atomic(out.join("runs.jsonl"), journal)?;
    write_results(out, &base.name, first, &rows, false)?;
    eprintln!(
        "{} runs from {} sweeps (written to {})",
        rows.len(),
        dirs.len(),
        out.display()
    );
    drop(claim);
    Ok(Ok(()))
}
