//! The robot's sensors (docs/model.md, Sensors): encoders, gyroscope and inclination unit, the two
//! force sensors and GPS speed, each with its own seeded noise stream, so that adding a sensor
//! does not change another's noise.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};
use skibot_model::Checker;
use skibot_msgs::SensorFrame;

/// Sensor parameters (scenario section `[sensors]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SensorParams {
    /// Encoder counts per motor revolution (2000: a 500-line quadrature encoder); the joint
    /// resolution is `2 pi / (counts * gear_ratio)`.
    pub encoder_counts_per_rev: f64,
    /// Gyroscope white noise, rad/s per sample (0.002).
    pub gyro_noise_rad_s: f64,
    /// Standard deviation of the gyroscope's initial bias, rad/s (0.003).
    pub gyro_bias_rad_s: f64,
    /// Random walk of the gyroscope bias, rad/s per sqrt(s) (1e-4).
    pub gyro_bias_walk: f64,
    /// Inclination unit white noise, rad per sample (0.002).
    pub inclination_noise_rad: f64,
    /// The inclination unit measures the pelvis roll against the specific force it feels
    /// (gravity with the turn's centrifugal and the body's own accelerations), as an
    /// accelerometer does (true); false gives the roll against true gravity (an ideal
    /// inclinometer).
    pub inclination_specific_force: bool,
    /// Inclination unit drift (random walk), rad per sqrt(s) (2e-4).
    pub inclination_drift: f64,
    /// Force sensor white noise, N per sample (paper-like 5).
    pub force_noise_n: f64,
    /// Rate of occasional force spikes, 1/s (0.5).
    pub force_spike_rate_hz: f64,
    /// Size of a force spike, N (80).
    pub force_spike_n: f64,
    /// GPS rate, Hz (paper: 4).
    pub gps_rate_hz: f64,
    /// GPS speed noise, m/s (paper: 0.1).
    pub gps_noise_mps: f64,
}

impl Default for SensorParams {
    fn default() -> Self {
        Self {
            encoder_counts_per_rev: 2000.0,
            gyro_noise_rad_s: 0.002,
            gyro_bias_rad_s: 0.003,
            gyro_bias_walk: 1e-4,
            inclination_noise_rad: 0.002,
            inclination_specific_force: true,
            inclination_drift: 2e-4,
            force_noise_n: 5.0,
            force_spike_rate_hz: 0.5,
            force_spike_n: 80.0,
            gps_rate_hz: 4.0,
            gps_noise_mps: 0.1,
        }
    }
}

impl SensorParams {
    /// Validates every field, naming it under `prefix`; `control_hz` is the rate the sensors are
    /// read at.
    pub fn check(&self, prefix: &str, control_hz: f64, c: &mut Checker) {
        let f = |n: &str| format!("{prefix}.{n}");
        c.positive(
            &f("encoder_counts_per_rev"),
            self.encoder_counts_per_rev,
            1e7,
        );
        c.non_negative(&f("gyro_noise_rad_s"), self.gyro_noise_rad_s, 10.0);
        c.non_negative(&f("gyro_bias_rad_s"), self.gyro_bias_rad_s, 10.0);
        c.non_negative(&f("gyro_bias_walk"), self.gyro_bias_walk, 10.0);
        c.non_negative(
            &f("inclination_noise_rad"),
            self.inclination_noise_rad,
            std::f64::consts::PI,
        );
        c.non_negative(&f("inclination_drift"), self.inclination_drift, 1.0);
        c.non_negative(&f("force_noise_n"), self.force_noise_n, 1e4);
        c.non_negative(&f("force_spike_rate_hz"), self.force_spike_rate_hz, 1000.0);
        c.non_negative(&f("force_spike_n"), self.force_spike_n, 1e5);
        c.positive(&f("gps_rate_hz"), self.gps_rate_hz, 1000.0);
        c.non_negative(&f("gps_noise_mps"), self.gps_noise_mps, 100.0);
        if self.gps_rate_hz.is_finite() && self.gps_rate_hz > control_hz {
            c.fail(
                &f("gps_rate_hz"),
                self.gps_rate_hz,
                "must not exceed rates.control_hz",
            );
        }
    }
}

/// The true quantities the sensors measure (taken from the plant).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Measurand {
    /// Time, s.
    pub t: f64,
    /// Knee angles and torso angle, rad.
    pub joints: [f64; 3],
    /// Pelvis roll against the horizontal, rad.
    pub roll: f64,
    /// Pelvis roll against the plane normal to the specific force the pelvis feels, rad.
    pub roll_apparent: f64,
    /// Its rate, rad/s.
    pub roll_rate: f64,
    /// Forces along the legs, left and right, N.
    pub leg_force: [f64; 2],
    /// Horizontal ground speed, m/s.
    pub ground_speed: f64,
}

fn stream(seed: u64, id: u64) -> ChaCha8Rng {
    // splitmix-style mixing gives each sensor an independent stream
    let mut z = seed ^ id.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    ChaCha8Rng::seed_from_u64(z ^ (z >> 31))
}

fn gauss(r: &mut ChaCha8Rng) -> f64 {
    r.sample(StandardNormal)
}

/// The sensor suite with its noise state.
#[derive(Debug, Clone)]
pub struct Sensors {
    p: SensorParams,
    resolution: f64,
    gyro: ChaCha8Rng,
    incl: ChaCha8Rng,
    force: ChaCha8Rng,
    gps: ChaCha8Rng,
    gyro_bias: f64,
    incl_drift: f64,
    gps_period: f64,
    next_gps: f64,
    last: SensorFrame,
}

