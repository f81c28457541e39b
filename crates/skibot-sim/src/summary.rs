//! The run summary (`summary.json`) and the gate judge.

use serde::{Deserialize, Serialize};
use skibot_world::GateColor;

use crate::{Scenario, TickRecord};

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// Crossed the finish with every gate passed.
    Finished,
    /// Fell.
    Fell,
    /// Crossed the finish but missed a gate.
    MissedGate,
    /// Left the slope.
    OffCourse,
    /// Still going at the end of `sim.duration_s`.
    Timeout,
    /// The simulation diverged (see `error`).
    Diverged,
    /// Stopped by the user (SIGINT or SIGTERM) at `time_s`.
    Interrupted,
}

/// One gate's result.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GateResult {
    /// Gate index.
    pub index: usize,
    /// Fence colour.
    pub color: GateColor,
    /// Passed on the required side.
    pub passed: bool,
    /// Side of the fence the robot passed: `left` (the robot at larger y) or `right`.
    pub side: std::borrow::Cow<'static, str>,
    /// Distance from the fence's near end to the robot's midpoint, m (negative: through it).
    pub clearance_m: f64,
    /// Time of the crossing, s.
    pub time_s: f64,
    /// Speed at the crossing, m/s.
    pub speed_mps: f64,
}

/// The summary of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Scenario name.
    pub scenario: String,
    /// How the run ended.
    pub outcome: Outcome,
    /// Simulated time, s.
    pub time_s: f64,
    /// Distance skied along the path, m.
    pub distance_m: f64,
    /// Largest speed, m/s.
    pub max_speed_mps: f64,
    /// Speed at the end, m/s.
    pub final_speed_mps: f64,
    /// Smallest true stability index `1 - (cop_dev / b_sr)^2` over the run.
    pub min_stability_index: f64,
    /// Largest true `|y_MSP - y_ZMP| / b_sr` over the run (the centre of pressure of the
    /// contact forces).
    pub max_zmp_deviation_ratio: f64,
    /// Fraction of the time (with both skis loaded or not) that the true centre of pressure was
    /// more than 0.5 b_sr from the MSP (stability index below 0.75).
    pub time_beyond_half_fraction: f64,
    /// Smallest stability index of the controller's model ZMP (eqs. 14-16).
    pub model_min_stability_index: f64,
    /// Largest model ZMP deviation over `b_sr`.
    pub model_max_zmp_deviation_ratio: f64,
    /// Largest model ZMP deviation over `b_sr` for the same leg motion with the torso fixed
    /// upright (the paper's fig. 17 comparison).
    pub fixed_torso_max_zmp_deviation_ratio: f64,
    /// Largest normal force on either ski, N.
    pub max_ski_force_n: f64,
    /// Fraction of ticks in which the margins limited the commanded inclination.
    pub margin_limited_fraction: f64,
    /// Fraction of ticks in which perception had no gate in sight (its target lost); absent
    /// when the radius programme, not navigation, drives the run.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub target_lost_fraction: Option<f64>,
    /// Seed.
    pub seed: u64,
    /// Gates passed on the required side.
    pub gates_passed: usize,
    /// Gates on the course.
    pub gates_total: usize,
    /// Whether this robot can ski the course: its tightest turns at the speeds it will have
    /// (`feasibility::assess`); `None` without gates.
    pub course_feasible: Option<bool>,
    /// Why not, when it cannot.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub course_infeasible_reason: Option<String>,
    /// Time of the quickest line through the gates for this robot (`optimal::optimal_line`), s.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub optimal_time_s: Option<f64>,
    /// This run's time over the optimal line's, when the run finished with every gate passed.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub time_vs_optimal: Option<f64>,
    /// Per-gate results.
    pub gates: Vec<GateResult>,
    /// Control ticks run.
    pub ticks: u64,
    /// Why the run diverged, if it did.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    /// Time the lower level's watchdog held the robot (no fresh command), s.
    #[serde(default)]
    pub watchdog_held_s: f64,
    /// Sensor readings the lower level refused as outside their physical range.
    #[serde(default)]
    pub sensor_rejections: u64,
    /// What the link between the levels did to the commands.
    #[serde(default)]
    pub link: crate::faults::LinkCounts,
    /// What crossed the UDP link to the upper level and what was dropped, when it ran in
    /// another process (`skibot lower`, `run --split`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub udp: Option<skibot_link::LinkCounts>,
    /// Deadline statistics of each level, when the run was held to the wall clock.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub realtime: Option<crate::realtime::RealtimeReport>,
}

/// Accumulates the summary's statistics tick by tick.
#[derive(Debug, Clone)]
pub(crate) struct Tracker {
    max_speed: f64,
    final_speed: f64,
    min_phi: f64,
    max_ratio: f64,
    min_phi_model: f64,
    max_ratio_model: f64,
    max_ratio_fixed: f64,
    beyond_half: u64,
    max_force: f64,
    limited: u64,
    lost: u64,
    ticks: u64,
    prev_x: f64,
    next_gate: usize,
    gates: Vec<GateResult>,
    feasibility: Option<crate::feasibility::Feasibility>,
    optimal_time: Option<f64>,
    pub(crate) error: Option<String>,
}

