//! Our dynamics against two independent engines on the exported models (run by `.ci/run`):
//! MuJoCo on the MJCF and Pinocchio on the URDF.
//!
//! Writes the models and random states with our forward and inverse dynamics, then runs
//! `tools/crosscheck/mujoco_check.py` and `pinocchio_check.py`, which load the model in the
//! engine (both from PyPI) and fail when accelerations differ by more than 1e-8, generalised
//! forces by more than 1e-9, or the centre of mass and the total mass differ. Set
//! `SKIBOT_SKIP_CROSSCHECK=1` to skip on a machine without the Python packages (CI never sets
//! it).

use std::path::PathBuf;

mod engine;

use serde_json::json;
use skibot_model::dynamics::QVec;
use skibot_model::{export, MotorParams, RobotModel, RobotParams, SkiParams, Vec2, NQ};

struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }
}

/// Writes both exported models and 200 random states with our dynamics into a fresh directory.
fn write_cases(engine: &str) -> PathBuf {
    let model = RobotModel::new(
        &RobotParams::default(),
        &SkiParams::default(),
        &MotorParams::default(),
    );
    let body = &model.body;
    let dir = std::env::temp_dir().join(format!("skibot-{engine}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("model.xml"), export::mjcf(&model)).unwrap();
    std::fs::write(dir.join("model.urdf"), export::urdf(&model)).unwrap();
    let mut r = Lcg(2024);
    let mut cases = Vec::new();
    for _ in 0..200 {
        let q: QVec = [
            0.2 * r.next(),
            0.3 + 0.1 * r.next(),
            0.6 * r.next(),
            0.30 + 0.08 * r.next(),
            0.30 + 0.08 * r.next(),
            0.8 * r.next(),
        ];
        let mut qd = [0.0; NQ];
        let mut tau = [0.0; NQ];
        let mut qdd_in = [0.0; NQ];
        for i in 0..NQ {
            qd[i] = 2.0 * r.next();
            tau[i] = 50.0 * r.next();
            qdd_in[i] = 5.0 * r.next();
        }
        let field = Vec2::new(3.0 * r.next(), -9.81 + r.next());
        let qdd = body.forward_dynamics(&q, &qd, &tau, field, &[]).unwrap();
        let tau_inv = body.inverse_dynamics(&q, &qd, &qdd_in, field, &[]);
        let com = body.center_of_mass(&body.kinematics(&q));
        cases.push(json!({
            "q": q, "qd": qd, "tau": tau, "field": [field.x, field.y],
            "qdd": qdd, "qdd_in": qdd_in, "tau_inv": tau_inv,
            "com": [com.x, com.y],
        }));
    }
    let doc = json!({
        "total_mass": body.total_mass,
        "tolerances": {"forward": 1e-8, "inverse": 1e-9, "com": 1e-12},
        "cases": cases,
    });
    std::fs::write(dir.join("cases.json"), doc.to_string()).unwrap();
    dir
}

/// Runs `tools/crosscheck/<script>` on the cases.
fn check(engine: &str, script: &str) {
    if engine::skipped(&format!("{engine} cross-check")) {
        return;
    }
    let dir = write_cases(engine);
    engine::run(
        &format!("{engine} cross-check"),
        env!("CARGO_MANIFEST_DIR"),
        script,
        &dir,
        &[],
    );
}

#[test]
fn dynamics_match_mujoco() {
    check("mujoco", "mujoco_check.py");
}

#[test]
fn dynamics_match_pinocchio() {
    check("pinocchio", "pinocchio_check.py");
}
