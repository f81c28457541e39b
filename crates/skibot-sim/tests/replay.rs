//! The simulated robot replayed from its log in two independent engines (run by `.ci/run`): a
//! whole default run (the robot as built, on the snow, in turns, over bumps) is logged as any
//! run is, and `tools/crosscheck/replay_log.py` gives every logged state, with the generalised
//! forces the plant applied there (motors, joint friction, end stops) and each ski's contact
//! force at its point (the log's replay columns), to MuJoCo on the exported MJCF and Pinocchio
//! on the exported URDF. Each engine, with its own mass matrix, bias forces and contact-point
//! Jacobians, must satisfy the plant's equations of motion to 1e-12 of the robot's weight
//! (about 2e-10 N; the bound is 1e-6). The exported legs are linkages whose knees carry
//! the motors' constant rotor inertia, so the extension's configuration-dependent inertia comes
//! from the engines themselves. Set `SKIBOT_SKIP_CROSSCHECK=1` to skip without the Python
//! packages.

use std::path::{Path, PathBuf};

#[path = "../../skibot-model/tests/engine/mod.rs"]
mod engine;

use skibot_model::export;
use skibot_sim::{Outcome, Scenario, Simulation};

/// A default run's log and the simulated robot's models, in a fresh directory.
fn write_run(engine: &str) -> PathBuf {
    let s = Scenario::default();
    let terrain = s.validate(Path::new("."), "replay").expect("valid");
    let mut sim = Simulation::new(&s, terrain);
    let robot = sim.plant.model.robot.clone();
    let dir = std::env::temp_dir().join(format!("skibot-replay-{engine}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("model.xml"), export::mjcf(&robot)).unwrap();
    std::fs::write(dir.join("model.urdf"), export::urdf(&robot)).unwrap();
    let mut log = Vec::new();
    let summary = sim.run(Some(&mut log), |_| {}).expect("runs");
    assert_eq!(summary.outcome, Outcome::Finished);
    let text = String::from_utf8(log).unwrap();
    // the states are on the snow, both skis loaded, in most rows
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let col = |n: &str| header.iter().position(|h| *h == n).unwrap();
    let (fl, fr) = (col("fn_l"), col("fn_r"));
    let rows: Vec<Vec<f64>> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert!(rows.len() > 1000, "{} rows", rows.len());
    let loaded = rows.iter().filter(|r| r[fl] > 0.0 && r[fr] > 0.0).count();
    assert!(loaded > 1000, "{loaded} rows with both skis on the snow");
    std::fs::write(dir.join("log.csv"), text).unwrap();
    dir
}

fn replay(engine: &str) {
    if engine::skipped(&format!("{engine} replay")) {
        return;
    }
    let dir = write_run(engine);
    engine::run(
        &format!("{engine} replay"),
        env!("CARGO_MANIFEST_DIR"),
        "replay_log.py",
        &dir,
        &["--engine", engine, "--tol", "1e-12"],
    );
}

#[test]
fn a_logged_default_run_replays_in_mujoco() {
    replay("mujoco");
}

#[test]
fn a_logged_default_run_replays_in_pinocchio() {
    replay("pinocchio");
}
