//! One 1 ms tick of plant plus controller on the default scenario, and the parts of it.
//! Run: `cargo bench -p skibot-sim --bench tick`.

use skibot_sim::{Scenario, Simulation};

fn main() {
    divan::main();
}

/// The default scenario, checked, and the terrain its check builds.
fn default_scenario() -> (Scenario, skibot_world::Terrain) {
    let s = Scenario::default();
    let terrain = s
        .validate(std::path::Path::new("."), "default")
        .expect("default scenario is valid");
    (s, terrain)
}

fn sim() -> Simulation {
    let (s, terrain) = default_scenario();
    let mut sim = Simulation::new(&s, terrain);
    // past the start, into the turns
    for _ in 0..2000 {
        sim.step().expect("default run does not diverge");
    }
    sim
}

/// A whole tick: sensors, upper level, low-level controller, plant (2 sub-steps), summary.
#[divan::bench(sample_count = 500, sample_size = 20)]
fn tick(bencher: divan::Bencher) {
    let mut s = sim();
    bencher.bench_local(|| s.step().map(|r| r.t).unwrap_or(f64::NAN));
}

/// The plant alone: one 1 ms tick under a fixed motor command.
#[divan::bench(sample_count = 500, sample_size = 20)]
fn plant(bencher: divan::Bencher) {
    let s = sim();
    let mut plant = s.plant.clone();
    let cmd = skibot_msgs::MotorCommand {
        velocity: [0.0; 3],
        enable: true,
    };
    bencher.bench_local(|| {
        let _ = plant.step(1e-3, &cmd);
        plant.state.c.x
    });
}

/// Building a run from a checked scenario: the terrain's bump grid is made by `validate`, so
/// this is the robot, its controllers, navigation and the schedule; navigation's turn-limit
/// table and the quickest line are remembered from the first iteration on, as in a sweep of one
/// course (see `turn_limits` and `quickest_line` for computing them).
#[divan::bench(sample_count = 50)]
fn new_run(bencher: divan::Bencher) {
    let (s, terrain) = default_scenario();
    bencher
        .with_inputs(|| terrain.clone())
        .bench_local_values(|t| Simulation::new(&s, t));
}

/// The table of the robot's tightest turn against speed (to `TURN_LIMITS_MAX_MPS`), from the
/// controller's margins, and its edge change's time against speed, computed afresh.
#[divan::bench(sample_count = 50)]
fn turn_limits(bencher: divan::Bencher) {
    let s = Scenario::default();
    bencher.bench_local(|| {
        skibot_sim::optimal::turn_limits(&s, skibot_sim::optimal::TURN_LIMITS_MAX_MPS)
    });
}

/// The quickest line through the default course (`skibot optimal`), computed afresh (its
/// turn-limit table remembered from the first iteration on).
#[divan::bench(sample_count = 20)]
fn quickest_line(bencher: divan::Bencher) {
    let (s, terrain) = default_scenario();
    bencher.bench_local(|| skibot_sim::optimal::optimal_line(&s, &terrain).map(|o| o.time_s));
}

/// Checking the default scenario and building its terrain (the bump grid: Perlin octaves
/// spread over the slope's grid).
#[divan::bench(sample_count = 20)]
fn validate(bencher: divan::Bencher) {
    let s = Scenario::default();
    bencher.bench_local(|| s.validate(std::path::Path::new("."), "default").is_ok());
}

/// A whole default run as `skibot run --no-log` makes it, on one thread: the run built from
/// the checked scenario (its terrain made by `validate` beforehand, the quickest line and the
/// turn-limit table remembered from the first iteration on, as in a sweep of one course), then
/// skied to the end with its summary, no log. The default run is 18.98 s long: its real-time
/// factor is 18.98 s over this time.
#[divan::bench(sample_count = 10)]
fn whole_run(bencher: divan::Bencher) {
    let (s, terrain) = default_scenario();
    bencher
        .with_inputs(|| terrain.clone())
        .bench_local_values(|t| {
            let mut sim = Simulation::new(&s, t);
            sim.run::<std::io::Sink>(None, |_| {})
                .map(|summary| summary.time_s)
                .unwrap_or(f64::NAN)
        });
}
