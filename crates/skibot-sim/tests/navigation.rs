//! Navigation through gates (issue 3): the default course, generated courses, the two virtual
//! goals, and the estimates navigation builds from the robot's own sensors.

use std::path::Path;

use skibot_sim::{Outcome, Scenario, Simulation, Summary};

fn run(s: &Scenario) -> (Summary, Simulation) {
    let mut s = s.clone();
    s.resolve();
    let terrain = s.validate(Path::new("."), "test").expect("valid");
    let mut sim = Simulation::new(&s, terrain);
    let summary = sim.run::<Vec<u8>>(None, |_| {}).expect("runs");
    (summary, sim)
}

#[test]
fn generated_courses_are_skied() {
    // every generated course the feasibility test calls feasible is finished, all gates passed
    let base = Scenario::from_toml(
        "[course.generator]\ngates = 6\n[sim]\nduration_s = 60.0\n",
        "gen",
    )
    .unwrap();
    let (mut feasible, mut finished) = (0, 0);
    for seed in 1..=10 {
        let mut s = base.clone();
        s.seed = seed;
        let (sum, _) = run(&s);
        assert_eq!(sum.gates_total, 6);
        println!(
            "seed {seed}: feasible {:?}, {:?}, {}/6 gates, {:.1} s",
            sum.course_feasible, sum.outcome, sum.gates_passed, sum.time_s
        );
        if sum.course_feasible == Some(true) {
            feasible += 1;
            finished += usize::from(sum.outcome == Outcome::Finished && sum.gates_passed == 6);
        }
    }
    assert!(feasible >= 3, "{feasible}/10 generated courses feasible");
    assert_eq!(
        finished, feasible,
        "{finished} of {feasible} feasible courses finished"
    );
}

#[test]
fn the_shifted_virtual_goal_passes_closer_than_the_basic_one() {
    let shifted_s =
        Scenario::from_toml("[navigation]\nvariant = \"shifted\"\n", "shifted").unwrap();
    let (shifted, _) = run(&shifted_s);
    let basic_s = Scenario::from_toml("[navigation]\nvariant = \"basic\"\n", "basic").unwrap();
    let (basic, _) = run(&basic_s);
    let first = |s: &Summary| s.gates.first().map(|g| g.clearance_m).unwrap_or(f64::NAN);
    println!(
        "shifted: {:?} {}/4 in {:.1} s, first clearance {:.2} m; basic: {:?} {}/4, first clearance {:.2} m",
        shifted.outcome, shifted.gates_passed, shifted.time_s, first(&shifted),
        basic.outcome, basic.gates_passed, first(&basic)
    );
    assert_eq!(shifted.outcome, Outcome::Finished);
    // the basic circle is centred on the gate, at 1.4 times the smallest radius: far wider than
    // this course allows
    assert!(basic.gates_passed < shifted.gates_passed);
    let wide = first(&basic);
    assert!(
        wide.is_nan() || wide > 2.0 * first(&shifted),
        "basic passes {wide} m wide"
    );
}

#[test]
fn navigation_sees_the_gates_through_perception_only() {
    // a camera that sees nothing beyond 1 m cannot find the gates
    let blind = Scenario::from_toml("[perception]\nrange_m = 1.0\n", "blind").unwrap();
    let (s, _) = run(&blind);
    assert_eq!(s.gates_passed, 0, "{:?}", s.gates);
}

#[test]
fn dead_reckoning_and_gate_estimates_track_the_truth() {
    let (s, sim) = run(&Scenario::default());
    assert_eq!(s.outcome, Outcome::Finished);
    let truth = &sim.scenario.course.gates;
    let est = sim.landmarks();
    assert!(est.len() >= truth.len());
    for g in truth {
        let nearest = est
            .iter()
            .map(|l| ((l.x - g.x_m).powi(2) + (l.y - g.y_m).powi(2)).sqrt())
            .fold(f64::INFINITY, f64::min);
        println!(
            "gate ({:.1}, {:.1}): nearest estimate {:.2} m away",
            g.x_m, g.y_m, nearest
        );
        assert!(nearest < 1.5);
    }
}

