//! A time-optimal yardstick: the quickest line through the gates for this robot.
//!
//! Dynamic programming over the gates (the approach of quickest-descent slalom studies): at each
//! gate's line across the slope the state is where the line crosses it (from the fence's end
//! outward, `optimal.lateral_step_m` apart) and its heading there (`optimal.heading_step_deg`
//! apart). Consecutive states are joined by biarcs (two circular arcs, with a straight edge change
//! between them of half the time the path's curvature takes to change sides at that speed:
//! the lower level's slew rate and PD law through the ski's curvature law), and
//! each join is skied by a point mass with the robot's mass:
//! `dv/dt = g_t - mu |F| / m - rho Cd A v^2 / (2 m)`, with `g_t` the slope's gravity along the
//! line and `|F| = m sqrt((g cos(slope))^2 + (v^2 kappa)^2)` (friction grows with the turn's load,
//! as in the plant). A join is allowed only where the curvature is within the robot's tightest turn
//! at the speed it has there ([`turn_limits`]: the carving radius at navigation's deepest edging,
//! the margins reachable from upright, the edges' grip). Each state keeps its quickest arrival and
//! the speed of that arrival (a label-setting approximation: a quicker arrival is taken to be the
//! better start for what follows, which holds when the quicker arrival is also the faster one).
//! The last gate is joined to the finish line, crossed along any heading.

use serde::Serialize;
use skibot_control::LowLevelController;
use skibot_model::RobotModel;
use skibot_nav::{biarc_with_edge_change, Biarc, TurnLimits};
use skibot_world::Terrain;

use crate::Scenario;

/// The fastest speed the robot's turn-limit table reaches, m/s (beyond it, its last entry), for
/// navigation and the quickest line alike.
pub const TURN_LIMITS_MAX_MPS: f64 = 40.0;

/// How far apart in speed the turn-limit table gives the edge change's time, m/s.
const EDGE_CHANGE_STEP_MPS: f64 = 1.0;

/// The deepest edging navigation asks for, rad: `navigation.max_edging_deg`, or less where the
/// legs at navigation's stance height reach less.
pub(crate) fn deepest_edging(s: &Scenario, model: &RobotModel) -> f64 {
    s.navigation
        .max_edging_deg
        .to_radians()
        .min(model.max_inclination(s.navigation.stance_height_m))
}

/// The scenario's robot's tightest turn against its speed from 0 to `v_max` m/s, from its own
/// model (the design, as its controllers know it): the carving radius at the deepest edging
/// navigation asks for that the lower level's margins reachable from upright allow at that speed
/// (eq. 16, the torso at its static optimum), and the edges' grip,
/// `contact.lateral_friction` times the load; the lower level's inclination slew rate; and, every
/// `EDGE_CHANGE_STEP_MPS`, the time the path's curvature takes to change sides ([`edge_change_at`]).
/// Navigation plans with it and the quickest line is bounded by it (the feasibility test works
/// out the same limits per pair of gates, with the grip on that pair's slope, but with the turns
/// of the skis as built, `[mismatch]` applied, and reckons where the margins limit the turn with
/// `feasibility.margins_allowance` times their radius).
pub fn turn_limits(s: &Scenario, v_max: f64) -> TurnLimits {
    let model = RobotModel::new(&s.robot, &s.ski, &s.motor);
    let c = LowLevelController::new(&model, &s.control, 1.0 / s.rates.control_hz);
    let lc = s.navigation.stance_height_m;
    let max_edge = deepest_edging(s, &model);
    let g = s.snow.gravity_mps2;
    TurnLimits::tabulate(v_max, 0.25, |v| {
        let m = c.margins_at(v, 0.0, lc, 0.0);
        let deepest = m[1].min(-m[0]).max(0.0).min(max_edge);
        let carve = model.ski.curvature_abs(deepest);
        let grip = if v > 0.1 {
            s.contact.lateral_friction * g / (v * v)
        } else {
            f64::INFINITY
        };
        carve.min(grip)
    })
    .with_slew_rate(s.control.inclination_slew_rate)
    .with_edge_change(EDGE_CHANGE_STEP_MPS, |v| {
        edge_change_at(&c, &model, v, lc, max_edge)
    })
}

