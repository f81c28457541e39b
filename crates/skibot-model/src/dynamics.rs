//! Lateral-plane multibody dynamics of the robot (paper section 3.1; docs/model.md, The robot).
//!
//! Six generalised coordinates, in this order ([`dof`]): pelvis `y`, `z` and roll `beta` (a
//! floating base in the lateral plane, expressed in the snow frame S), left and right leg extension
//! `e_l`, `e_r` (prismatic, along the pelvis down-axis, feet at `+-d/2` along the pelvis bar), and
//! the torso angle `q3`. Angles are positive from `+y` toward `+z` (right-hand rule about the
//! direction of travel).
//!
//! The tree has one body per coordinate (the first two are massless carriers of the floating
//! base). Algorithms: forward kinematics, the recursive Newton-Euler algorithm (RNEA) for inverse
//! dynamics and its base wrench (eqs. 14-15), the joint-space mass matrix from body Jacobians
//! (the composite-rigid-body result), and forward dynamics by Cholesky factorisation. Body forces
//! come from a uniform effective acceleration field (gravity, centrifugal and frame terms of
//! eq. 10) and from external point forces (the ski contacts).

use crate::params::bound;
use nalgebra::{Matrix6, Vector2, Vector6};

use crate::params::{MotorParams, RobotParams};

/// A vector in the lateral plane, `(y, z)`.
pub type Vec2 = Vector2<f64>;

/// Number of generalised coordinates.
pub const NQ: usize = 6;

/// Indices of the generalised coordinates (and of the body each one moves).
pub mod dof {
    /// Pelvis lateral position `y`, m.
    pub const Y: usize = 0;
    /// Pelvis height `z`, m.
    pub const Z: usize = 1;
    /// Pelvis roll `beta`, rad.
    pub const ROLL: usize = 2;
    /// Left leg extension `e_l`, m.
    pub const LEFT: usize = 3;
    /// Right leg extension `e_r`, m.
    pub const RIGHT: usize = 4;
    /// Torso angle `q3`, rad.
    pub const TORSO: usize = 5;
}

/// Generalised positions, velocities, accelerations or forces.
pub type QVec = [f64; NQ];

/// 2-D cross product `a x b` (the out-of-plane component).
#[inline]
pub fn cross(a: Vec2, b: Vec2) -> f64 {
    a.x * b.y - a.y * b.x
}

/// `w x r` for an out-of-plane angular rate `w`.
#[inline]
pub fn spin(w: f64, r: Vec2) -> Vec2 {
    Vec2::new(-w * r.y, w * r.x)
}

#[inline]
fn rotate(c: f64, s: f64, v: Vec2) -> Vec2 {
    Vec2::new(c * v.x - s * v.y, s * v.x + c * v.y)
}

/// The joint that connects a body to its parent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Joint {
    /// Prismatic, along a unit axis fixed in the parent frame.
    Slide(Vec2),
    /// Revolute about the out-of-plane axis at the joint origin.
    Hinge,
}

/// One rigid body of the tree.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Body {
    /// Parent body index, `None` for the world.
    pub parent: Option<usize>,
    /// The joint to the parent.
    pub joint: Joint,
    /// Joint origin in the parent frame (at zero joint position), m.
    pub origin: Vec2,
    /// Mass, kg.
    pub mass: f64,
    /// Centre of mass in the body frame, m.
    pub com: Vec2,
    /// Roll inertia about the centre of mass, kg m^2.
    pub inertia: f64,
}

/// Extra joint inertia from the motors' rotors, reflected through the gears.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Armature {
    /// None (the floating base).
    None,
    /// A constant inertia on the joint (the torso: `J N^2`, kg m^2).
    Constant(f64),
    /// A knee transmission driving a leg extension `e = 2 l cos(q)`: the reflected inertia on `e`
    /// is `J N^2 / (de/dq)^2 = J N^2 / (4 l^2 - e^2)`, kg, which depends on the configuration.
    Knee {
        /// `J N^2`, kg m^2.
        reflected: f64,
        /// Segment length `l`, m.
        segment: f64,
    },
}

/// A knee is taken as straight beyond `e = 2 l KNEE_STRAIGHT` (cos 2 deg): the reflected inertia
/// is held there, since a parallelogram leg cannot pass the straight knee.
const KNEE_STRAIGHT: f64 = 0.999_390_827_019_095_7;

