//! The simulated robot on the slope: everything the controllers may not see.
//!
//! Per sub-step the plant (1) places the snow frame S on the path `(X, Y, phi)`; (2) meets the
//! snow under each ski (base surface plus irregularities, averaged over the ski's length so that
//! bumps shorter than the ski are bridged) with a unilateral spring-damper, and holds the skis'
//! common lateral motion with a bounded, elastic-plastic edge grip shared by load; (3) takes the
//! path curvature from the carving model, eq. (1) through eq. (23), as far as the edges can carry
//! the turn's side force (beyond it the skis skid and the turn opens) and computes the effective
//! acceleration field of the lateral plane (gravity projected on `b` and `n`, the centrifugal
//! term `v^2/R` of eq. 10 and the frame's normal acceleration); (4) runs the motion controllers
//! and DC motors; (5) solves the lateral-plane multibody dynamics; (6) advances the path:
//! `dphi/dt = v kappa`, `dv/dt` from gravity along the path, snow friction on the magnitude of
//! the contact forces (the turn's load included) and air drag, `dX/dt = v cos(phi)` (eq. 21).

pub mod params;
pub mod perception;
pub mod sensors;

use skibot_model::dynamics::{cross, Kinematics, PointForce};
use skibot_model::{dof, QVec, RobotModel, Vec2, NQ};
use skibot_msgs::{MotorCommand, SensorFrame};
use skibot_world::Terrain;

pub use params::{ContactParams, EdgeGrip, InitialPose, Integrator, SnowParams};
pub use sensors::{Measurand, SensorParams, Sensors};

/// Why the run ended early.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FallReason {
    /// One ski off the snow and the robot tipped past the fall angle about the other.
    Tipped,
    /// A body other than the skis touched the snow.
    BodyContact,
}

/// Errors of the plant.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlantError {
    /// The state became non-finite or the mass matrix singular.
    #[error("simulation diverged at t = {t:.4} s ({what}); try more sub-steps (sim.substeps) or a softer contact")]
    Diverged {
        /// Time, s.
        t: f64,
        /// What went wrong.
        what: &'static str,
    },
}

/// The constant description of the plant (MuJoCo's `mjModel`, Drake's System).
#[derive(Debug, Clone)]
pub struct PlantModel {
    /// The robot.
    pub robot: RobotModel,
    /// The slope.
    pub terrain: Terrain,
    /// Snow.
    pub snow: SnowParams,
    /// Contacts.
    pub contact: ContactParams,
    /// Sub-steps per control tick.
    pub substeps: usize,
    /// Integration method.
    pub integrator: Integrator,
    /// Turn the knee and torso motors' end stops off (for invariant tests).
    pub joint_limits: bool,
}

/// The continuous state that is integrated.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Continuous {
    /// Generalised positions in S.
    pub q: QVec,
    /// Generalised velocities.
    pub qd: QVec,
    /// Path position `X`, m (the origin of S, on the base surface).
    pub x: f64,
    /// Path position `Y`, m.
    pub y: f64,
    /// Heading `phi` of the horizontal projection of the direction of travel, rad.
    pub phi: f64,
    /// Speed along the surface `v`, m/s.
    pub v: f64,
}

impl Continuous {
    fn axpy(&self, h: f64, d: &Continuous) -> Continuous {
        let mut o = *self;
        for i in 0..NQ {
            o.q[i] += h * d.q[i];
            o.qd[i] += h * d.qd[i];
        }
        o.x += h * d.x;
        o.y += h * d.y;
        o.phi += h * d.phi;
        o.v += h * d.v;
        o
    }
}

/// Everything the plant computed in one evaluation: the ground truth that is logged.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Truth {
    /// Effective acceleration field in S `(f_y, f_z)`, m/s^2.
    pub field: [f64; 2],
    /// Generalised forces of the actuators (motors through the gears), N or N m.
    pub actuator: QVec,
    /// Every generalised force applied besides the contacts and the field: the actuators, the
    /// joints' viscous friction and their end stops, N or N m (what a replay of the state in
    /// another engine applies, with the contact forces at their points).
    pub applied: QVec,
    /// Motor torques at the shaft, N m.
    pub motor_torque: [f64; 3],
    /// Normal contact force of each ski, N.
    pub normal: [f64; 2],
    /// Lateral (edge) contact force of each ski, N.
    pub lateral: [f64; 2],
    /// Contact points in S (the feet), m.
    pub point: [[f64; 2]; 2],
    /// Snow height in S under each foot, m.
    pub ground: [f64; 2],
    /// Local lateral slope of the snow under each foot.
    pub ground_slope: [f64; 2],
    /// True centre of pressure's deviation from the midpoint of the contacts, along the line
    /// between them, m (positive toward the left ski; zero with no load).
    pub cop_deviation: f64,
    /// Half the distance between the contacts (the stable region half-width), m.
    pub b_sr: f64,
    /// Edging angle of the loaded skis against the snow under them, rad.
    pub theta: f64,
    /// Local ground inclination in the lateral plane `psi` (base plus irregularities), rad.
    pub psi: f64,
    /// Base-surface inclination in the lateral plane, rad.
    pub psi_base: f64,
    /// Path curvature, 1/m (positive left): the carving curvature as far as the edges carry it.
    pub curvature: f64,
    /// Curvature the carving skis would trace at `theta` (eq. 1 blended into skidding), 1/m.
    pub carve_curvature: f64,
    /// Acceleration along the path, m/s^2.
    pub accel: f64,
    /// Generalised accelerations.
    pub qdd: QVec,
}

