//! Fault injection from the scenario (`[link]`, `[faults]`): the link between the two levels
//! losing, duplicating, reordering and delaying commands, and windows of time in which a GPS,
//! the camera, the upper level or an encoder fails, or the robot is pushed. The same code runs
//! in-process and in sweeps; with the defaults nothing is injected and a run is bit-identical
//! to one without this module.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use skibot_model::Checker;
use skibot_msgs::LowerCommand;

/// The link carrying commands from the upper level to the lower level (`[link]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LinkParams {
    /// Share of commands lost (0).
    pub loss: f64,
    /// Share of commands delivered twice (0).
    pub duplicate: f64,
    /// Share of commands held back one upper-level period, so that they arrive after the next
    /// (0).
    pub reorder: f64,
    /// Delay of every command, ms (0).
    pub latency_ms: f64,
    /// Extra delay, uniform between 0 and this, ms (0).
    pub jitter_ms: f64,
    /// The shared secret of the UDP link between the levels (`skibot lower`, `skibot upper`,
    /// `run --split`): a file of at least 16 bytes, relative to the scenario file's folder; every
    /// frame then carries an HMAC-SHA256 tag and may cross a network. Empty (the default): no
    /// key, and the link binds to loopback only.
    pub key_file: String,
}

impl Default for LinkParams {
    fn default() -> Self {
        Self {
            loss: 0.0,
            duplicate: 0.0,
            reorder: 0.0,
            latency_ms: 0.0,
            jitter_ms: 0.0,
            key_file: String::new(),
        }
    }
}

impl LinkParams {
    /// Checks every field.
    pub fn check(&self, c: &mut Checker) {
        c.within("link.loss", self.loss, 0.0, 1.0);
        c.within("link.duplicate", self.duplicate, 0.0, 1.0);
        c.within("link.reorder", self.reorder, 0.0, 1.0);
        c.within("link.latency_ms", self.latency_ms, 0.0, 1000.0);
        c.within("link.jitter_ms", self.jitter_ms, 0.0, 1000.0);
    }

    fn active(&self) -> bool {
        *self != Self::default()
    }
}

/// Windows of failure, each `[start_s, end_s]` (`[faults]`).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FaultParams {
    /// The GPS gives no fix: the last speed stays, its age grows.
    pub gps_outage: Vec<[f64; 2]>,
    /// The camera sees nothing (vision and geometric perception alike).
    pub camera_blackout: Vec<[f64; 2]>,
    /// The upper level sends no command.
    pub upper_silent: Vec<[f64; 2]>,
    /// The left knee's encoder keeps the reading it had when the window opened.
    pub encoder_stuck: Vec<[f64; 2]>,
    /// A lateral push at the pelvis: `[start_s, end_s, newtons]` (positive to the left).
    pub force_spike: Vec<[f64; 3]>,
    /// The left ski's force sensor reads this much more: `[start_s, end_s, newtons]`.
    pub force_sensor_spike: Vec<[f64; 3]>,
}

impl FaultParams {
    /// Checks every window.
    pub fn check(&self, c: &mut Checker) {
        for (name, list) in [
            ("gps_outage", &self.gps_outage),
            ("camera_blackout", &self.camera_blackout),
            ("upper_silent", &self.upper_silent),
            ("encoder_stuck", &self.encoder_stuck),
        ] {
            if list.len() > 64 {
                c.fail(&format!("faults.{name}"), list.len(), "at most 64 windows");
            }
            for (i, w) in list.iter().enumerate() {
                window(c, &format!("faults.{name}[{i}]"), w[0], w[1]);
            }
        }
        for (name, list) in [
            ("force_spike", &self.force_spike),
            ("force_sensor_spike", &self.force_sensor_spike),
        ] {
            if list.len() > 64 {
                c.fail(&format!("faults.{name}"), list.len(), "at most 64 windows");
            }
            for (i, w) in list.iter().enumerate() {
                let f = format!("faults.{name}[{i}]");
                window(c, &f, w[0], w[1]);
                c.within(&format!("{f}[2]"), w[2], -1e6, 1e6);
            }
        }
    }
}

fn window(c: &mut Checker, field: &str, start: f64, end: f64) {
    c.within(&format!("{field}[0]"), start, 0.0, 1e6);
    c.within(&format!("{field}[1]"), end, 0.0, 1e6);
    if start.is_finite() && end.is_finite() && end < start {
        c.fail(
            field,
            format!("[{start}, {end}]"),
            "must be [start_s, end_s] with end >= start",
        );
    }
}

/// Whether `t` lies in one of the windows.
pub fn within(windows: &[[f64; 2]], t: f64) -> bool {
    windows.iter().any(|w| t >= w[0] && t < w[1])
}

/// The push at `t`, N: the sum of the spikes open at `t`.
pub fn push(spikes: &[[f64; 3]], t: f64) -> f64 {
    spikes
        .iter()
        .filter(|w| t >= w[0] && t < w[1])
        .map(|w| w[2])
        .sum()
}

/// Commands in flight on the link, at most this many.
const IN_FLIGHT: usize = 64;

/// The link from the upper level to the lower level: what is sent arrives (or not) some ticks
/// later. A fixed ring of slots: sending and delivering allocate nothing.
#[derive(Debug, Clone)]
pub struct Link {
    p: LinkParams,
    active: bool,
    rng: ChaCha8Rng,
    /// Commands in flight and the tick each arrives at.
    slots: [Option<(u64, LowerCommand)>; IN_FLIGHT],
    /// The newest command delivered.
    delivered: Option<LowerCommand>,
    /// Commands lost (by `loss` or a full link), duplicated, held back.
    pub counts: LinkCounts,
}