/// `(de/dq)^2 = 4 l^2 - e^2`, held at the straight-knee bound.
fn knee_lever2(segment: f64, e: f64) -> f64 {
    let emax = KNEE_STRAIGHT * 2.0 * segment;
    let e = bound(e, -emax, emax);
    4.0 * segment * segment - e * e
}

impl Armature {
    /// Inertia on the joint at position `q`.
    pub fn inertia(&self, q: f64) -> f64 {
        match *self {
            Armature::None => 0.0,
            Armature::Constant(a) => a,
            Armature::Knee { reflected, segment } => reflected / knee_lever2(segment, q),
        }
    }
    /// The velocity-product force `1/2 (da/dq) qd^2` that a configuration-dependent armature adds
    /// to the equations of motion (from Lagrange's equations).
    pub fn velocity_force(&self, q: f64, qd: f64) -> f64 {
        match *self {
            Armature::Knee { reflected, segment } => {
                if q.abs() > KNEE_STRAIGHT * 2.0 * segment {
                    return 0.0;
                }
                let den = knee_lever2(segment, q);
                0.5 * reflected * 2.0 * q / (den * den) * qd * qd
            }
            _ => 0.0,
        }
    }
}

/// The constant model of the robot (like MuJoCo's `mjModel`): bodies, joints, inertias.
#[derive(Debug, Clone, PartialEq)]
pub struct MultibodyModel {
    /// The bodies, indexed like the coordinates ([`dof`]).
    pub bodies: [Body; NQ],
    /// Motor armature per coordinate.
    pub armature: [Armature; NQ],
    /// Whether body `j` is body `i` or one of its ancestors: `chain[i][j]`.
    pub chain: [[bool; NQ]; NQ],
    /// Total mass, kg.
    pub total_mass: f64,
    /// Distance between the skis `d`, m.
    pub ski_distance: f64,
    /// Torso length (joint to camera), m.
    pub torso_length: f64,
}

/// Positions of every body for one configuration (the position stage of the pipeline).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Kinematics {
    /// Body orientation, rad.
    pub angle: [f64; NQ],
    /// Body frame origin in S, m.
    pub origin: [Vec2; NQ],
    /// Body centre of mass in S, m.
    pub com: [Vec2; NQ],
    /// World direction of each slide joint's axis (zero for hinges).
    pub axis: [Vec2; NQ],
    cos: [f64; NQ],
    sin: [f64; NQ],
}

/// The force and moment that the supports exert on the robot, in S, with the moment about the
/// origin of S: the base wrench of the backward Newton-Euler pass (eq. 14).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Wrench {
    /// Force `(F_y, F_z)`, N.
    pub force: Vec2,
    /// Moment about the origin of S, N m.
    pub moment: f64,
}

/// An external point force on one body, in S.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointForce {
    /// Body index.
    pub body: usize,
    /// Point of application in S, m.
    pub point: Vec2,
    /// Force, N.
    pub force: Vec2,
}

/// Accelerations of every body (the acceleration stage).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyAccelerations {
    /// Angular acceleration, rad/s^2.
    pub angular: [f64; NQ],
    /// Acceleration of the centre of mass, m/s^2.
    pub com: [Vec2; NQ],
    /// Acceleration of the body frame origin, m/s^2.
    pub origin: [Vec2; NQ],
    /// Angular velocity, rad/s.
    pub omega: [f64; NQ],
}

