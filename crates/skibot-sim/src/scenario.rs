//! The scenario file (TOML): every parameter of the model with the paper's value as default, and
//! its validation before anything runs.

use std::path::Path;

use serde::{Deserialize, Serialize};
use skibot_control::ControlParams;
use skibot_model::{
    Checker, FieldError, Mismatch, MotorParams, RobotModel, RobotParams, SkiParams,
};
use skibot_plant::{ContactParams, InitialPose, Integrator, SensorParams, SnowParams};
use skibot_world::{CourseParams, Terrain, TerrainParams};

use crate::programme::Programme;
use skibot_nav::NavParams;
use skibot_plant::perception::PerceptionParams;

/// What drives the lower level.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Upper {
    /// The radius programme of `[programme]`.
    Programme,
    /// Navigation through the gates (`[navigation]`, `[perception]`).
    Navigation,
}

/// Rates of the static schedule (scenario section `[rates]`, docs/model.md, Schedule and rates).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Rates {
    /// Low-level control and sensor rate, Hz (paper: 1000). The plant runs `sim.substeps` times
    /// faster.
    pub control_hz: f64,
    /// Upper level (navigation, or the radius programme) rate, Hz (paper: 30).
    pub navigation_hz: f64,
}

impl Default for Rates {
    fn default() -> Self {
        Self {
            control_hz: 1000.0,
            navigation_hz: 30.0,
        }
    }
}

/// Simulation settings (scenario section `[sim]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimParams {
    /// Longest run, s (40); a run still going then ends as `timeout`.
    pub duration_s: f64,
    /// Plant sub-steps per control tick (2: the physics runs at 2 kHz).
    pub substeps: usize,
    /// Integration method (`semi_implicit_euler` or `rk4`).
    pub integrator: Integrator,
    /// Log every n-th control tick (10: 100 Hz at the default rate; 1 logs every tick).
    pub log_every: usize,
}

impl Default for SimParams {
    fn default() -> Self {
        Self {
            duration_s: 40.0,
            substeps: 2,
            integrator: Integrator::SemiImplicitEuler,
            log_every: 10,
        }
    }
}

/// A complete scenario. Every section has defaults, so an empty file is the default scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Scenario {
    /// A name for the run.
    pub name: String,
    /// Seed of every random stream: terrain, sensors.
    pub seed: u64,
    /// The robot's mechanics.
    pub robot: RobotParams,
    /// The skis.
    pub ski: SkiParams,
    /// The motors.
    pub motor: MotorParams,
    /// How the robot as built (the plant) differs from the design above (the robot's own model,
    /// which its controllers and estimators use).
    pub mismatch: Mismatch,
    /// Snow and air.
    pub snow: SnowParams,
    /// Ski contacts.
    pub contact: ContactParams,
    /// The slope.
    pub terrain: TerrainParams,
    /// Start, finish and gates.
    pub course: CourseParams,
    /// Sensor noise.
    pub sensors: SensorParams,
    /// The low-level controller.
    pub control: ControlParams,
    /// What drives the lower level: `programme` or `navigation`.
    pub upper: Upper,
    /// The upper level's stand-in: a programme of desired radii.
    pub programme: Programme,
    /// Navigation through the gates.
    pub navigation: NavParams,
    /// Perception: the geometric model, or vision.
    pub perception: PerceptionParams,
    /// The robot's camera.
    pub camera: skibot_vision::CameraParams,
    /// Light and image conditions of the rendered view.
    pub light: skibot_vision::Light,
    /// The gate detector.
    pub detector: skibot_vision::DetectorParams,
    /// The vision's size filter and lost-gate output.
    pub tracker: skibot_vision::TrackerParams,
    /// What the renderer draws, and the frames a run keeps.
    pub render: skibot_vision::RenderParams,
    /// The robot's pose at the start.
    pub initial: InitialPose,
    /// Rates of the schedule.
    pub rates: Rates,
    /// Simulation settings.
    pub sim: SimParams,
    /// The link from the upper level to the lower level (fault injection; a perfect link by
    /// default).
    pub link: crate::faults::LinkParams,
    /// Windows of failure (none by default).
    pub faults: crate::faults::FaultParams,
    /// The lower level's fallbacks: watchdog and sensor ranges.
    pub lower: skibot_control::LowerParams,
    /// The time-optimal yardstick.
    pub optimal: crate::optimal::OptimalParams,
    /// The course feasibility test's allowances.
    pub feasibility: crate::feasibility::FeasibilityParams,
}

