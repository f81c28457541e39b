//! The hot loop allocates nothing: a counting allocator around whole ticks of plant, sensors,
//! controller, upper level and log row.

use std::alloc::{GlobalAlloc, Layout, System};
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// The counter is global: the tests take turns.
static TURN: std::sync::Mutex<()> = std::sync::Mutex::new(());

#[test]
fn ticks_do_not_allocate() {
    let _turn = TURN.lock().unwrap_or_else(|e| e.into_inner());
    let s = skibot_sim::Scenario::default();
    let terrain = s.validate(Path::new("."), "default").unwrap();
    let mut sim = skibot_sim::Simulation::new(&s, terrain);
    // a log sink with room reserved up front
    let mut log: Vec<u8> = Vec::with_capacity(64 << 20);
    skibot_sim::log::write_header(&mut log).unwrap();
    for _ in 0..500 {
        sim.step().unwrap();
    }
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    for _ in 0..5000 {
        let r = *sim.step().unwrap();
        // with the replay columns, as a run writes its rows
        let replay = sim.plant.evaluate_now(&r.truth.motor_torque).ok();
        skibot_sim::log::write_row(&mut log, &r, replay.as_ref()).unwrap();
    }
    let after = ALLOCATIONS.load(Ordering::Relaxed);
    assert_eq!(
        after - before,
        0,
        "5000 ticks allocated {} times",
        after - before
    );
    assert!(log.len() > 1_000_000);
}

#[test]
fn vision_ticks_do_not_allocate() {
    let _turn = TURN.lock().unwrap_or_else(|e| e.into_inner());
    // rendering, detecting and tracking at 30 Hz from the first tick, with kept frames rendered
    // too (their PNG encoding is the caller's)
    let s = skibot_sim::Scenario::from_toml(
        "[perception]\nsource = \"vision\"\n[render]\nannotate = true\n",
        "vision",
    )
    .unwrap();
    let terrain = s.validate(Path::new("."), "vision").unwrap();
    let mut sim = skibot_sim::Simulation::new(&s, terrain);
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    let mut frames = 0;
    for k in 0..6000 {
        sim.step().unwrap();
        if k % 500 == 0 {
            frames += sim.render_camera().map_or(0, |_| 1);
            frames += sim.render_chase().map_or(0, |_| 1);
        }
    }
    let after = ALLOCATIONS.load(Ordering::Relaxed);
    assert_eq!(frames, 24);
    assert_eq!(
        after - before,
        0,
        "6000 ticks with vision allocated {} times",
        after - before
    );
}
