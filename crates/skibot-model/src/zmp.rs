//! Zero moment point on the inclined snow surface, stability index and stable region
//! (eqs. 9-17), and the robot in stance (both skis on the snow line).
//!
//! Everything here is expressed in a lateral-plane frame whose `z = 0` line is the snow surface
//! under the skis, `y` along it toward the robot's left. A ZMP deviation is positive toward the
//! left ski. The paper measures `y` the other way round, which is why eq. (18) below reads
//! `F_l = F/2 (1 + dev/b_sr)` where the paper prints a minus.

use crate::dynamics::{cross, dof, MultibodyModel, QVec, Vec2, Wrench, NQ};
use crate::legs::LegGeometry;
use crate::params::bound;

/// Eq. (15): the ZMP on the line `z = 0` from the base wrench of the backward Newton-Euler pass:
/// `y_ZMP = M_x / F_z`. `None` when the normal force does not push (`F_z <= 0`).
pub fn zmp_from_wrench(w: &Wrench) -> Option<f64> {
    (w.force.y > 1e-9).then(|| w.moment / w.force.y)
}

/// Eq. (13): the ZMP from the bodies' accelerations, summed directly:
/// `y = [sum m (z_dd - f_z) y - sum m (y_dd - f_y) z + sum I alpha] / sum m (z_dd - f_z)`.
///
/// The field `f` holds gravity and the centrifugal term `v^2/R` of eq. (10) (paper: `g` and
/// `a_r`). The paper prints `- sum T_x`; with the moment taken about the roll axis in the sense
/// used here the inertial torque enters with a plus, as the agreement with eq. (15) shows.
pub fn zmp_eq13(
    model: &MultibodyModel,
    q: &QVec,
    qd: &QVec,
    qdd: &QVec,
    field: Vec2,
) -> Option<f64> {
    let kin = model.kinematics(q);
    let acc = model.accelerations(&kin, qd, qdd);
    let (mut num, mut den) = (0.0, 0.0);
    for i in 0..NQ {
        let b = &model.bodies[i];
        let a = acc.com[i] - field;
        let c = kin.com[i];
        num += b.mass * (a.y * c.x - a.x * c.y) + b.inertia * acc.angular[i];
        den += b.mass * a.y;
    }
    (den > 1e-9).then(|| num / den)
}

/// Eqs. (14)-(15): the ZMP as a by-product of the backward Newton-Euler pass.
pub fn zmp_rnea(
    model: &MultibodyModel,
    q: &QVec,
    qd: &QVec,
    qdd: &QVec,
    field: Vec2,
) -> Option<f64> {
    let kin = model.kinematics(q);
    let (_, w) = model.rnea(&kin, qd, qdd, field, &[]);
    zmp_from_wrench(&w)
}

/// Eq. (17): half-width of the stable region `b_sr = d / (2 cos(theta))`, m.
pub fn stable_region_half_width(d: f64, theta: f64) -> f64 {
    d / (2.0 * theta.cos())
}

/// Eq. (16): stability index `Phi = 1 - ((y_MSP - y_ZMP) / b_sr)^2`.
pub fn stability_index(deviation: f64, b_sr: f64) -> f64 {
    let r = deviation / b_sr;
    1.0 - r * r
}

/// Eq. (18): the ground reaction forces of the left and right ski estimated from the model's ZMP
/// deviation from the MSP and the total normal force `f`.
pub fn estimated_ski_forces(f: f64, deviation: f64, b_sr: f64) -> [f64; 2] {
    let r = deviation / b_sr;
    [0.5 * f * (1.0 + r), 0.5 * f * (1.0 - r)]
}

/// The robot with both skis on the snow line, described by inclination, stance height and
/// torso angle with their rates and accelerations.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Stance {
    /// Inclination to the snow `theta`, its rate and acceleration.
    pub theta: [f64; 3],
    /// Stance height `l_c`, its rate and acceleration.
    pub lc: [f64; 3],
    /// Torso angle `q3`, its rate and acceleration.
    pub q3: [f64; 3],
}

