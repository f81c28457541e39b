//! Any bytes as an ESRI ASCII elevation grid: read or refused, never a panic or an
//! allocation beyond the grid limits.
#![no_main]

use libfuzzer_sys::fuzz_target;
use skibot_world::HeightGrid;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        if let Ok(g) = HeightGrid::parse_esri_ascii(text, "fuzz.asc") {
            assert_eq!(g.z.len(), g.ncols * g.nrows);
            let e = g.extent();
            let _ = g.sample(0.5 * (e[0] + e[1]), 0.5 * (e[2] + e[3]));
        }
    }
});