#[test]
fn flipped_sides_are_skied_the_other_way_round() {
    // the same gates with the rule flipped: blue kept on the skier's right
    let mut s = Scenario::default();
    s.course.flip_sides = true;
    for g in &mut s.course.gates {
        g.color = match g.color {
            skibot_world::GateColor::Blue => skibot_world::GateColor::Red,
            skibot_world::GateColor::Red => skibot_world::GateColor::Blue,
        };
    }
    let (sum, _) = run(&s);
    assert_eq!(sum.outcome, Outcome::Finished, "{:?}", sum.gates);
    assert_eq!(sum.gates_passed, 4);
}

#[test]
fn the_default_course_passes_with_vision_perception() {
    // the camera's rendered frames through the detector, one frame late, instead of the
    // geometric model
    let s = Scenario::from_toml("[perception]\nsource = \"vision\"\n", "vision").unwrap();
    let (sum, _) = run(&s);
    println!(
        "vision: {:?}, {}/4 gates in {:.1} s",
        sum.outcome, sum.gates_passed, sum.time_s
    );
    assert_eq!(sum.outcome, Outcome::Finished);
    assert_eq!(sum.gates_passed, 4);
}

#[test]
fn vision_sees_with_the_robots_own_roll_and_reports_lost_gates_as_the_paper_does() {
    let mut s = Scenario::from_toml("[perception]\nsource = \"vision\"\n", "vision").unwrap();
    s.resolve();
    let terrain = s.validate(Path::new("."), "test").expect("valid");
    let mut sim = Simulation::new(&s, terrain);
    let (mut n, mut err2, mut worst) = (0usize, 0.0, 0.0f64);
    let (mut lost, mut tracked) = (0usize, 0usize);
    let mut dist_err: Vec<f64> = Vec::new();
    let mut detected = 0;
    while sim.outcome().is_none() {
        let r = *sim.step().expect("steps");
        detected += sim.detections().len();
        if r.tick.is_multiple_of(100) {
            // the detector's expected image roll, theta + q3 + psi from the lower level's
            // report, against the camera's true roll
            let l = sim.lower_state();
            let e = l.theta + l.torso + l.psi - sim.camera_pose().roll;
            n += 1;
            err2 += e * e;
            worst = worst.max(e.abs());
            let t = r.perception.target;
            if t.confidence == 0.0 {
                assert_eq!(t.bearing, 0.0);
                assert_eq!(t.distance, s.tracker.max_distance_m);
                lost += 1;
            } else {
                assert!(
                    t.distance > 0.0 && t.distance <= s.perception.range_m,
                    "{t:?}"
                );
                tracked += 1;
                // against the true distance from the camera to the gate in that direction
                // (the frame is one step old: half a metre of travel at most)
                let cam = sim.camera_pose();
                let truth = s
                    .course
                    .gates
                    .iter()
                    .map(|g| {
                        let (dx, dy) = (g.x_m - cam.position[0], g.y_m - cam.position[1]);
                        let b = dy.atan2(dx) - cam.heading;
                        ((dx * dx + dy * dy).sqrt(), b.sin().atan2(b.cos()))
                    })
                    .filter(|(_, b)| (b - t.bearing).abs() < 0.1)
                    .map(|(d, _)| d)
                    .min_by(|a, b| (a - t.distance).abs().total_cmp(&(b - t.distance).abs()));
                if let Some(d) = truth {
                    dist_err.push((t.distance - d).abs() / d);
                }
            }
        }
    }
    let rms = (err2 / n as f64).sqrt();
    dist_err.sort_by(|a, b| a.total_cmp(b));
    let median = dist_err[dist_err.len() / 2];
    println!(
        "roll error rms {:.2} deg, worst {:.2} deg; target tracked {tracked}, lost {lost}; \
         distance error median {:.1} % over {}",
        rms.to_degrees(),
        worst.to_degrees(),
        100.0 * median,
        dist_err.len()
    );
    assert!(dist_err.len() > tracked / 2);
    assert!(detected > 0);
    assert!(median < 0.06, "median distance error {median}");
    assert!(rms < 1.5f64.to_radians(), "rms {}", rms.to_degrees());
    // the next gate is out of sight in turns and while it is too far to make out
    assert!(tracked * 10 > 3 * (tracked + lost), "{tracked} {lost}");
    assert!(lost > 0);
}