impl Stance {
    /// Generalised positions, velocities and accelerations of this stance, with the midpoint
    /// between the skis (the MSP) at the origin and both feet on `z = 0`.
    pub fn coordinates(&self, legs: &LegGeometry) -> (QVec, QVec, QVec) {
        let d = legs.ski_distance;
        let [th, thd, thdd] = self.theta;
        let [lc, lcd, lcdd] = self.lc;
        let (s, c) = th.sin_cos();
        let t = s / c;
        let sec2 = 1.0 / (c * c);
        // leg extension difference e_l - e_r = d tan(theta)
        let diff = [
            d * t,
            d * sec2 * thd,
            d * sec2 * (thdd + 2.0 * t * thd * thd),
        ];
        let mut q = [0.0; NQ];
        let mut qd = [0.0; NQ];
        let mut qdd = [0.0; NQ];
        // pelvis centre P = lc (-sin, cos)
        q[dof::Y] = -lc * s;
        q[dof::Z] = lc * c;
        qd[dof::Y] = -lcd * s - lc * c * thd;
        qd[dof::Z] = lcd * c - lc * s * thd;
        qdd[dof::Y] = -lcdd * s - 2.0 * lcd * c * thd - lc * c * thdd + lc * s * thd * thd;
        qdd[dof::Z] = lcdd * c - 2.0 * lcd * s * thd - lc * s * thdd - lc * c * thd * thd;
        q[dof::ROLL] = th;
        qd[dof::ROLL] = thd;
        qdd[dof::ROLL] = thdd;
        for (k, sign) in [(dof::LEFT, 0.5), (dof::RIGHT, -0.5)] {
            q[k] = lc + sign * diff[0];
            qd[k] = lcd + sign * diff[1];
            qdd[k] = lcdd + sign * diff[2];
        }
        q[dof::TORSO] = self.q3[0];
        qd[dof::TORSO] = self.q3[1];
        qdd[dof::TORSO] = self.q3[2];
        (q, qd, qdd)
    }
}

/// The ZMP of a stance and the total normal force: the controller's model ZMP (eqs. 14-15).
/// Returns `(deviation from the MSP, normal force)`; the MSP is at the origin.
pub fn stance_zmp(
    model: &MultibodyModel,
    legs: &LegGeometry,
    stance: &Stance,
    field: Vec2,
) -> (f64, f64) {
    let (q, qd, qdd) = stance.coordinates(legs);
    let kin = model.kinematics(&q);
    let (_, w) = model.rnea(&kin, &qd, &qdd, field, &[]);
    let f = w.force.y;
    let y = if f.abs() > 1e-9 { w.moment / f } else { 0.0 };
    (y, f)
}

/// The torso angle that puts the static ZMP on the MSP for inclination `theta` and stance height
/// `lc` in field `field`, clamped to `+-limit` (the "optimal position regarding the static
/// stability" of fig. 6).
///
/// Static ZMP = MSP means the whole centre of mass lies on the field line through the MSP; the
/// torso's term is `c m_t |f| sin(alpha - alpha0)`, which gives `alpha = beta + q3` in closed form.
pub fn static_optimal_torso(
    model: &MultibodyModel,
    legs: &LegGeometry,
    theta: f64,
    lc: f64,
    field: Vec2,
    limit: f64,
) -> f64 {
    static_balance(model, legs, theta, lc, field, TorsoAt::Optimal(limit)).0
}

/// Where the torso is for a static balance computation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TorsoAt {
    /// At this angle `q3`, rad.
    Angle(f64),
    /// At its statically optimal angle, within `+-limit` rad.
    Optimal(f64),
}