/// [`turn_limits`] up to [`TURN_LIMITS_MAX_MPS`], remembered for the process: the table depends
/// only on the robot's own model, its controller and its rate, navigation's stance and deepest
/// edging, the grip and gravity, not on the seed, so the runs of a sweep build it once. The key is those
/// sections of the scenario (as JSON), so any change to them builds it anew.
pub fn turn_limits_remembered(s: &Scenario) -> TurnLimits {
    static MEMO: Memo<TurnLimits> = std::sync::OnceLock::new();
    let key = serde_json::to_string(&(
        &s.robot,
        &s.ski,
        &s.motor,
        &s.control,
        &s.navigation,
        &s.contact,
        s.snow.gravity_mps2,
        s.rates.control_hz,
    ));
    match key {
        Ok(key) => remembered(&MEMO, key, || turn_limits(s, TURN_LIMITS_MAX_MPS)),
        Err(_) => turn_limits(s, TURN_LIMITS_MAX_MPS),
    }
}

/// A process's memo of values by key, each computed once: [`remembered`].
type Memo<T> = std::sync::OnceLock<
    std::sync::Mutex<std::collections::HashMap<String, std::sync::Arc<std::sync::OnceLock<T>>>>,
>;

/// A process's memo of values by key: what `memo` holds for `key`, or `compute`'s, kept (at most
/// [`REMEMBERED`] values, then it starts afresh). Computed once: a thread asking for a key that
/// another is computing waits for that value rather than computing it again (the runs of a
/// sweep start together); a poisoned lock computes it anew.
fn remembered<T: Clone>(memo: &'static Memo<T>, key: String, compute: impl FnOnce() -> T) -> T {
    let memo = memo.get_or_init(Default::default);
    let cell = match memo.lock() {
        Ok(mut m) => {
            if m.len() >= REMEMBERED && !m.contains_key(&key) {
                m.clear();
            }
            m.entry(key).or_default().clone()
        }
        Err(_) => return compute(),
    };
    cell.get_or_init(compute).clone()
}

/// How long the path's curvature takes to change from the tightest turn one way to the other's
/// at speed `v`, s: the lower level's edge change ([`LowLevelController::edge_change_s`])
/// between the deepest edgings either way that navigation asks for and the margins reachable
/// from upright allow, carried through the ski's curvature law (eq. 1).
pub(crate) fn edge_change_at(
    c: &LowLevelController,
    model: &RobotModel,
    v: f64,
    lc: f64,
    max_edge: f64,
) -> f64 {
    let m = c.margins_at(v, 0.0, lc, 0.0);
    let left = m[1].min(max_edge).max(0.0);
    let right = (-m[0]).min(max_edge).max(0.0);
    c.edge_change_s(-right, left, |th| model.ski.curvature(th))
}

/// One point of the quickest line.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
pub struct LinePoint {
    /// Time, s.
    pub t: f64,
    /// Position down the slope, m.
    pub x: f64,
    /// Position across, m.
    pub y: f64,
    /// Speed, m/s.
    pub v: f64,
    /// Curvature, 1/m.
    pub kappa: f64,
}

/// The quickest line through the course.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct OptimalLine {
    /// Time from the start to the finish line, s.
    pub time_s: f64,
    /// Where and when the line crosses each gate's line: `[x, y, heading_rad, speed, t]`.
    pub gates: Vec<[f64; 5]>,
    /// The line, sampled every half metre.
    pub line: Vec<LinePoint>,
}

/// Why there is no optimal line.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum OptimalError {
    /// The course has no gates.
    #[error("the course has no gates")]
    NoGates,
    /// No line through the gates stays within the robot's turns.
    #[error("no line through gate {0} stays within the robot's turns at its speeds")]
    NoLine(usize),
}

/// The physics the point mass skis by.
struct Skier<'a> {
    terrain: &'a Terrain,
    limits: &'a TurnLimits,
    g: f64,
    mu: f64,
    drag: f64,
}

/// Where the point mass is: position, heading, speed and time.
#[derive(Debug, Clone, Copy)]
struct Skiing {
    p: [f64; 2],
    h: f64,
    v: f64,
    t: f64,
}

