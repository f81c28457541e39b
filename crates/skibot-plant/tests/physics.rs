//! Physical invariants of the plant: energy, statics, the uncontrolled robot.

use skibot_model::{dof, MotorParams, RobotModel, RobotParams, SkiParams};
use skibot_msgs::MotorCommand;
use skibot_plant::{
    ContactParams, EdgeGrip, InitialPose, Integrator, Plant, PlantModel, SnowParams,
};
use skibot_world::Terrain;

fn model(integrator: Integrator, substeps: usize) -> PlantModel {
    PlantModel {
        robot: RobotModel::new(
            &RobotParams::default(),
            &SkiParams::default(),
            &MotorParams::default(),
        ),
        terrain: Terrain::plane(7.0, 100.0, 40.0),
        snow: SnowParams::default(),
        contact: ContactParams::default(),
        substeps,
        integrator,
        joint_limits: true,
    }
}

const TRAVERSE: f64 = std::f64::consts::FRAC_PI_2;

#[test]
fn energy_is_conserved_without_friction_damping_and_actuation() {
    let mut m = model(Integrator::Rk4, 2);
    m.robot.params.joint_damping = [0.0, 0.0];
    m.joint_limits = false;
    m.snow.friction = 0.0;
    m.snow.drag_area_m2 = 0.0;
    // weightless, so that all the energy is in the internal motion: the bodies, the legs sliding
    // with their configuration-dependent rotor inertia, the torso swinging
    m.snow.gravity_mps2 = 0.0;
    let mut p = Plant::new(m, [50.0, 0.0], TRAVERSE, 0.0, &InitialPose::default());
    p.state.c.q[dof::Z] += 1.0; // in flight: no contact for the 2 s
    p.state.c.qd = [0.3, -0.2, 0.3, 0.04, -0.04, 0.4];
    let off = MotorCommand::default();
    p.step(1e-3, &off).unwrap();
    let e0 = p.mechanical_energy();
    let mut max_ke = 0.0f64;
    let mut max_drift = 0.0f64;
    for _ in 0..2000 {
        p.step(1e-3, &off).unwrap();
        let ke = p
            .model
            .robot
            .body
            .kinetic_energy(&p.state.c.q, &p.state.c.qd);
        max_ke = max_ke.max(ke);
        max_drift = max_drift.max((p.mechanical_energy() - e0).abs());
    }
    assert!(p.state.truth.normal == [0.0, 0.0], "must stay in flight");
    let rel = max_drift / max_ke;
    println!("energy drift {max_drift:.3e} J over max kinetic energy {max_ke:.1} J: {rel:.2e}");
    assert!(rel < 1e-6, "relative energy drift {rel:.2e}");
}

#[test]
fn energy_is_conserved_on_elastic_contacts() {
    // rocking on the undamped snow springs with the edge grip elastic (no slip); the joints are
    // held by their end-stop springs closed around the pose (conservative, no damping)
    let mut m = model(Integrator::Rk4, 16);
    m.robot.params.joint_damping = [0.0, 0.0];
    let pose = InitialPose::default();
    let knee = (pose.stance_height_m / (2.0 * m.robot.params.leg_segment_m))
        .acos()
        .to_degrees();
    m.robot.params.knee_min_deg = knee;
    m.robot.params.knee_max_deg = knee;
    m.robot.params.torso_limit_deg = 0.0;
    m.robot.params.limit_damping = [0.0, 0.0];
    m.terrain = Terrain::plane(0.0, 100.0, 40.0);
    m.snow.friction = 0.0;
    m.snow.drag_area_m2 = 0.0;
    m.contact.damping_nspm = 0.0;
    m.contact.lateral_damping_nspm = 0.0;
    m.contact.lateral_friction = 5.0;
    // each ski on its own elastic hold: the common hold shares its force by load, which no
    // potential does
    m.contact.edge_grip = EdgeGrip::PerSki;
    let mut p = Plant::new(m, [50.0, 0.0], TRAVERSE, 0.0, &pose);
    p.state.c.qd = [0.005, 0.0, 0.02, 0.0, 0.0, 0.01];
    let off = MotorCommand::default();
    p.step(1e-3, &off).unwrap();
    let e0 = p.mechanical_energy();
    let mut max_ke = 0.0f64;
    let mut max_drift = 0.0f64;
    for _ in 0..2000 {
        p.step(1e-3, &off).unwrap();
        assert!(
            p.state.truth.normal.iter().all(|f| *f > 0.0),
            "both skis must stay on the snow"
        );
        let ke = p
            .model
            .robot
            .body
            .kinetic_energy(&p.state.c.q, &p.state.c.qd);
        max_ke = max_ke.max(ke);
        max_drift = max_drift.max((p.mechanical_energy() - e0).abs());
    }
    let rel = max_drift / max_ke;
    println!(
        "contact energy drift {max_drift:.3e} J over max kinetic energy {max_ke:.2} J: {rel:.2e}"
    );
    assert!(rel < 1e-6, "relative energy drift {rel:.2e}");
}

