//! Whole runs: what the issue asks the simulator and the low-level controller to show.

use std::path::Path;

use skibot_sim::{Outcome, Scenario, Simulation, Summary};

/// Issue 2's carving scenario with `toml` on top.
fn scenario(toml: &str) -> Scenario {
    Scenario::from_toml(&format!("preset = \"carving\"\n{toml}"), "test")
        .expect("test scenario parses")
}

fn run(s: &Scenario) -> Summary {
    let terrain = s
        .validate(Path::new("."), "test")
        .expect("test scenario is valid");
    let mut sim = Simulation::new(s, terrain);
    sim.run::<Vec<u8>>(None, |_| {}).expect("run completes")
}

fn run_logged(s: &Scenario) -> (Summary, Vec<u8>) {
    let terrain = s
        .validate(Path::new("."), "test")
        .expect("test scenario is valid");
    let mut sim = Simulation::new(s, terrain);
    let mut log = Vec::new();
    let summary = sim.run(Some(&mut log), |_| {}).expect("run completes");
    (summary, log)
}

#[test]
fn the_carving_run_finishes_upright_within_the_stable_region() {
    let s = run(&Scenario::carving());
    println!("{s:#?}");
    assert_eq!(s.outcome, Outcome::Finished);
    // the commanded smallest radius is not feasible at these speeds: the margins limit the
    // inclination most of the time
    assert!(
        s.margin_limited_fraction > 0.5,
        "{}",
        s.margin_limited_fraction
    );
    // the controller's ZMP stays inside its 0.6 b_sr saturation, the torso bringing it back
    // toward 0.5 b_sr; the true centre of pressure never leaves the skis
    assert!(
        s.model_max_zmp_deviation_ratio < 0.6,
        "{}",
        s.model_max_zmp_deviation_ratio
    );
    assert!(s.max_zmp_deviation_ratio < 1.0, "a ski came off the snow");
    assert!(
        s.time_beyond_half_fraction < 0.05,
        "{}",
        s.time_beyond_half_fraction
    );
    assert!(
        s.max_speed_mps > 3.0,
        "speed rises from the 2 m/s start: {}",
        s.max_speed_mps
    );
}

#[test]
fn a_locked_torso_lets_the_zmp_deviate_further() {
    let free = run(&Scenario::carving());
    let locked = run(&scenario("[control]\ntorso_locked = true\n"));
    println!(
        "torso controlled / locked: model ZMP max/b_sr {:.3} / {:.3}; true CoP max/b_sr {:.3} / {:.3}; \
         time beyond 0.5 b_sr {:.3} / {:.3}",
        free.model_max_zmp_deviation_ratio,
        locked.model_max_zmp_deviation_ratio,
        free.max_zmp_deviation_ratio,
        locked.max_zmp_deviation_ratio,
        free.time_beyond_half_fraction,
        locked.time_beyond_half_fraction
    );
    assert_eq!(locked.outcome, Outcome::Finished);
    assert!(locked.model_max_zmp_deviation_ratio > free.model_max_zmp_deviation_ratio);
    assert!(locked.time_beyond_half_fraction > 5.0 * free.time_beyond_half_fraction);
    // and within the controlled run, the same leg motion with the torso fixed (fig. 17)
    assert!(free.fixed_torso_max_zmp_deviation_ratio > free.model_max_zmp_deviation_ratio);
}

#[test]
fn compliance_lowers_the_peak_ski_force_on_rough_snow() {
    // over ten seeds of 2 cm RMS bumps: the mean of each run's peak ski force
    let rough = "[terrain]\nbumps_rms_m = 0.02\n";
    let peak = |extra: &str| {
        (1..=10)
            .map(|seed| {
                let mut s = scenario(&format!("{rough}{extra}"));
                s.seed = seed;
                run(&s).max_ski_force_n
            })
            .sum::<f64>()
            / 10.0
    };
    let with = peak("");
    let without = peak("[control]\ncompliance = false\n");
    println!(
        "mean peak ski force on 2 cm RMS bumps: compliance {with:.1} N, without {without:.1} N"
    );
    assert!(with < without);
}

