//! Navigation, the upper level (paper section 4, figs. 7-9; docs/model.md, Navigation).
//!
//! Reads only what the robot has: the lower level's [`LowerState`], the GPS speed and
//! perception's [`GateObservation`]s. Per 30 Hz step it
//! 1. dead-reckons the robot's position and heading (eqs. 21-23 with the reported curvature and
//!    the GPS speed: the paper's fig. 19 reconstruction);
//! 2. places the gates it sees in that frame and accumulates their position estimates;
//! 3. builds the virtual goal of fig. 9 around the current gate: a circle of radius at least the
//!    smallest radius the margins allow at the current speed, centred on the gate (`basic`) or
//!    shifted along the bisector of the turn angle so that it passes the fence on its required
//!    side (`shifted`); the goal is the tangent point from the robot on the required side;
//! 4. steers toward the goal by the Fajen-Warren dynamics (eq. 24), the gate as obstacle; on the
//!    circle, turns at its radius until the next gate is seen;
//! 5. commands the curvature `kappa = phi_dot / v`, never tighter than the margins allow.

pub mod steering;

use serde::{Deserialize, Serialize};
use skibot_model::bound;
use skibot_model::{Checker, RobotModel};
use skibot_msgs::{FenceColor, GateObservation, LowerCommand, LowerState, Perception};

pub use steering::{wrap, SteeringParams};

/// How navigation chooses its line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Variant {
    /// Fig. 9: the circle centred on the gate, steered to by eq. (24).
    Basic,
    /// Fig. 9 improved: the circle shifted along the bisector of the turn angle, to pass close
    /// to the fence, steered to by eq. (24).
    Shifted,
    /// The line planned through the gates' passing points from their estimates: two opposite
    /// arcs (a biarc) from the robot's pose, predicted over the lower level's lag, to the next
    /// passing point, arriving along the chord of its neighbours; the first arc's curvature is
    /// commanded, within what the margins allow (the default).
    Planned,
}

/// Navigation parameters (scenario section `[navigation]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NavParams {
    /// Steering dynamics, eq. (24).
    pub steering: SteeringParams,
    /// How the line is chosen (`planned`; `basic` and `shifted` are fig. 9's virtual goals).
    pub variant: Variant,
    /// Turn angle assumed when the next gate is not seen yet, deg (30).
    pub default_turn_angle_deg: f64,
    /// Distance kept between the robot and the fence's end when passing it, m (1.3).
    pub clearance_m: f64,
    /// Circle radius as a multiple of the smallest radius the margins allow (1.4).
    pub radius_factor: f64,
    /// Observations of one colour closer than this to a gate's estimate are that gate, m (4).
    pub association_m: f64,
    /// Sightings a gate needs before navigation steers for it (3: a single false detection does
    /// not make a gate).
    pub min_sightings: u32,
    /// Distance reported when the gate is lost (the paper's "maximal distance"), m (25).
    pub lost_distance_m: f64,
    /// Fence width the robot knows, m (0.6).
    pub fence_width_m: f64,
    /// Desired stance height `l_c`, m ([`skibot_model::DEFAULT_STANCE_M`], 0.20).
    pub stance_height_m: f64,
    /// After a gate, the turn also ends once the heading has crossed the fall line by this
    /// fraction of the default turn angle (0.2), so the edge change the lower level needs to
    /// make leaves the robot heading for the next gate.
    pub turn_exit_fraction: f64,
    /// While turning on the circle: curvature per metre off the circle, 1/m^2 (0.05).
    pub circle_gain_distance: f64,
    /// While turning on the circle: curvature per radian of heading off its tangent, 1/m (0.3).
    pub circle_gain_heading: f64,
    /// Deepest edging navigation asks for, deg (10). Eq. (1) gives the carving ski nearly all its
    /// curvature by a few degrees (9 m at 0, 8.8 m at 12, 7.6 m at 32 degrees): deeper edging
    /// buys little turn for a long edge change and a harder load on the stable region.
    pub max_edging_deg: f64,
    /// `planned`: distance kept between the line and the fence's end at a gate, m (0.5).
    pub line_clearance_m: f64,
    /// `planned`: the least distance between the line and the fence's end, m (0.35: the outer
    /// ski 0.2 m from the fence, room for the gate estimate's error; chosen on tuning seeds
    /// among 0.15-0.5 with geometric and vision perception, docs/robustness.md). Where the line
    /// at `line_clearance_m` would ask for turns tighter than the robot's (its margins at its
    /// speed), the passing point moves toward the fence, by steps, down to this.
    pub min_line_clearance_m: f64,
    /// `planned`: the line's curvature is fed forward from the pose predicted this far ahead, s
    /// (0.25) ...
    pub preview_s: f64,
    /// ... plus this many times the time the lower level's slew rate takes to the deepest
    /// edging the margins allow now (1: the lag of an edge change; 0.25 + 0.35 = 0.6 s at
    /// navigation's deepest edging of 10 degrees, shorter at speed, where the margins narrow:
    /// about 0.36 s at 8 m/s on 10 degrees). Chosen on tuning seeds (docs/robustness.md).
    pub preview_edge_change: f64,
    /// `planned`: the robot returns onto the line over the distance it travels in this time, s
    /// (1.0).
    pub lookahead_s: f64,
    /// `planned`: and over at least this distance, m (3).
    pub lookahead_min_m: f64,
    /// `planned`: where the line along the chord would need tighter turns than the robot makes,
    /// headings at the passing point are tried this far apart, deg (3) ...
    pub heading_search_step_deg: f64,
    /// ... this many either side of the chord (8).
    pub heading_search_steps: usize,
    /// `planned`: each gate's line is planned within the turns the robot will have at the speed
    /// it will have there (its speed now and its measured acceleration, over the distance to the
    /// passing points), not only the turns its margins allow now (true).
    pub plan_at_gate_speed: bool,
    /// Time constant of the acceleration measured from the GPS speed, s (2).
    pub acceleration_filter_s: f64,
    /// `planned`: the edge change between a line's opposite arcs is laid into the line as a
    /// straight of this many times half the length the path's curvature takes to change sides
    /// at the speed the robot has there (1: a straight that costs across the slope what the
    /// robot's own edge change does; 0, the default: the arcs meet with no change between them,
    /// the robot's lag left to the preview; on tuning seeds 1 and 0.5 finished fewer runs on
    /// 10 degrees, docs/model.md).
    pub line_edge_change: f64,
    /// `planned`: where the next gate is not seen and one at the spacing so far would be in
    /// sight, one is assumed just beyond perception's range, on the side it would be on (true);
    /// false: none, the line leaving the gate straight on. (Generated courses space their gates
    /// up to 21 m apart, perception sees 20 m.)
    pub gate_beyond_sight: bool,
}

impl Default for NavParams {
    fn default() -> Self {
        Self {
            steering: SteeringParams::default(),
            variant: Variant::Planned,
            default_turn_angle_deg: 30.0,
            clearance_m: 1.3,
            radius_factor: 1.4,
            association_m: 4.0,
            min_sightings: 3,
            lost_distance_m: 25.0,
            fence_width_m: 0.6,
            stance_height_m: skibot_model::DEFAULT_STANCE_M,
            turn_exit_fraction: 0.2,
            circle_gain_distance: 0.05,
            circle_gain_heading: 0.3,
            max_edging_deg: 10.0,
            line_clearance_m: 0.5,
            min_line_clearance_m: 0.35,
            preview_s: 0.25,
            preview_edge_change: 1.0,
            lookahead_s: 1.0,
            lookahead_min_m: 3.0,
            heading_search_step_deg: 3.0,
            heading_search_steps: 8,
            plan_at_gate_speed: true,
            acceleration_filter_s: 2.0,
            line_edge_change: 0.0,
            gate_beyond_sight: true,
        }
    }
}