#[test]
fn statics_on_a_laterally_inclined_surface() {
    let m = model(Integrator::SemiImplicitEuler, 2);
    let g = m.snow.gravity_mps2;
    let mass = m.robot.body.total_mass;
    let mut p = Plant::new(m, [50.0, 0.0], TRAVERSE, 0.0, &InitialPose::default());
    let hold = MotorCommand {
        velocity: [0.0; 3],
        enable: true,
    };
    for _ in 0..3000 {
        p.step(1e-3, &hold).unwrap();
    }
    let tr = p.state.truth;
    let alpha = 7f64.to_radians();
    // force balance: the snow carries the weight's normal and lateral parts
    let normal: f64 = tr.normal.iter().sum();
    let lateral: f64 = tr.lateral.iter().sum();
    println!(
        "normal {normal:.4} N lateral {lateral:.4} N, psi {:.4} deg",
        tr.psi.to_degrees()
    );
    assert!(
        (normal - mass * g * alpha.cos()).abs() < 1e-3 * mass * g,
        "{normal}"
    );
    assert!(
        (lateral - mass * g * alpha.sin()).abs() < 1e-3 * mass * g,
        "{lateral}"
    );
    assert!((tr.psi.to_degrees() - 7.0).abs() < 1e-9);
    // moment balance: the contact forces' line of action passes through the centre of mass,
    // i.e. the centre of pressure lies under the centre of mass along the field
    let com = p.center_of_mass();
    let f = [tr.field[0], tr.field[1]];
    let weight_moment = mass * (com.x * f[1] - com.y * f[0]);
    let contact = p.contact_moment();
    assert!(
        (contact + weight_moment).abs() < 1e-3 * mass * g * 0.15,
        "moments: contact {contact} weight {weight_moment}"
    );
    // and the centre of pressure on the snow line is where the field line through the centre
    // of mass meets it
    let foot_z = 0.5 * (tr.point[0][1] + tr.point[1][1]);
    let mid_y = 0.5 * (tr.point[0][0] + tr.point[1][0]);
    let cop_y = mid_y + tr.cop_deviation;
    let expect = com.x + (foot_z - com.y) * f[0] / f[1];
    println!("cop {cop_y:.5} m, under the com along the field {expect:.5} m");
    assert!((cop_y - expect).abs() < 2e-3, "{cop_y} vs {expect}");
}

#[test]
fn an_unpowered_robot_leaning_into_a_turn_falls() {
    let m = model(Integrator::SemiImplicitEuler, 2);
    let pose = InitialPose {
        inclination_deg: 20.0,
        ..Default::default()
    };
    let mut p = Plant::new(m, [10.0, 0.0], 0.0, 2.0, &pose);
    let off = MotorCommand::default();
    for _ in 0..5000 {
        p.step(1e-3, &off).unwrap();
        if p.state.fallen.is_some() {
            break;
        }
    }
    assert!(
        p.state.fallen.is_some(),
        "an uncontrolled robot must be able to fall"
    );
}