#[test]
fn an_uncontrolled_robot_in_a_turn_falls() {
    let s = run(&scenario(
        "[control]\nenabled = false\n[initial]\ninclination_deg = 15.0\n",
    ));
    assert_eq!(s.outcome, Outcome::Fell);
    // and kinematic radius tracking without the stability rules takes the true centre of
    // pressure beyond half the support for much of the run, where the rules keep it inside
    // (at the default 0.20 m stance it no longer rides on one ski here: 0.80 b_sr at most and
    // 0.57 of the run beyond half, against 0.53 and 0.002 with the rules; at 0.30 m it did)
    let free = run(&scenario("[control]\nstability = false\n"));
    let kept = run(&scenario(""));
    println!(
        "without the stability rules: {:?}, beyond half the support {:.2} of the run; with them {:.3}",
        free.outcome, free.time_beyond_half_fraction, kept.time_beyond_half_fraction
    );
    assert!(free.time_beyond_half_fraction > 0.3);
    assert!(kept.time_beyond_half_fraction < 0.05);
    assert!(free.max_zmp_deviation_ratio > kept.max_zmp_deviation_ratio + 0.2);
    assert!(free.min_stability_index < kept.min_stability_index - 0.2);
    assert!(kept.min_stability_index > 0.3);
}

#[test]
fn the_same_seed_gives_the_same_log_byte_for_byte() {
    let s = scenario("[sim]\nduration_s = 4.0\nlog_every = 1\n");
    let (a, la) = run_logged(&s);
    let (b, lb) = run_logged(&s);
    assert_eq!(a, b);
    assert!(la.len() > 100_000);
    assert!(la == lb, "logs differ");
    let mut other = s.clone();
    other.seed = 2;
    let (_, lc) = run_logged(&other);
    assert!(la != lc, "a different seed must change the run");
}

/// Largest difference in path position and inclination between two logs (same rows).
fn divergence(a: &[u8], b: &[u8]) -> (f64, f64, usize) {
    let parse = |l: &[u8]| -> Vec<Vec<f64>> {
        String::from_utf8_lossy(l)
            .lines()
            .skip(1)
            .map(|r| {
                r.split(',')
                    .map(|v| v.parse().unwrap_or(f64::NAN))
                    .collect()
            })
            .collect()
    };
    let (ra, rb) = (parse(a), parse(b));
    let (mut dp, mut dth) = (0.0f64, 0.0f64);
    for (x, y) in ra.iter().zip(rb.iter()) {
        dp = dp.max(((x[1] - y[1]).powi(2) + (x[2] - y[2]).powi(2)).sqrt());
        dth = dth.max((x[43] - y[43]).abs());
    }
    (dp, dth, ra.len().min(rb.len()))
}

