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

/// A fence panel's corners in the image (bottom left, bottom right, top right, top left as seen
/// from uphill), or `None` when one is behind the camera.
fn panel_corners(cam: &Camera, ground: &Ground, f: &Fence) -> Option<[[f64; 2]; 4]> {
    let z = ground.height(f.x, f.y);
    let mut px = [[0.0; 2]; 4];
    for (k, (dy, dz)) in [(0.3, 0.0), (-0.3, 0.0), (-0.3, 0.42), (0.3, 0.42)]
        .into_iter()
        .enumerate()
    {
        px[k] = cam.project([f.x, f.y + dy, z + dz])?.0;
    }
    Some(px)
}

/// Whether the whole panel lies inside the image, more than a pixel from its border (a fence
/// cut by the border is not counted, and the detector does not report it).
fn panel_in_image(cam: &Camera, corners: &[[f64; 2]; 4]) -> bool {
    corners.iter().all(|p| {
        p[0] >= 1.0
            && p[0] <= cam.width as f64 - 1.0
            && p[1] >= 1.0
            && p[1] <= cam.height as f64 - 1.0
    })
}

/// The nearest detection not `used` yet of `color` within 3 degrees of `bearing` (rad).
fn nearest_match(
    dets: &[Detection],
    used: &[bool],
    color: FenceColor,
    bearing: f64,
) -> Option<usize> {
    dets.iter()
        .enumerate()
        .filter(|(i, o)| {
            !used[*i] && o.color == color && (o.bearing - bearing).abs() < 3f64.to_radians()
        })
        .min_by(|a, b| {
            (a.1.bearing - bearing)
                .abs()
                .total_cmp(&(b.1.bearing - bearing).abs())
        })
        .map(|(i, _)| i)
}

/// The slalom the evaluations look at: eight gates 15 m apart, 1.5 m either side.
fn eval_fences() -> Vec<Fence> {
    (0..8)
        .map(|i| Fence {
            x: 15.0 + 15.0 * i as f64,
            y: if i % 2 == 0 { -1.5 } else { 1.5 },
            blue: i % 2 == 0,
        })
        .collect()
}

/// A random view along the slalom: the camera's pose (rolled within `+-roll / 2` rad) and the
/// light, drawn from `r` in a fixed order (the white balance last, and only when `randomise`).
fn draw_view(
    r: &mut Rng,
    cam_p: &CameraParams,
    ground: &Ground,
    roll: f64,
    randomise: bool,
) -> (Pose, Light) {
    let x = 2.0 + 100.0 * r.uniform();
    let y = -3.0 + 6.0 * r.uniform();
    let pose = Pose {
        position: [x, y, ground.height(x, y) + 0.75 + 0.2 * r.uniform()],
        heading: 0.6 * (r.uniform() - 0.5),
        pitch: (cam_p.pitch_deg + 4.0 * (r.uniform() - 0.5)).to_radians(),
        roll: roll * (r.uniform() - 0.5),
    };
    let light = Light {
        sun_elevation_deg: 10.0 + 50.0 * r.uniform(),
        sun_azimuth_deg: 360.0 * r.uniform(),
        overcast: r.uniform(),
        exposure: 0.6 + 0.8 * r.uniform(),
        noise: 1.0 + 6.0 * r.uniform(),
        white_balance: if randomise {
            2.0 * r.uniform() - 1.0
        } else {
            0.0
        },
    };
    (pose, light)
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
    let fences = eval_fences();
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
        let (pose, light) = draw_view(&mut r, cam_p, ground, 0.7, render_p.randomise);
        let [x, y, _] = pose.position;
        let cam = Camera::new(cam_p, pose);
        renderer.render(&cam, &scene, &light, seed ^ k as u64, &mut img);
        det.detect(&img, &cam, &mut out);
        let mut used = vec![false; out.len()];
        for f in &fences {
            if !panel_corners(&cam, ground, f).is_some_and(|c| panel_in_image(&cam, &c)) {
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
            let m = nearest_match(&out, &used, color, bearing).map(|i| (i, &out[i]));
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

/// An image set with its ground truth (`truth.json`; the layout of `docs/vision-set.md`), from any
/// renderer or camera, for `skibot vision eval --images DIR`.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImageSet {
    /// `skibot-vision-set/1`.
    pub format: String,
    /// What made the images.
    pub renderer: String,
    /// The frames.
    pub frames: Vec<SetFrame>,
}

/// The layout's version.
pub const SET_FORMAT: &str = "skibot-vision-set/1";

/// One frame of an image set.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SetFrame {
    /// The image file, relative to the set's directory.
    pub image: String,
    /// The light, as a label (scores are also given per label).
    pub light: String,
    /// The camera that took it.
    pub camera: SetCamera,
    /// Every fence in the scene near enough to matter.
    pub fences: Vec<SetFence>,
}

/// The camera of a frame (its position and heading are implied: bearings and distances are
/// from it).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SetCamera {
    /// Image width, px.
    pub width: usize,
    /// Image height, px.
    pub height: usize,
    /// Horizontal field of view, deg.
    pub fov_deg: f64,
    /// Pitch of the optical axis below the horizontal, deg.
    pub pitch_deg: f64,
    /// Roll about the optical axis, deg, positive with the image's right side down.
    pub roll_deg: f64,
}

