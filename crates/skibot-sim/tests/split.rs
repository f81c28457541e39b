//! The upper level in another thread over the UDP link on loopback, in lock-step: the run logs
//! what the in-process run logs, byte for byte; and forged, replayed and oversized frames sent
//! at the lower level are dropped and counted.

use std::path::Path;
use std::time::Duration;

use skibot_link::{Endpoint, Key, Kind};
use skibot_sim::split::{serve, RemoteUpper, SplitParams};
use skibot_sim::upper::{UpperInput, UpperLevel};
use skibot_sim::{Outcome, Scenario, Simulation};

fn log_of(s: &Scenario, remote: Option<RemoteUpper>) -> (Vec<u8>, skibot_sim::Summary) {
    let terrain = s.validate(Path::new("."), "split").expect("valid");
    let mut sim = Simulation::new(s, terrain);
    if let Some(r) = remote {
        sim.set_upper(Box::new(r));
    }
    let mut log = Vec::new();
    let summary = sim.run(Some(&mut log), |_| {}).expect("runs");
    (log, summary)
}

fn split_run(s: &Scenario, key: Option<Key>) -> (Vec<u8>, skibot_sim::Summary) {
    let ep = RemoteUpper::bind("127.0.0.1:0".parse().unwrap(), key.clone()).unwrap();
    let addr = ep.local_addr().unwrap();
    let upper_s = s.clone();
    let upper = std::thread::spawn(move || serve(addr, key, &upper_s, SplitParams::default()));
    let remote = RemoteUpper::accept(ep, s, SplitParams::default()).expect("the upper says hello");
    let out = log_of(s, Some(remote));
    let report = upper
        .join()
        .unwrap()
        .expect("the upper level serves to the end");
    assert!(report.steps > 500, "{report:?}");
    out
}

#[test]
fn a_split_run_logs_what_the_in_process_run_logs() {
    let s = Scenario::default();
    let (local, ls) = log_of(&s, None);
    let key = Key::new(b"a key for this test only").unwrap();
    for k in [None, Some(key)] {
        let (split, ss) = split_run(&s, k);
        assert_eq!(ss.outcome, Outcome::Finished);
        assert_eq!(ls.gates_passed, ss.gates_passed);
        assert!(split == local, "the split run's log differs");
        let udp = ss.udp.expect("a split run reports its link");
        assert_eq!(udp.timeouts, 0);
        assert!(udp.received > 500 && udp.forged == 0, "{udp:?}");
    }
}

#[test]
fn the_programme_runs_split_too() {
    let s = Scenario::preset("carving").unwrap();
    let (local, _) = log_of(&s, None);
    let (split, _) = split_run(&s, None);
    assert!(split == local);
}

#[test]
fn forged_oversized_and_malformed_frames_are_dropped_and_counted() {
    let key = Key::new(b"the lower level's own key").unwrap();
    let s = Scenario::default();
    let ep = RemoteUpper::bind("127.0.0.1:0".parse().unwrap(), Some(key.clone())).unwrap();
    let addr = ep.local_addr().unwrap();
    let upper_s = s.clone();
    let k2 = key.clone();
    let upper = std::thread::spawn(move || serve(addr, Some(k2), &upper_s, SplitParams::default()));
    let remote = RemoteUpper::accept(ep, &s, SplitParams::default()).unwrap();
    // an attacker on the same host, once the levels are linked: a wrong key, no key, too
    // large, cut short (waiting in the lower level's socket as the run starts)
    let attacker = std::thread::spawn(move || {
        let wrong = Key::new(b"not the right key!!").unwrap();
        let mut wrong = Endpoint::bind("127.0.0.1:0".parse().unwrap(), Some(wrong)).unwrap();
        let mut plain = Endpoint::bind("127.0.0.1:0".parse().unwrap(), None).unwrap();
        for seq in 0..20 {
            let input = UpperInput::default();
            wrong.send(addr, Kind::Output, seq, &input).unwrap();
            plain.send(addr, Kind::Output, seq, &input).unwrap();
            plain.send_raw(addr, &vec![0u8; 3000]).unwrap();
            plain.send_raw(addr, b"SKBT\x01\x03").unwrap();
        }
    });
    attacker.join().unwrap();
    let (log, summary) = log_of(&s, Some(remote));
    upper.join().unwrap().unwrap();
    let udp = summary.udp.unwrap();
    assert_eq!(summary.outcome, Outcome::Finished);
    assert_eq!(udp.forged, 40, "{udp:?}");
    assert_eq!(udp.oversized, 20, "{udp:?}");
    assert_eq!(udp.malformed, 20, "{udp:?}");
    assert_eq!(udp.timeouts, 0, "{udp:?}");
    // and the run is the one it would have been
    assert!(log == log_of(&s, None).0);
}

