//! Scoring the detector on rendered frames against the ground truth (`skibot vision eval`).

use serde::Serialize;
use skibot_msgs::FenceColor;

use crate::camera::{Camera, CameraParams, Pose};
use crate::detect::{Detection, Detector, DetectorParams};
use crate::render::{Fence, Ground, Image, Light, RenderParams, Renderer, Rng, Scene};

/// The detector's score.
#[derive(Debug, Clone, Serialize)]
pub struct EvalReport {
    /// Frames rendered.
    pub frames: usize,
    /// Fences visible within 15 m (the whole panel inside the image).
    pub visible_within_15m: usize,
    /// Of those, found with the right colour.
    pub detected_within_15m: usize,
    /// Detection rate within 15 m.
    pub detection_rate: f64,
    /// Detections matching no visible fence, per frame.
    pub false_per_frame: f64,
    /// Median and 95th percentile of the bearing error, deg.
    pub bearing_error_deg: [f64; 2],
    /// Median relative distance error, by distance band `[0-5, 5-10, 10-15, 15-20]` m.
    pub distance_error_median_by_band: [f64; 4],
    /// Median relative distance error within 15 m.
    pub distance_error_median: f64,
    /// Detection rate of the visible fences by distance band `[0-5, 5-10, 10-15, 15-20]` m.
    pub detection_rate_by_band: [f64; 4],
    /// Detection rate within 15 m by light: `[clear (overcast < 1/3), mixed, overcast (> 2/3)]`.
    pub detection_rate_by_overcast: [f64; 3],
    /// Detection rate within 15 m by exposure: `[dark (< 0.87), normal, bright (> 1.13)]`.
    pub detection_rate_by_exposure: [f64; 3],
    /// Detection rate within 15 m by sun elevation: `[low (< 27 deg), middle, high (> 43 deg)]`.
    pub detection_rate_by_sun_elevation: [f64; 3],
    /// Visible fences within 15 m in each of those classes (same order).
    pub visible_by_class: [[usize; 3]; 3],
}

fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

fn quantile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    v[((v.len() - 1) as f64 * q).round() as usize]
}