#[test]
fn kept_frames_are_the_same_for_the_same_seed() {
    let s = Scenario::from_toml(
        "[perception]\nsource = \"vision\"\n[render]\nkeep_every = 60\nchase_every = 90\n[sim]\nduration_s = 6.0\n",
        "frames",
    )
    .unwrap();
    let frames = |s: &Scenario| {
        let mut s = s.clone();
        s.resolve();
        let terrain = s.validate(Path::new("."), "test").expect("valid");
        let mut sim = Simulation::new(&s, terrain);
        let mut out = Vec::new();
        sim.run_with_frames::<Vec<u8>>(
            None,
            |_| {},
            |kind, n, img| {
                out.push((kind, n, img.rgb.clone()));
                Ok(())
            },
        )
        .expect("runs");
        out
    };
    let a = frames(&s);
    assert_eq!(
        a.len(),
        3 + 2,
        "{:?}",
        a.iter().map(|f| (f.0, f.1)).collect::<Vec<_>>()
    );
    assert_eq!(a, frames(&s));
    let mut other = s.clone();
    other.seed = 2;
    assert_ne!(a, frames(&other));
}

#[test]
fn extreme_but_valid_camera_and_light_settings_run_without_panic() {
    // the edges of what validation accepts, one at a time, for a second of a vision run
    for extra in [
        "[camera]\nwidth = 16\nheight = 16\n",
        "[camera]\nwidth = 1024\nheight = 16\nfov_deg = 170.0\n",
        "[camera]\nfov_deg = 1.0\npitch_deg = -60.0\n",
        "[camera]\npitch_deg = 60.0\n",
        "[light]\nexposure = 0.0\nnoise = 50.0\n",
        "[light]\nexposure = 10.0\nsun_elevation_deg = -90.0\novercast = 1.0\n",
        "[render]\nground_cell_m = 10.0\nsurface_tolerance_px = 0.05\ndistractors = false\n",
        "[render]\ntree_spacing_m = 0.1\nmarkers_per_m = 10.0\nkeep_every = 1\nchase_every = 1\nannotate = true\n",
        "[detector]\nmin_pixels = 1\naspect = [0.01, 100.0]\n",
        "[tracker]\nlost_after_frames = 1\ngain_growing = 0.0\ngain_shrinking = 1.0\n",
    ] {
        let text = format!("[perception]\nsource = \"vision\"\n[sim]\nduration_s = 1.0\n{extra}");
        let mut s = Scenario::from_toml(&text, "edge").unwrap_or_else(|e| panic!("{extra}: {e}"));
        s.resolve();
        let terrain = s
            .validate(Path::new("."), "edge")
            .unwrap_or_else(|e| panic!("{extra}: {e}"));
        let mut sim = Simulation::new(&s, terrain);
        let mut frames = 0;
        let sum = sim
            .run_with_frames::<Vec<u8>>(None, |_| {}, |_, _, img| {
                assert_eq!(img.rgb.len(), img.width * img.height);
                frames += 1;
                Ok(())
            })
            .expect("runs");
        assert!(sum.time_s > 0.9, "{extra}: {sum:?}");
        if extra.contains("keep_every = 1") {
            assert!(frames >= 58, "{frames}");
        }
    }
}

/// The summary's feasibility verdict for `toml` on the paper's scenario.
fn verdict(toml: &str) -> (Option<bool>, Option<String>) {
    let (s, _) = run(&Scenario::from_toml(toml, "feasibility").unwrap());
    (s.course_feasible, s.course_infeasible_reason)
}

