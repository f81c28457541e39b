//! Any bytes as a scenario file: read, resolved, validated and, when valid, a few ticks run;
//! an error, never a panic.
#![no_main]

use libfuzzer_sys::fuzz_target;
use skibot_sim::{Scenario, Simulation};

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(s) = Scenario::from_toml(text, "fuzz.toml") else {
        return;
    };
    // the files it names are looked up in an empty folder
    let dir = std::env::temp_dir().join("skibot-fuzz-empty");
    let _ = std::fs::create_dir_all(&dir);
    let Ok(p) = s.prepare(&dir, "fuzz.toml") else {
        return;
    };
    let mut sim = Simulation::new(&p.scenario, p.terrain);
    for _ in 0..50 {
        if sim.step().is_err() {
            break;
        }
    }
});