impl Truth {
    /// The contact force on ski `k` (0 left, 1 right) in S: the normal force along the local snow
    /// normal plus the edge force along the snow line.
    pub fn contact_force(&self, k: usize) -> Vec2 {
        let slope = self.ground_slope[k];
        let inv = 1.0 / (1.0 + slope * slope).sqrt();
        Vec2::new(-slope * inv, inv) * self.normal[k]
            + Vec2::new(inv, slope * inv) * self.lateral[k]
    }

    /// The true centre of pressure's deviation over `b_sr` (0 when there is no support
    /// width): 1 means a ski off the snow.
    pub fn cop_ratio(&self) -> f64 {
        if self.b_sr > 0.0 {
            self.cop_deviation.abs() / self.b_sr
        } else {
            0.0
        }
    }

    /// The contact point of ski `k` in S.
    pub fn contact_point(&self, k: usize) -> Vec2 {
        Vec2::new(self.point[k][0], self.point[k][1])
    }
}

/// The mutable state (MuJoCo's `mjData`).
#[derive(Debug, Clone, PartialEq)]
pub struct PlantState {
    /// Simulated time, s.
    pub t: f64,
    /// Integrated state.
    pub c: Continuous,
    /// Anchors of the edge grip in S, m.
    pub anchor: [f64; 2],
    /// Integrators of the three motion controllers, rad at the motor.
    pub servo_integral: [f64; 3],
    /// Distance travelled along the path, m.
    pub distance: f64,
    /// Set once the robot has fallen.
    pub fallen: Option<FallReason>,
    /// Ground truth of the last evaluation.
    pub truth: Truth,
    /// External lateral push at the pelvis, N (0 but under fault injection; set from outside).
    pub push: f64,
    /// Body positions of the current state `c` (recomputed when `c.q` was changed from outside).
    kin: Kinematics,
    kin_q: QVec,
    prev_roll: f64,
}

impl PlantState {
    /// Body positions of the current state.
    pub fn kinematics(&self, model: &PlantModel) -> Kinematics {
        if self.kin_q == self.c.q {
            self.kin
        } else {
            model.robot.body.kinematics(&self.c.q)
        }
    }
}

struct Frame {
    t: [f64; 3],
    n: [f64; 3],
    b: [f64; 3],
    z0: f64,
}

fn normalize(v: [f64; 3]) -> [f64; 3] {
    let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    [v[0] / l, v[1] / l, v[2] / l]
}

