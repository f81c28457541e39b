//! The low-level controller, 1 kHz (paper section 3, figs. 5-6; docs/model.md, The low-level controller).
//!
//! It reads [`SensorFrame`]s and [`LowerCommand`]s and writes [`MotorCommand`]s and
//! [`LowerState`]s. This crate does not depend on the plant: what it knows of the robot is its
//! design (the [`RobotModel`]) and what the sensors report.
//!
//! Per tick:
//! 1. inclination `theta` and stance height `l_c` from the knee encoders (eq. 2), rates by
//!    filtered differences; the desired inclination from the desired radius (eq. 1 inverted);
//! 2. the local ground inclination `psi` = inclination unit - `theta`, low-pass filtered; from
//!    `psi` and the GPS speed, the inclination margins: the range of `theta` whose static ZMP
//!    keeps `Phi >= 0.75` (eq. 16) with the torso where it would go; the command is limited to it;
//! 3. decision control (fig. 6): a PD law on the inclination error, saturated to the accelerations
//!    that keep the dynamic ZMP (eqs. 14-15, from the model's backward Newton-Euler pass) within
//!    `0.6 b_sr`, integrated to an inclination rate and mapped to knee rates (eqs. 7-8);
//! 4. torso: if `Phi` with that acceleration is still below 0.75, the torso acceleration that
//!    brings the ZMP back to the MSP; otherwise the torso moves to its statically optimal angle;
//! 5. active compliance (eqs. 18-20): the ground reaction forces estimated from the model's ZMP
//!    against the measured ones, through a dead zone, added to the leg rates;
//! 6. motor velocity commands for the motion controllers.

pub mod guard;

pub use guard::{LowerParams, SensorGuard, Watchdog};
use serde::{Deserialize, Serialize};
use skibot_model::bound;
use skibot_model::zmp::{self, Stance, StanceWrench, TorsoAt};
use skibot_model::{Checker, RobotModel, Vec2};
use skibot_msgs::{mode, LowerCommand, LowerState, MotorCommand, SensorFrame};

/// The highest corner frequency a filter of the lower level may have, Hz: half the paper's
/// 1 kHz control rate (a filter above it does nothing a sampled controller can use).
pub const FILTER_HZ_MAX: f64 = 500.0;

/// Controller parameters (scenario section `[control]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ControlParams {
    /// Motors powered (true). False leaves the robot uncontrolled.
    pub enabled: bool,
    /// Stability control: margins, acceleration saturation and torso stabilisation (true). False
    /// tracks the desired radius kinematically, torso held upright.
    pub stability: bool,
    /// Hold the torso at `q3 = 0` (false): the paper's "fixed torso" comparison.
    pub torso_locked: bool,
    /// The margins count on the torso's static range even when the torso is locked (true), so
    /// that a locked-torso run makes the same turns as a free one, as in the paper's comparison
    /// (figs. 14, 17). False gives margins that respect the locked torso.
    pub margins_count_on_torso: bool,
    /// Active compliance, eqs. (18)-(20) (true).
    pub compliance: bool,
    /// Gravity the controller assumes, m/s^2 (9.81).
    pub gravity_mps2: f64,
    /// Cut-off of the low-pass filter on the local ground inclination, Hz (2).
    pub psi_filter_hz: f64,
    /// Cross-over of the complementary filter that fuses the gyroscope (above) with the
    /// inclination unit (below), Hz (0.2). The inclination unit feels the turn's centrifugal
    /// acceleration; the controller takes it out with its own turn model before fusing.
    pub tilt_fusion_hz: f64,
    /// For this long from the start, s (0.05), the roll's fusion averages every inclination
    /// reading so far and the `psi` filter follows the fused roll with the same gain (`1 / n`
    /// after `n` readings, where it is above the filter's own): a single first reading, taken
    /// while the robot settles onto the snow, does not set the estimate for the filter's whole
    /// time constant. 0: the first reading sets it.
    pub alignment_s: f64,
    /// Cut-off of the low-pass filter on the GPS speed, Hz (0.5).
    pub speed_filter_hz: f64,
    /// Cut-off of the filter on encoder-differenced rates, Hz (40).
    pub rate_filter_hz: f64,
    /// Stability index below which the torso stabilises the robot, eq. (16) (paper: 0.75).
    pub stability_threshold: f64,
    /// The inclination margins keep the static ZMP, corrected by the measured ZMP's slow part,
    /// within this fraction of `b_sr` (paper: 0.5, `Phi = 0.75`). A run that skis at the margins
    /// all the time wants a reserve for the dynamics (the `carving` preset keeps 0.35).
    pub margin_zmp_fraction: f64,
    /// Cut-off of the filter through which the margins take the slow part of the force sensors'
    /// correction of the model ZMP (the measured ZMP in the loop), Hz (0.5; 0 leaves the margins
    /// on the model alone).
    pub margin_bias_hz: f64,
    /// The margins leave room for this multiple of the measured ZMP's recent swing (2; 0: the
    /// paper's fixed margins; 1 would keep the static ZMP plus the largest swing of the last
    /// `margin_swing_decay_s` within `margin_zmp_fraction`, but the force sensors' filters see
    /// about half of the quick swing). The swing is what the force sensors measure above
    /// `margin_swing_hz`: bumps felt at speed, which grow with it. It holds the true CoP of the
    /// 10 degree slope within 0.6 `b_sr` instead of lifting a ski, at the price of gates on
    /// courses the feasibility test calls infeasible (docs/robustness.md).
    pub margin_swing_reserve: f64,
    /// The part of the swing the margins need no room for, as a fraction of `b_sr` (0).
    pub margin_swing_allowance: f64,
    /// The swing is the measured ZMP less its part slower than this, Hz (2).
    pub margin_swing_hz: f64,
    /// The swing's envelope decays with this time constant, s (1).
    pub margin_swing_decay_s: f64,
    /// The reserve never takes the margins below this fraction of `b_sr` (0.25), so the robot
    /// still turns.
    pub margin_min_fraction: f64,
    /// Largest rate of change of the commanded inclination acceleration, rad/s^3 (300): a smooth
    /// acceleration the motion controllers can follow, so that the ZMP the model predicts is the
    /// one the robot makes.
    pub max_inclination_jerk: f64,
    /// The PD acceleration is saturated to keep the dynamic ZMP within this fraction of `b_sr`
    /// (paper: 0.6).
    pub accel_zmp_fraction: f64,
    /// How often the inclination margins are recomputed, Hz (25; they follow the filtered `psi`
    /// and the 4 Hz GPS speed).
    pub margin_update_hz: f64,
    /// Range of the statically optimal torso angle, +- deg (20): the torso's target when the
    /// robot is stable, and what the margins count on. The rest of the torso's range is kept in
    /// reserve for the dynamic stabilisation of fig. 6.
    pub torso_static_range_deg: f64,
    /// The inclination rate command may run ahead of the measured rate by at most this, rad/s
    /// (0.5; an anti-windup for the integrated acceleration).
    pub rate_command_band: f64,
    /// Largest rate at which the inclination reference moves, rad/s (0.5): edge changes are
    /// progressive, as a skier's are. Chosen on seeds 500-529 of the robustness rows among
    /// 0.4, 0.5 and 0.6 (docs/robustness.md): 0.4 is late into the next turn on 12 m gates.
    pub inclination_slew_rate: f64,
    /// Proportional gain of the inclination PD law, 1/s^2 (25).
    pub kp_inclination: f64,
    /// Derivative gain of the inclination PD law, 1/s (10).
    pub kd_inclination: f64,
    /// Fraction of the saturation bound the rate shaping counts on for braking (0.5).
    pub brake_fraction: f64,
    /// Largest inclination acceleration, rad/s^2 (40; the bound when stability control is off).
    pub max_inclination_accel: f64,
    /// Lead on the rate commands for the motion controllers' lag, s (0.008).
    pub servo_lead_s: f64,
    /// Cut-off of the observer that corrects the model's ZMP by the one the force sensors
    /// measure, Hz (8; 0 turns it off).
    pub zmp_observer_hz: f64,
    /// Proportional gain of the stance-height loop, 1/s (5).
    pub kp_stance: f64,
    /// Largest acceleration of the stance height, m/s^2 (3). The skis' load changes by the
    /// robot's mass times it: a stance commanded lower in one step would otherwise drop the
    /// pelvis at the loop's full rate and leave the skis unloaded for a moment.
    pub stance_accel_limit: f64,
    /// Proportional gain of the torso PD law, 1/s^2 (100).
    pub kp_torso: f64,
    /// Derivative gain of the torso PD law, 1/s (20).
    pub kd_torso: f64,
    /// While the robot is statically stable, the torso's motion toward its static optimum keeps
    /// the dynamic ZMP within this fraction of `b_sr` (0.4).
    pub torso_zmp_fraction: f64,
    /// Gain multiplier of the torso PD law while it stabilises the robot (2), reached at the
    /// end of `stabilizing_blend`.
    pub stabilizing_gain: f64,
    /// The torso's stabilising action grows over this span of the static ZMP beyond the edge
    /// of static stability, in `b_sr` (0.3): from `Phi` = `stability_threshold` (0.75, the
    /// static ZMP at 0.5 `b_sr`) to that much further out, its
    /// target's range widens from `torso_static_range_deg` to the torso's whole reach and its
    /// gain from 1 to `stabilizing_gain`. 0: all at once at the edge, where a robot held at its
    /// margins at speed, crossing it by a hair, threw its torso and lifted a ski.
    pub stabilizing_blend: f64,
    /// When the torso stabilises, it brings the ZMP back to this fraction of `b_sr` (0.5: the
    /// edge of the region where `Phi >= 0.75`).
    pub torso_recover_fraction: f64,
    /// Largest torso acceleration the stabilisation adds to the torso's own motion, rad/s^2 (15).
    pub torso_stabilizing_accel: f64,
    /// Largest torso acceleration commanded, rad/s^2 (60).
    pub torso_accel_limit: f64,
    /// Leveling: the fraction of the snow's quick tilt rate under the skis that the legs take up
    /// (1; 0: the robot rolls with the snow).
    pub level_gain: f64,
    /// Leveling: tilts slower than this cut-off are followed, Hz (0.5).
    pub level_cutoff_hz: f64,
    /// Leveling acts only while each ski's measured force is above this fraction of the
    /// robot's weight (0.15).
    pub level_min_load: f64,
    /// Leveling: largest inclination rate it adds, rad/s (0.5).
    pub level_rate_limit: f64,
    /// Cut-off of the low-pass filter on the force sensors (after a median of three), Hz (30).
    pub force_filter_hz: f64,
    /// Compliance gain `K_c`, leg extension rate per newton of force error, m/(s N) (1e-3).
    /// With the snow's stiffness this closes a force loop; much higher gains make the ski chatter.
    pub compliance_gain: f64,
    /// Compliance dead zone `sigma`, N (15).
    pub compliance_deadzone_n: f64,
    /// Largest leg extension rate the compliance may add, m/s (0.3).
    pub compliance_rate_limit: f64,
    /// Weight of the compliance's differential part, the legs yielding against each other
    /// (which tilts the robot and moves its centre of pressure), against the common part, both
    /// legs yielding together to a shock (0.3; 1 is eqs. 19-20 as printed, which on this robot
    /// pushes the true centre of pressure further than no compliance does).
    pub compliance_differential: f64,
}