#[test]
fn the_feasibility_test_follows_the_robots_turns_at_its_speeds() {
    // the paper's course is feasible
    let (ok, why) = verdict("");
    assert_eq!(ok, Some(true), "{why:?}");
    // gates 8 m apart need turns tighter than the ski carves: named, with the gate
    let tight = "[course]\nfinish_x_m = 50.0\ngates = [{ x_m = 15.0, y_m = -1.5, color = \"blue\" }, { x_m = 23.0, y_m = 1.5, color = \"red\" }, { x_m = 31.0, y_m = -1.5, color = \"blue\" }]\n";
    let (ok, why) = verdict(tight);
    let why = why.unwrap_or_default();
    println!("8 m gates: {why}");
    assert_eq!(ok, Some(false));
    assert!(
        why.contains("gate 1") && why.contains("carving radius"),
        "{why}"
    );
    // on a 15 degree slope the robot is too fast for the margins to allow the turns
    let (ok, why) = verdict("[terrain]\nslope_deg = 15.0\n");
    let why = why.unwrap_or_default();
    println!("15 degrees: {why}");
    assert_eq!(ok, Some(false));
    assert!(why.contains("margins") || why.contains("grip"), "{why}");
}

#[test]
fn a_course_the_robot_cannot_get_down_in_time_is_not_feasible() {
    // 5 degrees against the snow's 0.09: it slows down and stops on the way, as the test says
    let (summary, _) = run(&Scenario::from_toml("[terrain]\nslope_deg = 5.0\n", "flat").unwrap());
    let why = summary.course_infeasible_reason.clone().unwrap_or_default();
    assert_eq!(summary.course_feasible, Some(false), "{why}");
    assert!(
        why.contains("stops") && why.contains("path_allowance"),
        "{why}"
    );
    assert_eq!(summary.outcome, Outcome::Timeout);
    assert!(summary.gates_passed < 4);
    // 5.5 degrees: too slow for the run's 40 s as the test reckons it (the robot itself takes
    // about 37 s: the test errs on the safe side); with a minute allowed, feasible and skied
    let (summary, _) = run(&Scenario::from_toml("[terrain]\nslope_deg = 5.5\n", "slow").unwrap());
    let why = summary.course_infeasible_reason.clone().unwrap_or_default();
    assert_eq!(summary.course_feasible, Some(false), "{why}");
    assert!(why.contains("sim.duration_s"), "{why}");
    let (summary, _) = run(&Scenario::from_toml(
        "[terrain]\nslope_deg = 5.5\n[sim]\nduration_s = 60.0\n",
        "slow",
    )
    .unwrap());
    assert_eq!(
        summary.course_feasible,
        Some(true),
        "{:?}",
        summary.course_infeasible_reason
    );
    assert_eq!(summary.outcome, Outcome::Finished);
    assert_eq!(summary.gates_passed, 4);
    // the allowance for the robot's way: a generated course on 5.8 degrees that the robot does
    // not finish in its 40 s is feasible along the lines' own length, not along the way it skis
    // (navigation leaving a gate straight on where it sees no next one, as when the allowance
    // was measured: with a gate assumed beyond sight, the default, the robot's line is shorter
    // and it finishes)
    let toml = |allowance: f64| {
        format!(
            "seed = 5006\n[terrain]\nslope_deg = 5.8\n[course.generator]\n[feasibility]\npath_allowance = {allowance}\n[navigation]\ngate_beyond_sight = false\n"
        )
    };
    let (summary, _) = run(&Scenario::from_toml(&toml(1.03), "way").unwrap());
    assert_eq!(summary.outcome, Outcome::Timeout);
    let why = summary.course_infeasible_reason.clone().unwrap_or_default();
    assert_eq!(summary.course_feasible, Some(false), "{why}");
    let (bare, _) = run(&Scenario::from_toml(&toml(1.0), "way").unwrap());
    assert_eq!(
        bare.course_feasible,
        Some(true),
        "{:?}",
        bare.course_infeasible_reason
    );
}

