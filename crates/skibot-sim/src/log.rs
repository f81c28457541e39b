//! The time-series log: one CSV row per logged tick, columns from [`COLUMNS`] (documented in
//! `docs/log.md`). Rows are written straight into a buffered writer: no allocation per tick.

use std::io::Write;

use skibot_plant::Truth;

use crate::TickRecord;

/// Every column of the log: name, unit, meaning.
pub const COLUMNS: &[(&str, &str, &str)] = &[
    ("t", "s", "simulated time"),
    ("x", "m", "path position X (origin of the snow frame S, on the base surface)"),
    ("y", "m", "path position Y"),
    ("phi", "rad", "heading of the horizontal projection of the direction of travel, from +x, positive toward +y"),
    ("v", "m/s", "speed along the surface"),
    ("distance", "m", "distance travelled along the path"),
    ("q_y", "m", "pelvis centre, lateral coordinate in S"),
    ("q_z", "m", "pelvis centre, normal coordinate in S"),
    ("q_roll", "rad", "pelvis roll beta in S (positive: right side down)"),
    ("q_el", "m", "left leg extension e_l"),
    ("q_er", "m", "right leg extension e_r"),
    ("q_torso", "rad", "torso angle q3"),
    ("qd_y", "m/s", "rate of q_y"),
    ("qd_z", "m/s", "rate of q_z"),
    ("qd_roll", "rad/s", "rate of q_roll"),
    ("qd_el", "m/s", "rate of q_el"),
    ("qd_er", "m/s", "rate of q_er"),
    ("qd_torso", "rad/s", "rate of q_torso"),
    ("field_y", "m/s^2", "effective acceleration field in the lateral plane, along b (gravity, centrifugal), at the logged state"),
    ("field_z", "m/s^2", "effective acceleration field, along the surface normal n"),
    ("act_el", "N", "force the left knee motor applies along the leg extension"),
    ("act_er", "N", "force the right knee motor applies along the leg extension"),
    ("act_torso", "N m", "torque the torso motor applies"),
    ("motor_l", "N m", "left knee motor shaft torque"),
    ("motor_r", "N m", "right knee motor shaft torque"),
    ("motor_t", "N m", "torso motor shaft torque"),
    ("fn_l", "N", "normal contact force, left ski"),
    ("fn_r", "N", "normal contact force, right ski"),
    ("ft_l", "N", "lateral (edge) contact force, left ski"),
    ("ft_r", "N", "lateral (edge) contact force, right ski"),
    ("cp_l_y", "m", "left contact point in S, lateral"),
    ("cp_l_z", "m", "left contact point in S, normal"),
    ("cp_r_y", "m", "right contact point in S, lateral"),
    ("cp_r_z", "m", "right contact point in S, normal"),
    ("cop_dev", "m", "true centre of pressure minus the MSP, along the line between the contacts (positive toward the left ski)"),
    ("b_sr", "m", "true stable region half-width: half the distance between the contacts"),
    ("zmp_ratio", "1", "true |cop_dev| / b_sr"),
    ("phi_index", "1", "true stability index 1 - (cop_dev / b_sr)^2"),
    ("zmp_model", "m", "the controller's model ZMP minus MSP (eqs. 14-15)"),
    ("b_sr_model", "m", "the controller's b_sr = d / (2 cos theta) (eq. 17)"),
    ("phi_model", "1", "the controller's stability index (eq. 16)"),
    ("theta_cmd", "rad", "inclination asked for by the desired radius"),
    ("theta_lim", "rad", "inclination after the margins"),
    ("theta", "rad", "true edging angle of the loaded skis against the snow"),
    ("theta_est", "rad", "the controller's inclination from the encoders (eq. 2)"),
    ("psi", "rad", "true local ground inclination in the lateral plane"),
    ("psi_est", "rad", "the controller's filtered estimate of psi"),
    ("margin_min", "rad", "lower inclination margin"),
    ("margin_max", "rad", "upper inclination margin"),
    ("kappa_cmd", "1/m", "desired path curvature (1/r, positive left)"),
    ("kappa", "1/m", "true path curvature (the carving curvature as far as the edges carry it)"),
    ("carve_kappa", "1/m", "curvature the carving skis would trace at the true theta (eq. 1 blended into skidding)"),
    ("mode", "flags", "decision flags: 1 margin-limited, 2 acceleration saturated, 4 torso stabilising, 8 compliant, 16 stability off, 32 watchdog holding, 64 a sensor reading refused"),
    ("sens_f_l", "N", "measured force, left leg"),
    ("sens_f_r", "N", "measured force, right leg"),
    ("sens_gps", "m/s", "last GPS speed"),
    ("sens_incl", "rad", "inclination unit reading"),
    ("sens_gyro", "rad/s", "gyroscope reading"),
    ("sens_q1", "rad", "left knee encoder"),
    ("sens_q2", "rad", "right knee encoder"),
    ("sens_q3", "rad", "torso encoder"),
    ("cmd_w_l", "rad/s", "commanded left knee motor speed"),
    ("cmd_w_r", "rad/s", "commanded right knee motor speed"),
    ("cmd_w_t", "rad/s", "commanded torso motor speed"),
    ("theta_acc", "rad/s^2", "inclination acceleration after saturation"),
    ("acc_lo", "rad/s^2", "lower saturation bound (0.6 b_sr)"),
    ("acc_hi", "rad/s^2", "upper saturation bound"),
    ("torso_target", "rad", "statically optimal torso angle the controller steers to"),
    ("fe_l", "N", "estimated left ski force, eq. (18)"),
    ("fe_r", "N", "estimated right ski force, eq. (18)"),
    ("comp_l", "m/s", "compliance leg rate, left, eq. (19)"),
    ("comp_r", "m/s", "compliance leg rate, right, eq. (20)"),
    ("zmp_bias", "m", "the force-sensor observer's correction of the model ZMP"),
    ("zmp_fixed_torso", "m", "model ZMP minus MSP for the same leg motion with the torso fixed upright (paper fig. 17)"),
    ("nav_mode", "0/1/2", "navigation: 0 free, 1 approaching the virtual goal, 2 turning on the circle"),
    ("nav_x", "m", "navigation's dead-reckoned X"),
    ("nav_y", "m", "navigation's dead-reckoned Y"),
    ("nav_phi", "rad", "navigation's dead-reckoned heading"),
    ("goal_x", "m", "virtual goal X"),
    ("goal_y", "m", "virtual goal Y"),
    ("circle_x", "m", "virtual-goal circle centre X"),
    ("circle_y", "m", "virtual-goal circle centre Y"),
    ("circle_r", "m", "virtual-goal circle radius"),
    ("target_angle", "rad", "phi - phi_o to the current gate (0 when lost, as in the paper)"),
    ("gate_distance", "m", "distance to the current gate (the maximal distance when lost)"),
    ("seen", "count", "gates perception reported in the last frame"),
    ("seen_bearing", "rad", "perception's tracked target: bearing of the nearest gate seen (0 when lost, as in the paper's fig. 16)"),
    ("seen_distance", "m", "perception's tracked target: its distance (the maximal distance when lost)"),
    ("qdd_y", "m/s^2", "replay: acceleration of q_y at the logged state (the plant's forward dynamics under the tick's motor torques)"),
    ("qdd_z", "m/s^2", "replay: acceleration of q_z"),
    ("qdd_roll", "rad/s^2", "replay: acceleration of q_roll"),
    ("qdd_el", "m/s^2", "replay: acceleration of q_el"),
    ("qdd_er", "m/s^2", "replay: acceleration of q_er"),
    ("qdd_torso", "rad/s^2", "replay: acceleration of q_torso"),
    ("gf_y", "N", "replay: generalised force on q_y besides the contacts and the field (zero: the base is free)"),
    ("gf_z", "N", "replay: generalised force on q_z besides the contacts and the field"),
    ("gf_roll", "N m", "replay: generalised force on q_roll besides the contacts and the field"),
    ("gf_el", "N", "replay: generalised force on q_el (knee motor, joint friction, end stop)"),
    ("gf_er", "N", "replay: generalised force on q_er (knee motor, joint friction, end stop)"),
    ("gf_torso", "N m", "replay: generalised force on q_torso (motor, joint friction, end stop)"),
    ("fc_l_y", "N", "replay: left ski's contact force in S, lateral (normal and edge force on the snow's local normal)"),
    ("fc_l_z", "N", "replay: left ski's contact force in S, normal"),
    ("fc_r_y", "N", "replay: right ski's contact force in S, lateral"),
    ("fc_r_z", "N", "replay: right ski's contact force in S, normal"),
    ("pc_l_y", "m", "replay: the point where the left ski's contact force acts, in S, lateral"),
    ("pc_l_z", "m", "replay: the point where the left ski's contact force acts, in S, normal"),
    ("pc_r_y", "m", "replay: the point where the right ski's contact force acts, in S, lateral"),
    ("pc_r_z", "m", "replay: the point where the right ski's contact force acts, in S, normal"),
];