impl Default for ControlParams {
    fn default() -> Self {
        Self {
            enabled: true,
            stability: true,
            torso_locked: false,
            margins_count_on_torso: true,
            compliance: true,
            gravity_mps2: 9.81,
            psi_filter_hz: 2.0,
            tilt_fusion_hz: 0.2,
            alignment_s: 0.05,
            speed_filter_hz: 0.5,
            rate_filter_hz: 40.0,
            stability_threshold: 0.75,
            margin_zmp_fraction: 0.5,
            margin_bias_hz: 0.5,
            margin_swing_reserve: 2.0,
            margin_swing_allowance: 0.0,
            margin_swing_hz: 2.0,
            margin_swing_decay_s: 1.0,
            margin_min_fraction: 0.25,
            max_inclination_jerk: 300.0,
            accel_zmp_fraction: 0.6,
            margin_update_hz: 25.0,
            torso_static_range_deg: 20.0,
            rate_command_band: 0.5,
            inclination_slew_rate: 0.5,
            kp_inclination: 25.0,
            kd_inclination: 10.0,
            brake_fraction: 0.5,
            max_inclination_accel: 40.0,
            servo_lead_s: 0.008,
            zmp_observer_hz: 8.0,
            kp_stance: 5.0,
            stance_accel_limit: 3.0,
            kp_torso: 100.0,
            kd_torso: 20.0,
            torso_zmp_fraction: 0.4,
            stabilizing_gain: 2.0,
            stabilizing_blend: 0.3,
            torso_recover_fraction: 0.5,
            torso_stabilizing_accel: 15.0,
            torso_accel_limit: 60.0,
            level_gain: 1.0,
            level_cutoff_hz: 0.5,
            level_min_load: 0.15,
            level_rate_limit: 0.5,
            force_filter_hz: 30.0,
            compliance_gain: 1e-3,
            compliance_deadzone_n: 15.0,
            compliance_rate_limit: 0.3,
            compliance_differential: 0.3,
        }
    }
}

