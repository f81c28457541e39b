//! Whether this robot can ski a course, and if not, why (the physical feasibility test).
//!
//! From the robot's own model and controller (the design, as its navigation knows it), with the
//! turns of the skis it has (`[mismatch]` applied: they carve wider than its model's by default),
//! per pair of consecutive gates:
//! 1. the speed it will have there: from the start speed, the slope's gain along the line less
//!    snow friction over the line's length and air drag (no turning losses, so the speed is an
//!    upper bound and the test errs on the safe side);
//! 2. the line navigation skis: passing points `navigation.line_clearance_m` beyond each fence's
//!    end (or, where that line is tighter than the robot turns, `min_line_clearance_m`, as
//!    navigation narrows it), joined by two opposite arcs with an edge change between them, run
//!    straight for half the time the path's curvature takes to change sides (the lower level's
//!    slew rate and PD law carrying the inclination through the ski's curvature law, eq. 1);
//! 3. the tightest turn the robot can hold at that speed: its skis' carving radius at the deepest
//!    edging that navigation asks for and that the inclination margins reachable from upright
//!    allow (the controller's own margins, eq. 16 with the torso at its static optimum), and the
//!    radius at which the edges' grip, `contact.lateral_friction` times the normal force, carries
//!    the centrifugal force; where the margins limit it, `feasibility.margins_allowance` (1.1)
//!    times the margins' radius, since at its margins the robot does not hold the turn to the
//!    last degree;
//! 4. from the second gate on, the pair starts up to `0.5 (v^2 / r) (f t)^2` wide of the
//!    previous passing point: the distance the previous turn's acceleration carries the robot
//!    over its lag behind the line, the fraction `f` (`feasibility.lag_fraction`, a half) of the
//!    edge change's time `t`;
//!
//! 5. the robot gets to the finish: along the line's own length (longer than the chord, so
//!    more friction), with no turning losses, it must not stop (the slope's pull short of the
//!    snow's friction and drag) and must reach the finish line within the run's
//!    `sim.duration_s`.
//!
//! A course is feasible when every pair's line fits within those turns and the finish is
//! reached in time; otherwise the first pair that does not fit is named, with the radius it
//! needs against the robot's and what limits it, or why the robot does not get there.

use serde::{Deserialize, Serialize};
use skibot_control::LowLevelController;
use skibot_model::{RobotModel, SkiModel};
use skibot_world::{Gate, Terrain};

use crate::Scenario;

/// The test's allowances (scenario section `[feasibility]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FeasibilityParams {
    /// How much longer than its line (two opposite arcs between passing points) the robot's way
    /// is, where the test reckons whether it stops and when it reaches the finish (1.03: on
    /// tuning seeds the robot's way in plan from the start to the last gate was up to 2.6 %
    /// longer than its lines, median 0.9-1.2 %, on generated courses on 6 and 7 degrees, seeds
    /// 500-529, and up to 0.8 % on the default course, 500-519; docs/model.md, Courses). Near
    /// the slope where the pull barely exceeds the friction, the friction over those extra
    /// metres is what stops the robot.
    pub path_allowance: f64,
    /// The robot's lag behind its line, as a fraction of the edge change's time (0.5): the
    /// next pair starts up to `0.5 (v^2 / r) lag^2` wide of the passing point (point 4). 0.75
    /// calls fewer courses feasible and fewer of them wrongly, 1 called the 12 m row infeasible
    /// when the test reckoned with the model's ski (docs/model.md, Courses).
    pub lag_fraction: f64,
    /// Where the inclination margins, not the ski, limit the robot's turn (at speed), the
    /// turns the test reckons with are this many times the margins' radius (1.1; 1: none).
    /// At its margins the robot lifts a ski on the snow's bumps and does not hold the turn
    /// to the last degree (point 3): on tuning seeds (random conditions 5100-5399, generated
    /// courses on fast snow 500-559) two of the three called-feasible courses missed at 8 m/s
    /// had about 5 % to spare on the margins' radius at a pair (4.7 and 5.4 %), the third 15 %
    /// (docs/model.md, Courses).
    pub margins_allowance: f64,
}

