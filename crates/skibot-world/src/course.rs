//! The course: start, finish and race gates (docs/model.md, Courses).

use serde::{Deserialize, Serialize};
use skibot_model::Checker;

use crate::terrain::Terrain;

/// Colour of a gate's fence. A blue fence is kept on the skier's left, a red on its right
/// (flip with [`CourseParams::flip_sides`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum GateColor {
    /// Blue fence.
    Blue,
    /// Red fence.
    Red,
}

impl GateColor {
    /// Which side of the fence the skier passes: +1 at larger `y` than the fence, -1 at smaller
    /// (blue kept on the skier's left passes on the fence's right; `flip_sides` swaps them).
    pub fn passing_side(self, flip_sides: bool) -> f64 {
        match (self, flip_sides) {
            (GateColor::Blue, false) | (GateColor::Red, true) => -1.0,
            _ => 1.0,
        }
    }
}

/// One gate: a fence panel standing on the snow, facing uphill.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Gate {
    /// Position down the slope, m.
    pub x_m: f64,
    /// Position across the slope, m.
    pub y_m: f64,
    /// Fence colour.
    pub color: GateColor,
}

/// A seeded generator of robot-scale slalom courses after the FIS rules: alternating colours,
/// gates alternately either side of the fall line, spacing and offsets scaled to what the robot
/// can turn (scenario section `[course.generator]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CourseGenerator {
    /// Number of gates (6).
    pub gates: usize,
    /// Distance between consecutive gates along the fall line, `[min, max]` m (11, 21: the
    /// robot can ski some of these courses and not others; each run's summary says which).
    pub spacing_m: [f64; 2],
    /// Offset of a gate from the fall line, `[min, max]` m (0.8, 2.2).
    pub offset_m: [f64; 2],
    /// The first gate's distance below the start, m (10).
    pub first_m: f64,
}

impl Default for CourseGenerator {
    fn default() -> Self {
        Self {
            gates: 6,
            spacing_m: [11.0, 21.0],
            offset_m: [0.8, 2.2],
            first_m: 10.0,
        }
    }
}

/// A small deterministic generator (splitmix64), so courses do not depend on a crate's stream.
struct SplitMix(u64);
impl SplitMix {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
}

impl CourseGenerator {
    /// Validates every field, naming it under `prefix`.
    pub fn check(&self, prefix: &str, c: &mut Checker) {
        if !(1..=100).contains(&self.gates) {
            c.fail(
                &format!("{prefix}.gates"),
                self.gates,
                "must be between 1 and 100",
            );
        }
        for (n, r) in [("spacing_m", self.spacing_m), ("offset_m", self.offset_m)] {
            for (i, v) in r.iter().enumerate() {
                c.non_negative(&format!("{prefix}.{n}[{i}]"), *v, 1000.0);
            }
            if r[0] > r[1] {
                c.fail(
                    &format!("{prefix}.{n}"),
                    format!("{r:?}"),
                    "must be [min, max] with min <= max",
                );
            }
        }
        c.positive(&format!("{prefix}.spacing_m[0]"), self.spacing_m[0], 1000.0);
        c.positive(&format!("{prefix}.first_m"), self.first_m, 2e4);
    }

    /// The gates for `seed`, starting below `start_x`, with blue fences on the right of the fall
    /// line (kept on the skier's left: the skier passes outside each gate, as in slalom).
    pub fn generate(&self, seed: u64, start_x: f64) -> Vec<Gate> {
        let mut r = SplitMix(seed ^ 0xC0_55E5);
        let lerp = |r: &mut SplitMix, a: [f64; 2]| a[0] + (a[1] - a[0]) * r.next();
        let first_blue = r.next() < 0.5;
        let mut x = start_x + self.first_m;
        (0..self.gates)
            .map(|i| {
                if i > 0 {
                    x += lerp(&mut r, self.spacing_m);
                }
                let blue = (i % 2 == 0) == first_blue;
                let off = lerp(&mut r, self.offset_m);
                Gate {
                    x_m: x,
                    y_m: if blue { -off } else { off },
                    color: if blue {
                        GateColor::Blue
                    } else {
                        GateColor::Red
                    },
                }
            })
            .collect()
    }
}

/// Course parameters (scenario section `[course]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CourseParams {
    /// Start position down the slope, m (5).
    pub start_x_m: f64,
    /// Start position across the slope, m (0).
    pub start_y_m: f64,
    /// Start heading from the fall line, positive to the left, deg (0).
    pub start_heading_deg: f64,
    /// Start speed, m/s (paper: 2).
    pub start_speed_mps: f64,
    /// The run finishes when the robot crosses this `x`, m (60).
    pub finish_x_m: f64,
    /// Fence width, m (0.6).
    pub gate_width_m: f64,
    /// Fence height, m (0.4).
    pub gate_height_m: f64,
    /// Swap the sides: blue kept on the right, red on the left (false).
    pub flip_sides: bool,
    /// The gates, in the order they are to be passed.
    pub gates: Vec<Gate>,
    /// Generate the gates instead, from the scenario's seed (replaces `gates`; the run's resolved
    /// `scenario.toml` lists the gates generated).
    pub generator: Option<CourseGenerator>,
}