impl MultibodyModel {
    /// Builds the robot (docs/model.md, The robot) from its parameters.
    ///
    /// The pelvis body carries the pelvis and the thigh halves of both legs (at a quarter of the
    /// nominal extension below the hips); each ski body carries the ski, foot and the shank half of
    /// its leg (a quarter of the nominal extension above the foot).
    pub fn new(p: &RobotParams, motor: &MotorParams) -> Self {
        let d = p.ski_distance_m;
        let half_leg = 0.5 * p.leg_mass_kg;
        let quarter = 0.25 * p.leg_nominal_extension_m;
        // pelvis composite: pelvis at (0, 0) plus two thigh halves at (+-d/2, -quarter)
        let m_pelvis = p.pelvis_mass_kg + 2.0 * half_leg;
        let com_pelvis = Vec2::new(0.0, -2.0 * half_leg * quarter / m_pelvis);
        let i_pelvis = p.pelvis_inertia_kgm2
            + p.pelvis_mass_kg * com_pelvis.norm_squared()
            + 2.0 * half_leg * (0.25 * d * d + (quarter + com_pelvis.y).powi(2));
        // ski composite: ski at (0, h_s) plus the shank half at (0, quarter)
        let m_ski = p.ski_mass_kg + half_leg;
        let com_ski_y = (p.ski_mass_kg * p.ski_com_height_m + half_leg * quarter) / m_ski;
        let i_ski = p.ski_inertia_kgm2
            + p.ski_mass_kg * (p.ski_com_height_m - com_ski_y).powi(2)
            + half_leg * (quarter - com_ski_y).powi(2);
        let zero = Vec2::zeros();
        let down = Vec2::new(0.0, -1.0);
        let bodies = [
            Body {
                parent: None,
                joint: Joint::Slide(Vec2::new(1.0, 0.0)),
                origin: zero,
                mass: 0.0,
                com: zero,
                inertia: 0.0,
            },
            Body {
                parent: Some(0),
                joint: Joint::Slide(Vec2::new(0.0, 1.0)),
                origin: zero,
                mass: 0.0,
                com: zero,
                inertia: 0.0,
            },
            Body {
                parent: Some(1),
                joint: Joint::Hinge,
                origin: zero,
                mass: m_pelvis,
                com: com_pelvis,
                inertia: i_pelvis,
            },
            Body {
                parent: Some(2),
                joint: Joint::Slide(down),
                origin: Vec2::new(0.5 * d, 0.0),
                mass: m_ski,
                com: Vec2::new(0.0, com_ski_y),
                inertia: i_ski,
            },
            Body {
                parent: Some(2),
                joint: Joint::Slide(down),
                origin: Vec2::new(-0.5 * d, 0.0),
                mass: m_ski,
                com: Vec2::new(0.0, com_ski_y),
                inertia: i_ski,
            },
            Body {
                parent: Some(2),
                joint: Joint::Hinge,
                origin: zero,
                mass: p.torso_mass_kg,
                com: Vec2::new(0.0, p.torso_com_m),
                inertia: p.torso_inertia_kgm2,
            },
        ];
        let knee = Armature::Knee {
            reflected: motor.reflected_inertia(),
            segment: p.leg_segment_m,
        };
        let armature = [
            Armature::None,
            Armature::None,
            Armature::None,
            knee,
            knee,
            Armature::Constant(motor.reflected_inertia()),
        ];
        Self::from_bodies(bodies, armature, d, p.torso_length_m)
    }

    /// Builds a model from explicit bodies (parents must precede children).
    pub fn from_bodies(
        bodies: [Body; NQ],
        armature: [Armature; NQ],
        ski_distance: f64,
        torso_length: f64,
    ) -> Self {
        let mut chain = [[false; NQ]; NQ];
        for (i, row) in chain.iter_mut().enumerate() {
            let mut j = Some(i);
            while let Some(k) = j {
                row[k] = true;
                j = bodies[k].parent;
            }
        }
        let total_mass = bodies.iter().map(|b| b.mass).sum();
        Self {
            bodies,
            armature,
            chain,
            total_mass,
            ski_distance,
            torso_length,
        }
    }

    /// Forward kinematics: every body's pose for configuration `q`.
    pub fn kinematics(&self, q: &QVec) -> Kinematics {
        let mut k = Kinematics {
            angle: [0.0; NQ],
            origin: [Vec2::zeros(); NQ],
            com: [Vec2::zeros(); NQ],
            axis: [Vec2::zeros(); NQ],
            cos: [1.0; NQ],
            sin: [0.0; NQ],
        };
        for i in 0..NQ {
            let b = &self.bodies[i];
            let (pa, pc, ps, po) = match b.parent {
                Some(p) => (k.angle[p], k.cos[p], k.sin[p], k.origin[p]),
                None => (0.0, 1.0, 0.0, Vec2::zeros()),
            };
            match b.joint {
                Joint::Hinge => {
                    k.angle[i] = pa + q[i];
                    let (s, c) = k.angle[i].sin_cos();
                    k.cos[i] = c;
                    k.sin[i] = s;
                    k.origin[i] = po + rotate(pc, ps, b.origin);
                }
                Joint::Slide(axis) => {
                    k.angle[i] = pa;
                    k.cos[i] = pc;
                    k.sin[i] = ps;
                    let a = rotate(pc, ps, axis);
                    k.axis[i] = a;
                    k.origin[i] = po + rotate(pc, ps, b.origin) + a * q[i];
                }
            }
            k.com[i] = k.origin[i] + rotate(k.cos[i], k.sin[i], b.com);
        }
        k
    }

