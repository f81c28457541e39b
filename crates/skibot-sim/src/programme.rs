//! The radius programme: the upper level's stand-in until navigation exists. It commands a
//! schedule of desired radii (left and right turns, straight runs) by time, by distance or by
//! heading, through the same [`LowerCommand`] that navigation will send. Like navigation, it sees
//! only what the lower level reports up ([`LowerState`]): distance and heading are its own
//! integrals of the reported speed and of the curvature the reported inclination gives.

use serde::{Deserialize, Serialize};
use skibot_model::{Checker, RobotModel};
use skibot_msgs::{LowerCommand, LowerState};

/// Which way a segment turns.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Turn {
    /// Run straight.
    Straight,
    /// Turn left (toward `+y`).
    Left,
    /// Turn right.
    Right,
}

/// What a segment's length counts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum By {
    /// Seconds.
    Time,
    /// Metres travelled.
    Distance,
    /// A turn lasts until the estimated heading has passed `length` degrees from the fall line
    /// on the side it turns to (straight segments count seconds).
    Heading,
}

/// One segment of the programme.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Segment {
    /// Length of the segment, s or m (see [`Programme::by`]).
    pub length: f64,
    /// Turn direction.
    pub turn: Turn,
    /// Desired radius, m; 0 asks for the ski's smallest radius at the programme's stance height.
    #[serde(default)]
    pub radius_m: f64,
}

/// The programme (scenario section `[programme]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Programme {
    /// Segment lengths count time, distance or heading (`heading`).
    pub by: By,
    /// Desired stance height `l_c`, m ([`skibot_model::DEFAULT_STANCE_M`], 0.20).
    pub stance_height_m: f64,
    /// After the last segment, start again from this segment (1: after a straight lead-in the
    /// turns alternate for the whole run); past the end of the list when no repeat is wanted.
    pub repeat_from: usize,
    /// The segments (default: 1 s straight, then turns at the smallest radius, left until the
    /// heading is 25 deg left of the fall line, right until it is 25 deg right, repeated).
    pub segments: Vec<Segment>,
}

impl Default for Programme {
    fn default() -> Self {
        let seg = |length, turn| Segment {
            length,
            turn,
            radius_m: 0.0,
        };
        Self {
            by: By::Heading,
            stance_height_m: skibot_model::DEFAULT_STANCE_M,
            repeat_from: 1,
            segments: vec![
                seg(1.0, Turn::Straight),
                seg(25.0, Turn::Left),
                seg(25.0, Turn::Right),
            ],
        }
    }
}

impl Programme {
    /// Validates every field, naming it under `prefix`.
    pub fn check(&self, prefix: &str, c: &mut Checker) {
        c.positive(
            &format!("{prefix}.stance_height_m"),
            self.stance_height_m,
            2.0,
        );
        if self.segments.is_empty() {
            c.fail(
                &format!("{prefix}.segments"),
                "[]",
                "needs at least one segment",
            );
        }
        c.count(
            &format!("{prefix}.repeat_from"),
            self.repeat_from as u64,
            0,
            1000,
        );
        for (i, s) in self.segments.iter().enumerate() {
            c.positive(&format!("{prefix}.segments[{i}].length"), s.length, 1e4);
            c.non_negative(&format!("{prefix}.segments[{i}].radius_m"), s.radius_m, 1e4);
        }
    }

    fn radius(&self, model: &RobotModel, seg: &Segment) -> f64 {
        if seg.radius_m > 0.0 {
            seg.radius_m
        } else {
            model
                .ski
                .min_radius(model.max_inclination(self.stance_height_m))
        }
    }
}

/// The programme running: its place in the schedule and its own dead reckoning.
#[derive(Debug, Clone, PartialEq)]
pub struct ProgrammeRunner {
    index: usize,
    start_t: f64,
    start_distance: f64,
    /// Distance estimated from the reported speed, m.
    pub distance: f64,
    /// Heading estimated from the reported speed and curvature, rad from the fall line.
    pub heading: f64,
    last_t: f64,
}

impl ProgrammeRunner {
    /// Starts the programme at time 0 with the given initial heading estimate.
    pub fn new(heading: f64) -> Self {
        Self {
            index: 0,
            start_t: 0.0,
            start_distance: 0.0,
            distance: 0.0,
            heading,
            last_t: 0.0,
        }
    }