/// The built-in scenarios (`preset = "..."` in a scenario file, `--preset` on the command line).
pub const PRESETS: &[&str] = &["paper", "carving", "challenge2018"];

impl Default for Scenario {
    /// The paper's experiment: 7 degree slope, 2 m/s start, four alternating gates, navigation.
    fn default() -> Self {
        Self::paper()
    }
}

/// A scenario ready to run: resolved and validated ([`Scenario::prepare`]), with its terrain.
#[derive(Debug, Clone)]
pub struct Prepared {
    /// The resolved scenario.
    pub scenario: Scenario,
    /// The terrain it builds.
    pub terrain: Terrain,
}

impl Scenario {
    /// The paper's experiment (section 6): a 7 degree slope with irregularities, 2 m/s start, and
    /// four alternating gates 1.5 m either side of the fall line, skied by navigation. The paper
    /// does not give the spacing; 12 m is at the edge of what the robot turns at its speeds (the
    /// feasibility test calls it infeasible by 3 cm), so the gates stand 15 m apart.
    pub fn paper() -> Self {
        let mut s = Self::carving();
        s.name = "paper".into();
        // the paper's margins: the static ZMP within 0.5 b_sr (Phi >= 0.75)
        s.control.margin_zmp_fraction = ControlParams::default().margin_zmp_fraction;
        s.upper = Upper::Navigation;
        s.course.gates = alternating_gates(4, 15.0, 15.0, 1.5);
        s.course.finish_x_m = 75.0;
        s
    }

    /// Issue 2's carving scenario: no gates, alternating turns commanded at the ski's smallest
    /// radius by the radius programme. It runs at the inclination margins all the time, so they
    /// keep the static ZMP within 0.35 b_sr (0.15 b_sr in reserve for the dynamics of turning and
    /// of the terrain, without which the torso-locked comparison falls).
    pub fn carving() -> Self {
        let control = ControlParams {
            margin_zmp_fraction: 0.35,
            ..Default::default()
        };
        Self {
            name: "carving".into(),
            seed: 1,
            robot: RobotParams::default(),
            ski: SkiParams::default(),
            motor: MotorParams::default(),
            mismatch: Mismatch::default(),
            snow: SnowParams::default(),
            contact: ContactParams::default(),
            terrain: TerrainParams::default(),
            course: CourseParams::default(),
            sensors: SensorParams::default(),
            control,
            upper: Upper::Programme,
            programme: Programme::default(),
            navigation: NavParams::default(),
            perception: PerceptionParams::default(),
            camera: skibot_vision::CameraParams::default(),
            light: skibot_vision::Light::default(),
            detector: skibot_vision::DetectorParams::default(),
            tracker: skibot_vision::TrackerParams::default(),
            render: skibot_vision::RenderParams::default(),
            initial: InitialPose::default(),
            rates: Rates::default(),
            sim: SimParams::default(),
            link: Default::default(),
            faults: Default::default(),
            lower: Default::default(),
            optimal: crate::optimal::OptimalParams::default(),
            feasibility: crate::feasibility::FeasibilityParams::default(),
        }
    }

    /// Expands a course generator into its gates (from the scenario's seed), sets the finish 15 m
    /// below the last gate and lengthens a plane slope to hold it. Idempotent: the resolved
    /// scenario lists its gates and has no generator.
    pub fn resolve(&mut self) {
        if let Some(g) = self.course.generator.take() {
            self.course.gates = g.generate(self.seed, self.course.start_x_m);
            if let Some(last) = self.course.gates.last() {
                self.course.finish_x_m = last.x_m + 15.0;
            }
            if self.terrain.elevation_grid.is_empty()
                && self.terrain.length_m < self.course.finish_x_m + 5.0
            {
                self.terrain.length_m = self.course.finish_x_m + 5.0;
            }
        }
    }