impl NavParams {
    /// Validates every field, naming it under `prefix`.
    pub fn check(&self, prefix: &str, c: &mut Checker) {
        self.steering.check(&format!("{prefix}.steering"), c);
        c.within(
            &format!("{prefix}.default_turn_angle_deg"),
            self.default_turn_angle_deg,
            0.0,
            170.0,
        );
        c.non_negative(&format!("{prefix}.clearance_m"), self.clearance_m, 20.0);
        c.within(
            &format!("{prefix}.radius_factor"),
            self.radius_factor,
            1.0,
            10.0,
        );
        c.positive(
            &format!("{prefix}.association_m"),
            self.association_m,
            100.0,
        );
        c.positive(
            &format!("{prefix}.lost_distance_m"),
            self.lost_distance_m,
            500.0,
        );
        c.positive(&format!("{prefix}.fence_width_m"), self.fence_width_m, 10.0);
        c.positive(
            &format!("{prefix}.stance_height_m"),
            self.stance_height_m,
            2.0,
        );
        c.within(
            &format!("{prefix}.turn_exit_fraction"),
            self.turn_exit_fraction,
            0.0,
            2.0,
        );
        c.non_negative(
            &format!("{prefix}.circle_gain_distance"),
            self.circle_gain_distance,
            100.0,
        );
        c.non_negative(
            &format!("{prefix}.circle_gain_heading"),
            self.circle_gain_heading,
            100.0,
        );
        c.within(
            &format!("{prefix}.max_edging_deg"),
            self.max_edging_deg,
            1.0,
            89.0,
        );
        c.non_negative(
            &format!("{prefix}.line_clearance_m"),
            self.line_clearance_m,
            20.0,
        );
        c.within(
            &format!("{prefix}.min_line_clearance_m"),
            self.min_line_clearance_m,
            0.0,
            self.line_clearance_m.max(0.0),
        );
        c.within(&format!("{prefix}.preview_s"), self.preview_s, 0.0, 5.0);
        c.within(
            &format!("{prefix}.line_edge_change"),
            self.line_edge_change,
            0.0,
            10.0,
        );
        c.within(
            &format!("{prefix}.preview_edge_change"),
            self.preview_edge_change,
            0.0,
            10.0,
        );
        c.within(
            &format!("{prefix}.lookahead_s"),
            self.lookahead_s,
            0.0,
            10.0,
        );
        c.within(
            &format!("{prefix}.heading_search_step_deg"),
            self.heading_search_step_deg,
            0.1,
            30.0,
        );
        c.count(
            &format!("{prefix}.min_sightings"),
            u64::from(self.min_sightings),
            1,
            1000,
        );
        if self.heading_search_steps > 30 {
            c.fail(
                &format!("{prefix}.heading_search_steps"),
                self.heading_search_steps,
                "must be at most 30",
            );
        }
        c.within(
            &format!("{prefix}.acceleration_filter_s"),
            self.acceleration_filter_s,
            0.01,
            100.0,
        );
        c.within(
            &format!("{prefix}.lookahead_min_m"),
            self.lookahead_min_m,
            0.1,
            50.0,
        );
    }
}

/// The robot's tightest turn against its speed, tabulated from its own model (the curvature it
/// holds at each speed: the carving ski at the deepest edging navigation asks for that the
/// lower level's margins reachable from upright allow, and the edges' grip). Built once, before a
/// run; navigation plans each gate's line with the turns of the speed it will have there, and the
/// quickest-line yardstick uses the same table.
#[derive(Debug, Clone, PartialEq)]
pub struct TurnLimits {
    step: f64,
    kappa: Vec<f64>,
    max: f64,
    /// How fast the lower level changes the inclination, rad/s.
    slew_rate: f64,
    /// How long the path's curvature takes to change sides, s, every `edge_step` m/s.
    edge_change: Vec<f64>,
    edge_step: f64,
}

impl TurnLimits {
    /// The curvature `limit(v)`, 1/m, tabulated every `step` m/s from 0 to at least `v_max`.
    pub fn tabulate(v_max: f64, step: f64, mut limit: impl FnMut(f64) -> f64) -> Self {
        let step = if step.is_finite() && step > 0.0 {
            step
        } else {
            0.25
        };
        let n = (v_max.max(0.0) / step).ceil().min(1e5) as usize + 2;
        let kappa: Vec<f64> = (0..n).map(|i| limit(i as f64 * step).max(0.0)).collect();
        let max = kappa.iter().copied().fold(0.0, f64::max);
        Self {
            step,
            edge_change: vec![0.0; 2],
            edge_step: v_max.max(step),
            kappa,
            max,
            slew_rate: Self::SLEW_RATE,
        }
    }

    /// The same limits with the path's curvature taking `time(v)` seconds to change from one
    /// side's tightest turn to the other's at speed `v` (the lower level's edge change carried
    /// through the ski's curvature law; none until told), tabulated every `step` m/s up to the
    /// limits' own top speed (it changes slowly with speed and costs more to work out).
    pub fn with_edge_change(mut self, step: f64, mut time: impl FnMut(f64) -> f64) -> Self {
        let top = self.step * (self.kappa.len() - 1) as f64;
        let step = if step.is_finite() && step > 0.0 {
            step
        } else {
            self.step
        };
        let n = (top / step).ceil().min(1e5) as usize + 2;
        self.edge_step = step;
        self.edge_change = (0..n)
            .map(|i| {
                let e = time(i as f64 * step);
                if e.is_finite() {
                    e.max(0.0)
                } else {
                    0.0
                }
            })
            .collect();
        self
    }

    /// How long the path's curvature takes to change sides at speed `v`, s (linear between the
    /// table's speeds, the last entry beyond them).
    pub fn edge_change_at(&self, v: f64) -> f64 {
        let x = (v / self.edge_step).max(0.0);
        let i = (x as usize).min(self.edge_change.len() - 2);
        let f = (x - i as f64).min(1.0);
        self.edge_change[i] + f * (self.edge_change[i + 1] - self.edge_change[i])
    }

    /// The lower level's inclination slew rate these limits assume until told
    /// ([`TurnLimits::with_slew_rate`]), rad/s.
    pub const SLEW_RATE: f64 = 0.5;

    /// The same limits with the lower level changing the inclination at `rate` rad/s.
    pub fn with_slew_rate(mut self, rate: f64) -> Self {
        if rate.is_finite() && rate > 0.0 {
            self.slew_rate = rate;
        }
        self
    }

    /// How fast the lower level changes the inclination, rad/s.
    pub fn slew_rate(&self) -> f64 {
        self.slew_rate
    }

    /// The same curvature at every speed (for tests and a robot with no speed limit on its
    /// turns).
    pub fn constant(kappa: f64) -> Self {
        Self::tabulate(0.0, 1.0, |_| kappa)
    }

    /// The largest curvature the robot holds at speed `v`, 1/m (linear between the table's
    /// speeds, the last entry beyond them).
    pub fn at(&self, v: f64) -> f64 {
        let x = (v / self.step).max(0.0);
        let i = (x as usize).min(self.kappa.len() - 2);
        let f = (x - i as f64).min(1.0);
        self.kappa[i] + f * (self.kappa[i + 1] - self.kappa[i])
    }

    /// The largest curvature at any speed, 1/m.
    pub fn max(&self) -> f64 {
        self.max
    }
}

/// A gate as navigation knows it: its accumulated position estimate.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Landmark {
    /// Estimated position down the slope, m.
    pub x: f64,
    /// Estimated position across, m.
    pub y: f64,
    /// Colour.
    pub color: FenceColor,
    /// Observations averaged.
    pub n: u32,
    /// Sum of the observations' weights (inverse squared distance: near views count more).
    pub weight: f64,
    /// The robot has crossed its line.
    pub passed: bool,
}

/// What navigation is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum Mode {
    /// No gate ahead: running down the fall line.
    #[default]
    Free,
    /// Steering toward the virtual goal.
    Approach,
    /// Turning on the circle around the gate.
    Turn,
}

/// Navigation's internals of one step (for logging and figures).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct NavDetail {
    /// Mode.
    pub mode: Mode,
    /// Estimated position and heading `(X, Y, phi)`.
    pub pose: [f64; 3],
    /// Index of the current gate among the landmarks, if any.
    pub gate: Option<usize>,
    /// Virtual goal.
    pub goal: [f64; 2],
    /// Circle centre and radius.
    pub circle: [f64; 3],
    /// Target angle `phi - phi_o` to the current gate (0 when lost, as in the paper), rad.
    pub target_angle: f64,
    /// Distance to the current gate (the maximal distance when lost), m.
    pub gate_distance: f64,
    /// Heading rate asked for, rad/s.
    pub heading_rate: f64,
}