#[test]
fn replayed_answers_are_dropped_and_counted() {
    let s = Scenario::default();
    let ep = RemoteUpper::bind("127.0.0.1:0".parse().unwrap(), None).unwrap();
    let addr = ep.local_addr().unwrap();
    // an upper level that sends its previous answer again before each new one
    let upper_s = s.clone();
    let fake = std::thread::spawn(move || {
        let mut ep = Endpoint::bind("127.0.0.1:0".parse().unwrap(), None).unwrap();
        let hello = skibot_sim::split::Hello {
            protocol: skibot_sim::split::PROTOCOL,
            scenario: skibot_link::digest(upper_s.to_toml().as_bytes()),
        };
        ep.send(addr, Kind::Hello, 0, &hello).unwrap();
        let model = skibot_model::RobotModel::new(&upper_s.robot, &upper_s.ski, &upper_s.motor);
        let mut upper = skibot_sim::upper::LocalUpper::new(&upper_s, &model);
        let mut previous = None;
        let mut replays = 0;
        while let Some(r) = ep.recv(Duration::from_secs(5), Some(addr)).unwrap() {
            match r.header.kind {
                Kind::Input => {
                    let input: UpperInput = ep.payload(&r).unwrap();
                    let out = upper.step(&input).unwrap();
                    if let Some((seq, old)) = previous {
                        ep.send(addr, Kind::Output, seq, &old).unwrap();
                        replays += 1;
                    }
                    ep.send(addr, Kind::Output, input.seq, &out).unwrap();
                    previous = Some((input.seq, out));
                }
                Kind::Bye => {
                    ep.send(addr, Kind::Final, 0, &Vec::<skibot_nav::Landmark>::new())
                        .unwrap();
                    break;
                }
                _ => {}
            }
        }
        replays
    });
    let remote = RemoteUpper::accept(ep, &s, SplitParams::default()).unwrap();
    let (log, summary) = log_of(&s, Some(remote));
    let replays = fake.join().unwrap();
    let udp = summary.udp.unwrap();
    assert!(replays > 500);
    assert_eq!(udp.replayed, replays, "{udp:?}");
    assert!(log == log_of(&s, None).0);
}

/// Asynchronous under real time: the lower level never waits; each upper step takes the
/// newest answer that has come back, so the commands come one step late (or later), none is
/// applied twice, and the run goes on as a real robot's would.
#[test]
fn an_asynchronous_split_run_takes_each_answer_once_and_never_waits() {
    let mut s = Scenario::default();
    s.sim.duration_s = 2.0;
    let terrain = s.validate(Path::new("."), "split").expect("valid");
    let ep = RemoteUpper::bind("127.0.0.1:0".parse().unwrap(), None).unwrap();
    let addr = ep.local_addr().unwrap();
    let upper_s = s.clone();
    let upper = std::thread::spawn(move || serve(addr, None, &upper_s, SplitParams::default()));
    let params = SplitParams {
        asynchronous: true,
        ..Default::default()
    };
    let remote = RemoteUpper::accept(ep, &s, params).expect("the upper says hello");
    let mut sim = Simulation::new(&s, terrain);
    sim.set_upper(Box::new(remote));
    sim.set_realtime();
    let mut log = Vec::new();
    let summary = sim.run(Some(&mut log), |_| {}).expect("runs");
    let report = upper.join().unwrap().expect("serves to the end");
    let steps = (2.0 * s.rates.navigation_hz).round() as u64;
    // every input answered once; the first step has no answer yet, and none is taken twice
    assert!(
        report.steps >= steps - 2 && report.repeated == 0,
        "{report:?}"
    );
    let sent = summary.link.sent;
    assert!(
        sent < steps && sent >= steps - 4,
        "{sent} commands of {steps} steps"
    );
    let udp = summary.udp.expect("a split run reports its link");
    assert_eq!(
        udp.timeouts, 0,
        "it never waits, so it never times out: {udp:?}"
    );
    assert_ne!(summary.outcome, Outcome::Fell);
    // the watchdog held the robot only until the first answer came
    assert!(summary.watchdog_held_s < 0.2, "{}", summary.watchdog_held_s);
}