#[test]
fn the_base_wrench_of_newton_euler_equals_the_contact_forces() {
    // Newton-Euler: the force and moment the accelerating robot needs from outside (the base
    // wrench of the backward pass, eq. 14) are exactly what the ski contacts supply, whatever the
    // motors do inside. So the ZMP of eq. (15) is the centre of pressure of the contacts.
    use skibot_model::dynamics::cross;
    use skibot_model::Vec2;
    let m = model(Integrator::SemiImplicitEuler, 2);
    let pose = InitialPose {
        inclination_deg: 8.0,
        ..Default::default()
    };
    let mut p = Plant::new(m, [10.0, 0.0], 0.3, 3.0, &pose);
    let cmd = MotorCommand {
        velocity: [40.0, -60.0, 30.0],
        enable: true,
    };
    let mut checked = 0;
    for k in 0..400 {
        let torque = [0.3 * (k as f64 * 0.05).sin(), -0.2, 0.1];
        let tr = p.evaluate_now(&torque).unwrap();
        let body = &p.model.robot.body;
        let kin = body.kinematics(&p.state.c.q);
        let field = Vec2::new(tr.field[0], tr.field[1]);
        let (_, w) = body.rnea(&kin, &p.state.c.qd, &tr.qdd, field, &[]);
        let (mut f, mut mo) = (Vec2::zeros(), 0.0);
        for k in 0..2 {
            let fc = tr.contact_force(k);
            f += fc;
            mo += cross(tr.contact_point(k), fc);
        }
        assert!(
            (w.force - f).norm() < 1e-6 * (1.0 + f.norm()),
            "force {:?} vs {:?}",
            w.force,
            f
        );
        assert!(
            (w.moment - mo).abs() < 1e-6 * (1.0 + mo.abs()),
            "moment {} vs {}",
            w.moment,
            mo
        );
        checked += 1;
        p.step(1e-3, &cmd).unwrap();
        if p.state.fallen.is_some() {
            break;
        }
    }
    assert!(checked > 100);
}

/// A plane without slope with sinusoidal irregularities of `wavelength` along `x`.
fn corrugated(wavelength: f64, amplitude: f64) -> Terrain {
    let cell = 0.05;
    let (nx, ny) = (401, 41);
    let mut text = format!("ncols {nx}\nnrows {ny}\nxllcenter 0\nyllcenter -1\ncellsize {cell}\n");
    for _ in 0..ny {
        let row: Vec<String> = (0..nx)
            .map(|i| {
                let x = i as f64 * cell;
                format!(
                    "{:.6}",
                    amplitude * (std::f64::consts::TAU * x / wavelength).sin()
                )
            })
            .collect();
        text.push_str(&row.join(" "));
        text.push('\n');
    }
    let bumps = skibot_world::HeightGrid::parse_esri_ascii(&text, "test").unwrap();
    let mut t = Terrain::plane(0.0, 20.0, 2.0);
    t.bumps = Some(bumps);
    t
}

/// Largest minus smallest height of the pelvis while the robot runs 3 m over corrugated snow.
fn ride_height_swing(wavelength: f64, samples: usize) -> f64 {
    let mut m = model(Integrator::SemiImplicitEuler, 2);
    m.terrain = corrugated(wavelength, 0.003);
    m.snow.friction = 0.0;
    m.snow.drag_area_m2 = 0.0;
    m.contact.ski_samples = samples;
    let mut p = Plant::new(m, [4.0, 0.0], 0.0, 2.0, &InitialPose::default());
    let hold = MotorCommand {
        velocity: [0.0; 3],
        enable: true,
    };
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for k in 0..2000 {
        p.step(1e-3, &hold).unwrap();
        if k > 500 {
            let z = p.state.c.q[dof::Z];
            lo = lo.min(z);
            hi = hi.max(z);
        }
    }
    hi - lo
}

#[test]
fn a_ski_bridges_bumps_shorter_than_itself() {
    // 3 mm corrugations (6 mm crest to trough) of the ski's own length (1 m) cancel over its
    // length; 4 m ones the ski rides
    let point = ride_height_swing(1.0, 1);
    let ski = ride_height_swing(1.0, 5);
    let long_point = ride_height_swing(4.0, 1);
    let long_ski = ride_height_swing(4.0, 5);
    println!(
        "pelvis height swing on 1 m bumps: {:.2} mm at the foot, {:.2} mm over the ski; on 4 m bumps {:.2} mm, {:.2} mm",
        1e3 * point,
        1e3 * ski,
        1e3 * long_point,
        1e3 * long_ski
    );
    assert!(point > 4e-3, "the foot must ride 1 m bumps: {point}");
    assert!(ski < 0.1 * point, "{ski} vs {point}");
    assert!(long_ski > 0.7 * long_point, "{long_ski} vs {long_point}");
}

