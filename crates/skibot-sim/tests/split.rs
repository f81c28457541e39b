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
    let (log, summary, _) = split_run_report(s, key);
    (log, summary)
}

fn split_run_report(
    s: &Scenario,
    key: Option<Key>,
) -> (Vec<u8>, skibot_sim::Summary, skibot_sim::split::ServeReport) {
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
    (out.0, out.1, report)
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

/// With vision the detector runs in the upper level's process on the images sent over the
/// link: the run logs what the in-process run logs (perception included), through a camera
/// blackout too, where no image is sent (perception's range set apart from the size filter's
/// largest distance, so that what each side reports for "nothing seen" is checked).
#[test]
fn vision_runs_in_the_upper_level_on_the_images_it_is_sent() {
    let s = Scenario::from_toml(
        "[perception]\nsource = \"vision\"\nrange_m = 17.0\n[sim]\nduration_s = 20.0\n\
         [faults]\ncamera_blackout = [[3.0, 4.0]]\n",
        "vision-split",
    )
    .unwrap();
    let (local, ls) = log_of(&s, None);
    let key = Key::new(b"a key for this test only").unwrap();
    let (split, ss, report) = split_run_report(&s, Some(key));
    assert_eq!(ls.gates_passed, ss.gates_passed);
    assert!(ss.gates_passed >= 4, "{ss:?}");
    assert!(split == local, "the split vision run's log differs");
    // every step but the blackout's 30 had its image perceived in the upper level
    let blind = (report.steps - report.frames) as i64;
    assert!((blind - 30).abs() <= 1, "{report:?}");
    let udp = ss.udp.expect("a split run reports its link");
    // each image is about a hundred parts
    assert!(udp.sent > 90 * report.frames, "{udp:?}");
    assert_eq!((udp.timeouts, udp.forged, udp.malformed), (0, 0, 0));
    assert_eq!(
        (report.link.malformed, report.link.forged),
        (0, 0),
        "{report:?}"
    );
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
                    let out = upper.step(&input, None).unwrap();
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

/// A simulation of `s` held to the wall clock with an asynchronous upper level in a thread,
/// over loopback, and that thread.
fn asynchronous_split(
    s: &Scenario,
) -> (
    Simulation,
    std::thread::JoinHandle<Result<skibot_sim::split::ServeReport, skibot_sim::split::SplitError>>,
) {
    let terrain = s.validate(Path::new("."), "split").expect("valid");
    let ep = RemoteUpper::bind("127.0.0.1:0".parse().unwrap(), None).unwrap();
    let addr = ep.local_addr().unwrap();
    let upper_s = s.clone();
    let upper = std::thread::spawn(move || serve(addr, None, &upper_s, SplitParams::default()));
    let params = SplitParams {
        asynchronous: true,
        ..Default::default()
    };
    let remote = RemoteUpper::accept(ep, s, params).expect("the upper says hello");
    let mut sim = Simulation::new(s, terrain);
    sim.set_upper(Box::new(remote));
    sim.set_realtime();
    (sim, upper)
}

/// Asynchronous under real time: the lower level never waits; each upper step takes the
/// newest answer that has come back, so the commands come one step late (or later), none is
/// applied twice, and the run goes on as a real robot's would.
#[test]
fn an_asynchronous_split_run_takes_each_answer_once_and_never_waits() {
    let mut s = Scenario::default();
    s.sim.duration_s = 2.0;
    let (mut sim, upper) = asynchronous_split(&s);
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

/// Asynchronous with vision: the camera's images are rendered and sent from a thread of the
/// lower level's process, the detector runs in the upper level's, and the steps are answered
/// with what the upper level saw (the gates ahead are seen).
#[test]
fn an_asynchronous_vision_run_renders_and_sends_off_the_loop() {
    let mut s = Scenario::from_toml("[perception]\nsource = \"vision\"\n", "vision").unwrap();
    s.sim.duration_s = 2.0;
    let (mut sim, upper) = asynchronous_split(&s);
    let mut seen = 0;
    let summary = sim
        .run_observed(
            None::<&mut Vec<u8>>,
            |_| {},
            |_, _, _| Ok(()),
            |r| seen += usize::from(r.perception.count > 0),
        )
        .expect("runs");
    let report = upper.join().unwrap().expect("serves to the end");
    let steps = (2.0 * s.rates.navigation_hz).round() as u64;
    // (a loaded machine may drop a step's image when the thread is behind: a quarter allowed)
    assert!(
        report.frames >= steps * 3 / 4 && report.steps >= steps * 3 / 4,
        "{report:?}"
    );
    let udp = summary.udp.expect("a split run reports its link");
    assert_eq!((udp.timeouts, udp.malformed), (0, 0), "{udp:?}");
    // about a hundred parts an image, all counted
    assert!(udp.sent > 90 * report.frames, "{udp:?}");
    // the gates were seen for most of the run (ticks whose perception has gates)
    assert!(seen > 1000, "gates seen on {seen} ticks of 2000");
    assert_ne!(summary.outcome, Outcome::Fell);
}

/// A lower level written here, to the documented layout: it sends an image's parts but one,
/// and the upper level asks for that one (`Missing`) before it answers; a part that does not
/// fit the camera is counted as malformed.
#[test]
fn an_image_with_a_lost_part_is_asked_for_again() {
    use skibot_link::MAX_PAYLOAD;
    use skibot_sim::split::PART_BYTES;
    let s = Scenario::from_toml("[perception]\nsource = \"vision\"\n", "vision").unwrap();
    let mut ep = Endpoint::bind("127.0.0.1:0".parse().unwrap(), None).unwrap();
    let addr = ep.local_addr().unwrap();
    let upper_s = s.clone();
    let upper = std::thread::spawn(move || serve(addr, None, &upper_s, SplitParams::default()));
    let hello = skibot_sim::split::Hello {
        protocol: skibot_sim::split::PROTOCOL,
        scenario: skibot_link::digest(s.to_toml().as_bytes()),
    };
    let r = ep.recv(Duration::from_secs(10), None).unwrap().unwrap();
    assert_eq!(r.header.kind, Kind::Hello);
    let peer = r.from;
    ep.send(peer, Kind::Hello, 0, &hello).unwrap();
    let (w, h) = (s.camera.width, s.camera.height);
    let bytes: Vec<u8> = (0..w * h * 3).map(|i| (i % 253) as u8).collect();
    let count = bytes.len().div_ceil(PART_BYTES);
    let part = |k: usize| {
        let mut p = Vec::with_capacity(MAX_PAYLOAD);
        p.extend_from_slice(&(w as u16).to_le_bytes());
        p.extend_from_slice(&(h as u16).to_le_bytes());
        p.extend_from_slice(&(k as u32).to_le_bytes());
        p.extend_from_slice(&(count as u32).to_le_bytes());
        p.extend_from_slice(&bytes[k * PART_BYTES..((k + 1) * PART_BYTES).min(bytes.len())]);
        p
    };
    let lost = 17;
    for k in (0..count).filter(|k| *k != lost) {
        ep.send_payload_bytes(peer, Kind::Image, 1, &part(k))
            .unwrap();
    }
    // a part of another camera's size
    let mut odd = part(3);
    odd[0] ^= 1;
    ep.send_payload_bytes(peer, Kind::Image, 1, &odd).unwrap();
    let input = UpperInput {
        seq: 1,
        frame: true,
        ..Default::default()
    };
    ep.send(peer, Kind::Input, 1, &input).unwrap();
    let r = ep
        .recv(Duration::from_secs(10), Some(peer))
        .unwrap()
        .unwrap();
    assert_eq!((r.header.kind, r.header.seq), (Kind::Missing, 1));
    let bits = ep.payload_bytes(&r).to_vec();
    assert_eq!(bits.len(), count.div_ceil(8));
    let asked: Vec<usize> = (0..count)
        .filter(|k| bits[k / 8] & (1 << (k % 8)) != 0)
        .collect();
    assert_eq!(asked, vec![lost]);
    ep.send_payload_bytes(peer, Kind::Image, 1, &part(lost))
        .unwrap();
    ep.send(peer, Kind::Input, 1, &input).unwrap();
    let r = ep
        .recv(Duration::from_secs(10), Some(peer))
        .unwrap()
        .unwrap();
    assert_eq!((r.header.kind, r.header.seq), (Kind::Output, 1));
    ep.send(peer, Kind::Bye, 0, &()).unwrap();
    let report = upper.join().unwrap().unwrap();
    assert_eq!((report.steps, report.frames, report.missing), (1, 1, 1));
    assert_eq!(report.link.malformed, 1, "{report:?}");
}