#[test]
fn where_the_margins_limit_the_turn_the_robot_is_not_taken_to_hold_them_to_the_last_degree() {
    // a generated course on fast snow (tuning seed 5169 of the random check): the last pairs at
    // 7-8.5 m/s, where the inclination margins limit the turns; the line needs 5 % more radius
    // than the margins allow at the last gate, and the robot, at its margins, lifts a ski there
    // and misses the gate (with navigation leaving a gate straight on where it sees no next
    // one and the torso's stabilisation taken all at once at the margins' edge, as when the
    // allowance was measured; with a gate assumed beyond sight or the stabilisation grown
    // over `control.stabilizing_blend`, the defaults, it now finishes). With the margins'
    // allowance the test calls it infeasible and says so. At the 0.30 m stance it was measured
    // at: at the default 0.20 m the robot finishes it either way.
    let toml = |allowance: f64| {
        format!(
            "seed = 5169\n[initial]\nstance_height_m = 0.3\n[programme]\nstance_height_m = 0.3\n[terrain]\nslope_deg = 6.93\nbumps_rms_m = 0.0129\n[snow]\nfriction = 0.061\n[course]\nstart_speed_mps = 1.11\n[course.generator]\n[contact]\nlateral_friction = 0.62\n[mismatch]\nmass_scale = 1.035\n[feasibility]\nmargins_allowance = {allowance}\n[navigation]\ngate_beyond_sight = false\nstance_height_m = 0.3\n[control]\nstabilizing_blend = 0.0\n"
        )
    };
    let (bare, _) = run(&Scenario::from_toml(&toml(1.0), "margins").unwrap());
    assert_eq!(
        bare.course_feasible,
        Some(true),
        "{:?}",
        bare.course_infeasible_reason
    );
    assert_eq!(bare.outcome, Outcome::MissedGate);
    let default = skibot_sim::feasibility::FeasibilityParams::default().margins_allowance;
    let mut s = Scenario::from_toml(&toml(default), "margins").unwrap();
    s.resolve();
    let terrain = s.validate(Path::new("."), "test").unwrap();
    let f = skibot_sim::feasibility::assess(&s, &terrain).expect("gates");
    assert!(!f.feasible);
    assert!(f.reason.contains("inclination margins"), "{}", f.reason);
}

#[test]
fn the_generator_makes_feasible_and_infeasible_courses() {
    let base = Scenario::from_toml("[course.generator]\ngates = 6\n", "gen").unwrap();
    let (mut yes, mut no) = (0, 0);
    for seed in 1..=20 {
        let mut s = base.clone();
        s.seed = seed;
        s.resolve();
        let terrain = s.validate(Path::new("."), "test").expect("valid");
        match skibot_sim::feasibility::assess(&s, &terrain).map(|f| f.feasible) {
            Some(true) => yes += 1,
            Some(false) => no += 1,
            None => panic!("generated courses have gates"),
        }
    }
    println!("of 20 generated courses, {yes} feasible and {no} not");
    assert!(yes >= 3 && no >= 3, "{yes} feasible, {no} not");
}

#[test]
fn the_quickest_line_down_the_fall_line_is_the_straight_descent() {
    // a blue fence (passed on its right, at smaller y) and a red one (passed at larger y) whose
    // ends stand 0.35 m either side of the fall line, with the line's closest crossing 0.35 m
    // beyond them: that crossing is on the fall line, so the quickest line is the straight run
    // down it (speed from the slope, friction, drag)
    let s = Scenario::from_toml(
        "[course]\nfinish_x_m = 60.0\ngates = [{ x_m = 20.0, y_m = 0.65, color = \"blue\" }, { x_m = 40.0, y_m = -0.65, color = \"red\" }]\n[optimal]\nmin_clearance_m = 0.35\n",
        "straight",
    )
    .unwrap();
    let terrain = s.validate(Path::new("."), "test").unwrap();
    let o = skibot_sim::optimal::optimal_line(&s, &terrain).unwrap();
    // the straight descent by the same point mass, integrated finely
    let (g, a) = (s.snow.gravity_mps2, s.terrain.slope_deg.to_radians());
    let m: f64 = 19.0;
    let k = 0.5 * s.snow.air_density_kgm3 * s.snow.drag_area_m2 / m;
    let (mut x, mut v, mut t) = (s.course.start_x_m, s.course.start_speed_mps, 0.0);
    let ds = 1e-3;
    while x < s.course.finish_x_m {
        let acc = g * (a.sin() - s.snow.friction * a.cos()) - k * v * v;
        let v1 = (v * v + 2.0 * acc * ds).sqrt();
        t += 2.0 * ds / (v + v1);
        v = v1;
        x += ds * a.cos();
    }
    println!("quickest line {:.3} s, straight descent {t:.3} s", o.time_s);
    assert!(o.gates.iter().all(|g| g[1].abs() < 1e-9), "{:?}", o.gates);
    assert!((o.time_s - t).abs() < 2e-3 * t, "{} vs {t}", o.time_s);
}