impl ControlParams {
    /// Validates every field, naming it under `prefix`; `control_hz` is the controller's rate.
    pub fn check(&self, prefix: &str, control_hz: f64, c: &mut Checker) {
        let f = |n: &str| format!("{prefix}.{n}");
        c.positive(&f("gravity_mps2"), self.gravity_mps2, 30.0);
        c.positive(&f("psi_filter_hz"), self.psi_filter_hz, FILTER_HZ_MAX);
        c.positive(&f("tilt_fusion_hz"), self.tilt_fusion_hz, FILTER_HZ_MAX);
        c.within(&f("alignment_s"), self.alignment_s, 0.0, 10.0);
        c.positive(&f("rate_filter_hz"), self.rate_filter_hz, FILTER_HZ_MAX);
        c.positive(&f("speed_filter_hz"), self.speed_filter_hz, FILTER_HZ_MAX);
        c.within(
            &f("stability_threshold"),
            self.stability_threshold,
            0.0,
            0.99,
        );
        c.within(&f("accel_zmp_fraction"), self.accel_zmp_fraction, 0.05, 1.0);
        c.within(
            &f("margin_zmp_fraction"),
            self.margin_zmp_fraction,
            0.05,
            1.0,
        );
        c.positive(&f("max_inclination_jerk"), self.max_inclination_jerk, 1e5);
        c.within(
            &f("margin_swing_reserve"),
            self.margin_swing_reserve,
            0.0,
            10.0,
        );
        c.within(
            &f("margin_swing_allowance"),
            self.margin_swing_allowance,
            0.0,
            1.0,
        );
        c.positive(&f("margin_swing_hz"), self.margin_swing_hz, FILTER_HZ_MAX);
        c.within(
            &f("margin_swing_decay_s"),
            self.margin_swing_decay_s,
            1e-3,
            1e3,
        );
        c.within(
            &f("margin_min_fraction"),
            self.margin_min_fraction,
            0.0,
            1.0,
        );
        c.positive(&f("margin_update_hz"), self.margin_update_hz, FILTER_HZ_MAX);
        c.non_negative(&f("margin_bias_hz"), self.margin_bias_hz, FILTER_HZ_MAX);
        c.within(
            &f("torso_static_range_deg"),
            self.torso_static_range_deg,
            0.0,
            90.0,
        );
        c.positive(&f("rate_command_band"), self.rate_command_band, 20.0);
        c.positive(
            &f("inclination_slew_rate"),
            self.inclination_slew_rate,
            20.0,
        );
        c.non_negative(&f("kp_inclination"), self.kp_inclination, 1e4);
        c.non_negative(&f("kd_inclination"), self.kd_inclination, 1e3);
        c.within(&f("brake_fraction"), self.brake_fraction, 0.01, 1.0);
        c.positive(&f("max_inclination_accel"), self.max_inclination_accel, 1e4);
        c.within(&f("servo_lead_s"), self.servo_lead_s, 0.0, 0.1);
        c.non_negative(&f("zmp_observer_hz"), self.zmp_observer_hz, FILTER_HZ_MAX);
        c.non_negative(&f("kp_stance"), self.kp_stance, 1e3);
        c.positive(&f("stance_accel_limit"), self.stance_accel_limit, 1e3);
        c.non_negative(&f("kp_torso"), self.kp_torso, 1e5);
        c.non_negative(&f("kd_torso"), self.kd_torso, 1e4);
        c.positive(&f("torso_accel_limit"), self.torso_accel_limit, 1e4);
        c.non_negative(
            &f("torso_stabilizing_accel"),
            self.torso_stabilizing_accel,
            1e4,
        );
        c.within(
            &f("torso_recover_fraction"),
            self.torso_recover_fraction,
            0.0,
            1.0,
        );
        c.within(&f("stabilizing_gain"), self.stabilizing_gain, 0.0, 10.0);
        c.within(&f("stabilizing_blend"), self.stabilizing_blend, 0.0, 1.0);
        c.within(&f("torso_zmp_fraction"), self.torso_zmp_fraction, 0.05, 1.0);
        c.positive(&f("force_filter_hz"), self.force_filter_hz, FILTER_HZ_MAX);
        c.within(&f("level_gain"), self.level_gain, 0.0, 1.0);
        c.positive(&f("level_cutoff_hz"), self.level_cutoff_hz, FILTER_HZ_MAX);
        c.within(&f("level_min_load"), self.level_min_load, 0.0, 0.5);
        c.non_negative(&f("level_rate_limit"), self.level_rate_limit, 20.0);
        c.non_negative(&f("compliance_gain"), self.compliance_gain, 1.0);
        c.non_negative(&f("compliance_deadzone_n"), self.compliance_deadzone_n, 1e4);
        c.non_negative(
            &f("compliance_rate_limit"),
            self.compliance_rate_limit,
            20.0,
        );
        c.within(
            &f("compliance_differential"),
            self.compliance_differential,
            0.0,
            1.0,
        );
        for (name, v) in [
            ("psi_filter_hz", self.psi_filter_hz),
            ("tilt_fusion_hz", self.tilt_fusion_hz),
            ("rate_filter_hz", self.rate_filter_hz),
            ("margin_update_hz", self.margin_update_hz),
            ("zmp_observer_hz", self.zmp_observer_hz),
            ("margin_bias_hz", self.margin_bias_hz),
            ("margin_swing_hz", self.margin_swing_hz),
            ("force_filter_hz", self.force_filter_hz),
            ("level_cutoff_hz", self.level_cutoff_hz),
        ] {
            if v.is_finite() && v > control_hz {
                c.fail(
                    &f(name),
                    v,
                    &format!("must not exceed the control rate rates.control_hz = {control_hz}"),
                );
            }
        }
    }

    /// Largest ZMP deviation, as a fraction of `b_sr`, that keeps the stability index at the
    /// threshold: `sqrt(1 - Phi_min)` (0.5 for 0.75).
    pub fn margin_fraction(&self) -> f64 {
        (1.0 - self.stability_threshold).sqrt()
    }
}

/// First-order low-pass filter coefficient for cut-off `fc` at sample time `dt`.
fn lowpass_alpha(fc: f64, dt: f64) -> f64 {
    let rc = 1.0 / (std::f64::consts::TAU * fc);
    dt / (dt + rc)
}

/// The dead zone of eqs. (19)-(20): zero within `+-sigma`, shifted linear outside.
pub fn dead_zone(x: f64, sigma: f64) -> f64 {
    if x > sigma {
        x - sigma
    } else if x < -sigma {
        x + sigma
    } else {
        0.0
    }
}

/// The low-level controller: its constant model and its state.
#[derive(Debug, Clone)]
pub struct LowLevelController {
    model: RobotModel,
    p: ControlParams,
    dt: f64,
    a_psi: f64,
    a_tilt: f64,
    a_rate: f64,
    a_obs: f64,
    margin_every: u64,
    // state
    tick: u64,
    started: bool,
    theta: f64,
    theta_rate: f64,
    lc: f64,
    lc_rate: f64,
    q3: f64,
    q3_rate: f64,
    psi: f64,
    roll: f64,
    a_level: f64,
    snow_tilt_lp: f64,
    snow_tilt_rate_hp: f64,
    speed: f64,
    theta_rate_cmd: f64,
    lc_rate_cmd: f64,
    q3_rate_cmd: f64,
    q3_accel: f64,
    theta_accel: f64,
    margin: [f64; 2],
    zmp_bias: f64,
    margin_bias: f64,
    a_margin_bias: f64,
    /// The measured ZMP ratio's slow part, its swing's envelope, and the margin fraction they
    /// leave.
    swing_lp: f64,
    swing: f64,
    a_swing: f64,
    swing_decay: f64,
    margin_limit: f64,
    last_model_dev: f64,
    theta_ref: f64,
    a_force: f64,
    force_hist: [[f64; 3]; 2],
    force: [f64; 2],
    inverted: (f64, f64, f64),
    a_speed: f64,
    speed_seen: bool,
}

/// What the controller decided in a tick, beyond the messages (for logging).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ControlDetail {
    /// Inclination acceleration commanded (after saturation), rad/s^2.
    pub theta_accel: f64,
    /// Its saturation bounds, rad/s^2.
    pub accel_bounds: [f64; 2],
    /// Torso angle the controller steers to, rad.
    pub torso_target: f64,
    /// Estimated ski forces, eq. (18), N.
    pub estimated_force: [f64; 2],
    /// Compliance leg rates, m/s.
    pub compliance_rate: [f64; 2],
    /// The observer's correction of the model ZMP from the force sensors, m.
    pub zmp_bias: f64,
    /// Model ZMP deviation for the same leg motion with the torso fixed at `q3 = 0` (the paper's
    /// fig. 17 comparison), m.
    pub zmp_fixed_torso: f64,
}

impl LowLevelController {
    /// A controller for `model`, run every `dt` seconds.
    pub fn new(model: &RobotModel, p: &ControlParams, dt: f64) -> Self {
        let reach = model.max_inclination(model.params.leg_nominal_extension_m);
        Self {
            model: model.clone(),
            p: p.clone(),
            dt,
            a_psi: lowpass_alpha(p.psi_filter_hz, dt),
            a_tilt: lowpass_alpha(p.tilt_fusion_hz, dt),
            a_rate: lowpass_alpha(p.rate_filter_hz, dt),
            a_obs: if p.zmp_observer_hz > 0.0 {
                lowpass_alpha(p.zmp_observer_hz, dt)
            } else {
                0.0
            },
            margin_every: ((1.0 / (p.margin_update_hz * dt)).round() as u64).max(1),
            tick: 0,
            started: false,
            theta: 0.0,
            theta_rate: 0.0,
            lc: 0.0,
            lc_rate: 0.0,
            q3: 0.0,
            q3_rate: 0.0,
            psi: 0.0,
            roll: 0.0,
            a_level: lowpass_alpha(p.level_cutoff_hz.max(1e-6), dt),
            snow_tilt_lp: 0.0,
            snow_tilt_rate_hp: 0.0,
            speed: 0.0,
            theta_rate_cmd: 0.0,
            lc_rate_cmd: 0.0,
            q3_rate_cmd: 0.0,
            q3_accel: 0.0,
            theta_accel: 0.0,
            margin: [-reach, reach],
            zmp_bias: 0.0,
            margin_bias: 0.0,
            a_margin_bias: if p.margin_bias_hz > 0.0 {
                lowpass_alpha(p.margin_bias_hz, dt)
            } else {
                0.0
            },
            swing_lp: 0.0,
            swing: 0.0,
            a_swing: lowpass_alpha(p.margin_swing_hz, dt),
            swing_decay: (-dt / p.margin_swing_decay_s).exp(),
            margin_limit: p.margin_zmp_fraction,
            last_model_dev: 0.0,
            theta_ref: 0.0,
            a_force: lowpass_alpha(p.force_filter_hz, dt),
            force_hist: [[0.0; 3]; 2],
            force: [0.0; 2],
            inverted: (f64::NAN, f64::NAN, 0.0),
            a_speed: lowpass_alpha(p.speed_filter_hz, dt),
            speed_seen: false,
        }
    }