/// Largest side force on either ski while the legs change the inclination at rest on flat snow.
fn squeeze(grip: EdgeGrip) -> f64 {
    let mut m = model(Integrator::SemiImplicitEuler, 2);
    m.terrain = Terrain::plane(0.0, 100.0, 40.0);
    m.contact.edge_grip = grip;
    let mut p = Plant::new(m, [50.0, 0.0], 0.0, 0.0, &InitialPose::default());
    // one knee flexes while the other extends: the inclination goes to about 10 degrees
    let lean = MotorCommand {
        velocity: [12.0, -12.0, 0.0],
        enable: true,
    };
    let mut worst = 0.0f64;
    for k in 0..2000 {
        p.step(1e-3, &lean).unwrap();
        assert!(
            p.state.truth.normal.iter().all(|f| *f > 0.0),
            "both skis stay on the snow"
        );
        if k < 100 {
            // (the settling of the start)
            continue;
        }
        worst = worst.max(
            p.state.truth.lateral[0]
                .abs()
                .max(p.state.truth.lateral[1].abs()),
        );
    }
    assert!(
        p.state.truth.theta.abs() > 5f64.to_radians(),
        "the legs must lean the robot: {}",
        p.state.truth.theta
    );
    worst
}

#[test]
fn changing_the_inclination_does_not_squeeze_the_skis() {
    // the contacts' spacing grows as d / cos(theta): anchored one by one, the skis push against
    // each other; held in common, they do not
    let per_ski = squeeze(EdgeGrip::PerSki);
    let common = squeeze(EdgeGrip::Common);
    println!("largest side force: {per_ski:.1} N anchored one by one, {common:.1} N in common");
    assert!(per_ski > 20.0, "{per_ski}");
    assert!(common < 0.2 * per_ski, "{common} vs {per_ski}");
}

#[test]
fn beyond_the_edges_grip_the_turn_opens_and_friction_grows() {
    // 12 m/s on a 20 degree edge asks for about 18 m/s^2 of side acceleration; the snow carries
    // 0.8 g: the path turns at what the grip carries, and friction takes the side force too
    let m = model(Integrator::SemiImplicitEuler, 2);
    let (mu, mu_lat, mass) = (
        m.snow.friction,
        m.contact.lateral_friction,
        m.robot.body.total_mass,
    );
    let pose = InitialPose {
        inclination_deg: 20.0,
        ..Default::default()
    };
    let mut p = Plant::new(m, [10.0, 0.0], 0.0, 12.0, &pose);
    let hold = MotorCommand {
        velocity: [0.0; 3],
        enable: true,
    };
    for _ in 0..20 {
        p.step(1e-3, &hold).unwrap();
    }
    let tr = p.state.truth;
    let v = p.state.c.v;
    let normal = tr.normal[0] + tr.normal[1];
    let carried = tr.curvature.abs() * v * v;
    println!(
        "carving curvature {:.4} 1/m, path {:.4} 1/m; side acceleration {carried:.2} m/s^2 against the grip's {:.2}",
        tr.carve_curvature,
        tr.curvature,
        mu_lat * normal / mass
    );
    assert!(tr.curvature.abs() < 0.7 * tr.carve_curvature.abs());
    assert!(tr.curvature.signum() == tr.carve_curvature.signum());
    // (the truth is of the last sub-step's start, the speed of its end)
    assert!((carried - mu_lat * normal / mass).abs() < 1e-2 * carried);
    // friction on the contact forces' magnitude: more than on the normal force alone
    let g = p.model.snow.gravity_mps2;
    let tz = -(7f64.to_radians().sin());
    let drag = 0.5 * p.model.snow.air_density_kgm3 * p.model.snow.drag_area_m2 * v * v / mass;
    let normal_only = -g * tz - mu * normal / mass - drag;
    assert!(
        tr.accel < normal_only - 0.1 * mu * normal / mass,
        "{} vs {normal_only}",
        tr.accel
    );
}