    /// The command at time `t`, given the lower level's last report, as sequence number `seq`.
    pub fn command(
        &mut self,
        p: &Programme,
        model: &RobotModel,
        t: f64,
        up: &LowerState,
        seq: u32,
    ) -> LowerCommand {
        let dt = (t - self.last_t).max(0.0);
        self.last_t = t;
        self.distance += up.speed * dt;
        self.heading += up.speed * up.curvature * dt;
        let n = p.segments.len();
        // advance past finished segments (at most one full pass per call)
        for _ in 0..n {
            let seg = &p.segments[self.index];
            let done = match (p.by, seg.turn) {
                (By::Time, _) | (By::Heading, Turn::Straight) => t - self.start_t >= seg.length,
                (By::Distance, _) => self.distance - self.start_distance >= seg.length,
                (By::Heading, Turn::Left) => self.heading >= seg.length.to_radians(),
                (By::Heading, Turn::Right) => self.heading <= -seg.length.to_radians(),
            };
            if !done {
                break;
            }
            self.index += 1;
            if self.index >= n {
                self.index = if p.repeat_from < n {
                    p.repeat_from
                } else {
                    n - 1
                };
            }
            self.start_t = t;
            self.start_distance = self.distance;
            if p.repeat_from >= n && self.index == n - 1 {
                break;
            }
        }
        let seg = &p.segments[self.index];
        let r = p.radius(model, seg);
        let curvature = match seg.turn {
            Turn::Straight => 0.0,
            Turn::Left => 1.0 / r,
            Turn::Right => -1.0 / r,
        };
        LowerCommand {
            t,
            seq,
            curvature,
            stance_height: p.stance_height_m,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use skibot_model::{MotorParams, RobotParams, SkiParams};

    fn model() -> RobotModel {
        RobotModel::new(
            &RobotParams::default(),
            &SkiParams::default(),
            &MotorParams::default(),
        )
    }

    #[test]
    fn a_time_programme_alternates_after_the_lead_in() {
        let m = model();
        let seg = |length, turn| Segment {
            length,
            turn,
            radius_m: 0.0,
        };
        let p = Programme {
            by: By::Time,
            repeat_from: 1,
            segments: vec![
                seg(1.0, Turn::Straight),
                seg(2.0, Turn::Left),
                seg(2.0, Turn::Right),
            ],
            ..Default::default()
        };
        let mut r = ProgrammeRunner::new(0.0);
        let up = LowerState::default();
        let mut k = |t| r.command(&p, &m, t, &up, 0).curvature;
        assert_eq!(k(0.5), 0.0);
        assert!(k(1.5) > 0.0);
        assert!(k(3.5) < 0.0);
        assert!(k(5.5) > 0.0);
        assert!(k(7.5) < 0.0);
        let rmin = 1.0 / k(9.5);
        assert!(rmin < 9.0 && rmin > 6.0, "smallest radius {rmin}");
    }

    #[test]
    fn a_heading_programme_turns_until_its_own_heading_estimate_passes() {
        let m = model();
        let p = Programme::default();
        let mut r = ProgrammeRunner::new(0.0);
        // the lower level reports 3 m/s on a left curvature of 0.1 1/m: 0.3 rad/s
        let up = LowerState {
            speed: 3.0,
            curvature: 0.1,
            ..Default::default()
        };
        let mut t = 0.0;
        let mut k = r.command(&p, &m, t, &up, 0).curvature;
        assert_eq!(k, 0.0);
        while k <= 0.0 && t < 2.0 {
            t += 0.01;
            k = r.command(&p, &m, t, &up, 0).curvature;
        }
        assert!(
            k > 0.0 && (t - 1.0).abs() < 0.02,
            "turns left after the 1 s lead-in: {t}"
        );
        while k > 0.0 && t < 10.0 {
            t += 0.01;
            k = r.command(&p, &m, t, &up, 0).curvature;
        }
        // 25 deg at 0.3 rad/s from t = 0: the heading estimate integrates from the start
        assert!(k < 0.0, "then right");
        assert!(
            (r.heading - 25f64.to_radians()).abs() < 0.01,
            "{}",
            r.heading.to_degrees()
        );
    }
}
