//! The skiing robot's model (paper: "Skiing robot - design, control, and navigation in
//! unstructured environment", Robotica 2009): pure maths, no I/O.
//!
//! - [`ski`]: carving turn radius, eq. (1), blended into skidding;
//! - [`legs`]: leg kinematics and Jacobian, eqs. (2)-(8);
//! - [`dynamics`]: lateral-plane multibody dynamics (RNEA, mass matrix, forward dynamics);
//! - [`zmp`]: ZMP on the inclined surface, stability index and stable region, eqs. (9)-(18);
//! - [`params`]: parameters with the paper's defaults, and their validation.

pub mod dynamics;
pub mod export;
pub mod legs;
pub mod params;
pub mod ski;
pub mod zmp;

pub use dynamics::{dof, MultibodyModel, QVec, Vec2, NQ};
pub use legs::LegGeometry;
pub use params::{
    bound, Checker, FieldError, Mismatch, MotorParams, RobotParams, SkiParams, DEFAULT_STANCE_M,
};
pub use ski::SkiModel;

/// Everything constant about the robot, derived once from its parameters (MuJoCo's `mjModel`).
#[derive(Debug, Clone, PartialEq)]
pub struct RobotModel {
    /// The parameters it was built from.
    pub params: RobotParams,
    /// Motor parameters.
    pub motor: MotorParams,
    /// The multibody tree.
    pub body: MultibodyModel,
    /// The leg geometry.
    pub legs: LegGeometry,
    /// The ski turn model.
    pub ski: SkiModel,
}

impl RobotModel {
    /// Builds the model from its parameters.
    pub fn new(params: &RobotParams, ski: &SkiParams, motor: &MotorParams) -> Self {
        Self {
            params: params.clone(),
            motor: motor.clone(),
            body: MultibodyModel::new(params, motor),
            legs: LegGeometry {
                segment: params.leg_segment_m,
                ski_distance: params.ski_distance_m,
            },
            ski: SkiModel::new(ski),
        }
    }

    /// The largest inclination the legs can reach at stance height `lc`, rad.
    pub fn max_inclination(&self, lc: f64) -> f64 {
        let (lo, hi) = (self.params.min_extension(), self.params.max_extension());
        let half = (hi - lc).min(lc - lo).max(0.0);
        (2.0 * half / self.params.ski_distance_m).atan()
    }
}
