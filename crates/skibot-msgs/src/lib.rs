//! Messages between the robot's parts (paper fig. 3). Plain `Copy` data, no allocation, so one
//! record of every tick's messages can be preallocated, logged and later sent over UDP unchanged.
//!
//! - [`SensorFrame`]: hardware -> low-level controller, every 1 ms tick (docs/model.md, Sensors).
//! - [`MotorCommand`]: low-level controller -> motion controllers.
//! - [`LowerCommand`]: upper level (navigation, or a radius programme) -> lower level: commands down.
//! - [`LowerState`]: lower level -> upper level: state up.

use serde::{Deserialize, Serialize};

/// A block of the static schedule (skibot-sim's `schedule`): each of its steps reads its
/// declared input and writes its declared output. The sensors, the lower level's guard,
/// perception, the upper level, the link's delivery, the watchdog, the lower level's controller
/// and the plant are blocks; the simulation's tick steps each through this interface, in the
/// schedule's order.
pub trait Block {
    /// What it reads at a step.
    type Input<'a>;
    /// What it writes.
    type Output;
    /// One step.
    fn step(&mut self, input: Self::Input<'_>) -> Self::Output;
}

/// What the robot's own sensors report in one tick. The controllers see nothing else.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct SensorFrame {
    /// Time stamp of the sample, s.
    pub t: f64,
    /// Encoder readings: left knee `q1`, right knee `q2`, torso `q3`, rad (quantised).
    pub encoders: [f64; 3],
    /// Gyroscope: pelvis roll rate, rad/s.
    pub gyro_rate: f64,
    /// Inclination unit: pelvis roll against the horizontal in the lateral plane, rad.
    pub inclination: f64,
    /// Force sensors between skis and legs, left and right, N (along the leg).
    pub force: [f64; 2],
    /// Last GPS ground speed, m/s.
    pub gps_speed: f64,
    /// Time stamp of the last GPS fix, s (negative before the first fix).
    pub gps_time: f64,
    /// A new GPS fix arrived in this tick.
    pub gps_fresh: bool,
}

/// Velocity commands for the three motion controllers (left knee, right knee, torso), rad/s at
/// the motor shaft.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct MotorCommand {
    /// Commanded motor velocities, rad/s.
    pub velocity: [f64; 3],
    /// Motors powered; when false the motion controllers apply no torque.
    pub enable: bool,
}

/// Commands down: what the upper level asks of the lower level.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct LowerCommand {
    /// Time the command was issued, s.
    pub t: f64,
    /// Sequence number, increasing.
    pub seq: u32,
    /// Desired path curvature `1/r`, 1/m; positive turns left, 0 runs straight.
    pub curvature: f64,
    /// Desired stance height `l_c`, m.
    pub stance_height: f64,
}

/// The decisions the low-level controller took in a tick (fig. 6), as bit flags.
pub mod mode {
    /// The commanded inclination was limited to the inclination margin.
    pub const MARGIN_LIMITED: u8 = 1;
    /// The PD acceleration was saturated to keep the dynamic ZMP within 0.6 b_sr.
    pub const ACCEL_SATURATED: u8 = 2;
    /// The torso is stabilising (stability index below 0.75 with the desired acceleration).
    pub const TORSO_STABILIZING: u8 = 4;
    /// Compliance is moving the legs (force error outside the dead zone).
    pub const COMPLIANT: u8 = 8;
    /// Stability control is off (kinematic radius tracking only).
    pub const STABILITY_OFF: u8 = 16;
    /// No fresh command within the watchdog time: holding a straight line in the fallback
    /// stance.
    pub const WATCHDOG: u8 = 32;
    /// A sensor reading was outside its physical range and replaced by the last believable one.
    pub const SENSOR_REJECTED: u8 = 64;
}

/// State up: what the lower level reports to the upper level.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct LowerState {
    /// Time stamp, s.
    pub t: f64,
    /// Sequence number of the last command applied.
    pub seq: u32,
    /// Estimated inclination to the snow `theta`, rad (positive leans right).
    pub theta: f64,
    /// Inclination the controller is steering to (command after the margins), rad.
    pub theta_limited: f64,
    /// Inclination asked for by the command (from the desired radius), rad.
    pub theta_commanded: f64,
    /// Estimated local ground inclination `psi`, rad (low-pass filtered).
    pub psi: f64,
    /// Speed from GPS, m/s.
    pub speed: f64,
    /// Path curvature the current inclination gives (eq. 1 / skidding), 1/m.
    pub curvature: f64,
    /// Inclination margins `[min, max]`, rad.
    pub margin: [f64; 2],
    /// Model ZMP deviation from the MSP, m (positive toward the left ski).
    pub zmp_deviation: f64,
    /// Stable region half-width `b_sr`, m.
    pub b_sr: f64,
    /// Stability index `Phi` (eq. 16) of the model ZMP.
    pub stability_index: f64,
    /// Torso angle `q3`, rad.
    pub torso: f64,
    /// Stance height `l_c`, m.
    pub stance_height: f64,
    /// Decision flags ([`mode`]).
    pub mode: u8,
}

/// Colour of a gate's fence, as perception reports it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum FenceColor {
    /// Blue: kept on the skier's left.
    #[default]
    #[serde(alias = "blue")]
    Blue,
    /// Red: kept on the skier's right.
    #[serde(alias = "red")]
    Red,
}

impl FenceColor {
    /// Which side of the fence the skier passes: +1 at larger `y` than the fence (turning right
    /// around it), -1 at smaller; `flip_sides` swaps the colours' sides (the course's rule).
    pub fn passing_side(self, flip_sides: bool) -> f64 {
        match (self, flip_sides) {
            (FenceColor::Blue, false) | (FenceColor::Red, true) => -1.0,
            _ => 1.0,
        }
    }
}

/// One gate seen by the robot's perception (geometric model or vision), relative to the camera.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct GateObservation {
    /// Time the image was taken, s.
    pub t: f64,
    /// Fence colour.
    pub color: FenceColor,
    /// Bearing of the fence's centre from the direction of travel, rad, positive to the left.
    pub bearing: f64,
    /// Distance to the fence's centre along the snow, m.
    pub distance: f64,
    /// Confidence, 0 to 1.
    pub confidence: f64,
}

/// Everything perception saw in one frame (at most [`Perception::CAPACITY`] gates).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Perception {
    /// Time the image was taken, s.
    pub t: f64,
    /// How many entries of `gates` are valid.
    pub count: usize,
    /// The gates seen, nearest first.
    pub gates: [GateObservation; 4],
    /// The tracked target, the nearest gate seen; when it is lost, bearing 0, the maximal
    /// distance and confidence 0 (the paper's fig. 16).
    pub target: GateObservation,
}

impl Perception {
    /// Largest number of gates one frame reports.
    pub const CAPACITY: usize = 4;

    /// Nothing seen at time `t`: no gates, and the target lost (bearing 0, `max_distance`,
    /// confidence 0).
    pub fn nothing(t: f64, max_distance: f64) -> Self {
        Self {
            t,
            target: GateObservation {
                t,
                distance: max_distance,
                ..Default::default()
            },
            ..Default::default()
        }
    }

    /// The valid observations.
    pub fn seen(&self) -> &[GateObservation] {
        &self.gates[..self.count.min(Self::CAPACITY)]
    }
}
