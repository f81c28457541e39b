//! Whether this robot can ski a course, and if not, why (the physical feasibility test).
//!
//! From the robot's own model (the design, as its navigation knows it), per pair of consecutive
//! gates:
//! 1. the speed it will have there: from the start speed, the slope's gain along the course less
//!    snow friction and air drag (no turning losses, so the speed is an upper bound and the test
//!    errs on the safe side);
//! 2. the line navigation skis: passing points `navigation.line_clearance_m` beyond each fence's
//!    end (or, where that line is tighter than the robot turns, `min_line_clearance_m`, as
//!    navigation narrows it), joined by two opposite arcs with an edge change between them, run
//!    straight for half the time the path's curvature takes to change sides (the lower level's
//!    slew rate and PD law carrying the inclination through the ski's curvature law, eq. 1);
//! 3. the tightest turn the robot can hold at that speed: the carving radius at the deepest
//!    edging that navigation asks for and that the inclination margins reachable from upright
//!    allow (the controller's own margins, eq. 16 with the torso at its static optimum), and the
//!    radius at which the edges' grip, `contact.lateral_friction` times the normal force, carries
//!    the centrifugal force;
//! 4. from the second gate on, the pair starts up to `0.5 (v^2 / r) (t / 2)^2` wide of the
//!    previous passing point: the distance the previous turn's acceleration carries the robot
//!    over its lag behind the line, half the edge change's time `t`.
//!
//! A course is feasible when every pair's line fits within those turns; otherwise the first pair
//! that does not is named, with the radius it needs against the robot's and what limits it.

use serde::Serialize;
use skibot_control::LowLevelController;
use skibot_model::RobotModel;
use skibot_world::{Gate, Terrain};

use crate::Scenario;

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
    /// The tightest radius the robot can hold at that speed, m.
    pub robot_radius_m: f64,
    /// What limits the robot's radius.
    pub limit: TurnLimit,
    /// Length of the edge change between the two arcs, m.
    pub edge_change_m: f64,
    /// How wide of the previous passing point the pair allows the robot to start, m: the
    /// distance the previous turn's acceleration carries it over its lag behind the line
    /// (half the edge change's time), `0.5 (v^2 / r) (t / 2)^2`.
    pub allowance_m: f64,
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
    /// Per pair of gates.
    pub pairs: Vec<PairFeasibility>,
}

/// Speed after `dist` metres along a slope of `slope` (rad) from speed `v0`, with friction
/// coefficient `mu` and drag `k v^2` per unit mass (integrated in 0.5 m steps).
fn speed_after(v0: f64, dist: f64, slope: f64, mu: f64, k: f64, g: f64) -> f64 {
    let mut v2 = v0 * v0;
    let steps = (dist / 0.5).ceil().max(1.0) as usize;
    let ds = dist / steps as f64;
    for _ in 0..steps {
        let a = g * (slope.sin() - mu * slope.cos()) - k * v2;
        v2 = (v2 + 2.0 * a * ds).max(0.0);
    }
    v2.sqrt()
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
    /// The passing point tried, and the speed expected there.
    p: [f64; 2],
    v_end: f64,
    /// How wide of its line the robot may pass this pair's gate, m.
    late_next: f64,
    /// For the reason: the fence clearance tried, the across distance needed and reached.
    clearance: f64,
    dx: f64,
    dy: f64,
    reach_y: f64,
}

/// What every pair of one course is assessed with: the robot's own model and controller, the
/// scenario's navigation stance and deepest edging, gravity and drag.
struct Assessor<'a> {
    s: &'a Scenario,
    terrain: &'a Terrain,
    model: RobotModel,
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
        Self {
            s,
            terrain,
            model,
            controller,
            lc,
            max_edge,
            g: s.snow.gravity_mps2,
            k_drag,
        }
    }

    /// The pair from `prev` (speed `v`) to gate `gate`'s passing point `clearance` beyond its
    /// fence's end, the robot arriving there up to `late` wide of it (after the first gate).
    fn pair(&self, gate: usize, prev: [f64; 2], v: f64, clearance: f64, late: f64) -> PairTry {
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
        let chord = (dx * dx + (p[1] - prev[1]).powi(2)).sqrt().max(1e-6);
        let slope = ((h0 - h1) / chord).clamp(-1.0, 1.0).asin();
        let v_end = speed_after(v, chord, slope, s.snow.friction, k_drag, g);
        let v_turn = v.max(v_end);
        // the robot's tightest turn at that speed, each way; the worse of the two, since a
        // slalom turns both ways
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
            let kappa = model.ski.curvature_abs(edge);
            let r_carve = if kappa > 1e-9 {
                1.0 / kappa
            } else {
                f64::INFINITY
            };
            let r_grip = v_turn * v_turn / (s.contact.lateral_friction * g * slope.cos());
            let (r, limit) = if r_grip > r_carve {
                (r_grip, TurnLimit::Grip)
            } else {
                (r_carve, limit)
            };
            if best.is_none_or(|b| r > b.0) {
                best = Some((r, limit, edge));
            }
        }
        let (r_robot, limit, _) = best.unwrap_or((f64::INFINITY, TurnLimit::Margins, 0.0));
        // the edge change between the arcs, from one edge to the other: the time the path's
        // curvature takes to change sides, the lower level's slew rate and PD law carrying the
        // inclination through the ski's curvature law (eq. 1); a linear change of the curvature
        // over a length costs across the slope what running straight over half of it does
        let t_change = crate::optimal::edge_change_at(controller, model, v_turn, lc, max_edge);
        let lt = 0.5 * v_turn * t_change;
        // how wide of its line the robot may pass the gate: the distance the turn's
        // acceleration carries it over its lag behind the line, half the edge change
        let lag = 0.5 * t_change;
        let late_next = if r_robot.is_finite() {
            0.5 * v_turn * v_turn / r_robot * lag * lag
        } else {
            0.0
        };
        let reach_y = if r_robot.is_finite() {
            lateral_reach(dx, r_robot, lt)
        } else {
            0.0
        };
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
                robot_radius_m: r_robot,
                limit,
                edge_change_m: lt,
                allowance_m: late,
                feasible: dx > 0.0 && reach_y >= dy,
            },
            p,
            v_end,
            late_next,
            clearance,
            dx,
            dy,
            reach_y,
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
    let mut v = c.start_speed_mps;
    let mut late = 0.0;
    let mut pairs = Vec::with_capacity(gates.len());
    let mut reason = String::new();
    for i in 0..gates.len() {
        let mut t = assessor.pair(i, prev, v, wide, late);
        if !t.pair.feasible && near < wide {
            t = assessor.pair(i, prev, v, near, late);
        }
        late = t.late_next;
        if !t.pair.feasible && reason.is_empty() {
            reason = t.reason();
        }
        prev = t.p;
        v = t.v_end;
        pairs.push(t.pair);
    }
    Some(Feasibility {
        feasible: reason.is_empty(),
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
        let v = speed_after(2.0, 60.0, 7f64.to_radians(), 0.09, 0.004, g);
        assert!(v > 4.0 && v < 8.0, "{v}");
        let terminal =
            ((g * (7f64.to_radians().sin() - 0.09 * 7f64.to_radians().cos())) / 0.004).sqrt();
        let far = speed_after(2.0, 5000.0, 7f64.to_radians(), 0.09, 0.004, g);
        assert!((far - terminal).abs() < 1e-3 * terminal);
    }
}
