//! Plant parameters: snow, contacts, initial pose and integration.

use serde::{Deserialize, Serialize};
use skibot_model::Checker;

/// Ski-snow interaction (scenario section `[snow]`, docs/model.md, Ski and snow).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SnowParams {
    /// Ski-snow friction coefficient `mu` (0.09: the default run goes from 2 to about 5 m/s).
    pub friction: f64,
    /// Air density `rho`, kg/m^3 (1.1).
    pub air_density_kgm3: f64,
    /// Drag area `Cd A`, m^2 (0.15).
    pub drag_area_m2: f64,
    /// Gravitational acceleration, m/s^2 (9.81).
    pub gravity_mps2: f64,
}

impl Default for SnowParams {
    fn default() -> Self {
        Self {
            friction: 0.09,
            air_density_kgm3: 1.1,
            drag_area_m2: 0.15,
            gravity_mps2: 9.81,
        }
    }
}

impl SnowParams {
    /// Validates every field, naming it under `prefix`.
    pub fn check(&self, prefix: &str, c: &mut Checker) {
        c.within(&format!("{prefix}.friction"), self.friction, 0.0, 1.0);
        c.non_negative(
            &format!("{prefix}.air_density_kgm3"),
            self.air_density_kgm3,
            10.0,
        );
        c.non_negative(&format!("{prefix}.drag_area_m2"), self.drag_area_m2, 10.0);
        c.within(
            &format!("{prefix}.gravity_mps2"),
            self.gravity_mps2,
            0.0,
            100.0,
        );
    }
}

/// Ski contacts (scenario section `[contact]`, docs/model.md, Ski and snow).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ContactParams {
    /// Normal stiffness of the snow under a ski, N/m (2e5).
    pub stiffness_npm: f64,
    /// Normal damping, N s/m (5000: snow is lossy; the robot's rocking on the two contacts is
    /// damped to about half of critical).
    pub damping_nspm: f64,
    /// Lateral edge grip: the side force is bounded by `lateral_friction * F_n` (0.8).
    pub lateral_friction: f64,
    /// Stiffness of the edge's hold in the snow before it side-slips, N/m (3e4).
    pub lateral_stiffness_npm: f64,
    /// Damping of the edge's hold, N s/m (300).
    pub lateral_damping_nspm: f64,
    /// A fall: one ski off the snow and the line between the feet tipped past this angle from
    /// the snow, deg (20).
    pub fall_tip_deg: f64,
    /// Points along each ski at which the snow is sampled and averaged, spread evenly over the
    /// ski's length `ski.length_m` (9: 12.5 cm apart, a quarter of the default bumps' shortest
    /// wavelength, where the mean of the runs' true-CoP maxima on 3 cm bumps has converged to
    /// 0.01 `b_sr`, docs/model.md; 1 meets the
    /// snow at the foot only). The ski is free to pitch over its length, so it rests on the
    /// snow's mean under it: bumps shorter than the ski are bridged.
    pub ski_samples: usize,
    /// How the two edges hold laterally: `common` (the default) holds the skis' common lateral
    /// motion and shares the side force by load, so the legs changing the inclination do not
    /// squeeze the skis against their own anchors; `per_ski` anchors each ski on its own (the
    /// conservative variant the energy test uses).
    pub edge_grip: EdgeGrip,
}

/// How the edges hold the skis laterally (`contact.edge_grip`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EdgeGrip {
    /// One elastic-plastic hold on the skis' common lateral motion, bounded by
    /// `lateral_friction` times the summed normal force and shared between the skis by load.
    Common,
    /// Each ski anchored by its own elastic-plastic hold, bounded by its own normal force.
    PerSki,
}

impl Default for ContactParams {
    fn default() -> Self {
        Self {
            stiffness_npm: 2e5,
            damping_nspm: 5000.0,
            lateral_friction: 0.8,
            lateral_stiffness_npm: 3e4,
            lateral_damping_nspm: 300.0,
            fall_tip_deg: 20.0,
            ski_samples: 9,
            edge_grip: EdgeGrip::Common,
        }
    }
}

impl ContactParams {
    /// Validates every field, naming it under `prefix`.
    pub fn check(&self, prefix: &str, c: &mut Checker) {
        c.positive(&format!("{prefix}.stiffness_npm"), self.stiffness_npm, 1e7);
        c.non_negative(&format!("{prefix}.damping_nspm"), self.damping_nspm, 1e7);
        c.within(
            &format!("{prefix}.lateral_friction"),
            self.lateral_friction,
            0.0,
            5.0,
        );
        c.positive(
            &format!("{prefix}.lateral_stiffness_npm"),
            self.lateral_stiffness_npm,
            1e7,
        );
        c.non_negative(
            &format!("{prefix}.lateral_damping_nspm"),
            self.lateral_damping_nspm,
            1e7,
        );
        c.within(
            &format!("{prefix}.fall_tip_deg"),
            self.fall_tip_deg,
            1.0,
            89.0,
        );
        if self.ski_samples == 0 || self.ski_samples > 64 {
            c.fail(
                &format!("{prefix}.ski_samples"),
                self.ski_samples as f64,
                "must be 1 to 64",
            );
        }
    }
}

/// The robot's pose at the start (scenario section `[initial]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct InitialPose {
    /// Stance height `l_c`, m ([`skibot_model::DEFAULT_STANCE_M`], 0.20).
    pub stance_height_m: f64,
    /// Inclination to the snow `theta`, deg (0).
    pub inclination_deg: f64,
    /// Torso angle `q3`, deg (0).
    pub torso_deg: f64,
    /// The robot starts levelled on the snow under its skis: the body at `inclination_deg` to
    /// the slope and each leg reaching the snow under its own ski, its extension following the
    /// snow as it passes under the ski, as the lower level's leveling holds it (true; settled
    /// by `holding`, the body's roll moves by how the weight shares between the skis). False,
    /// the default: the whole stance tilted with the snow line between the skis, rolling with
    /// it.
    pub levelled: bool,
    /// The robot starts settled on its skis (true): the pelvis's height and roll, the edges'
    /// hold and the motor torques, carried by the servos' integrators, such that nothing
    /// accelerates, as on a robot already standing on its skis (not where `motor.servo_ki` is
    /// 0, or no such rest is near the pose). False: the motors start from no torque, and the
    /// robot sags onto them in its first milliseconds.
    pub holding: bool,
}

impl Default for InitialPose {
    fn default() -> Self {
        Self {
            stance_height_m: skibot_model::DEFAULT_STANCE_M,
            inclination_deg: 0.0,
            torso_deg: 0.0,
            levelled: false,
            holding: true,
        }
    }
}

impl InitialPose {
    /// Validates every field, naming it under `prefix`.
    pub fn check(&self, prefix: &str, c: &mut Checker) {
        c.positive(
            &format!("{prefix}.stance_height_m"),
            self.stance_height_m,
            2.0,
        );
        c.within(
            &format!("{prefix}.inclination_deg"),
            self.inclination_deg,
            -60.0,
            60.0,
        );
        c.within(&format!("{prefix}.torso_deg"), self.torso_deg, -90.0, 90.0);
    }
}

/// Integration method of the plant.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Integrator {
    /// Semi-implicit (symplectic) Euler: one force evaluation per sub-step.
    SemiImplicitEuler,
    /// Classical fourth-order Runge-Kutta: four evaluations per sub-step.
    Rk4,
}