/// Renders `frames` views of a slalom of eight gates 15 m apart on `ground` (which should
/// cover x from 0 to 140 m) from poses along it, under lighting drawn from the seed, and scores
/// the detector.
pub fn evaluate(
    cam_p: &CameraParams,
    det_p: &DetectorParams,
    ground: Ground,
    render_p: &RenderParams,
    frames: usize,
    seed: u64,
) -> EvalReport {
    let fences: Vec<Fence> = (0..8)
        .map(|i| Fence {
            x: 15.0 + 15.0 * i as f64,
            y: if i % 2 == 0 { -1.5 } else { 1.5 },
            blue: i % 2 == 0,
        })
        .collect();
    let scene = Scene::with_distractors(ground, fences.clone(), 140.0, render_p, seed);
    let ground = &scene.ground;
    let mut r = Rng(seed ^ 0xE7A1);
    let mut img = Image::new(cam_p.width, cam_p.height);
    let mut renderer = Renderer::new();
    let mut det = Detector::new(det_p);
    let mut out: Vec<Detection> = Vec::new();
    let (mut visible, mut found, mut false_count) = (0usize, 0usize, 0usize);
    let mut bearing_err = Vec::new();
    let mut dist_err = Vec::new();
    let mut bands: [Vec<f64>; 4] = Default::default();
    // per light class: [overcast, exposure, sun elevation][class] = (visible, found)
    let mut by_class = [[(0usize, 0usize); 3]; 3];
    // per distance band: (visible, found)
    let mut band_seen = [(0usize, 0usize); 4];
    let third = |v: f64, lo: f64, hi: f64| ((3.0 * (v - lo) / (hi - lo)).floor() as usize).min(2);
    for k in 0..frames {
        let x = 2.0 + 100.0 * r.uniform();
        let y = -3.0 + 6.0 * r.uniform();
        let pose = Pose {
            position: [x, y, ground.height(x, y) + 0.75 + 0.2 * r.uniform()],
            heading: 0.6 * (r.uniform() - 0.5),
            pitch: (cam_p.pitch_deg + 4.0 * (r.uniform() - 0.5)).to_radians(),
            roll: 0.7 * (r.uniform() - 0.5),
        };
        let light = Light {
            sun_elevation_deg: 10.0 + 50.0 * r.uniform(),
            sun_azimuth_deg: 360.0 * r.uniform(),
            overcast: r.uniform(),
            exposure: 0.6 + 0.8 * r.uniform(),
            noise: 1.0 + 6.0 * r.uniform(),
        };
        let cam = Camera::new(cam_p, pose);
        renderer.render(&cam, &scene, &light, seed ^ k as u64, &mut img);
        det.detect(&img, &cam, &mut out);
        let mut used = vec![false; out.len()];
        for f in &fences {
            // visible: the whole fence panel inside the image (a fence cut by the border is
            // not counted, and the detector does not report it)
            let z = ground.height(f.x, f.y);
            let inside = [(-0.3, 0.0), (0.3, 0.0), (0.3, 0.42), (-0.3, 0.42)]
                .iter()
                .all(|(dy, dz)| {
                    cam.project([f.x, f.y + dy, z + dz]).is_some_and(|(px, _)| {
                        px[0] >= 1.0
                            && px[0] <= cam.width as f64 - 1.0
                            && px[1] >= 1.0
                            && px[1] <= cam.height as f64 - 1.0
                    })
                });
            if !inside {
                continue;
            }
            let (dx, dy) = (f.x - x, f.y - y);
            let d = (dx * dx + dy * dy).sqrt();
            let bearing = dy.atan2(dx) - pose.heading;
            let color = if f.blue {
                FenceColor::Blue
            } else {
                FenceColor::Red
            };
            // the nearest unused detection of the colour within 3 degrees
            let m = out
                .iter()
                .enumerate()
                .filter(|(i, o)| {
                    !used[*i] && o.color == color && (o.bearing - bearing).abs() < 3f64.to_radians()
                })
                .min_by(|a, b| {
                    (a.1.bearing - bearing)
                        .abs()
                        .total_cmp(&(b.1.bearing - bearing).abs())
                });
            let classes = [
                third(light.overcast, 0.0, 1.0),
                third(light.exposure, 0.6, 1.4),
                third(light.sun_elevation_deg, 10.0, 60.0),
            ];
            let band = ((d / 5.0) as usize).min(4);
            if band < 4 {
                band_seen[band].0 += 1;
            }
            if d <= 15.0 {
                visible += 1;
                for (k, c) in classes.iter().enumerate() {
                    by_class[k][*c].0 += 1;
                }
            }
            if let Some((i, o)) = m {
                used[i] = true;
                if d <= 15.0 {
                    found += 1;
                    for (k, c) in classes.iter().enumerate() {
                        by_class[k][*c].1 += 1;
                    }
                    bearing_err.push((o.bearing - bearing).abs().to_degrees());
                    dist_err.push((o.distance - d).abs() / d);
                }
                if band < 4 {
                    band_seen[band].1 += 1;
                    bands[band].push((o.distance - d).abs() / d);
                }
            }
        }
        false_count += used.iter().filter(|u| !**u).count();
    }
    let mut be = bearing_err.clone();
    EvalReport {
        frames,
        visible_within_15m: visible,
        detected_within_15m: found,
        detection_rate: found as f64 / visible.max(1) as f64,
        false_per_frame: false_count as f64 / frames.max(1) as f64,
        bearing_error_deg: [median(&mut bearing_err), quantile(&mut be, 0.95)],
        distance_error_median_by_band: [
            median(&mut bands[0]),
            median(&mut bands[1]),
            median(&mut bands[2]),
            median(&mut bands[3]),
        ],
        distance_error_median: median(&mut dist_err),
        detection_rate_by_band: band_seen.map(|(v, f)| f as f64 / v.max(1) as f64),
        detection_rate_by_overcast: by_class[0].map(|(v, f)| f as f64 / v.max(1) as f64),
        detection_rate_by_exposure: by_class[1].map(|(v, f)| f as f64 / v.max(1) as f64),
        detection_rate_by_sun_elevation: by_class[2].map(|(v, f)| f as f64 / v.max(1) as f64),
        visible_by_class: by_class.map(|k| k.map(|(v, _)| v)),
    }
}
