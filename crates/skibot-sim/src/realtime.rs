//! Real-time pacing: a run held to the wall clock, the lower level at `rates.control_hz` and the
//! upper level at `rates.navigation_hz` (vision included), with the deadline statistics of each
//! level. Each tick must finish before the next tick's start on the wall clock; a tick that
//! ends later misses its deadline. The lateness of each tick's start against its schedule is
//! its jitter.

use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

/// Bins of the jitter histogram, 1 us each; beyond the last, the last.
const BINS: usize = 20_000;

/// The deadline statistics of one level.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Deadlines {
    /// Ticks of this level.
    pub ticks: u64,
    /// Ticks whose work ended after their deadline: the next control tick's start for the
    /// lower level, the next upper-level step's for the upper level.
    pub misses: u64,
    /// Lateness of the tick's start against its schedule, us: median, 99th percentile, largest.
    pub jitter_us: [f64; 3],
    /// Work of a tick, us: median, 99th percentile, largest.
    pub work_us: [f64; 3],
}

/// Both levels' statistics (`summary.json`'s `realtime`).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct RealtimeReport {
    /// The lower level: plant, sensors and stability control at `rates.control_hz`.
    pub lower: Deadlines,
    /// The upper level: perception (vision) and navigation at `rates.navigation_hz`.
    pub upper: Deadlines,
}

#[derive(Debug, Clone)]
struct Histogram {
    bins: Vec<u32>,
    n: u64,
    max: f64,
    misses: u64,
}

impl Histogram {
    fn new() -> Self {
        Self {
            bins: vec![0; BINS],
            n: 0,
            max: 0.0,
            misses: 0,
        }
    }

    fn add(&mut self, us: f64) {
        let i = (us.max(0.0) as usize).min(BINS - 1);
        self.bins[i] += 1;
        self.n += 1;
        self.max = self.max.max(us);
    }

    fn quantile(&self, q: f64) -> f64 {
        let want = (q * self.n as f64).ceil().max(1.0) as u64;
        let mut acc = 0u64;
        for (i, c) in self.bins.iter().enumerate() {
            acc += *c as u64;
            if acc >= want {
                return i as f64;
            }
        }
        (BINS - 1) as f64
    }
}

/// Holds a run to the wall clock.
#[derive(Debug, Clone)]
pub struct Pacer {
    dt: f64,
    upper_period: f64,
    start: Option<Instant>,
    jitter: [Histogram; 2],
    work: [Histogram; 2],
}

impl Pacer {
    /// A pacer for ticks of `dt` seconds and upper-level steps every `upper_period` seconds
    /// (buffers grown here, not in the loop).
    pub fn new(dt: f64, upper_period: f64) -> Self {
        Self {
            dt,
            upper_period,
            start: None,
            jitter: [Histogram::new(), Histogram::new()],
            work: [Histogram::new(), Histogram::new()],
        }
    }

    fn due(&self, tick: u64) -> Instant {
        let start = self.start.unwrap_or_else(Instant::now);
        start + Duration::from_secs_f64(tick as f64 * self.dt)
    }

    /// Waits for tick `tick`'s start (sleeping, then spinning the last 200 us) and returns the
    /// instant its work starts.
    pub fn wait(&mut self, tick: u64) -> Instant {
        let start = *self.start.get_or_insert_with(Instant::now);
        let due = start + Duration::from_secs_f64(tick as f64 * self.dt);
        loop {
            let now = Instant::now();
            if now >= due {
                return now;
            }
            let left = due - now;
            if left > Duration::from_micros(200) {
                std::thread::sleep(left - Duration::from_micros(200));
            } else {
                std::hint::spin_loop();
            }
        }
    }

    /// Records tick `tick`, started at `began` and done now; `upper` when the upper level ran
    /// in it.
    pub fn record(&mut self, tick: u64, began: Instant, upper: bool) {
        let done = Instant::now();
        let due = self.due(tick);
        let next = self.due(tick + 1);
        let late = began.saturating_duration_since(due).as_secs_f64() * 1e6;
        let work = done.saturating_duration_since(began).as_secs_f64() * 1e6;
        self.jitter[0].add(late);
        self.work[0].add(work);
        self.jitter[0].misses += u64::from(done > next);
        if upper {
            // in one process the upper level's work is done inside a control tick: its deadline
            // is its next step
            let upper_next = due + Duration::from_secs_f64(self.upper_period);
            self.jitter[1].add(late);
            self.work[1].add(work);
            self.jitter[1].misses += u64::from(done > upper_next);
        }
    }

    /// The statistics so far.
    pub fn report(&self) -> RealtimeReport {
        let level = |k: usize| Deadlines {
            ticks: self.jitter[k].n,
            misses: self.jitter[k].misses,
            jitter_us: [
                self.jitter[k].quantile(0.5),
                self.jitter[k].quantile(0.99),
                self.jitter[k].max,
            ],
            work_us: [
                self.work[k].quantile(0.5),
                self.work[k].quantile(0.99),
                self.work[k].max,
            ],
        };
        RealtimeReport {
            lower: level(0),
            upper: level(1),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_of_the_histogram() {
        let mut h = Histogram::new();
        for us in 0..100 {
            h.add(us as f64);
        }
        assert_eq!(h.quantile(0.5), 49.0);
        assert_eq!(h.quantile(0.99), 98.0);
        assert_eq!(h.max, 99.0);
    }
}