/// The first arc's curvature and the junction of the equal-tangent-length biarc from `p0` with
/// unit tangent `t0` to `p1` with unit tangent `t1`.
fn biarc_first(p0: [f64; 2], t0: [f64; 2], p1: [f64; 2], t1: [f64; 2]) -> (f64, [f64; 2]) {
    let v = [p1[0] - p0[0], p1[1] - p0[1]];
    let vv = v[0] * v[0] + v[1] * v[1];
    let straight = (0.0, [0.5 * (p0[0] + p1[0]), 0.5 * (p0[1] + p1[1])]);
    if vv < 1e-12 {
        return straight;
    }
    let t = [t0[0] + t1[0], t0[1] + t1[1]];
    let vt = v[0] * t[0] + v[1] * t[1];
    let c = 1.0 - (t0[0] * t1[0] + t0[1] * t1[1]);
    // the tangent length d of both arcs: |v - d (t0 + t1)| = 2 d
    let d = if c.abs() < 1e-9 {
        let v0 = v[0] * t0[0] + v[1] * t0[1];
        if v0.abs() < 1e-12 {
            return straight;
        }
        vv / (4.0 * v0)
    } else {
        (-vt + (vt * vt + 2.0 * c * vv).sqrt()) / (2.0 * c)
    };
    // the junction of the two arcs
    let m = [
        0.5 * (p0[0] + d * t0[0] + p1[0] - d * t1[0]),
        0.5 * (p0[1] + d * t0[1] + p1[1] - d * t1[1]),
    ];
    let w = [m[0] - p0[0], m[1] - p0[1]];
    let ww = w[0] * w[0] + w[1] * w[1];
    if ww < 1e-12 {
        return straight;
    }
    (2.0 * (t0[0] * w[1] - t0[1] * w[0]) / ww, m)
}

/// The equal-tangent-length biarc from `p0` heading `h0` to `p1` heading `h1`: two circular arcs
/// meeting tangentially at `junction`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Biarc {
    /// Curvature of the first arc, 1/m (positive left).
    pub k1: f64,
    /// Its length, m.
    pub len1: f64,
    /// Curvature of the second arc, 1/m.
    pub k2: f64,
    /// Its length, m.
    pub len2: f64,
    /// Where the arcs meet.
    pub junction: [f64; 2],
    /// Heading at the junction, rad.
    pub junction_heading: f64,
}

impl Biarc {
    /// The biarc from `p0` heading `h0` to `p1` heading `h1`.
    pub fn new(p0: [f64; 2], h0: f64, p1: [f64; 2], h1: f64) -> Self {
        Self::with_tangents(p0, h0, [h0.cos(), h0.sin()], p1, [h1.cos(), h1.sin()])
    }

    /// [`Biarc::new`] with the end headings' unit tangents `t0` and `t1` given (computed once
    /// where several biarcs share them).
    fn with_tangents(p0: [f64; 2], h0: f64, t0: [f64; 2], p1: [f64; 2], t1: [f64; 2]) -> Self {
        let (k1, m) = biarc_first(p0, t0, p1, t1);
        let arc_len = |a: [f64; 2], b: [f64; 2], k: f64| {
            let c = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
            if k.abs() < 1e-9 {
                c
            } else {
                2.0 * (0.5 * c * k.abs()).min(1.0).asin() / k.abs()
            }
        };
        let len1 = arc_len(p0, m, k1);
        let hm = h0 + k1 * len1;
        let t = [hm.cos(), hm.sin()];
        let w = [p1[0] - m[0], p1[1] - m[1]];
        let ww = w[0] * w[0] + w[1] * w[1];
        let k2 = if ww > 1e-12 {
            2.0 * (t[0] * w[1] - t[1] * w[0]) / ww
        } else {
            0.0
        };
        Self {
            k1,
            len1,
            k2,
            len2: arc_len(m, p1, k2),
            junction: m,
            junction_heading: hm,
        }
    }
}

/// Most passes that settle a biarc's edge-change shift (it settles in a few).
const SHIFT_PASSES: usize = 12;

/// The biarc from `p0` heading `h0` to `p1` heading `h1` with an edge change between opposite
/// arcs laid in as a straight of length `straight(&biarc)` (a linear change of the curvature
/// over a length costs across the slope about what running straight over half of it does):
/// the biarc is aimed short of `p1` by the straight along the junction's heading, until the
/// straight it is aimed by is the one it needs (a few passes). Returns the biarc, which ends
/// short of `p1`, and the straight that joins its junction to its second arc (0 between arcs
/// that turn the same way), or `None` where `straight` gives up on a biarc on the way.
pub fn biarc_with_edge_change(
    p0: [f64; 2],
    h0: f64,
    p1: [f64; 2],
    h1: f64,
    straight: impl Fn(&Biarc) -> Option<f64>,
) -> Option<(Biarc, f64)> {
    let (t0, t1) = ([h0.cos(), h0.sin()], [h1.cos(), h1.sin()]);
    let mut b = Biarc::with_tangents(p0, h0, t0, p1, t1);
    let mut len = 0.0;
    let mut aimed: Option<(f64, f64)> = None;
    for _ in 0..SHIFT_PASSES {
        if !(b.len1.is_finite() && b.len2.is_finite()) {
            break;
        }
        len = if b.k1 * b.k2 < 0.0 {
            straight(&b)?.max(0.0)
        } else {
            0.0
        };
        if len == 0.0 && aimed.is_none() {
            // no edge change laid in: the biarc aimed at `p1` is the one
            return Some((b, 0.0));
        }
        if let Some((s0, h)) = aimed {
            if (len - s0).abs() < 1e-3 && (b.junction_heading - h).abs() < 1e-4 {
                break;
            }
        }
        aimed = Some((len, b.junction_heading));
        let u = [b.junction_heading.cos(), b.junction_heading.sin()];
        b = Biarc::with_tangents(p0, h0, t0, [p1[0] - len * u[0], p1[1] - len * u[1]], t1);
    }
    if b.k1 * b.k2 >= 0.0 {
        len = 0.0;
    }
    Some((b, len))
}

/// A line sampled every [`Polyline::STEP`] metres, in a fixed buffer (no allocation).
#[derive(Debug, Clone)]
struct Polyline {
    pts: [[f64; 2]; Polyline::CAPACITY],
    /// The curvature of the line from each point to the next, 1/m.
    kap: [f64; Polyline::CAPACITY],
    n: usize,
}

impl Default for Polyline {
    fn default() -> Self {
        Self {
            pts: [[0.0; 2]; Polyline::CAPACITY],
            kap: [0.0; Polyline::CAPACITY],
            n: 0,
        }
    }
}

impl Polyline {
    /// Points the line holds: 1 km at [`Polyline::STEP`] (a line from the last gate through
    /// the next two; beyond it the line ends and is followed along its last heading).
    const CAPACITY: usize = 4096;
    const STEP: f64 = 0.25;

    fn clear(&mut self) {
        self.n = 0;
    }

    fn push(&mut self, p: [f64; 2]) {
        if self.n < Self::CAPACITY {
            self.pts[self.n] = p;
            self.kap[self.n] = 0.0;
            self.n += 1;
        }
    }

    /// Appends the arc from `p` heading `h` with curvature `k` and length `len` (without `p`);
    /// returns the heading at its end.
    fn arc(&mut self, p: [f64; 2], h: f64, k: f64, len: f64) -> f64 {
        let steps = ((len / Self::STEP).ceil() as usize).clamp(1, Self::CAPACITY);
        if self.n > 0 {
            self.kap[self.n - 1] = k;
        }
        for i in 1..=steps {
            let s = len * i as f64 / steps as f64;
            let q = if k.abs() < 1e-9 {
                [p[0] + s * h.cos(), p[1] + s * h.sin()]
            } else {
                [
                    p[0] + ((h + k * s).sin() - h.sin()) / k,
                    p[1] - ((h + k * s).cos() - h.cos()) / k,
                ]
            };
            if self.n == Self::CAPACITY {
                break;
            }
            self.push(q);
            if i < steps {
                self.kap[self.n - 1] = k;
            }
        }
        h + k * len
    }