#[test]
fn navigation_is_no_quicker_than_the_quickest_line_and_a_finer_search_no_slower() {
    let s = Scenario::default();
    let (sum, _) = run(&s);
    let o = sum
        .optimal_time_s
        .expect("the default run has a quickest line");
    println!(
        "navigation {:.2} s, quickest line {o:.2} s ({:.3})",
        sum.time_s,
        sum.time_s / o
    );
    assert_eq!(sum.outcome, Outcome::Finished);
    // the robot's own run is no quicker than the quickest line for it
    assert!(sum.time_s > o, "{} vs {o}", sum.time_s);
    let fine = Scenario::from_toml(
        "[optimal]\nlateral_step_m = 0.1\nlateral_steps = 24\nheading_step_deg = 2.5\nheading_steps = 16\n",
        "fine",
    )
    .unwrap();
    let terrain = fine.validate(Path::new("."), "test").unwrap();
    let f = skibot_sim::optimal::optimal_line(&fine, &terrain).unwrap();
    println!("finer search {:.3} s", f.time_s);
    assert!(f.time_s <= o * 1.002, "{} vs {o}", f.time_s);
}

#[test]
fn a_robot_that_changes_edges_faster_has_no_slower_quickest_line() {
    // the yardstick is a bound on what the robot can do: a quicker edge change adds lines
    // (the slow change stays possible) and removes none; the search's grid and its
    // label-setting approximation leave some noise, bounded here
    let time = |slew: f64| {
        let s = Scenario::from_toml(
            &format!("[control]\ninclination_slew_rate = {slew}\n"),
            "slew",
        )
        .unwrap();
        let terrain = s.validate(Path::new("."), "test").unwrap();
        skibot_sim::optimal::optimal_line(&s, &terrain)
            .unwrap()
            .time_s
    };
    let slow = time(0.3);
    for slew in [0.35, 0.4, 0.5, 0.6, 1.0, 2.0] {
        let t = time(slew);
        println!("slew {slew} rad/s: {t:.3} s (0.3 rad/s: {slow:.3} s)");
        assert!(t <= slow * 1.005, "slew {slew}: {t} vs {slow}");
    }
}

#[test]
fn the_remembered_quickest_line_is_the_computed_one_and_follows_what_it_depends_on() {
    let line = |toml: &str, seed: u64| {
        let mut s = Scenario::from_toml(toml, "memo").unwrap();
        s.seed = seed;
        s.resolve();
        let terrain = s.validate(Path::new("."), "test").unwrap();
        (
            skibot_sim::optimal::optimal_line(&s, &terrain),
            skibot_sim::optimal::optimal_line_remembered(&s, &terrain),
        )
    };
    // computed and remembered agree, on the first call and on a later seed of the same course
    let (a, b) = line("", 1);
    assert_eq!(a, b);
    let (c, d) = line("", 2);
    assert_eq!(c, d);
    assert_eq!(a, c, "the seed's bumps do not move the line");
    // another slope, another friction, another course: each computed anew
    for toml in [
        "[terrain]\nslope_deg = 9.0\n",
        "[snow]\nfriction = 0.1\n",
        "[course.generator]\ngates = 5\n",
    ] {
        let (e, f) = line(toml, 1);
        assert_eq!(e, f, "{toml}");
        let (te, ta) = (e.expect(toml).time_s, a.clone().expect("default").time_s);
        assert_ne!(te, ta, "{toml}");
    }
    // a generated course follows the seed: so does its line
    let (g1, _) = line("[course.generator]\ngates = 5\n", 1);
    let (g2, h2) = line("[course.generator]\ngates = 5\n", 2);
    assert_eq!(g2, h2);
    assert_ne!(g1, g2);
}