impl Tracker {
    pub(crate) fn new(
        s: &Scenario,
        terrain: &skibot_world::Terrain,
        optimal_time: Option<f64>,
    ) -> Self {
        Self {
            feasibility: crate::feasibility::assess(s, terrain),
            optimal_time,
            max_speed: s.course.start_speed_mps,
            final_speed: s.course.start_speed_mps,
            min_phi: 1.0,
            max_ratio: 0.0,
            min_phi_model: 1.0,
            max_ratio_model: 0.0,
            max_ratio_fixed: 0.0,
            beyond_half: 0,
            max_force: 0.0,
            limited: 0,
            lost: 0,
            ticks: 0,
            prev_x: s.course.start_x_m,
            next_gate: 0,
            gates: Vec::with_capacity(s.course.gates.len()),
            error: None,
        }
    }

    pub(crate) fn observe(&mut self, r: &TickRecord, s: &Scenario) {
        let tr = &r.truth;
        self.ticks += 1;
        self.max_speed = self.max_speed.max(r.plant.v);
        self.final_speed = r.plant.v;
        if tr.b_sr > 0.0 && tr.normal[0] + tr.normal[1] > 0.0 {
            let ratio = tr.cop_deviation.abs() / tr.b_sr;
            self.max_ratio = self.max_ratio.max(ratio);
            self.min_phi = self.min_phi.min(1.0 - ratio * ratio);
            if ratio > 0.5 {
                self.beyond_half += 1;
            }
        }
        let lo = &r.lower;
        if lo.b_sr > 0.0 {
            let ratio = lo.zmp_deviation.abs() / lo.b_sr;
            self.max_ratio_model = self.max_ratio_model.max(ratio);
            self.min_phi_model = self.min_phi_model.min(lo.stability_index);
            self.max_ratio_fixed = self
                .max_ratio_fixed
                .max(r.detail.zmp_fixed_torso.abs() / lo.b_sr);
        }
        self.max_force = self.max_force.max(tr.normal[0]).max(tr.normal[1]);
        if lo.mode & skibot_msgs::mode::MARGIN_LIMITED != 0 {
            self.limited += 1;
        }
        if r.perception.target.confidence <= 0.0 {
            self.lost += 1;
        }
        // gates: judged when the skier's midpoint crosses the gate's line across the slope
        let x = r.plant.x;
        while let Some(g) = s.course.gates.get(self.next_gate) {
            if !(self.prev_x < g.x_m && x >= g.x_m) {
                break;
            }
            let y = r.plant.y + 0.5 * (tr.point[0][0] + tr.point[1][0]);
            let left_of_fence = y > g.y_m;
            // blue kept on the skier's left: the skier passes on the fence's right (smaller y)
            let blue_on_left = !s.course.flip_sides;
            let must_be_left_of_fence = match g.color {
                GateColor::Blue => !blue_on_left,
                GateColor::Red => blue_on_left,
            };
            let clearance = (y - g.y_m).abs() - 0.5 * s.course.gate_width_m;
            self.gates.push(GateResult {
                index: self.next_gate,
                color: g.color,
                passed: left_of_fence == must_be_left_of_fence && clearance > 0.0,
                side: std::borrow::Cow::Borrowed(if left_of_fence { "left" } else { "right" }),
                clearance_m: clearance,
                time_s: r.t,
                speed_mps: r.plant.v,
            });
            self.next_gate += 1;
        }
        self.prev_x = x;
    }

    pub(crate) fn gates_passed(&self) -> usize {
        self.gates.iter().filter(|g| g.passed).count()
    }

    pub(crate) fn all_gates_passed(&self) -> bool {
        self.gates.iter().all(|g| g.passed)
    }

    pub(crate) fn summary(&self, outcome: Outcome, s: &Scenario, t: f64, distance: f64) -> Summary {
        Summary {
            scenario: s.name.clone(),
            outcome,
            time_s: t,
            distance_m: distance,
            max_speed_mps: self.max_speed,
            final_speed_mps: self.final_speed,
            min_stability_index: self.min_phi,
            max_zmp_deviation_ratio: self.max_ratio,
            time_beyond_half_fraction: self.beyond_half as f64 / self.ticks.max(1) as f64,
            model_min_stability_index: self.min_phi_model,
            model_max_zmp_deviation_ratio: self.max_ratio_model,
            fixed_torso_max_zmp_deviation_ratio: self.max_ratio_fixed,
            max_ski_force_n: self.max_force,
            margin_limited_fraction: self.limited as f64 / self.ticks.max(1) as f64,
            target_lost_fraction: (s.upper == crate::Upper::Navigation)
                .then(|| self.lost as f64 / self.ticks.max(1) as f64),
            seed: s.seed,
            gates_passed: self.gates.iter().filter(|g| g.passed).count(),
            gates_total: s.course.gates.len(),
            course_feasible: self.feasibility.as_ref().map(|f| f.feasible),
            course_infeasible_reason: self
                .feasibility
                .as_ref()
                .filter(|f| !f.feasible)
                .map(|f| f.reason.clone()),
            optimal_time_s: self.optimal_time,
            time_vs_optimal: self
                .optimal_time
                .filter(|_| outcome == Outcome::Finished && self.gates.iter().all(|g| g.passed))
                .map(|o| t / o),
            gates: self.gates.clone(),
            ticks: self.ticks,
            error: self.error.clone(),
            watchdog_held_s: 0.0,
            sensor_rejections: 0,
            link: Default::default(),
            udp: None,
            realtime: None,
        }
    }
}