impl Default for FeasibilityParams {
    fn default() -> Self {
        Self {
            path_allowance: 1.03,
            lag_fraction: 0.5,
            margins_allowance: 1.1,
        }
    }
}

impl FeasibilityParams {
    /// Validates every field, naming it under `prefix`.
    pub fn check(&self, prefix: &str, c: &mut skibot_model::Checker) {
        c.within(
            &format!("{prefix}.path_allowance"),
            self.path_allowance,
            1.0,
            3.0,
        );
        c.within(
            &format!("{prefix}.lag_fraction"),
            self.lag_fraction,
            0.0,
            5.0,
        );
        c.within(
            &format!("{prefix}.margins_allowance"),
            self.margins_allowance,
            1.0,
            3.0,
        );
    }
}

/// What limits the robot's tightest turn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum TurnLimit {
    /// The carving ski's radius at the deepest edging navigation asks for.
    Edging,
    /// The inclination margins: deeper edging would take the static ZMP out of the stable region.
    Margins,
    /// The edges' grip on the snow.
    Grip,
}

/// One pair of consecutive gates (or the start and the first gate).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PairFeasibility {
    /// Index of the gate the pair ends at.
    pub gate: usize,
    /// Speed expected at the pair's start, m/s (an upper bound: no turning losses).
    pub speed_mps: f64,
    /// The radius the line between the two passing points needs, m.
    pub needed_radius_m: f64,
    /// The tightest radius the test takes the robot to hold at that speed, with the skis it
    /// has, m: where the margins limit it, `feasibility.margins_allowance` times the margins'
    /// radius.
    pub robot_radius_m: f64,
    /// What limits the robot's radius.
    pub limit: TurnLimit,
    /// Length of the edge change between the two arcs, m.
    pub edge_change_m: f64,
    /// How wide of the previous passing point the pair allows the robot to start, m: the
    /// distance the previous turn's acceleration carries it over its lag behind the line
    /// (`feasibility.lag_fraction` of the edge change's time `t`), `0.5 (v^2 / r) (f t)^2`.
    pub allowance_m: f64,
    /// Length of the line from the previous passing point (two opposite arcs), m.
    pub line_m: f64,
    /// When the robot reaches the gate's passing point as the test reckons it, s from the
    /// start: along its lines from the start, each `feasibility.path_allowance` times as long,
    /// with the friction, drag and slope there and no turning losses.
    pub arrival_s: f64,
    /// Whether the pair can be skied.
    pub feasible: bool,
}

/// The course's feasibility for this robot.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Feasibility {
    /// Every pair can be skied.
    pub feasible: bool,
    /// Why not, in words (empty when feasible).
    pub reason: String,
    /// When the robot reaches the finish line as the test reckons it (see
    /// [`PairFeasibility::arrival_s`]), s; infinite where it stops on the way.
    pub finish_s: f64,
    /// Per pair of gates.
    pub pairs: Vec<PairFeasibility>,
}

/// What running straight along a stretch gives: the speed at its end, the time it takes and
/// how far the robot gets (all of it unless it stops on the way).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Stretch {
    speed: f64,
    time: f64,
    /// How far it got along the snow, of the `way` it was to run, m.
    reached: f64,
    way: f64,
    stopped: bool,
}

/// The speed after `dist` metres along a slope of `slope` (rad) from speed `v0`, with friction
/// coefficient `mu` and drag `k v^2` per unit mass (integrated in 0.5 m steps), the time it
/// takes (each step at its mean speed) and where the robot stops, if it does: where the speed
/// falls to nothing.
fn run_along(v0: f64, dist: f64, slope: f64, mu: f64, k: f64, g: f64) -> Stretch {
    let mut v2 = v0 * v0;
    let steps = (dist / 0.5).ceil().max(1.0) as usize;
    let ds = dist / steps as f64;
    let mut time = 0.0;
    for i in 0..steps {
        let a = g * (slope.sin() - mu * slope.cos()) - k * v2;
        let next = (v2 + 2.0 * a * ds).max(0.0);
        if next <= 0.0 {
            // it stops within this step: from v to 0 at the deceleration a over v^2 / (2 |a|)
            let last = if a < 0.0 { v2 / (-2.0 * a) } else { 0.0 };
            return Stretch {
                speed: 0.0,
                time: f64::INFINITY,
                reached: i as f64 * ds + last.min(ds),
                way: dist,
                stopped: true,
            };
        }
        // exact for a constant acceleration over the step
        let mean = 0.5 * (v2.sqrt() + next.sqrt());
        time += ds / mean;
        v2 = next;
    }
    Stretch {
        speed: v2.sqrt(),
        time,
        reached: dist,
        way: dist,
        stopped: false,
    }
}