#[test]
fn the_remembered_turn_limits_are_the_computed_ones_and_follow_what_they_depend_on() {
    let limits = |toml: &str| {
        let s = Scenario::from_toml(toml, "memo").unwrap();
        (
            skibot_sim::optimal::turn_limits(&s, skibot_sim::optimal::TURN_LIMITS_MAX_MPS),
            skibot_sim::optimal::turn_limits_remembered(&s),
        )
    };
    let (a, b) = limits("");
    assert_eq!(a, b);
    assert_eq!(a, limits("").1, "remembered on a second call");
    // the edge change follows the lower level's gains; the turns follow the margins
    for toml in [
        "[control]\nkp_inclination = 50.0\n",
        "[control]\nmargin_zmp_fraction = 0.4\n",
    ] {
        let (c, d) = limits(toml);
        assert_eq!(c, d, "{toml}");
        assert_ne!(c, a, "{toml}");
    }
    // a stiffer inclination law changes edges quicker at speed
    let (stiff, _) = limits("[control]\nkp_inclination = 50.0\n");
    assert!(stiff.edge_change_at(7.0) < a.edge_change_at(7.0));
    // at speed, where the margins narrow, the path's curvature changes sides more slowly than
    // at low speed, where it changes while the inclination passes through the few degrees in
    // which the carving ski gains nearly all its curvature
    assert!(a.edge_change_at(7.0) > a.edge_change_at(3.0), "{a:?}");
}

#[test]
fn the_feasibility_test_allows_for_passing_wide_at_speed() {
    let s = Scenario::from_toml("[terrain]\nslope_deg = 8.0\n", "wide").unwrap();
    let terrain = s.validate(Path::new("."), "test").unwrap();
    let f = skibot_sim::feasibility::assess(&s, &terrain).expect("gates");
    // the first pair starts where the robot starts; later ones up to how wide it may pass
    // the gate before, growing with the speed
    assert_eq!(f.pairs[0].allowance_m, 0.0);
    for w in f.pairs.windows(2) {
        assert!(w[1].allowance_m > 0.0, "{f:?}");
        if w[1].speed_mps > w[0].speed_mps + 0.5 && w[0].gate > 0 {
            assert!(w[1].allowance_m > w[0].allowance_m, "{f:?}");
        }
    }
    // at the speeds the margins narrow the edge change takes metres
    let fast = f.pairs.last().expect("pairs");
    assert!(fast.speed_mps > 5.0 && fast.edge_change_m > 1.0, "{fast:?}");
}

#[test]
fn the_feasibility_test_reckons_with_the_skis_the_robot_has() {
    // four gates 12 m apart, +-1.5 m: the robot's own model of its ski turns the line at the
    // least clearance navigation keeps, the skis it has (5 % wider by default) do not
    let gates = "[course]\nfinish_x_m = 66.0\ngates = [{ x_m = 15.0, y_m = -1.5, color = \"blue\" }, { x_m = 27.0, y_m = 1.5, color = \"red\" }, { x_m = 39.0, y_m = -1.5, color = \"blue\" }, { x_m = 51.0, y_m = 1.5, color = \"red\" }]\n";
    let assess = |mismatch: &str| {
        let s = Scenario::from_toml(&format!("{gates}{mismatch}"), "skis").unwrap();
        let terrain = s.validate(Path::new("."), "test").unwrap();
        skibot_sim::feasibility::assess(&s, &terrain).expect("gates")
    };
    let exact = assess("[mismatch]\nsidecut_radius_scale = 1.0\n");
    let wider = assess("");
    println!("as modelled: {}; as built: {}", exact.reason, wider.reason);
    assert!(exact.feasible, "{}", exact.reason);
    assert!(!wider.feasible);
    assert!(wider.reason.contains("carving radius"), "{}", wider.reason);
    // the turns it reckons with are the skis' as built: 5 % wider at the deepest edging
    let r = |f: &skibot_sim::feasibility::Feasibility| f.pairs[1].robot_radius_m;
    assert!(
        (r(&wider) / r(&exact) - 1.05).abs() < 0.01,
        "{} {}",
        r(&wider),
        r(&exact)
    );
    // where it narrows the passing point it follows navigation, which plans with its own
    // model: the model's turns fit the line 0.5 m off the fence, so navigation keeps it there,
    // and the skis as built fall short of it (narrowed to 0.35 m, they would reach it)
    assert!(wider.reason.contains("0.50 m off"), "{}", wider.reason);
}