    /// The scenario with `key = value` overrides applied (`key` a dotted path such as
    /// `control.torso_locked`, `value` in TOML syntax: `true`, `0.3`, `"basic"`).
    pub fn with_overrides(&self, sets: &[(String, String)]) -> Result<Self, ScenarioError> {
        let err = |message: String| ScenarioError::Parse {
            path: "--set".into(),
            message,
        };
        let mut table = toml::Table::try_from(self).map_err(|e| err(e.to_string()))?;
        for (key, value) in sets {
            let parsed: toml::Table = toml::from_str(&format!("v = {value}")).map_err(|e| {
                err(format!(
                    "{key}={value}: the value is not TOML ({})",
                    e.to_string().trim()
                ))
            })?;
            let v = parsed
                .get("v")
                .cloned()
                .ok_or_else(|| err(format!("{key}={value}: no value")))?;
            let parts: Vec<&str> = key.split('.').collect();
            let mut t = &mut table;
            for (i, part) in parts.iter().enumerate() {
                if i + 1 == parts.len() {
                    t.insert((*part).to_string(), v.clone());
                } else {
                    t = t
                        .entry((*part).to_string())
                        .or_insert_with(|| toml::Value::Table(toml::Table::new()))
                        .as_table_mut()
                        .ok_or_else(|| err(format!("{key}: `{part}` is not a section")))?;
                }
            }
        }
        table
            .try_into()
            .map_err(|e: toml::de::Error| err(e.to_string().trim().to_string()))
    }

    /// A course like the 2018 ski robot challenge's: an 80 m slope with five gates. Its gates
    /// stand 14 m apart, 1 m either side of the fall line (robot-scale).
    pub fn challenge2018() -> Self {
        let mut s = Self::paper();
        s.name = "challenge2018".into();
        s.terrain.length_m = 80.0;
        s.course.gates = alternating_gates(5, 12.0, 14.0, 1.0);
        s.course.finish_x_m = 75.0;
        s
    }

    /// A built-in scenario by name.
    pub fn preset(name: &str) -> Option<Self> {
        match name {
            "paper" => Some(Self::paper()),
            "carving" => Some(Self::carving()),
            "challenge2018" => Some(Self::challenge2018()),
            _ => None,
        }
    }
}

/// `n` gates from `first` down the slope, `spacing` apart, alternately blue `offset` to the
/// right of the fall line and red `offset` to its left.
fn alternating_gates(n: usize, first: f64, spacing: f64, offset: f64) -> Vec<skibot_world::Gate> {
    (0..n)
        .map(|i| {
            let blue = i % 2 == 0;
            skibot_world::Gate {
                x_m: first + spacing * i as f64,
                y_m: if blue { -offset } else { offset },
                color: if blue {
                    skibot_world::GateColor::Blue
                } else {
                    skibot_world::GateColor::Red
                },
            }
        })
        .collect()
}

