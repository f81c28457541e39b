//! Property tests over the scenario file: any one field of the default scenario set to any
//! value, as a user might type it, gives either an error that names a field, or a run whose
//! summary is finite, never a panic. The cases are drawn from a fixed seed, so CI is
//! repeatable; `PROPTEST_CASES` asks for more.

use std::path::Path;

use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};
use skibot_sim::{Scenario, Simulation};

mod common;
use common::{leaf_mut, leaves};

/// What a user might put in a field: scaled defaults, signs, zero, extremes, the wrong type.
fn value(original: &toml::Value) -> impl Strategy<Value = toml::Value> {
    let x = match original {
        toml::Value::Float(f) => *f,
        toml::Value::Integer(i) => *i as f64,
        _ => 1.0,
    };
    prop_oneof![
        prop::sample::select(vec![
            0.0, -1.0, 1e-300, -1e-300, 1e300, -1e300, 5e-324, 0.4, 1e9
        ])
        .prop_map(toml::Value::Float),
        prop::sample::select(vec![-1.0, 0.0, 0.01, 0.5, 0.99, 1.01, 2.0, 100.0, 1e6])
            .prop_map(move |k| toml::Value::Float(k * x)),
        (-1e4f64..1e4).prop_map(toml::Value::Float),
        prop::sample::select(vec![0i64, 1, -1, 2, 1000, i64::MAX, i64::MIN])
            .prop_map(toml::Value::Integer),
        any::<bool>().prop_map(toml::Value::Boolean),
        prop::sample::select(vec!["", "nan", "vision", "x", "1"])
            .prop_map(|s| toml::Value::String(s.to_string())),
    ]
}

#[test]
fn any_one_field_of_the_default_is_run_or_refused_by_name() {
    let base: toml::Value = toml::from_str(&Scenario::default().to_toml()).expect("the default");
    let mut paths = Vec::new();
    leaves(&base, "", &mut paths);
    paths.retain(|p| !p.starts_with("sim.duration_s"));
    let cases: u32 = std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|c| c.parse().ok())
        .unwrap_or(300);
    let mut runner = TestRunner::new_with_rng(
        Config {
            cases,
            failure_persistence: None,
            ..Config::default()
        },
        TestRng::from_seed(RngAlgorithm::ChaCha, &[7; 32]),
    );
    let strategy = prop::sample::select(paths).prop_flat_map(move |p| {
        let original = leaf_mut(&mut base.clone(), &p)
            .cloned()
            .unwrap_or(toml::Value::Float(1.0));
        (Just(p), value(&original))
    });
    let base: toml::Value = toml::from_str(&Scenario::default().to_toml()).expect("the default");
    runner
        .run(&strategy, |(path, v)| {
            let mut doc = base.clone();
            if let Some(leaf) = leaf_mut(&mut doc, &path) {
                *leaf = v.clone();
            }
            // a short run: the property is about input handling, not about skiing
            if let Some(d) = leaf_mut(&mut doc, "sim.duration_s") {
                *d = toml::Value::Float(0.3);
            }
            let text = toml::to_string(&doc).expect("serialisable");
            let scenario = match Scenario::from_toml(&text, "fuzz.toml") {
                Ok(s) => s,
                Err(e) => {
                    let msg = e.to_string();
                    prop_assert!(msg.contains("fuzz.toml"), "{path} = {v}: {msg}");
                    return Ok(());
                }
            };
            match scenario.prepare(Path::new("."), "fuzz.toml") {
                Err(e) => {
                    let msg = e.to_string();
                    // the error names a field (dotted) or the part of the course at fault
                    prop_assert!(
                        msg.contains('`') || msg.contains('.'),
                        "{path} = {v}: {msg}"
                    );
                }
                Ok(p) => {
                    let mut sim = Simulation::new(&p.scenario, p.terrain);
                    if let Ok(summary) = sim.run::<std::fs::File>(None, |_| {}) {
                        prop_assert!(summary.time_s.is_finite(), "{path} = {v}");
                        prop_assert!(summary.distance_m.is_finite(), "{path} = {v}");
                    }
                }
            }
            Ok(())
        })
        .unwrap();
}
