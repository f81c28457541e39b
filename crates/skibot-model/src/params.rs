//! Parameters of the robot, its skis and its motors, with the paper's values as defaults,
//! and the field-naming validation every scenario section uses.

use serde::{Deserialize, Serialize};
pub use skibot_check::{bound, Checker, FieldError, SMALLEST};

/// The stance height `l_c` the robot skis at unless told otherwise, m (0.20): the default of the
/// starting pose, the radius programme, navigation and the lower level's fallback.
///
/// The paper keeps `l_c` constant and lowers or raises the pose as the situation asks (section
/// 2). The knee limits (10 and 75 degrees) put the middle of the legs' extension range at
/// 0.249 m; 0.20 m reaches the same inclination on the legs as 0.30 m (32.8 against 32.1
/// degrees) with the centre of mass 0.10 m lower, which scales down the ZMP's excursion for
/// a given lateral acceleration and the roll a tilt of the snow gives the robot
/// (docs/robustness.md).
pub const DEFAULT_STANCE_M: f64 = 0.20;

/// The robot's mechanical parameters (paper section 2; docs/model.md, The robot).
///
/// Body layout in the lateral plane: a pelvis bar carrying the torso joint at its centre and the
/// two legs at `+-d/2`; each leg is two parallelograms of segment length `l`, so the foot sits at
/// extension `e = 2 l cos q` below the pelvis bar; the torso turns about the pelvis centre.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RobotParams {
    /// Distance between the skis `d`, along the pelvis bar, m (paper: 0.30).
    pub ski_distance_m: f64,
    /// Length of one parallelogram segment `l`, m (0.20: the fully extended robot is 0.95 m tall).
    pub leg_segment_m: f64,
    /// Pelvis mass (motors, gears), kg (5.0).
    pub pelvis_mass_kg: f64,
    /// Pelvis roll inertia about its centre of mass, kg m^2 (0.04: a 0.3 m bar of 5 kg).
    pub pelvis_inertia_kgm2: f64,
    /// Mass of one leg (both parallelograms), kg (1.5).
    pub leg_mass_kg: f64,
    /// Mass of one ski with its foot plate and force sensor, kg (1.5).
    pub ski_mass_kg: f64,
    /// Roll inertia of one ski with foot, about its centre of mass, kg m^2 (0.003).
    pub ski_inertia_kgm2: f64,
    /// Height of the ski-and-foot centre of mass above the snow contact, m (0.03).
    pub ski_com_height_m: f64,
    /// Torso mass (batteries, computers, camera), kg (8.0).
    pub torso_mass_kg: f64,
    /// Torso centre of mass above the torso joint, m (0.25).
    pub torso_com_m: f64,
    /// Torso length from its joint to the camera at its top, m (0.55).
    pub torso_length_m: f64,
    /// Torso roll inertia about its centre of mass, kg m^2 (0.23: 0.55 m x 0.2 m box of 8 kg).
    pub torso_inertia_kgm2: f64,
    /// Leg extension at which the leg links' masses are split between pelvis and ski, m
    /// ([`DEFAULT_STANCE_M`], 0.20).
    /// The upper (thigh) half rides with the pelvis at a quarter of it, the lower (shank) half with
    /// the ski a quarter above the foot: the exact centre of mass of a parallelogram leg at this
    /// extension.
    pub leg_nominal_extension_m: f64,
    /// Smallest knee angle (most extended leg), deg (10: keeps the knee transmission away from its
    /// singularity at a straight knee).
    pub knee_min_deg: f64,
    /// Largest knee angle (most flexed leg), deg (75).
    pub knee_max_deg: f64,
    /// Torso joint limit, +- deg (60).
    pub torso_limit_deg: f64,
    /// Stiffness of the joint end stops, N/m for the legs and N m/rad for the torso (1e6, 2e4).
    pub limit_stiffness: [f64; 2],
    /// Damping of the joint end stops, N s/m and N m s/rad (4e3, 2e2).
    pub limit_damping: [f64; 2],
    /// Viscous friction of the leg and torso joints at the joint, N s/m and N m s/rad (5, 0.5).
    pub joint_damping: [f64; 2],
}

