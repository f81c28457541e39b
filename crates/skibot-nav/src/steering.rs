//! Steering dynamics of Fajen and Warren (paper eq. 24):
//!
//! `phi_dd = -b phi_d - k_g (phi - phi_g)(e^(-c1 d_g) + c2)
//!           + sum_i k_o (phi - phi_oi) e^(-c3 |phi - phi_oi|) e^(-c4 d_oi)`
//!
//! with the published parameters as defaults (angles in radians, distances in metres).

use serde::{Deserialize, Serialize};
use skibot_model::Checker;

/// Parameters of eq. (24) (scenario section `[navigation.steering]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SteeringParams {
    /// Damping `b`, 1/s (3.25).
    pub b: f64,
    /// Goal stiffness `k_g`, 1/s^2 (7.50).
    pub k_g: f64,
    /// Decay of the goal stiffness with goal distance `c1`, 1/m (0.40).
    pub c1: f64,
    /// Goal stiffness floor at large distance `c2` (0.40).
    pub c2: f64,
    /// Obstacle repulsion gain `k_o`, 1/s^2 (198).
    pub k_o: f64,
    /// Angular decay of the repulsion `c3`, 1/rad (6.5).
    pub c3: f64,
    /// Distance decay of the repulsion `c4`, 1/m (0.8).
    pub c4: f64,
}

impl Default for SteeringParams {
    fn default() -> Self {
        Self {
            b: 3.25,
            k_g: 7.50,
            c1: 0.40,
            c2: 0.40,
            k_o: 198.0,
            c3: 6.5,
            c4: 0.8,
        }
    }
}

impl SteeringParams {
    /// Validates every field, naming it under `prefix`.
    pub fn check(&self, prefix: &str, c: &mut Checker) {
        for (n, v) in [
            ("b", self.b),
            ("k_g", self.k_g),
            ("c1", self.c1),
            ("c2", self.c2),
            ("k_o", self.k_o),
            ("c3", self.c3),
            ("c4", self.c4),
        ] {
            c.non_negative(&format!("{prefix}.{n}"), v, 1e4);
        }
    }

    /// The goal term `-k_g (phi - phi_g)(e^(-c1 d_g) + c2)`.
    pub fn goal(&self, phi: f64, phi_g: f64, d_g: f64) -> f64 {
        -self.k_g * wrap(phi - phi_g) * ((-self.c1 * d_g).exp() + self.c2)
    }

    /// One obstacle's term `k_o (phi - phi_o) e^(-c3 |phi - phi_o|) e^(-c4 d_o)`.
    pub fn obstacle(&self, phi: f64, phi_o: f64, d_o: f64) -> f64 {
        let e = wrap(phi - phi_o);
        self.k_o * e * (-self.c3 * e.abs()).exp() * (-self.c4 * d_o).exp()
    }

    /// Eq. (24): the angular acceleration of the heading.
    pub fn acceleration(
        &self,
        phi: f64,
        phi_d: f64,
        goal: (f64, f64),
        obstacles: &[(f64, f64)],
    ) -> f64 {
        let mut a = -self.b * phi_d + self.goal(phi, goal.0, goal.1);
        for &(phi_o, d_o) in obstacles {
            a += self.obstacle(phi, phi_o, d_o);
        }
        a
    }
}

/// An angle wrapped to `(-pi, pi]`.
pub fn wrap(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    let mut x = a % t;
    if x > std::f64::consts::PI {
        x -= t;
    } else if x <= -std::f64::consts::PI {
        x += t;
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_goal_term_is_a_spring_whose_stiffness_falls_with_distance() {
        let p = SteeringParams::default();
        // linear in the heading error: a spring
        let k1 = -p.goal(0.1, 0.0, 3.0) / 0.1;
        let k2 = -p.goal(0.2, 0.0, 3.0) / 0.2;
        assert!((k1 - k2).abs() < 1e-12 && k1 > 0.0);
        // stiffness k_g (e^(-c1 d) + c2): falls with distance toward k_g c2
        let mut prev = f64::INFINITY;
        for d in [0.0, 1.0, 2.0, 5.0, 10.0, 50.0] {
            let k = -p.goal(0.1, 0.0, d) / 0.1;
            assert!(k < prev);
            prev = k;
        }
        assert!((prev - p.k_g * p.c2).abs() < 1e-6);
        // with the damping, a damped spring: the heading settles on the goal
        let (mut phi, mut w) = (0.8, 0.0);
        for _ in 0..3000 {
            let a = p.acceleration(phi, w, (0.0, 5.0), &[]);
            w += a * 0.01;
            phi += w * 0.01;
        }
        assert!(phi.abs() < 1e-6, "{phi}");
    }

    #[test]
    fn the_obstacle_term_peaks_at_one_over_c3_and_fades_with_distance() {
        let p = SteeringParams::default();
        let f = |e: f64| p.obstacle(e, 0.0, 2.0);
        let peak = 1.0 / p.c3;
        assert!(f(peak) > f(peak - 0.01) && f(peak) > f(peak + 0.01));
        // repulsive: pushes the heading away from the obstacle's direction
        assert!(f(0.1) > 0.0 && f(-0.1) < 0.0);
        let mut prev = f64::INFINITY;
        for d in [0.0, 1.0, 3.0, 8.0] {
            let v = p.obstacle(peak, 0.0, d);
            assert!(v < prev);
            prev = v;
        }
        assert!(p.obstacle(peak, 0.0, 20.0) < 1e-4 * p.obstacle(peak, 0.0, 0.0));
    }

    #[test]
    fn angles_wrap() {
        assert!((wrap(3.5 * std::f64::consts::PI) + 0.5 * std::f64::consts::PI).abs() < 1e-12);
        assert!((wrap(-0.3) + 0.3).abs() < 1e-15);
    }
}