fn cross3(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

impl PlantModel {
    fn frame(&self, x: f64, y: f64, phi: f64) -> Frame {
        let g = self.terrain.base_gradient(x, y);
        let (s, c) = phi.sin_cos();
        let t = normalize([c, s, g[0] * c + g[1] * s]);
        let n = normalize([-g[0], -g[1], 1.0]);
        Frame {
            b: cross3(n, t),
            t,
            n,
            z0: self.terrain.base_height(x, y),
        }
    }

    /// Height of the snow along `n` at lateral offset `lat` from the origin of S.
    #[inline]
    fn ground(&self, f: &Frame, x: f64, y: f64, lat: f64) -> f64 {
        self.ground_with_slope(f, x, y, lat, 0.0).0
    }

    /// Height of the snow in S at lateral offset `lat`, its slope along `b`, and the rate at which
    /// it changes under a point of S moving with the skier at speed `v`.
    #[inline]
    fn ground_with_slope(&self, f: &Frame, x: f64, y: f64, lat: f64, v: f64) -> (f64, f64, f64) {
        self.ground_at(f, x, y, lat, 0.0, v)
    }

    /// [`PlantModel::ground_with_slope`] at `along` metres ahead of S along `t`.
    #[inline]
    fn ground_at(
        &self,
        f: &Frame,
        x: f64,
        y: f64,
        lat: f64,
        along: f64,
        v: f64,
    ) -> (f64, f64, f64) {
        let (wx, wy) = (
            x + lat * f.b[0] + along * f.t[0],
            y + lat * f.b[1] + along * f.t[1],
        );
        let (h, hx, hy) = self.terrain.sample(wx, wy);
        let g = (h - (f.z0 + lat * f.b[2] + along * f.t[2])) * f.n[2];
        let slope = (hx * f.b[0] + hy * f.b[1] - f.b[2]) * f.n[2];
        let rate = v * (hx * f.t[0] + hy * f.t[1] - f.t[2]) * f.n[2];
        (g, slope, rate)
    }

    /// The snow under a ski at lateral offset `lat`: height, lateral slope and rate of
    /// [`PlantModel::ground_with_slope`], averaged (trapezoidal weights) over `contact.ski_samples`
    /// points spread over the ski's length. A ski free to pitch rests on this mean, so it bridges
    /// bumps shorter than itself (an average over the length `L` cancels a wavelength of `L`).
    fn ski_ground(&self, f: &Frame, x: f64, y: f64, lat: f64, v: f64) -> (f64, f64, f64) {
        let n = self.contact.ski_samples.max(1);
        if n == 1 {
            return self.ground_with_slope(f, x, y, lat, v);
        }
        let len = self.robot.ski.length;
        let (mut g, mut slope, mut rate) = (0.0, 0.0, 0.0);
        let step = len / (n - 1) as f64;
        for i in 0..n {
            let w = if i == 0 || i == n - 1 { 0.5 } else { 1.0 };
            let (gi, si, ri) = self.ground_at(f, x, y, lat, -0.5 * len + i as f64 * step, v);
            g += w * gi;
            slope += w * si;
            rate += w * ri;
        }
        let total = (n - 1) as f64;
        (g / total, slope / total, rate / total)
    }

    /// Settles the robot at the start, as one already standing on its skis: the pelvis's
    /// height and roll (how deep each ski sinks in), the edges' hold across the slope (the
    /// anchors, shifted together) and the motor torques such that no coordinate accelerates.
    /// The accelerations are smooth in these six unknowns (both skis on the snow), so a few
    /// Newton steps on a finite-difference Jacobian find them; where that fails (a pose that
    /// cannot rest), the state is left as given and no torque is returned. A controller that
    /// disables its motors (`MotorCommand::enable` false) lets go of the torques at its first
    /// tick.
    fn settle(&self, c: &mut Continuous, anchor: &mut [f64; 2]) -> [f64; 3] {
        // the state and anchors the unknowns `u` make, and what the dynamics do there
        let apply = |u: &[f64; 6]| {
            let mut s = *c;
            s.q[dof::Z] += u[0];
            s.q[dof::ROLL] += u[1];
            (s, [anchor[0] + u[2], anchor[1] + u[2]])
        };
        let eval = |u: &[f64; 6]| {
            let (s, an) = apply(u);
            self.evaluate(&s, None, &[u[3], u[4], u[5]], &an, 0.0).ok()
        };
        let acc = |u: &[f64; 6]| eval(u).map(|(d, _)| d.qd);
        let mut u = [0.0; 6];
        let scale = [1e-6, 1e-6, 1e-6, 1e-4, 1e-4, 1e-4];
        for _ in 0..8 {
            let Some(r) = acc(&u) else { break };
            if r.iter().all(|a| a.abs() < 1e-9) {
                break;
            }
            let mut j = nalgebra::Matrix6::<f64>::zeros();
            for k in 0..6 {
                let mut v = u;
                v[k] += scale[k];
                let Some(rk) = acc(&v) else { return [0.0; 3] };
                for i in 0..6 {
                    j[(i, k)] = (rk[i] - r[i]) / scale[k];
                }
            }
            let rhs = nalgebra::Vector6::from_iterator(r.iter().map(|a| -a));
            let Some(du) = j.lu().solve(&rhs) else { break };
            if !du.iter().all(|d| d.is_finite()) {
                break;
            }
            for k in 0..6 {
                u[k] += du[k];
            }
        }
        // at rest means: nothing accelerates, both skis carry load, the pose moved by no more
        // than the snow's give (a few cm, a few degrees), and the torques within what each
        // motor gives at its speed now
        let w = self.motor_speeds(&c.q, &c.qd);
        let rest = eval(&u).is_some_and(|(d, truth)| {
            d.qd.iter().all(|a| a.abs() < 1e-3) && truth.normal.iter().all(|f| *f > 0.0)
        });
        let within = (0..3).all(|i| {
            let env = self.motor_envelope(w[i]);
            u[3 + i] >= env[0] && u[3 + i] <= env[1]
        });
        if !(rest && within && u[0].abs() < 0.05 && u[1].abs() < 0.1) {
            return [0.0; 3];
        }
        (*c, *anchor) = apply(&u);
        [u[3], u[4], u[5]]
    }

    fn gear_force(&self, e: f64, knee_torque: f64) -> f64 {
        let l = self.robot.legs.segment;
        let s = (1.0 - (e / (2.0 * l)).powi(2)).max(1e-9).sqrt();
        knee_torque / (-2.0 * l * s)
    }

    /// Joint rates at the motors: knee angle rates for the legs, torso rate, times the gear ratio.
    fn motor_speeds(&self, q: &QVec, qd: &QVec) -> [f64; 3] {
        let l = self.robot.legs.segment;
        let n = self.robot.motor.gear_ratio;
        let knee = |e: f64, ed: f64| {
            let s = (1.0 - (e / (2.0 * l)).powi(2)).max(1e-9).sqrt();
            ed / (-2.0 * l * s)
        };
        [
            n * knee(q[dof::LEFT], qd[dof::LEFT]),
            n * knee(q[dof::RIGHT], qd[dof::RIGHT]),
            n * qd[dof::TORSO],
        ]
    }

    /// The torque-speed envelope of a DC motor with a current limit: `[min, max]` at speed `w`.
    fn motor_envelope(&self, w: f64) -> [f64; 2] {
        let m = &self.robot.motor;
        let w0 = m.no_load_speed();
        let hi = (m.stall_torque_nm * (1.0 - w / w0)).min(m.max_torque_nm);
        let lo = (-m.stall_torque_nm * (1.0 + w / w0)).max(-m.max_torque_nm);
        [lo, hi.max(lo)]
    }

    /// Evaluates the derivatives of the continuous state with held motor torques and anchors.
    fn evaluate(
        &self,
        s: &Continuous,
        kin: Option<&Kinematics>,
        motor_torque: &[f64; 3],
        anchor: &[f64; 2],
        push: f64,
    ) -> Result<(Continuous, Truth), &'static str> {
        let body = &self.robot.body;
        let fr = self.frame(s.x, s.y, s.phi);
        let own;
        let kin = match kin {
            Some(k) => k,
            None => {
                own = body.kinematics(&s.q);
                &own
            }
        };
        let mut truth = Truth::default();
        let cp = &self.contact;
        let mut ext = [PointForce {
            body: dof::LEFT,
            point: Vec2::zeros(),
            force: Vec2::zeros(),
        }; 2];
        let (mut fn_sum, mut theta_w) = (0.0, 0.0);
        // the edge hold's spring and damper force on each ski, before its bound
        let mut hold = [0.0; 2];
        let mut frames = [(Vec2::zeros(), Vec2::zeros()); 2];
        for (k, b) in [dof::LEFT, dof::RIGHT].into_iter().enumerate() {
            let p = kin.origin[b];
            let v = body.point_velocity(kin, b, p, &s.qd);
            // the snow under the ski, its slope, and the rate at which it passes under the ski
            let (g, slope, g_rate) = self.ski_ground(&fr, s.x, s.y, p.x, s.v);
            let pen = g - p.y;
            let inv = 1.0 / (1.0 + slope * slope).sqrt();
            frames[k] = (Vec2::new(-slope * inv, inv), Vec2::new(inv, slope * inv));
            let mut f_n = 0.0;
            if pen > 0.0 {
                f_n = (cp.stiffness_npm * pen + cp.damping_nspm * (g_rate - v.y)).max(0.0);
                hold[k] =
                    -cp.lateral_stiffness_npm * (p.x - anchor[k]) - cp.lateral_damping_nspm * v.x;
            }
            truth.normal[k] = f_n;
            truth.point[k] = [p.x, p.y];
            truth.ground[k] = g;
            truth.ground_slope[k] = slope;
            fn_sum += f_n;
            theta_w += f_n * (s.q[dof::ROLL] - slope.atan());
        }
        // the edges' side forces: each ski on its own, or the common hold shared by load
        match cp.edge_grip {
            EdgeGrip::PerSki => {
                for k in 0..2 {
                    let bound = cp.lateral_friction * truth.normal[k];
                    truth.lateral[k] = skibot_model::bound(hold[k], -bound, bound);
                }
            }
            EdgeGrip::Common if fn_sum > 0.0 => {
                let bound = cp.lateral_friction * fn_sum;
                let total = skibot_model::bound(hold[0] + hold[1], -bound, bound);
                for k in 0..2 {
                    truth.lateral[k] = total * truth.normal[k] / fn_sum;
                }
            }
            EdgeGrip::Common => truth.lateral = [0.0; 2],
        }
        for (k, b) in [dof::LEFT, dof::RIGHT].into_iter().enumerate() {
            let (n_loc, t_loc) = frames[k];
            ext[k] = PointForce {
                body: b,
                point: kin.origin[b],
                force: n_loc * truth.normal[k] + t_loc * truth.lateral[k],
            };
        }
        // actuators, joint friction and end stops
        let rp = &self.robot.params;
        let gear = self.robot.motor.gear_ratio * self.robot.motor.gear_efficiency;
        let mut tau = [0.0; NQ];
        tau[dof::LEFT] = self.gear_force(s.q[dof::LEFT], gear * motor_torque[0]);
        tau[dof::RIGHT] = self.gear_force(s.q[dof::RIGHT], gear * motor_torque[1]);
        tau[dof::TORSO] = gear * motor_torque[2];
        truth.actuator = tau;
        truth.motor_torque = *motor_torque;
        for (j, kind) in [(dof::LEFT, 0), (dof::RIGHT, 0), (dof::TORSO, 1)] {
            tau[j] -= rp.joint_damping[kind] * s.qd[j];
            if self.joint_limits {
                let (lo, hi) = if kind == 0 {
                    (rp.min_extension(), rp.max_extension())
                } else {
                    let l = rp.torso_limit_deg.to_radians();
                    (-l, l)
                };
                let (k, c) = (rp.limit_stiffness[kind], rp.limit_damping[kind]);
                if s.q[j] > hi {
                    tau[j] += (-k * (s.q[j] - hi) - c * s.qd[j]).min(0.0);
                } else if s.q[j] < lo {
                    tau[j] += (k * (lo - s.q[j]) - c * s.qd[j]).max(0.0);
                }
            }
        }
        // an external lateral push at the pelvis (fault injection), N
        tau[dof::Y] += push;
        truth.applied = tau;
        // the effective field of the lateral plane
        let gmag = self.snow.gravity_mps2;
        let theta = if fn_sum > 0.0 { theta_w / fn_sum } else { 0.0 };
        let carve = if fn_sum > 0.0 {
            self.robot.ski.curvature(theta)
        } else {
            0.0
        };
        let v2 = s.v * s.v;
        // eq. (23) as far as the edges carry it: the snow's side force on the robot,
        // m (g b_z + kappa v^2), is bounded by lateral_friction times the summed normal force;
        // beyond it the skis skid and the turn opens
        let m = body.total_mass;
        let kappa = if v2 > 0.01 {
            let cap = cp.lateral_friction * fn_sum / m;
            let gb = gmag * fr.b[2];
            let k = skibot_model::bound(
                carve,
                (-cap - gb) / v2,
                ((cap - gb) / v2).max((-cap - gb) / v2),
            );
            // (sliding sideways at a crawl turns the direction of travel fast, but never
            // tighter than a ski's length)
            let tightest = carve.abs().max(1.0 / self.robot.ski.length);
            skibot_model::bound(k, -tightest, tightest)
        } else {
            carve
        };
        let kn = self.normal_curvature(&fr, s.x, s.y);
        let field = Vec2::new(-gmag * fr.b[2] - kappa * v2, -gmag * fr.n[2] - kn * v2);
        let qdd = body
            .forward_dynamics_with(kin, &s.q, &s.qd, &tau, field, &ext)
            .ok_or("mass matrix not positive definite")?;
        // the path: eqs. (21)-(23) on the surface
        let drag = 0.5 * self.snow.air_density_kgm3 * self.snow.drag_area_m2 * v2;
        // friction on the magnitude of each ski's contact force: the turn's side load counts
        let fric = if s.v > 0.0 {
            self.snow.friction
                * (0..2)
                    .map(|k| truth.normal[k].hypot(truth.lateral[k]))
                    .sum::<f64>()
        } else {
            0.0
        };
        let mut accel = -gmag * fr.t[2] - (fric + drag) / m;
        if s.v <= 0.0 {
            accel = accel.max(0.0);
        }
        let th2 = fr.t[0] * fr.t[0] + fr.t[1] * fr.t[1];
        let phi_rate = kappa * s.v * (fr.t[0] * fr.b[1] - fr.t[1] * fr.b[0]) / th2;
        let d = Continuous {
            q: s.qd,
            qd: qdd,
            x: s.v * fr.t[0],
            y: s.v * fr.t[1],
            phi: phi_rate,
            v: accel,
        };
        let p = [ext[0].point, ext[1].point];
        let half = 0.5 * (p[0] - p[1]).norm();
        truth.b_sr = half;
        truth.cop_deviation = if fn_sum > 0.0 {
            half * (truth.normal[0] - truth.normal[1]) / fn_sum
        } else {
            0.0
        };
        truth.field = [field.x, field.y];
        truth.theta = theta;
        truth.psi_base = fr.b[2].atan2(fr.n[2]);
        let snow_line = (truth.ground[0] - truth.ground[1]) / (p[0].x - p[1].x);
        truth.psi = truth.psi_base + snow_line.atan();
        truth.curvature = kappa;
        truth.carve_curvature = carve;
        truth.accel = accel;
        truth.qdd = qdd;
        Ok((d, truth))
    }

    /// Normal curvature of the base surface along the direction of travel, 1/m (zero on a plane).
    fn normal_curvature(&self, fr: &Frame, x: f64, y: f64) -> f64 {
        match self.terrain.base {
            skibot_world::Base::Plane { .. } => 0.0,
            skibot_world::Base::Grid(ref g) => {
                let h = g.cell;
                let th = (fr.t[0] * fr.t[0] + fr.t[1] * fr.t[1]).sqrt();
                let (ux, uy) = (fr.t[0] / th, fr.t[1] / th);
                let z = |s: f64| self.terrain.base_height(x + s * ux, y + s * uy);
                (z(h) - 2.0 * z(0.0) + z(-h)) / (h * h) * fr.n[2].powi(3)
            }
        }
    }
}