/// A fence's ground truth in a frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SetFence {
    /// `blue` or `red`.
    pub color: FenceColor,
    /// Bearing of the fence's centre from the optical axis's horizontal direction, deg, positive
    /// to the left.
    pub bearing_deg: f64,
    /// Horizontal distance from the camera to the fence's centre, m.
    pub distance_m: f64,
    /// The whole panel is inside the image.
    pub in_view: bool,
    /// Something stands between the camera and part of the panel.
    pub occluded: bool,
    /// The panel's centre in the image, px.
    pub centre_px: [f64; 2],
    /// The panel's corners in the image (bottom left, bottom right, top right, top left as
    /// seen from the camera), px.
    pub corners_px: [[f64; 2]; 4],
}

/// The detector's score on an image set.
#[derive(Debug, Clone, Default, Serialize)]
pub struct SetReport {
    /// Frames scored.
    pub frames: usize,
    /// Fences fully in view, unoccluded, within 15 m.
    pub visible_within_15m: usize,
    /// Of those, found with the right colour within 3 degrees.
    pub detected_within_15m: usize,
    /// Detection rate within 15 m.
    pub detection_rate: f64,
    /// Detections matching no fence in view, per frame.
    pub false_per_frame: f64,
    /// Median and 95th percentile of the bearing error within 15 m, deg.
    pub bearing_error_deg: [f64; 2],
    /// Median relative distance error within 15 m, and its median signed value (positive: too
    /// far).
    pub distance_error_median: [f64; 2],
    /// Median relative distance error by distance band `[0-5, 5-10, 10-15]` m (`NaN` where a
    /// band has no detection).
    pub distance_error_median_by_band: [f64; 3],
    /// Detection rate of the fences fully in view, unoccluded, by distance band
    /// `[0-5, 5-10, 10-15, 15-20]` m.
    pub detection_rate_by_band: [f64; 4],
    /// Detection rate within 15 m per light label: `(label, visible, rate)`.
    pub detection_rate_by_light: Vec<(String, usize, f64)>,
    /// Every false detection, to look at: the frame's image, the colour, the blob's centre and
    /// pixels, the distance it was given.
    pub false_detections: Vec<FalseDetection>,
    /// Every fence fully in view, unoccluded, within 15 m that was not found, to look at.
    pub misses: Vec<Miss>,
}

/// A fence in view that the detector did not find (see [`SetReport::misses`]).
#[derive(Debug, Clone, Default, Serialize)]
pub struct Miss {
    /// The frame's image file.
    pub image: String,
    /// The frame's light label.
    pub light: String,
    /// `"Blue"` or `"Red"`.
    pub color: String,
    /// The panel's centre in the image, px.
    pub centre_px: [f64; 2],
    /// Its distance, m.
    pub distance_m: f64,
}

/// A detection that matches no fence in view (see [`SetReport::false_detections`]).
#[derive(Debug, Clone, Default, Serialize)]
pub struct FalseDetection {
    /// The frame's image file.
    pub image: String,
    /// `"Blue"` or `"Red"`.
    pub color: String,
    /// The blob's centre, px.
    pub centre_px: [f64; 2],
    /// Pixels in the blob.
    pub pixels: usize,
    /// The distance the detector gave it, m.
    pub distance_m: f64,
}

/// Accumulates the score of an image set, frame by frame.
#[derive(Debug, Clone, Default)]
pub struct SetScorer {
    frames: usize,
    visible: usize,
    found: usize,
    false_count: usize,
    falses: Vec<FalseDetection>,
    misses: Vec<Miss>,
    bearing_err: Vec<f64>,
    dist_err: Vec<f64>,
    dist_signed: Vec<f64>,
    dist_err_band: [Vec<f64>; 3],
    band_seen: [(usize, usize); 4],
    lights: Vec<(String, usize, usize)>,
}