/// Static balance of a stance in a steady field: the torso angle used and the static ZMP's
/// deviation from the MSP, from one pass of forward kinematics.
///
/// Statically the ZMP is where the field line through the centre of mass meets the snow:
/// `y = sum m_i (c_i x (-f)) / (-m f_z)`. The torso's part, `-m_t c |f| sin(alpha - alpha0)`, with
/// `alpha = beta + q3` and `alpha0` the field's upright, gives the optimal angle in closed form.
pub fn static_balance(
    model: &MultibodyModel,
    legs: &LegGeometry,
    theta: f64,
    lc: f64,
    field: Vec2,
    torso_at: TorsoAt,
) -> (f64, f64) {
    let stance = Stance {
        theta: [theta, 0.0, 0.0],
        lc: [lc, 0.0, 0.0],
        q3: [0.0; 3],
    };
    let (q, _, _) = stance.coordinates(legs);
    let kin = model.kinematics(&q);
    let torso = &model.bodies[dof::TORSO];
    let fmag = field.norm();
    // moment of all bodies about the MSP, with the torso's centre of mass at its joint
    let mut rest = 0.0;
    for i in 0..NQ {
        let c = if i == dof::TORSO {
            kin.origin[i]
        } else {
            kin.com[i]
        };
        rest += model.bodies[i].mass * cross(c, -field);
    }
    let a0 = field.x.atan2(-field.y);
    let arm = torso.mass * torso.com.y * fmag;
    let q3 = match torso_at {
        TorsoAt::Angle(q3) => q3,
        TorsoAt::Optimal(limit) => {
            let ratio = (rest / arm).clamp(-1.0, 1.0);
            bound(a0 + ratio.asin() - theta, -limit, limit)
        }
    };
    let moment = rest - arm * (theta + q3 - a0).sin();
    (q3, moment / (-model.total_mass * field.y))
}

/// The base wrench of a stance as an affine function of the inclination and torso
/// accelerations: `W(thdd, q3dd) = W0 + thdd W_theta + q3dd W_torso` (RNEA is linear in the
/// accelerations). The ZMP of any accelerations then costs two multiplications and a division.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StanceWrench {
    /// Wrench at zero inclination and torso acceleration (velocity terms and field).
    pub base: Wrench,
    /// Wrench per unit inclination acceleration.
    pub per_theta: Wrench,
    /// Wrench per unit torso acceleration.
    pub per_torso: Wrench,
}

impl StanceWrench {
    /// Computes the three wrenches for `stance` (its accelerations `theta[2]`, `q3[2]` are
    /// ignored; its stance-height acceleration is kept).
    pub fn new(model: &MultibodyModel, legs: &LegGeometry, stance: &Stance, field: Vec2) -> Self {
        let mut s0 = *stance;
        s0.theta[2] = 0.0;
        s0.q3[2] = 0.0;
        let (q, qd, qdd0) = s0.coordinates(legs);
        let mut s1 = s0;
        s1.theta[2] = 1.0;
        let (_, _, qdd1) = s1.coordinates(legs);
        let kin = model.kinematics(&q);
        let (_, base) = model.rnea(&kin, &qd, &qdd0, field, &[]);
        let mut dth = [0.0; NQ];
        for i in 0..NQ {
            dth[i] = qdd1[i] - qdd0[i];
        }
        let zero = [0.0; NQ];
        let (_, per_theta) = model.rnea(&kin, &zero, &dth, Vec2::zeros(), &[]);
        let mut e3 = [0.0; NQ];
        e3[dof::TORSO] = 1.0;
        let (_, per_torso) = model.rnea(&kin, &zero, &e3, Vec2::zeros(), &[]);
        Self {
            base,
            per_theta,
            per_torso,
        }
    }

    /// ZMP deviation from the MSP and normal force for accelerations `thdd`, `q3dd`.
    #[inline]
    pub fn zmp(&self, thdd: f64, q3dd: f64) -> (f64, f64) {
        let f = self.base.force.y + thdd * self.per_theta.force.y + q3dd * self.per_torso.force.y;
        let m = self.base.moment + thdd * self.per_theta.moment + q3dd * self.per_torso.moment;
        (if f.abs() > 1e-9 { m / f } else { 0.0 }, f)
    }

    /// The range of `thdd` (with torso acceleration `q3dd`) that keeps the ZMP within `+-lim`
    /// of the MSP, exactly (the ZMP is a ratio of affine functions). `None` when the ZMP does not
    /// depend on `thdd`.
    pub fn theta_accel_range(&self, q3dd: f64, lim: f64) -> Option<[f64; 2]> {
        let f0 = self.base.force.y + q3dd * self.per_torso.force.y;
        let m0 = self.base.moment + q3dd * self.per_torso.moment;
        Self::range(m0, f0, self.per_theta.moment, self.per_theta.force.y, lim)
    }