    /// The parameters.
    pub fn params(&self) -> &ControlParams {
        &self.p
    }

    fn field(&self, theta: f64) -> Vec2 {
        let g = self.p.gravity_mps2;
        let kappa = self.model.ski.curvature(theta);
        let (s, c) = self.psi.sin_cos();
        Vec2::new(-g * s - kappa * self.speed * self.speed, -g * c)
    }

    fn torso_policy(&self, theta: f64, lc: f64, field: Vec2, limit: f64) -> f64 {
        if self.p.torso_locked || !self.p.stability {
            0.0
        } else {
            zmp::static_optimal_torso(&self.model.body, &self.model.legs, theta, lc, field, limit)
        }
    }

    fn torso_reach(&self) -> f64 {
        0.9 * self.model.params.torso_limit_deg.to_radians()
    }

    fn torso_static_range(&self) -> f64 {
        self.p
            .torso_static_range_deg
            .to_radians()
            .min(self.torso_reach())
    }

    /// Static ZMP deviation over `b_sr` in a steady turn at inclination `theta`.
    fn static_ratio(&self, theta: f64, lc: f64) -> f64 {
        let field = self.field(theta);
        let torso = if self.p.torso_locked && !self.p.margins_count_on_torso || !self.p.stability {
            TorsoAt::Angle(0.0)
        } else {
            TorsoAt::Optimal(self.torso_static_range())
        };
        let (_, dev) =
            zmp::static_balance(&self.model.body, &self.model.legs, theta, lc, field, torso);
        // with the measured ZMP in the loop: the slow part of the force sensors' correction
        (dev + self.margin_bias)
            / zmp::stable_region_half_width(self.model.legs.ski_distance, theta)
    }

    /// How far into the torso's stabilisation a pose of static stability index `static_phi` is:
    /// 0 while statically stable (`Phi >= stability_threshold`), rising linearly with the
    /// static ZMP beyond that edge to 1 at `stabilizing_blend` `b_sr` further out (at once
    /// with 0).
    fn stabilizing_share(&self, static_phi: f64) -> f64 {
        let p = &self.p;
        if static_phi >= p.stability_threshold {
            return 0.0;
        }
        if p.stabilizing_blend <= 0.0 {
            return 1.0;
        }
        let edge = (1.0 - p.stability_threshold).max(0.0).sqrt();
        let ratio = (1.0 - static_phi).max(0.0).sqrt();
        ((ratio - edge) / p.stabilizing_blend).clamp(0.0, 1.0)
    }

    /// [`LowLevelController::inclination_margins`] at speed `speed` on a ground inclination `psi`
    /// (for planning ahead: the controller's own state is left as it is).
    pub fn margins_at(&self, speed: f64, psi: f64, lc: f64, target: f64) -> [f64; 2] {
        let mut c = self.clone();
        c.speed = speed;
        c.psi = psi;
        c.inclination_margins(lc, target)
    }

    /// How long this controller takes to carry `measure(theta)` through an edge change from
    /// `from` to `to` rad, s: the reference moving at the slew rate, followed by the decision
    /// control's PD law (stage 3 of [`LowLevelController::step`]: its rate shaping, jerk limit
    /// and `max_inclination_accel`, without the ZMP's acceleration bounds), the inclination taken
    /// as the double integral of the acceleration it commands. Given as the duration of the
    /// linear ramp that rises as the measure does over the middle of the change: the time from
    /// 10 % to 90 % of it, over 0.8. For the inclination itself (`measure` the identity) and an
    /// instant PD law it is the slew rate's time; the law's own lag lengthens it, most for small
    /// changes. With the ski's curvature as the measure (eq. 1, nearly all of it within a few
    /// degrees of edging) it is how long the path's curvature takes to change.
    pub fn edge_change_s(&self, from: f64, to: f64, measure: impl Fn(f64) -> f64) -> f64 {
        let p = &self.p;
        let dt = self.dt;
        let (m0, m1) = (measure(from), measure(to));
        if (to - from).abs() < 1e-9 || (m1 - m0).abs() < 1e-12 || dt <= 0.0 {
            return 0.0;
        }
        let dir = (to - from).signum();
        let change = (to - from).abs();
        let slew = p.inclination_slew_rate * dt;
        let brake = bound(
            p.brake_fraction * p.max_inclination_accel,
            0.5,
            p.max_inclination_accel,
        );
        let dj = p.max_inclination_jerk * dt;
        // the change's progress, from 0 to `change`, and what the measure has covered of its own
        let (mut reference, mut th, mut rate, mut acc) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
        let covered = |th: f64| (measure(from + dir * th) - m0) / (m1 - m0);
        let (mut t10, mut t90) = (None, None);
        // ten times the slew rate's time and ten seconds more bound the wait
        let steps = ((10.0 * change / slew.max(1e-12)) + 10.0 / dt).min(1e7) as usize;
        for i in 1..=steps {
            reference = (reference + slew).min(change);
            let err = reference - th;
            let rate_des = err.signum()
                * (p.kp_inclination / p.kd_inclination.max(1e-9) * err.abs())
                    .min((2.0 * brake * err.abs()).sqrt());
            let pd = p.kd_inclination * (rate_des - rate);
            acc = bound(
                bound(pd, acc - dj, acc + dj),
                -p.max_inclination_accel,
                p.max_inclination_accel,
            );
            rate += acc * dt;
            th += rate * dt;
            let t = i as f64 * dt;
            let c = covered(th);
            if t10.is_none() && c >= 0.1 {
                t10 = Some(t);
            }
            if c >= 0.9 {
                t90 = Some(t);
                break;
            }
        }
        match (t10, t90) {
            (Some(a), Some(b)) => (b - a) / 0.8,
            // a law that never gets there (no gain): as long as it was watched
            _ => steps as f64 * dt,
        }
    }