    /// A point fixed in body `i`, given in body coordinates, expressed in S.
    pub fn point(&self, kin: &Kinematics, i: usize, local: Vec2) -> Vec2 {
        kin.origin[i] + rotate(kin.cos[i], kin.sin[i], local)
    }

    /// Jacobian of a point attached to body `i` (given in S): its velocity is `sum_j J[j] qd[j]`.
    pub fn point_jacobian(&self, kin: &Kinematics, i: usize, point: Vec2) -> [Vec2; NQ] {
        let mut jac = [Vec2::zeros(); NQ];
        for j in 0..NQ {
            if self.chain[i][j] {
                jac[j] = match self.bodies[j].joint {
                    Joint::Hinge => spin(1.0, point - kin.origin[j]),
                    Joint::Slide(_) => kin.axis[j],
                };
            }
        }
        jac
    }

    /// Angular velocity of body `i`.
    pub fn angular_velocity(&self, i: usize, qd: &QVec) -> f64 {
        (0..NQ)
            .filter(|&j| self.chain[i][j] && self.bodies[j].joint == Joint::Hinge)
            .map(|j| qd[j])
            .sum()
    }

    /// Velocity of a point attached to body `i`.
    pub fn point_velocity(&self, kin: &Kinematics, i: usize, point: Vec2, qd: &QVec) -> Vec2 {
        let jac = self.point_jacobian(kin, i, point);
        (0..NQ).fold(Vec2::zeros(), |acc, j| acc + jac[j] * qd[j])
    }

    /// Joint-space mass matrix `M(q)`, including the motor armature:
    /// `M = sum_i m_i Jc_i^T Jc_i + I_i Jw_i^T Jw_i + A(q)`.
    pub fn mass_matrix(&self, kin: &Kinematics, q: &QVec) -> Matrix6<f64> {
        let mut m = Matrix6::zeros();
        for i in 0..NQ {
            let b = &self.bodies[i];
            if b.mass == 0.0 && b.inertia == 0.0 {
                continue;
            }
            let jc = self.point_jacobian(kin, i, kin.com[i]);
            for r in 0..NQ {
                if !self.chain[i][r] {
                    continue;
                }
                let wr = f64::from(self.bodies[r].joint == Joint::Hinge);
                for c in 0..=r {
                    if !self.chain[i][c] {
                        continue;
                    }
                    let wc = f64::from(self.bodies[c].joint == Joint::Hinge);
                    let v = b.mass * jc[r].dot(&jc[c]) + b.inertia * wr * wc;
                    m[(r, c)] += v;
                    if r != c {
                        m[(c, r)] += v;
                    }
                }
            }
        }
        for i in 0..NQ {
            m[(i, i)] += self.armature[i].inertia(q[i]);
        }
        m
    }

    /// Velocities and accelerations of every body for `(qd, qdd)` (the forward pass of RNEA).
    pub fn accelerations(&self, kin: &Kinematics, qd: &QVec, qdd: &QVec) -> BodyAccelerations {
        let mut out = BodyAccelerations {
            angular: [0.0; NQ],
            com: [Vec2::zeros(); NQ],
            origin: [Vec2::zeros(); NQ],
            omega: [0.0; NQ],
        };
        for i in 0..NQ {
            let b = &self.bodies[i];
            let (wp, alp, ap, op) = match b.parent {
                Some(p) => (out.omega[p], out.angular[p], out.origin[p], kin.origin[p]),
                None => (0.0, 0.0, Vec2::zeros(), Vec2::zeros()),
            };
            let r = kin.origin[i] - op;
            let base = ap + spin(alp, r) - r * (wp * wp);
            match b.joint {
                Joint::Hinge => {
                    out.omega[i] = wp + qd[i];
                    out.angular[i] = alp + qdd[i];
                    out.origin[i] = base;
                }
                Joint::Slide(_) => {
                    let s = kin.axis[i];
                    out.omega[i] = wp;
                    out.angular[i] = alp;
                    out.origin[i] = base + spin(2.0 * wp * qd[i], s) + s * qdd[i];
                }
            }
            let rc = kin.com[i] - kin.origin[i];
            let w = out.omega[i];
            out.com[i] = out.origin[i] + spin(out.angular[i], rc) - rc * (w * w);
        }
        out
    }