/// [`run_along`] over a way `len` metres long in the slope's plan that falls by `drop`: its
/// mean slope `atan(drop / len)` (the same fall over a longer way is a gentler slope), its
/// length on the snow `len / cos(slope)`.
fn run_in_plan(v0: f64, len: f64, drop: f64, mu: f64, k: f64, g: f64) -> Stretch {
    let slope = (drop / len).atan();
    run_along(v0, len / slope.cos(), slope, mu, k, g)
}

/// Lateral reach over `dx` along the course of two opposite arcs of radius `r` joined by a
/// straight edge change of length `lt` at the inflection.
fn lateral_reach(dx: f64, r: f64, lt: f64) -> f64 {
    // the arcs turn by beta each: dx = 2 r sin(beta) + lt cos(beta)
    let x = |b: f64| 2.0 * r * b.sin() + lt * b.cos();
    let y = |b: f64| 2.0 * r * (1.0 - b.cos()) + lt * b.sin();
    if x(0.0) >= dx {
        return 0.0;
    }
    let half_pi = std::f64::consts::FRAC_PI_2;
    if x(half_pi) < dx && (2.0 * r) < dx {
        // even a half turn each way does not use the distance: it reaches everything it needs
        return f64::INFINITY;
    }
    let (mut lo, mut hi) = (0.0, half_pi);
    for _ in 0..60 {
        let m = 0.5 * (lo + hi);
        if x(m) < dx {
            lo = m;
        } else {
            hi = m;
        }
    }
    y(0.5 * (lo + hi))
}

/// One pair tried with one passing point: the result, and what the next pair starts from.
struct PairTry {
    pair: PairFeasibility,
    /// The passing point tried, and the speed expected there (for the turns, and along the
    /// robot's way).
    p: [f64; 2],
    v_end: f64,
    /// How wide of its line the robot may pass this pair's gate, m.
    late_next: f64,
    /// Running the line from the previous passing point, and the allowance on its length.
    run: Stretch,
    allowance: f64,
    /// For the reason: the fence clearance tried, the across distance needed and reached.
    clearance: f64,
    dx: f64,
    dy: f64,
    reach_y: f64,
    /// What the turns reach at the margins' own radius: where navigation narrows its line
    /// (it plans within its turn limits, with no allowance).
    reach_nav: f64,
}

/// What every pair of one course is assessed with: the robot's own model and controller, the
/// scenario's navigation stance and deepest edging, gravity and drag.
struct Assessor<'a> {
    s: &'a Scenario,
    terrain: &'a Terrain,
    model: RobotModel,
    /// The skis the robot has (`[mismatch]` applied): what its turns are.
    ski_as_built: SkiModel,
    controller: LowLevelController,
    lc: f64,
    max_edge: f64,
    g: f64,
    k_drag: f64,
}

impl<'a> Assessor<'a> {
    fn new(s: &'a Scenario, terrain: &'a Terrain) -> Self {
        let model = RobotModel::new(&s.robot, &s.ski, &s.motor);
        let controller = LowLevelController::new(&model, &s.control, 1.0 / s.rates.control_hz);
        let k_drag = 0.5 * s.snow.air_density_kgm3 * s.snow.drag_area_m2 / model.body.total_mass;
        let lc = s.navigation.stance_height_m;
        let max_edge = crate::optimal::deepest_edging(s, &model);
        let (_, ski, _) = s.mismatch.as_built(&s.robot, &s.ski, &s.motor);
        Self {
            s,
            terrain,
            model,
            ski_as_built: SkiModel::new(&ski),
            controller,
            lc,
            max_edge,
            g: s.snow.gravity_mps2,
            k_drag,
        }
    }