    /// Inclination margins: the interval of `theta` whose static ZMP (in a steady turn at that
    /// inclination) stays within the margin fraction of `b_sr`, within the legs' reach. At speed
    /// the feasible inclinations can split into a band around upright and bands of carving
    /// leans; the margins are the band whose edges are nearest to the inclination asked for,
    /// `target`.
    pub fn inclination_margins(&self, lc: f64, target: f64) -> [f64; 2] {
        let reach = self.model.max_inclination(lc);
        let limit = self.margin_limit;
        const N: usize = 24;
        let step = 2.0 * reach / N as f64;
        let mut ratio = [0.0; N + 1];
        let th = |k: usize| -reach + k as f64 * step;
        for (k, r) in ratio.iter_mut().enumerate() {
            *r = self.static_ratio(th(k), lc);
        }
        let ok = |k: usize| ratio[k].abs() <= limit;
        if !(0..=N).any(ok) {
            // nowhere feasible: the least bad inclination
            let k = (0..=N)
                .min_by(|&a, &b| ratio[a].abs().total_cmp(&ratio[b].abs()))
                .unwrap_or(N / 2);
            return [th(k), th(k)];
        }
        let refine = |inside: f64, outside: f64| {
            let (mut a, mut b) = (inside, outside);
            for _ in 0..7 {
                let m = 0.5 * (a + b);
                if self.static_ratio(m, lc).abs() <= limit {
                    a = m;
                } else {
                    b = m;
                }
            }
            a
        };
        // the feasible band through grid point `k0`, its edges refined between the grid points
        let band = |k0: usize| {
            let (mut lo, mut hi) = (k0, k0);
            while lo > 0 && ok(lo - 1) {
                lo -= 1;
            }
            while hi < N && ok(hi + 1) {
                hi += 1;
            }
            let min = if lo == 0 {
                -reach
            } else {
                refine(th(lo), th(lo - 1))
            };
            let max = if hi == N {
                reach
            } else {
                refine(th(hi), th(hi + 1))
            };
            [min, max]
        };
        // the feasible band nearest to the inclination asked for, by the distance from it to
        // the bands' refined edges (the grid's spacing alone would call a band whose edge is
        // a hair away as near as one a grid step away)
        let here = (((target + reach) / step).round().max(0.0) as usize).min(N);
        if ok(here) {
            return band(here);
        }
        let below = (0..here).rev().find(|&k| ok(k)).map(band);
        let above = (here + 1..=N).find(|&k| ok(k)).map(band);
        let off = |b: &[f64; 2]| (b[0] - target).max(target - b[1]).max(0.0);
        // (one of the two exists: some grid point is feasible and `here` is not)
        below
            .into_iter()
            .chain(above)
            .min_by(|a, b| off(a).total_cmp(&off(b)))
            .unwrap_or([target, target])
    }

    /// The base wrench of the current stance as an affine function of the accelerations.
    fn stance_wrench(&self) -> StanceWrench {
        let stance = Stance {
            theta: [self.theta, self.theta_rate, 0.0],
            lc: [self.lc, self.lc_rate, 0.0],
            q3: [self.q3, self.q3_rate, 0.0],
        };
        StanceWrench::new(
            &self.model.body,
            &self.model.legs,
            &stance,
            self.field(self.theta),
        )
    }

    /// The controller's ZMP estimate (model plus the force sensors' correction) and the normal
    /// force, for inclination acceleration `thdd` and torso acceleration `q3dd`.
    fn dynamic_zmp(&self, sw: &StanceWrench, thdd: f64, q3dd: f64) -> (f64, f64) {
        let (dev, f) = sw.zmp(thdd, q3dd);
        (dev + self.zmp_bias, f)
    }

