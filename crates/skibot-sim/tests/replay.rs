//! The simulated robot replayed in two independent engines (run by `.ci/run`): states of a whole
//! default run (the robot as built, on the snow, in turns, over bumps) with the generalised
//! forces the plant applied (actuators, joint friction, end stops) and its ski contact forces at
//! their points, given to MuJoCo on the exported MJCF and Pinocchio on the exported URDF. Both must
//! reproduce the plant's accelerations (forward) and forces (inverse): the equations' residual
//! stays below 1e-9 N, far below 1e-6 of the robot's weight. The exported legs are linkages
//! whose knees carry the motors' constant rotor inertia, so the extension's
//! configuration-dependent inertia comes from the engines themselves (`tools/crosscheck`). Set `SKIBOT_SKIP_CROSSCHECK=1` to skip without the Python packages.

use std::path::{Path, PathBuf};

#[path = "../../skibot-model/tests/engine/mod.rs"]
mod engine;

use serde_json::json;
use skibot_model::{dof, export, NQ};
use skibot_sim::{Scenario, Simulation};

/// States of the default run every 40 ms, with what the plant applied there.
fn write_replay(engine: &str) -> PathBuf {
    let s = Scenario::default();
    let terrain = s.validate(Path::new("."), "replay").expect("valid");
    let mut sim = Simulation::new(&s, terrain);
    let robot = sim.plant.model.robot.clone();
    let body = &robot.body;
    let dir = std::env::temp_dir().join(format!("skibot-replay-{engine}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("model.xml"), export::mjcf(&robot)).unwrap();
    std::fs::write(dir.join("model.urdf"), export::urdf(&robot)).unwrap();
    let mut cases = Vec::new();
    let mut contact_cases = 0;
    for tick in 0..20_000 {
        let r = *sim.step().expect("the default run does not diverge");
        if sim.outcome().is_some() {
            break;
        }
        if tick % 40 != 0 {
            continue;
        }
        // the plant's evaluation at this state, under the torques its motors gave
        let tr = sim
            .plant
            .evaluate_now(&r.truth.motor_torque)
            .expect("evaluates");
        let c = sim.plant.state.c;
        let kin = body.kinematics(&c.q);
        // the contact forces as generalised forces, through the points' Jacobians
        let mut tau = tr.applied;
        for (k, b) in [dof::LEFT, dof::RIGHT].into_iter().enumerate() {
            let jac = body.point_jacobian(&kin, b, tr.contact_point(k));
            let f = tr.contact_force(k);
            for j in 0..NQ {
                tau[j] += jac[j].dot(&f);
            }
        }
        contact_cases += usize::from(tr.normal[0] + tr.normal[1] > 0.0);
        let com = body.center_of_mass(&kin);
        cases.push(json!({
            "q": c.q, "qd": c.qd, "tau": tau, "field": tr.field,
            "qdd": tr.qdd, "qdd_in": tr.qdd, "tau_inv": tau,
            "com": [com.x, com.y],
        }));
    }
    assert!(cases.len() > 300, "{} states", cases.len());
    assert!(contact_cases > 300, "the skis must be on the snow");
    let weight = body.total_mass * s.snow.gravity_mps2;
    let doc = json!({
        "total_mass": body.total_mass,
        // accelerations to 1e-8 m/s^2, forces to 1e-9 N (1e-6 of the weight would be 1.9e-4 N)
        "tolerances": {"forward": 1e-8, "inverse": 1e-9, "com": 1e-12},
        "weight_n": weight,
        "cases": cases,
    });
    std::fs::write(dir.join("cases.json"), doc.to_string()).unwrap();
    dir
}

fn replay(engine: &str, script: &str) {
    if engine::skipped(&format!("{engine} replay")) {
        return;
    }
    let dir = write_replay(engine);
    engine::run(
        &format!("{engine} replay"),
        env!("CARGO_MANIFEST_DIR"),
        script,
        &dir,
    );
}

#[test]
fn a_default_run_replays_in_mujoco() {
    replay("mujoco", "mujoco_check.py");
}

#[test]
fn a_default_run_replays_in_pinocchio() {
    replay("pinocchio", "pinocchio_check.py");
}