fn merge(base: &mut toml::Table, over: toml::Table) {
    for (k, v) in over {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

/// Why a scenario cannot run.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("cannot read scenario {path}: {source}")]
    Io {
        /// Path.
        path: String,
        /// Cause.
        source: std::io::Error,
    },
    /// The file is not valid TOML for a scenario (unknown key, wrong type, syntax).
    #[error("scenario {path}: {message}")]
    Parse {
        /// Path.
        path: String,
        /// The parser's message, naming the key and the line.
        message: String,
    },
    /// Values out of range.
    #[error("scenario {path}: {}", .errors.iter().map(|e| e.to_string()).collect::<Vec<_>>().join("; "))]
    Invalid {
        /// Path.
        path: String,
        /// One error per offending field.
        errors: Vec<FieldError>,
    },
    /// The terrain could not be built.
    #[error("scenario {path}: {source}")]
    Terrain {
        /// Path.
        path: String,
        /// Cause.
        source: skibot_world::TerrainError,
    },
}

impl Scenario {
    /// Parses a scenario from TOML text (`path` names it in errors). Fields not given take the
    /// default scenario's values, or a preset's when the file starts with `preset = "NAME"`.
    /// Does not validate.
    pub fn from_toml(text: &str, path: &str) -> Result<Self, ScenarioError> {
        let parse = |e: &dyn std::fmt::Display| ScenarioError::Parse {
            path: path.to_string(),
            message: e.to_string().trim_end().replace('\n', "\n  "),
        };
        let table: toml::Table = toml::from_str(text).map_err(|e| parse(&e))?;
        let Some(preset) = table.get("preset") else {
            return toml::from_str(text).map_err(|e| parse(&e));
        };
        let name = preset.as_str().unwrap_or_default().to_string();
        let base = Self::preset(&name).ok_or_else(|| ScenarioError::Invalid {
            path: path.to_string(),
            errors: vec![FieldError {
                field: "preset".into(),
                value: preset.to_string(),
                reason: format!("must be one of {}", PRESETS.join(", ")),
            }],
        })?;
        let mut merged = toml::Table::try_from(&base).map_err(|e| parse(&e))?;
        let mut over = table;
        over.remove("preset");
        merge(&mut merged, over);
        merged.try_into().map_err(|e: toml::de::Error| parse(&e))
    }

    /// Reads a scenario file. Does not validate.
    pub fn read(path: &Path) -> Result<Self, ScenarioError> {
        let p = path.display().to_string();
        // a scenario is a few kB; 16 MiB holds any course a generator could list
        let text = skibot_check::read_text_bounded(path, 16 << 20).map_err(|source| {
            ScenarioError::Io {
                path: p.clone(),
                source,
            }
        })?;
        Self::from_toml(&text, &p)
    }

    /// The fully resolved scenario as TOML.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_else(|e| format!("# cannot serialise the scenario: {e}\n"))
    }

    /// Simulated time of upper-level step `n` (the first is 1, at 0 s; saved frames are named
    /// by it): the first control tick `k` with `floor(k nav / control) = n - 1`.
    pub fn upper_step_time(&self, n: u64) -> f64 {
        let (control, nav) = (self.rates.control_hz, self.rates.navigation_hz);
        (n.saturating_sub(1) as f64 * control / nav).ceil() / control
    }

    /// Whether a run renders camera frames: for vision perception, or to keep frames.
    pub fn renders(&self) -> bool {
        self.perception.source == skibot_plant::perception::Source::Vision
            || self.render.keep_every > 0
            || self.render.chase_every > 0
    }

    /// The camera, light, detector, tracker and renderer sections.
    fn check_vision(&self, c: &mut Checker) {
        // each part of the robot's eyes checks its own fields
        self.camera.check(c);
        self.light.check(c);
        self.detector.check(c);
        self.tracker.check(c);
        self.render.check(c);
    }

    /// The scenario's one lifecycle, shared by every command: resolved (a generated course's
    /// gates listed, from the seed), then validated, with the terrain built on the way. `check`
    /// and `run` both go through it, so what `check` accepts `run` runs.
    pub fn prepare(mut self, dir: &Path, path: &str) -> Result<Prepared, ScenarioError> {
        if self.course.generator.is_some() {
            // what the generator replaces is checked as given first
            let mut c = Checker::new();
            self.course.check_given("course", &mut c);
            self.terrain.check("terrain", &mut c);
            c.finish().map_err(|errors| ScenarioError::Invalid {
                path: path.to_string(),
                errors,
            })?;
        }
        self.resolve();
        let terrain = self.validate(dir, path)?;
        Ok(Prepared {
            scenario: self,
            terrain,
        })
    }

    /// Checks every field; returns the terrain it builds on the way (needed to check the course).
    pub fn validate(&self, dir: &Path, path: &str) -> Result<Terrain, ScenarioError> {
        let mut c = Checker::new();
        self.robot.check("robot", &mut c);
        self.ski.check("ski", &mut c);
        self.motor.check("motor", &mut c);
        self.mismatch.check("mismatch", &mut c);
        if c.errors().is_empty() {
            // the robot as built must be a valid robot too
            let (r, k, m) = self.mismatch.as_built(&self.robot, &self.ski, &self.motor);
            r.check("robot (as built, with [mismatch])", &mut c);
            k.check("ski (as built, with [mismatch])", &mut c);
            m.check("motor (as built, with [mismatch])", &mut c);
            if !c.errors().is_empty() {
                c.fail(
                    "mismatch",
                    "(its scales)",
                    "make the robot as built (its model's values times these scales) invalid, \
                     as said above: change the scale, or the model's value that it scales",
                );
            }
        }
        self.snow.check("snow", &mut c);
        self.contact.check("contact", &mut c);
        self.terrain.check("terrain", &mut c);
        self.initial.check("initial", &mut c);
        let r = &self.rates;
        c.within("rates.control_hz", r.control_hz, 100.0, 20_000.0);
        c.within("rates.navigation_hz", r.navigation_hz, 1.0, 1000.0);
        if r.navigation_hz.is_finite() && r.control_hz.is_finite() && r.navigation_hz > r.control_hz
        {
            c.fail(
                "rates.navigation_hz",
                r.navigation_hz,
                "must not exceed rates.control_hz",
            );
        }
        self.link.check(&mut c);
        self.faults.check(&mut c);
        self.lower.check(&mut c);
        // the watchdog must not bark at a healthy upper level
        let period_ms = 1000.0 / r.navigation_hz;
        if period_ms.is_finite() && self.lower.watchdog_ms < 1.5 * period_ms {
            c.fail(
                "lower.watchdog_ms",
                self.lower.watchdog_ms,
                &format!(
                    "must be at least 1.5 upper-level periods ({:.0} ms at rates.navigation_hz = {})",
                    1.5 * period_ms,
                    r.navigation_hz
                ),
            );
        }
        let control_hz = if r.control_hz.is_finite() && r.control_hz > 0.0 {
            r.control_hz
        } else {
            1000.0
        };
        self.sensors.check("sensors", control_hz, &mut c);
        self.control.check("control", control_hz, &mut c);
        c.within("sim.duration_s", self.sim.duration_s, 0.001, 3600.0);
        if !(1..=1000).contains(&self.sim.substeps) {
            c.fail(
                "sim.substeps",
                self.sim.substeps,
                "must be between 1 and 1000",
            );
        }
        c.count("sim.log_every", self.sim.log_every as u64, 1, 1_000_000);
        self.programme.check("programme", &mut c);
        self.navigation.check("navigation", &mut c);
        self.optimal.check("optimal", &mut c);
        self.feasibility.check("feasibility", &mut c);
        self.perception.check("perception", &mut c);
        self.check_vision(&mut c);
        if self.upper == Upper::Navigation && self.course.gates.is_empty() {
            c.fail(
                "upper",
                "\"navigation\"",
                "navigation needs gates in [[course.gates]]",
            );
        }
        if c.errors().is_empty() {
            let m = RobotModel::new(&self.robot, &self.ski, &self.motor);
            let (lo, hi) = (self.robot.min_extension(), self.robot.max_extension());
            let h = self.initial.stance_height_m;
            if !(lo..=hi).contains(&h) {
                c.fail(
                    "initial.stance_height_m",
                    h,
                    &format!("must lie within the legs' range [{lo:.3}, {hi:.3}] m"),
                );
            } else if self.initial.inclination_deg.to_radians().abs() > m.max_inclination(h) + 1e-9
            {
                c.fail(
                    "initial.inclination_deg",
                    self.initial.inclination_deg,
                    &format!(
                        "the legs reach at most {:.1} deg at this stance height",
                        m.max_inclination(h).to_degrees()
                    ),
                );
            }
            let ph = self.programme.stance_height_m;
            if !(lo..=hi).contains(&ph) {
                c.fail(
                    "programme.stance_height_m",
                    ph,
                    &format!("must lie within the legs' range [{lo:.3}, {hi:.3}] m"),
                );
            }
        }
        let invalid = |errors| ScenarioError::Invalid {
            path: path.to_string(),
            errors,
        };
        let errs = c.errors().to_vec();
        if !errs.is_empty() {
            // still check the course against the plane slope, so all errors come at once
            let mut c2 = Checker::new();
            self.course.check("course", None, &mut c2);
            let mut all = errs;
            all.extend(c2.errors().iter().cloned());
            return Err(invalid(all));
        }
        let terrain = Terrain::new(&self.terrain, dir, self.seed).map_err(|source| {
            ScenarioError::Terrain {
                path: path.to_string(),
                source,
            }
        })?;
        let mut c = Checker::new();
        self.course.check("course", Some(&terrain), &mut c);
        if self.renders() {
            // the renderer samples the whole terrain into its heightfield
            let e = terrain.extent;
            let cell = self.render.ground_cell_m;
            let points = ((e[1] - e[0]) / cell + 1.0) * ((e[3] - e[2]) / cell + 1.0);
            if points > MAX_GROUND_POINTS {
                c.fail(
                    "render.ground_cell_m",
                    cell,
                    &format!(
                        "gives {points:.3e} heightfield points over the {:.0} x {:.0} m terrain, \
                         more than {MAX_GROUND_POINTS:.0e}: choose a larger cell",
                        e[1] - e[0],
                        e[3] - e[2]
                    ),
                );
            }
        }
        c.finish().map_err(invalid)?;
        Ok(terrain)
    }
}