impl SetScorer {
    /// Scores one frame's detections against its ground truth.
    pub fn add(&mut self, frame: &SetFrame, dets: &[Detection]) {
        self.frames += 1;
        let mut used = vec![false; dets.len()];
        let li = match self.lights.iter().position(|l| l.0 == frame.light) {
            Some(i) => i,
            None => {
                self.lights.push((frame.light.clone(), 0, 0));
                self.lights.len() - 1
            }
        };
        for f in frame.fences.iter().filter(|f| f.in_view && !f.occluded) {
            let bearing = f.bearing_deg.to_radians();
            let d = f.distance_m;
            let m = nearest_match(dets, &used, f.color, bearing).map(|i| (i, &dets[i]));
            let band = if d >= 0.0 {
                ((d / 5.0) as usize).min(4)
            } else {
                4
            };
            if band < 4 {
                self.band_seen[band].0 += 1;
            }
            if d <= 15.0 {
                self.visible += 1;
                self.lights[li].1 += 1;
            }
            if let Some((i, o)) = m {
                used[i] = true;
                if band < 4 {
                    self.band_seen[band].1 += 1;
                }
                if d <= 15.0 {
                    self.found += 1;
                    self.lights[li].2 += 1;
                    self.bearing_err
                        .push((o.bearing - bearing).abs().to_degrees());
                    self.dist_err.push((o.distance - d).abs() / d);
                    self.dist_signed.push((o.distance - d) / d);
                    self.dist_err_band[band.min(2)].push((o.distance - d).abs() / d);
                }
            } else if d <= 15.0 {
                self.misses.push(Miss {
                    image: frame.image.clone(),
                    light: frame.light.clone(),
                    color: format!("{:?}", f.color),
                    centre_px: f.centre_px,
                    distance_m: d,
                });
            }
        }
        // a detection of a fence that is in view but occluded or far is not false
        for (i, o) in dets.iter().enumerate() {
            if !used[i]
                && !frame.fences.iter().any(|f| {
                    f.color == o.color
                        && (o.bearing - f.bearing_deg.to_radians()).abs() < 3f64.to_radians()
                })
            {
                self.false_count += 1;
                self.falses.push(FalseDetection {
                    image: frame.image.clone(),
                    color: format!("{:?}", o.color),
                    centre_px: o.centre,
                    pixels: o.pixels,
                    distance_m: o.distance,
                });
            }
        }
    }

    /// The score so far.
    pub fn report(&self) -> SetReport {
        let mut be = self.bearing_err.clone();
        let mut be95 = self.bearing_err.clone();
        SetReport {
            frames: self.frames,
            visible_within_15m: self.visible,
            detected_within_15m: self.found,
            detection_rate: self.found as f64 / self.visible.max(1) as f64,
            false_per_frame: self.false_count as f64 / self.frames.max(1) as f64,
            bearing_error_deg: [median(&mut be), quantile(&mut be95, 0.95)],
            distance_error_median: [
                median(&mut self.dist_err.clone()),
                median(&mut self.dist_signed.clone()),
            ],
            distance_error_median_by_band: std::array::from_fn(|b| {
                median(&mut self.dist_err_band[b].clone())
            }),
            detection_rate_by_band: self.band_seen.map(|(v, f)| f as f64 / v.max(1) as f64),
            detection_rate_by_light: self
                .lights
                .iter()
                .map(|(l, v, f)| (l.clone(), *v, *f as f64 / (*v).max(1) as f64))
                .collect(),
            false_detections: self.falses.clone(),
            misses: self.misses.clone(),
        }
    }
}