    /// Recursive Newton-Euler inverse dynamics: the generalised forces that produce `qdd` at
    /// `(q, qd)` in the acceleration field `field` (force per unit mass, m/s^2) with the external
    /// point forces `ext` applied, and the base wrench that the world supplies (eq. 14).
    ///
    /// Excludes the motor armature (see [`Self::inverse_dynamics`]).
    pub fn rnea(
        &self,
        kin: &Kinematics,
        qd: &QVec,
        qdd: &QVec,
        field: Vec2,
        ext: &[PointForce],
    ) -> (QVec, Wrench) {
        let acc = self.accelerations(kin, qd, qdd);
        let mut force = [Vec2::zeros(); NQ];
        let mut moment = [0.0; NQ]; // about each body's origin
        for i in 0..NQ {
            let b = &self.bodies[i];
            let f = (acc.com[i] - field) * b.mass;
            force[i] = f;
            moment[i] = b.inertia * acc.angular[i] + cross(kin.com[i] - kin.origin[i], f);
        }
        for e in ext {
            force[e.body] -= e.force;
            moment[e.body] -= cross(e.point - kin.origin[e.body], e.force);
        }
        let mut tau = [0.0; NQ];
        let mut root = Wrench {
            force: Vec2::zeros(),
            moment: 0.0,
        };
        for i in (0..NQ).rev() {
            tau[i] = match self.bodies[i].joint {
                Joint::Hinge => moment[i],
                Joint::Slide(_) => force[i].dot(&kin.axis[i]),
            };
            match self.bodies[i].parent {
                Some(p) => {
                    let r = kin.origin[i] - kin.origin[p];
                    let fi = force[i];
                    force[p] += fi;
                    moment[p] += moment[i] + cross(r, fi);
                }
                None => {
                    root.force += force[i];
                    root.moment += moment[i] + cross(kin.origin[i], force[i]);
                }
            }
        }
        (tau, root)
    }

    /// Full inverse dynamics including the motor armature: `tau = M(q) qdd + b(q, qd)`.
    pub fn inverse_dynamics(
        &self,
        q: &QVec,
        qd: &QVec,
        qdd: &QVec,
        field: Vec2,
        ext: &[PointForce],
    ) -> QVec {
        let kin = self.kinematics(q);
        let (mut tau, _) = self.rnea(&kin, qd, qdd, field, ext);
        for i in 0..NQ {
            let a = &self.armature[i];
            tau[i] += a.inertia(q[i]) * qdd[i] + a.velocity_force(q[i], qd[i]);
        }
        tau
    }

    /// Forward dynamics: `qdd = M(q)^-1 (tau - b(q, qd))`, with `b` from RNEA at zero
    /// acceleration plus the armature velocity terms. `None` if `M` is not positive definite.
    pub fn forward_dynamics(
        &self,
        q: &QVec,
        qd: &QVec,
        tau: &QVec,
        field: Vec2,
        ext: &[PointForce],
    ) -> Option<QVec> {
        let kin = self.kinematics(q);
        self.forward_dynamics_with(&kin, q, qd, tau, field, ext)
    }

    /// [`Self::forward_dynamics`] with kinematics already computed.
    pub fn forward_dynamics_with(
        &self,
        kin: &Kinematics,
        q: &QVec,
        qd: &QVec,
        tau: &QVec,
        field: Vec2,
        ext: &[PointForce],
    ) -> Option<QVec> {
        let (bias, _) = self.rnea(kin, qd, &[0.0; NQ], field, ext);
        let mut rhs = Vector6::zeros();
        for i in 0..NQ {
            rhs[i] = tau[i] - bias[i] - self.armature[i].velocity_force(q[i], qd[i]);
        }
        let m = self.mass_matrix(kin, q);
        let chol = m.cholesky()?;
        let x = chol.solve(&rhs);
        let mut out = [0.0; NQ];
        out.copy_from_slice(x.as_slice());
        Some(out)
    }

    /// Kinetic energy `1/2 qd^T M(q) qd`, J.
    pub fn kinetic_energy(&self, q: &QVec, qd: &QVec) -> f64 {
        let kin = self.kinematics(q);
        let m = self.mass_matrix(&kin, q);
        let v = Vector6::from_row_slice(qd);
        0.5 * v.dot(&(m * v))
    }

    /// Potential energy in the uniform field, `-sum m_i field . c_i`, J.
    pub fn field_potential(&self, kin: &Kinematics, field: Vec2) -> f64 {
        (0..NQ)
            .map(|i| -self.bodies[i].mass * field.dot(&kin.com[i]))
            .sum()
    }