    /// The range of `q3dd` (with inclination acceleration `thdd`) that keeps the ZMP within
    /// `+-lim`.
    pub fn torso_accel_range(&self, thdd: f64, lim: f64) -> Option<[f64; 2]> {
        let f0 = self.base.force.y + thdd * self.per_theta.force.y;
        let m0 = self.base.moment + thdd * self.per_theta.moment;
        Self::range(m0, f0, self.per_torso.moment, self.per_torso.force.y, lim)
    }

    fn range(m0: f64, f0: f64, dm: f64, df: f64, lim: f64) -> Option<[f64; 2]> {
        // (m0 + a dm) = y (f0 + a df) at y = +-lim
        let a = |y: f64| {
            let den = dm - y * df;
            (den.abs() > 1e-12).then(|| (y * f0 - m0) / den)
        };
        let (lo, hi) = (a(-lim)?, a(lim)?);
        Some([lo.min(hi), lo.max(hi)])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dynamics::tests::{random_state, robot, Lcg};
    use crate::params::RobotParams;

    fn legs() -> LegGeometry {
        let p = RobotParams::default();
        LegGeometry {
            segment: p.leg_segment_m,
            ski_distance: p.ski_distance_m,
        }
    }

    #[test]
    fn eq13_and_rnea_eq15_agree() {
        let m = robot();
        let mut r = Lcg(17);
        for _ in 0..100 {
            let (q, qd) = random_state(&mut r);
            let mut qdd = [0.0; NQ];
            for v in &mut qdd {
                *v = 2.0 * r.next();
            }
            let field = Vec2::new(2.0 * r.next(), -9.81 + r.next());
            let a = zmp_eq13(&m, &q, &qd, &qdd, field).unwrap();
            let b = zmp_rnea(&m, &q, &qd, &qdd, field).unwrap();
            assert!((a - b).abs() < 1e-12, "{a} vs {b}");
        }
    }

    #[test]
    fn static_upright_zmp_is_under_the_com() {
        let m = robot();
        let s = Stance {
            theta: [0.0; 3],
            lc: [0.3, 0.0, 0.0],
            q3: [0.0; 3],
        };
        let (dev, f) = stance_zmp(&m, &legs(), &s, Vec2::new(0.0, -9.81));
        assert!(dev.abs() < 1e-12);
        assert!((f - 19.0 * 9.81).abs() < 1e-9);
        // tilted field: the ZMP moves with the field line through the centre of mass
        let field = Vec2::new(-1.0, -9.81);
        let (q, _, _) = s.coordinates(&legs());
        let com = m.center_of_mass(&m.kinematics(&q));
        let (dev, _) = stance_zmp(&m, &legs(), &s, field);
        let expect = com.x - com.y * field.x / field.y;
        assert!((dev - expect).abs() < 1e-12, "{dev} vs {expect}");
    }

    #[test]
    fn stance_keeps_both_feet_on_the_snow_line_and_is_differentiated_right() {
        let m = robot();
        let g = legs();
        let s = Stance {
            theta: [0.2, 0.5, -1.0],
            lc: [0.31, 0.1, 0.3],
            q3: [0.1, 0.2, 0.3],
        };
        let (q, qd, qdd) = s.coordinates(&g);
        let kin = m.kinematics(&q);
        // the feet stay on the snow line, symmetric about the MSP at +-b_sr, and slide apart
        // as b_sr = d / (2 cos theta) grows with the inclination
        let b_dot = 0.5 * g.ski_distance * 0.2f64.sin() / 0.2f64.cos().powi(2) * 0.5;
        for (b, side) in [(dof::LEFT, 1.0), (dof::RIGHT, -1.0)] {
            assert!(kin.origin[b].y.abs() < 1e-12);
            let half = stable_region_half_width(g.ski_distance, 0.2);
            assert!((kin.origin[b].x - side * half).abs() < 1e-12);
            let v = m.point_velocity(&kin, b, kin.origin[b], &qd);
            assert!(v.y.abs() < 1e-12, "feet must stay on the snow: {v:?}");
            assert!((v.x - side * b_dot).abs() < 1e-12, "{v:?}");
        }
        assert!((kin.origin[dof::LEFT].x + kin.origin[dof::RIGHT].x).abs() < 1e-12);
        // finite differences of the coordinates along the stance trajectory
        let at = |t: f64| {
            let st = Stance {
                theta: [0.2 + 0.5 * t - 0.5 * t * t, 0.5 - t, -1.0],
                lc: [0.31 + 0.1 * t + 0.15 * t * t, 0.1 + 0.3 * t, 0.3],
                q3: [0.1 + 0.2 * t + 0.15 * t * t, 0.2 + 0.3 * t, 0.3],
            };
            st.coordinates(&g)
        };
        let h = 1e-6;
        let (qp, qdp, _) = at(h);
        let (qm, qdm, _) = at(-h);
        for i in 0..NQ {
            assert!(
                ((qp[i] - qm[i]) / (2.0 * h) - qd[i]).abs() < 1e-7,
                "qd[{i}]"
            );
            assert!(
                ((qdp[i] - qdm[i]) / (2.0 * h) - qdd[i]).abs() < 1e-6,
                "qdd[{i}]"
            );
        }
    }

    #[test]
    fn static_optimal_torso_centres_the_zmp() {
        let m = robot();
        let g = legs();
        for (theta, fy) in [(0.0, -1.0), (0.3, 2.5), (-0.25, -3.0), (0.1, 0.0)] {
            let field = Vec2::new(fy, -9.6);
            let q3 = static_optimal_torso(&m, &g, theta, 0.3, field, 1.0);
            let s = Stance {
                theta: [theta, 0.0, 0.0],
                lc: [0.3, 0.0, 0.0],
                q3: [q3, 0.0, 0.0],
            };
            let (dev, _) = stance_zmp(&m, &g, &s, field);
            assert!(dev.abs() < 1e-10, "theta {theta}: dev {dev}");
        }
    }

    #[test]
    fn the_affine_stance_wrench_matches_full_newton_euler() {
        let m = robot();
        let g = legs();
        let field = Vec2::new(1.3, -9.7);
        let s = Stance {
            theta: [0.2, -0.4, 0.0],
            lc: [0.31, 0.05, 0.2],
            q3: [0.1, 0.3, 0.0],
        };
        let w = StanceWrench::new(&m, &g, &s, field);
        for (a, b) in [(0.0, 0.0), (3.0, -2.0), (-7.5, 11.0)] {
            let mut t = s;
            t.theta[2] = a;
            t.q3[2] = b;
            let (full, ff) = stance_zmp(&m, &g, &t, field);
            let (fast, f) = w.zmp(a, b);
            assert!(
                (full - fast).abs() < 1e-12 && (ff - f).abs() < 1e-9,
                "{full} vs {fast}"
            );
        }
        let r = w.theta_accel_range(2.0, 0.05).unwrap();
        for a in r {
            assert!((w.zmp(a, 2.0).0.abs() - 0.05).abs() < 1e-12);
        }
        let r = w.torso_accel_range(-1.0, 0.04).unwrap();
        for b in r {
            assert!((w.zmp(-1.0, b).0.abs() - 0.04).abs() < 1e-12);
        }
    }

    #[test]
    fn static_balance_is_the_static_stance_zmp() {
        let m = robot();
        let g = legs();
        let field = Vec2::new(-2.0, -9.6);
        for (theta, q3) in [(0.0, 0.0), (0.3, -0.2), (-0.25, 0.4)] {
            let (_, dev) = static_balance(&m, &g, theta, 0.3, field, TorsoAt::Angle(q3));
            let s = Stance {
                theta: [theta, 0.0, 0.0],
                lc: [0.3, 0.0, 0.0],
                q3: [q3, 0.0, 0.0],
            };
            let (full, _) = stance_zmp(&m, &g, &s, field);
            assert!((dev - full).abs() < 1e-12, "{dev} vs {full}");
        }
    }

    #[test]
    fn stability_index_and_force_split() {
        let b = stable_region_half_width(0.3, 0.0);
        assert_eq!(b, 0.15);
        assert_eq!(stability_index(0.0, b), 1.0);
        assert!((stability_index(0.5 * b, b) - 0.75).abs() < 1e-15);
        let [l, r] = estimated_ski_forces(100.0, 0.5 * b, b);
        assert!((l - 75.0).abs() < 1e-12 && (r - 25.0).abs() < 1e-12);
    }
}