/// Renders `frames` views with skibot's own renderer as an image set in the layout of
/// [`ImageSet`] (poses and light drawn as in [`evaluate`]), handing each image to `save` with
/// its file name.
pub fn render_set(
    cam_p: &CameraParams,
    ground: Ground,
    render_p: &RenderParams,
    frames: usize,
    seed: u64,
    mut save: impl FnMut(&str, &Image) -> std::io::Result<()>,
) -> std::io::Result<ImageSet> {
    let fences = eval_fences();
    let scene = Scene::with_distractors(ground, fences.clone(), 140.0, render_p, seed);
    let ground = &scene.ground;
    let mut r = Rng(seed ^ 0x5E7);
    let mut img = Image::new(cam_p.width, cam_p.height);
    let mut renderer = Renderer::new();
    let mut out = Vec::with_capacity(frames);
    for k in 0..frames {
        let (pose, light) = draw_view(&mut r, cam_p, ground, 0.8, render_p.randomise);
        let [x, y, _] = pose.position;
        let label = if light.overcast > 2.0 / 3.0 {
            "overcast"
        } else if light.sun_elevation_deg < 27.0 {
            "low_sun"
        } else {
            "sun"
        };
        let cam = Camera::new(cam_p, pose);
        renderer.render(&cam, &scene, &light, seed ^ k as u64, &mut img);
        let name = format!("frame_{k:04}.png");
        save(&name, &img)?;
        let mut truth = Vec::new();
        for f in &fences {
            let z = ground.height(f.x, f.y);
            let centre = cam.project([f.x, f.y, z + 0.21]).map(|(p, _)| p);
            let (dx, dy) = (f.x - x, f.y - y);
            let d = (dx * dx + dy * dy).sqrt();
            if dx <= 0.0 {
                continue;
            }
            let (Some(c), Some(corners)) = (centre, panel_corners(&cam, ground, f)) else {
                continue;
            };
            let inside = panel_in_image(&cam, &corners);
            truth.push(SetFence {
                color: if f.blue {
                    FenceColor::Blue
                } else {
                    FenceColor::Red
                },
                bearing_deg: (dy.atan2(dx) - pose.heading).to_degrees(),
                distance_m: d,
                in_view: inside,
                occluded: false,
                centre_px: c,
                corners_px: corners,
            });
        }
        out.push(SetFrame {
            image: name,
            light: label.into(),
            camera: SetCamera {
                width: cam_p.width,
                height: cam_p.height,
                fov_deg: cam_p.fov_deg,
                pitch_deg: pose.pitch.to_degrees(),
                roll_deg: pose.roll.to_degrees(),
            },
            fences: truth,
        });
    }
    Ok(ImageSet {
        format: SET_FORMAT.into(),
        renderer: "skibot's own renderer (skibot vision export-set)".into(),
        frames: out,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fence(color: FenceColor, bearing_deg: f64, distance_m: f64) -> SetFence {
        SetFence {
            color,
            bearing_deg,
            distance_m,
            in_view: true,
            occluded: false,
            centre_px: [160.0 - bearing_deg * 4.0, 110.0],
            corners_px: [[0.0; 2]; 4],
        }
    }

    fn found(color: FenceColor, bearing_deg: f64, distance: f64) -> Detection {
        Detection {
            color,
            pixels: 40,
            centre: [160.0 - bearing_deg * 4.0, 110.0],
            corners: [[0.0; 2]; 4],
            angle: 0.0,
            bearing: bearing_deg.to_radians(),
            distance,
        }
    }

    #[test]
    fn the_set_score_lists_each_miss_and_each_false_detection() {
        let frame = SetFrame {
            image: "a.png".into(),
            light: "fog".into(),
            camera: SetCamera {
                width: 320,
                height: 200,
                fov_deg: 78.0,
                pitch_deg: 10.0,
                roll_deg: 0.0,
            },
            fences: vec![
                fence(FenceColor::Blue, 5.0, 8.0),
                fence(FenceColor::Red, -10.0, 12.0),
                // beyond 15 m: neither visible nor missed
                fence(FenceColor::Red, 20.0, 18.0),
            ],
        };
        let dets = [
            found(FenceColor::Blue, 5.5, 8.4),
            // the red fence's bearing but blue: false, and the red fence missed
            found(FenceColor::Blue, -10.0, 12.0),
        ];
        let mut s = SetScorer::default();
        s.add(&frame, &dets);
        let r = s.report();
        assert_eq!((r.visible_within_15m, r.detected_within_15m), (2, 1));
        assert_eq!(r.misses.len(), 1);
        assert_eq!(
            (r.misses[0].color.as_str(), r.misses[0].light.as_str()),
            ("Red", "fog")
        );
        assert!((r.misses[0].distance_m - 12.0).abs() < 1e-12);
        assert_eq!(r.false_detections.len(), 1);
        assert!((r.false_per_frame - 1.0).abs() < 1e-12);
        assert!((r.distance_error_median[0] - 0.05).abs() < 1e-12);
        // the one found, 8 m off, in the 5-10 m band; the other bands have none
        let b = r.distance_error_median_by_band;
        assert!(
            (b[1] - 0.05).abs() < 1e-12 && b[0].is_nan() && b[2].is_nan(),
            "{b:?}"
        );
    }
}