impl Default for CourseParams {
    fn default() -> Self {
        Self {
            start_x_m: 5.0,
            start_y_m: 0.0,
            start_heading_deg: 0.0,
            start_speed_mps: 2.0,
            finish_x_m: 60.0,
            gate_width_m: 0.6,
            gate_height_m: 0.4,
            flip_sides: false,
            gates: Vec::new(),
            generator: None,
        }
    }
}

impl CourseParams {
    /// Validates what a generator builds the course from (its own fields, the start and the
    /// finish as given), before it replaces the gates and the finish: a generator's typo is
    /// named as the generator's field, not as the gates it would have made.
    pub fn check_given(&self, prefix: &str, c: &mut Checker) {
        let f = |n: &str| format!("{prefix}.{n}");
        // on the slope, whose length is at most 20 km (terrain.length_m)
        c.within(&f("start_x_m"), self.start_x_m, 0.0, 2e4);
        c.within(&f("start_y_m"), self.start_y_m, -1e4, 1e4);
        c.within(&f("finish_x_m"), self.finish_x_m, 0.0, 2e4);
        if let Some(g) = &self.generator {
            g.check(&f("generator"), c);
        }
    }

    /// Validates the course against the terrain it runs on.
    pub fn check(&self, prefix: &str, terrain: Option<&Terrain>, c: &mut Checker) {
        let f = |n: &str| format!("{prefix}.{n}");
        self.check_given(prefix, c);
        c.within(&f("start_heading_deg"), self.start_heading_deg, -89.0, 89.0);
        c.within(&f("start_speed_mps"), self.start_speed_mps, 0.0, 30.0);
        c.positive(&f("gate_width_m"), self.gate_width_m, 10.0);
        c.positive(&f("gate_height_m"), self.gate_height_m, 10.0);
        if self.finish_x_m <= self.start_x_m {
            c.fail(
                &f("finish_x_m"),
                self.finish_x_m,
                "must lie down the slope from course.start_x_m",
            );
        }
        let mut last_x = self.start_x_m;
        for (i, g) in self.gates.iter().enumerate() {
            let gx = format!("{prefix}.gates[{i}].x_m");
            let gy = format!("{prefix}.gates[{i}].y_m");
            if !(c.finite(&gx, g.x_m) & c.finite(&gy, g.y_m)) {
                continue;
            }
            if g.x_m <= last_x {
                c.fail(
                    &gx,
                    g.x_m,
                    "gates must follow each other down the slope, below the start",
                );
            }
            if g.x_m >= self.finish_x_m {
                c.fail(&gx, g.x_m, "must lie above course.finish_x_m");
            }
            last_x = g.x_m;
            if let Some(t) = terrain {
                if !t.contains(g.x_m, g.y_m) {
                    let e = t.extent;
                    let off_x = !t.contains(g.x_m, 0.0);
                    c.fail(
                        if off_x { &gx } else { &gy },
                        format!("({}, {})", g.x_m, g.y_m),
                        &format!(
                            "gate is off the slope (x in [{}, {}], y in [{}, {}])",
                            e[0], e[1], e[2], e[3]
                        ),
                    );
                }
            }
        }
        if let Some(t) = terrain {
            if self.start_x_m.is_finite() && !t.contains(self.start_x_m, self.start_y_m) {
                let off_x = !t.contains(self.start_x_m, 0.0);
                c.fail(
                    &f(if off_x { "start_x_m" } else { "start_y_m" }),
                    format!("({}, {})", self.start_x_m, self.start_y_m),
                    "start is off the slope",
                );
            }
            if self.finish_x_m.is_finite() && self.finish_x_m > t.extent[1] {
                c.fail(
                    &f("finish_x_m"),
                    self.finish_x_m,
                    &format!("lies below the end of the slope (x = {})", t.extent[1]),
                );
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn generated_courses_alternate_and_are_seeded() {
        let g = CourseGenerator::default();
        let a = g.generate(3, 5.0);
        assert_eq!(a, g.generate(3, 5.0));
        assert_ne!(a, g.generate(4, 5.0));
        assert_eq!(a.len(), 6);
        for w in a.windows(2) {
            assert_ne!(w[0].color, w[1].color);
            assert!(w[0].y_m * w[1].y_m < 0.0, "alternate sides");
            let dx = w[1].x_m - w[0].x_m;
            assert!((11.0..=21.0).contains(&dx));
        }
        for gate in &a {
            assert_eq!(gate.color == GateColor::Blue, gate.y_m < 0.0);
        }
    }
}