impl Default for RobotParams {
    fn default() -> Self {
        Self {
            ski_distance_m: 0.30,
            leg_segment_m: 0.20,
            pelvis_mass_kg: 5.0,
            pelvis_inertia_kgm2: 0.04,
            leg_mass_kg: 1.5,
            ski_mass_kg: 1.5,
            ski_inertia_kgm2: 0.003,
            ski_com_height_m: 0.03,
            torso_mass_kg: 8.0,
            torso_com_m: 0.25,
            torso_length_m: 0.55,
            torso_inertia_kgm2: 0.23,
            leg_nominal_extension_m: DEFAULT_STANCE_M,
            knee_min_deg: 10.0,
            knee_max_deg: 75.0,
            torso_limit_deg: 60.0,
            limit_stiffness: [1e6, 2e4],
            limit_damping: [4e3, 2e2],
            joint_damping: [5.0, 0.5],
        }
    }
}

impl RobotParams {
    /// Total mass, kg.
    pub fn total_mass(&self) -> f64 {
        self.pelvis_mass_kg + 2.0 * (self.leg_mass_kg + self.ski_mass_kg) + self.torso_mass_kg
    }
    /// Longest leg extension allowed by the knee limit, m.
    pub fn max_extension(&self) -> f64 {
        2.0 * self.leg_segment_m * self.knee_min_deg.to_radians().cos()
    }
    /// Shortest leg extension allowed by the knee limit, m.
    pub fn min_extension(&self) -> f64 {
        2.0 * self.leg_segment_m * self.knee_max_deg.to_radians().cos()
    }
    /// Validates every field, naming it under `prefix`.
    pub fn check(&self, prefix: &str, c: &mut Checker) {
        let f = |n: &str| format!("{prefix}.{n}");
        c.positive(&f("ski_distance_m"), self.ski_distance_m, 3.0);
        c.positive(&f("leg_segment_m"), self.leg_segment_m, 2.0);
        c.positive(&f("pelvis_mass_kg"), self.pelvis_mass_kg, 500.0);
        c.positive(&f("pelvis_inertia_kgm2"), self.pelvis_inertia_kgm2, 100.0);
        c.non_negative(&f("leg_mass_kg"), self.leg_mass_kg, 200.0);
        c.positive(&f("ski_mass_kg"), self.ski_mass_kg, 200.0);
        c.positive(&f("ski_inertia_kgm2"), self.ski_inertia_kgm2, 10.0);
        c.non_negative(&f("ski_com_height_m"), self.ski_com_height_m, 1.0);
        c.positive(&f("torso_mass_kg"), self.torso_mass_kg, 1000.0);
        c.positive(&f("torso_com_m"), self.torso_com_m, 3.0);
        c.positive(&f("torso_length_m"), self.torso_length_m, 5.0);
        c.positive(&f("torso_inertia_kgm2"), self.torso_inertia_kgm2, 500.0);
        c.within(&f("knee_min_deg"), self.knee_min_deg, 1.0, 89.0);
        c.within(&f("knee_max_deg"), self.knee_max_deg, 1.0, 89.0);
        if self.knee_min_deg.is_finite()
            && self.knee_max_deg.is_finite()
            && self.knee_min_deg >= self.knee_max_deg
        {
            c.fail(
                &f("knee_max_deg"),
                self.knee_max_deg,
                "must be greater than robot.knee_min_deg",
            );
        }
        c.within(&f("torso_limit_deg"), self.torso_limit_deg, 1.0, 90.0);
        let (lo, hi) = (self.min_extension(), self.max_extension());
        if c.finite(&f("leg_nominal_extension_m"), self.leg_nominal_extension_m)
            && !(lo..=hi).contains(&self.leg_nominal_extension_m)
            && lo.is_finite()
        {
            c.fail(
                &f("leg_nominal_extension_m"),
                self.leg_nominal_extension_m,
                &format!("must lie within the knee limits' extension range [{lo:.3}, {hi:.3}] m"),
            );
        }
        if self.torso_com_m.is_finite() && self.torso_com_m > self.torso_length_m {
            c.fail(
                &f("torso_com_m"),
                self.torso_com_m,
                "must not exceed robot.torso_length_m",
            );
        }
        for (i, v) in self.limit_stiffness.iter().enumerate() {
            c.positive(&format!("{prefix}.limit_stiffness[{i}]"), *v, 1e7);
        }
        for (i, v) in self.limit_damping.iter().enumerate() {
            c.non_negative(&format!("{prefix}.limit_damping[{i}]"), *v, 1e7);
        }
        for (i, v) in self.joint_damping.iter().enumerate() {
            c.non_negative(&format!("{prefix}.joint_damping[{i}]"), *v, 1e4);
        }
    }
}