impl Skier<'_> {
    /// Skis an arc of curvature `k` over `len` from `at`: where it ends, or `None` where the turn
    /// is too tight or the line would turn back up the slope. `sample` receives the points passed.
    fn arc(&self, at: Skiing, k: f64, len: f64, sample: impl FnMut(LinePoint)) -> Option<Skiing> {
        self.arc_within(at, k, len, f64::INFINITY, sample)
    }

    /// [`Skier::arc`], given up (`None`) as soon as its time passes `budget`: time only grows
    /// along a line, so a line that passes it ends later than `budget`.
    fn arc_within(
        &self,
        at: Skiing,
        k: f64,
        len: f64,
        budget: f64,
        mut sample: impl FnMut(LinePoint),
    ) -> Option<Skiing> {
        let steps = ((len / ARC_STEP_M).ceil() as usize).max(1);
        let ds = len / steps as f64;
        let (mut pos, mut head, mut v2, mut t) = (at.p, at.h, at.v * at.v, at.t);
        // the heading's cosine and sine, turned by half a step at a time (to the step's middle,
        // then to its end) rather than evaluated anew
        let (mut c, mut s) = (head.cos(), head.sin());
        let (hc, hs) = ((0.5 * k * ds).cos(), (0.5 * k * ds).sin());
        let turn = |(c, s): (f64, f64)| (c * hc - s * hs, s * hc + c * hs);
        for _ in 0..steps {
            let v_now = v2.sqrt();
            // within the robot's turns, and always down the slope: a line that turns back
            // across a gate's line does not pass it once
            if k.abs() > self.limits.at(v_now) + 1e-9 || c < 0.05 {
                return None;
            }
            let grad = self.terrain.base_gradient(pos[0], pos[1]);
            let rise = grad[0] * c + grad[1] * s;
            let norm = (1.0 + rise * rise).sqrt();
            let g_t = -self.g * rise / norm;
            let g_n = self.g / norm;
            let side = v2 * k;
            let a = g_t - self.mu * g_n.hypot(side) - self.drag * v2;
            // the line is laid out in the horizontal plane; the skier runs along the surface
            let ds_surface = ds * norm;
            let v2_next = (v2 + 2.0 * a * ds_surface).max(1e-4);
            t += 2.0 * ds_surface / (v2.sqrt() + v2_next.sqrt());
            if t > budget {
                return None;
            }
            v2 = v2_next;
            let (mc, ms) = turn((c, s));
            pos = [pos[0] + ds * mc, pos[1] + ds * ms];
            (c, s) = turn((mc, ms));
            head += k * ds;
            sample(LinePoint {
                t,
                x: pos[0],
                y: pos[1],
                v: v2.sqrt(),
                kappa: k,
            });
        }
        Some(Skiing {
            p: pos,
            h: head,
            v: v2.sqrt(),
            t,
        })
    }

    /// Skis the join from `at` to `p1` heading `h1`: two arcs, with the edge change between
    /// opposite ones run straight; where it ends, or `None`. The edge change takes at least
    /// the robot's own time and may take longer (a robot that can change edges quickly may
    /// also change them slowly): the quickest of [`EDGE_CHANGE_STRETCH`] is skied.
    fn join(
        &self,
        at: Skiing,
        p1: [f64; 2],
        h1: f64,
        sample: impl FnMut(LinePoint),
    ) -> Option<Skiing> {
        let (_, stretch) = self.quickest_join(at, p1, h1, f64::INFINITY)?;
        self.join_stretched(at, p1, h1, stretch, f64::INFINITY, sample)
    }

    /// Where the quickest of [`Skier::join`]'s edge changes ends, and its stretch; `None` also
    /// where none ends by `budget` (a bound that leaves the quickest as it is: a join given up
    /// had ended later).
    fn quickest_join(
        &self,
        at: Skiing,
        p1: [f64; 2],
        h1: f64,
        budget: f64,
    ) -> Option<(Skiing, f64)> {
        let mut best: Option<(Skiing, f64)> = None;
        for stretch in EDGE_CHANGE_STRETCH {
            // the next stretch counts only if it ends no later than the best so far
            let within = best.as_ref().map_or(budget, |(b, _)| b.t.min(budget));
            if let Some(e) = self.join_stretched(at, p1, h1, stretch, within, |_| {}) {
                if best.as_ref().is_none_or(|(b, _)| e.t < b.t) {
                    best = Some((e, stretch));
                }
            }
        }
        best
    }

    /// [`Skier::join`] with the edge change `stretch` times the robot's own.
    fn join_stretched(
        &self,
        at: Skiing,
        p1: [f64; 2],
        h1: f64,
        stretch: f64,
        budget: f64,
        mut sample: impl FnMut(LinePoint),
    ) -> Option<Skiing> {
        let kmax = self.limits.max();
        let fits = |b: &Biarc| {
            b.len1.is_finite()
                && b.len2.is_finite()
                && b.len1 + b.len2 <= 500.0
                && b.k1.abs() <= kmax + 1e-9
                && b.k2.abs() <= kmax + 1e-9
        };
        // the sine of the slope where the join starts
        let grad = self.terrain.base_gradient(at.p[0], at.p[1]);
        let fall = grad[0].hypot(grad[1]) / (1.0 + grad[0] * grad[0] + grad[1] * grad[1]).sqrt();
        // the edge change at the speed reached by the junction (bounded by the start's and the
        // slope's gain over the first arc, friction and drag left out), `stretch` times the
        // robot's own
        let (b, straight) = biarc_with_edge_change(at.p, at.h, p1, h1, |b| {
            let v1 = (at.v * at.v + 2.0 * self.g * fall * b.len1).sqrt();
            fits(b).then(|| stretch * 0.5 * v1 * self.limits.edge_change_at(v1))
        })?;
        if !fits(&b) {
            return None;
        }
        let mut now = self.arc_within(at, b.k1, b.len1, budget, &mut sample)?;
        now.p = b.junction;
        now.h = b.junction_heading;
        if straight > 1e-3 {
            now = self.arc_within(now, 0.0, straight, budget, &mut sample)?;
        }
        let end = self.arc_within(now, b.k2, b.len2, budget, &mut sample)?;
        // the shift settled: the line ends at the gate's point
        if (end.p[0] - p1[0]).hypot(end.p[1] - p1[1]) > 0.1 {
            return None;
        }
        Some(end)
    }
}