    /// The pair from `prev` to gate `gate`'s passing point `clearance` beyond its fence's end,
    /// the robot arriving there up to `late` wide of it (after the first gate); `v` is the speed
    /// at `prev` for the turns (along the chords) and along the robot's way (its lines, with the
    /// allowance).
    fn pair(&self, gate: usize, prev: [f64; 2], v: [f64; 2], clearance: f64, late: f64) -> PairTry {
        let [v, v_way] = v;
        let (s, terrain, model, controller) = (self.s, self.terrain, &self.model, &self.controller);
        let (lc, max_edge, g, k_drag) = (self.lc, self.max_edge, self.g, self.k_drag);
        let c = &s.course;
        let gt = &c.gates[gate];
        let pass = 0.5 * s.navigation.fence_width_m + clearance;
        let p = [gt.x_m, gt.y_m + gt.color.passing_side(c.flip_sides) * pass];
        let (dx, dy) = (p[0] - prev[0], (p[1] - prev[1]).abs() + late);
        // the slope along the pair (the base surface's fall between the two points)
        let h0 = terrain.base_height(prev[0], prev[1]);
        let h1 = terrain.base_height(p[0], p[1]);
        let (mu, drop) = (s.snow.friction, h0 - h1);
        let along = |v: f64, len: f64| run_in_plan(v, len, drop, mu, k_drag, g);
        // the speed for the turns: along the straight chord (the least friction, so the most
        // speed)
        let chord = (dx * dx + (p[1] - prev[1]).powi(2)).sqrt().max(1e-6);
        let slope = (drop / chord).atan();
        let v_end = along(v, chord).speed;
        // whether and when the robot gets there: along the line's own length, two opposite
        // arcs each turning by b = 2 atan(dy / dx) from the fall line's heading and back,
        // dx b / sin(b) (near the slope where the pull barely exceeds the friction, the friction
        // over the longer way is what stops the robot)
        let b = 2.0 * ((p[1] - prev[1]).abs() / dx.max(1e-6)).atan();
        let line = if b > 1e-9 {
            (dx.max(1e-6) * b / b.sin()).max(chord)
        } else {
            chord
        };
        let run = along(v_way, line * s.feasibility.path_allowance);
        let v_turn = v.max(v_end);
        // the robot's tightest turn at that speed, each way, with the skis it has; the worse of
        // the two, since a slalom turns both ways (and the radius its own model of its ski
        // gives there, which navigation plans with)
        let mut best: Option<(f64, TurnLimit, f64)> = None;
        // the band of inclinations reachable from upright at that speed
        let m = controller.margins_at(v_turn, 0.0, lc, 0.0);
        for dir in [1.0f64, -1.0] {
            let deepest = if dir > 0.0 { m[1] } else { -m[0] };
            let (edge, limit) = if deepest < max_edge {
                (deepest.max(0.0), TurnLimit::Margins)
            } else {
                (max_edge, TurnLimit::Edging)
            };
            let (r_carve, r_own) = (self.ski_as_built.radius(edge), model.ski.radius(edge));
            let r_grip = v_turn * v_turn / (s.contact.lateral_friction * g * slope.cos());
            let (r, limit) = if r_grip > r_carve {
                (r_grip, TurnLimit::Grip)
            } else {
                (r_carve, limit)
            };
            if best.is_none_or(|b| r > b.0) {
                best = Some((r, limit, r_own.max(r_grip)));
            }
        }
        let (r_robot, limit, r_own) =
            best.unwrap_or((f64::INFINITY, TurnLimit::Margins, f64::INFINITY));

        // the edge change between the arcs, from one edge to the other: the time the path's
        // curvature takes to change sides, the lower level's slew rate and PD law carrying the
        // inclination through the ski's curvature law (eq. 1); a linear change of the curvature
        // over a length costs across the slope what running straight over half of it does
        let t_change = crate::optimal::edge_change_at(controller, model, v_turn, lc, max_edge);
        let lt = 0.5 * v_turn * t_change;
        // how wide of its line the robot may pass the gate: the distance the turn's
        // acceleration carries it over its lag behind the line, a fraction of the edge change
        let lag = s.feasibility.lag_fraction * t_change;
        let late_next = if r_robot.is_finite() {
            0.5 * v_turn * v_turn / r_robot * lag * lag
        } else {
            0.0
        };
        // where the margins limit the turn, the robot is not taken to hold it to the last
        // degree (point 3)
        let r_fit = if limit == TurnLimit::Margins {
            r_robot * s.feasibility.margins_allowance
        } else {
            r_robot
        };
        let reach = |r: f64| {
            if r.is_finite() {
                lateral_reach(dx, r, lt)
            } else {
                0.0
            }
        };
        let (reach_y, reach_nav) = (reach(r_fit), reach(r_own));
        // the radius the line needs (two arcs, no edge change): dx = 2 r sin(th), th = 2 atan(dy/dx)
        let th = 2.0 * (dy / dx.max(1e-6)).atan();
        let needed = if dy < 1e-9 {
            f64::INFINITY
        } else {
            dx / (2.0 * th.sin().max(1e-9))
        };
        PairTry {
            pair: PairFeasibility {
                gate,
                speed_mps: v_turn,
                needed_radius_m: needed,
                robot_radius_m: r_fit,
                limit,
                edge_change_m: lt,
                allowance_m: late,
                line_m: line,
                arrival_s: run.time,
                feasible: dx > 0.0 && reach_y >= dy && !run.stopped,
            },
            run,
            allowance: s.feasibility.path_allowance,
            p,
            v_end,
            late_next,
            clearance,
            dx,
            dy,
            reach_y,
            reach_nav,
        }
    }
}

