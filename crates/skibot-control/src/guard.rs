//! What the lower level does when its inputs fail: a watchdog on the upper level's commands
//! and a range check on every sensor reading (issue: the faults the two levels survive).

use serde::{Deserialize, Serialize};
use skibot_model::Checker;
use skibot_msgs::{LowerCommand, MotorCommand, SensorFrame};

/// The lower level's fallbacks (scenario section `[lower]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LowerParams {
    /// No fresh command for this long and the lower level holds a straight line in the
    /// fallback stance until commands return, ms (200: six upper-level periods).
    pub watchdog_ms: f64,
    /// Stance height held by the watchdog, m ([`skibot_model::DEFAULT_STANCE_M`], 0.20, the
    /// stance the robot skis at: moving the legs to another stance when the commands stop would
    /// itself shake the robot).
    pub fallback_stance_m: f64,
    /// How fast the watchdog straightens the path, 1/m per s (0.1: a turn of 10 m radius
    /// straightened in a second; a straight line at once lifted a ski, and 0.05 to 0.5 did
    /// alike on seeds 500-549 of a 2 s silent upper level, docs/faults.md).
    pub fallback_curvature_rate: f64,
    /// Largest believable gyro rate, rad/s (20).
    pub max_gyro_rate: f64,
    /// Largest believable force on a ski, N (3000: 16 times the robot's weight).
    pub max_force_n: f64,
    /// Largest believable GPS speed, m/s (40).
    pub max_speed_mps: f64,
    /// An encoder whose reading does not change for this long while its joint is commanded
    /// to move faster than `encoder_stuck_rate` is stuck, ms (20: at that rate the joint moves
    /// some thirty counts in the time); its reading is then carried on from the commanded
    /// rate until it changes again.
    pub encoder_stuck_ms: f64,
    /// Joint rate above which a still encoder is suspect, rad/s (0.05).
    pub encoder_stuck_rate: f64,
    /// How fast a carried reading rejoins the encoder's once it reads again, rad/s (0.25:
    /// chosen on seeds 500-549 of a 2 s stuck encoder among 0.1, 0.25, 0.5, 1 and 2).
    pub encoder_rejoin_rate: f64,
}

impl Default for LowerParams {
    fn default() -> Self {
        Self {
            watchdog_ms: 200.0,
            fallback_stance_m: skibot_model::DEFAULT_STANCE_M,
            fallback_curvature_rate: 0.1,
            max_gyro_rate: 20.0,
            max_force_n: 3000.0,
            max_speed_mps: 40.0,
            encoder_stuck_ms: 20.0,
            encoder_stuck_rate: 0.05,
            encoder_rejoin_rate: 0.25,
        }
    }
}

impl LowerParams {
    /// Checks every field.
    pub fn check(&self, c: &mut Checker) {
        c.within("lower.watchdog_ms", self.watchdog_ms, 10.0, 10_000.0);
        c.positive("lower.fallback_stance_m", self.fallback_stance_m, 2.0);
        c.positive(
            "lower.fallback_curvature_rate",
            self.fallback_curvature_rate,
            10.0,
        );
        c.positive("lower.max_gyro_rate", self.max_gyro_rate, 100.0);
        c.positive("lower.max_force_n", self.max_force_n, 1e5);
        c.positive("lower.max_speed_mps", self.max_speed_mps, 100.0);
        c.within(
            "lower.encoder_stuck_ms",
            self.encoder_stuck_ms,
            1.0,
            10_000.0,
        );
        c.positive("lower.encoder_stuck_rate", self.encoder_stuck_rate, 10.0);
        c.positive("lower.encoder_rejoin_rate", self.encoder_rejoin_rate, 10.0);
    }
}

/// The watchdog on the commands from the upper level.
#[derive(Debug, Clone)]
pub struct Watchdog {
    p: LowerParams,
    last_seq: u32,
    last_fresh_t: f64,
    held: bool,
    /// The curvature followed in the last call, and its time.
    curvature: f64,
    last_t: f64,
}

impl Watchdog {
    /// A watchdog that has seen no command yet (the first arrives at once in a healthy run).
    pub fn new(p: &LowerParams) -> Self {
        Self {
            p: p.clone(),
            last_seq: 0,
            last_fresh_t: 0.0,
            held: false,
            curvature: 0.0,
            last_t: 0.0,
        }
    }