/// The plant: its constant model and mutable state.
#[derive(Debug, Clone)]
pub struct Plant {
    /// Constant model.
    pub model: PlantModel,
    /// Mutable state.
    pub state: PlantState,
}

impl Plant {
    /// Places the robot at the start of the course, standing on the snow in `pose`.
    pub fn new(
        model: PlantModel,
        start: [f64; 2],
        heading: f64,
        speed: f64,
        pose: &InitialPose,
    ) -> Self {
        // the stance at inclination `theta` to the snow line between the feet
        let stance = |theta: f64| {
            skibot_model::zmp::Stance {
                theta: [theta, 0.0, 0.0],
                lc: [pose.stance_height_m, 0.0, 0.0],
                q3: [pose.torso_deg.to_radians(), 0.0, 0.0],
            }
            .coordinates(&model.robot.legs)
            .0
        };
        let theta = pose.inclination_deg.to_radians();
        // stand on the snow under both feet (the irregularities tilt the snow line), sunk in by
        // the static penetration under the weight; levelled, the body keeps its inclination to
        // the slope and the legs take up the snow line's tilt
        let fr = model.frame(start[0], start[1], heading);
        let sink = 0.5 * model.robot.body.total_mass * model.snow.gravity_mps2 * fr.n[2]
            / model.contact.stiffness_npm;
        let mut q = stance(theta);
        for _ in 0..3 {
            let kin = model.robot.body.kinematics(&q);
            let (pl, pr) = (kin.origin[dof::LEFT], kin.origin[dof::RIGHT]);
            let gl = model.ski_ground(&fr, start[0], start[1], pl.x, 0.0).0;
            let gr = model.ski_ground(&fr, start[0], start[1], pr.x, 0.0).0;
            let tilt = ((gl - gr) / (pl.x - pr.x)).atan();
            let q0 = stance(if pose.levelled { theta - tilt } else { theta });
            let (s, c) = tilt.sin_cos();
            q = q0;
            // rotate the whole stance about the MSP by the snow line's tilt, then lift it
            let (y, z) = (q0[dof::Y], q0[dof::Z]);
            q[dof::Y] = c * y - s * z;
            q[dof::Z] = s * y + c * z + 0.5 * (gl + gr) - sink;
            q[dof::ROLL] = q0[dof::ROLL] + tilt;
        }
        // moving with the snow as it passes under the skis, so that the first contact is the
        // resting one: rising and rolling at its rates, or, levelled, rising at its mean rate
        // with each leg following the snow under its ski
        let mut qd = [0.0; NQ];
        {
            let body = &model.robot.body;
            let kin = body.kinematics(&q);
            let (pl, pr) = (kin.origin[dof::LEFT], kin.origin[dof::RIGHT]);
            let rl = model.ski_ground(&fr, start[0], start[1], pl.x, speed).2;
            let rr = model.ski_ground(&fr, start[0], start[1], pr.x, speed).2;
            if pose.levelled {
                qd[dof::Z] = 0.5 * (rl + rr);
                // each foot's height rate from its pelvis' rise and its own leg's extension
                // (the foot's Jacobian)
                for (b, rate) in [(dof::LEFT, rl), (dof::RIGHT, rr)] {
                    let jac = body.point_jacobian(&kin, b, kin.origin[b]);
                    let (by_z, by_e) = (jac[dof::Z].y, jac[b].y);
                    if by_e.abs() > 1e-6 {
                        qd[b] = (rate - by_z * qd[dof::Z]) / by_e;
                    }
                }
            } else {
                let roll_rate = (rl - rr) / (pl.x - pr.x);
                qd[dof::ROLL] = roll_rate;
                // the pelvis origin's rise such that both feet follow the snow
                qd[dof::Z] = 0.5 * (rl + rr) - roll_rate * 0.5 * (pl.x + pr.x - 2.0 * q[dof::Y]);
            }
        }
        let c = Continuous {
            q,
            qd,
            x: start[0],
            y: start[1],
            phi: heading,
            v: speed,
        };
        let mut c = c;
        let kin = model.robot.body.kinematics(&q);
        let mut anchor = [kin.origin[dof::LEFT].x, kin.origin[dof::RIGHT].x];
        // the servos hold a torque through their integrators (without one, nothing to settle on)
        let ki = model.robot.motor.servo_ki;
        let (torque, servo_integral) = if pose.holding && ki > 0.0 {
            let t = model.settle(&mut c, &mut anchor);
            (t, t.map(|t| t / ki))
        } else {
            ([0.0; 3], [0.0; 3])
        };
        let kin = model.robot.body.kinematics(&c.q);
        let mut state = PlantState {
            t: 0.0,
            c,
            anchor,
            servo_integral,
            distance: 0.0,
            fallen: None,
            truth: Truth::default(),
            push: 0.0,
            kin,
            kin_q: c.q,
            prev_roll: 0.0,
        };
        if let Ok((_, truth)) = model.evaluate(&c, Some(&kin), &torque, &anchor, 0.0) {
            state.truth = truth;
        }
        state.prev_roll = c.q[dof::ROLL] + state.truth.psi_base;
        Self { model, state }
    }