/// Snow tilted across the slope under the skis, the tilt changing along it: `0.05 y +
/// 0.03 y sin(2 pi x / 3)` above a flat base.
fn tilted_snow() -> Terrain {
    let cell = 0.05;
    let (nx, ny) = (401, 41);
    let mut text = format!("ncols {nx}\nnrows {ny}\nxllcenter 0\nyllcenter -1\ncellsize {cell}\n");
    for j in (0..ny).rev() {
        let y = -1.0 + j as f64 * cell;
        let row: Vec<String> = (0..nx)
            .map(|i| {
                let x = i as f64 * cell;
                let s = (std::f64::consts::TAU * x / 3.0).sin();
                format!("{:.6}", 0.05 * y + 0.03 * y * s)
            })
            .collect();
        text.push_str(&row.join(" "));
        text.push('\n');
    }
    let mut t = Terrain::plane(0.0, 20.0, 2.0);
    t.bumps = Some(skibot_world::HeightGrid::parse_esri_ascii(&text, "test").unwrap());
    t
}

#[test]
fn a_levelled_start_stands_upright_with_each_ski_resting_on_the_snow() {
    // on snow tilted under the skis: levelled, the body at its inclination to the slope and
    // the legs taking up the tilt; otherwise the whole stance tilted with the snow. Either way
    // both skis rest on the snow, sunk in equally, with no gap closing or opening (the normal
    // forces the static ones, no damping), so that neither start begins with a jolt.
    for levelled in [true, false] {
        let mut m = model(Integrator::SemiImplicitEuler, 2);
        m.terrain = tilted_snow();
        let weight = m.robot.body.total_mass * m.snow.gravity_mps2;
        // (the placement alone: not settled on the motors, which moves the roll by how the
        // weight shares between the skis)
        let pose = InitialPose {
            levelled,
            holding: false,
            ..Default::default()
        };
        let p = Plant::new(m, [4.0, 0.0], 0.0, 2.0, &pose);
        let roll = p.state.c.q[dof::ROLL];
        let legs = p.state.c.q[dof::LEFT] - p.state.c.q[dof::RIGHT];
        let normal = p.state.truth.normal;
        println!("levelled {levelled}: roll {roll:.4} rad, legs differ by {legs:.4} m, normal forces {normal:?} N");
        if levelled {
            assert!(roll.abs() < 1e-9, "upright: {roll}");
            assert!(legs.abs() > 5e-3, "the legs take up the tilt: {legs}");
        } else {
            assert!(roll.abs() > 0.02, "tilted with the snow: {roll}");
            assert!(legs.abs() < 1e-9, "{legs}");
        }
        for f in normal {
            assert!(
                (f - 0.5 * weight).abs() < 0.02 * weight,
                "each ski carries half the weight at rest: {normal:?} of {weight}"
            );
        }
    }
}

#[test]
fn a_settled_start_has_the_robot_at_rest_on_its_motors() {
    // holding: the pelvis's height and roll, the edges' hold and the motor torques such that
    // nothing accelerates at the start, on the plane and on snow tilted under the skis;
    // without, the unpowered legs sag under the weight in the first instant
    for terrain in [Terrain::plane(7.0, 100.0, 40.0), tilted_snow()] {
        for holding in [true, false] {
            let mut m = model(Integrator::SemiImplicitEuler, 2);
            m.terrain = terrain.clone();
            let pose = InitialPose {
                holding,
                ..Default::default()
            };
            let mut p = Plant::new(m, [4.0, 0.0], 0.0, 2.0, &pose);
            let qdd = p.state.truth.qdd;
            let worst = qdd.iter().fold(0.0f64, |a, v| a.max(v.abs()));
            // and the servos, told to hold still, go on holding: the legs do not sag over the
            // first 20 ms
            let e0 = p.state.c.q[dof::LEFT] + p.state.c.q[dof::RIGHT];
            let hold = MotorCommand {
                velocity: [0.0; 3],
                enable: true,
            };
            for _ in 0..20 {
                p.step(1e-3, &hold).unwrap();
            }
            let sag = (p.state.c.q[dof::LEFT] + p.state.c.q[dof::RIGHT] - e0).abs();
            println!("holding {holding}: accelerations {qdd:?}, legs moved {sag:e} m in 20 ms");
            if holding {
                assert!(sag < 1e-4, "the servos hold: {sag}");
            } else {
                assert!(sag > 1e-4, "{sag}");
            }
            if holding {
                assert!(worst < 1e-6, "at rest: {qdd:?}");
                assert!(p.state.truth.motor_torque.iter().any(|t| t.abs() > 1e-3));
            } else {
                assert!(worst > 0.1, "the legs sag: {qdd:?}");
            }
        }
    }
}