    /// The command to follow at `t`: the received one while it is fresh, else a path
    /// straightened at `fallback_curvature_rate` in the fallback stance; `true` when holding.
    pub fn filter(&mut self, t: f64, received: Option<&LowerCommand>) -> (LowerCommand, bool) {
        if let Some(c) = received {
            if c.seq != self.last_seq {
                self.last_seq = c.seq;
                self.last_fresh_t = t;
            }
        }
        let dt = (t - self.last_t).max(0.0);
        self.last_t = t;
        self.held = received.is_none() || t - self.last_fresh_t > 1e-3 * self.p.watchdog_ms;
        let out = match received {
            Some(c) if !self.held => *c,
            _ => {
                let step = self.p.fallback_curvature_rate * dt;
                LowerCommand {
                    t,
                    seq: self.last_seq,
                    curvature: self.curvature - self.curvature.clamp(-step, step),
                    stance_height: self.p.fallback_stance_m,
                }
            }
        };
        self.curvature = out.curvature;
        (out, self.held)
    }
}

/// Sensor readings outside their physical range are replaced by the last believable one.
#[derive(Debug, Clone)]
pub struct SensorGuard {
    p: LowerParams,
    last: Option<SensorFrame>,
    /// Ticks with a reading rejected or an encoder carried on, so far.
    pub rejected: u64,
    /// Motor turns per joint turn, and the control tick, s.
    gear: f64,
    dt: f64,
    /// Each encoder's raw last reading, the ticks it has stayed still while commanded to
    /// move, and the reading carried on while it is taken as stuck.
    raw: [f64; 3],
    still: [u32; 3],
    carried: [Option<f64>; 3],
    /// Ticks with an encoder taken as stuck.
    pub stuck_ticks: u64,
}

impl SensorGuard {
    /// A guard with no reading yet, for motors geared `gear` to their joints and ticks of `dt`.
    pub fn new(p: &LowerParams, gear: f64, dt: f64) -> Self {
        Self {
            p: p.clone(),
            last: None,
            rejected: 0,
            gear,
            dt,
            raw: [f64::NAN; 3],
            still: [0; 3],
            carried: [None; 3],
            stuck_ticks: 0,
        }
    }

    /// Encoders still while their joints were commanded to move (`motor`, the last tick's
    /// command) are carried on at the commanded rate; `true` if any was.
    fn unstick(&mut self, s: &mut SensorFrame, motor: &MotorCommand) -> bool {
        let window = (1e-3 * self.p.encoder_stuck_ms / self.dt).ceil().max(1.0) as u32;
        let mut any = false;
        for k in 0..3 {
            let rate = motor.velocity[k] / self.gear;
            let reading = s.encoders[k];
            if reading == self.raw[k] && rate.abs() > self.p.encoder_stuck_rate {
                self.still[k] += 1;
            } else if reading != self.raw[k] {
                self.still[k] = 0;
                // reading again: the carried value joins the reading at a bounded pace (a
                // jump would kick the controller), `encoder_rejoin_rate`
                if let Some(c) = self.carried[k] {
                    let step = self.p.encoder_rejoin_rate * self.dt;
                    let v = c + (reading - c).clamp(-step, step);
                    if (reading - v).abs() <= step {
                        self.carried[k] = None;
                    } else {
                        self.carried[k] = Some(v);
                        s.encoders[k] = v;
                        any = true;
                    }
                }
            }
            self.raw[k] = reading;
            if self.still[k] >= window {
                let from = self.carried[k].unwrap_or(reading);
                let v = from + rate * self.dt;
                self.carried[k] = Some(v);
                s.encoders[k] = v;
                any = true;
            }
        }
        self.stuck_ticks += u64::from(any);
        any
    }

    /// `s` with every reading outside its range replaced by the last believable one (or a
    /// neutral value before any); `true` if any was.
    pub fn filter(&mut self, s: &SensorFrame, motor: &MotorCommand) -> (SensorFrame, bool) {
        let mut out = *s;
        let carried = self.unstick(&mut out, motor);
        let prev = self.last.unwrap_or(SensorFrame {
            t: s.t,
            encoders: [0.0; 3],
            gyro_rate: 0.0,
            inclination: 0.0,
            force: [0.0; 2],
            gps_speed: 0.0,
            gps_time: -1.0,
            gps_fresh: false,
        });
        let mut bad = false;
        let mut keep = |v: &mut f64, last: f64, limit: f64| {
            if !(v.is_finite() && v.abs() <= limit) {
                *v = last;
                bad = true;
            }
        };
        for k in 0..3 {
            keep(&mut out.encoders[k], prev.encoders[k], std::f64::consts::PI);
        }
        keep(&mut out.gyro_rate, prev.gyro_rate, self.p.max_gyro_rate);
        keep(
            &mut out.inclination,
            prev.inclination,
            std::f64::consts::FRAC_PI_2,
        );
        for k in 0..2 {
            keep(&mut out.force[k], prev.force[k], self.p.max_force_n);
        }
        keep(&mut out.gps_speed, prev.gps_speed, self.p.max_speed_mps);
        if bad || carried {
            self.rejected += 1;
        }
        if bad {
            out.gps_fresh = out.gps_fresh && out.gps_speed == s.gps_speed;
        }
        self.last = Some(out);
        (out, bad || carried)
    }
}

