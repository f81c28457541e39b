//! The static schedule: which block runs at which rate on the one simulated clock, what it
//! reads and what it writes (as in Drake's diagrams or copper-rs's task graph). Each control
//! tick runs, in this order, the blocks whose rate is due at that tick;
//! [`Simulation::step`](crate::Simulation::step) implements the order, and a test checks the
//! rates against a run (`tests/schedule.rs`). `skibot scenario schedule [FILE]` prints it.

use serde::Serialize;

use crate::Scenario;

/// One block of the schedule.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Block {
    /// Its name.
    pub name: &'static str,
    /// Where it lives.
    pub code: &'static str,
    /// How often it runs, Hz.
    pub rate_hz: f64,
    /// What it reads.
    pub reads: &'static str,
    /// What it writes.
    pub writes: &'static str,
}

/// The scenario's schedule, in the order of a tick.
pub fn blocks(s: &Scenario) -> Vec<Block> {
    let (control, nav) = (s.rates.control_hz, s.rates.navigation_hz);
    let physics = control * s.sim.substeps.max(1) as f64;
    vec![
        Block {
            name: "sensors",
            code: "skibot-plant::Sensors",
            rate_hz: control,
            reads: "plant state",
            writes:
                "SensorFrame (encoders, gyro, inclination unit, leg forces; GPS at its own rate)",
        },
        Block {
            name: "gps",
            code: "skibot-plant::Sensors",
            rate_hz: s.sensors.gps_rate_hz,
            reads: "plant state",
            writes: "SensorFrame.gps_speed, gps_time",
        },
        Block {
            name: "sensor faults and guard",
            code: "skibot-sim::faults, skibot-control::SensorGuard",
            rate_hz: control,
            reads: "SensorFrame, [faults], [lower]",
            writes: "SensorFrame (readings beyond their range replaced)",
        },
        Block {
            name: "perception",
            code: "skibot-perception::Perceiver (vision; in the upper level's process when split) or the world's geometric model",
            rate_hz: nav,
            reads: "camera image rendered from the true pose (vision), LowerState, GPS speed",
            writes: "Perception",
        },
        Block {
            name: "upper level",
            code: "skibot-sim::upper::UpperLevel (navigation, radius programme, remote, external)",
            rate_hz: nav,
            reads: "UpperInput (LowerState, GPS speed, Perception), the camera image (split, vision)",
            writes: "LowerCommand (to the link)",
        },
        Block {
            name: "link and watchdog",
            code: "skibot-sim::faults::Link, skibot-control::Watchdog",
            rate_hz: control,
            reads: "LowerCommand sent, [link]",
            writes: "LowerCommand in force",
        },
        Block {
            name: "lower level",
            code: "skibot-control::LowLevelController",
            rate_hz: control,
            reads: "SensorFrame, LowerCommand",
            writes: "MotorCommand, LowerState",
        },
        Block {
            name: "plant",
            code: "skibot-plant::Plant",
            rate_hz: physics,
            reads: "MotorCommand, [faults] pushes",
            writes: "plant state, Truth",
        },
    ]
}

/// Whether a block of rate `hz` runs at control tick `tick` (of rate `control_hz`): at tick
/// 0 and then at each tick where `floor(tick hz / control_hz)` steps.
pub fn due(hz: f64, control_hz: f64, tick: u64) -> bool {
    let k = tick as f64;
    tick == 0 || (k * hz / control_hz).floor() > ((k - 1.0) * hz / control_hz).floor()
}