    /// Appends the biarc from `p0` heading `h0` to `p1` heading `h1` (without `p0`).
    fn biarc(&mut self, p0: [f64; 2], h0: f64, p1: [f64; 2], h1: f64) {
        self.biarc_changed((Biarc::new(p0, h0, p1, h1), 0.0), p0, h0);
    }

    /// Appends a biarc from [`biarc_with_edge_change`] that starts at `p0` heading `h0`: its
    /// first arc, the straight, its second arc.
    fn biarc_changed(&mut self, (b, straight): (Biarc, f64), p0: [f64; 2], h0: f64) {
        let hm = self.arc(p0, h0, b.k1, b.len1);
        let mut from = b.junction;
        if straight > 1e-6 {
            self.arc(from, hm, 0.0, straight);
            from = [from[0] + straight * hm.cos(), from[1] + straight * hm.sin()];
        }
        self.arc(from, hm, b.k2, b.len2);
    }

    /// Where `p` stands against the line: the line's heading and curvature at its point nearest
    /// to `p`, and `p`'s distance from the line (positive to the line's left).
    fn track(&self, p: [f64; 2]) -> (f64, f64, f64) {
        if self.n < 2 {
            return (0.0, 0.0, 0.0);
        }
        let mut best = (f64::INFINITY, 0usize, 0.0f64);
        for i in 0..self.n - 1 {
            let (a, b) = (self.pts[i], self.pts[i + 1]);
            let (ux, uy) = (b[0] - a[0], b[1] - a[1]);
            let l2 = (ux * ux + uy * uy).max(1e-12);
            let f = (((p[0] - a[0]) * ux + (p[1] - a[1]) * uy) / l2).clamp(0.0, 1.0);
            let (qx, qy) = (a[0] + f * ux - p[0], a[1] + f * uy - p[1]);
            let d2 = qx * qx + qy * qy;
            if d2 < best.0 {
                best = (d2, i, f);
            }
        }
        let i = best.1;
        let (a, b) = (self.pts[i], self.pts[i + 1]);
        let h = (b[1] - a[1]).atan2(b[0] - a[0]);
        let side = h.cos() * (p[1] - a[1]) - h.sin() * (p[0] - a[0]);
        (h, self.kap[i], side)
    }
}

/// Steps from `line_clearance_m` to `min_line_clearance_m` the planner tries.
const CLEARANCE_STEPS: usize = 4;

/// Largest number of gates navigation remembers.
pub const MAX_LANDMARKS: usize = 32;

/// The navigator: the upper level.
#[derive(Debug, Clone)]
pub struct Navigator {
    p: NavParams,
    flip_sides: bool,
    model: RobotModel,
    x: f64,
    y: f64,
    phi: f64,
    omega: f64,
    last_t: f64,
    landmarks: [Landmark; MAX_LANDMARKS],
    count: usize,
    current: Option<usize>,
    mode: Mode,
    turn_sign: f64,
    turn_radius: f64,
    turn_centre: [f64; 2],
    /// `planned`: the passing point of the last gate passed (the start before the first), and
    /// the line's heading there.
    prev_pass: [f64; 2],
    prev_heading: f64,
    /// `planned`: the current gate, its passing point and the line's heading there.
    aim: Option<(usize, [f64; 2], f64)>,
    /// `planned`: the current gate and the clearance its line keeps (it only narrows while the
    /// gate is ahead, so the line does not jump back and forth).
    aim_clearance: Option<(usize, f64)>,
    /// `planned`: the line, sampled.
    line: Polyline,
    /// How far perception sees gates, m: a gate after the current one that would be within it
    /// and is not seen is taken to be beyond it (`gate_beyond_sight`), or not there.
    sight_m: f64,
    /// Where the finish line is, down the slope (x), m: no gate is assumed beyond it.
    finish_x: f64,
    /// Where across the slope the robot started, m.
    start_y: f64,
    /// The robot's tightest turn against its speed.
    limits: TurnLimits,
    /// The GPS speed last received and when, and the acceleration measured from it, m/s^2.
    gps_last: Option<(f64, f64)>,
    acceleration: f64,
}

fn side(color: FenceColor, flip: bool) -> f64 {
    // +1: the robot passes at larger y than the fence and turns right around it
    color.passing_side(flip)
}

impl Navigator {
    /// A navigator starting from the known start pose; `flip_sides` keeps blue fences on the
    /// skier's right and red on its left (the course's rule); `sight_m` is how far perception
    /// sees gates; `limits` are the robot's tightest turns against its speed.
    pub fn new(
        p: &NavParams,
        model: &RobotModel,
        start: [f64; 2],
        heading: f64,
        flip_sides: bool,
        sight_m: f64,
        limits: TurnLimits,
    ) -> Self {
        Self {
            p: p.clone(),
            flip_sides,
            model: model.clone(),
            x: start[0],
            y: start[1],
            phi: heading,
            omega: 0.0,
            last_t: 0.0,
            landmarks: [Landmark::default(); MAX_LANDMARKS],
            count: 0,
            current: None,
            mode: Mode::Free,
            turn_sign: 0.0,
            turn_radius: 0.0,
            turn_centre: [0.0; 2],
            prev_pass: start,
            prev_heading: heading,
            aim: None,
            aim_clearance: None,
            line: Polyline::default(),
            sight_m,
            finish_x: f64::INFINITY,
            start_y: start[1],
            limits,
            gps_last: None,
            acceleration: 0.0,
        }
    }

    /// The navigator told where the course's finish line is (x down the slope, m): no unseen
    /// gate is assumed beyond it.
    pub fn with_finish(mut self, finish_x: f64) -> Self {
        self.finish_x = finish_x;
        self
    }

    /// The point beside gate `i` that the planned line passes through, `clearance` beyond the
    /// fence's end.
    fn passing_point(&self, i: usize, clearance: f64) -> [f64; 2] {
        let g = &self.landmarks[i];
        let s = side(g.color, self.flip_sides);
        [g.x, g.y + s * (0.5 * self.p.fence_width_m + clearance)]
    }

    /// `planned`: the passing point of gate `ci` at `clearance`, the point after it (the next
    /// gate's at the same clearance, or, unseen, one assumed at the same spacing back on the
    /// previous side, or just beyond sight where that would be seen, before the finish line;
    /// else none, and the line leaves the gate straight on), the heading the line passes it
    /// with, and how tight the line is: its tightest curvature over what the robot holds there
    /// (`kmax[0]` on the way to the passing point, `kmax[1]` after it; within the robot's turns
    /// at 1 or less). The heading is the
    /// chord of its neighbours, or, where the arcs would then be tighter than the robot turns,
    /// the heading nearest to it that keeps them within its turns (the least tight if none does).
    fn pass_at(
        &self,
        prev: [f64; 2],
        ci: usize,
        next: Option<usize>,
        clearance: f64,
        kmax: [f64; 2],
        straights: [f64; 2],
    ) -> ([f64; 2], [f64; 2], f64, f64) {
        let b = self.passing_point(ci, clearance);
        let nxt = match next {
            Some(ni) => self.passing_point(ni, clearance),
            None => {
                // unseen: one at the same spacing back on the previous side, or, where
                // perception would see that from here, just beyond its sight (or none); none
                // past the finish, and then the line leaves straight on
                let phantom = [2.0 * b[0] - prev[0], prev[1]];
                let dy = phantom[1] - self.y;
                let seen_from_here = (phantom[0] - self.x).hypot(dy) < self.sight_m;
                let phantom = if !seen_from_here {
                    Some(phantom)
                } else if self.p.gate_beyond_sight && self.sight_m > dy.abs() {
                    // farther than the spacing so far, where perception would not see it yet
                    let x = self.x + (self.sight_m * self.sight_m - dy * dy).sqrt();
                    Some([x, phantom[1]])
                } else {
                    None
                };
                match phantom {
                    Some(p) if p[0] < self.finish_x => p,
                    _ => [2.0 * b[0] - prev[0], 2.0 * b[1] - prev[1]],
                }
            }
        };
        let chord = (nxt[1] - prev[1]).atan2(nxt[0] - prev[0]);
        let tightest = |h: f64| {
            let biarc = |p0, h0, p1, h1, s: f64| {
                biarc_with_edge_change(p0, h0, p1, h1, |_| Some(s))
                    .map_or_else(|| Biarc::new(p0, h0, p1, h1), |(b, _)| b)
            };
            let a = biarc(prev, self.prev_heading, b, h, straights[0]);
            let c = biarc(b, h, nxt, h, straights[1]);
            (a.k1.abs().max(a.k2.abs()) / kmax[0]).max(c.k1.abs().max(c.k2.abs()) / kmax[1])
        };
        let step = self.p.heading_search_step_deg.to_radians();
        let mut hb = chord;
        let mut best = tightest(chord);
        if best > 1.0 {
            for i in 1..=self.p.heading_search_steps {
                let mut found = false;
                for sgn in [1.0, -1.0] {
                    let h = chord + sgn * i as f64 * step;
                    let k = tightest(h);
                    if k < best {
                        (hb, best) = (h, k);
                    }
                    found |= k <= 1.0;
                }
                if found {
                    break;
                }
            }
        }
        (b, nxt, hb, best)
    }

