//! The geometric perception model: what a camera of 78 degrees with its vision would report,
//! computed from the true pose and the gates, with seeded noise growing with distance and
//! dropouts. The vision issue produces the same [`Perception`] from rendered pixels.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};
use skibot_model::Checker;
use skibot_msgs::{FenceColor, GateObservation, Perception};

/// Where navigation's gate observations come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Source {
    /// The geometric model of this module.
    Geometric,
    /// Rendered camera frames through the detector (`[camera]`, `[light]`, `[detector]`).
    Vision,
}

/// Perception parameters (scenario section `[perception]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PerceptionParams {
    /// `geometric` or `vision` (`geometric`).
    pub source: Source,
    /// Horizontal field of view, deg (paper: 78).
    pub fov_deg: f64,
    /// Largest distance at which a fence is found, m (20).
    pub range_m: f64,
    /// Bearing noise at zero distance, rad (0.005).
    pub bearing_noise_rad: f64,
    /// Growth of the bearing noise with distance, rad/m (0.0005).
    pub bearing_noise_per_m: f64,
    /// Relative distance noise per metre of distance (0.004: 4 % at 10 m; a size-based range).
    pub distance_noise_per_m: f64,
    /// Probability that a visible fence is missed in a frame (0.05).
    pub dropout: f64,
}

impl Default for PerceptionParams {
    fn default() -> Self {
        Self {
            source: Source::Geometric,
            fov_deg: 78.0,
            range_m: 20.0,
            bearing_noise_rad: 0.005,
            bearing_noise_per_m: 0.0005,
            distance_noise_per_m: 0.004,
            dropout: 0.05,
        }
    }
}

impl PerceptionParams {
    /// Validates every field, naming it under `prefix`.
    pub fn check(&self, prefix: &str, c: &mut Checker) {
        c.within(&format!("{prefix}.fov_deg"), self.fov_deg, 1.0, 179.0);
        c.positive(&format!("{prefix}.range_m"), self.range_m, 1000.0);
        c.non_negative(
            &format!("{prefix}.bearing_noise_rad"),
            self.bearing_noise_rad,
            std::f64::consts::PI,
        );
        c.non_negative(
            &format!("{prefix}.bearing_noise_per_m"),
            self.bearing_noise_per_m,
            1.0,
        );
        c.non_negative(
            &format!("{prefix}.distance_noise_per_m"),
            self.distance_noise_per_m,
            1.0,
        );
        c.within(&format!("{prefix}.dropout"), self.dropout, 0.0, 1.0);
    }
}

/// A gate of the world as the perception model sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GateTruth {
    /// Position, m.
    pub x: f64,
    /// Position, m.
    pub y: f64,
    /// Colour.
    pub color: FenceColor,
}

/// The geometric perception model with its noise stream.
#[derive(Debug, Clone)]
pub struct GeometricPerception {
    p: PerceptionParams,
    rng: ChaCha8Rng,
}

impl GeometricPerception {
    /// A perception model seeded from the scenario's seed (its own stream).
    pub fn new(p: &PerceptionParams, seed: u64) -> Self {
        Self {
            p: p.clone(),
            rng: ChaCha8Rng::seed_from_u64(seed ^ 0x5EE5_6A7E_0000_0006),
        }
    }

    /// What the camera at `(x, y)` looking along `heading` reports at time `t`.
    pub fn observe(
        &mut self,
        t: f64,
        x: f64,
        y: f64,
        heading: f64,
        gates: &[GateTruth],
    ) -> Perception {
        let mut out = Perception {
            t,
            ..Default::default()
        };
        let half = 0.5 * self.p.fov_deg.to_radians();
        for g in gates {
            let (dx, dy) = (g.x - x, g.y - y);
            let d = (dx * dx + dy * dy).sqrt();
            let mut b = dy.atan2(dx) - heading;
            b = (b + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
            if d > self.p.range_m || d < 0.3 || b.abs() > half {
                continue;
            }
            // draw every stream value for every visible gate, so dropouts do not shift the noise
            let nb: f64 = self.rng.sample(StandardNormal);
            let nd: f64 = self.rng.sample(StandardNormal);
            let drop = self.rng.random::<f64>() < self.p.dropout;
            if drop || out.count >= Perception::CAPACITY {
                continue;
            }
            let sb = self.p.bearing_noise_rad + self.p.bearing_noise_per_m * d;
            let sd = self.p.distance_noise_per_m * d * d;
            out.gates[out.count] = GateObservation {
                t,
                color: g.color,
                bearing: b + sb * nb,
                distance: (d + sd * nd).max(0.1),
                confidence: (1.0 - d / self.p.range_m).clamp(0.05, 1.0),
            };
            out.count += 1;
        }
        // nearest first
        let n = out.count;
        out.gates[..n].sort_by(|a, b| a.distance.total_cmp(&b.distance));
        out.target = match n {
            0 => Perception::nothing(t, self.p.range_m).target,
            _ => out.gates[0],
        };
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sees_within_the_field_of_view_and_range_only() {
        let p = PerceptionParams {
            dropout: 0.0,
            bearing_noise_rad: 0.0,
            bearing_noise_per_m: 0.0,
            distance_noise_per_m: 0.0,
            ..Default::default()
        };
        let mut m = GeometricPerception::new(&p, 1);
        let gates = [
            GateTruth {
                x: 10.0,
                y: 2.0,
                color: FenceColor::Red,
            },
            GateTruth {
                x: 10.0,
                y: 12.0,
                color: FenceColor::Blue,
            }, // 50 deg left: outside 39
            GateTruth {
                x: 40.0,
                y: 0.0,
                color: FenceColor::Blue,
            }, // beyond range
            GateTruth {
                x: -5.0,
                y: 0.0,
                color: FenceColor::Blue,
            }, // behind
        ];
        let o = m.observe(0.0, 0.0, 0.0, 0.0, &gates);
        assert_eq!(o.count, 1);
        let g = o.seen()[0];
        assert_eq!(g.color, FenceColor::Red);
        assert!((g.bearing - (2.0f64).atan2(10.0)).abs() < 1e-12);
        assert!((g.distance - 104f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn noise_grows_with_distance() {
        let p = PerceptionParams {
            dropout: 0.0,
            ..Default::default()
        };
        let spread = |d: f64| {
            let mut m = GeometricPerception::new(&p, 3);
            let g = [GateTruth {
                x: d,
                y: 0.0,
                color: FenceColor::Blue,
            }];
            let n = 2000;
            let mut s = 0.0;
            for k in 0..n {
                let o = m.observe(k as f64, 0.0, 0.0, 0.0, &g);
                s += (o.seen()[0].distance - d).powi(2);
            }
            (s / n as f64).sqrt()
        };
        let (near, far) = (spread(4.0), spread(16.0));
        assert!(far > 8.0 * near, "{near} {far}");
    }
}