/// The edge changes tried, in units of the robot's own ([`TurnLimits::edge_change_at`]).
const EDGE_CHANGE_STRETCH: [f64; 2] = [1.0, 2.0];

/// The step a join is skied in, m.
const ARC_STEP_M: f64 = 0.5;

/// Most values a memo of [`optimal_line_remembered`] or [`turn_limits_remembered`] keeps (then it
/// starts afresh).
const REMEMBERED: usize = 64;

/// [`optimal_line`], remembered for the process where the slope is a plane: the line depends on
/// the course, the robot's own model and the plane's slope, not on the seed's noise and bumps,
/// so the runs of a sweep over seeds of one course compute it once. The key is the whole
/// scenario but its seed (as JSON) and the plane's slope, so any other change computes it anew.
pub fn optimal_line_remembered(
    s: &Scenario,
    terrain: &Terrain,
) -> Result<OptimalLine, OptimalError> {
    static MEMO: Memo<Result<OptimalLine, OptimalError>> = std::sync::OnceLock::new();
    let key = terrain.plane_tan_slope().and_then(|tan| {
        let mut unseeded = s.clone();
        unseeded.seed = 0;
        serde_json::to_string(&unseeded)
            .ok()
            .map(|j| format!("{:016x} {j}", tan.to_bits()))
    });
    match key {
        Some(key) => remembered(&MEMO, key, || optimal_line(s, terrain)),
        None => optimal_line(s, terrain),
    }
}

/// The quickest line through the scenario's gates on `terrain`.
pub fn optimal_line(s: &Scenario, terrain: &Terrain) -> Result<OptimalLine, OptimalError> {
    search(s, terrain, true)
}

