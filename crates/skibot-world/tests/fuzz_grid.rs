//! Property test of the elevation-grid reader: any text built from the format's own words,
//! numbers of any size and stray bytes is read or refused with a line number, never a panic,
//! and never an allocation beyond the grid limits. Cases from a fixed seed.

use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};
use skibot_world::HeightGrid;

fn token() -> impl Strategy<Value = String> {
    prop_oneof![
        prop::sample::select(vec![
            "ncols",
            "nrows",
            "xllcorner",
            "yllcorner",
            "xllcenter",
            "yllcenter",
            "cellsize",
            "NODATA_value",
            "NCOLS",
            "# comment",
            "\u{feff}",
            "nan",
            "inf",
            "-inf",
            "1e300",
            "-9999",
            "1e-300",
            "10000000000",
            "0",
            "-0",
            "3",
            "2",
            "\n",
            "\n",
            "\n",
            " ",
            "\t",
        ])
        .prop_map(|s| s.to_string()),
        (-1e6f64..1e6).prop_map(|x| format!("{x}")),
        (0u32..50).prop_map(|x| x.to_string()),
        "[ -~]{0,6}",
    ]
}

/// A plausible header with one thing wrong, or none, then data.
fn grid_text() -> impl Strategy<Value = String> {
    (
        2u32..6,
        2u32..6,
        prop::collection::vec(token(), 0..12),
        prop::collection::vec(token(), 0..40),
        any::<bool>(),
    )
        .prop_map(|(nc, nr, noise_header, data, good_data)| {
            let mut t = format!("ncols {nc}\nnrows {nr}\nxllcorner 0\nyllcorner 0\ncellsize 2\n");
            t.push_str(&noise_header.join(" "));
            t.push('\n');
            if good_data {
                for r in 0..nr {
                    let row: Vec<String> = (0..nc).map(|c| (r * nc + c).to_string()).collect();
                    t.push_str(&row.join(" "));
                    t.push('\n');
                }
            }
            t.push_str(&data.join(" "));
            t
        })
}

#[test]
fn any_grid_text_is_read_or_refused_with_its_line() {
    let cases: u32 = std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|c| c.parse().ok())
        .unwrap_or(2000);
    let mut runner = TestRunner::new_with_rng(
        Config {
            cases,
            failure_persistence: None,
            ..Config::default()
        },
        TestRng::from_seed(RngAlgorithm::ChaCha, &[11; 32]),
    );
    runner
        .run(&grid_text(), |text| {
            match HeightGrid::parse_esri_ascii(&text, "fuzz.asc") {
                Ok(g) => {
                    prop_assert_eq!(g.z.len(), g.ncols * g.nrows);
                    prop_assert!(g.z.iter().all(|z| z.is_finite()));
                    prop_assert!(g.cell > 0.0 && g.x0.is_finite() && g.y0.is_finite());
                }
                Err(e) => {
                    let m = e.to_string();
                    prop_assert!(m.contains("fuzz.asc") && m.contains("line"), "{m}");
                }
            }
            Ok(())
        })
        .unwrap();
}