impl PairTry {
    /// Why the pair cannot be skied.
    fn reason(&self) -> String {
        let i = self.pair.gate;
        let what = match self.pair.limit {
            TurnLimit::Edging => "the carving radius at navigation's deepest edging",
            TurnLimit::Margins => "the inclination margins",
            TurnLimit::Grip => "the edges' grip",
        };
        if self.dx <= 0.0 {
            format!("gate {i} is not below the one before it")
        } else if self.run.stopped {
            format!(
                "the robot stops about {:.1} m before gate {i}: along its line, taken {} times as long for the way it skis (feasibility.path_allowance), the slope's pull falls short of the snow's friction, even with no turning losses",
                (self.run.way - self.run.reached).max(0.0),
                self.allowance
            )
        } else {
            format!(
                "gate {i}: the line from the previous passing point needs {:.2} m across in {:.1} m at up to {:.1} m/s (passing the fence's end {:.2} m off, starting up to {:.2} m wide); turns of {:.1} m ({what}) with a {:.1} m edge change reach {:.2} m",
                self.dy, self.dx, self.pair.speed_mps, self.clearance, self.pair.allowance_m, self.pair.robot_radius_m, self.pair.edge_change_m, self.reach_y
            )
        }
    }
}

/// Assesses the scenario's course on its terrain (`None` without gates).
pub fn assess(s: &Scenario, terrain: &Terrain) -> Option<Feasibility> {
    let gates: &[Gate] = &s.course.gates;
    if gates.is_empty() {
        return None;
    }
    let assessor = Assessor::new(s, terrain);
    let nav = &s.navigation;
    // where navigation's line passes, by the fence it believes in: at line_clearance_m, or
    // where that line is tighter than the robot turns, as near as min_line_clearance_m
    let (wide, near) = (
        nav.line_clearance_m,
        nav.min_line_clearance_m.min(nav.line_clearance_m),
    );
    let c = &s.course;
    let mut prev = [c.start_x_m, c.start_y_m];
    let mut v = [c.start_speed_mps; 2];
    let mut late = 0.0;
    let mut pairs = Vec::with_capacity(gates.len());
    let mut reason = String::new();
    let mut time = 0.0;
    for i in 0..gates.len() {
        let mut t = assessor.pair(i, prev, v, wide, late);
        // navigation narrows its passing point only where the turns do not fit
        // navigation narrows its passing point only where the line is tighter than its own
        // turn limits (with no allowance)
        if t.reach_nav < t.dy && near < wide {
            t = assessor.pair(i, prev, v, near, late);
        }
        late = t.late_next;
        if !t.pair.feasible && reason.is_empty() {
            reason = t.reason();
        }
        time += t.pair.arrival_s;
        t.pair.arrival_s = time;
        prev = t.p;
        v = [t.v_end, t.run.speed];
        pairs.push(t.pair);
    }
    // on to the finish line, straight down from the last passing point, within the run's time
    let allowance = s.feasibility.path_allowance;
    {
        let end = [c.finish_x_m, prev[1]];
        let dist = (end[0] - prev[0]).max(0.0);
        if dist > 0.0 {
            let fall = terrain.base_height(prev[0], prev[1]) - terrain.base_height(end[0], end[1]);
            let (mu, k, g) = (s.snow.friction, assessor.k_drag, assessor.g);
            let run = run_in_plan(v[1], dist * allowance, fall, mu, k, g);
            if run.stopped && reason.is_empty() {
                reason = format!(
                    "the robot stops about {:.1} m before the finish: straight down, the way taken {allowance} times as long (feasibility.path_allowance), the slope's pull falls short of the snow's friction",
                    (run.way - run.reached).max(0.0)
                );
            }
            time += run.time;
        }
    }
    if reason.is_empty() && time > s.sim.duration_s {
        reason = format!(
            "the finish is {time:.1} s away (along the lines, taken {allowance} times as long for the way the robot skis, feasibility.path_allowance, with no turning losses), beyond the run's sim.duration_s = {:.1} s",
            s.sim.duration_s
        );
    }
    Some(Feasibility {
        feasible: reason.is_empty(),
        finish_s: time,
        reason,
        pairs,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_arcs_reach_what_their_geometry_says() {
        // without an edge change: 2 r (1 - cos b) with 2 r sin b = dx
        let (dx, r) = (12.0f64, 10.0f64);
        let b = (dx / (2.0 * r)).asin();
        let expect = 2.0 * r * (1.0 - b.cos());
        assert!((lateral_reach(dx, r, 0.0) - expect).abs() < 1e-9);
        // an edge change of the whole distance reaches nothing
        assert_eq!(lateral_reach(dx, r, dx), 0.0);
        // and a longer one reaches less
        assert!(lateral_reach(dx, r, 3.0) < expect);
    }

    #[test]
    fn the_speed_grows_down_a_slope_and_settles_at_the_drag_limit() {
        let g = 9.81;
        let speed = |v0: f64, d: f64| run_along(v0, d, 7f64.to_radians(), 0.09, 0.004, g).speed;
        let v = speed(2.0, 60.0);
        assert!(v > 4.0 && v < 8.0, "{v}");
        let terminal =
            ((g * (7f64.to_radians().sin() - 0.09 * 7f64.to_radians().cos())) / 0.004).sqrt();
        let far = speed(2.0, 5000.0);
        assert!((far - terminal).abs() < 1e-3 * terminal);
    }

    #[test]
    fn a_slope_short_of_the_friction_stops_the_robot_where_its_speed_runs_out() {
        let (g, mu) = (9.81, 0.09);
        // tan(5 deg) = 0.087 < 0.09: it slows down; without drag it stops after
        // v0^2 / (2 g (mu cos - sin))
        let slope = 5f64.to_radians();
        let decel = g * (mu * slope.cos() - slope.sin());
        let stop = 4.0 / (2.0 * decel);
        let run = run_along(2.0, 2.0 * stop, slope, mu, 0.0, g);
        assert_eq!(run.speed, 0.0);
        assert!(run.time.is_infinite());
        assert!(
            (run.reached - stop).abs() < 0.5,
            "{} against {stop}",
            run.reached
        );
        // short of that it gets there, in about the time of the constant deceleration
        let half = run_along(2.0, 0.5 * stop, slope, mu, 0.0, g);
        assert!(!half.stopped && run.stopped);
        assert_eq!(half.reached, 0.5 * stop);
        // each step at its mean speed is exact for a constant deceleration
        let v1 = (4.0 - 2.0 * decel * 0.5 * stop).sqrt();
        let expect = (2.0 - v1) / decel;
        assert!(
            (half.time - expect).abs() < 1e-9 * expect,
            "{} against {expect}",
            half.time
        );
        // on 7 degrees it runs on: 60 m in under 60 m / 2 m/s
        let on = run_along(2.0, 60.0, 7f64.to_radians(), mu, 0.004, g);
        assert!(on.reached == 60.0 && on.time < 30.0 && on.time > 60.0 / on.speed);
    }
}
