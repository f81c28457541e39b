//! The declared schedule (`skibot_sim::schedule`) against what a run does: the upper level's
//! steps, perception's reports and the GPS fixes come at the rates the schedule declares, for
//! the default rates and for others.

use std::path::Path;

use skibot_sim::{schedule, Scenario, Simulation};

fn counts(s: &Scenario, seconds: f64) -> (usize, usize, usize) {
    let terrain = s.validate(Path::new("."), "schedule").unwrap();
    let mut sim = Simulation::new(s, terrain);
    let ticks = (seconds * s.rates.control_hz).round() as usize;
    let (mut seq, mut perc, mut gps) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..ticks {
        let r = *sim.step().unwrap();
        seq.push(r.command.seq);
        perc.push(r.perception.t.to_bits());
        gps.push(r.sensor.gps_time.to_bits());
    }
    let distinct = |v: &mut Vec<u64>| {
        v.dedup();
        v.len()
    };
    let mut seq: Vec<u64> = seq.into_iter().map(u64::from).collect();
    (distinct(&mut seq), distinct(&mut perc), distinct(&mut gps))
}

#[test]
fn a_run_keeps_the_declared_rates() {
    for (control, nav, gps) in [(1000.0, 30.0, 4.0), (500.0, 20.0, 5.0), (1000.0, 50.0, 2.0)] {
        let mut s = Scenario::default();
        s.rates.control_hz = control;
        s.rates.navigation_hz = nav;
        s.sensors.gps_rate_hz = gps;
        let seconds = 3.0;
        let rate = |name: &str| {
            schedule::blocks(&s)
                .iter()
                .find(|b| b.name == name)
                .unwrap()
                .rate_hz
        };
        let (commands, reports, fixes) = counts(&s, seconds);
        // each count within one of rate x duration (the first step is at 0 s)
        for (what, n, hz) in [
            ("upper level", commands, rate("upper level")),
            ("perception", reports, rate("perception")),
            ("gps", fixes, rate("gps")),
        ] {
            let expect = hz * seconds;
            assert!(
                (n as f64 - expect).abs() <= 1.5,
                "{what} at {control}/{nav}/{gps} Hz: {n} in {seconds} s, schedule says {expect}"
            );
        }
    }
}