    /// `planned`: the line through the passing points, followed with the line's own curvature
    /// where the robot will be after the lower level's lag (the feed-forward), corrected for the
    /// robot's heading against the line and its distance from it now (critically damped over
    /// the distance travelled in `lookahead_s`).
    fn planned_curvature(
        &mut self,
        up: &LowerState,
        v: f64,
        cur: Option<usize>,
        next: Option<usize>,
        detail: &mut NavDetail,
    ) -> f64 {
        // the gate left behind hands its passing point (and the line's heading there) on
        if let Some((i, pass, h)) = self.aim {
            if self.landmarks[i].passed {
                self.prev_pass = pass;
                self.prev_heading = h;
                self.aim = None;
            }
        }
        // the pose the robot will have when a new command takes effect
        let tau = self.preview(up);
        let turn = up.curvature * v * tau;
        let mid = self.phi + 0.5 * turn;
        let p0 = [self.x + v * tau * mid.cos(), self.y + v * tau * mid.sin()];
        // the line: from the last passing point, through the current gate's and the next's
        let prev = self.prev_pass;
        self.line.clear();
        self.line.push(prev);
        match cur {
            Some(ci) => {
                let kmax = self.line_limits(up, v, ci, next);
                // the edge changes, at the speed now and at the passing point
                let v_gate = self.speed_at(v, self.distance_to(ci));
                let straights = [self.edge_straight(v), self.edge_straight(v_gate)];
                // the clearance: line_clearance_m, narrowed by steps toward
                // min_line_clearance_m while the line would be tighter than the robot turns
                let widest = match self.aim_clearance {
                    Some((g, c)) if g == ci => c,
                    _ => self.p.line_clearance_m,
                };
                let (lo, hi) = (self.p.min_line_clearance_m.min(widest), widest);
                let (mut c, mut j) = (hi, 0);
                let (mut b, mut nxt, mut hb, mut k) =
                    self.pass_at(prev, ci, next, c, kmax, straights);
                while k > 1.0 && j < CLEARANCE_STEPS && hi - lo >= 1e-9 {
                    j += 1;
                    c = hi - (hi - lo) * j as f64 / CLEARANCE_STEPS as f64;
                    (b, nxt, hb, k) = self.pass_at(prev, ci, next, c, kmax, straights);
                }
                self.aim_clearance = Some((ci, c));
                let ph = self.prev_heading;
                let changed = |p0, h0, p1, h1, s: f64| {
                    biarc_with_edge_change(p0, h0, p1, h1, |_| Some(s))
                        .unwrap_or((Biarc::new(p0, h0, p1, h1), 0.0))
                };
                self.line
                    .biarc_changed(changed(prev, ph, b, hb, straights[0]), prev, ph);
                // (the gate after next unknown, the next is passed as this one is)
                self.line
                    .biarc_changed(changed(b, hb, nxt, hb, straights[1]), b, hb);
                self.aim = Some((ci, b, hb));
                detail.goal = b;
                detail.gate = Some(ci);
            }
            None => {
                // no gate ahead: back onto the course's axis, along the fall line
                let axis = if self.count > 0 {
                    self.landmarks[..self.count]
                        .iter()
                        .map(|l| l.y)
                        .sum::<f64>()
                        / self.count as f64
                } else {
                    prev[1]
                };
                let end = [prev[0].max(p0[0]) + 30.0, axis];
                self.line.biarc(prev, self.prev_heading, end, 0.0);
                detail.goal = end;
            }
        }
        // the line's curvature where the robot will be, and a return onto it over a length
        // scale of the distance travelled in lookahead_s (critically damped)
        let (_, k_line, _) = self.line.track(p0);
        let (h_line, _, off) = self.line.track([self.x, self.y]);
        let l = (v * self.p.lookahead_s).max(self.p.lookahead_min_m);
        k_line + 2.0 / l * wrap(h_line - self.phi) - off / (l * l)
    }

    /// `planned`: the curvature the robot holds on the way to gate `ci`'s passing point and
    /// after it: what its margins allow now (the tighter way), and, with `plan_at_gate_speed`,
    /// no more than its turn limits at the speeds it will have over each stretch (now and at
    /// the passing point; there and at the next), its speed `v` now gaining its measured
    /// acceleration over the distance from where it is.
    fn line_limits(&self, up: &LowerState, v: f64, ci: usize, next: Option<usize>) -> [f64; 2] {
        let now = self
            .max_curvature(up, 1.0)
            .min(self.max_curvature(up, -1.0))
            .max(1e-6);
        if !self.p.plan_at_gate_speed {
            return [now; 2];
        }
        let g = &self.landmarks[ci];
        let d0 = self.distance_to(ci);
        let d1 = match next {
            Some(ni) => {
                let n = &self.landmarks[ni];
                d0 + (n.x - g.x).hypot(n.y - g.y)
            }
            None => d0,
        };
        let (v0, v1) = (self.speed_at(v, d0), self.speed_at(v, d1));
        // the tighter end of each stretch (the table need not fall with speed everywhere)
        let (k, k0, k1) = (self.limits.at(v), self.limits.at(v0), self.limits.at(v1));
        [now.min(k.min(k0)).max(1e-6), now.min(k0.min(k1)).max(1e-6)]
    }

    /// How far gate `i` is from where the robot is, m (not from the preview's pose, which may
    /// be past the gate).
    fn distance_to(&self, i: usize) -> f64 {
        let g = &self.landmarks[i];
        (g.x - self.x).max(0.0).hypot(g.y - self.y)
    }

    /// The speed the robot will have `d` metres on from speed `v`, gaining the acceleration it
    /// measures, m/s.
    fn speed_at(&self, v: f64, d: f64) -> f64 {
        (v * v + 2.0 * self.acceleration * d).max(0.0).sqrt()
    }

    /// `planned`: the straight an edge change is laid into the line as at speed `v`, m
    /// (`line_edge_change` times half the length the path's curvature takes to change sides).
    fn edge_straight(&self, v: f64) -> f64 {
        0.5 * self.p.line_edge_change * v * self.limits.edge_change_at(v)
    }

    /// `planned`: how far ahead the line's curvature is fed forward, s: `preview_s`, and
    /// `preview_edge_change` times the time the lower level's slew rate takes to the deepest
    /// edging it may use now (`max_edging_deg`, or less where the margins on either side are
    /// narrower).
    fn preview(&self, up: &LowerState) -> f64 {
        let edge = self
            .p
            .max_edging_deg
            .to_radians()
            .min(up.margin[1])
            .min(-up.margin[0])
            .max(0.0);
        self.p.preview_s + self.p.preview_edge_change * edge / self.limits.slew_rate()
    }

    /// The dead-reckoned pose `[x, y, heading]`.
    pub fn pose(&self) -> [f64; 3] {
        [self.x, self.y, self.phi]
    }

    /// The gates navigation has estimated so far.
    pub fn landmarks(&self) -> &[Landmark] {
        &self.landmarks[..self.count]
    }