/// The carving ski (paper eq. 1 and section 4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SkiParams {
    /// Ski length `L` (chord of the sidecut), m (1.0).
    pub length_m: f64,
    /// Sidecut radius of the unbent ski `r(0)`, m (paper: 9). The sidecut depth `h` follows.
    pub sidecut_radius_m: f64,
    /// Edging angle below which the turn is pure skidding `r = 1/theta`, deg (3).
    /// The paper switches at 5 deg; we blend curvature smoothly between this and `blend_end_deg`.
    pub blend_start_deg: f64,
    /// Edging angle above which the turn is pure carving (eq. 1), deg (6). It must stay below the
    /// angle where the skidding and carving curvatures cross (about 6.4 deg for the default ski),
    /// so that the blended curvature rises monotonically with the edging angle.
    pub blend_end_deg: f64,
}

impl Default for SkiParams {
    fn default() -> Self {
        Self {
            length_m: 1.0,
            sidecut_radius_m: 9.0,
            blend_start_deg: 3.0,
            blend_end_deg: 6.0,
        }
    }
}

impl SkiParams {
    /// Validates every field, naming it under `prefix`.
    pub fn check(&self, prefix: &str, c: &mut Checker) {
        c.positive(&format!("{prefix}.length_m"), self.length_m, 5.0);
        c.positive(
            &format!("{prefix}.sidecut_radius_m"),
            self.sidecut_radius_m,
            1000.0,
        );
        if self.length_m.is_finite()
            && self.sidecut_radius_m.is_finite()
            && self.sidecut_radius_m < self.length_m / 2.0
        {
            c.fail(
                &format!("{prefix}.sidecut_radius_m"),
                self.sidecut_radius_m,
                "must be at least half the ski length (the sidecut depth has no solution)",
            );
        }
        c.within(
            &format!("{prefix}.blend_start_deg"),
            self.blend_start_deg,
            0.0,
            30.0,
        );
        c.within(
            &format!("{prefix}.blend_end_deg"),
            self.blend_end_deg,
            0.0,
            30.0,
        );
        if self.blend_start_deg >= self.blend_end_deg {
            c.fail(
                &format!("{prefix}.blend_end_deg"),
                self.blend_end_deg,
                "must be greater than ski.blend_start_deg",
            );
        } else if c.errors().is_empty() {
            let ski = crate::ski::SkiModel::new(self);
            let end = self.blend_end_deg.to_radians();
            if 1.0 / ski.carving_radius(end) < end {
                c.fail(
                    &format!("{prefix}.blend_end_deg"),
                    self.blend_end_deg,
                    &format!(
                        "must be below {:.2} deg, where the skidding law 1/r = theta overtakes eq. (1); \
                         beyond it the blended turn model would not be monotone",
                        ski.crossing_angle().to_degrees()
                    ),
                );
            }
        }
    }
}

/// The DC motors with their gearheads (paper section 2: 0.6 N m, ratio 157).
///
/// Speed, stall torque and rotor inertia default to a maxon RE 40 (150 W) class motor, rounded
/// from its catalogue page; the 0.6 N m is the driver's current limit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MotorParams {
    /// Largest torque the driver lets the motor make (current limit), N m (paper: 0.6).
    pub max_torque_nm: f64,
    /// Gear ratio `N` (paper: 157).
    pub gear_ratio: f64,
    /// No-load speed at the supply voltage, rpm (7580).
    pub no_load_speed_rpm: f64,
    /// Stall torque at the supply voltage, N m (2.5); with the no-load speed it sets the
    /// torque-speed line.
    pub stall_torque_nm: f64,
    /// Rotor inertia, g cm^2 (142); reflected to the joint as `J N^2`.
    pub rotor_inertia_gcm2: f64,
    /// Gearhead efficiency, 0-1 (0.7, a three-stage planetary gearhead).
    pub gear_efficiency: f64,
    /// Proportional gain of the motion controller's velocity loop, N m per rad/s at the motor (0.02).
    pub servo_kp: f64,
    /// Integral gain of the motion controller's velocity loop, N m per rad at the motor (0.5).
    pub servo_ki: f64,
}

impl Default for MotorParams {
    fn default() -> Self {
        Self {
            max_torque_nm: 0.6,
            gear_ratio: 157.0,
            no_load_speed_rpm: 7580.0,
            stall_torque_nm: 2.5,
            rotor_inertia_gcm2: 142.0,
            gear_efficiency: 0.7,
            servo_kp: 0.02,
            servo_ki: 0.5,
        }
    }
}

