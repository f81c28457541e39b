//! The command line: bad input gets one clear error naming the field, exit code 2, no panic.

use std::path::PathBuf;
use std::process::{Command, Output};

fn skibot(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_skibot"))
        .args(args)
        .output()
        .expect("skibot runs")
}

/// `skibot run --out OUT --quiet --set sim.duration_s=SECONDS EXTRA...`.
fn short_run(out: &std::path::Path, seconds: &str, extra: &[&str]) -> Output {
    let duration = format!("sim.duration_s={seconds}");
    let mut args = vec![
        "run",
        "--out",
        out.to_str().unwrap(),
        "--quiet",
        "--set",
        &duration,
    ];
    args.extend_from_slice(extra);
    skibot(&args)
}

/// `skibot sweep --seeds SEEDS --quiet --set sim.duration_s=SECONDS --out OUT EXTRA...`, which
/// must succeed.
fn short_sweep(out: &std::path::Path, seeds: &str, seconds: &str, extra: &[&str]) {
    let duration = format!("sim.duration_s={seconds}");
    let mut args = vec![
        "sweep",
        "--seeds",
        seeds,
        "--quiet",
        "--set",
        &duration,
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let o = skibot(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("skibot-cli-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn check_fails(name: &str, text: &str, needles: &[&str]) {
    let d = tmp(name);
    let f = d.join("s.toml");
    std::fs::write(&f, text).unwrap();
    for cmd in [vec!["scenario", "check"], vec!["run"]] {
        let mut args = cmd.clone();
        let fs = f.to_str().unwrap().to_string();
        args.push(&fs);
        let out_dir = d.join("out");
        let od = out_dir.to_str().unwrap().to_string();
        if cmd[0] == "run" {
            args.extend(["--out", &od, "--quiet"]);
        }
        let o = skibot(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{name}: {args:?} -> {err}");
        assert!(!err.contains("panicked"), "{name}: {err}");
        for n in needles {
            assert!(err.contains(n), "{name}: expected `{n}` in: {err}");
        }
        assert!(
            !out_dir.exists(),
            "{name}: nothing may be written for an invalid scenario"
        );
    }
}

#[test]
fn a_typo_names_the_key() {
    check_fails(
        "typo",
        "[robot]\ntorso_mas_kg = 8.0\n",
        &["torso_mas_kg", "line 2"],
    );
}

#[test]
fn a_wrong_type_names_the_key() {
    check_fails("type", "[snow]\nfriction = \"icy\"\n", &["friction", "icy"]);
}

#[test]
fn nan_and_negative_mass_name_the_field_and_value() {
    check_fails(
        "nan",
        "[contact]\nstiffness_npm = nan\n",
        &["contact.stiffness_npm", "NaN"],
    );
    check_fails(
        "neg",
        "[robot]\npelvis_mass_kg = -5.0\n",
        &["robot.pelvis_mass_kg", "-5"],
    );
}

#[test]
fn a_gate_off_the_slope_is_refused() {
    check_fails(
        "gate",
        "[[course.gates]]\nx_m = 30.0\ny_m = 80.0\ncolor = \"red\"\n",
        &["course.gates[0]", "(30, 80)", "off the slope"],
    );
}

#[test]
fn an_impossible_rate_is_refused() {
    check_fails(
        "rate",
        "[rates]\nnavigation_hz = 2000.0\n",
        &["rates.navigation_hz", "2000"],
    );
    check_fails(
        "rate0",
        "[rates]\ncontrol_hz = 0.0\n",
        &["rates.control_hz"],
    );
}

#[test]
fn malformed_toml_and_missing_files_are_errors_not_panics() {
    check_fails("syntax", "[robot\nd = 1\n", &["TOML"]);
    let o = skibot(&["run", "/nonexistent/scenario.toml", "--quiet"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("/nonexistent/scenario.toml"));
}

/// An output folder that is a file is refused by name, for a run and a sweep.
#[test]
fn an_output_that_is_a_file_is_refused() {
    let f = tmp("out-is-a-file");
    std::fs::create_dir_all(&f).unwrap();
    let file = f.join("a-file");
    std::fs::write(&file, "mine").unwrap();
    let o = file.to_str().unwrap();
    for args in [
        vec!["run", "--quiet", "--out", o],
        vec!["sweep", "--seeds", "2", "--quiet", "--out", o],
    ] {
        let r = skibot(&args);
        let err = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains("not a folder"), "{args:?}: {err}");
    }
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "mine");
}

/// A file that never ends (a device) or is far too large is refused with its bound, for every
/// kind of file a user names, before it fills the memory.
#[cfg(unix)]
#[test]
fn endless_files_are_refused_with_their_bound() {
    let out = tmp("endless");
    let o = out.to_str().unwrap();
    for args in [
        vec!["run", "/dev/zero", "--quiet", "--out", o],
        vec!["scenario", "check", "/dev/zero"],
        vec![
            "run",
            "--quiet",
            "--out",
            o,
            "--set",
            "terrain.elevation_grid=\"/dev/zero\"",
        ],
        vec![
            "run",
            "--quiet",
            "--out",
            o,
            "--split",
            "--set",
            "link.key_file=\"/dev/zero\"",
        ],
        vec!["vision", "detect", "/dev/zero"],
    ] {
        let r = skibot(&args);
        let err = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(2), "{args:?}: {err}");
        assert!(
            err.contains("/dev/zero") && err.contains("larger than"),
            "{args:?}: {err}"
        );
    }
}

#[test]
fn the_printed_default_is_complete_and_valid() {
    let o = skibot(&["scenario", "default"]);
    assert!(o.status.success());
    let text = String::from_utf8(o.stdout).unwrap();
    for section in [
        "[robot]",
        "[ski]",
        "[motor]",
        "[snow]",
        "[contact]",
        "[terrain]",
        "[course]",
        "[sensors]",
        "[control]",
        "[programme]",
        "[rates]",
        "[sim]",
    ] {
        assert!(text.contains(section), "missing {section}");
    }
    let d = tmp("default");
    std::fs::write(d.join("d.toml"), &text).unwrap();
    let o = skibot(&["scenario", "check", d.join("d.toml").to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // the check says whether this robot can ski the course, and each pair's turns
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("course: feasible for this robot"), "{out}");
    assert_eq!(
        out.lines().filter(|l| l.ends_with(" yes")).count(),
        4,
        "{out}"
    );
    std::fs::write(d.join("steep.toml"), "[terrain]\nslope_deg = 15.0\n").unwrap();
    let o = skibot(&["scenario", "check", d.join("steep.toml").to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        out.contains("course: not feasible for this robot: gate "),
        "{out}"
    );
    assert!(out.lines().any(|l| l.ends_with(" no")), "{out}");
    // the built-in default and overrides, as `run` takes them: the same verdicts
    let o = skibot(&["scenario", "check"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("course: feasible for this robot"));
    let o = skibot(&["scenario", "check", "--set", "terrain.slope_deg=15"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let over = String::from_utf8_lossy(&o.stdout);
    assert_eq!(
        over.lines().nth(1),
        out.lines().nth(1),
        "the override and the file disagree"
    );
    // a generated course follows --seed: the same seed the same reckoning, another another
    let generated = |seed: &str| {
        let o = skibot(&[
            "scenario",
            "check",
            "--set",
            "course.generator={}",
            "--seed",
            seed,
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8_lossy(&o.stdout).into_owned()
    };
    assert_eq!(generated("1"), generated("1"));
    assert_ne!(generated("1"), generated("2"));
    // an override with a typo is refused, naming the field
    let o = skibot(&["scenario", "check", "--set", "terrain.slope_dg=15"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("slope_dg"));
}

#[test]
fn run_writes_summary_scenario_and_log_and_keeps_other_files() {
    let d = tmp("run");
    let s = d.join("short.toml");
    std::fs::write(&s, "[sim]\nduration_s = 1.5\n").unwrap();
    let out = d.join("out");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    let o = skibot(&[
        "run",
        s.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["outcome"], "timeout");
    for key in [
        "time_s",
        "distance_m",
        "max_speed_mps",
        "min_stability_index",
        "max_zmp_deviation_ratio",
        "max_ski_force_n",
        "seed",
        "gates_passed",
        "gates_total",
    ] {
        assert!(summary.get(key).is_some(), "summary lacks {key}");
    }
    let resolved = std::fs::read_to_string(out.join("scenario.toml")).unwrap();
    assert!(resolved.contains("duration_s = 1.5"));
    let log = std::fs::read_to_string(out.join("log.csv")).unwrap();
    assert!(log.starts_with("t,x,y,phi,v,"));
    assert!(log.lines().count() > 100);
    assert_eq!(
        std::fs::read_to_string(out.join("notes.txt")).unwrap(),
        "mine"
    );
}

#[test]
fn the_model_exports_as_mjcf_and_urdf() {
    let o = skibot(&["model", "export", "--format", "mjcf"]);
    let x = String::from_utf8(o.stdout).unwrap();
    assert!(x.contains("<mujoco") && x.contains("left_knee") && x.contains("torso"));
    // the legs as linkages, the rotor inertia on the knees
    assert!(x.contains("left_knee_inner") && x.contains("armature") && x.contains("<equality>"));
    let o = skibot(&["model", "export", "--format", "urdf"]);
    let x = String::from_utf8(o.stdout).unwrap();
    assert!(x.contains("<robot") && x.contains("prismatic") && x.contains("<mimic"));
    assert_eq!(x.matches("reflectedInertia").count(), 3);
}

#[test]
fn a_run_draws_its_figures_and_index() {
    let d = tmp("figs");
    let s = d.join("short.toml");
    std::fs::write(&s, "[sim]\nduration_s = 3.0\n").unwrap();
    let out = d.join("out");
    let o = skibot(&[
        "run",
        s.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in ["path", "forces", "zmp", "inclination", "reconstruction"] {
        for ext in ["png", "svg"] {
            let p = out.join(format!("{f}.{ext}"));
            let len = std::fs::metadata(&p).map(|m| m.len()).unwrap_or(0);
            assert!(len > 1000, "{} missing or empty", p.display());
        }
    }
    let html = std::fs::read_to_string(out.join("index.html")).unwrap();
    assert!(html.contains("zmp.png") && html.contains("\"outcome\""));
}

#[test]
fn a_sweep_writes_one_row_per_run_and_a_summary() {
    let d = tmp("sweep");
    let s = d.join("short.toml");
    std::fs::write(&s, "[sim]\nduration_s = 2.0\n").unwrap();
    let out = d.join("out");
    let o = skibot(&[
        "sweep",
        s.to_str().unwrap(),
        "--seeds",
        "4",
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rows = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    assert_eq!(rows.lines().count(), 5);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("sweep.json")).unwrap()).unwrap();
    assert_eq!(summary["runs"], 4);
    // an override with a typo is refused, naming the key
    let o = skibot(&[
        "sweep",
        "--seeds",
        "2",
        "--out",
        out.to_str().unwrap(),
        "--quiet",
        "--set",
        "control.torso_lockd=true",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("torso_lockd"));
}

#[test]
fn vision_renders_frames_and_detects_fences_in_them() {
    let d = tmp("vision");
    let out = d.join("frames");
    let o = skibot(&[
        "vision",
        "render",
        "--out",
        out.to_str().unwrap(),
        "--every",
        "30",
        "--seconds",
        "3",
        "--chase",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let first = out.join("camera_00030.png");
    assert!(first.exists());
    assert!(out.join("chase_00030.png").exists());
    assert!(out.join("chase_00090.png").exists());
    let o = skibot(&["vision", "detect", first.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    // the first gate, blue, is ahead at the start
    let dets = v[0]["detections"].as_array().unwrap();
    assert!(dets.iter().any(|d| d["color"] == "Blue"), "{v}");
    let o = skibot(&["vision", "detect", "/nonexistent.png"]);
    assert_eq!(o.status.code(), Some(2));
    // an unreadable image among good ones: an error entry for it, detections for the others,
    // exit code 2; a PNG named .jpg is decoded by its content; negative flag values are values
    let junk = d.join("junk.png");
    std::fs::write(&junk, b"not an image").unwrap();
    let renamed = d.join("frame.jpg");
    std::fs::copy(&first, &renamed).unwrap();
    let o = skibot(&[
        "vision",
        "detect",
        junk.to_str().unwrap(),
        renamed.to_str().unwrap(),
        "--roll-deg",
        "-12",
    ]);
    assert_eq!(
        o.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let m: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(m[0]["error"].is_string(), "{m}");
    assert_eq!(m[1]["camera"]["roll_deg"], -12.0);
    assert!(m[1]["detections"].is_array());
    // the fence's size from a scenario: a fence twice as large is twice as far
    let big = d.join("big.toml");
    std::fs::write(&big, "[detector]\nfence = [1.2, 0.8]\n").unwrap();
    let o = skibot(&[
        "vision",
        "detect",
        first.to_str().unwrap(),
        "--scenario",
        big.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let w: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let near = dets[0]["distance"].as_f64().unwrap();
    let far = w[0]["detections"][0]["distance"].as_f64().unwrap();
    assert!((far / near - 2.0).abs() < 1e-9, "{near} {far}");
    let o = skibot(&[
        "vision",
        "detect",
        first.to_str().unwrap(),
        "--fov-deg",
        "nan",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--fov-deg"));
    let o = skibot(&["vision", "eval", "--frames", "20"]);
    assert!(o.status.success());
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(r["frames"], 20);
    // an image set in the layout of docs/vision-set.md, written by skibot's renderer and scored
    let set = d.join("set");
    let o = skibot(&[
        "vision",
        "export-set",
        "--out",
        set.to_str().unwrap(),
        "--frames",
        "20",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = skibot(&["vision", "eval", "--images", set.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(r["frames"], 20);
    assert!(r["visible_within_15m"].as_u64().unwrap() > 5, "{r}");
    assert!(r["detection_rate"].as_f64().unwrap() > 0.9, "{r}");
    // a set with a frame of the wrong size, or no truth.json, is refused naming the file
    let truth = std::fs::read_to_string(set.join("truth.json")).unwrap();
    std::fs::write(
        set.join("truth.json"),
        truth.replacen("\"width\": 320", "\"width\": 321", 1),
    )
    .unwrap();
    let o = skibot(&["vision", "eval", "--images", set.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("frame_0000.png"));
    let o = skibot(&["vision", "eval", "--images", d.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("truth.json"));
    // a run keeps every n-th camera and chase frame in its directory, with geometric
    // perception too
    let run = d.join("run");
    let o = skibot(&[
        "run",
        "--out",
        run.to_str().unwrap(),
        "--quiet",
        "--no-figures",
        "--no-log",
        "--set",
        "render.keep_every=150",
        "--set",
        "render.chase_every=300",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let frames = run.join("frames");
    assert!(frames.join("camera_00150.png").exists());
    assert!(frames.join("camera_00300.png").exists());
    assert!(frames.join("chase_00300.png").exists());
    assert!(!frames.join("chase_00150.png").exists());
    let img = image::open(frames.join("camera_00150.png")).unwrap();
    assert_eq!((img.width(), img.height()), (320, 200));
    // a bad renderer setting is refused, naming the field
    let o = skibot(&[
        "run",
        "--out",
        run.to_str().unwrap(),
        "--quiet",
        "--set",
        "render.ground_cell_m=-1",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("render.ground_cell_m"));
}

/// The independent image sets in the repository (rendered by Blender's Cycles with
/// `tools/vision_set/render_set.py`: `assets/vision-set`, seed 7, the part the detector was
/// tuned on, and `assets/vision-set-holdout`, seed 11, held out): they are in the layout
/// `vision eval --images` reads, and scoring them gives the figures recorded in
/// docs/vision-set.md. The floors below are regression guards under the measured values
/// (detection 0.971 and 0.963, false detections 0.18 and 0.13 per frame, distance error 2.7 %
/// and 3.1 %), not the targets.
#[test]
fn the_independent_image_sets_are_scored() {
    for (dir, frames) in [("vision-set", 180), ("vision-set-holdout", 200)] {
        let set = format!("{}/../../assets/{dir}", env!("CARGO_MANIFEST_DIR"));
        let o = skibot(&["vision", "eval", "--images", &set]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        println!("{dir}: {r}");
        assert_eq!(r["frames"], frames);
        assert!(r["visible_within_15m"].as_u64().unwrap() > 400);
        // the ground truth's conventions agree with the detector's: found fences lie within a
        // fraction of a degree of their labelled bearing
        assert!(r["bearing_error_deg"][0].as_f64().unwrap() < 0.1, "{r}");
        assert!(r["detection_rate"].as_f64().unwrap() >= 0.955, "{r}");
        assert!(r["false_per_frame"].as_f64().unwrap() <= 0.25, "{r}");
        assert!(
            r["distance_error_median"][0].as_f64().unwrap() <= 0.04,
            "{r}"
        );
    }
}

/// Inputs that once crashed a run or a sweep (issue: nothing a user does crashes it): each now
/// runs or is refused with the field named, exit code 2, never a panic (101).
#[test]
fn inputs_that_crashed_are_run_or_refused_by_name() {
    let d = tmp("crashers");
    // a valid but small inclination acceleration bound: runs
    let run = d.join("run");
    let o = short_run(
        &run,
        "1.0",
        &[
            "--no-log",
            "--no-figures",
            "--set",
            "control.max_inclination_accel=0.4",
        ],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // a bump grid too fine to count
    let f = d.join("fine.toml");
    std::fs::write(&f, "[terrain]\nbumps_cell_m = 1e-300\n").unwrap();
    let o = skibot(&["scenario", "check", f.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("terrain.bumps_cell_m"));
    // elevation grids with absurd headers
    for (name, text, says) in [
        (
            "nan",
            "ncols 3\nnrows 3\nxllcenter nan\nyllcenter 0\ncellsize 1\n1 2 3\n4 5 6\n7 8 9\n",
            "not finite",
        ),
        (
            "wide",
            "ncols 10000000000\nnrows 3\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 2 3\n",
            "nodes",
        ),
        (
            "cell",
            "ncols 3\nnrows 3\nxllcorner 0\nyllcorner 0\ncellsize 15000\n1 2 3\n4 5 6\n7 8 9\n",
            "cellsize",
        ),
    ] {
        std::fs::write(d.join(format!("{name}.asc")), text).unwrap();
        let f = d.join(format!("{name}.toml"));
        std::fs::write(&f, format!("[terrain]\nelevation_grid = \"{name}.asc\"\n")).unwrap();
        let o = skibot(&["scenario", "check", f.to_str().unwrap()]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{name}: {err}");
        assert!(
            err.contains("terrain.elevation_grid") && err.contains(says),
            "{name}: {err}"
        );
    }
    // sweep sizes out of range
    for seeds in ["0", "4294967297"] {
        let o = skibot(&[
            "sweep",
            "--seeds",
            seeds,
            "--out",
            d.join("sw").to_str().unwrap(),
        ]);
        assert_eq!(o.status.code(), Some(2), "--seeds {seeds}");
        assert!(String::from_utf8_lossy(&o.stderr).contains("--seeds"));
    }
    let o = skibot(&[
        "sweep",
        "--seeds",
        "5",
        "--first",
        "18446744073709551614",
        "--out",
        d.join("sw").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
}

/// SIGINT during a run: it stops at the tick, exits 130, and leaves a summary that says
/// `interrupted` with the time reached, and a log whose every row is complete.
#[cfg(unix)]
#[test]
fn an_interrupted_run_says_so_and_keeps_its_log() {
    let d = tmp("interrupt");
    let out = d.join("run");
    let mut child = Command::new(env!("CARGO_BIN_EXE_skibot"))
        .args([
            "run",
            "--out",
            out.to_str().unwrap(),
            "--quiet",
            "--no-figures",
            "--set",
            "sim.duration_s=600.0",
            "--set",
            "course.finish_x_m=5000.0",
            "--set",
            "terrain.length_m=6000.0",
        ])
        .spawn()
        .unwrap();
    // wait until the run has written its first simulated second
    let log = out.join("log.csv");
    let started = std::time::Instant::now();
    while std::fs::read_to_string(&log).map_or(0, |t| t.lines().count()) < 20 {
        assert!(started.elapsed().as_secs() < 120, "no log after 120 s");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    // SAFETY: sending a signal to our own child process
    unsafe {
        libc::kill(child.id() as i32, libc::SIGINT);
    }
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(130));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["outcome"], "interrupted");
    let t = summary["time_s"].as_f64().unwrap();
    assert!(t > 0.0 && t < 600.0, "{t}");
    let text = std::fs::read_to_string(&log).unwrap();
    let mut lines = text.lines();
    let columns = lines.next().unwrap().split(',').count();
    let mut last = 0.0;
    for l in lines {
        assert_eq!(l.split(',').count(), columns, "a cut row: {l}");
        last = l.split(',').next().unwrap().parse::<f64>().unwrap();
    }
    assert!((last - t).abs() < 0.1, "log ends at {last}, summary at {t}");
}

/// A run folder is written by one run at a time, and a new run replaces an earlier run's
/// outputs as a whole (no figures or frames of the one beside the summary of the other).
#[cfg(unix)]
#[test]
fn a_run_folder_holds_one_run() {
    let d = tmp("rundir");
    let out = d.join("run");
    // an earlier run's leftovers, and a lock left by a process that no longer exists
    std::fs::create_dir_all(out.join("frames")).unwrap();
    std::fs::write(out.join("frames/camera_000001.png"), b"old").unwrap();
    std::fs::write(out.join("zmp.png"), b"old").unwrap();
    std::fs::write(out.join("notes.txt"), b"mine").unwrap();
    std::fs::write(out.join(".skibot-run.lock"), "4000000000\n").unwrap();
    let o = short_run(&out, "1.0", &["--no-log"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(!out.join("frames").exists() && !out.join("zmp.png").exists());
    assert!(out.join("summary.json").exists() && out.join("notes.txt").exists());
    assert!(!out.join(".skibot-run.lock").exists());
    // while a live run holds the folder, a second run is refused, naming the holder
    let mut first = Command::new(env!("CARGO_BIN_EXE_skibot"))
        .args([
            "run",
            "--out",
            out.to_str().unwrap(),
            "--quiet",
            "--set",
            "sim.duration_s=600.0",
            "--set",
            "course.finish_x_m=5000.0",
            "--set",
            "terrain.length_m=6000.0",
        ])
        .spawn()
        .unwrap();
    let started = std::time::Instant::now();
    while !out.join("log.csv").exists() {
        assert!(started.elapsed().as_secs() < 120);
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let o = skibot(&["run", "--out", out.to_str().unwrap(), "--quiet"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("another skibot run"), "{err}");
    // SAFETY: signalling our own child
    unsafe {
        libc::kill(first.id() as i32, libc::SIGTERM);
    }
    assert_eq!(first.wait().unwrap().code(), Some(130));
    assert!(!out.join(".skibot-run.lock").exists());
}

/// `scenario check` goes through the same lifecycle as `run` (resolve, then validate): a course
/// given only by its generator is valid to both.
#[test]
fn check_says_what_run_would() {
    let d = tmp("lifecycle");
    let f = d.join("generated.toml");
    std::fs::write(&f, "[course.generator]\n").unwrap();
    let o = skibot(&["scenario", "check", f.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = skibot(&[
        "run",
        f.to_str().unwrap(),
        "--out",
        d.join("run").to_str().unwrap(),
        "--quiet",
        "--no-log",
        "--set",
        "sim.duration_s=1.0",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// Broken images (truncated, corrupted bytes behind a PNG or JPEG signature, random bytes) give
/// an error entry each in `vision detect`, never a panic; the good image among them is read.
#[test]
fn broken_images_are_refused_one_by_one() {
    let d = tmp("broken-images");
    let good = format!(
        "{}/../../assets/vision-set/frame_0000.jpg",
        env!("CARGO_MANIFEST_DIR")
    );
    let bytes = std::fs::read(&good).unwrap();
    let mut paths = vec![good.clone()];
    // a tiny deterministic generator for the corruptions
    let mut x = 0x2545_f491_4f6c_dd1du64;
    let mut next = move || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        x
    };
    for k in 0..40 {
        let mut b = match k % 4 {
            0 => bytes[..(next() as usize % bytes.len())].to_vec(),
            1 => {
                let mut b = bytes.clone();
                for _ in 0..20 {
                    let i = next() as usize % b.len();
                    b[i] = next() as u8;
                }
                b
            }
            2 => b"\x89PNG\r\n\x1a\n".to_vec(),
            _ => vec![0xff, 0xd8, 0xff],
        };
        if k % 4 >= 2 {
            b.extend((0..(next() % 4096)).map(|_| next() as u8));
        }
        let p = d.join(format!("broken_{k}.img"));
        std::fs::write(&p, b).unwrap();
        paths.push(p.to_str().unwrap().to_string());
    }
    let mut args = vec!["vision", "detect", "--roll-deg", "15"];
    args.extend(paths.iter().map(|s| s.as_str()));
    let o = skibot(&args);
    assert_ne!(
        o.status.code(),
        Some(101),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let out: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let entries = out.as_array().unwrap();
    assert_eq!(entries.len(), paths.len());
    assert!(entries[0].get("error").is_none(), "{}", entries[0]);
}

/// A sweep journals each run as it ends (`runs.jsonl`); `--resume` keeps those and makes only
/// the others, with the same `runs.csv` and `sweep.json` as an unbroken sweep, byte for byte.
#[test]
fn a_resumed_sweep_equals_an_unbroken_one() {
    let d = tmp("resume");
    let (a, b) = (d.join("a"), d.join("b"));
    let sweep = |out: &std::path::Path, extra: &[&str]| short_sweep(out, "6", "3.0", extra);
    sweep(&a, &[]);
    sweep(&b, &[]);
    // as if killed after three runs, the fourth line half written
    let journal = std::fs::read_to_string(b.join("runs.jsonl")).unwrap();
    let lines: Vec<&str> = journal.lines().collect();
    assert_eq!(lines.len(), 6);
    let cut = format!(
        "{}\n{}",
        lines[..3].join("\n"),
        &lines[3][..lines[3].len() / 2]
    );
    std::fs::write(b.join("runs.jsonl"), cut).unwrap();
    std::fs::remove_file(b.join("runs.csv")).unwrap();
    sweep(&b, &["--resume"]);
    for f in ["runs.csv", "sweep.json"] {
        assert_eq!(
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
            "{f}"
        );
    }
    // resuming with another scenario is refused
    let o = skibot(&[
        "sweep",
        "--seeds",
        "6",
        "--quiet",
        "--set",
        "sim.duration_s=4.0",
        "--out",
        b.to_str().unwrap(),
        "--resume",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--resume"));
}

/// `run --realtime` holds the run to the wall clock and reports each level's deadlines (the
/// figures themselves depend on the machine: docs/realtime.md).
#[test]
fn a_realtime_run_keeps_the_wall_clock_and_reports_its_deadlines() {
    let d = tmp("realtime");
    let started = std::time::Instant::now();
    let o = short_run(
        &d.join("run"),
        "0.3",
        &["--no-log", "--no-figures", "--realtime"],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // paced: it cannot be done before the simulated time has passed on the wall clock
    assert!(started.elapsed().as_secs_f64() >= 0.29);
    let s: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let r = &s["realtime"];
    assert_eq!(r["lower"]["ticks"], 300, "{r}");
    let upper = r["upper"]["ticks"].as_u64().unwrap();
    assert!((9..=10).contains(&upper), "{r}");
    // the quantiles of each level's jitter and work are in order
    for level in ["lower", "upper"] {
        for what in ["jitter_us", "work_us"] {
            let q: Vec<f64> = (0..3)
                .map(|k| r[level][what][k].as_f64().unwrap())
                .collect();
            assert!(
                0.0 <= q[0] && q[0] <= q[1] && q[1] <= q[2],
                "{level} {what}: {q:?}"
            );
        }
    }
}

/// `tools/readback/read_mcap.py FILE`'s report: topics, schemas, counts, order, entities.
fn read_mcap(file: &std::path::Path) -> serde_json::Value {
    let script = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../tools/readback/read_mcap.py"
    );
    let r = Command::new("python3")
        .arg(script)
        .arg(file)
        .output()
        .expect("python3 runs");
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    serde_json::from_slice(&r.stdout).unwrap()
}

/// Every run with a log also writes `run.mcap` (Foxglove schemas), read back here with the
/// `mcap` Python reader: topics, schemas, message counts against the log, time order.
#[test]
fn a_run_writes_an_mcap_file_that_reads_back() {
    let d = tmp("mcap");
    let out = d.join("run");
    let o = short_run(&out, "2.0", &["--no-figures"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v = read_mcap(&out.join("run.mcap"));
    let rows = std::fs::read_to_string(out.join("log.csv"))
        .unwrap()
        .lines()
        .count() as u64
        - 1;
    let t = &v["topics"];
    assert_eq!(t["/skibot/log"]["schema"], "skibot.LogRow");
    assert_eq!(t["/skibot/log"]["count"], rows);
    assert_eq!(t["/tf"]["schema"], "foxglove.FrameTransform");
    assert_eq!(t["/skibot/scene"]["schema"], "foxglove.SceneUpdate");
    // the slope and gates once, then the robot with every transform
    assert_eq!(
        t["/skibot/scene"]["count"].as_u64().unwrap(),
        t["/tf"]["count"].as_u64().unwrap() + 1
    );
    assert!(t["/tf"]["count"].as_u64().unwrap() >= 40, "{v}");
    assert_eq!(v["ordered"], true);
    assert_eq!(
        v["entities"],
        serde_json::json!(["gates", "robot", "slope"])
    );
    // every message valid against its schema record, Foxglove's own JSON Schemas for the
    // Foxglove topics
    assert_eq!(v["invalid"], serde_json::json!({}), "{v}");
    assert_eq!(
        v["validated"].as_u64().unwrap(),
        ["/skibot/log", "/tf", "/skibot/scene"]
            .iter()
            .map(|k| t[k]["count"].as_u64().unwrap())
            .sum::<u64>()
    );
    // the same run in another process writes the same file, byte for byte
    let again = d.join("again");
    let o = short_run(&again, "2.0", &["--no-figures"]);
    assert!(o.status.success());
    assert!(
        std::fs::read(out.join("run.mcap")).unwrap()
            == std::fs::read(again.join("run.mcap")).unwrap(),
        "run.mcap differs between two runs of one scenario"
    );
    // --no-log writes neither
    let out2 = d.join("nolog");
    let o = short_run(&out2, "1.0", &["--no-log"]);
    assert!(o.status.success());
    assert!(!out2.join("run.mcap").exists());
}

/// `sweep --shard K/N` on N machines and `sweep merge` give the one-machine sweep, byte for
/// byte; shards of another scenario do not merge.
#[test]
fn shards_merge_into_the_one_machine_sweep() {
    let d = tmp("shards");
    let sweep = |out: &std::path::Path, extra: &[&str]| short_sweep(out, "7", "2.0", extra);
    sweep(&d.join("one"), &[]);
    for k in 0..3 {
        sweep(&d.join(format!("s{k}")), &["--shard", &format!("{k}/3")]);
    }
    let o = skibot(&[
        "sweep",
        "merge",
        d.join("s0").to_str().unwrap(),
        d.join("s1").to_str().unwrap(),
        d.join("s2").to_str().unwrap(),
        "--out",
        d.join("merged").to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in ["runs.csv", "sweep.json"] {
        assert_eq!(
            std::fs::read(d.join("one").join(f)).unwrap(),
            std::fs::read(d.join("merged").join(f)).unwrap(),
            "{f}"
        );
    }
    let other = d.join("other");
    let o = skibot(&[
        "sweep",
        "--seeds",
        "2",
        "--quiet",
        "--set",
        "sim.duration_s=1.0",
        "--out",
        other.to_str().unwrap(),
    ]);
    assert!(o.status.success());
    let o = skibot(&[
        "sweep",
        "merge",
        d.join("s0").to_str().unwrap(),
        other.to_str().unwrap(),
        "--out",
        d.join("bad").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("another scenario"));
    let o = skibot(&[
        "sweep",
        "--shard",
        "3/3",
        "--seeds",
        "3",
        "--out",
        d.join("x").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
}

/// `export gltf DIR` writes the run as binary glTF, read back with pygltflib: the slope, the
/// fences, the robot's bodies, and an animation of each over the run.
#[test]
fn a_run_exports_as_gltf_that_reads_back() {
    let d = tmp("gltf");
    let out = d.join("run");
    let o = short_run(&out, "2.0", &["--no-figures"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = skibot(&["export", "gltf", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let script = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../tools/readback/read_gltf.py"
    );
    let r = Command::new("python3")
        .arg(script)
        .arg(out.join("run.glb"))
        .output()
        .expect("python3 runs");
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let v: serde_json::Value = serde_json::from_slice(&r.stdout).unwrap();
    let nodes: Vec<&str> = v["nodes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| n.as_str().unwrap())
        .collect();
    for want in [
        "slope",
        "fence_0",
        "robot",
        "left_ski",
        "pelvis",
        "torso",
        "right_leg",
        "world",
    ] {
        assert!(nodes.contains(&want), "{want} missing: {nodes:?}");
    }
    // the robot's root (2 channels) and six bodies (3 each), every one over all samples
    let ch = v["channels"].as_array().unwrap();
    assert_eq!(ch.len(), 2 + 6 * 3);
    let n = v["samples"].as_u64().unwrap();
    assert!(n >= 40, "{v}");
    assert!(ch.iter().all(|c| c[2].as_u64() == Some(n)));
    assert_eq!(v["rising"], true);
    assert!((v["last_time"].as_f64().unwrap() - 2.0).abs() < 0.1, "{v}");
    // a folder that holds no run is refused by name
    let o = skibot(&["export", "gltf", d.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
}

/// `skibot view DIR` serves the 3D replay on loopback: the page with its import map, the
/// vendored three.js, the run as glTF (written on the way), and nothing outside the run's files.
#[test]
fn the_replay_page_is_served_on_loopback() {
    use std::io::{BufRead, Read, Write};
    let d = tmp("view");
    let out = d.join("run");
    // with the robot camera's frames saved, every 5th upper step
    let o = short_run(&out, "2.0", &["--set", "render.keep_every=5"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let mut child = Command::new(env!("CARGO_BIN_EXE_skibot"))
        .args(["view", out.to_str().unwrap(), "--port", "0"])
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = std::io::BufReader::new(child.stdout.take().unwrap()).lines();
    let url = loop {
        let l = lines.next().expect("an address").unwrap();
        if let Some(rest) = l.strip_prefix("http://") {
            break rest.trim_end_matches('/').to_string();
        }
    };
    let get = |path: &str| -> (String, Vec<u8>) {
        let mut s = std::net::TcpStream::connect(&url).unwrap();
        write!(s, "GET {path} HTTP/1.0\r\nHost: x\r\n\r\n").unwrap();
        let mut all = Vec::new();
        s.read_to_end(&mut all).unwrap();
        let split = all.windows(4).position(|w| w == b"\r\n\r\n").unwrap();
        (
            String::from_utf8_lossy(&all[..split]).into_owned(),
            all[split + 4..].to_vec(),
        )
    };
    let (head, body) = get("/");
    assert!(
        head.starts_with("HTTP/1.0 200") || head.starts_with("HTTP/1.1 200"),
        "{head}"
    );
    let page = String::from_utf8(body).unwrap();
    assert!(page.contains("importmap") && page.contains("/run/run.glb"));
    assert!(
        page.contains("table class=\"summary\""),
        "the summary table"
    );
    let (head, body) = get("/vendor/three.module.min.js");
    assert!(head.contains(" 200"), "{head}");
    assert!(body.len() > 100_000);
    let (_, body) = get("/run/run.glb");
    assert_eq!(&body[..4], b"glTF");
    // the log for the plots, the gate estimates, the camera's frames and their times
    let (head, body) = get("/run/log.csv");
    assert!(
        head.contains(" 200") && body.starts_with(b"t,x,y,"),
        "{head}"
    );
    let (head, body) = get("/run/estimates.json");
    assert!(head.contains(" 200"), "{head}");
    let marks: serde_json::Value = serde_json::from_slice(&body).unwrap();
    assert!(marks.is_array());
    assert!(
        page.contains("\"camera_00005.png\""),
        "the frames' list in the page"
    );
    let (head, body) = get("/frames/camera_00005.png");
    assert!(
        head.contains(" 200") && body.starts_with(b"\x89PNG"),
        "{head}"
    );
    for bad in [
        "/run/scenario.toml",
        "/run/..%2Fsummary.json",
        "/run/.skibot-run.lock",
        "/etc/passwd",
        "/frames/../summary.json",
        "/frames/camera_00005.txt",
    ] {
        let (head, _) = get(bad);
        assert!(head.contains(" 404"), "{bad}: {head}");
    }
    // SAFETY: signalling our own child
    unsafe {
        libc::kill(child.id() as i32, libc::SIGINT);
    }
    assert!(child.wait().unwrap().success());
}

#[test]
fn a_split_run_writes_the_in_process_log_and_reports_its_link() {
    let d = tmp("split");
    let (a, b) = (d.join("one"), d.join("two"));
    // a scenario file with a relative key, and a --set, so the child must get both the same
    let key = d.join("link.key");
    std::fs::write(&key, "a shared secret of enough bytes\n").unwrap();
    let s = d.join("s.toml");
    std::fs::write(&s, "[link]\nkey_file = \"link.key\"\n").unwrap();
    let sc = s.to_str().unwrap();
    let o = short_run(&a, "4", &[sc, "--no-figures", "--seed", "7"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = short_run(&b, "4", &[sc, "--no-figures", "--seed", "7", "--split"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let la = std::fs::read(a.join("log.csv")).unwrap();
    let lb = std::fs::read(b.join("log.csv")).unwrap();
    assert!(la.len() > 10_000 && la == lb, "the split run's log differs");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(b.join("summary.json")).unwrap()).unwrap();
    assert!(summary["udp"]["received"].as_u64().unwrap() > 100);
    assert_eq!(summary["udp"]["timeouts"].as_u64(), Some(0));
    assert_eq!(summary["udp"]["forged"].as_u64(), Some(0));
}

#[test]
fn the_link_refuses_what_it_cannot_secure() {
    let d = tmp("link-refuse");
    let out = d.join("out");
    let o = skibot(&[
        "lower",
        "--listen",
        "0.0.0.0:0",
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("without a key"));
    let o = skibot(&["upper", "--connect", "somewhere"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--connect"));
    let short = d.join("short.key");
    std::fs::write(&short, "tiny").unwrap();
    let o = skibot(&[
        "run",
        "--split",
        "--out",
        out.to_str().unwrap(),
        "--quiet",
        "--key-file",
        short.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("at least 16"));
}

#[test]
fn a_live_run_streams_the_scene_and_the_robot_to_a_viewer() {
    use std::io::{BufRead, BufReader, Read, Write};
    let d = tmp("live");
    let out = d.join("out");
    let mut child = Command::new(env!("CARGO_BIN_EXE_skibot"))
        .args(["run", "--live", "--port", "0", "--quiet", "--no-figures"])
        .args(["--set", "sim.duration_s=2", "--out", out.to_str().unwrap()])
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(child.stdout.take().unwrap());
    let mut first = String::new();
    lines.read_line(&mut first).unwrap();
    let addr = first
        .split("http://")
        .nth(1)
        .and_then(|r| r.split('/').next())
        .unwrap_or_else(|| panic!("no address in {first:?}"))
        .to_string();
    // the page
    let mut tcp = std::net::TcpStream::connect(&addr).unwrap();
    write!(
        tcp,
        "GET / HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n"
    )
    .unwrap();
    let mut page = String::new();
    tcp.read_to_string(&mut page).unwrap();
    assert!(page.starts_with("HTTP/1.1 200") && page.contains("/live"));
    // the stream: the scene, frames about every 1/30 s, the end
    let (mut ws, _) = tungstenite::connect(format!("ws://{addr}/live")).unwrap();
    let mut kinds = Vec::new();
    let mut last_t = -1.0;
    while let Ok(m) = ws.read() {
        let tungstenite::Message::Text(t) = m else {
            continue;
        };
        let v: serde_json::Value = serde_json::from_str(t.as_str()).unwrap();
        let kind = v["type"].as_str().unwrap().to_string();
        if kind == "frame" {
            let t = v["t"].as_f64().unwrap();
            assert!(t > last_t);
            last_t = t;
            assert_eq!(v["boxes"].as_array().unwrap().len(), 6);
        }
        if kind == "scene" {
            assert!(v["slope"].as_array().unwrap().len() > 1000);
            assert_eq!(v["fences"].as_array().unwrap().len(), 12);
        }
        let end = kind == "end";
        kinds.push(kind);
        if end {
            break;
        }
    }
    assert_eq!(kinds.first().map(String::as_str), Some("scene"));
    assert_eq!(kinds.last().map(String::as_str), Some("end"));
    let frames = kinds.iter().filter(|k| *k == "frame").count();
    // 2 s at 30 frames a second; a viewer that reads slowly may miss some, this one does not
    assert!((55..=62).contains(&frames), "{frames} frames");
    assert!(child.wait().unwrap().success());
    assert!(out.join("summary.json").exists());
}

/// `--live --foxglove-port 0` also serves the run through the Foxglove SDK's WebSocket server:
/// a client with Foxglove's subprotocol is told of the topics, subscribes, and gets the robot's
/// transforms, bodies and state as the run goes, and the slope's mesh with the fences (the
/// page's stream drained beside it).
#[test]
fn a_live_run_streams_to_a_foxglove_client() {
    use std::io::{BufRead, BufReader};
    use tungstenite::client::IntoClientRequest;
    let d = tmp("live-foxglove");
    let out = d.join("out");
    let mut child = Command::new(env!("CARGO_BIN_EXE_skibot"))
        .args([
            "run",
            "--live",
            "--port",
            "0",
            "--foxglove-port",
            "0",
            "--quiet",
        ])
        .args([
            "--no-figures",
            "--set",
            "sim.duration_s=2",
            "--out",
            out.to_str().unwrap(),
        ])
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(child.stdout.take().unwrap());
    let mut address = |prefix: &str| {
        let mut line = String::new();
        lines.read_line(&mut line).unwrap();
        line.split(prefix)
            .nth(1)
            .and_then(|r| r.split([' ', '/']).next())
            .unwrap_or_else(|| panic!("no {prefix} address in {line:?}"))
            .to_string()
    };
    let fox = address("ws://");
    let page = address("http://");
    let mut req = format!("ws://{fox}/").into_client_request().unwrap();
    req.headers_mut()
        .insert("Sec-WebSocket-Protocol", "foxglove.sdk.v1".parse().unwrap());
    let (mut ws, _) = tungstenite::connect(req).unwrap();
    // the server's advertisements, then a subscription to each topic
    let mut topics: std::collections::BTreeMap<u64, String> = Default::default();
    while topics.len() < 4 {
        let tungstenite::Message::Text(t) = ws.read().unwrap() else {
            continue;
        };
        let v: serde_json::Value = serde_json::from_str(t.as_str()).unwrap();
        if v["op"] == "advertise" {
            for c in v["channels"].as_array().unwrap() {
                topics.insert(
                    c["id"].as_u64().unwrap(),
                    c["topic"].as_str().unwrap().into(),
                );
            }
        }
    }
    let names: Vec<&str> = topics.values().map(String::as_str).collect();
    for t in ["/tf", "/skibot/robot", "/skibot/scene", "/skibot/state"] {
        assert!(names.contains(&t), "{names:?}");
    }
    let subs: Vec<serde_json::Value> = topics
        .keys()
        .map(|&id| serde_json::json!({"id": id, "channelId": id}))
        .collect();
    ws.send(tungstenite::Message::Text(
        serde_json::json!({"op": "subscribe", "subscriptions": subs})
            .to_string()
            .into(),
    ))
    .unwrap();
    // the page starts the run; its stream is drained on a thread
    let (mut pws, _) = tungstenite::connect(format!("ws://{page}/live")).unwrap();
    let drain = std::thread::spawn(move || while pws.read().is_ok() {});
    let mut counts: std::collections::BTreeMap<String, usize> = Default::default();
    let mut last_t = -1.0;
    while let Ok(m) = ws.read() {
        let tungstenite::Message::Binary(b) = m else {
            continue;
        };
        // message data: opcode 1, subscription id (u32), log time (u64), payload
        assert_eq!(b[0], 1);
        let sub = u32::from_le_bytes([b[1], b[2], b[3], b[4]]) as u64;
        let topic = topics[&sub].clone();
        if topic == "/skibot/scene" {
            // the slope's mesh and the fences, in Foxglove's SceneUpdate
            use foxglove::Decode;
            let u = foxglove::schemas::SceneUpdate::decode(&b[13..]).unwrap();
            let ids: Vec<&str> = u.entities.iter().map(|e| e.id.as_str()).collect();
            assert_eq!(ids, ["slope", "fences"]);
            let points = &u.entities[0].triangles[0].points;
            assert!(points.len() > 1000 && points.len() % 3 == 0);
            // the default slope falls 7 degrees along x
            let (lo, hi) = points
                .iter()
                .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.x), b.max(p.x)));
            let low = points.iter().find(|p| p.x == hi).unwrap().z;
            let high = points.iter().find(|p| p.x == lo).unwrap().z;
            let fall = (high - low) / (hi - lo);
            assert!((fall - 7f64.to_radians().tan()).abs() < 0.01, "{fall}");
            assert_eq!(u.entities[1].cubes.len(), 4 * 3);
        }
        if topic == "/skibot/state" {
            let v: serde_json::Value = serde_json::from_slice(&b[13..]).unwrap();
            let t = v["t"].as_f64().unwrap();
            assert!(t > last_t && v["cop_ratio"].as_f64().unwrap() < 1.5);
            last_t = t;
        }
        *counts.entry(topic).or_default() += 1;
    }
    drain.join().unwrap();
    assert!(child.wait().unwrap().success());
    // 2 s at the live view's 30 frames a second (the scene when the client subscribed); a loaded machine
    // may cut the last few off when the server stops (the SDK closes its clients then)
    for t in ["/tf", "/skibot/robot", "/skibot/state"] {
        assert!(
            (40..=62).contains(&counts.get(t).copied().unwrap_or(0)),
            "{counts:?}"
        );
    }
    assert!(
        counts.get("/skibot/scene").copied() == Some(1),
        "{counts:?}"
    );
    assert!(last_t > 1.5, "{last_t}");
}

/// A Foxglove port that is taken is refused naming it, before the run starts.
#[test]
fn a_taken_foxglove_port_is_refused_by_name() {
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = taken.local_addr().unwrap().port().to_string();
    let out = tmp("foxglove-taken");
    let o = skibot(&[
        "run",
        "--live",
        "--foxglove-port",
        &port,
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains(&format!("--foxglove-port {port}")), "{err}");
    assert!(!out.join("summary.json").exists());
}

/// `--async-upper` only where there is an upper level to not wait for, at the wall clock:
/// without `--split` it is refused naming it, and without `--realtime` clap refuses it.
#[test]
fn async_upper_is_refused_where_it_cannot_apply() {
    let out = tmp("async-alone");
    let o = skibot(&[
        "run",
        "--realtime",
        "--async-upper",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("--async-upper") && err.contains("--split"),
        "{err}"
    );
    assert!(!out.join("summary.json").exists());
    let o = skibot(&[
        "run",
        "--split",
        "--async-upper",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("--realtime"), "{err}");
}

/// A run that saves camera and chase frames puts them into run.mcap as
/// `foxglove.CompressedImage`, one message per saved frame.
#[test]
fn rendered_frames_go_into_the_mcap_file() {
    let d = tmp("mcap-frames");
    let out = d.join("run");
    let o = short_run(
        &out,
        "2.0",
        &[
            "--no-figures",
            "--set",
            "perception.source=\"vision\"",
            "--set",
            "render.keep_every=5",
            "--set",
            "render.chase_every=10",
        ],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let count = |prefix: &str| {
        std::fs::read_dir(out.join("frames"))
            .unwrap()
            .filter(|e| {
                e.as_ref()
                    .unwrap()
                    .file_name()
                    .to_string_lossy()
                    .starts_with(prefix)
            })
            .count() as u64
    };
    let v = read_mcap(&out.join("run.mcap"));
    for (topic, prefix) in [("/skibot/camera", "camera_"), ("/skibot/chase", "chase_")] {
        let t = &v["topics"][topic];
        assert_eq!(t["schema"], "foxglove.CompressedImage", "{v}");
        assert!(count(prefix) >= 5);
        assert_eq!(t["count"].as_u64(), Some(count(prefix)), "{topic}");
        assert_eq!(t["images"], serde_json::json!(["png 320x200"]));
    }
    assert_eq!(v["ordered"], true);
    // the images valid against Foxglove's own CompressedImage schema, as every message
    assert_eq!(v["invalid"], serde_json::json!({}), "{v}");
}

/// The vision commands that take a scenario check it as `run` does, with their flags in it: a
/// setting out of its range is refused by name (exit code 2), not used.
#[test]
fn vision_commands_refuse_an_invalid_scenario_by_name() {
    let bad = tmp("vision-invalid").join("bad.toml");
    std::fs::write(&bad, "[detector]\nrefined_aspect = [2.0, 0.5]\n").unwrap();
    let bad = bad.to_str().unwrap();
    let set = format!("{}/../../assets/vision-set", env!("CARGO_MANIFEST_DIR"));
    let image = format!("{set}/frame_0000.jpg");
    for args in [
        vec!["vision", "eval", bad, "--images", &set],
        vec!["vision", "detect", "--scenario", bad, &image],
    ] {
        let o = skibot(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains("detector.refined_aspect"), "{args:?}: {err}");
    }
    // a flag's value is checked with the scenario it goes into
    let o = skibot(&["vision", "detect", "--pitch-deg", "500", &image]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("camera.pitch_deg"), "{err}");
    // and so is an override of the eval's scenario, which the eval then uses
    let o = skibot(&[
        "vision",
        "eval",
        "--images",
        &set,
        "--set",
        "detector.refined_aspect=[2.0, 0.5]",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("detector.refined_aspect"), "{err}");
    let score = |extra: &[&str]| {
        let mut args = vec!["vision", "eval", "--images", &set];
        args.extend_from_slice(extra);
        let o = skibot(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        r["detected_within_15m"].as_u64().unwrap()
    };
    // no fence has that much contrast: none found
    assert!(score(&[]) > 0);
    assert_eq!(score(&["--set", "detector.levels=[0.99]"]), 0);
}