    /// The largest curvature to ask for now, for a left (`sign > 0`) or right turn: what the
    /// carving ski gives at the margins' deepest inclination that way, and no more than at
    /// `max_edging_deg`.
    fn max_curvature(&self, up: &LowerState, sign: f64) -> f64 {
        let th = if sign > 0.0 {
            -up.margin[0]
        } else {
            up.margin[1]
        };
        self.model
            .ski
            .curvature_abs(th.max(0.0).min(self.p.max_edging_deg.to_radians()))
    }

    fn observe(&mut self, o: &GateObservation) {
        let a = self.phi + o.bearing;
        let (gx, gy) = (self.x + o.distance * a.cos(), self.y + o.distance * a.sin());
        // the range estimate's error grows with distance: so does the association gate
        let gate = self.p.association_m + 0.15 * o.distance;
        let near = (0..self.count).find(|&i| {
            let l = &self.landmarks[i];
            l.color == o.color
                && !l.passed
                && ((l.x - gx).powi(2) + (l.y - gy).powi(2)).sqrt() < gate
        });
        let w = 1.0 / (1.0 + o.distance * o.distance);
        match near {
            Some(i) => {
                let l = &mut self.landmarks[i];
                l.n += 1;
                l.weight += w;
                let k = w / l.weight;
                l.x += k * (gx - l.x);
                l.y += k * (gy - l.y);
            }
            None if self.count < MAX_LANDMARKS => {
                self.landmarks[self.count] = Landmark {
                    x: gx,
                    y: gy,
                    color: o.color,
                    n: 1,
                    weight: w,
                    passed: false,
                };
                self.count += 1;
            }
            None => {}
        }
    }

    /// What [`Navigator::contested`] measures against: the tightest radius navigation asks
    /// for, and the line of the gates passed so far (the start's, before the first).
    fn plausibility(&self) -> (f64, f64) {
        let r = 1.0
            / self
                .model
                .ski
                .curvature_abs(self.p.max_edging_deg.to_radians())
                .max(1e-6);
        let passed = self.landmarks[..self.count].iter().filter(|l| l.passed);
        let (sum, n) = passed.fold((0.0, 0usize), |(s, n), l| (s + l.y, n + 1));
        (r, if n > 0 { sum / n as f64 } else { self.start_y })
    }

    /// Whether landmark `i` is not a gate by the course's geometry: another one ahead stands so
    /// close along the slope that the robot could not pass both (less than half the run its
    /// tightest S-turn, `2 sqrt(R dy)`, needs across their distance), and that one lies nearer
    /// the line of the gates passed so far (the start, before the first). A box or a jacket of a
    /// fence's colour beside a gate is dropped so. `r` and `axis` are [`Navigator::plausibility`]'s.
    fn contested(&self, i: usize, r: f64, axis: f64) -> bool {
        let a = &self.landmarks[i];
        let beside = |b: &Landmark| (a.x - b.x).abs() < (r * (a.y - b.y).abs()).sqrt();
        (0..self.count).any(|j| {
            let b = &self.landmarks[j];
            j != i
                && !b.passed
                && b.n >= self.p.min_sightings
                && beside(b)
                && (b.y - axis).abs() < (a.y - axis).abs()
        })
    }

    /// The first gate ahead not yet passed, and the one after it.
    fn ahead(&self) -> (Option<usize>, Option<usize>) {
        let mut first: Option<usize> = None;
        let mut second: Option<usize> = None;
        let (r, axis) = self.plausibility();
        for i in 0..self.count {
            let l = &self.landmarks[i];
            if l.passed || l.n < self.p.min_sightings || self.contested(i, r, axis) {
                continue;
            }
            match first {
                None => first = Some(i),
                Some(f) if l.x < self.landmarks[f].x => {
                    second = first;
                    first = Some(i);
                }
                Some(_) => {
                    if second.is_none_or(|s| l.x < self.landmarks[s].x) {
                        second = Some(i);
                    }
                }
            }
        }
        (first, second)
    }

