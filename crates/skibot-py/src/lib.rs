//! `skibot._skibot`: the simulator from Python (the `skibot` package wraps it; see
//! `python/skibot/__init__.py`).
//!
//! A [`Sim`] holds one scenario. `reset(seed)` builds the run and goes to its first upper-level
//! step; `step(curvature, stance_height)` answers that step as the upper level would (the
//! command reaches the lower level at the next tick, through the link's faults) and runs to the
//! next upper step (30 Hz by default), returning what the upper level gets there: the lower
//! level's report, the GPS speed and perception. `truth()` is the plant's true state, for
//! analysis only; `camera()` the robot's view as an array. With `builtin=True` the scenario's
//! own upper level (navigation or the programme) drives and `run()` skis to the end.
//! Scenario errors are `ValueError`s that name the field.

use std::path::{Path, PathBuf};

use numpy::{PyArray1, PyArrayMethods};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use pythonize::pythonize;
use skibot_msgs::LowerCommand;
use skibot_sim::upper::{ExternalUpper, Inbox};
use skibot_sim::{Outcome, Scenario, Simulation};

mod slalom;

/// The robot camera's view now as a (height, width, 3) uint8 array, when the scenario renders:
/// the frame's own buffer, handed to numpy without a copy (the simulation renders the next
/// frame into a new one).
fn camera_array<'py>(py: Python<'py>, sim: &mut Simulation) -> PyResult<Option<Bound<'py, PyAny>>> {
    let Some(img) = sim.take_camera() else {
        return Ok(None);
    };
    let (w, h) = (img.width, img.height);
    let a = PyArray1::from_vec(py, img.rgb.into_flattened()).reshape([h, w, 3])?;
    Ok(Some(a.into_any()))
}

fn invalid(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// The scenario asked for: a file, a preset or the default, with overrides (`key`, TOML value).
fn scenario(
    path: Option<&str>,
    preset: Option<&str>,
    overrides: Vec<(String, String)>,
) -> PyResult<(Scenario, PathBuf, String)> {
    let (s, dir, name) = match (path, preset) {
        (Some(_), Some(_)) => return Err(invalid("give a scenario file or a preset, not both")),
        (Some(p), None) => {
            let path = Path::new(p);
            let s = Scenario::read(path).map_err(invalid)?;
            let dir = path
                .parent()
                .map(Path::to_path_buf)
                .unwrap_or_else(|| PathBuf::from("."));
            (s, dir, p.to_string())
        }
        (None, Some(n)) => {
            let s = Scenario::preset(n).ok_or_else(|| {
                invalid(format!(
                    "preset `{n}`: unknown; the presets are {}",
                    skibot_sim::PRESETS.join(", ")
                ))
            })?;
            (s, PathBuf::from("."), n.to_string())
        }
        (None, None) => (Scenario::default(), PathBuf::from("."), "default".into()),
    };
    let s = if overrides.is_empty() {
        s
    } else {
        s.with_overrides(&overrides).map_err(invalid)?
    };
    Ok((s, dir, name))
}

/// One scenario, run after run.
#[pyclass(unsendable, subclass, module = "skibot._skibot")]
struct Sim {
    base: Scenario,
    dir: PathBuf,
    name: String,
    builtin: bool,
    sim: Option<Simulation>,
    inbox: Option<Inbox>,
    outcome: Option<Outcome>,
}

impl Sim {
    fn gates_list(&self) -> &[skibot_world::Gate] {
        match &self.sim {
            Some(s) => &s.scenario.course.gates,
            None => &self.base.course.gates,
        }
    }

    fn sim(&mut self) -> PyResult<&mut Simulation> {
        self.sim
            .as_mut()
            .ok_or_else(|| PyRuntimeError::new_err("call reset() first"))
    }

    /// Runs ticks until the next upper step's input is in the inbox, or the run ends.
    fn advance<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let inbox = self.inbox.clone();
        let sim = self.sim()?;
        let mut outcome = None;
        let input = loop {
            if sim.step().is_err() {
                outcome = Some(Outcome::Diverged);
                break None;
            }
            if let Some(o) = sim.outcome() {
                outcome = Some(o);
                break None;
            }
            if let Some(i) = inbox.as_ref().and_then(|b| b.lock().ok()?.take()) {
                break Some(i);
            }
        };
        self.outcome = outcome;
        match input {
            Some(i) => Ok(pythonize(py, &i)?),
            None => Ok(py.None().into_bound(py)),
        }
    }
}