#[test]
fn halving_the_physics_step_changes_the_run_little() {
    // no sensor noise, turns switched by time (not by the 30 Hz heading estimate), and margins
    // without the reserve for the measured ZMP's swing (an envelope of the force sensors' quick
    // part, which the contacts' sub-steps resolve differently), so that only the integration
    // differs; at a 0.30 m stance: at the default 0.20 m the runs fall into two groups that
    // do not order by step size (4, 8 and 64 sub-steps within 0.4 mm of path of each other,
    // 2 and 32 within 0.8 mm of 16, the groups 5 mm apart), parting where the margins that limit
    // this turn differ by a few 1e-4 rad (from 3 s on) and the inclination follows them
    let base = "[initial]\nstance_height_m = 0.3\n[control]\nmargin_swing_reserve = 0.0\n[programme]\nstance_height_m = 0.3\nby = \"time\"\nsegments = [{ length = 1.0, turn = \"straight\" }, { length = 2.0, turn = \"left\" }, { length = 2.0, turn = \"right\" }]\n[sim]\nduration_s = 8.0\nlog_every = 10\n[sensors]\ngyro_noise_rad_s = 0.0\ngyro_bias_rad_s = 0.0\ngyro_bias_walk = 0.0\ninclination_noise_rad = 0.0\ninclination_drift = 0.0\nforce_noise_n = 0.0\nforce_spike_rate_hz = 0.0\ngps_noise_mps = 0.0\n";
    let with = |n: usize| scenario(&base.replace("[sim]\n", &format!("[sim]\nsubsteps = {n}\n")));
    let (_, l2) = run_logged(&with(2));
    let (_, l4) = run_logged(&with(4));
    let (_, l8) = run_logged(&with(8));
    let (_, l16) = run_logged(&with(16));
    let (p2, t2, n) = divergence(&l2, &l16);
    let (p4, t4, _) = divergence(&l4, &l16);
    let (p8, t8, _) = divergence(&l8, &l16);
    println!("over {n} rows, against 16 sub-steps: 2 sub-steps {p2:.2e} m, {t2:.2e} rad; 4: {p4:.2e} m, {t4:.2e} rad; 8: {p8:.2e} m, {t8:.2e} rad");
    // stated tolerance, against the finest step: 5 mm of path (of 20 m) and 2 mrad of
    // inclination over 8 s of carving with the default 2 sub-steps and with 4, 1 mm with 8, and
    // 8 nearer than either. Measured (9 points along each ski): 2.1 and 2.6 mm (4 sub-steps no
    // nearer than 2), 0.4 and 0.3 mrad, then 0.08 mm and 0.08 mrad; the path gains its error
    // through the edge changes,
    // where the curvature follows the inclination one for one (eq. 1 near upright), so a
    // fraction of a milliradian of inclination bends it; the inclination unit feels the
    // contacts' accelerations, which the step resolves
    assert!(p2 < 5e-3 && t2 < 2e-3);
    assert!(p4 < 5e-3 && t4 < 2e-3);
    assert!(p8 < 1e-3 && t8 < 2e-3);
    assert!(p8 < p2 && p8 < p4);
}

#[test]
fn a_steady_turn_leans_at_the_angle_of_the_centrifugal_field() {
    // flat snow, no friction or drag, so the speed stays 3 m/s; a constant 10 m left turn
    let s = scenario(
        "[terrain]\nslope_deg = 0.0\nbumps_rms_m = 0.0\n[snow]\nfriction = 0.0\ndrag_area_m2 = 0.0\n\
         [course]\nstart_speed_mps = 3.0\nfinish_x_m = 110.0\n[sim]\nduration_s = 8.0\n\
         [programme]\nby = \"time\"\nrepeat_from = 5\nsegments = [{ length = 100.0, turn = \"left\", radius_m = 10.0 }]\n\
         [sensors]\nforce_spike_rate_hz = 0.0\n",
    );
    let terrain = s.validate(Path::new("."), "test").unwrap();
    let mut sim = Simulation::new(&s, terrain);
    let g = s.snow.gravity_mps2;
    let mut samples = Vec::new();
    let (mut felt, mut psi_err) = (Vec::new(), 0.0f64);
    for _ in 0..8000 {
        let r = *sim.step().unwrap();
        if r.t > 5.0 {
            // the inclination unit feels the centrifugal field; the controller takes it out
            felt.push(r.sensor.inclination - r.plant.q[skibot_model::dof::ROLL]);
            psi_err = psi_err.max((r.lower.psi - r.truth.psi).abs());
            let tr = r.truth;
            let com = sim.plant.center_of_mass();
            let mid_y = 0.5 * (tr.point[0][0] + tr.point[1][0]);
            let mid_z = 0.5 * (tr.point[0][1] + tr.point[1][1]);
            let cop_y = mid_y + tr.cop_deviation;
            let lean = (com.x - cop_y).atan2(com.y - mid_z);
            // the path's own radius: v / (dphi/dt)
            let radius = 1.0 / tr.curvature;
            samples.push((lean, (r.plant.v * r.plant.v / (g * radius)).atan()));
        }
    }
    let n = samples.len() as f64;
    let lean = samples.iter().map(|s| s.0).sum::<f64>() / n;
    let expect = samples.iter().map(|s| s.1).sum::<f64>() / n;
    println!("mean lean of the centre of mass over the centre of pressure {:.3} deg, atan(v^2/(g r)) {:.3} deg", lean.to_degrees(), expect.to_degrees());
    assert!(expect > 0.05, "the turn must be real");
    assert!((lean - expect).abs() < 0.05 * expect, "{lean} vs {expect}");
    let felt = felt.iter().sum::<f64>() / felt.len() as f64;
    println!(
        "inclination unit minus true roll {:.3} deg; controller's psi error at most {:.3} deg",
        felt.to_degrees(),
        psi_err.to_degrees()
    );
    assert!((felt - expect).abs() < 0.1 * expect, "{felt} vs {expect}");
    assert!(psi_err < 0.15 * expect, "psi error {psi_err}");
}