    /// One control tick.
    pub fn step(
        &mut self,
        s: &SensorFrame,
        cmd: &LowerCommand,
    ) -> (MotorCommand, LowerState, ControlDetail) {
        let legs = self.model.legs;
        let p = self.p.clone();
        let dt = self.dt;
        // 1. encoders -> inclination, stance height, torso
        let e_l = legs.extension(s.encoders[0]);
        let e_r = legs.extension(s.encoders[1]);
        let theta = legs.inclination(s.encoders[0], s.encoders[1]);
        let lc = 0.5 * (e_l + e_r);
        let q3 = s.encoders[2];
        // the pelvis roll: the gyroscope fused with the inclination unit, whose reading leans
        // with the turn's centrifugal acceleration (taken out with the controller's own turn
        // model at the measured inclination and speed)
        let g = p.gravity_mps2;
        let centripetal = self.model.ski.curvature(theta) * self.speed * self.speed;
        let (sp, cp) = self.psi.sin_cos();
        let lean = (g * sp + centripetal).atan2(g * cp) - self.psi;
        let roll_ref = s.inclination - lean;
        if self.started {
            let ar = self.a_rate;
            self.theta_rate += ar * ((theta - self.theta) / dt - self.theta_rate);
            self.lc_rate += ar * ((lc - self.lc) / dt - self.lc_rate);
            self.q3_rate += ar * ((q3 - self.q3) / dt - self.q3_rate);
            self.roll += s.gyro_rate * dt;
            // the snow's tilt rate under the skis, high-passed
            let tilt_rate = s.gyro_rate - self.theta_rate;
            self.snow_tilt_lp += self.a_level * (tilt_rate - self.snow_tilt_lp);
            self.snow_tilt_rate_hp = tilt_rate - self.snow_tilt_lp;
            // over the alignment, the roll's fusion averages every reading so far (a gain of
            // 1 / n over n readings) and psi, low-passing the fused roll, follows it with the
            // same gain (so it weighs the first reading as the mean of 1 / k over the n ticks,
            // 9 % after 50: averaging the raw readings instead, noisier on bumps, did worse on
            // tuning seeds): a single first reading does not set either for its filter's whole
            // time constant
            let n = self.tick as f64 + 1.0;
            let avg = if n * dt <= p.alignment_s {
                1.0 / n
            } else {
                0.0
            };
            self.roll += self.a_tilt.max(avg) * (roll_ref - self.roll);
            self.psi += self.a_psi.max(avg) * ((self.roll - theta) - self.psi);
        } else {
            self.roll = roll_ref;
            self.psi = roll_ref - theta;
        }
        self.theta = theta;
        self.lc = lc;
        self.q3 = q3;
        // GPS speed comes in 0.25 s steps; a step in v^2/R would jump the model's ZMP, so the
        // controller follows it through a low-pass filter
        if s.gps_time >= 0.0 {
            if self.speed_seen {
                self.speed += self.a_speed * (s.gps_speed - self.speed);
            } else {
                self.speed = s.gps_speed;
                self.speed_seen = true;
            }
        }
        // the sensed forces (fig. 6): the ZMP the force sensors measure corrects the model's
        // prediction through a low-pass disturbance observer
        // force sensors: a median of three removes single-sample spikes, then a low-pass
        for i in 0..2 {
            let h = &mut self.force_hist[i];
            if self.started {
                h.rotate_left(1);
                h[2] = s.force[i];
            } else {
                *h = [s.force[i]; 3];
                self.force[i] = s.force[i];
            }
            let med = h[0].max(h[1]).min(h[0].min(h[1]).max(h[2]));
            self.force[i] += self.a_force * (med - self.force[i]);
        }
        let force = self.force;
        let b_meas = zmp::stable_region_half_width(legs.ski_distance, theta);
        let f_sum = force[0] + force[1];
        let weight = self.model.body.total_mass * p.gravity_mps2;
        // the ZMP the force sensors measure, over b_sr, while the skis carry most of the weight
        if f_sum > 0.3 * weight {
            let ratio = ((force[0] - force[1]) / f_sum).clamp(-1.0, 1.0);
            if !self.started {
                self.swing_lp = ratio;
            } else {
                if p.zmp_observer_hz > 0.0 {
                    let err = ratio * b_meas - self.last_model_dev;
                    self.zmp_bias += self.a_obs * (err - self.zmp_bias);
                }
                // its swing (the quick part), held as a decaying envelope: the margins can
                // leave room for it
                self.swing_lp += self.a_swing * (ratio - self.swing_lp);
                self.swing = (self.swing * self.swing_decay).max((ratio - self.swing_lp).abs());
            }
        }
        let swing = (self.swing - p.margin_swing_allowance).max(0.0);
        self.margin_limit = (p.margin_zmp_fraction - p.margin_swing_reserve * swing)
            .max(p.margin_min_fraction.min(p.margin_zmp_fraction));
        self.margin_bias += self.a_margin_bias * (self.zmp_bias - self.margin_bias);
        let mut flags = 0u8;
        // desired inclination from the desired radius
        let lc_des = cmd.stance_height;
        let reach = self.model.max_inclination(bound(
            lc_des,
            self.model.params.min_extension(),
            self.model.params.max_extension(),
        ));
        // eq. (1) inverted, once per new command
        if self.inverted.0 != cmd.curvature || self.inverted.1 != reach {
            let th = self.model.ski.edging_for_curvature(cmd.curvature, reach);
            self.inverted = (cmd.curvature, reach, th);
        }
        let theta_cmd = self.inverted.2;
        // 2. margins
        if p.stability && (self.tick.is_multiple_of(self.margin_every) || !self.started) {
            self.margin = self.inclination_margins(lc, theta_cmd);
        }
        self.started = true;
        self.tick += 1;
        let theta_lim = if p.stability {
            let t = bound(theta_cmd, self.margin[0], self.margin[1]);
            if t != theta_cmd {
                flags |= mode::MARGIN_LIMITED;
            }
            t
        } else {
            flags |= mode::STABILITY_OFF;
            theta_cmd
        };
        // the reference moves at most at the slew rate, so that edge changes are progressive
        let slew = p.inclination_slew_rate * dt;
        let theta_lim = if self.tick == 1 {
            theta_lim
        } else {
            bound(theta_lim, self.theta_ref - slew, self.theta_ref + slew)
        };
        self.theta_ref = theta_lim;
        // 3. decision control: the PD acceleration, saturated so that the dynamic ZMP (with the
        // torso not accelerating) stays within accel_zmp_fraction * b_sr
        let b_sr = zmp::stable_region_half_width(legs.ski_distance, theta);
        let sw = self.stance_wrench();
        let (dev0, _) = self.dynamic_zmp(&sw, 0.0, 0.0);
        let (dev1, _) = self.dynamic_zmp(&sw, 1.0, 0.0);
        let slope = dev1 - dev0;
        let mut bounds = [-p.max_inclination_accel, p.max_inclination_accel];
        // fig. 6: only when the robot is statically stable are the accelerations bounded to keep
        // the dynamic ZMP within accel_zmp_fraction * b_sr; otherwise the PD law is free to
        // bring the inclination back inside the margins
        // "static conditions": the current inclination with the torso where the margins assume it
        let static_phi = self.static_ratio(theta, lc).abs();
        let static_phi = 1.0 - static_phi * static_phi;
        if p.stability && static_phi >= p.stability_threshold && slope.abs() > 1e-12 {
            let lim = p.accel_zmp_fraction * b_sr;
            let a = (-lim - dev0) / slope;
            let b = (lim - dev0) / slope;
            // the bounds limit what the PD law asks; they never demand an acceleration by
            // themselves (zero is always allowed), which would feed a fall
            bounds = [
                a.min(b).min(0.0).max(-p.max_inclination_accel),
                a.max(b).max(0.0).min(p.max_inclination_accel),
            ];
        }
        // the PD law, with its rate shaped so that the motion can still be braked within the
        // saturation: near the target it is kp e - kd rate, far from it the approach rate is
        // capped at sqrt(2 a_brake |e|)
        let err = theta_lim - theta;
        let brake = if err > 0.0 { -bounds[0] } else { bounds[1] };
        let brake = bound(p.brake_fraction * brake, 0.5, p.max_inclination_accel);
        let rate_des = err.signum()
            * (p.kp_inclination / p.kd_inclination.max(1e-9) * err.abs())
                .min((2.0 * brake * err.abs()).sqrt());
        let pd = p.kd_inclination * (rate_des - self.theta_rate);
        // smooth (jerk-limited) first, then saturated: the ZMP bound always wins
        let dj = p.max_inclination_jerk * dt;
        let smooth = bound(pd, self.theta_accel - dj, self.theta_accel + dj);
        let thdd = bound(smooth, bounds[0], bounds[1]);
        if thdd != pd {
            flags |= mode::ACCEL_SATURATED;
        }
        self.theta_accel = thdd;
        // joint speed limit of the legs, as an inclination rate
        let motor = &self.model.motor;
        let knee_speed = 0.9 * motor.no_load_speed() / motor.gear_ratio;
        let e_rate_max = knee_speed
            * 2.0
            * legs.segment
            * (1.0 - (lc / (2.0 * legs.segment)).powi(2)).max(0.0).sqrt();
        let theta_rate_max = e_rate_max / (0.5 * legs.ski_distance);
        let band = p.rate_command_band;
        self.theta_rate_cmd = bound(
            bound(
                self.theta_rate_cmd + thdd * dt,
                self.theta_rate - band,
                self.theta_rate + band,
            ),
            -theta_rate_max,
            theta_rate_max,
        );
        // 4. torso: the stability index with the desired acceleration decides
        let field = self.field(theta);
        let reach = self.torso_reach();
        let mut torso_target = 0.0;
        if !p.torso_locked && p.stability {
            torso_target = self.torso_policy(theta, lc, field, self.torso_static_range());
        }
        let active = p.stability && !p.torso_locked;
        let statically_unstable = active && static_phi < p.stability_threshold;
        // how far beyond static stability the pose is, over the span the stabilisation grows in
        let beyond = if statically_unstable {
            self.stabilizing_share(static_phi)
        } else {
            0.0
        };
        if statically_unstable {
            // the pose itself is beyond the margins: the torso goes, with a higher gain, to the
            // angle that balances the robot statically over a wider range, up to its whole
            // reach, the further out the more
            let r0 = self.torso_static_range();
            torso_target = self.torso_policy(theta, lc, field, r0 + beyond * (reach - r0));
        }
        let gain = 1.0 + beyond * (p.stabilizing_gain - 1.0);
        let mut q3dd_pd = gain * (p.kp_torso * (torso_target - q3) - p.kd_torso * self.q3_rate);
        if active && !statically_unstable && q3dd_pd * self.q3_rate >= 0.0 {
            // moving to the static optimum is not urgent: while the torso speeds up (never
            // while it brakes, which would let it overrun) its own reaction keeps the dynamic
            // ZMP within torso_zmp_fraction * b_sr (or no further out than a still torso
            // leaves it)
            let (still, _) = self.dynamic_zmp(&sw, thdd, 0.0);
            let (unit, _) = self.dynamic_zmp(&sw, thdd, 1.0);
            let slope = unit - still;
            if slope.abs() > 1e-12 {
                let lim = (p.torso_zmp_fraction * b_sr).max(still.abs());
                let a = (-lim - still) / slope;
                let b = (lim - still) / slope;
                q3dd_pd = bound(q3dd_pd, a.min(b), a.max(b));
            }
        }
        let (dev_a, _) = self.dynamic_zmp(&sw, thdd, q3dd_pd);
        let (dev_b, _) = self.dynamic_zmp(&sw, thdd, q3dd_pd + 1.0);
        let s3 = dev_b - dev_a;
        let edge = p.margin_fraction() * b_sr;
        let back = p.torso_recover_fraction.min(p.margin_fraction()) * b_sr;
        let mut q3dd = q3dd_pd;
        if active && s3.abs() > 1e-12 && (statically_unstable || dev_a.abs() > edge) {
            // fig. 6: the stability index with the desired accelerations is below the threshold:
            // the torso's acceleration brings the ZMP back inside the region where Phi >= 0.75
            // (bounded, so the torso's reaction does not run away)
            flags |= mode::TORSO_STABILIZING;
            let fix = -(dev_a - bound(dev_a, -back, back)) / s3;
            q3dd += bound(fix, -p.torso_stabilizing_accel, p.torso_stabilizing_accel);
        }
        let q3dd = bound(q3dd, -p.torso_accel_limit, p.torso_accel_limit);
        self.q3_accel = q3dd;
        // the model ZMP of what is commanded (eqs. 14-15, without the observer's correction)
        let (dev_cmd, f_total) = self.dynamic_zmp(&sw, thdd, q3dd);
        let dev_model = dev_cmd - self.zmp_bias;
        self.last_model_dev = dev_model;
        // the paper's fig. 17 comparison: the same leg motion with the torso fixed upright
        let fixed = Stance {
            theta: [theta, self.theta_rate, thdd],
            lc: [lc, self.lc_rate, 0.0],
            q3: [0.0; 3],
        };
        let (dev_fixed, _) = zmp::stance_zmp(&self.model.body, &legs, &fixed, self.field(theta));
        let torso_rate_max = 0.9 * motor.no_load_speed() / motor.gear_ratio;
        self.q3_rate_cmd = bound(
            bound(
                self.q3_rate_cmd + q3dd * dt,
                self.q3_rate - band,
                self.q3_rate + band,
            ),
            -torso_rate_max,
            torso_rate_max,
        );
        // keep the torso inside its limits
        if (q3 >= reach && self.q3_rate_cmd > 0.0) || (q3 <= -reach && self.q3_rate_cmd < 0.0) {
            self.q3_rate_cmd = 0.0;
        }
        // stance height
        let da = p.stance_accel_limit * dt;
        let lc_rate = bound(
            p.kp_stance * (lc_des - lc),
            self.lc_rate_cmd - da,
            self.lc_rate_cmd + da,
        );
        self.lc_rate_cmd = lc_rate;
        // 5. compliance, eqs. (18)-(20)
        let est = zmp::estimated_ski_forces(f_total, dev_model, b_sr);
        let mut comp = [0.0; 2];
        if p.compliance && p.enabled {
            for i in 0..2 {
                let r = p.compliance_gain * dead_zone(est[i] - force[i], p.compliance_deadzone_n);
                comp[i] = bound(r, -p.compliance_rate_limit, p.compliance_rate_limit);
            }
            // the common part (both legs yielding together to a shock) in full, the
            // differential part (which moves the inclination and the centre of pressure) weighted
            let (c, d) = (0.5 * (comp[0] + comp[1]), 0.5 * (comp[0] - comp[1]));
            let d = p.compliance_differential * d;
            comp = [c + d, c - d];
            if comp != [0.0, 0.0] {
                flags |= mode::COMPLIANT;
            }
        }
        // 6. leg rates (eqs. 7-8) -> knee rates -> motor speeds
        // the motion controllers follow a velocity with a small lag: lead the planned rate by
        // the planned acceleration times that lag, so the robot makes the planned acceleration
        // leveling: the legs take up the snow's quick tilts under the skis (the gyro's roll rate
        // less the legs' own inclination rate, high-passed), so that the robot does not roll
        // with every bump
        // (only while both skis carry load: on one ski the encoders' inclination is not the
        // pelvis's against the snow, and the difference is the robot tipping, not the snow)
        let both_loaded = force[0].min(force[1]) > p.level_min_load * weight;
        let level = if both_loaded {
            bound(
                p.level_gain * self.snow_tilt_rate_hp,
                -p.level_rate_limit,
                p.level_rate_limit,
            )
        } else {
            0.0
        };
        let theta_rate_out = self.theta_rate_cmd + p.servo_lead_s * thdd - level;
        let mut e_rates = legs.extension_rates(e_l, e_r, theta_rate_out, lc_rate);
        // stay off the legs' end stops
        let (e_lo, e_hi) = (
            self.model.params.min_extension(),
            self.model.params.max_extension(),
        );
        for (i, e) in [e_l, e_r].into_iter().enumerate() {
            let r = e_rates[i] + comp[i];
            if (e >= e_hi - 0.002 && r > 0.0) || (e <= e_lo + 0.002 && r < 0.0) {
                e_rates[i] = -comp[i];
            }
        }
        let n = motor.gear_ratio;
        let w_max = 0.95 * motor.no_load_speed();
        let knee = |q: f64, ed: f64| ed / legs.extension_rate(q).min(-1e-6);
        let mut velocity = [
            n * knee(s.encoders[0], e_rates[0] + comp[0]),
            n * knee(s.encoders[1], e_rates[1] + comp[1]),
            n * (self.q3_rate_cmd + p.servo_lead_s * q3dd),
        ];
        for w in &mut velocity {
            *w = bound(*w, -w_max, w_max);
        }
        let out = MotorCommand {
            velocity,
            enable: p.enabled,
        };
        let state = LowerState {
            t: s.t,
            seq: cmd.seq,
            theta,
            theta_limited: theta_lim,
            theta_commanded: theta_cmd,
            psi: self.psi,
            speed: self.speed,
            curvature: self.model.ski.curvature(theta),
            margin: self.margin,
            zmp_deviation: dev_model,
            b_sr,
            stability_index: zmp::stability_index(dev_model, b_sr),
            torso: q3,
            stance_height: lc,
            mode: flags,
        };
        let detail = ControlDetail {
            theta_accel: thdd,
            accel_bounds: bounds,
            torso_target,
            estimated_force: est,
            compliance_rate: comp,
            zmp_bias: self.zmp_bias,
            zmp_fixed_torso: dev_fixed,
        };
        (out, state, detail)
    }
}