    /// What the sensors measure now.
    pub fn measurand(&self, dt: f64) -> Measurand {
        let s = &self.state;
        let legs = &self.model.robot.legs;
        let roll = s.c.q[dof::ROLL] + s.truth.psi_base;
        let kin = &s.kinematics(&self.model);
        let up = |b: usize| -kin.axis[b];
        let along = |k: usize, b: usize| s.truth.contact_force(k).dot(&up(b));
        let fr = self.model.frame(s.c.x, s.c.y, s.c.phi);
        // the specific force at the pelvis in S: its acceleration against the effective field
        let sf = (
            s.truth.qdd[dof::Y] - s.truth.field[0],
            s.truth.qdd[dof::Z] - s.truth.field[1],
        );
        let apparent = sf.0.atan2(sf.1) - s.truth.psi_base;
        Measurand {
            t: s.t,
            roll_apparent: roll + apparent,
            joints: [
                legs.knee_angle(s.c.q[dof::LEFT]),
                legs.knee_angle(s.c.q[dof::RIGHT]),
                s.c.q[dof::TORSO],
            ],
            roll,
            roll_rate: if dt > 0.0 {
                (roll - s.prev_roll) / dt
            } else {
                s.c.qd[dof::ROLL]
            },
            leg_force: [along(0, dof::LEFT), along(1, dof::RIGHT)],
            ground_speed: s.c.v * (fr.t[0] * fr.t[0] + fr.t[1] * fr.t[1]).sqrt(),
        }
    }

