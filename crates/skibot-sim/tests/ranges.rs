//! Every number of the scenario file has a physical range, upper bound included: each numeric
//! field of the default scenario set to +1e8 or -1e8 (a typo of several orders of magnitude
//! for any quantity of this robot and its slope) is refused, and the error names that field.

use std::path::Path;

use skibot_sim::Scenario;

mod common;
use common::{leaf_mut, leaves};

/// The error for `doc`, or `None` when the scenario is valid.
fn refusal(doc: &toml::Value) -> Option<String> {
    let text = toml::to_string(doc).expect("serialisable");
    match Scenario::from_toml(&text, "ranges.toml") {
        Err(e) => Some(e.to_string()),
        Ok(s) => s
            .prepare(Path::new("."), "ranges.toml")
            .err()
            .map(|e| e.to_string()),
    }
}

/// Whether `msg` names the field at `path`: by its dotted path, or, for a value the file's
/// types refuse (a negative count), by the line it shows with the key.
fn names(msg: &str, path: &str) -> bool {
    let key = path.rsplit('.').next().unwrap_or(path);
    let key = key.split('[').next().unwrap_or(key);
    msg.contains(path) || (msg.contains("TOML parse error") && msg.contains(&format!("{key} = ")))
}

#[test]
fn every_number_of_the_default_and_carving_scenarios_has_a_physical_range() {
    let mut unbounded = Vec::new();
    let mut seen = Vec::new();
    // the default, the carving preset, and one with a generated course and every fault window
    let faulted = Scenario::from_toml(
        "[course.generator]\n[faults]\ngps_outage = [[2.0, 3.0]]\ncamera_blackout = [[2.0, 3.0]]\n\
         upper_silent = [[2.0, 3.0]]\nencoder_stuck = [[2.0, 3.0]]\n\
         force_spike = [[2.0, 2.2, 50.0]]\nforce_sensor_spike = [[2.0, 2.2, 50.0]]\n",
        "faulted.toml",
    )
    .expect("a valid scenario");
    for base in [
        Scenario::default(),
        Scenario::preset("carving").expect("preset"),
        faulted,
    ] {
        let base: toml::Value = toml::from_str(&base.to_toml()).expect("the scenario");
        let mut paths = Vec::new();
        leaves(&base, "", &mut paths);
        let mut probe = base.clone();
        paths.retain(|p| {
            matches!(
                leaf_mut(&mut probe, p),
                Some(toml::Value::Float(_) | toml::Value::Integer(_))
            )
        });
        assert!(paths.len() > 150, "{} numeric fields", paths.len());
        seen.extend(paths.iter().cloned());
        for path in &paths {
            // the seed picks a random stream: every value is one
            if path == "seed" {
                continue;
            }
            for big in [1e8, -1e8] {
                let mut doc = base.clone();
                let leaf = leaf_mut(&mut doc, path).expect("a leaf");
                *leaf = match leaf {
                    toml::Value::Integer(_) => toml::Value::Integer(big as i64),
                    _ => toml::Value::Float(big),
                };
                match refusal(&doc) {
                    None => unbounded.push(format!("{path} = {big:e}: accepted")),
                    // a parse error (a negative count) names the line and shows the key
                    Some(msg) if !names(&msg, path) => {
                        unbounded.push(format!("{path} = {big:e}: {msg}"))
                    }
                    Some(_) => {}
                }
            }
        }
    }
    for p in [
        "faults.force_spike[0][2]",
        "course.generator.spacing_m[1]",
        "link.loss",
    ] {
        assert!(
            seen.iter().any(|s| s == p),
            "{p} not among the fields tried"
        );
    }
    assert!(unbounded.is_empty(), "{}", unbounded.join("\n"));
}