    /// Centre of mass of the whole robot in S, m.
    pub fn center_of_mass(&self, kin: &Kinematics) -> Vec2 {
        let s = (0..NQ).fold(Vec2::zeros(), |acc, i| {
            acc + kin.com[i] * self.bodies[i].mass
        });
        s / self.total_mass
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    pub fn robot() -> MultibodyModel {
        MultibodyModel::new(&RobotParams::default(), &MotorParams::default())
    }

    /// A small deterministic generator for test states (no dependency).
    pub struct Lcg(pub u64);
    impl Lcg {
        pub fn next(&mut self) -> f64 {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        }
    }

    pub fn random_state(r: &mut Lcg) -> (QVec, QVec) {
        let q = [
            0.1 * r.next(),
            0.3 + 0.05 * r.next(),
            0.4 * r.next(),
            0.3 + 0.07 * r.next(),
            0.3 + 0.07 * r.next(),
            0.6 * r.next(),
        ];
        let mut qd = [0.0; NQ];
        for v in &mut qd {
            *v = r.next();
        }
        (q, qd)
    }

    #[test]
    fn total_mass_is_the_papers_19_kg() {
        assert!((robot().total_mass - 19.0).abs() < 1e-12);
    }

    #[test]
    fn forward_of_inverse_is_identity() {
        let m = robot();
        let mut r = Lcg(7);
        let field = Vec2::new(-1.2, -9.7);
        for _ in 0..50 {
            let (q, qd) = random_state(&mut r);
            let mut qdd = [0.0; NQ];
            for v in &mut qdd {
                *v = 3.0 * r.next();
            }
            let ext = [PointForce {
                body: 3,
                point: Vec2::new(0.1, -0.2),
                force: Vec2::new(5.0 * r.next(), 90.0),
            }];
            let tau = m.inverse_dynamics(&q, &qd, &qdd, field, &ext);
            let back = m.forward_dynamics(&q, &qd, &tau, field, &ext).unwrap();
            for i in 0..NQ {
                assert!(
                    (back[i] - qdd[i]).abs() < 1e-9,
                    "{i}: {} vs {}",
                    back[i],
                    qdd[i]
                );
            }
        }
    }

    #[test]
    fn mass_matrix_columns_equal_rnea_of_unit_accelerations() {
        let m = robot();
        let mut r = Lcg(3);
        let (q, _) = random_state(&mut r);
        let kin = m.kinematics(&q);
        let mm = m.mass_matrix(&kin, &q);
        for j in 0..NQ {
            let mut e = [0.0; NQ];
            e[j] = 1.0;
            let (col, _) = m.rnea(&kin, &[0.0; NQ], &e, Vec2::zeros(), &[]);
            for i in 0..NQ {
                let arm = if i == j {
                    m.armature[i].inertia(q[i])
                } else {
                    0.0
                };
                assert!((mm[(i, j)] - arm - col[i]).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn jacobian_matches_finite_differences_of_positions() {
        let m = robot();
        let mut r = Lcg(11);
        let (q, _) = random_state(&mut r);
        let kin = m.kinematics(&q);
        let local = Vec2::new(0.02, 0.3);
        let p0 = m.point(&kin, 5, local);
        let jac = m.point_jacobian(&kin, 5, p0);
        for j in 0..NQ {
            let mut qp = q;
            let mut qm = q;
            qp[j] += 1e-6;
            qm[j] -= 1e-6;
            let fd = (m.point(&m.kinematics(&qp), 5, local)
                - m.point(&m.kinematics(&qm), 5, local))
                / 2e-6;
            assert!((fd - jac[j]).norm() < 1e-8, "column {j}");
        }
    }

    #[test]
    fn gravity_only_on_a_free_robot_accelerates_the_com_with_the_field() {
        // momentum: without external forces and joint torques, the centre of mass falls with the
        // field and the internal joints do not change the total force
        // (the knee armature is a rotor spinning about an axis normal to the lateral plane's roll
        // axis, inside the pelvis: it adds joint inertia but no translational momentum)
        let mut r = Lcg(5);
        let field = Vec2::new(0.7, -9.81);
        let bare = robot();
        for _ in 0..10 {
            let (q, qd) = random_state(&mut r);
            let kin = bare.kinematics(&q);
            let qdd = bare
                .forward_dynamics(&q, &qd, &[0.0; NQ], field, &[])
                .unwrap();
            let acc = bare.accelerations(&kin, &qd, &qdd);
            let mut total = Vec2::zeros();
            for i in 0..NQ {
                total += acc.com[i] * bare.bodies[i].mass;
            }
            let acom = total / bare.total_mass;
            assert!((acom - field).norm() < 1e-9, "{acom:?}");
        }
    }
}