/// What the link did.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct LinkCounts {
    /// Commands sent.
    pub sent: u64,
    /// Commands lost.
    pub lost: u64,
    /// Commands delivered twice.
    pub duplicated: u64,
    /// Commands held back a period.
    pub reordered: u64,
    /// Deliveries the lower level refused as stale (a sequence number not newer than the last).
    pub stale: u64,
}

impl Link {
    /// A link with its own random stream from the scenario's seed.
    pub fn new(p: &LinkParams, seed: u64) -> Self {
        Self {
            p: p.clone(),
            active: p.active(),
            rng: ChaCha8Rng::seed_from_u64(seed ^ 0x11_4B00_0000_0009),
            slots: [None; IN_FLIGHT],
            delivered: None,
            counts: LinkCounts::default(),
        }
    }

    /// Sends `cmd` at `tick`; `dt` is the control tick, `period_ticks` the upper level's.
    pub fn send(&mut self, cmd: LowerCommand, tick: u64, dt: f64, period_ticks: u64) {
        self.counts.sent += 1;
        if !self.active {
            self.delivered = Some(cmd);
            return;
        }
        if self.rng.random::<f64>() < self.p.loss {
            self.counts.lost += 1;
            return;
        }
        let ms = self.p.latency_ms + self.p.jitter_ms * self.rng.random::<f64>();
        let mut at = tick + (ms * 1e-3 / dt).round() as u64;
        if self.rng.random::<f64>() < self.p.reorder {
            at += period_ticks + 1;
            self.counts.reordered += 1;
        }
        self.put(at, cmd);
        if self.rng.random::<f64>() < self.p.duplicate {
            self.counts.duplicated += 1;
            self.put(at + 1, cmd);
        }
    }

    fn put(&mut self, at: u64, cmd: LowerCommand) {
        match self.slots.iter_mut().find(|s| s.is_none()) {
            Some(s) => *s = Some((at, cmd)),
            None => self.counts.lost += 1,
        }
    }

    /// The newest command the lower level holds at `tick`: deliveries due by then are taken,
    /// and one whose sequence number is not newer than the held one's is refused as stale.
    pub fn receive(&mut self, tick: u64) -> Option<LowerCommand> {
        if self.active {
            for s in self.slots.iter_mut() {
                if let Some((at, cmd)) = *s {
                    if at <= tick {
                        *s = None;
                        match self.delivered {
                            Some(d) if d.seq >= cmd.seq => self.counts.stale += 1,
                            _ => self.delivered = Some(cmd),
                        }
                    }
                }
            }
        }
        self.delivered
    }
}

/// The link's delivery side as a block of the schedule: the tick, to the newest command the
/// lower level holds (the upper level's stage puts commands in with [`Link::send`]).
impl skibot_msgs::Block for Link {
    type Input<'a> = u64;
    type Output = Option<LowerCommand>;

    fn step(&mut self, tick: Self::Input<'_>) -> Self::Output {
        self.receive(tick)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cmd(seq: u32) -> LowerCommand {
        LowerCommand {
            t: seq as f64,
            seq,
            curvature: 0.0,
            stance_height: 0.3,
        }
    }

    #[test]
    fn a_perfect_link_delivers_at_once_and_a_lossy_one_loses_its_share() {
        let mut l = Link::new(&LinkParams::default(), 1);
        l.send(cmd(1), 0, 1e-3, 33);
        assert_eq!(l.receive(0).map(|c| c.seq), Some(1));
        let p = LinkParams {
            loss: 0.3,
            ..Default::default()
        };
        let mut l = Link::new(&p, 2);
        for k in 0..10_000u32 {
            l.send(cmd(k + 1), k as u64 * 33, 1e-3, 33);
            l.receive(k as u64 * 33);
        }
        let share = l.counts.lost as f64 / l.counts.sent as f64;
        assert!((share - 0.3).abs() < 0.02, "{share}");
    }

    #[test]
    fn late_duplicated_and_reordered_commands_never_go_back_in_sequence() {
        let p = LinkParams {
            duplicate: 0.5,
            reorder: 0.3,
            latency_ms: 50.0,
            jitter_ms: 40.0,
            ..Default::default()
        };
        let mut l = Link::new(&p, 3);
        let mut last = 0;
        let mut first_seen = None;
        for tick in 0..20_000u64 {
            if tick % 33 == 0 {
                l.send(cmd((tick / 33 + 1) as u32), tick, 1e-3, 33);
            }
            if let Some(c) = l.receive(tick) {
                assert!(c.seq >= last);
                last = c.seq;
                first_seen.get_or_insert(tick);
            }
        }
        // nothing arrives before the latency
        assert!(first_seen.unwrap() >= 50);
        assert!(l.counts.stale > 0 && l.counts.duplicated > 0 && l.counts.reordered > 0);
    }

    #[test]
    fn windows_and_pushes() {
        assert!(within(&[[1.0, 2.0]], 1.5) && !within(&[[1.0, 2.0]], 2.0));
        assert_eq!(push(&[[1.0, 2.0, 50.0], [1.5, 3.0, -20.0]], 1.7), 30.0);
        let mut c = Checker::default();
        FaultParams {
            gps_outage: vec![[3.0, 1.0]],
            ..Default::default()
        }
        .check(&mut c);
        assert_eq!(c.errors().len(), 1);
    }
}