/// The lower level as a block: the sensor frame and the command in force, to the motor
/// command, the report up and the controller's internals.
impl skibot_msgs::Block for LowLevelController {
    type Input<'a> = (&'a SensorFrame, &'a LowerCommand);
    type Output = (MotorCommand, LowerState, ControlDetail);

    fn step(&mut self, (sensor, command): Self::Input<'_>) -> Self::Output {
        LowLevelController::step(self, sensor, command)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use skibot_model::{MotorParams, RobotParams, SkiParams};

    /// A controller with the torso locked and margins of 0.35 b_sr (a free torso, or the
    /// paper's 0.5, makes the legs' whole reach feasible at these speeds).
    fn locked_torso_controller() -> LowLevelController {
        controller(ControlParams {
            torso_locked: true,
            margins_count_on_torso: false,
            margin_zmp_fraction: 0.35,
            ..Default::default()
        })
    }

    fn controller(p: ControlParams) -> LowLevelController {
        let m = RobotModel::new(
            &RobotParams::default(),
            &SkiParams::default(),
            &MotorParams::default(),
        );
        LowLevelController::new(&m, &p, 1e-3)
    }

    /// A sensor frame of the robot standing with both knees at `q`: ski forces `force`, a
    /// fresh GPS speed `v`, the rest at rest.
    fn standing(t: f64, q: f64, force: [f64; 2], v: f64) -> SensorFrame {
        SensorFrame {
            t,
            encoders: [q, q, 0.0],
            force,
            gps_speed: v,
            gps_time: 0.0,
            gps_fresh: true,
            ..Default::default()
        }
    }

    #[test]
    fn an_edge_change_takes_the_slew_rates_time_and_the_pd_laws_lag() {
        let p = ControlParams::default();
        let slew = p.inclination_slew_rate;
        let same = |x: f64| x;
        // a stiff law follows the reference: the slew rate's time
        let stiff = controller(ControlParams {
            kp_inclination: 4e4,
            kd_inclination: 400.0,
            max_inclination_jerk: 1e7,
            max_inclination_accel: 1e4,
            ..p.clone()
        });
        for change in [0.05, 0.15, 0.35] {
            let t = stiff.edge_change_s(-0.5 * change, 0.5 * change, same);
            assert!(
                (t - change / slew).abs() < 0.05 * change / slew,
                "{change}: {t}"
            );
        }
        // the default law lags: a small change (at speed, the margins narrow) takes much longer
        // than the slew rate's time, a large one relatively less
        let c = controller(p.clone());
        let small = c.edge_change_s(-0.06, 0.06, same);
        let large = c.edge_change_s(-0.175, 0.175, same);
        let lag = p.kd_inclination / p.kp_inclination;
        assert!(small > 0.12 / slew + 0.5 * lag, "{small}");
        assert!(
            large > 0.35 / slew && large < 0.35 / slew + 2.0 * lag,
            "{large}"
        );
        assert!(small / (0.12 / slew) > large / (0.35 / slew));
        assert_eq!(c.edge_change_s(0.1, 0.1, same), 0.0);
        assert_eq!(c.edge_change_s(0.06, -0.06, same), small);
        // a measure that saturates within the change (the ski's curvature, eq. 1) changes over
        // the middle of it, faster than the inclination
        let ski = &c.model.ski;
        let kappa = |th: f64| ski.curvature(th);
        assert!(c.edge_change_s(-0.175, 0.175, kappa) < 0.8 * large);
    }

    #[test]
    fn dead_zone_of_eq19() {
        assert_eq!(dead_zone(10.0, 15.0), 0.0);
        assert_eq!(dead_zone(-15.0, 15.0), 0.0);
        assert_eq!(dead_zone(20.0, 15.0), 5.0);
        assert_eq!(dead_zone(-20.0, 15.0), -5.0);
    }

    #[test]
    fn margins_hold_the_static_zmp_at_the_margin_fraction() {
        let mut c = controller(ControlParams::default());
        c.speed = 3.0;
        c.psi = 0.05;
        let lc = 0.3;
        let m = c.inclination_margins(lc, 0.0);
        assert!(m[0] < m[1]);
        let reach = c.model.max_inclination(lc);
        for th in m {
            if th.abs() < reach - 1e-9 {
                let r = c.static_ratio(th, lc).abs();
                assert!(
                    (r - c.p.margin_zmp_fraction).abs() < 0.01,
                    "boundary {th}: ratio {r}"
                );
            }
        }
        // inside the margins the static ZMP is within the fraction of b_sr
        for k in 0..=20 {
            let th = m[0] + (m[1] - m[0]) * k as f64 / 20.0;
            assert!(c.static_ratio(th, lc).abs() <= c.p.margin_zmp_fraction + 1e-9);
        }
    }

    #[test]
    fn the_torso_stabilisation_grows_with_the_static_zmp_beyond_the_margins() {
        let c = controller(ControlParams::default());
        let phi = |ratio: f64| 1.0 - ratio * ratio;
        // within the margins (0.5 b_sr): none; just beyond them: hardly any, not all of it
        assert_eq!(c.stabilizing_share(phi(0.3)), 0.0);
        assert_eq!(c.stabilizing_share(phi(0.5)), 0.0);
        let hair = c.stabilizing_share(phi(0.501));
        assert!(hair > 0.0 && hair < 0.01, "{hair}");
        // linear over the span (0.3 b_sr), then all of it
        assert!((c.stabilizing_share(phi(0.65)) - 0.5).abs() < 1e-9);
        assert_eq!(c.stabilizing_share(phi(0.8)), 1.0);
        assert_eq!(c.stabilizing_share(phi(1.7)), 1.0);
        // a span of 0: all at once at the edge, as before the span was there
        let at_once = controller(ControlParams {
            stabilizing_blend: 0.0,
            ..Default::default()
        });
        assert_eq!(at_once.stabilizing_share(phi(0.501)), 1.0);
        assert_eq!(at_once.stabilizing_share(phi(0.5)), 0.0);
    }

    #[test]
    fn margins_are_wider_with_a_free_torso_than_with_a_locked_one() {
        let mut free = controller(ControlParams::default());
        let mut locked = controller(ControlParams {
            torso_locked: true,
            margins_count_on_torso: false,
            ..Default::default()
        });
        for c in [&mut free, &mut locked] {
            c.speed = 2.0;
        }
        let a = free.inclination_margins(0.3, 0.0);
        let b = locked.inclination_margins(0.3, 0.0);
        assert!(a[1] - a[0] > b[1] - b[0], "free {a:?} locked {b:?}");
    }

    #[test]
    fn faster_skiing_allows_deeper_edging() {
        let mut c = locked_torso_controller();
        let reach = c.model.max_inclination(0.3);
        c.speed = 1.0;
        let slow = [
            c.inclination_margins(0.3, -reach),
            c.inclination_margins(0.3, reach),
        ];
        c.speed = 5.0;
        let fast = [
            c.inclination_margins(0.3, -reach),
            c.inclination_margins(0.3, reach),
        ];
        assert!(
            fast[1][1] > slow[1][1] && fast[0][0] < slow[0][0],
            "slow {slow:?} fast {fast:?}"
        );
        // at speed the carving band does not reach upright: the turn must be entered
        assert!(fast[1][0] > 0.05, "{fast:?}");
    }

    #[test]
    fn the_margins_are_the_band_whose_edge_is_nearest_to_the_target() {
        // at speed the feasible inclinations split into a band around upright and a carving
        // band; for every target in the gap between them the margins are the band whose edge
        // is nearer, whatever grid point the target falls beside (the grid's spacing, about
        // 0.05 rad, is wider than much of such a gap)
        let mut c = locked_torso_controller();
        let reach = c.model.max_inclination(0.3);
        c.speed = 5.0;
        let upright = c.inclination_margins(0.3, 0.0);
        let carving = c.inclination_margins(0.3, reach);
        let gap = carving[0] - upright[1];
        assert!(gap > 0.01, "{upright:?} {carving:?}");
        for i in 1..50 {
            let target = upright[1] + gap * i as f64 / 50.0;
            let m = c.inclination_margins(0.3, target);
            let nearer = if target - upright[1] < carving[0] - target {
                upright
            } else {
                carving
            };
            assert_eq!(
                m, nearer,
                "target {target}: {m:?}, bands {upright:?} {carving:?}"
            );
        }
    }

    #[test]
    fn a_first_reading_off_the_truth_does_not_set_the_ground_inclination() {
        // standing upright on level snow at 2 m/s: the inclination unit's first reading is
        // 0.1 rad off (the robot settling onto the snow), the rest read the level snow. With
        // the alignment the estimate of psi averages it away within the alignment; with none,
        // the first reading sets psi, and its filter carries it for its time constant
        let run = |alignment_s: f64| {
            let mut c = controller(ControlParams {
                alignment_s,
                ..Default::default()
            });
            let q = c.model.legs.knee_angle(0.3);
            let w = c.model.body.total_mass * 9.81;
            let mut psi = 0.0;
            for k in 0..60 {
                let s = SensorFrame {
                    inclination: if k == 0 { 0.1 } else { 0.0 },
                    ..standing(k as f64 * 1e-3, q, [0.5 * w, 0.5 * w], 2.0)
                };
                let cmd = LowerCommand {
                    stance_height: 0.3,
                    ..Default::default()
                };
                psi = c.step(&s, &cmd).1.psi;
            }
            psi
        };
        let (aligned, first) = (run(ControlParams::default().alignment_s), run(0.0));
        assert!(aligned.abs() < 0.01, "aligned: psi {aligned} after 60 ms");
        assert!(first > 10.0 * aligned.abs(), "{first} against {aligned}");
        assert!(first > 0.03, "the first reading sets psi without: {first}");
        println!("psi after 60 ms: {aligned} aligned, {first} without");
    }

    #[test]
    fn margins_leave_room_for_the_measured_zmps_swing() {
        // standing upright at 4 m/s with the knees at the nominal stance: once with steady ski
        // forces, once with forces that swing 30 % against each other at 20 Hz (bumps felt at
        // speed): the swing narrows the margins, against steady forces and against the same
        // swing without the reserve
        let run = |swing: f64, reserve: f64| {
            let mut c = controller(ControlParams {
                margin_swing_reserve: reserve,
                ..Default::default()
            });
            let q = c.model.legs.knee_angle(0.3);
            let w = c.model.body.total_mass * 9.81;
            let mut m = [0.0; 2];
            for k in 0..2000 {
                let t = k as f64 * 1e-3;
                let d = swing * (std::f64::consts::TAU * 20.0 * t).sin();
                let s = standing(t, q, [0.5 * w * (1.0 + d), 0.5 * w * (1.0 - d)], 4.0);
                let cmd = LowerCommand {
                    curvature: 0.1,
                    stance_height: 0.3,
                    ..Default::default()
                };
                m = c.step(&s, &cmd).1.margin;
            }
            m[1] - m[0]
        };
        let (steady, swinging, paper) = (run(0.0, 2.0), run(0.3, 2.0), run(0.3, 0.0));
        assert!(
            swinging < 0.9 * steady && swinging < 0.9 * paper,
            "{swinging} vs {steady} steady and {paper} without the reserve"
        );
    }
}