#[test]
fn an_elevation_grid_of_the_plane_slope_skis_like_the_plane() {
    // the 7 degree plane written as an ESRI ASCII grid (1 m cells) and imported as the base
    // surface: bicubic interpolation reproduces a plane exactly, so the run must match the
    // analytic plane's
    let dir = std::env::temp_dir().join(format!("skibot-dem-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (ncols, nrows, cell) = (131usize, 51usize, 1.0);
    let (x0, y0) = (-5.0, -25.0);
    let tan = 7f64.to_radians().tan();
    let mut asc = format!("ncols {ncols}\nnrows {nrows}\nxllcenter {x0}\nyllcenter {y0}\ncellsize {cell}\nNODATA_value -9999\n");
    for _ in 0..nrows {
        let row: Vec<String> = (0..ncols)
            .map(|c| format!("{:.6}", -tan * (x0 + c as f64 * cell)))
            .collect();
        asc.push_str(&row.join(" "));
        asc.push('\n');
    }
    std::fs::write(dir.join("plane.asc"), asc).unwrap();
    let common = "[terrain]\nbumps_rms_m = 0.0\n[sim]\nduration_s = 6.0\n";
    let plane = scenario(common);
    let mut dem =
        scenario(&common.replace("[terrain]\n", "[terrain]\nelevation_grid = \"plane.asc\"\n"));
    dem.terrain.elevation_grid = "plane.asc".into();
    let t_plane = plane.validate(Path::new("."), "plane").unwrap();
    let t_dem = dem.validate(&dir, "dem").unwrap();
    assert_eq!(t_dem.extent, [-5.0, 125.0, -25.0, 25.0]);
    let a = Simulation::new(&plane, t_plane)
        .run::<Vec<u8>>(None, |_| {})
        .unwrap();
    let b = Simulation::new(&dem, t_dem)
        .run::<Vec<u8>>(None, |_| {})
        .unwrap();
    println!(
        "plane: {:.4} m at {:.4} m/s; grid: {:.4} m at {:.4} m/s",
        a.distance_m, a.final_speed_mps, b.distance_m, b.final_speed_mps
    );
    assert!((a.distance_m - b.distance_m).abs() < 1e-3);
    assert!((a.final_speed_mps - b.final_speed_mps).abs() < 1e-3);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_default_run_skis_the_papers_four_gates() {
    let s = run(&Scenario::default());
    println!(
        "{:?}: {}/{} gates in {:.1} s, speed up to {:.2} m/s, model ZMP max {:.3} b_sr, true CoP max {:.3} b_sr",
        s.outcome, s.gates_passed, s.gates_total, s.time_s, s.max_speed_mps,
        s.model_max_zmp_deviation_ratio, s.max_zmp_deviation_ratio
    );
    for g in &s.gates {
        println!(
            "  gate {} {:?}: passed {} on the {}, clearance {:.2} m, {:.2} m/s",
            g.index, g.color, g.passed, g.side, g.clearance_m, g.speed_mps
        );
    }
    assert_eq!(s.outcome, Outcome::Finished);
    assert_eq!((s.gates_passed, s.gates_total), (4, 4));
    assert!(
        s.max_speed_mps > 4.5,
        "speed rises from 2 to about 5 m/s: {}",
        s.max_speed_mps
    );
}