impl Sensors {
    /// A sensor suite; `gear_ratio` sets the encoder resolution at the joint.
    pub fn new(p: &SensorParams, gear_ratio: f64, seed: u64) -> Self {
        let mut gyro = stream(seed, 2);
        let gyro_bias = p.gyro_bias_rad_s * gauss(&mut gyro);
        Self {
            p: p.clone(),
            resolution: std::f64::consts::TAU / (p.encoder_counts_per_rev * gear_ratio),
            gyro,
            incl: stream(seed, 3),
            force: stream(seed, 4),
            gps: stream(seed, 5),
            gyro_bias,
            incl_drift: 0.0,
            gps_period: 1.0 / p.gps_rate_hz,
            next_gps: 0.0,
            last: SensorFrame {
                gps_time: -1.0,
                ..Default::default()
            },
        }
    }

    /// Encoder resolution at the joint, rad.
    pub fn encoder_resolution(&self) -> f64 {
        self.resolution
    }

    /// Samples every sensor; `dt` is the time since the previous sample.
    pub fn sample(&mut self, m: &Measurand, dt: f64) -> SensorFrame {
        let p = &self.p;
        let mut f = self.last;
        f.t = m.t;
        // encoders are deterministic quantisers (stream 1 stays reserved for them)
        for i in 0..3 {
            f.encoders[i] = (m.joints[i] / self.resolution).round() * self.resolution;
        }
        let sq = dt.max(0.0).sqrt();
        self.gyro_bias += p.gyro_bias_walk * sq * gauss(&mut self.gyro);
        f.gyro_rate = m.roll_rate + self.gyro_bias + p.gyro_noise_rad_s * gauss(&mut self.gyro);
        self.incl_drift += p.inclination_drift * sq * gauss(&mut self.incl);
        let felt = if p.inclination_specific_force {
            m.roll_apparent
        } else {
            m.roll
        };
        f.inclination = felt + self.incl_drift + p.inclination_noise_rad * gauss(&mut self.incl);
        let spike_p = p.force_spike_rate_hz * dt;
        for i in 0..2 {
            let mut v = m.leg_force[i] + p.force_noise_n * gauss(&mut self.force);
            if self.force.random::<f64>() < spike_p {
                v += p.force_spike_n
                    * if self.force.random::<bool>() {
                        1.0
                    } else {
                        -1.0
                    };
            }
            f.force[i] = v;
        }
        f.gps_fresh = false;
        if m.t + 1e-9 >= self.next_gps {
            f.gps_speed = (m.ground_speed + p.gps_noise_mps * gauss(&mut self.gps)).max(0.0);
            f.gps_time = m.t;
            f.gps_fresh = true;
            self.next_gps += self.gps_period;
        }
        self.last = f;
        f
    }
}

/// The sensors as a block: what they measure this tick and the tick's length, to the frame
/// they report.
impl skibot_msgs::Block for Sensors {
    type Input<'a> = (&'a Measurand, f64);
    type Output = SensorFrame;

    fn step(&mut self, (m, dt): Self::Input<'_>) -> Self::Output {
        self.sample(m, dt)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn measurand(t: f64) -> Measurand {
        Measurand {
            t,
            joints: [0.7, 0.8, 0.05],
            roll: 0.1,
            roll_apparent: 0.1,
            roll_rate: 0.0,
            leg_force: [90.0, 95.0],
            ground_speed: 3.0,
        }
    }

    #[test]
    fn gps_comes_at_its_rate_with_its_noise() {
        let mut s = Sensors::new(&SensorParams::default(), 157.0, 9);
        let mut fixes = Vec::new();
        for k in 0..40_000 {
            let f = s.sample(&measurand(k as f64 * 1e-3), 1e-3);
            if f.gps_fresh {
                fixes.push(f.gps_speed);
            }
        }
        assert_eq!(fixes.len(), 160, "4 Hz over 40 s");
        let mean = fixes.iter().sum::<f64>() / fixes.len() as f64;
        let sd =
            (fixes.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / fixes.len() as f64).sqrt();
        assert!((mean - 3.0).abs() < 0.03, "{mean}");
        assert!((sd - 0.1).abs() < 0.02, "{sd}");
    }

    #[test]
    fn encoders_quantise_and_streams_are_seeded() {
        let mut a = Sensors::new(&SensorParams::default(), 157.0, 1);
        let mut b = Sensors::new(&SensorParams::default(), 157.0, 1);
        let mut c = Sensors::new(&SensorParams::default(), 157.0, 2);
        let fa = a.sample(&measurand(0.0), 1e-3);
        let fb = b.sample(&measurand(0.0), 1e-3);
        let fc = c.sample(&measurand(0.0), 1e-3);
        assert_eq!(fa, fb);
        assert_ne!(fa.force, fc.force);
        let res = a.encoder_resolution();
        assert!((fa.encoders[0] - 0.7).abs() <= 0.5 * res + 1e-15);
        assert!((fa.encoders[0] / res - (fa.encoders[0] / res).round()).abs() < 1e-6);
    }

    #[test]
    fn force_noise_has_its_spread() {
        let p = SensorParams {
            force_spike_rate_hz: 0.0,
            ..Default::default()
        };
        let mut s = Sensors::new(&p, 157.0, 4);
        let n = 20_000;
        let mut sum2 = 0.0;
        for k in 0..n {
            let f = s.sample(&measurand(k as f64 * 1e-3), 1e-3);
            sum2 += (f.force[0] - 90.0).powi(2);
        }
        let sd = (sum2 / n as f64).sqrt();
        assert!((sd - 5.0).abs() < 0.2, "{sd}");
    }
}