/// Most points the renderer's heightfield may have (4 bytes each, plus a third for its coarser
/// levels).
const MAX_GROUND_POINTS: f64 = 2e7;

#[cfg(test)]
mod tests {
    use super::*;

    fn check(text: &str) -> Result<Terrain, ScenarioError> {
        Scenario::from_toml(text, "t.toml")?.validate(Path::new("."), "t.toml")
    }

    #[test]
    fn the_default_round_trips_through_toml() {
        let d = Scenario::default();
        let back = Scenario::from_toml(&d.to_toml(), "d").unwrap();
        assert_eq!(back, d);
        assert_eq!(Scenario::from_toml("", "e").unwrap(), d);
        for name in PRESETS {
            let p = Scenario::preset(name).unwrap();
            assert_eq!(Scenario::from_toml(&p.to_toml(), "p").unwrap(), p);
            p.validate(Path::new("."), name).unwrap();
        }
    }

    #[test]
    fn a_renderer_grid_too_fine_for_the_terrain_is_refused() {
        let e = check("[perception]\nsource = \"vision\"\n[render]\nground_cell_m = 0.01\n")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("render.ground_cell_m") && e.contains("larger cell"),
            "{e}"
        );
        // the same cell without rendering is no concern
        check("[render]\nground_cell_m = 0.01\n").unwrap();
    }

    #[test]
    fn overrides_set_dotted_keys_and_name_bad_ones() {
        let s = Scenario::default()
            .with_overrides(&[
                ("control.torso_locked".into(), "true".into()),
                ("seed".into(), "9".into()),
                ("navigation.variant".into(), "\"basic\"".into()),
            ])
            .unwrap();
        assert!(s.control.torso_locked);
        assert_eq!(s.seed, 9);
        assert_eq!(s.navigation.variant, skibot_nav::Variant::Basic);
        let e = Scenario::default()
            .with_overrides(&[("control.torso_lockd".into(), "true".into())])
            .unwrap_err()
            .to_string();
        assert!(e.contains("torso_lockd"), "{e}");
    }

    #[test]
    fn a_preset_is_the_base_the_file_overrides() {
        let s = Scenario::from_toml(
            "preset = \"carving\"\nseed = 7\n[control]\ntorso_locked = true\n",
            "p",
        )
        .unwrap();
        let mut expect = Scenario::carving();
        expect.seed = 7;
        expect.control.torso_locked = true;
        assert_eq!(s, expect);
        let e = Scenario::from_toml("preset = \"slalom\"\n", "p")
            .unwrap_err()
            .to_string();
        assert!(e.contains("preset") && e.contains("carving"), "{e}");
        let e = Scenario::from_toml("preset = \"carving\"\n[robot]\nmasss = 1.0\n", "p")
            .unwrap_err()
            .to_string();
        assert!(e.contains("masss"), "{e}");
    }

    #[test]
    fn errors_name_the_field_and_the_value() {
        let cases: &[(&str, &str)] = &[
            ("[robot]\ntorso_masss_kg = 8.0\n", "torso_masss_kg"),
            ("[robot]\ntorso_mass_kg = \"heavy\"\n", "torso_mass_kg"),
            ("[robot]\ntorso_mass_kg = nan\n", "robot.torso_mass_kg"),
            (
                "[robot]\ntorso_mass_kg = -8.0\n",
                "robot.torso_mass_kg` = -8",
            ),
            (
                "[[course.gates]]\nx_m = 20.0\ny_m = 50.0\ncolor = \"blue\"\n",
                "course.gates[0]",
            ),
            (
                "[[course.gates]]\nx_m = 20.0\ny_m = 1.0\ncolor = \"green\"\n",
                "green",
            ),
            ("[rates]\nnavigation_hz = 5000.0\n", "rates.navigation_hz"),
            ("[rates]\ncontrol_hz = 0.0\n", "rates.control_hz"),
            ("[sensors]\ngps_rate_hz = 0.0\n", "sensors.gps_rate_hz"),
            ("[sim]\nsubsteps = 0\n", "sim.substeps"),
            (
                "[feasibility]\npath_allowance = 0.9\n",
                "feasibility.path_allowance",
            ),
            (
                "[feasibility]\nlag_fraction = -1.0\n",
                "feasibility.lag_fraction",
            ),
            (
                "[feasibility]\nmargins_allowance = 0.8\n",
                "feasibility.margins_allowance",
            ),
            ("[control]\nalignment_s = -0.5\n", "control.alignment_s"),
            // valid on its own, but the ski as built then crosses its skidding law
            (
                "[mismatch]\nsidecut_radius_scale = 1.1\n",
                "`mismatch` = (its scales): make the robot as built",
            ),
            ("seed = -3\n", "seed"),
        ];
        for (text, needle) in cases {
            let e = check(text)
                .err()
                .unwrap_or_else(|| panic!("accepted: {text}"));
            let msg = e.to_string();
            assert!(msg.contains(needle), "{text:?} -> {msg}");
        }
    }
}