    /// Samples the sensors (call once per control tick, before [`Plant::step`]).
    pub fn sense(&mut self, sensors: &mut Sensors, dt: f64) -> SensorFrame {
        let m = self.measure(dt);
        sensors.sample(&m, dt)
    }

    /// What the sensors measure this control tick (once per tick: it keeps the roll for the
    /// next tick's rate).
    pub fn measure(&mut self, dt: f64) -> Measurand {
        let m = self.measurand(dt);
        self.state.prev_roll = m.roll;
        m
    }

    /// Advances the plant by one control tick `dt` under the motor command.
    pub fn step(&mut self, dt: f64, cmd: &MotorCommand) -> Result<(), PlantError> {
        let n = self.model.substeps.max(1);
        let h = dt / n as f64;
        for _ in 0..n {
            self.substep(h, cmd)?;
        }
        self.check_fall();
        Ok(())
    }

    fn servo(&mut self, h: f64, cmd: &MotorCommand) -> [f64; 3] {
        let m = &self.model;
        let w = m.motor_speeds(&self.state.c.q, &self.state.c.qd);
        let mut out = [0.0; 3];
        if !cmd.enable {
            self.state.servo_integral = [0.0; 3];
            return out;
        }
        let mp = &m.robot.motor;
        for i in 0..3 {
            let err = cmd.velocity[i] - w[i];
            let env = m.motor_envelope(w[i]);
            let trial = mp.servo_kp * err + mp.servo_ki * (self.state.servo_integral[i] + err * h);
            // conditional integration: do not wind up against the envelope
            if trial < env[1] && trial > env[0] {
                self.state.servo_integral[i] += err * h;
            }
            let tau = mp.servo_kp * err + mp.servo_ki * self.state.servo_integral[i];
            out[i] = skibot_model::bound(tau, env[0], env[1]);
        }
        out
    }