/// Writes the CSV header.
pub fn write_header<W: Write>(w: &mut W) -> std::io::Result<()> {
    for (i, (name, _, _)) in COLUMNS.iter().enumerate() {
        if i > 0 {
            w.write_all(b",")?;
        }
        w.write_all(name.as_bytes())?;
    }
    w.write_all(b"\n")
}

/// Writes one row (same order as [`COLUMNS`]). `replay` is the plant evaluated at the logged
/// state under the tick's motor torques (`Plant::evaluate_now`), what an engine needs to replay
/// the row; `None` writes NaN there.
pub fn write_row<W: Write>(
    w: &mut W,
    r: &TickRecord,
    replay: Option<&Truth>,
) -> std::io::Result<()> {
    let c = &r.plant;
    let tr = &r.truth;
    let lo = &r.lower;
    let s = &r.sensor;
    let d = &r.detail;
    let ratio = tr.cop_ratio();
    let nan = [f64::NAN; 2];
    // the field at the logged state, with which that state replays
    let field = replay.map_or(tr.field, |t| t.field);
    let (qdd, gf, fc, pc) = match replay {
        Some(t) => (
            t.qdd,
            t.applied,
            [t.contact_force(0), t.contact_force(1)].map(|f| [f.x, f.y]),
            t.point,
        ),
        None => ([f64::NAN; 6], [f64::NAN; 6], [nan; 2], [nan; 2]),
    };
    let vals: [f64; 108] = [
        r.t,
        c.x,
        c.y,
        c.phi,
        c.v,
        r.distance,
        c.q[0],
        c.q[1],
        c.q[2],
        c.q[3],
        c.q[4],
        c.q[5],
        c.qd[0],
        c.qd[1],
        c.qd[2],
        c.qd[3],
        c.qd[4],
        c.qd[5],
        field[0],
        field[1],
        tr.actuator[3],
        tr.actuator[4],
        tr.actuator[5],
        tr.motor_torque[0],
        tr.motor_torque[1],
        tr.motor_torque[2],
        tr.normal[0],
        tr.normal[1],
        tr.lateral[0],
        tr.lateral[1],
        tr.point[0][0],
        tr.point[0][1],
        tr.point[1][0],
        tr.point[1][1],
        tr.cop_deviation,
        tr.b_sr,
        ratio,
        1.0 - ratio * ratio,
        lo.zmp_deviation,
        lo.b_sr,
        lo.stability_index,
        lo.theta_commanded,
        lo.theta_limited,
        tr.theta,
        lo.theta,
        tr.psi,
        lo.psi,
        lo.margin[0],
        lo.margin[1],
        r.command.curvature,
        tr.curvature,
        tr.carve_curvature,
        f64::from(lo.mode),
        s.force[0],
        s.force[1],
        s.gps_speed,
        s.inclination,
        s.gyro_rate,
        s.encoders[0],
        s.encoders[1],
        s.encoders[2],
        r.motor.velocity[0],
        r.motor.velocity[1],
        r.motor.velocity[2],
        d.theta_accel,
        d.accel_bounds[0],
        d.accel_bounds[1],
        d.torso_target,
        d.estimated_force[0],
        d.estimated_force[1],
        d.compliance_rate[0],
        d.compliance_rate[1],
        d.zmp_bias,
        d.zmp_fixed_torso,
        match r.nav.mode {
            skibot_nav::Mode::Free => 0.0,
            skibot_nav::Mode::Approach => 1.0,
            skibot_nav::Mode::Turn => 2.0,
        },
        r.nav.pose[0],
        r.nav.pose[1],
        r.nav.pose[2],
        r.nav.goal[0],
        r.nav.goal[1],
        r.nav.circle[0],
        r.nav.circle[1],
        r.nav.circle[2],
        r.nav.target_angle,
        r.nav.gate_distance,
        r.perception.count as f64,
        r.perception.target.bearing,
        r.perception.target.distance,
        qdd[0],
        qdd[1],
        qdd[2],
        qdd[3],
        qdd[4],
        qdd[5],
        gf[0],
        gf[1],
        gf[2],
        gf[3],
        gf[4],
        gf[5],
        fc[0][0],
        fc[0][1],
        fc[1][0],
        fc[1][1],
        pc[0][0],
        pc[0][1],
        pc[1][0],
        pc[1][1],
    ];
    for (i, v) in vals.iter().enumerate() {
        if i > 0 {
            w.write_all(b",")?;
        }
        write!(w, "{v}")?;
    }
    w.write_all(b"\n")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_column_is_documented() {
        let doc = include_str!("../../../docs/log.md");
        for (name, unit, _) in COLUMNS {
            assert!(
                doc.contains(&format!("| `{name}` | {unit} |")),
                "docs/log.md lacks `{name}` ({unit})"
            );
        }
        assert_eq!(COLUMNS.len(), 108);
    }
}
