//! Writing a default run's `run.mcap` from its log (the overhead a run with a log pays), and the
//! file's size as the bytes counter. Run: `cargo bench -p skibot-mcap --bench write`.

use skibot_mcap::{Fence, Scene};
use skibot_sim::{Scenario, Simulation};

fn main() {
    divan::main();
}

/// The default run's log, read back as a run's `log.csv` is.
fn default_log(s: &Scenario) -> (skibot_report::Log, skibot_world::Terrain) {
    let terrain = s
        .validate(std::path::Path::new("."), "default")
        .expect("default scenario is valid");
    let mut sim = Simulation::new(s, terrain.clone());
    let mut csv = Vec::new();
    sim.run(Some(&mut csv), |_| {}).expect("default run");
    let path = std::env::temp_dir().join(format!("skibot-mcap-bench-{}.csv", std::process::id()));
    std::fs::write(&path, &csv).expect("temporary log");
    let log = skibot_report::Log::read(&path).expect("log reads back");
    let _ = std::fs::remove_file(&path);
    (log, terrain)
}

#[divan::bench(sample_count = 20, sample_size = 1)]
fn default_run(bencher: divan::Bencher) {
    let s = Scenario::default();
    let (log, terrain) = default_log(&s);
    let fences: Vec<Fence> = s
        .course
        .gates
        .iter()
        .map(|g| Fence {
            x: g.x_m,
            y: g.y_m,
            blue: g.color == skibot_world::GateColor::Blue,
        })
        .collect();
    let ground = |x: f64, y: f64| terrain.height(x, y);
    let scene = Scene {
        fences: &fences,
        fence: [s.course.gate_width_m, s.course.gate_height_m],
        ski_length: s.ski.length_m,
        torso_length: s.robot.torso_length_m,
        extent: terrain.extent,
        ground: &ground,
        every_s: 1.0 / s.rates.navigation_hz,
    };
    let write = || {
        let mut out = std::io::Cursor::new(Vec::new());
        skibot_mcap::write(&mut out, &log, &scene, &[]).expect("writes");
        out.into_inner()
    };
    let size = write().len();
    bencher
        .counter(divan::counter::BytesCount::new(size))
        .bench_local(write);
}