    /// One navigation step at time `t`.
    pub fn step(
        &mut self,
        t: f64,
        up: &LowerState,
        gps_speed: f64,
        seen: &Perception,
        seq: u32,
    ) -> (LowerCommand, NavDetail) {
        let dt = (t - self.last_t).max(0.0);
        self.last_t = t;
        // 1. dead reckoning (eqs. 21-23) with the GPS's horizontal speed, and the acceleration
        // measured from it (each new speed against the last)
        let v = gps_speed.max(0.1);
        match self.gps_last {
            Some((v_last, t_last)) if gps_speed != v_last && t > t_last => {
                let a = (gps_speed - v_last) / (t - t_last);
                let f = ((t - t_last) / self.p.acceleration_filter_s).min(1.0);
                if a.is_finite() {
                    self.acceleration += f * (a - self.acceleration);
                }
                self.gps_last = Some((gps_speed, t));
            }
            None => self.gps_last = Some((gps_speed, t)),
            _ => {}
        }
        self.phi += up.speed * up.curvature * dt;
        self.x += gps_speed * self.phi.cos() * dt;
        self.y += gps_speed * self.phi.sin() * dt;
        // 2. gates
        for o in seen.seen() {
            self.observe(o);
        }
        for i in 0..self.count {
            if self.x > self.landmarks[i].x {
                self.landmarks[i].passed = true;
            }
        }
        let (cur, next) = self.ahead();
        let mut detail = NavDetail {
            pose: [self.x, self.y, self.phi],
            gate_distance: self.p.lost_distance_m,
            ..Default::default()
        };
        // a gate counts as seen now if perception reported its colour near its estimate
        let sees = |l: &Landmark, nav: &Self| {
            seen.seen().iter().any(|o| {
                let a = nav.phi + o.bearing;
                let (gx, gy) = (nav.x + o.distance * a.cos(), nav.y + o.distance * a.sin());
                o.color == l.color
                    && ((l.x - gx).powi(2) + (l.y - gy).powi(2)).sqrt()
                        < nav.p.association_m + 0.15 * o.distance
            })
        };
        // the turn on the circle lasts until the next gate is seen
        if self.mode == Mode::Turn {
            // the turn on the circle lasts until the next gate is seen; after the last gate,
            // until the heading is back on the fall line
            let passed = self.current.is_none_or(|c| self.landmarks[c].passed);
            let next_seen = match cur {
                Some(c) => Some(c) != self.current || (passed && sees(&self.landmarks[c], self)),
                None => false,
            };
            let back_on_fall_line =
                passed && cur.is_none() && wrap(self.phi) * self.turn_sign >= 0.0;
            let too_far = wrap(self.phi).abs() > 80f64.to_radians()
                && wrap(self.phi).signum() == self.turn_sign;
            if next_seen || back_on_fall_line || too_far {
                self.mode = if cur.is_some() {
                    Mode::Approach
                } else {
                    Mode::Free
                };
            }
        } else {
            self.mode = if cur.is_some() {
                Mode::Approach
            } else {
                Mode::Free
            };
        }
        if self.mode != Mode::Turn {
            self.current = cur;
        }
        let kappa = match (self.mode, self.current) {
            _ if self.p.variant == Variant::Planned => {
                self.mode = if cur.is_some() {
                    Mode::Approach
                } else {
                    Mode::Free
                };
                let k = self.planned_curvature(up, v, cur, next, &mut detail);
                if let Some(ci) = cur {
                    let g = self.landmarks[ci];
                    let (gx, gy) = (g.x - self.x, g.y - self.y);
                    detail.gate_distance = (gx * gx + gy * gy).sqrt();
                    detail.target_angle = if sees(&g, self) {
                        wrap(self.phi - gy.atan2(gx))
                    } else {
                        0.0
                    };
                }
                k
            }
            (Mode::Turn, _) => {
                // the turn at the circle's radius, held on the circle: curvature feed-forward
                // plus corrections for the distance from it and the heading against its tangent
                let [cx, cy] = self.turn_centre;
                let (dx, dy) = (self.x - cx, self.y - cy);
                let d = (dx * dx + dy * dy).sqrt();
                let along = dy.atan2(dx) + self.turn_sign * std::f64::consts::FRAC_PI_2;
                detail.circle = [cx, cy, self.turn_radius];
                self.turn_sign / self.turn_radius
                    + self.turn_sign * self.p.circle_gain_distance * (d - self.turn_radius)
                    - self.p.circle_gain_heading * wrap(self.phi - along)
            }
            (Mode::Approach, Some(ci)) => {
                let g = self.landmarks[ci];
                let s = side(g.color, self.flip_sides);
                // the turn around the gate goes the other way from the side it is passed on
                let turn = -s;
                let r = self.p.radius_factor / self.max_curvature(up, turn).max(1e-3);
                let inward = {
                    let (ix, iy) = (g.x - self.x, g.y - self.y);
                    let il = (ix * ix + iy * iy).sqrt().max(1e-6);
                    let (ix, iy) = (ix / il, iy / il);
                    let (ox, oy) = match next {
                        Some(ni) => {
                            let n = self.landmarks[ni];
                            let (ox, oy) = (n.x - g.x, n.y - g.y);
                            let ol = (ox * ox + oy * oy).sqrt().max(1e-6);
                            (ox / ol, oy / ol)
                        }
                        None => {
                            let a =
                                iy.atan2(ix) + turn * self.p.default_turn_angle_deg.to_radians();
                            (a.cos(), a.sin())
                        }
                    };
                    let (bx, by) = (ox - ix, oy - iy);
                    let bl = (bx * bx + by * by).sqrt();
                    if bl > 1e-6 {
                        (bx / bl, by / bl)
                    } else {
                        (-turn * iy, turn * ix)
                    }
                };
                let shift = match self.p.variant {
                    Variant::Basic => 0.0,
                    Variant::Shifted | Variant::Planned => {
                        (r - 0.5 * self.p.fence_width_m - self.p.clearance_m).max(0.0)
                    }
                };
                let (cx, cy) = (g.x + shift * inward.0, g.y + shift * inward.1);
                detail.circle = [cx, cy, r];
                let (dx, dy) = (cx - self.x, cy - self.y);
                let d = (dx * dx + dy * dy).sqrt();
                // the gate as obstacle and the paper's target angle
                let (gx, gy) = (g.x - self.x, g.y - self.y);
                let d_o = (gx * gx + gy * gy).sqrt();
                let phi_o = gy.atan2(gx);
                detail.gate = Some(ci);
                detail.gate_distance = d_o;
                detail.target_angle = if sees(&g, self) {
                    wrap(self.phi - phi_o)
                } else {
                    0.0
                };
                if d <= r * 1.03 {
                    // the robot touches the circle: the turn begins (fig. 9)
                    self.mode = Mode::Turn;
                    self.turn_sign = turn;
                    self.turn_radius = r;
                    self.turn_centre = [cx, cy];
                    self.current = Some(ci);
                    turn / r
                } else {
                    // outside: the tangent point on the required side; inside: the point of the
                    // circle beside the fence
                    let (goal, a, reach) = if d > r {
                        let beta = (r / d).asin();
                        let a = dy.atan2(dx) - turn * beta;
                        let reach = (d * d - r * r).max(0.0).sqrt();
                        (
                            [self.x + reach * a.cos(), self.y + reach * a.sin()],
                            a,
                            reach,
                        )
                    } else {
                        let (ux, uy) = (g.x - cx, g.y - cy);
                        let ul = (ux * ux + uy * uy).sqrt().max(1e-6);
                        let p = [cx + r * ux / ul, cy + r * uy / ul];
                        let (px, py) = (p[0] - self.x, p[1] - self.y);
                        (p, py.atan2(px), (px * px + py * py).sqrt())
                    };
                    detail.goal = goal;
                    let acc = self.p.steering.acceleration(
                        self.phi,
                        self.omega,
                        (a, reach),
                        &[(phi_o, d_o)],
                    );
                    self.omega += acc * dt;
                    self.omega / v
                }
            }
            _ => {
                // no gate ahead: back to the fall line
                let acc = self.p.steering.acceleration(
                    self.phi,
                    self.omega,
                    (0.0, self.p.lost_distance_m),
                    &[],
                );
                self.omega += acc * dt;
                self.omega / v
            }
        };
        // never tighter than the margins allow
        let kmax = self.max_curvature(up, kappa.signum());
        let kappa = bound(kappa, -kmax, kmax);
        self.omega = kappa * v;
        detail.mode = self.mode;
        detail.heading_rate = self.omega;
        let cmd = LowerCommand {
            t,
            seq,
            curvature: kappa,
            stance_height: self.p.stance_height_m,
        };
        (cmd, detail)
    }
}

#[cfg(test)]
mod biarc_tests {
    use super::{biarc_with_edge_change, Biarc, Polyline};

    fn biarc_first_curvature(p0: [f64; 2], h0: f64, p1: [f64; 2], h1: f64) -> f64 {
        Biarc::new(p0, h0, p1, h1).k1
    }

    #[test]
    fn a_biarc_between_parallel_apexes_is_two_opposite_arcs() {
        // from apex to apex, both along x: arcs of radius dx / (2 sin th), th = 2 atan(dy/dx)
        let (dx, dy) = (12.0f64, 3.6f64);
        let th = 2.0 * (dy / dx).atan();
        let r = dx / (2.0 * th.sin());
        let k = biarc_first_curvature([0.0, 0.0], 0.0, [dx, dy], 0.0);
        assert!((k - 1.0 / r).abs() < 1e-9, "{k} vs {}", 1.0 / r);
        let k = biarc_first_curvature([0.0, 0.0], 0.0, [dx, -dy], 0.0);
        assert!((k + 1.0 / r).abs() < 1e-9);
    }

    #[test]
    fn an_edge_change_laid_into_a_biarc_ends_at_its_point() {
        // two opposite arcs between parallel apexes, with a 3 m straight between them
        let (p0, p1) = ([0.0, 0.0], [15.0, 3.0]);
        let (b, straight) =
            biarc_with_edge_change(p0, 0.0, p1, 0.0, |_| Some(3.0)).expect("a biarc");
        assert!((straight - 3.0).abs() < 1e-12);
        assert!(b.k1 * b.k2 < 0.0);
        let mut line = Polyline::default();
        line.push(p0);
        line.biarc_changed((b, straight), p0, 0.0);
        let end = line.pts[line.n - 1];
        assert!((end[0] - p1[0]).hypot(end[1] - p1[1]) < 1e-3, "{end:?}");
        // the straight makes the arcs tighter than without it
        let plain = Biarc::new(p0, 0.0, p1, 0.0);
        assert!(b.k1.abs() > plain.k1.abs());
        // arcs that turn the same way have no edge change between them
        let (_, none) =
            biarc_with_edge_change(p0, 0.0, [10.0, 4.0], 0.8, |_| Some(3.0)).expect("a biarc");
        assert_eq!(none, 0.0);
        // and a straight that gives up gives no biarc
        assert!(biarc_with_edge_change(p0, 0.0, p1, 0.0, |_| None).is_none());
    }

    #[test]
    fn a_biarc_along_one_circle_is_that_circle() {
        // a quarter of a 10 m circle to the left: both arcs are the circle
        let r = 10.0f64;
        let a = 0.5f64;
        let p1 = [r * a.sin(), r * (1.0 - a.cos())];
        let k = biarc_first_curvature([0.0, 0.0], 0.0, p1, a);
        assert!((k - 1.0 / r).abs() < 1e-9, "{k}");
        // straight ahead is straight
        assert!(
            biarc_first_curvature(
                [0.0, 0.0],
                0.3,
                [3.0 * 0.3f64.cos(), 3.0 * 0.3f64.sin()],
                0.3
            )
            .abs()
                < 1e-9
        );
    }
}

#[cfg(test)]
mod last_gate_tests {
    use super::*;
    use skibot_model::{MotorParams, RobotParams, SkiParams};