#[pymethods]
impl Sim {
    /// `Sim(scenario=None, preset=None, overrides=None, builtin=False)`: `overrides` maps
    /// dotted keys to TOML values as text (the `skibot` package converts Python values).
    #[new]
    #[pyo3(signature = (scenario=None, preset=None, overrides=Vec::new(), builtin=false))]
    fn new(
        scenario: Option<&str>,
        preset: Option<&str>,
        overrides: Vec<(String, String)>,
        builtin: bool,
    ) -> PyResult<Self> {
        let (s, dir, name) = self::scenario(scenario, preset, overrides)?;
        // validated now, so that a bad field is reported at construction
        s.clone().prepare(&dir, &name).map_err(invalid)?;
        Ok(Self {
            base: s,
            dir,
            name,
            builtin,
            sim: None,
            inbox: None,
            outcome: None,
        })
    }

    /// Builds the run with `seed` (the scenario's when None) and returns the first upper
    /// step's input (None with `builtin=True`).
    #[pyo3(signature = (seed=None))]
    fn reset<'py>(&mut self, py: Python<'py>, seed: Option<u64>) -> PyResult<Bound<'py, PyAny>> {
        let mut s = self.base.clone();
        if let Some(seed) = seed {
            s.seed = seed;
        }
        let p = s.prepare(&self.dir, &self.name).map_err(invalid)?;
        let mut sim = Simulation::new(&p.scenario, p.terrain);
        self.outcome = None;
        if self.builtin {
            self.inbox = None;
            self.sim = Some(sim);
            return Ok(py.None().into_bound(py));
        }
        let (upper, inbox) = ExternalUpper::new(p.scenario.course.start_heading_deg.to_radians());
        sim.set_upper(Box::new(upper));
        self.inbox = Some(inbox);
        self.sim = Some(sim);
        self.advance(py)
    }

    /// Answers the current upper step with a desired curvature (1/m, positive left) and stance
    /// height (m), runs to the next upper step and returns its input, or None when the run
    /// has ended (see `outcome`).
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        curvature: f64,
        stance_height: f64,
    ) -> PyResult<Bound<'py, PyAny>> {
        if self.builtin {
            return Err(PyRuntimeError::new_err(
                "a builtin upper level steps itself: use run()",
            ));
        }
        if !curvature.is_finite() || !stance_height.is_finite() {
            return Err(invalid(format!(
                "step: curvature = {curvature}, stance_height = {stance_height}: must be finite"
            )));
        }
        if self.outcome.is_some() {
            return Err(PyRuntimeError::new_err("the run has ended: call reset()"));
        }
        self.sim()?.send_command(LowerCommand {
            curvature,
            stance_height,
            ..Default::default()
        });
        self.advance(py)
    }

    /// The lower level's task from outside: drives the three motors (knees, torso) at
    /// `velocity` (rad/s at the motor, within +-`max_motor_speed`) for `ticks` control ticks
    /// (1 ms each by default) in place of the low-level controller, the upper level (builtin)
    /// still commanding; returns the last tick's sensor frame and the command in force, or None
    /// when the run has ended (see `outcome`).
    #[pyo3(signature = (velocity, ticks=1))]
    fn step_lower<'py>(
        &mut self,
        py: Python<'py>,
        velocity: [f64; 3],
        ticks: usize,
    ) -> PyResult<Bound<'py, PyAny>> {
        if !self.builtin {
            return Err(PyRuntimeError::new_err(
                "step_lower drives the lower level under the builtin upper level: Sim(builtin=True)",
            ));
        }
        if velocity.iter().any(|v| !v.is_finite()) {
            return Err(invalid(format!(
                "step_lower: velocity = {velocity:?}: must be finite"
            )));
        }
        if self.outcome.is_some() {
            return Err(PyRuntimeError::new_err("the run has ended: call reset()"));
        }
        let limit = self.max_motor_speed();
        let sim = self.sim()?;
        sim.set_motor_override(Some(skibot_msgs::MotorCommand {
            velocity: velocity.map(|v| v.clamp(-limit, limit)),
            enable: true,
        }));
        let mut outcome = None;
        for _ in 0..ticks.max(1) {
            if sim.step().is_err() {
                outcome = Some(Outcome::Diverged);
                break;
            }
            if let Some(o) = sim.outcome() {
                outcome = Some(o);
                break;
            }
        }
        let r = *sim.record();
        self.outcome = outcome;
        if outcome.is_some() {
            return Ok(py.None().into_bound(py));
        }
        let d = PyDict::new(py);
        d.set_item("sensor", pythonize(py, &r.sensor)?)?;
        d.set_item("command", pythonize(py, &r.command)?)?;
        d.set_item("t", r.t)?;
        Ok(d.into_any())
    }

    /// The motors' no-load speed, rad/s at the motor: the bound on `step_lower`'s velocities.
    #[getter]
    fn max_motor_speed(&self) -> f64 {
        self.base.motor.no_load_speed()
    }

    /// Runs to the end (the builtin upper level, or the last command held) and returns the
    /// summary as a dict.
    fn run<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let sim = self.sim()?;
        let summary = py
            .allow_threads(|| sim.run::<std::io::Sink>(None, |_| {}))
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        self.outcome = Some(summary.outcome);
        Ok(pythonize(py, &summary)?)
    }

    /// The summary of the run so far (ends it: the outcome is the run's, or `timeout`).
    fn summary<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let outcome = self.outcome.unwrap_or(Outcome::Timeout);
        let s = self.sim()?.summary(outcome);
        Ok(pythonize(py, &s)?)
    }

    /// How the run ended (`finished`, `fell`, `missed_gate`, ...), None while it goes on.
    #[getter]
    fn outcome<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        match self.outcome {
            Some(o) => Ok(pythonize(py, &o)?),
            None => Ok(py.None().into_bound(py)),
        }
    }

    /// Simulated time, s.
    #[getter]
    fn t(&self) -> f64 {
        self.sim.as_ref().map_or(0.0, |s| s.record().t)
    }

    /// Gates passed on the required side so far.
    #[getter]
    fn gates_passed(&self) -> usize {
        self.sim.as_ref().map_or(0, |s| s.gates_passed())
    }

    /// Gates of the course.
    #[getter]
    fn gates_total(&self) -> usize {
        self.gates_list().len()
    }

    /// The course's gates as `(x, y, colour)`, m (resolved: generated courses once a run is
    /// built).
    fn gates(&self) -> Vec<(f64, f64, String)> {
        self.gates_list()
            .iter()
            .map(|g| (g.x_m, g.y_m, format!("{:?}", g.color).to_lowercase()))
            .collect()
    }

    /// The course's finish line, m down the slope.
    #[getter]
    fn finish_x(&self) -> f64 {
        self.sim.as_ref().map_or(self.base.course.finish_x_m, |s| {
            s.scenario.course.finish_x_m
        })
    }

    /// The plant's true state (for analysis; a controller must not read it): path position,
    /// heading and speed, the six coordinates and their rates, the true centre of pressure over
    /// `b_sr`, and the skis' normal forces.
    fn truth<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let r = *self.sim()?.record();
        let d = PyDict::new(py);
        let c = &r.plant;
        let tr = &r.truth;
        d.set_item("t", r.t)?;
        d.set_item("x", c.x)?;
        d.set_item("y", c.y)?;
        d.set_item("phi", c.phi)?;
        d.set_item("v", c.v)?;
        d.set_item("q", c.q.to_vec())?;
        d.set_item("qd", c.qd.to_vec())?;
        let ratio = tr.cop_ratio();
        d.set_item("cop_ratio", ratio)?;
        d.set_item("curvature", tr.curvature)?;
        d.set_item("normal", tr.normal.to_vec())?;
        d.set_item("distance", r.distance)?;
        Ok(d)
    }

    /// The robot camera's view now as a (height, width, 3) uint8 array, or None when the
    /// scenario renders nothing (`perception.source = "vision"` or `render.*` renders).
    fn camera<'py>(&mut self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyAny>>> {
        camera_array(py, self.sim()?)
    }

    /// The scenario as TOML (resolved when a run is built).
    fn scenario_toml(&self) -> String {
        self.sim
            .as_ref()
            .map_or_else(|| self.base.to_toml(), |s| s.scenario.to_toml())
    }
}

/// Runs a scenario to the end with its own upper level and returns the summary.
#[pyfunction]
#[pyo3(signature = (scenario=None, preset=None, overrides=Vec::new(), seed=None))]
fn run<'py>(
    py: Python<'py>,
    scenario: Option<&str>,
    preset: Option<&str>,
    overrides: Vec<(String, String)>,
    seed: Option<u64>,
) -> PyResult<Bound<'py, PyAny>> {
    let mut s = Sim::new(scenario, preset, overrides, true)?;
    s.reset(py, seed)?;
    s.run(py)
}

/// The built-in scenarios.
#[pyfunction]
fn presets() -> Vec<&'static str> {
    skibot_sim::PRESETS.to_vec()
}

#[pymodule]
fn _skibot(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Sim>()?;
    m.add_class::<slalom::SlalomBatch>()?;
    m.add("SLALOM_MAX_CURVATURE", slalom::MAX_CURVATURE)?;
    m.add("SLALOM_STANCE", slalom::STANCE)?;
    m.add("OBS_BOUND", slalom::OBS_BOUND)?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(presets, m)?)?;
    Ok(())
}