impl MotorParams {
    /// Rotor inertia, kg m^2.
    pub fn rotor_inertia(&self) -> f64 {
        self.rotor_inertia_gcm2 * 1e-7
    }
    /// Rotor inertia reflected through the gear to the joint, `J N^2`, kg m^2.
    pub fn reflected_inertia(&self) -> f64 {
        self.rotor_inertia() * self.gear_ratio * self.gear_ratio
    }
    /// No-load speed, rad/s at the motor.
    pub fn no_load_speed(&self) -> f64 {
        self.no_load_speed_rpm * std::f64::consts::TAU / 60.0
    }
    /// Validates every field, naming it under `prefix`.
    pub fn check(&self, prefix: &str, c: &mut Checker) {
        c.positive(
            &format!("{prefix}.max_torque_nm"),
            self.max_torque_nm,
            100.0,
        );
        c.positive(&format!("{prefix}.gear_ratio"), self.gear_ratio, 1e4);
        c.positive(
            &format!("{prefix}.no_load_speed_rpm"),
            self.no_load_speed_rpm,
            1e5,
        );
        c.positive(
            &format!("{prefix}.stall_torque_nm"),
            self.stall_torque_nm,
            100.0,
        );
        c.non_negative(
            &format!("{prefix}.rotor_inertia_gcm2"),
            self.rotor_inertia_gcm2,
            1e5,
        );
        c.within(
            &format!("{prefix}.gear_efficiency"),
            self.gear_efficiency,
            0.01,
            1.0,
        );
        c.non_negative(&format!("{prefix}.servo_kp"), self.servo_kp, 100.0);
        c.non_negative(&format!("{prefix}.servo_ki"), self.servo_ki, 1e4);
    }
}

/// How the real robot differs from the model its controllers and estimators use (scenario
/// section `[mismatch]`). The `[robot]`, `[ski]` and `[motor]` sections describe the robot as
/// designed: that is the robot's own model. The plant simulates the robot as built, which is the
/// design with these errors, so that what the controllers estimate is honestly wrong.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Mismatch {
    /// Every body's mass and inertia as built over the design's (1.03: cables, fasteners and the
    /// snow on the skis that no drawing has).
    pub mass_scale: f64,
    /// The torso's centre of mass as built above the design's, m (0.01).
    pub torso_com_offset_m: f64,
    /// The ski's turn radius as built over eq. (1)'s for the design's sidecut (1.05: a real ski
    /// in real snow carves a slightly wider arc than its sidecut says; Howe's penetration depth).
    pub sidecut_radius_scale: f64,
    /// The motors' rotor inertia as built over the datasheet's (1.1: gearhead and coupling).
    pub rotor_inertia_scale: f64,
}

impl Default for Mismatch {
    fn default() -> Self {
        Self {
            mass_scale: 1.03,
            torso_com_offset_m: 0.01,
            sidecut_radius_scale: 1.05,
            rotor_inertia_scale: 1.1,
        }
    }
}

impl Mismatch {
    /// No mismatch: the plant is the model.
    pub fn none() -> Self {
        Self {
            mass_scale: 1.0,
            torso_com_offset_m: 0.0,
            sidecut_radius_scale: 1.0,
            rotor_inertia_scale: 1.0,
        }
    }

    /// Validates every field, naming it under `prefix`.
    pub fn check(&self, prefix: &str, c: &mut Checker) {
        c.within(&format!("{prefix}.mass_scale"), self.mass_scale, 0.5, 2.0);
        c.within(
            &format!("{prefix}.torso_com_offset_m"),
            self.torso_com_offset_m,
            -0.2,
            0.2,
        );
        c.within(
            &format!("{prefix}.sidecut_radius_scale"),
            self.sidecut_radius_scale,
            0.5,
            2.0,
        );
        c.within(
            &format!("{prefix}.rotor_inertia_scale"),
            self.rotor_inertia_scale,
            0.1,
            10.0,
        );
    }

    /// The robot as built from the robot as designed.
    pub fn as_built(
        &self,
        robot: &RobotParams,
        ski: &SkiParams,
        motor: &MotorParams,
    ) -> (RobotParams, SkiParams, MotorParams) {
        let k = self.mass_scale;
        let mut r = robot.clone();
        r.pelvis_mass_kg *= k;
        r.pelvis_inertia_kgm2 *= k;
        r.leg_mass_kg *= k;
        r.ski_mass_kg *= k;
        r.ski_inertia_kgm2 *= k;
        r.torso_mass_kg *= k;
        r.torso_inertia_kgm2 *= k;
        r.torso_com_m += self.torso_com_offset_m;
        let mut s = ski.clone();
        s.sidecut_radius_m *= self.sidecut_radius_scale;
        let mut m = motor.clone();
        m.rotor_inertia_gcm2 *= self.rotor_inertia_scale;
        (r, s, m)
    }
}
