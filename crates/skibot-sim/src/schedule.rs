//! The static schedule: which block runs at which rate on the one simulated clock, what it
//! reads and what it writes (as in Drake's diagrams or copper-rs's task graph). Each control
//! tick runs, in this order, the blocks whose rate is due at that tick:
//! [`Simulation::step`](crate::Simulation::step) runs the [`Stage`]s of [`stages`], which are
//! read from this table, and a test checks the rates against a run (`tests/schedule.rs`).
//! `skibot scenario schedule [FILE]` prints it.

use serde::Serialize;

use crate::Scenario;

/// What a block is to the simulation's tick: the step it runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Stage {
    /// The sensors read the plant (the GPS inside, at its own rate).
    Sensors,
    /// The sensor faults, then the lower level's guard on the readings.
    Guard,
    /// Perception for the upper level's step.
    Perception,
    /// The upper level's step, its command down the link.
    Upper,
    /// The link's delivery and the lower level's watchdog.
    Link,
    /// The lower level's control step.
    Lower,
    /// The plant's step (its sub-steps inside).
    Plant,
}

impl Stage {
    /// Its name, as the scenario's schedule prints it.
    pub fn name(self) -> &'static str {
        match self {
            Stage::Sensors => "sensors",
            Stage::Guard => "guard",
            Stage::Perception => "perception",
            Stage::Upper => "upper",
            Stage::Link => "link",
            Stage::Lower => "lower",
            Stage::Plant => "plant",
        }
    }
}

/// One block of the schedule.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Block {
    /// Its name.
    pub name: &'static str,
    /// The tick's step that runs it (a block that runs inside another's step, the GPS inside
    /// the sensors', shares that step).
    pub stage: Stage,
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
            stage: Stage::Sensors,
            code: "skibot-plant::Sensors",
            rate_hz: control,
            reads: "plant state",
            writes:
                "SensorFrame (encoders, gyro, inclination unit, leg forces; GPS at its own rate)",
        },
        Block {
            name: "gps",
            stage: Stage::Sensors,
            code: "skibot-plant::Sensors",
            rate_hz: s.sensors.gps_rate_hz,
            reads: "plant state",
            writes: "SensorFrame.gps_speed, gps_time",
        },
        Block {
            name: "sensor faults and guard",
            stage: Stage::Guard,
            code: "skibot-sim::faults, skibot-control::SensorGuard",
            rate_hz: control,
            reads: "SensorFrame, [faults], [lower]",
            writes: "SensorFrame (readings beyond their range replaced)",
        },
        Block {
            name: "perception",
            stage: Stage::Perception,
            code: "skibot-perception::Perceiver (vision; in the upper level's process when split) or the world's geometric model",
            rate_hz: nav,
            reads: "camera image rendered from the true pose (vision), LowerState, GPS speed",
            writes: "Perception",
        },
        Block {
            name: "upper level",
            stage: Stage::Upper,
            code: "skibot-sim::upper::UpperLevel (navigation, radius programme, remote, external)",
            rate_hz: nav,
            reads: "UpperInput (LowerState, GPS speed, Perception), the camera image (split, vision)",
            writes: "LowerCommand (to the link)",
        },
        Block {
            name: "link and watchdog",
            stage: Stage::Link,
            code: "skibot-sim::faults::Link, skibot-control::Watchdog",
            rate_hz: control,
            reads: "LowerCommand sent, [link]",
            writes: "LowerCommand in force",
        },
        Block {
            name: "lower level",
            stage: Stage::Lower,
            code: "skibot-control::LowLevelController",
            rate_hz: control,
            reads: "SensorFrame, LowerCommand",
            writes: "MotorCommand, LowerState",
        },
        Block {
            name: "plant",
            stage: Stage::Plant,
            code: "skibot-plant::Plant",
            rate_hz: physics,
            reads: "MotorCommand, [faults] pushes",
            writes: "plant state, Truth",
        },
    ]
}

/// The tick's stages in order, each with its rate (the first block's of the stage; one faster
/// than the control clock, the plant with its sub-steps, runs at every tick), from [`blocks`].
pub fn stages(s: &Scenario) -> Vec<(Stage, f64)> {
    let control = s.rates.control_hz;
    let mut out: Vec<(Stage, f64)> = Vec::new();
    for b in blocks(s) {
        if out.last().is_none_or(|(st, _)| *st != b.stage) {
            out.push((b.stage, b.rate_hz.min(control)));
        }
    }
    out
}

/// Whether a block of rate `hz` runs at control tick `tick` (of rate `control_hz`): at tick
/// 0 and then at each tick where `floor(tick hz / control_hz)` steps.
pub fn due(hz: f64, control_hz: f64, tick: u64) -> bool {
    // a block at the control rate (or faster, inside its tick) runs at every tick, whatever
    // the rounding of a rate that is not a whole number
    if hz >= control_hz {
        return true;
    }
    let k = tick as f64;
    tick == 0 || (k * hz / control_hz).floor() > ((k - 1.0) * hz / control_hz).floor()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_ticks_stages_are_read_from_the_declared_blocks() {
        let mut s = Scenario::default();
        s.rates.navigation_hz = 20.0;
        s.sim.substeps = 3;
        let st = stages(&s);
        let order: Vec<Stage> = st.iter().map(|(x, _)| *x).collect();
        assert_eq!(
            order,
            [
                Stage::Sensors,
                Stage::Guard,
                Stage::Perception,
                Stage::Upper,
                Stage::Link,
                Stage::Lower,
                Stage::Plant
            ]
        );
        // the GPS runs inside the sensors' stage at the control rate; perception and the upper
        // level at theirs; the plant's 3000 Hz sub-steps inside its stage at every tick
        let rate = |x: Stage| st.iter().find(|(y, _)| *y == x).map(|(_, r)| *r);
        assert_eq!(rate(Stage::Sensors), Some(1000.0));
        assert_eq!(rate(Stage::Upper), Some(20.0));
        assert_eq!(rate(Stage::Perception), Some(20.0));
        assert_eq!(rate(Stage::Plant), Some(1000.0));
        // a control rate that is not a whole number still runs every control-rate stage at
        // every tick
        for c in [999.9, 1000.0 / 3.0, 333.3333] {
            assert!((0..20_000).all(|k| due(c, c, k)), "{c}");
        }
        // every declared block belongs to a stage that runs, in the declared order
        let mut last = 0;
        for b in blocks(&s) {
            let i = order.iter().position(|x| *x == b.stage).unwrap();
            assert!(i >= last, "{} out of order", b.name);
            last = i;
        }
    }
}
