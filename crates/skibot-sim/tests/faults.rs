//! Faults injected from the scenario (`[link]`, `[faults]`) and the lower level's answers to
//! them: the watchdog, the sensor range checks. Seeds 1000-1004, not tuned on.

use std::path::Path;

use skibot_sim::{Outcome, Scenario, Simulation, Summary};

fn run(extra: &str, seed: u64) -> (Summary, Vec<u8>) {
    let mut s = Scenario::from_toml(extra, "faults").expect("parses");
    s.seed = seed;
    let p = s.prepare(Path::new("."), "faults").expect("valid");
    let mut sim = Simulation::new(&p.scenario, p.terrain);
    let mut log = Vec::new();
    let summary = sim.run(Some(&mut log), |_| {}).expect("runs");
    (summary, log)
}

#[test]
fn a_silent_upper_level_is_held_safe_and_resumed() {
    for seed in 1000..1005 {
        let (s, _) = run("[faults]\nupper_silent = [[6.0, 8.0]]\n", seed);
        // held from 200 ms after the last command to the first new one: about 1.8 s
        assert!(
            (s.watchdog_held_s - 1.8).abs() < 0.05,
            "seed {seed}: held {}",
            s.watchdog_held_s
        );
        assert_ne!(s.outcome, Outcome::Fell, "seed {seed}");
        assert!(s.max_zmp_deviation_ratio < 1.0, "seed {seed}: a ski lifted");
    }
}

#[test]
fn a_lossy_late_link_keeps_the_default_course() {
    for seed in 1000..1005 {
        let (s, _) = run(
            "[link]\nloss = 0.3\nlatency_ms = 50.0\njitter_ms = 20.0\nduplicate = 0.1\nreorder = 0.1\n",
            seed,
        );
        assert_eq!(s.outcome, Outcome::Finished, "seed {seed}");
        assert_eq!(s.gates_passed, 4);
        let l = s.link;
        let lost = l.lost as f64 / l.sent as f64;
        assert!((0.2..0.4).contains(&lost), "seed {seed}: lost {lost}");
        assert!(l.duplicated > 0 && l.reordered > 0 && l.stale > 0, "{l:?}");
    }
}

#[test]
fn impossible_readings_are_refused_and_flagged() {
    let (s, log) = run("[faults]\nforce_sensor_spike = [[6.0, 6.5, 1e5]]\n", 1000);
    assert_eq!(s.sensor_rejections, 500);
    assert_eq!(s.outcome, Outcome::Finished);
    // the log flags the ticks (mode bit 64)
    let text = String::from_utf8(log).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let mode = header
        .iter()
        .position(|h| *h == "mode")
        .expect("a mode column");
    let flagged = lines
        .filter(|l| {
            l.split(',')
                .nth(mode)
                .and_then(|m| m.parse::<u32>().ok())
                .is_some_and(|m| m & 64 != 0)
        })
        .count();
    assert!(flagged > 0);
}

#[test]
fn without_faults_the_run_is_the_same_bit_for_bit() {
    // a perfect link and empty windows are the defaults; spelling them out changes nothing
    let (a, la) = run("", 1000);
    let (b, lb) = run(
        "[link]\nloss = 0.0\nlatency_ms = 0.0\n[faults]\ngps_outage = []\nforce_spike = []\n",
        1000,
    );
    assert_eq!(la, lb);
    assert_eq!(a.time_s, b.time_s);
}