    fn substep(&mut self, h: f64, cmd: &MotorCommand) -> Result<(), PlantError> {
        let torque = self.servo(h, cmd);
        let anchor = self.state.anchor;
        let push = self.state.push;
        let m = &self.model;
        let s0 = self.state.c;
        let t = self.state.t;
        let div = |what| PlantError::Diverged { t, what };
        let kin0 = self.state.kinematics(m);
        let (k1, truth) = m
            .evaluate(&s0, Some(&kin0), &torque, &anchor, push)
            .map_err(div)?;
        let next = match m.integrator {
            Integrator::SemiImplicitEuler => {
                let mut s = s0;
                for i in 0..NQ {
                    s.qd[i] += h * k1.qd[i];
                    s.q[i] += h * s.qd[i];
                }
                s.v = (s.v + h * k1.v).max(0.0);
                s.phi += h * k1.phi;
                s.x += h * k1.x;
                s.y += h * k1.y;
                s
            }
            Integrator::Rk4 => {
                let (k2, _) = m
                    .evaluate(&s0.axpy(0.5 * h, &k1), None, &torque, &anchor, push)
                    .map_err(div)?;
                let (k3, _) = m
                    .evaluate(&s0.axpy(0.5 * h, &k2), None, &torque, &anchor, push)
                    .map_err(div)?;
                let (k4, _) = m
                    .evaluate(&s0.axpy(h, &k3), None, &torque, &anchor, push)
                    .map_err(div)?;
                let mut s = s0.axpy(h / 6.0, &k1);
                s = s.axpy(h / 3.0, &k2);
                s = s.axpy(h / 3.0, &k3);
                s = s.axpy(h / 6.0, &k4);
                s.v = s.v.max(0.0);
                s
            }
        };
        let finite = next.q.iter().chain(next.qd.iter()).all(|v| v.is_finite())
            && next.x.is_finite()
            && next.y.is_finite()
            && next.v.is_finite();
        if !finite {
            return Err(div("non-finite state"));
        }
        // the edge grip's anchors slide where the grip saturates, and let go off the snow
        let kin = m.robot.body.kinematics(&next.q);
        let cp = &m.contact;
        let x = [kin.origin[dof::LEFT].x, kin.origin[dof::RIGHT].x];
        let k_lat = cp.lateral_stiffness_npm;
        match cp.edge_grip {
            EdgeGrip::PerSki => {
                for k in 0..2 {
                    if truth.normal[k] <= 0.0 {
                        self.state.anchor[k] = x[k];
                    } else {
                        let bound = cp.lateral_friction * truth.normal[k];
                        let spring = -k_lat * (x[k] - self.state.anchor[k]);
                        if spring.abs() > bound {
                            self.state.anchor[k] = x[k] + spring.signum() * bound / k_lat;
                        }
                    }
                }
            }
            EdgeGrip::Common => {
                // the hold is on the skis' common motion: the anchors keep the feet's spacing;
                // each ski on the snow holds with its own stiffness
                let fn_sum = truth.normal[0] + truth.normal[1];
                let holding = truth.normal.iter().filter(|f| **f > 0.0).count() as f64;
                let mid = 0.5 * (x[0] + x[1]);
                let mut a = 0.5 * (self.state.anchor[0] + self.state.anchor[1]);
                if fn_sum <= 0.0 {
                    a = mid;
                } else {
                    let bound = cp.lateral_friction * fn_sum;
                    let spring = -holding * k_lat * (mid - a);
                    if spring.abs() > bound {
                        a = mid + spring.signum() * bound / (holding * k_lat);
                    }
                }
                self.state.anchor = [a + x[0] - mid, a + x[1] - mid];
            }
        }
        self.state.distance += h * s0.v;
        self.state.c = next;
        self.state.kin = kin;
        self.state.kin_q = next.q;
        self.state.t += h;
        self.state.truth = truth;
        Ok(())
    }