    /// A navigator that knows one red gate at (12, 1.5), placed at `at`.
    fn navigator(at: [f64; 2], sight_m: f64) -> Navigator {
        let m = RobotModel::new(
            &RobotParams::default(),
            &SkiParams::default(),
            &MotorParams::default(),
        );
        let mut n = Navigator::new(
            &NavParams::default(),
            &m,
            [0.0, 0.0],
            0.0,
            false,
            sight_m,
            TurnLimits::constant(0.1),
        );
        n.landmarks[0] = Landmark {
            x: 12.0,
            y: 1.5,
            color: FenceColor::Red,
            n: 10,
            weight: 1.0,
            passed: false,
        };
        n.count = 1;
        (n.x, n.y) = (at[0], at[1]);
        n
    }

    #[test]
    fn the_line_is_planned_with_the_turns_of_the_speed_the_robot_will_have_there() {
        // turns of 10 m up to 5 m/s, of 50 m from 6 m/s on
        let mut n = navigator([0.0, 0.0], 20.0);
        n.limits = TurnLimits::tabulate(20.0, 0.25, |v| if v < 5.0 { 0.1 } else { 0.02 });
        let up = LowerState {
            margin: [-0.3, 0.3],
            ..Default::default()
        };
        let now = n.max_curvature(&up, 1.0).min(n.max_curvature(&up, -1.0));
        assert!(now > 0.1, "the margins allow more than the table: {now}");
        // at 4 m/s with no acceleration, the table's 10 m turns all the way
        assert_eq!(n.line_limits(&up, 4.0, 0, None), [0.1; 2]);
        // gaining 1 m/s^2 over the 12 m to the gate, it arrives at 6.3 m/s: 50 m turns
        n.acceleration = 1.0;
        assert_eq!(n.line_limits(&up, 4.0, 0, None), [0.02; 2]);
        // from 4 m before it, 4.9 m/s at the gate: the table between its two values there
        (n.x, n.y) = (8.0, 1.5);
        let k = n.line_limits(&up, 4.0, 0, None);
        (n.x, n.y) = (0.0, 0.0);
        assert!(k[0] < 0.1 && k[0] > 0.02, "{k:?}");
        // slowing down, the speed now bounds it
        n.acceleration = -1.0;
        assert_eq!(n.line_limits(&up, 4.0, 0, None), [0.1; 2]);
        // and without the option, only the margins now count
        n.acceleration = 1.0;
        n.p.plan_at_gate_speed = false;
        assert_eq!(n.line_limits(&up, 4.0, 0, None), [now; 2]);
    }

    #[test]
    fn the_preview_is_the_lag_of_an_edge_change_at_the_margins_now() {
        let mut n = navigator([0.0, 0.0], 20.0);
        n.limits = TurnLimits::constant(0.1).with_slew_rate(0.5);
        let at = |n: &Navigator, m: [f64; 2]| {
            n.preview(&LowerState {
                margin: m,
                ..Default::default()
            })
        };
        // wide margins: the deepest edging navigation asks for, 10 degrees at 0.5 rad/s
        let full = 0.25 + 10f64.to_radians() / 0.5;
        assert!((at(&n, [-0.5, 0.5]) - full).abs() < 1e-12);
        // narrow ones at speed, the narrower side: 0.05 rad
        assert!((at(&n, [-0.05, 0.3]) - 0.35).abs() < 1e-12);
        assert!((at(&n, [-0.3, 0.05]) - 0.35).abs() < 1e-12);
        // a band that leaves upright out: no edge change to wait for
        assert!((at(&n, [0.1, 0.3]) - 0.25).abs() < 1e-12);
        // a quicker lower level, a shorter lag
        n.limits = TurnLimits::constant(0.1).with_slew_rate(1.0);
        assert!((at(&n, [-0.5, 0.5]) - (0.25 + 10f64.to_radians())).abs() < 1e-12);
    }

    #[test]
    fn the_acceleration_is_measured_from_the_gps_speed() {
        let mut n = navigator([0.0, 0.0], 20.0);
        n.p.acceleration_filter_s = 0.5;
        let up = LowerState::default();
        let seen = Perception::nothing(0.0, 20.0);
        // 0.5 m/s^2, new speeds at 4 Hz, the navigator stepping at 30 Hz (so a new speed is
        // seen 0 to 33 ms late, and each difference over 0.23 or 0.27 s)
        for i in 0..90 {
            let t = i as f64 / 30.0;
            let gps = 2.0 + 0.5 * (t * 4.0).floor() / 4.0;
            n.step(t, &up, gps, &seen, 0);
        }
        assert!((n.acceleration - 0.5).abs() < 0.05, "{}", n.acceleration);
    }

    #[test]
    fn a_gate_after_the_last_is_assumed_where_perception_would_not_see_it_and_not_past_the_finish()
    {
        // far from the gate, the one after it could be out of sight: assumed 12 m on, back on
        // the start's side, so the line passes the gate along the fall line
        let far = navigator([0.0, 0.0], 20.0);
        let (b, nxt, h, _) = far.pass_at([0.0, 0.0], 0, None, 0.5, [1.0; 2], [0.0; 2]);
        assert!(b[1] > 1.5, "passed on the red fence's left: {b:?}");
        assert_eq!(nxt, [24.0, 0.0]);
        assert!(h.abs() < 1e-9, "{h}");
        // near it, that gate would be in sight and is not there: one is assumed where
        // perception would not see it yet, 20 m from the robot, on the same side
        let near = navigator([8.0, 1.0], 20.0);
        let (_, nxt, h, _) = near.pass_at([0.0, 0.0], 0, None, 0.5, [1.0; 2], [0.0; 2]);
        assert!(
            (nxt[0] - (8.0 + (400.0f64 - 1.0).sqrt())).abs() < 1e-9,
            "{nxt:?}"
        );
        assert_eq!(nxt[1], 0.0);
        assert!(h.abs() < 1e-9, "{h}");
        // unless that is past the finish line, or the option is off: none, and the line
        // leaves the gate straight on
        let straight_on = |n: &Navigator| {
            let (b, nxt, h, _) = n.pass_at([0.0, 0.0], 0, None, 0.5, [1.0; 2], [0.0; 2]);
            (nxt[1] - 2.0 * b[1]).abs() < 1e-9 && (h - b[1].atan2(b[0])).abs() < 1e-9
        };
        assert!(straight_on(&navigator([8.0, 1.0], 20.0).with_finish(27.0)));
        assert!(!straight_on(&navigator([8.0, 1.0], 20.0).with_finish(28.0)));
        let mut off = navigator([8.0, 1.0], 20.0);
        off.p.gate_beyond_sight = false;
        assert!(straight_on(&off));
        // and from far, no gate past the finish either
        assert!(straight_on(&navigator([0.0, 0.0], 20.0).with_finish(20.0)));
        assert!(!straight_on(&navigator([0.0, 0.0], 20.0).with_finish(25.0)));
        // with a short sight, the same pose assumes one at the spacing so far
        let short = navigator([8.0, 1.0], 5.0);
        assert_eq!(
            short
                .pass_at([0.0, 0.0], 0, None, 0.5, [1.0; 2], [0.0; 2])
                .1,
            [24.0, 0.0]
        );
    }

    #[test]
    fn a_landmark_the_robot_could_not_pass_beside_a_gate_is_not_taken_for_one() {
        let mark = |x: f64, y: f64, color: FenceColor| Landmark {
            x,
            y,
            color,
            n: 10,
            weight: 1.0,
            passed: false,
        };
        let mut n = navigator([0.0, 0.0], 20.0);
        // a red box 6.6 m across from the first blue gate, at nearly its distance down the slope
        n.landmarks[0] = mark(14.4, -1.3, FenceColor::Blue);
        n.landmarks[1] = mark(14.3, 5.3, FenceColor::Red);
        n.landmarks[2] = mark(29.0, 1.5, FenceColor::Red);
        n.count = 3;
        let (r, axis) = n.plausibility();
        assert!(n.contested(1, r, axis) && !n.contested(0, r, axis) && !n.contested(2, r, axis));
        assert_eq!(n.ahead(), (Some(0), Some(2)));
        // gates 12 m apart 3 m across, as a tight slalom has them, are both gates
        n.landmarks[1] = mark(26.4, 1.7, FenceColor::Red);
        n.count = 2;
        let (r, axis) = n.plausibility();
        assert!(!n.contested(0, r, axis) && !n.contested(1, r, axis));
        assert_eq!(n.ahead(), (Some(0), Some(1)));
    }
}
