//! The slalom task (`skibot/Slalom-v0`) for many runs at once, stepped in Rust: one call steps
//! every run (in parallel over the machine's cores), so a vectorised environment has no Python
//! loop per run. The single environment is a batch of one: the observation and the reward are
//! defined here only.

use numpy::{PyArray1, PyArray2, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use rayon::prelude::*;
use skibot_msgs::LowerCommand;
use skibot_sim::upper::{ExternalUpper, Inbox, UpperInput};
use skibot_sim::{Outcome, Scenario, Simulation};

use crate::invalid;

/// Observations per run.
pub const OBS: usize = 14;
/// The action's curvature at +-1, 1/m.
pub const MAX_CURVATURE: f64 = 0.15;
/// The stance height at action 0, and its change at +-1, m.
pub const STANCE: (f64, f64) = (skibot_model::DEFAULT_STANCE_M, 0.04);
/// Observations are clipped to +-this.
pub const OBS_BOUND: f32 = 1e3;

/// One run of the batch.
struct Episode {
    sim: Option<Simulation>,
    inbox: Inbox,
    /// The point beside each gate's fence that the reward leads to (on the gate's line down
    /// the slope), m.
    gates: Vec<[f64; 2]>,
    /// How far the robot is from the next gate's point (the finish line's distance after the
    /// last), m.
    to_go: f64,
    finish_x: f64,
    /// Whether the robot has yet moved faster than [`STOPPED_MPS`], and since when it has been
    /// slower again, s.
    moved: bool,
    stopped_since: Option<f64>,
    /// The heading dead-reckoned from the lower level's reports (the path's curvature times
    /// the GPS speed), rad, and the time of the last report, s.
    heading: f64,
    heard: Option<f64>,
    passed: usize,
    /// The run ended at the last step: the next step resets it (Gymnasium's next-step
    /// autoreset).
    ended: bool,
    seed: u64,
}

/// What the observation is scaled and read by: perception's range, m, and the course's rule
/// for the sides (`course.flip_sides`).
#[derive(Clone, Copy)]
struct View {
    range: f64,
    flip: bool,
}

/// What the upper level gets, as the environment's observation (see `envs.py`); `heading` is
/// its own dead-reckoned heading from the fall line.
fn observe(i: &UpperInput, view: View, heading: f64) -> [f32; OBS] {
    let lo = &i.lower;
    let p = &i.perception;
    let tg = &p.target;
    let b = if lo.b_sr > 0.0 { lo.b_sr } else { 1.0 };
    let v = [
        lo.theta,
        lo.psi,
        lo.speed,
        lo.curvature,
        lo.stability_index,
        lo.zmp_deviation / b,
        lo.margin[0],
        lo.margin[1],
        tg.bearing,
        tg.distance / view.range,
        tg.confidence,
        p.count as f64 / 4.0,
        // the side the tracked gate is passed on (its colour and the course's rule), 0 lost
        if tg.confidence > 0.0 {
            tg.color.passing_side(view.flip)
        } else {
            0.0
        },
        heading,
    ];
    v.map(|x| {
        let x = x as f32;
        if x.is_nan() {
            0.0
        } else {
            x.clamp(-OBS_BOUND, OBS_BOUND)
        }
    })
}

/// The result of one step of one run.
#[derive(Clone, Copy, Default)]
struct Step {
    obs: [f32; OBS],
    reward: f64,
    terminated: bool,
    truncated: bool,
    passed: usize,
}

/// Below this speed for [`STOPPED_S`] the robot has stopped, m/s.
const STOPPED_MPS: f64 = 0.2;
/// How long it must stay that slow to have stopped, s.
const STOPPED_S: f64 = 1.0;

impl Episode {
    /// The distance from `p` to gate `next`'s point, or after the last gate to the finish line.
    fn distance_to_go(&self, next: usize, p: [f64; 2]) -> f64 {
        match self.gates.get(next) {
            Some(q) => (q[0] - p[0]).hypot(q[1] - p[1]),
            None => (self.finish_x - p[0]).max(0.0),
        }
    }

    fn reset(
        &mut self,
        base: &Scenario,
        dir: &std::path::Path,
        name: &str,
        seed: u64,
    ) -> Result<[f32; OBS], String> {
        let mut s = base.clone();
        s.seed = seed;
        let p = s.prepare(dir, name).map_err(|e| e.to_string())?;
        let mut sim = Simulation::new(&p.scenario, p.terrain);
        let (upper, inbox) = ExternalUpper::new(p.scenario.course.start_heading_deg.to_radians());
        sim.set_upper(Box::new(upper));
        let c = &p.scenario.course;
        // the point beside each fence's end that navigation's line passes through
        let clearance = p.scenario.navigation.line_clearance_m;
        self.gates = c
            .gates
            .iter()
            .map(|g| {
                let off = 0.5 * c.gate_width_m + clearance;
                [g.x_m, g.y_m + g.color.passing_side(c.flip_sides) * off]
            })
            .collect();
        self.finish_x = c.finish_x_m;
        self.moved = false;
        self.stopped_since = None;
        self.heading = c.start_heading_deg.to_radians();
        self.heard = None;
        self.inbox = inbox;
        self.seed = seed;
        self.ended = false;
        self.passed = 0;
        let view = View {
            range: p.scenario.perception.range_m,
            flip: p.scenario.course.flip_sides,
        };
        self.sim = Some(sim);
        let step = self.advance(view);
        self.to_go = self.sim.as_ref().map_or(0.0, |s| {
            let r = s.record();
            self.distance_to_go(0, [r.plant.x, r.plant.y])
        });
        Ok(step.obs)
    }

    /// Runs to the next upper step (or the end).
    fn advance(&mut self, view: View) -> Step {
        let Some(sim) = self.sim.as_mut() else {
            return Step::default();
        };
        loop {
            if sim.step().is_err() {
                return Step {
                    terminated: true,
                    ..Default::default()
                };
            }
            if let Some(o) = sim.outcome() {
                return Step {
                    terminated: o != Outcome::Timeout,
                    truncated: o == Outcome::Timeout,
                    reward: if o == Outcome::Fell { -50.0 } else { 0.0 },
                    ..Default::default()
                };
            }
            if let Some(i) = self.inbox.lock().ok().and_then(|mut b| b.take()) {
                if let Some(t0) = self.heard {
                    let turn = i.lower.curvature * i.gps_speed * (i.t - t0);
                    if turn.is_finite() {
                        self.heading = skibot_nav::wrap(self.heading + turn);
                    }
                }
                self.heard = Some(i.t);
                return Step {
                    obs: observe(&i, view, self.heading),
                    ..Default::default()
                };
            }
        }
    }

    /// One step: the action answers the current upper step; the run goes to the next.
    fn step(&mut self, action: [f64; 2], view: View) -> Step {
        // (the batch refuses a non-finite action before any run steps)
        debug_assert!(action.iter().all(|v| v.is_finite()), "{action:?}");
        let a = action.map(|v| v.clamp(-1.0, 1.0));
        let Some(sim) = self.sim.as_mut() else {
            return Step::default();
        };
        sim.send_command(LowerCommand {
            curvature: a[0] * MAX_CURVATURE,
            stance_height: STANCE.0 + STANCE.1 * a[1],
            ..Default::default()
        });
        let mut st = self.advance(view);
        let Some(sim) = self.sim.as_ref() else {
            return st;
        };
        let r = sim.record();
        let x = r.plant.x;
        // progress toward the next gate's point: the distance closed toward it (when a gate is
        // passed the next gate's distance is the new reference, its jump not counted)
        let to_go = self.distance_to_go(self.passed, [x, r.plant.y]);
        st.reward += self.to_go - to_go;
        let passed = sim.gates_passed();
        st.reward += 10.0 * (passed - self.passed.min(passed)) as f64;
        self.to_go = self.distance_to_go(passed, [x, r.plant.y]);
        self.passed = passed;
        st.passed = passed;
        let ratio = r.truth.cop_ratio();
        st.reward -= 20.0 * (ratio - 0.5).max(0.0);
        // a gate left behind unpassed ends the episode
        let behind = self.gates.iter().filter(|g| g[0] < x - 1.0).count();
        if behind > passed {
            st.terminated = true;
        }
        // so does stopping once under way (turned across the slope, the robot cannot start
        // again): as a fall
        if r.plant.v >= STOPPED_MPS {
            self.moved = true;
            self.stopped_since = None;
        } else if self.moved {
            let since = *self.stopped_since.get_or_insert(r.t);
            if r.t - since >= STOPPED_S && !st.terminated && !st.truncated {
                st.terminated = true;
                st.reward -= 50.0;
            }
        }
        self.ended = st.terminated || st.truncated;
        st
    }
}

/// `SlalomBatch(n, scenario=None, preset=None, overrides=[])`: `n` runs of the slalom task.
#[pyclass(unsendable, module = "skibot._skibot")]
pub struct SlalomBatch {
    base: Scenario,
    dir: std::path::PathBuf,
    name: String,
    view: View,
    episodes: Vec<Episode>,
    next_seed: u64,
}

#[pymethods]
impl SlalomBatch {
    #[new]
    #[pyo3(signature = (n, scenario=None, preset=None, overrides=Vec::new()))]
    fn new(
        n: usize,
        scenario: Option<&str>,
        preset: Option<&str>,
        overrides: Vec<(String, String)>,
    ) -> PyResult<Self> {
        if n == 0 || n > 4096 {
            return Err(PyValueError::new_err(format!(
                "n = {n}: give 1 to 4096 runs"
            )));
        }
        let (s, dir, name) = crate::scenario(scenario, preset, overrides)?;
        let p = s.clone().prepare(&dir, &name).map_err(invalid)?;
        let view = View {
            range: p.scenario.perception.range_m,
            flip: p.scenario.course.flip_sides,
        };
        let episodes = (0..n)
            .map(|_| Episode {
                sim: None,
                inbox: Inbox::default(),
                gates: Vec::new(),
                to_go: 0.0,
                finish_x: 0.0,
                moved: false,
                stopped_since: None,
                heading: 0.0,
                heard: None,
                passed: 0,
                ended: false,
                seed: 0,
            })
            .collect();
        Ok(Self {
            base: s,
            dir,
            name,
            view,
            episodes,
            next_seed: 0,
        })
    }

    /// Runs in the batch.
    fn __len__(&self) -> usize {
        self.episodes.len()
    }

    /// Resets every run, run `k` with `seeds[k]`; returns the observations, shape (n, 12).
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seeds: Vec<u64>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        if seeds.len() != self.episodes.len() {
            return Err(PyValueError::new_err(format!(
                "seeds: {} given for {} runs",
                seeds.len(),
                self.episodes.len()
            )));
        }
        self.next_seed = seeds.iter().copied().max().unwrap_or(0).wrapping_add(1);
        let (base, dir, name) = (&self.base, &self.dir, &self.name);
        let eps = &mut self.episodes;
        let obs: Result<Vec<[f32; OBS]>, String> = py.allow_threads(|| {
            eps.par_iter_mut()
                .zip(seeds.par_iter())
                .map(|(e, &seed)| e.reset(base, dir, name, seed))
                .collect()
        });
        let obs = obs.map_err(invalid)?;
        Ok(PyArray2::from_vec2(
            py,
            &obs.iter().map(|o| o.to_vec()).collect::<Vec<_>>(),
        )?)
    }

    /// Steps every run with its action (shape (n, 2)); returns (observations, rewards,
    /// terminated, truncated, gates passed). A run that ended at the previous step is reset
    /// instead (the next seed), with reward 0: Gymnasium's next-step autoreset.
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<(
        Bound<'py, PyArray2<f32>>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray1<u64>>,
    )> {
        let a = actions.as_array();
        let n = self.episodes.len();
        if a.shape() != [n, 2] {
            return Err(PyValueError::new_err(format!(
                "actions: shape {:?}, expected [{n}, 2]",
                a.shape()
            )));
        }
        let acts: Vec<[f64; 2]> = (0..n).map(|k| [a[[k, 0]], a[[k, 1]]]).collect();
        // a policy that puts out NaN or infinity has gone wrong: say so, rather than steer
        if let Some((k, act)) = acts
            .iter()
            .enumerate()
            .find(|(_, act)| act.iter().any(|v| !v.is_finite()))
        {
            return Err(PyValueError::new_err(format!(
                "actions[{k}] = [{}, {}]: must be finite (curvature and stance, clipped to [-1, 1])",
                act[0], act[1]
            )));
        }
        // seeds for the runs that reset now, in order
        let mut seeds = vec![0u64; n];
        for (k, e) in self.episodes.iter().enumerate() {
            if e.ended || e.sim.is_none() {
                seeds[k] = self.next_seed;
                self.next_seed = self.next_seed.wrapping_add(1);
            }
        }
        let (base, dir, name, view) = (&self.base, &self.dir, &self.name, self.view);
        let eps = &mut self.episodes;
        let steps: Result<Vec<Step>, String> = py.allow_threads(|| {
            eps.par_iter_mut()
                .zip(acts.par_iter())
                .zip(seeds.par_iter())
                .map(|((e, act), &seed)| {
                    if e.ended || e.sim.is_none() {
                        let obs = e.reset(base, dir, name, seed)?;
                        Ok(Step {
                            obs,
                            ..Default::default()
                        })
                    } else {
                        Ok(e.step(*act, view))
                    }
                })
                .collect()
        });
        let steps = steps.map_err(invalid)?;
        let obs: Vec<Vec<f32>> = steps.iter().map(|s| s.obs.to_vec()).collect();
        Ok((
            PyArray2::from_vec2(py, &obs)?,
            PyArray1::from_vec(py, steps.iter().map(|s| s.reward).collect()),
            PyArray1::from_vec(py, steps.iter().map(|s| s.terminated).collect()),
            PyArray1::from_vec(py, steps.iter().map(|s| s.truncated).collect()),
            PyArray1::from_vec(py, steps.iter().map(|s| s.passed as u64).collect()),
        ))
    }

    /// The outcome of each run so far (None while it goes on).
    fn outcomes(&self) -> Vec<Option<String>> {
        self.episodes
            .iter()
            .map(|e| {
                e.sim
                    .as_ref()
                    .and_then(|s| s.outcome())
                    .and_then(|o| serde_json::to_value(o).ok())
                    .and_then(|v| v.as_str().map(str::to_string))
            })
            .collect()
    }

    /// Each run's seed.
    fn seeds(&self) -> Vec<u64> {
        self.episodes.iter().map(|e| e.seed).collect()
    }

    /// The robot camera's view of run `k`, (200, 320, 3) uint8, when the scenario renders.
    fn camera<'py>(&mut self, py: Python<'py>, k: usize) -> PyResult<Option<Bound<'py, PyAny>>> {
        let Some(sim) = self.episodes.get_mut(k).and_then(|e| e.sim.as_mut()) else {
            return Ok(None);
        };
        crate::camera_array(py, sim)
    }
}