    fn check_fall(&mut self) {
        if self.state.fallen.is_some() {
            return;
        }
        let m = &self.model;
        let s = &self.state;
        let tr = &s.truth;
        let (l, r) = (tr.normal[0] > 0.0, tr.normal[1] > 0.0);
        if l != r {
            let lift = [tr.point[0][1] - tr.ground[0], tr.point[1][1] - tr.ground[1]];
            let up = if l { lift[1] } else { lift[0] };
            let tip = up.max(0.0).atan2(2.0 * tr.b_sr.max(1e-6));
            if tip > m.contact.fall_tip_deg.to_radians() {
                self.state.fallen = Some(FallReason::Tipped);
                return;
            }
        }
        // other bodies on the snow: the pelvis bar's ends and the torso's top
        let body = &m.robot.body;
        let kin = &s.kinematics(m);
        let fr = m.frame(s.c.x, s.c.y, s.c.phi);
        let d = m.robot.params.ski_distance_m;
        let pts = [
            body.point(kin, dof::ROLL, Vec2::new(0.5 * d, 0.0)),
            body.point(kin, dof::ROLL, Vec2::new(-0.5 * d, 0.0)),
            body.point(kin, dof::TORSO, Vec2::new(0.0, body.torso_length)),
        ];
        for p in pts {
            if p.y <= m.ground(&fr, s.c.x, s.c.y, p.x) {
                self.state.fallen = Some(FallReason::BodyContact);
                return;
            }
        }
    }

    /// Mechanical energy in S when the field is uniform and constant (no path motion): kinetic
    /// (with the rotors) + field potential + contact and end-stop springs, J.
    pub fn mechanical_energy(&self) -> f64 {
        let m = &self.model;
        let s = &self.state;
        let body = &m.robot.body;
        let kin = body.kinematics(&s.c.q);
        let field = Vec2::new(s.truth.field[0], s.truth.field[1]);
        let mut e = body.kinetic_energy(&s.c.q, &s.c.qd) + body.field_potential(&kin, field);
        let fr = m.frame(s.c.x, s.c.y, s.c.phi);
        for (k, b) in [dof::LEFT, dof::RIGHT].into_iter().enumerate() {
            let p = kin.origin[b];
            let pen = m.ski_ground(&fr, s.c.x, s.c.y, p.x, 0.0).0 - p.y;
            if pen > 0.0 {
                e += 0.5 * m.contact.stiffness_npm * pen * pen;
                let dx = p.x - s.anchor[k];
                e += 0.5 * m.contact.lateral_stiffness_npm * dx * dx;
            }
        }
        if m.joint_limits {
            let rp = &m.robot.params;
            let tl = rp.torso_limit_deg.to_radians();
            for (j, kind, lo, hi) in [
                (dof::LEFT, 0, rp.min_extension(), rp.max_extension()),
                (dof::RIGHT, 0, rp.min_extension(), rp.max_extension()),
                (dof::TORSO, 1, -tl, tl),
            ] {
                let over = (s.c.q[j] - hi).max(0.0) + (lo - s.c.q[j]).max(0.0);
                e += 0.5 * rp.limit_stiffness[kind] * over * over;
            }
        }
        e
    }

    /// Evaluates the plant at its current state with the given motor torques, without advancing
    /// it: the ground truth of that instant (accelerations, contact forces, field).
    pub fn evaluate_now(&self, motor_torque: &[f64; 3]) -> Result<Truth, PlantError> {
        self.model
            .evaluate(
                &self.state.c,
                None,
                motor_torque,
                &self.state.anchor,
                self.state.push,
            )
            .map(|(_, t)| t)
            .map_err(|what| PlantError::Diverged {
                t: self.state.t,
                what,
            })
    }

    /// Robot's centre of mass in S, m.
    pub fn center_of_mass(&self) -> Vec2 {
        let body = &self.model.robot.body;
        body.center_of_mass(&body.kinematics(&self.state.c.q))
    }

    /// Moment of the contact forces about the S origin, N m (for statics checks).
    pub fn contact_moment(&self) -> f64 {
        let tr = &self.state.truth;
        (0..2)
            .map(|k| cross(tr.contact_point(k), tr.contact_force(k)))
            .sum()
    }
}

/// The plant as a block: the control tick and the motor command, through its sub-steps.
impl skibot_msgs::Block for Plant {
    type Input<'a> = (f64, &'a MotorCommand);
    type Output = Result<(), PlantError>;

    fn step(&mut self, (dt, cmd): Self::Input<'_>) -> Self::Output {
        Plant::step(self, dt, cmd)
    }
}