/// [`optimal_line`], with the search's pruning (`prune`) or without (to test that it changes no
/// line).
fn search(s: &Scenario, terrain: &Terrain, prune: bool) -> Result<OptimalLine, OptimalError> {
    let gates = &s.course.gates;
    if gates.is_empty() {
        return Err(OptimalError::NoGates);
    }
    let model = RobotModel::new(&s.robot, &s.ski, &s.motor);
    let limits = turn_limits_remembered(s);
    let o = &s.optimal;
    let skier = Skier {
        terrain,
        limits: &limits,
        g: s.snow.gravity_mps2,
        mu: s.snow.friction,
        drag: 0.5 * s.snow.air_density_kgm3 * s.snow.drag_area_m2 / model.body.total_mass,
    };
    let c = &s.course;
    // the height lost per metre down the fall line, on a plane slope (for the pruning below)
    let plane_fall = terrain.plane_tan_slope();
    let ny = o.lateral_steps.max(1);
    let nh = 2 * o.heading_steps + 1;
    let hstep = o.heading_step_deg.to_radians();
    let heading = |j: usize| (j as f64 - o.heading_steps as f64) * hstep;
    // per gate: the states' (time, speed, predecessor)
    #[derive(Clone, Copy)]
    struct Label {
        t: f64,
        v: f64,
        from: usize,
    }
    let none = Label {
        t: f64::INFINITY,
        v: 0.0,
        from: usize::MAX,
    };
    let point = |gi: usize, iy: usize| -> [f64; 2] {
        let g = &gates[gi];
        let outward = g.color.passing_side(c.flip_sides);
        let off = 0.5 * c.gate_width_m + o.min_clearance_m + iy as f64 * o.lateral_step_m;
        [g.x_m, g.y_m + outward * off]
    };
    let mut labels: Vec<Vec<Label>> = Vec::with_capacity(gates.len());
    let mut order: Vec<(f64, usize)> = Vec::with_capacity(ny * nh);
    for gi in 0..gates.len() {
        let mut here = vec![none; ny * nh];
        for iy in 0..ny {
            let p1 = point(gi, iy);
            for jh in 0..nh {
                let h1 = heading(jh);
                let best = &mut here[iy * nh + jh];
                if gi == 0 {
                    let p0 = [c.start_x_m, c.start_y_m];
                    let h0 = c.start_heading_deg.to_radians();
                    let at = Skiing {
                        p: p0,
                        h: h0,
                        v: c.start_speed_mps,
                        t: 0.0,
                    };
                    if let Some((e, _)) = skier.quickest_join(at, p1, h1, f64::INFINITY) {
                        *best = Label {
                            t: e.t,
                            v: e.v,
                            from: 0,
                        };
                    }
                } else {
                    // the predecessors in the order of the least time a join from them could
                    // take (the chord at the fastest speed the drop to p1 can give: on a plane a
                    // line that keeps going down the slope is nowhere lower than p1), so that
                    // the quickest is found early and the rest cut off by the bound
                    order.clear();
                    for (k, l) in labels[gi - 1].iter().enumerate() {
                        if !l.t.is_finite() {
                            continue;
                        }
                        let p0 = point(gi - 1, k / nh);
                        let bound = match plane_fall {
                            Some(fall) => {
                                // the slope gives g fall and the friction takes at least
                                // g mu per metre down it (per metre of the way in plan; the
                                // line keeps going down), so nowhere is the speed above
                                // v_top; with room for the steps' own error (each step's pull
                                // is reckoned at its start's heading, its advance at its
                                // middle's: at most (ds / 2) (1 - cos b) of the fall's metres
                                // a join, under half a step), for a join that ends up to 0.1 m
                                // short of the point (its end's check), and no less than the
                                // integration's floor on the speed
                                // (the longest the way down may be for the speed, the
                                // shortest for the time)
                                let (dx_long, dx) = (
                                    (p1[0] - p0[0] + 0.1).max(0.0),
                                    (p1[0] - p0[0] - 0.1).max(0.0),
                                );
                                let g2 = 2.0 * skier.g;
                                let slack = fall.abs() * 0.5 * ARC_STEP_M;
                                let start = (l.v * l.v + g2 * slack).sqrt().max(0.01);
                                let gain = g2 * 1.1 * (fall - skier.mu).max(0.0) * dx_long;
                                let v_top = (start * start + gain).sqrt();
                                let chord = ((p1[0] - p0[0]).hypot(p1[1] - p0[1]) - 0.1).max(0.0);
                                // and at each metre down no faster than the gain so far
                                // allows: dx at least in the time of that steady acceleration
                                let steady = 2.0 * dx / (start + v_top);
                                l.t + (chord / v_top).max(steady)
                            }
                            None => l.t,
                        };
                        order.push((bound, k));
                    }
                    // ties keep the predecessors' order (a stable sort), as a scan in order did
                    order.sort_by(|a, b| a.0.total_cmp(&b.0));
                    for &(bound, k) in &order {
                        // (an equal bound may still tie the best, and a tie goes to the
                        // earlier predecessor)
                        if prune && bound > best.t {
                            break;
                        }
                        let l = labels[gi - 1][k];
                        let at = Skiing {
                            p: point(gi - 1, k / nh),
                            h: heading(k % nh),
                            v: l.v,
                            t: l.t,
                        };
                        // a join that ends later than the best so far cannot replace it
                        let budget = if prune { best.t } else { f64::INFINITY };
                        if let Some((e, _)) = skier.quickest_join(at, p1, h1, budget) {
                            // the earlier predecessor wins a tie, as in a scan in order
                            if e.t < best.t || (e.t == best.t && k < best.from) {
                                *best = Label {
                                    t: e.t,
                                    v: e.v,
                                    from: k,
                                };
                            }
                        }
                    }
                }
            }
        }
        if here.iter().all(|l| !l.t.is_finite()) {
            return Err(OptimalError::NoLine(gi));
        }
        labels.push(here);
    }
    // to the finish line: straight on from the last gate, along the best heading
    let last = gates.len() - 1;
    let mut finish = (f64::INFINITY, 0usize);
    for (k, l) in labels[last].iter().enumerate() {
        if !l.t.is_finite() {
            continue;
        }
        let p0 = point(last, k / nh);
        let h0 = heading(k % nh);
        let len = (c.finish_x_m - p0[0]).max(0.0) / h0.cos().max(0.2);
        let at = Skiing {
            p: p0,
            h: h0,
            v: l.v,
            t: l.t,
        };
        if let Some(e) = skier.arc(at, 0.0, len, |_| {}) {
            if e.t < finish.0 {
                finish = (e.t, k);
            }
        }
    }
    if !finish.0.is_finite() {
        return Err(OptimalError::NoLine(last));
    }
    // back through the predecessors, then the line sampled forward
    let mut chain = vec![finish.1; gates.len()];
    for gi in (1..gates.len()).rev() {
        chain[gi - 1] = labels[gi][chain[gi]].from;
    }
    let mut line = Vec::new();
    let mut out_gates = Vec::with_capacity(gates.len());
    let mut at = Skiing {
        p: [c.start_x_m, c.start_y_m],
        h: c.start_heading_deg.to_radians(),
        v: c.start_speed_mps,
        t: 0.0,
    };
    line.push(LinePoint {
        t: 0.0,
        x: at.p[0],
        y: at.p[1],
        v: at.v,
        kappa: 0.0,
    });
    for (gi, &k) in chain.iter().enumerate() {
        let p1 = point(gi, k / nh);
        let h1 = heading(k % nh);
        let e = skier
            .join(at, p1, h1, |q| line.push(q))
            .ok_or(OptimalError::NoLine(gi))?;
        out_gates.push([p1[0], p1[1], h1, e.v, e.t]);
        at = Skiing { p: p1, h: h1, ..e };
    }
    let len = (c.finish_x_m - at.p[0]).max(0.0) / at.h.cos().max(0.2);
    skier.arc(at, 0.0, len, |q| line.push(q));
    Ok(OptimalLine {
        time_s: finish.0,
        gates: out_gates,
        line,
    })
}