/// The watchdog as a block: the time and the command the link delivered (if any), to the
/// command in force and whether it holds the robot.
impl skibot_msgs::Block for Watchdog {
    type Input<'a> = (f64, Option<&'a LowerCommand>);
    type Output = (LowerCommand, bool);

    fn step(&mut self, (t, received): Self::Input<'_>) -> Self::Output {
        self.filter(t, received)
    }
}

/// The sensor guard as a block: the raw frame and the last motor command, to the frame the
/// controller reads and whether a reading was replaced.
impl skibot_msgs::Block for SensorGuard {
    type Input<'a> = (&'a SensorFrame, &'a MotorCommand);
    type Output = (SensorFrame, bool);

    fn step(&mut self, (raw, motor): Self::Input<'_>) -> Self::Output {
        self.filter(raw, motor)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_watchdog_holds_a_straight_line_until_commands_return() {
        let p = LowerParams::default();
        let mut w = Watchdog::new(&p);
        // commanded another stance than the fallback, so that holding the fallback shows
        let c = |seq| LowerCommand {
            t: 0.0,
            seq,
            curvature: 0.1,
            stance_height: p.fallback_stance_m + 0.05,
        };
        assert!(!w.filter(0.0, Some(&c(1))).1);
        // the same command for 0.15 s: still fresh enough
        assert!(!w.filter(0.15, Some(&c(1))).1);
        let (held, on) = w.filter(0.25, Some(&c(1)));
        // straightening from 0.1 1/m at 0.1 1/m per s: 0.1 s later, 0.09 1/m
        assert!(
            on && (held.curvature - 0.09).abs() < 1e-9 && held.stance_height == p.fallback_stance_m
        );
        let (held, _) = w.filter(1.5, Some(&c(1)));
        assert_eq!(held.curvature, 0.0);
        assert!(!w.filter(0.26, Some(&c(2))).1);
        assert!(w.filter(0.0, None).1);
    }

    /// A healthy reading: knees at 0.5 rad, 90 N on each ski, 3 m/s.
    fn frame() -> SensorFrame {
        SensorFrame {
            t: 0.0,
            encoders: [0.5, 0.5, 0.0],
            gyro_rate: 0.0,
            inclination: 0.0,
            force: [90.0, 90.0],
            gps_speed: 3.0,
            gps_time: 0.0,
            gps_fresh: true,
        }
    }

    #[test]
    fn readings_out_of_range_keep_the_last_believable_one() {
        let mut g = SensorGuard::new(&LowerParams::default(), 100.0, 1e-3);
        let still = MotorCommand::default();
        let mut s = SensorFrame {
            gyro_rate: 0.1,
            inclination: 0.05,
            ..frame()
        };
        assert!(!g.filter(&s, &still).1);
        s.gyro_rate = f64::NAN;
        s.force[1] = 1e9;
        s.encoders[0] = 7.0;
        let (f, bad) = g.filter(&s, &still);
        assert!(bad && f.gyro_rate == 0.1 && f.force[1] == 90.0 && f.encoders[0] == 0.5);
        assert_eq!(g.rejected, 1);
    }

    #[test]
    fn a_still_encoder_of_a_moving_joint_is_carried_on_at_the_commanded_rate() {
        let mut g = SensorGuard::new(&LowerParams::default(), 100.0, 1e-3);
        let s = frame();
        // the left knee commanded at 0.2 rad/s (20 rad/s at the motor), its reading still
        let moving = MotorCommand {
            velocity: [20.0, 0.0, 0.0],
            enable: true,
        };
        let mut last = 0.5;
        for k in 0..40 {
            let (f, flagged) = g.filter(&s, &moving);
            // 20 ticks still: from then on carried on, 0.2 mrad a tick
            assert_eq!(flagged, k >= 20, "tick {k}");
            if k > 20 {
                assert!((f.encoders[0] - last - 2e-4).abs() < 1e-12);
            }
            last = f.encoders[0];
            // the right knee, still and not commanded to move, is left alone
            assert_eq!(f.encoders[1], 0.5);
        }
        // the reading changes again: the carried value rejoins it at 0.25 mrad a tick
        let mut s2 = s;
        s2.encoders[0] = last + 0.001;
        let (f, flagged) = g.filter(&s2, &moving);
        assert!(flagged && (f.encoders[0] - last - 2.5e-4).abs() < 1e-12);
        let mut t = 0;
        loop {
            t += 1;
            s2.encoders[0] += 1e-5;
            let (f, flagged) = g.filter(&s2, &moving);
            if !flagged {
                assert_eq!(f.encoders[0], s2.encoders[0]);
                break;
            }
            assert!(t < 20, "never rejoined");
        }
    }
}
