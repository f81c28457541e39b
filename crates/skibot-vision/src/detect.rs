//! The gate detector (paper sections 4 and 6.1): colour segmentation that holds under changing
//! light (chromaticity, not brightness), connected components, a rectangle fitted by second
//! moments in the image turned back by the camera's roll, rejection of blobs that are not
//! fence-shaped, bearing from the image position through the camera model and distance from the
//! known fence width.

use serde::{Deserialize, Serialize};
use skibot_msgs::FenceColor;

use crate::camera::Camera;
use crate::render::Image;

/// Detector parameters (scenario section `[vision]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DetectorParams {
    /// Chromaticity margin of a fence colour over the other channels (0.25: the blue of the sky
    /// stays below it).
    pub chroma_margin: f64,
    /// Largest green share of a red fence's colour (0.22: orange is not red).
    pub red_max_green: f64,
    /// Largest hue of a blue fence, deg (231: the fence is about 225, dark-blue clothing 233).
    pub blue_max_hue_deg: f64,
    /// Darkest pixel considered, sum of channels (60).
    pub min_brightness: u32,
    /// Smallest blob, px (12: a fence about 25 m away).
    pub min_pixels: usize,
    /// Fence-shaped: width over height of the fitted rectangle within this range (0.7, 3.5).
    pub aspect: [f64; 2],
    /// Fence width and height, m (0.6, 0.4).
    pub fence: [f64; 2],
    /// Scale on the measured width (0.95): edge pixels and the poles make a blob about 5 %
    /// wider than the fence (measured with `skibot vision eval`), which would put gates 5 % too
    /// near.
    pub width_correction: f64,
}

impl Default for DetectorParams {
    fn default() -> Self {
        Self {
            chroma_margin: 0.25,
            red_max_green: 0.22,
            blue_max_hue_deg: 231.0,
            min_brightness: 60,
            min_pixels: 12,
            aspect: [0.7, 3.5],
            fence: [0.6, 0.4],
            width_correction: 0.95,
        }
    }
}

/// One fence found in an image.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Detection {
    /// Colour.
    pub color: FenceColor,
    /// Pixels in the blob.
    pub pixels: usize,
    /// Centre, px.
    pub centre: [f64; 2],
    /// Corners of the fitted rectangle, px.
    pub corners: [[f64; 2]; 4],
    /// Angle of the rectangle's long side in the image, rad.
    pub angle: f64,
    /// Bearing from the direction of travel, rad, positive to the left.
    pub bearing: f64,
    /// Distance along the snow, m.
    pub distance: f64,
}

/// The colour tests' constants.
struct Thresholds {
    margin: f32,
    blue_hue: f32,
    red_green: f32,
    dark: f32,
}

/// The detector with its reusable buffers.
#[derive(Debug, Clone, Default)]
pub struct Detector {
    /// Parameters.
    pub p: DetectorParams,
    class: Vec<u8>,
    seen: Vec<bool>,
    stack: Vec<usize>,
}

impl Detector {
    /// A detector.
    pub fn new(p: &DetectorParams) -> Self {
        Self {
            p: p.clone(),
            ..Default::default()
        }
    }

    /// The pixel's class: 0 none, 1 blue, 2 red. The chromaticity tests `c - max(others) >
    /// margin` on `c / (r + g + b)` are made without the division, as `c - max(others) >
    /// margin (r + g + b)`.
    #[inline(always)]
    fn classify(k: &Thresholds, px: [u8; 3]) -> u8 {
        let (r, g, b) = (px[0] as f32, px[1] as f32, px[2] as f32);
        let s = r + g + b;
        let m = k.margin * s;
        // blue: the fence's hue (about 225 deg), not the deeper blue of clothing (about 233
        // deg): hue = 240 - 60 (g - r) / (b - min(r, g)) <= H
        let blue = b - r.max(g) > m && 60.0 * (g - r) >= k.blue_hue * (b - r.min(g));
        let red = r - g.max(b) > m && g < k.red_green * s;
        if s < k.dark {
            0
        } else if blue {
            1
        } else if red {
            2
        } else {
            0
        }
    }