/// Settings of the time-optimal yardstick (scenario section `[optimal]`).
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OptimalParams {
    /// Compute the quickest line for every run, so that its summary gives `optimal_time_s` (true).
    pub enabled: bool,
    /// Closest the line passes a fence's end, m (0.05).
    pub min_clearance_m: f64,
    /// Spacing of the crossing points on a gate's line, m (0.2).
    pub lateral_step_m: f64,
    /// Crossing points per gate, from the closest outward (12: out to 2.25 m beyond the fence).
    pub lateral_steps: usize,
    /// Spacing of the headings at a gate, deg (5).
    pub heading_step_deg: f64,
    /// Headings either side of the fall line at a gate (8: +-40 degrees).
    pub heading_steps: usize,
}

impl Default for OptimalParams {
    fn default() -> Self {
        Self {
            enabled: true,
            min_clearance_m: 0.05,
            lateral_step_m: 0.2,
            lateral_steps: 12,
            heading_step_deg: 5.0,
            heading_steps: 8,
        }
    }
}

impl OptimalParams {
    /// Validates every field, naming it under `prefix`.
    pub fn check(&self, prefix: &str, c: &mut skibot_model::Checker) {
        c.non_negative(
            &format!("{prefix}.min_clearance_m"),
            self.min_clearance_m,
            20.0,
        );
        c.positive(
            &format!("{prefix}.lateral_step_m"),
            self.lateral_step_m,
            20.0,
        );
        c.within(
            &format!("{prefix}.heading_step_deg"),
            self.heading_step_deg,
            0.1,
            45.0,
        );
        // (the search joins every pair of states at consecutive gates: these bounds keep a
        // gate's search under about a second)
        if !(1..=30).contains(&self.lateral_steps) {
            c.fail(
                &format!("{prefix}.lateral_steps"),
                self.lateral_steps,
                "must be 1 to 30",
            );
        }
        if self.heading_steps > 20
            || self.heading_steps as f64 * self.heading_step_deg.max(0.0) >= 90.0
        {
            c.fail(
                &format!("{prefix}.heading_steps"),
                self.heading_steps,
                "must be at most 20, with heading_steps * heading_step_deg below 90 degrees",
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_remembered_value_is_computed_once_when_asked_for_at_once() {
        // two threads ask for one key together (as a sweep's first runs do): one computes it,
        // the other waits for it; another key is computed on its own
        static MEMO: Memo<u32> = std::sync::OnceLock::new();
        let calls = std::sync::atomic::AtomicUsize::new(0);
        let slow = |v: u32| {
            calls.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
            std::thread::sleep(std::time::Duration::from_millis(50));
            v
        };
        let got: Vec<u32> = std::thread::scope(|sc| {
            let a = sc.spawn(|| remembered(&MEMO, "k".into(), || slow(7)));
            let b = sc.spawn(|| remembered(&MEMO, "k".into(), || slow(7)));
            [a, b].into_iter().map(|h| h.join().unwrap_or(0)).collect()
        });
        assert_eq!(got, [7, 7]);
        assert_eq!(calls.load(std::sync::atomic::Ordering::SeqCst), 1);
        assert_eq!(remembered(&MEMO, "k".into(), || slow(8)), 7);
        assert_eq!(remembered(&MEMO, "other".into(), || slow(9)), 9);
        assert_eq!(calls.load(std::sync::atomic::Ordering::SeqCst), 2);
    }

    /// The search's pruning changes no line: the same line to the bit with it and without, on
    /// the paper's course, near the slope where the pull barely exceeds the friction, on a
    /// steep slope and on a generated course.
    #[test]
    fn the_search_prunes_nothing_that_could_win() {
        for toml in [
            "",
            "[terrain]\nslope_deg = 5.4\n",
            "[terrain]\nslope_deg = 10.0\n",
            "seed = 1003\n[course.generator]\n",
        ] {
            let mut s = Scenario::from_toml(toml, "prune").expect("scenario");
            s.resolve();
            let terrain = s
                .validate(std::path::Path::new("."), "prune")
                .expect("valid");
            let with = search(&s, &terrain, true).expect("a line");
            let without = search(&s, &terrain, false).expect("a line");
            let json = |l: &OptimalLine| serde_json::to_string(l).expect("json");
            assert_eq!(json(&with), json(&without), "{toml}");
        }
    }

    /// A join given a budget is the join itself when it ends within it, and none when it does
    /// not: the bound prunes only joins that could not have been the quickest.
    #[test]
    fn a_budget_gives_up_only_the_joins_that_end_later() {
        let s = Scenario::default();
        let terrain = Terrain::plane(7.0, 120.0, 40.0);
        let limits = turn_limits(&s, 12.0);
        let skier = Skier {
            terrain: &terrain,
            limits: &limits,
            g: 9.81,
            mu: s.snow.friction,
            drag: 0.004,
        };
        let mut tried = 0;
        for (dy, h0, h1) in [
            (3.0, 0.0, 0.0),
            (2.0, 0.2, -0.1),
            (4.0, -0.3, 0.3),
            (1.0, 0.1, 0.0),
        ] {
            let at = Skiing {
                p: [15.0, -1.5],
                h: h0,
                v: 3.0,
                t: 4.0,
            };
            let p1 = [30.0, -1.5 + dy];
            let Some((full, stretch)) = skier.quickest_join(at, p1, h1, f64::INFINITY) else {
                continue;
            };
            tried += 1;
            let (within, st) = skier
                .quickest_join(at, p1, h1, full.t)
                .expect("a join that ends at the budget is kept");
            assert_eq!((within.t, within.v, st), (full.t, full.v, stretch));
            assert!(skier.quickest_join(at, p1, h1, full.t - 1e-9).is_none());
        }
        assert!(tried >= 3, "joins to test: {tried}");
    }
}