    /// Finds the fences in `img` seen by `cam`, into `out` (cleared first).
    pub fn detect(&mut self, img: &Image, cam: &Camera, out: &mut Vec<Detection>) {
        out.clear();
        let (w, h) = (img.width, img.height);
        let n = w * h;
        self.class.resize(n, 0);
        self.seen.clear();
        self.seen.resize(n, false);
        // room for a blob as large as the image: no allocation once the buffers have grown
        if self.stack.capacity() < n {
            self.stack.reserve(n - self.stack.len());
        }
        let k = Thresholds {
            margin: self.p.chroma_margin as f32,
            blue_hue: (240.0 - self.p.blue_max_hue_deg) as f32,
            red_green: self.p.red_max_green as f32,
            dark: self.p.min_brightness as f32,
        };
        for (c, px) in self.class.iter_mut().zip(&img.rgb) {
            *c = Self::classify(&k, *px);
        }
        let (sr, cr) = cam.pose.roll.sin_cos();
        let [cx, cy] = cam.centre;
        for start in 0..n {
            if self.class[start] == 0 || self.seen[start] {
                continue;
            }
            let cls = self.class[start];
            // flood fill, measuring the blob in the image turned back by the roll: its area, its
            // extent across and its lowest row (the fence stands on the snow)
            let mut cnt = 0usize;
            let mut edge = false;
            let (mut amin, mut amax, mut bmax) =
                (f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY);
            self.stack.clear();
            self.stack.push(start);
            self.seen[start] = true;
            while let Some(i) = self.stack.pop() {
                let (u, v) = ((i % w) as f64 + 0.5 - cx, (i / w) as f64 + 0.5 - cy);
                // the image rolls opposite to the camera: turn back by the roll
                let (a, b) = (cr * u - sr * v, sr * u + cr * v);
                cnt += 1;
                amin = amin.min(a);
                amax = amax.max(a);
                bmax = bmax.max(b);
                let (x, y) = (i % w, i / w);
                edge |= x == 0 || y == 0 || x + 1 == w || y + 1 == h;
                let mut push = |j: usize| {
                    if self.class[j] == cls && !self.seen[j] {
                        self.seen[j] = true;
                        self.stack.push(j);
                    }
                };
                if x > 0 {
                    push(i - 1);
                }
                if x + 1 < w {
                    push(i + 1);
                }
                if y > 0 {
                    push(i - w);
                }
                if y + 1 < h {
                    push(i + w);
                }
            }
            // too small, or cut by the image's border (a partial view has the wrong shape)
            if cnt < self.p.min_pixels || edge {
                continue;
            }
            let k = cnt as f64;
            // the rectangle in the image turned back by the roll: its extent (the poles stand at
            // the fence's ends, so they do not widen it), each side one pixel longer than the
            // span of the pixel centres
            // width: the extent across, and the width a filled panel of the fence's proportions
            // would have for this area; the smaller is the less disturbed by poles and by the
            // pixel grid of a rolled image
            let aspect_panel = self.p.fence[0] / self.p.fence[1];
            let width = (amax - amin + 1.0).min((aspect_panel * k).sqrt());
            // the height of a filled rectangle of the blob's width and area: the thin poles add
            // little area, so this is the panel's height; a tall figure or a lone pole stays tall
            let height = (k / width).max(1.0);
            let (ma, mb) = (0.5 * (amin + amax), bmax + 0.5 - 0.5 * height);
            let aspect = width / height;
            if !(self.p.aspect[0]..=self.p.aspect[1]).contains(&aspect) {
                continue;
            }
            // back to image coordinates
            let (u, v) = (cr * ma + sr * mb + cx, -sr * ma + cr * mb + cy);
            let ray = cam.ray(u, v);
            let az = ray[1].atan2(ray[0]);
            let bearing = wrap(az - cam.pose.heading);
            // the fence faces uphill (its normal is x): seen from azimuth az its width shrinks by
            // |cos az|; depth along the optical axis from the pinhole, then along the ray
            let depth = cam.focal * self.p.fence[0] * az.cos().abs().max(0.2)
                / (width * self.p.width_correction);
            let xn = (u - cx) / cam.focal;
            let distance = depth * (1.0 + xn * xn).sqrt();
            let corner = |da: f64, db: f64| {
                let (a, b) = (ma + da, mb + db);
                [cr * a + sr * b + cx, -sr * a + cr * b + cy]
            };
            let (hw, hh) = (0.5 * width, 0.5 * height);
            out.push(Detection {
                color: if cls == 1 {
                    FenceColor::Blue
                } else {
                    FenceColor::Red
                },
                pixels: cnt,
                centre: [u, v],
                corners: [
                    corner(-hw, -hh),
                    corner(hw, -hh),
                    corner(hw, hh),
                    corner(-hw, hh),
                ],
                angle: -cam.pose.roll,
                bearing,
                distance,
            });
        }
        out.sort_by(|a, b| a.distance.total_cmp(&b.distance));
    }
}

/// Draws each detection's rectangle into `img` (yellow for blue fences, green for red ones),
/// with a cross at its centre.
pub fn annotate(img: &mut Image, detections: &[Detection]) {
    let (w, h) = (img.width as i64, img.height as i64);
    let mut put = |x: f64, y: f64, c: [u8; 3]| {
        let (u, v) = (x.floor() as i64, y.floor() as i64);
        if (0..w).contains(&u) && (0..h).contains(&v) {
            img.rgb[(v * w + u) as usize] = c;
        }
    };
    for d in detections {
        let c = match d.color {
            FenceColor::Blue => [255, 230, 0],
            FenceColor::Red => [0, 230, 60],
        };
        // each side one pixel outside the fitted rectangle, so the fence stays visible
        let m = [
            0.25 * (d.corners[0][0] + d.corners[1][0] + d.corners[2][0] + d.corners[3][0]),
            0.25 * (d.corners[0][1] + d.corners[1][1] + d.corners[2][1] + d.corners[3][1]),
        ];
        let grow = |p: [f64; 2]| {
            let (dx, dy) = (p[0] - m[0], p[1] - m[1]);
            let l = (dx * dx + dy * dy).sqrt().max(1e-9);
            [p[0] + 1.5 * dx / l, p[1] + 1.5 * dy / l]
        };
        for k in 0..4 {
            let (a, b) = (grow(d.corners[k]), grow(d.corners[(k + 1) % 4]));
            let n = ((b[0] - a[0]).abs().max((b[1] - a[1]).abs()).ceil() as usize).clamp(1, 4096);
            for i in 0..=n {
                let f = i as f64 / n as f64;
                put(a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]), c);
            }
        }
        for k in -2..=2 {
            put(d.centre[0] + k as f64, d.centre[1], c);
            put(d.centre[0], d.centre[1] + k as f64, c);
        }
    }
}

fn wrap(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    let x = (a + std::f64::consts::PI).rem_euclid(t) - std::f64::consts::PI;
    if x <= -std::f64::consts::PI {
        x + t
    } else {
        x
    }
}
