//! The gate detector (paper sections 4 and 6.1), made not to depend on one renderer's colours:
//!
//! 1. white balance from the snow: the brightest pixels' median colour is taken as white;
//! 2. each pixel's chromaticity in linear light towards blue and towards red (orange is not red);
//! 3. a ladder of thresholds on each chromaticity: the connected components at every level
//!    (each level searched only inside the components of the level below), so that a fence is
//!    cut out of a bluish snow at a high level and out of fog at a low one;
//! 4. each component's contrast over the ring of pixels around it, and the level nearest its
//!    half-contrast kept (its edges then sit where a blurred edge crosses half way, whatever the
//!    blur), one per place;
//! 5. fence-shaped only: not cut by the border, width over height and how fully the panel fills
//!    its rectangle, measured in the image turned back by the camera's roll (the rectangle of
//!    the paper, rotated by theta + q3 + psi); then its edges found below the pixel (where each
//!    pixel's part covered by the panel crosses a half), and kept only with the fence's
//!    proportions seen from its azimuth and a pole above one of its top corners;
//! 6. bearing from the image position through the camera model and distance from the known
//!    fence width and height.

use serde::{Deserialize, Serialize};
use skibot_msgs::FenceColor;

use crate::camera::Camera;
use crate::render::Image;
use crate::srgb::linear_table;

/// Detector parameters (scenario section `[detector]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DetectorParams {
    /// Share of the pixels darker than the white reference (0.7: the brightest 30 % of the
    /// frame, snow and sky, set the white balance by their median colour).
    pub white_quantile: f64,
    /// The chromaticity thresholds tried, ascending: `(b - max(r, g)) / (r + g + b)` for blue,
    /// `(r - max(g, b)) / (r + g + b)` for red, in white-balanced linear light.
    pub levels: Vec<f64>,
    /// Largest `(g - b) / (r + g + b)` of a red pixel (0.10: orange is not red).
    pub red_max_orange: f64,
    /// Smallest blob, px (20: a fence about 20 m away).
    pub min_pixels: usize,
    /// Fence-shaped: width over height of the fitted rectangle within this range (0.9, 3.0).
    pub aspect: [f64; 2],
    /// Fence-shaped: the rows that carry the panel fill at least this share of its rectangle
    /// (0.75).
    pub min_fill: f64,
    /// Smallest chromaticity contrast of a blob over the ring around it (0.035).
    pub min_contrast: f64,
    /// The contrast asked of a blob is also at least this many times the spread (standard
    /// deviation) of the ring's chromaticity (2; 0: not used): a faint panel in even fog
    /// passes, a faint blob among shading and texture does not.
    pub contrast_noise_factor: f64,
    /// Fence width and height, m (0.6, 0.4).
    pub fence: [f64; 2],
    /// Scale on the measured width (1.0).
    pub width_correction: f64,
    /// How a pixel's share `k` of the chromaticity contrast tells the part `f` of it a panel
    /// covers (0.4): `k = f / (f + (1 - f) r^e)`, `r` the background's brightness over the
    /// panel's; the edges are where `f` crosses a half. A pixel half covered by a dark panel
    /// on bright snow shows less than half the panel's chromaticity, the snow's light diluting
    /// its colour: `e = 1` where the colours mix in linear light, `e = 0` takes `f = k`. 0.4
    /// (with `yaw_deg` 20) is the best of 0.2-0.7 against 10-30 degrees on the tuning vision set
    /// (path traced, denoised, JPEG, which keeps colour at half resolution in gamma-encoded
    /// values; docs/vision-set.md).
    pub edge_mix_exponent: f64,
    /// How far a fence's poles stand above its panel, m (0.7): the detector looks for them
    /// there.
    pub pole_above_m: f64,
    /// A pole above one corner of a panel (0.02; 0: none looked for): a thin upright line
    /// darker or brighter than the background on both sides of it, by at least this share of
    /// the background's brightness at `pole_contrast_distance_m` and nearer, and by this times
    /// that distance over the fence's beyond it (a pole narrower than a pixel shows the less
    /// the farther it is). Where at least two of a frame's panels, and at least half, show
    /// one, those that do not are dropped: a box or a jacket of a fence's colour has no pole.
    /// In a frame whose fences show none, nothing is dropped.
    pub pole_min_contrast: f64,
    /// See `pole_min_contrast`, m (10).
    pub pole_contrast_distance_m: f64,
    /// The panel measured below the pixel: its width over height against the fence's seen
    /// from its azimuth (`fence[0] / fence[1]` times the cosine of the azimuth, at least 0.2)
    /// within this range (0.5, 2.0): a post or a box seen end on is not a fence.
    pub refined_aspect: [f64; 2],
    /// How far a fence may turn from facing straight uphill, deg (20): weighs the distance
    /// from its width against the distance from its height, which the turn does not change
    /// (the width's error also takes in what else moves its side edges, the poles beside
    /// them: the Blender tuning set's fences turn by up to 8 degrees, and 20 weighs its widths
    /// best, with `edge_mix_exponent`).
    pub yaw_deg: f64,
}

impl Default for DetectorParams {
    fn default() -> Self {
        Self {
            white_quantile: 0.7,
            levels: vec![0.04, 0.06, 0.10, 0.16, 0.24, 0.34, 0.46, 0.60],
            red_max_orange: 0.10,
            min_pixels: 20,
            aspect: [0.9, 3.0],
            min_fill: 0.75,
            min_contrast: 0.035,
            contrast_noise_factor: 2.0,
            fence: [0.6, 0.4],
            width_correction: 1.0,
            edge_mix_exponent: 0.4,
            pole_above_m: 0.7,
            pole_min_contrast: 0.02,
            pole_contrast_distance_m: 10.0,
            refined_aspect: [0.5, 2.0],
            yaw_deg: 20.0,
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

/// A pixel box, inclusive-exclusive.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Bbox {
    x0: usize,
    y0: usize,
    x1: usize,
    y1: usize,
}

impl Bbox {
    fn overlaps(&self, o: &Bbox) -> bool {
        self.x0 < o.x1 && o.x0 < self.x1 && self.y0 < o.y1 && o.y0 < self.y1
    }
}

/// A fence-shaped component at one level.
#[derive(Debug, Clone, Copy)]
struct Candidate {
    /// How far the level is from the blob's half-contrast (smaller is better).
    miss: f64,
    bbox: Bbox,
    pixels: usize,
    /// Extent across and lowest row in the image turned back by the roll, px.
    a: [f64; 2],
    b_max: f64,
    /// The panel's width and height, px.
    size: [f64; 2],
    /// Mean chromaticity of the ring around the blob and of the blob.
    contrast: [f64; 2],
    cls: usize,
}

/// A component's measures.
#[derive(Debug, Clone, Copy)]
struct Blob {
    bbox: Bbox,
    pixels: usize,
    edge: bool,
    a: [f64; 2],
    b: [f64; 2],
    chroma_sum: f64,
}

/// The detector with its reusable buffers.
#[derive(Debug, Clone, Default)]
pub struct Detector {
    /// Parameters.
    pub p: DetectorParams,
    /// Chromaticity towards blue and towards red of each pixel.
    chroma: [Vec<f32>; 2],
    /// The component that last took each pixel.
    stamp: Vec<u32>,
    stack: Vec<usize>,
    /// Sine and cosine of the camera's roll and the principal point, px.
    roll: [f64; 4],
    /// Pixels per rolled row of the current component.
    rows: Vec<u32>,
    /// Components to search at the next level, and this level's.
    parents: Vec<Bbox>,
    children: Vec<Bbox>,
    cands: Vec<Candidate>,
    kept: Vec<Candidate>,
    /// Image width and height of the buffers, px.
    dims: (usize, usize),
    /// Each 8-bit value in white-balanced linear light, per channel (this frame's).
    gain: Vec<[f32; 256]>,
    /// Whether each of this frame's detections shows a pole.
    poled: Vec<bool>,
}

impl Detector {
    /// A detector.
    pub fn new(p: &DetectorParams) -> Self {
        Self {
            p: p.clone(),
            ..Default::default()
        }
    }

    /// Stage 1: the white reference, the median colour of the pixels at or above the
    /// `white_quantile` of brightness, in linear light (from every other pixel of every other
    /// row: a quarter of the image tells the snow's colour as well as all of it).
    fn white(&self, img: &Image) -> [f32; 3] {
        let (w, h) = (img.width, img.height);
        // every other pixel of every other row
        let rows = || img.rgb.chunks_exact(w.max(1)).take(h).step_by(2);
        let mut bright = [0u32; 766];
        let mut n = 0u64;
        for row in rows() {
            for px in row.iter().step_by(2) {
                bright[px[0] as usize + px[1] as usize + px[2] as usize] += 1;
            }
            n += row.len().div_ceil(2) as u64;
        }
        let want = (self.p.white_quantile.clamp(0.0, 1.0) * n as f64) as u64;
        let (mut acc, mut cut) = (0u64, 765usize);
        for (s, c) in bright.iter().enumerate() {
            acc += *c as u64;
            if acc > want {
                cut = s;
                break;
            }
        }
        let mut hist = [[0u32; 256]; 3];
        let mut count = 0u64;
        for row in rows() {
            for px in row.iter().step_by(2) {
                if px[0] as usize + px[1] as usize + px[2] as usize >= cut {
                    for k in 0..3 {
                        hist[k][px[k] as usize] += 1;
                    }
                    count += 1;
                }
            }
        }
        let lin = linear_table();
        let mut w = [1f32; 3];
        for k in 0..3 {
            let (mut acc, half) = (0u64, count / 2);
            for (v, c) in hist[k].iter().enumerate() {
                acc += *c as u64;
                if acc > half {
                    w[k] = lin[v].max(1e-3);
                    break;
                }
            }
        }
        w
    }

    /// Stage 2: each pixel's chromaticity towards blue and towards red in white-balanced
    /// linear light; `-1` for red where the pixel is orange.
    fn chromaticity(&mut self, img: &Image) {
        let w = self.white(img);
        let lin = linear_table();
        let g = [1.0 / w[0], 1.0 / w[1], 1.0 / w[2]];
        let orange = self.p.red_max_orange as f32;
        let n = img.rgb.len();
        for c in &mut self.chroma {
            c.resize(n, 0.0);
        }
        let [blue, red] = &mut self.chroma;
        // one table per channel with the white balance in it, so each pixel is three look-ups
        self.gain.resize(3, [0f32; 256]);
        for (k, tk) in self.gain.iter_mut().enumerate() {
            for (v, x) in tk.iter_mut().enumerate() {
                *x = lin[v] * g[k];
            }
        }
        let t = &self.gain;
        // in blocks: the look-ups first, then the arithmetic, which the compiler vectorises
        const B: usize = 64;
        let mut lin_px = [[0f32; B]; 3];
        for ((px, cb), cr) in img
            .rgb
            .chunks(B)
            .zip(blue.chunks_mut(B))
            .zip(red.chunks_mut(B))
        {
            let m = px.len();
            for (k, p) in px.iter().enumerate() {
                lin_px[0][k] = t[0][p[0] as usize];
                lin_px[1][k] = t[1][p[1] as usize];
                lin_px[2][k] = t[2][p[2] as usize];
            }
            let [rs, gs, bs] = &lin_px;
            for k in 0..m {
                let (r, gg, b) = (rs[k], gs[k], bs[k]);
                let inv = 1.0 / (r + gg + b + 1e-4);
                cb[k] = (b - r.max(gg)) * inv;
                let red_c = (r - gg.max(b)) * inv;
                cr[k] = if (gg - b) * inv < orange { red_c } else { -1.0 };
            }
        }
    }

    /// Finds the fences in `img` seen by `cam`, into `out` (cleared first).
    pub fn detect(&mut self, img: &Image, cam: &Camera, out: &mut Vec<Detection>) {
        out.clear();
        let (w, h) = (img.width, img.height);
        let n = w * h;
        if n == 0 {
            return;
        }
        self.chromaticity(img);
        self.dims = (w, h);
        self.stamp.clear();
        self.stamp.resize(n, 0);
        // room for a blob as large as the image: no allocation once the buffers have grown (a
        // fill pushes each pixel at most twice, from the one run above it and the one below
        // that cover its column, and its first pixel once)
        if self.stack.capacity() < 2 * n + 1 {
            self.stack.reserve(2 * n + 1 - self.stack.len());
        }
        let (sr, cr) = cam.pose.roll.sin_cos();
        let [cx, cy] = cam.centre;
        self.roll = [sr, cr, cx, cy];
        self.rows.resize(w + h + 4, 0);
        // at most this many disjoint blobs of `min_pixels` per level: grown once, no
        // allocation afterwards
        let most = n / self.p.min_pixels.max(1) + 1;
        for v in [&mut self.parents, &mut self.children] {
            v.reserve(most.saturating_sub(v.len()));
        }
        let cands = most * self.p.levels.len();
        self.cands.reserve(cands.saturating_sub(self.cands.len()));
        self.kept.reserve(cands.saturating_sub(self.kept.len()));
        self.poled.clear();
        self.poled.reserve(cands.saturating_sub(self.poled.len()));
        let mut id = 0u32;
        for (cls, color) in [(0usize, FenceColor::Blue), (1, FenceColor::Red)] {
            self.cands.clear();
            self.parents.clear();
            self.parents.push(Bbox {
                x0: 0,
                y0: 0,
                x1: w,
                y1: h,
            });
            for li in 0..self.p.levels.len() {
                let t = self.p.levels[li] as f32;
                let base = id + 1;
                self.children.clear();
                for pi in 0..self.parents.len() {
                    let bb = self.parents[pi];
                    for y in bb.y0..bb.y1 {
                        let mut x = bb.x0;
                        while x < bb.x1 {
                            // the next pixel above the level in this row of the parent
                            let row = &self.chroma[cls][y * w + x..y * w + bb.x1];
                            let Some(k) = first(row, |v| v > t) else {
                                break;
                            };
                            x += k;
                            let i = y * w + x;
                            // the run above the level from here is one component's: the
                            // search goes on past its end
                            x += first(&self.chroma[cls][i..y * w + bb.x1], |v| v <= t)
                                .unwrap_or(bb.x1 - x);
                            if self.stamp[i] >= base {
                                continue;
                            }
                            id += 1;
                            let blob = self.fill(cls, i, t, id, w, h);
                            if blob.pixels < self.p.min_pixels {
                                continue;
                            }
                            self.children.push(blob.bbox);
                            if !blob.edge {
                                self.consider(cls, t, id, &blob, w, h);
                            }
                        }
                    }
                }
                std::mem::swap(&mut self.parents, &mut self.children);
                if self.parents.is_empty() {
                    break;
                }
            }
            // stage 4: the best level of each place
            self.cands.sort_by(|a, b| a.miss.total_cmp(&b.miss));
            self.kept.clear();
            for c in &self.cands {
                if !self.kept.iter().any(|k| k.bbox.overlaps(&c.bbox)) {
                    self.kept.push(*c);
                }
            }
            for c in &self.kept {
                if let Some((d, poled)) = self.measure(img, c, color, cam) {
                    out.push(d);
                    self.poled.push(poled);
                }
            }
        }
        // where the frame shows fences with poles (two at least, and at least half of what it
        // found), a panel without is not one; a world whose fences stand without poles loses
        // nothing (a line met by chance above one panel's corner does not make it such a world)
        let poled = self.poled.iter().filter(|p| **p).count();
        if poled >= 2 && 2 * poled >= self.poled.len() {
            let mut k = 0;
            out.retain(|_| {
                k += 1;
                self.poled[k - 1]
            });
        }
        out.sort_by(|a, b| a.distance.total_cmp(&b.distance));
    }

    /// Pixel `(x, y)`'s centre in the image turned back by the camera's roll (the image rolls
    /// opposite to the camera), from the principal point, px.
    #[inline(always)]
    fn turn(&self, x: usize, y: usize) -> (f64, f64) {
        turned(self.roll, x, y)
    }

    /// The point `(a, b)` of the image turned back by the roll (the inverse of
    /// [`Detector::turn`]) between pixel centres: the pixel at its upper left and the point's
    /// fractions toward the next column and row, if all four pixels around it are in the image.
    #[inline(always)]
    fn between(&self, a: f64, b: f64) -> Option<(usize, usize, f64, f64)> {
        let [sr, cr, cx, cy] = self.roll;
        let (w, h) = self.dims;
        let (u, v) = (cr * a + sr * b + cx - 0.5, -sr * a + cr * b + cy - 0.5);
        let (xf, yf) = (u.floor(), v.floor());
        if xf < 0.0 || yf < 0.0 || xf + 1.0 >= w as f64 || yf + 1.0 >= h as f64 {
            return None;
        }
        Some((xf as usize, yf as usize, u - xf, v - yf))
    }

    /// Stage 3: the component of pixels above `t` from `start` (4-connected), stamped `id`,
    /// filled a row's run at a time: each run is stamped and measured at once (its extent in
    /// the turned image is at its ends, the turn being monotonic along a row), and the rows
    /// above and below it searched for the runs it touches.
    fn fill(&mut self, cls: usize, start: usize, t: f32, id: u32, w: usize, h: usize) -> Blob {
        let mut blob = Blob {
            bbox: Bbox {
                x0: usize::MAX,
                y0: usize::MAX,
                x1: 0,
                y1: 0,
            },
            pixels: 0,
            edge: false,
            a: [f64::INFINITY, f64::NEG_INFINITY],
            b: [f64::INFINITY, f64::NEG_INFINITY],
            chroma_sum: 0.0,
        };
        let roll = self.roll;
        let turn = |x: usize, y: usize| turned(roll, x, y);
        let c = &self.chroma[cls];
        let stamp = &mut self.stamp;
        let stack = &mut self.stack;
        stack.clear();
        stack.push(start);
        while let Some(i) = stack.pop() {
            if stamp[i] == id {
                continue;
            }
            let (x, y) = (i % w, i / w);
            let row = y * w;
            // the run through (x, y)
            let (mut x0, mut x1) = (x, x + 1);
            while x0 > 0 && c[row + x0 - 1] > t && stamp[row + x0 - 1] != id {
                x0 -= 1;
            }
            while x1 < w && c[row + x1] > t && stamp[row + x1] != id {
                x1 += 1;
            }
            let mut sum = 0f64;
            for (s, v) in stamp[row + x0..row + x1]
                .iter_mut()
                .zip(&c[row + x0..row + x1])
            {
                *s = id;
                sum += *v as f64;
            }
            // (values between 2^-5 and 1 are multiples of 2^-28, so their sum over fewer than
            // 2^25 pixels is exact in f64, in any order: as pixel by pixel above the default
            // levels; with levels below that only the last bits can differ, the same for the
            // same image)
            blob.chroma_sum += sum;
            blob.pixels += x1 - x0;
            let (a0, b0) = turn(x0, y);
            let (a1, b1) = turn(x1 - 1, y);
            blob.a = [blob.a[0].min(a0.min(a1)), blob.a[1].max(a0.max(a1))];
            blob.b = [blob.b[0].min(b0.min(b1)), blob.b[1].max(b0.max(b1))];
            blob.bbox.x0 = blob.bbox.x0.min(x0);
            blob.bbox.y0 = blob.bbox.y0.min(y);
            blob.bbox.x1 = blob.bbox.x1.max(x1);
            blob.bbox.y1 = blob.bbox.y1.max(y + 1);
            blob.edge |= x0 == 0 || y == 0 || x1 == w || y + 1 == h;
            // the runs of the rows above and below that touch this one
            for ny in [y.wrapping_sub(1), y + 1] {
                if ny >= h {
                    continue;
                }
                let nrow = ny * w;
                let mut inside = false;
                for nx in x0..x1 {
                    let j = nrow + nx;
                    let open = c[j] > t && stamp[j] != id;
                    if open && !inside {
                        stack.push(j);
                    }
                    inside = open;
                }
            }
        }
        blob
    }

    /// Stages 4 and 5: keeps the component `id` as a candidate if it stands out of the ring
    /// around it and is fence-shaped.
    fn consider(&mut self, cls: usize, t: f32, id: u32, blob: &Blob, w: usize, h: usize) {
        let p = &self.p;
        let extent = blob.a[1] - blob.a[0] + 1.0;
        // the rows (turned back by the roll) that carry the panel: at least half as wide as
        // the widest; the poles above and below the panel are not among them
        let b0 = blob.b[0].floor();
        let nrows = ((blob.b[1].floor() - b0) as usize + 1).min(self.rows.len());
        self.rows[..nrows].iter_mut().for_each(|r| *r = 0);
        let (bb, c) = (blob.bbox, &self.chroma[cls]);
        let (mut ring, mut ring2, mut ring_n) = (0f64, 0f64, 0usize);
        let m = 2;
        for y in bb.y0.saturating_sub(m)..(bb.y1 + m).min(h) {
            for x in bb.x0.saturating_sub(m)..(bb.x1 + m).min(w) {
                let i = y * w + x;
                if self.stamp[i] == id {
                    let r = (self.turn(x, y).1.floor() - b0) as usize;
                    if let Some(row) = self.rows.get_mut(r) {
                        *row += 1;
                    }
                } else {
                    // (an orange pixel is -1 toward red: among orange or other colours the
                    // ring's spread is wide, and a blob there must stand out more; measured
                    // better on the tuning set than the spread of the positive side alone,
                    // docs/vision-set.md)
                    let v = c[i].max(-1.0) as f64;
                    ring += v;
                    ring2 += v * v;
                    ring_n += 1;
                }
            }
        }
        let rows = &self.rows[..nrows];
        let widest = rows.iter().copied().max().unwrap_or(0);
        let (mut full_px, mut full_rows) = (0u32, 0u32);
        for &r in rows {
            if 2 * r >= widest {
                full_px += r;
                full_rows += 1;
            }
        }
        // the panel: as wide as its rows on average, as high as the rows that carry it
        let width = full_px as f64 / full_rows.max(1) as f64;
        let height = (full_rows as f64).max(1.0);
        let aspect = width / height;
        if !(p.aspect[0]..=p.aspect[1]).contains(&aspect) {
            return;
        }
        // a fence is a filled rectangle, a tree or a figure is not
        let fill = width / extent;
        if fill < p.min_fill {
            return;
        }
        let inside = blob.chroma_sum / blob.pixels as f64;
        let around = if ring_n > 0 {
            ring / ring_n as f64
        } else {
            0.0
        };
        let spread = if ring_n > 1 {
            (ring2 / ring_n as f64 - around * around).max(0.0).sqrt()
        } else {
            0.0
        };
        if inside - around < p.min_contrast.max(p.contrast_noise_factor * spread) {
            return;
        }
        let half = 0.5 * (inside + around);
        if t as f64 > half + 0.1 {
            return;
        }
        self.cands.push(Candidate {
            miss: (t as f64 - half).abs(),
            bbox: bb,
            pixels: blob.pixels,
            a: blob.a,
            b_max: blob.b[1],
            size: [width, height],
            contrast: [around, inside],
            cls,
        });
    }

    /// The panel's size and centre refined below the pixel and below the ladder's step: each
    /// pixel's part covered by the panel, interpolated between pixel centres, crosses a half at
    /// the panel's edges, found along three lines through its middle rows (the width) and
    /// three through its middle columns (the height), in the image turned back by the roll.
    /// The part covered is not the pixel's share `k` of the chromaticity contrast: a pixel
    /// with a part `f` of a panel (brightness sum `S_p`) over a background (`S_0`) has
    /// `k = f / (f + (1 - f) r)`, `r = S_0 / S_p`, where the colours mix in linear light, the
    /// bright snow's light diluting the dark panel's colour (`edge_mix_exponent` `e` says how
    /// much of that a camera's images show: `r^e` in place of `r`). Counted by `k`, the edges
    /// of a path-traced dark panel sat about 0.4 px inside it on each side (the distance from
    /// the height 4-5 % too far on both vision sets). Returns `[width, height]` and the centre
    /// `[a, b]` in the turned image, px.
    fn refine(&self, img: &Image, c: &Candidate) -> ([f64; 2], [f64; 2]) {
        let (w, h) = self.dims;
        let ch = &self.chroma[c.cls];
        let t = &self.gain;
        let sum = |i: usize| -> f64 {
            let px = img.rgb[i];
            (t[0][px[0] as usize] + t[1][px[1] as usize] + t[2][px[2] as usize]) as f64
        };
        let bb = c.bbox;
        let m = 4;
        let (x0, y0) = (bb.x0.saturating_sub(m), bb.y0.saturating_sub(m));
        let (x1, y1) = ((bb.x1 + m).min(w), (bb.y1 + m).min(h));
        // the background from a ring 2 to 4 px outside the blob's box, clear of its blurred
        // edge: chromaticity and brightness
        let (mut ring, mut ring_s, mut ring_n) = (0.0, 0.0, 0usize);
        for y in y0..y1 {
            for x in x0..x1 {
                let near = x + 2 >= bb.x0 && x < bb.x1 + 2 && y + 2 >= bb.y0 && y < bb.y1 + 2;
                if !near {
                    let i = y * w + x;
                    ring += ch[i].max(-1.0) as f64;
                    ring_s += sum(i);
                    ring_n += 1;
                }
            }
        }
        let (around, s0) = if ring_n > 0 {
            (ring / ring_n as f64, ring_s / ring_n as f64)
        } else {
            (c.contrast[0], 0.0)
        };
        // the panel's own level from the pixels above the half-way mark inside the box
        let half = 0.5 * (around + c.contrast[1]);
        let (mut core, mut core_s, mut core_n) = (0.0, 0.0, 0usize);
        for y in bb.y0..bb.y1 {
            for x in bb.x0..bb.x1 {
                let i = y * w + x;
                let v = ch[i] as f64;
                if v > half {
                    core += v;
                    core_s += sum(i);
                    core_n += 1;
                }
            }
        }
        let [w0, h0] = c.size;
        let (ma, mb) = (0.5 * (c.a[0] + c.a[1]), c.b_max + 0.5 - 0.5 * h0);
        if core_n == 0 || ring_n == 0 {
            return ([w0, h0], [ma, mb]);
        }
        let inside = core / core_n as f64;
        let span = (inside - around).max(1e-6);
        let r = (s0 / (core_s / core_n as f64).max(1e-6)).clamp(0.1, 10.0);
        // each pixel's part covered by the panel from its share `k` of the contrast:
        // `k = f / (f + (1 - f) q)` where the colours mix as `q = r^e` says
        let q = r.powf(self.p.edge_mix_exponent);
        let cover = |x: usize, y: usize| {
            let k = ((ch[y * w + x].max(-1.0) as f64 - around) / span).clamp(0.0, 1.0);
            k * q / (1.0 - k + k * q)
        };
        let level = 0.5;
        // the covered part at a point of the turned image, bilinear between pixel centres
        let at = |a: f64, b: f64| -> f64 {
            let Some((x, y, fx, fy)) = self.between(a, b) else {
                return 0.0;
            };
            (cover(x, y) * (1.0 - fx) + cover(x + 1, y) * fx) * (1.0 - fy)
                + (cover(x, y + 1) * (1.0 - fx) + cover(x + 1, y + 1) * fx) * fy
        };
        // where a line through the panel crosses the level, walking in from each end in
        // quarter pixels: `(near end, far end)` along the line, `None` if it never does
        let cross = |from: f64, to: f64, point: &dyn Fn(f64) -> f64| -> Option<(f64, f64)> {
            let step = 0.25;
            let n = ((to - from) / step).ceil() as usize;
            let edge = |dir: f64, start: f64| -> Option<f64> {
                let mut prev = point(start);
                for k in 1..=n {
                    let s = start + dir * step * k as f64;
                    let v = point(s);
                    if v >= level {
                        let f = ((level - prev) / (v - prev).max(1e-9)).clamp(0.0, 1.0);
                        return Some(s - dir * step * (1.0 - f));
                    }
                    prev = v;
                }
                None
            };
            Some((edge(1.0, from)?, edge(-1.0, to)?))
        };
        // the width along three lines through the panel's middle rows, the height along three
        // through its middle columns, each from 3 px outside the first guess's edges: the mean
        // length between the crossings and the mean of their midpoints, if any line crosses
        let span_of = |along: usize| -> Option<(f64, f64)> {
            let (size, centre) = ([w0, h0], [ma, mb]);
            let across = 1 - along;
            let (mut len, mut mid, mut n) = (0.0, 0.0, 0usize);
            for f in [-0.25, 0.0, 0.25] {
                let off = centre[across] + f * size[across];
                let reach = 0.5 * size[along] + 3.0;
                let point = |s: f64| if along == 0 { at(s, off) } else { at(off, s) };
                if let Some((lo, hi)) = cross(centre[along] - reach, centre[along] + reach, &point)
                {
                    if hi > lo {
                        len += hi - lo;
                        mid += 0.5 * (lo + hi);
                        n += 1;
                    }
                }
            }
            (n > 0).then(|| (len / n as f64, mid / n as f64))
        };
        let (Some((width, ca)), Some((height, cb))) = (span_of(0), span_of(1)) else {
            return ([w0, h0], [ma, mb]);
        };
        let width = width.clamp(0.5 * w0, 2.0 * w0);
        let height = height.clamp(0.5 * h0, 2.0 * h0);
        ([width, height], [ca, cb])
    }

    /// Whether a pole stands above one of the panel's top corners (centre `[a, b]` and size
    /// in the turned image, px), by at least `need`: along it, the mean over its length of
    /// how much a point differs from the points 2.5 px either side of it when it differs from
    /// both the same way, less their own difference (a thin line, not an edge), over the
    /// background's brightness; at a few places from half a pixel inside the corner to 2 px
    /// out, the first that shows one ends the search.
    fn has_pole(&self, img: &Image, centre: [f64; 2], size: [f64; 2], need: f64) -> bool {
        let (w, h) = self.dims;
        let t = &self.gain;
        // white-balanced linear light at a point of the turned image, bilinear
        let rgb = |a: f64, b: f64| -> Option<[f64; 3]> {
            let (x, y, fx, fy) = self.between(a, b)?;
            let px = |x: usize, y: usize, k: usize| t[k][img.rgb[y * w + x][k] as usize] as f64;
            Some(std::array::from_fn(|k| {
                (px(x, y, k) * (1.0 - fx) + px(x + 1, y, k) * fx) * (1.0 - fy)
                    + (px(x, y + 1, k) * (1.0 - fx) + px(x + 1, y + 1, k) * fx) * fy
            }))
        };
        let dist = |p: [f64; 3], q: [f64; 3]| {
            ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt()
        };
        let [width, height] = size;
        let top = centre[1] - 0.5 * height;
        let length = 0.8 * self.p.pole_above_m / self.p.fence[1] * height;
        // (never longer than the image: a fence setting far from the real one must not make
        // the search endless)
        let steps = (((length - 1.5) / 0.5).floor().max(1.0) as usize).min(2 * (w + h));
        for side in [-1.0, 1.0] {
            for k in 0..=10 {
                let a = centre[0] + side * (0.5 * width - 0.5 + 0.25 * k as f64);
                let (mut sum, mut n) = (0.0, 0usize);
                for j in 0..=steps {
                    let b = top - 1.5 - 0.5 * j as f64;
                    let (Some(v), Some(q1), Some(q2)) =
                        (rgb(a, b), rgb(a - 2.5, b), rgb(a + 2.5, b))
                    else {
                        continue;
                    };
                    let (d1, d2) = (
                        [v[0] - q1[0], v[1] - q1[1], v[2] - q1[2]],
                        [v[0] - q2[0], v[1] - q2[1], v[2] - q2[2]],
                    );
                    let same = d1[0] * d2[0] + d1[1] * d2[1] + d1[2] * d2[2] > 0.0;
                    let line = if same {
                        (dist(v, q1).min(dist(v, q2)) - dist(q1, q2)).max(0.0)
                    } else {
                        0.0
                    };
                    let bg = (q1[0] + q1[1] + q1[2] + q2[0] + q2[1] + q2[2]) / 6.0;
                    sum += line / bg.max(1e-3);
                    n += 1;
                }
                if n >= 2 && sum / n as f64 >= need {
                    return true;
                }
            }
        }
        false
    }

    /// Stages 5 (the panel below the pixel, its proportions and poles) and 6 (bearing and
    /// distance) of a kept candidate; `None` if it is not a fence after all.
    fn measure(
        &self,
        img: &Image,
        c: &Candidate,
        color: FenceColor,
        cam: &Camera,
    ) -> Option<(Detection, bool)> {
        let (sr, cr) = cam.pose.roll.sin_cos();
        let [cx, cy] = cam.centre;
        let ([width, height], [ma, mb]) = self.refine(img, c);
        // back to image coordinates
        let (u, v) = (cr * ma + sr * mb + cx, -sr * ma + cr * mb + cy);
        let ray = cam.ray(u, v);
        let az = ray[1].atan2(ray[0]);
        let bearing = wrap(az - cam.pose.heading);
        // the fence faces uphill (its normal is x), so seen from azimuth az its width shrinks
        // by |cos az|: a fence has the fence's proportions, seen from where it stands
        let foreshortening = az.cos().abs().max(0.2);
        let expected = self.p.fence[0] / self.p.fence[1] * foreshortening;
        let ratio = width / height.max(1e-9) / expected;
        if !(self.p.refined_aspect[0]..=self.p.refined_aspect[1]).contains(&ratio) {
            return None;
        }
        // from the width: depth along the optical axis from the pinhole, then along the ray
        let depth =
            cam.focal * self.p.fence[0] * foreshortening / (width * self.p.width_correction);
        let xn = (u - cx) / cam.focal;
        let by_width = depth * (1.0 + xn * xn).sqrt();
        // from the height: the panel is upright, so the tangents of the angles below the
        // horizontal of its top and bottom edges differ by its height over its horizontal
        // distance, whatever the camera's pitch, roll and the fence's yaw
        let below = |db: f64| {
            let (a, b) = (ma, mb + db);
            let r = cam.ray(cr * a + sr * b + cx, -sr * a + cr * b + cy);
            -r[2] / r[0].hypot(r[1]).max(1e-9)
        };
        let spread = below(0.5 * height) - below(-0.5 * height);
        let by_height = if spread > 1e-6 {
            self.p.fence[1] / spread
        } else {
            by_width
        };
        // each weighed by its pixel error (half a pixel on each edge) and the width also by
        // the fence's unknown yaw (`yaw_deg`)
        let ew = (0.5 / width).powi(2) + (self.p.yaw_deg.to_radians() * az.tan().abs()).powi(2);
        let eh = (0.5 / height).powi(2);
        let distance = (by_width / ew + by_height / eh) / (1.0 / ew + 1.0 / eh);
        // whether it shows a pole (`detect` keeps only those that do where any does)
        let d0 = self.p.pole_contrast_distance_m;
        let need = self.p.pole_min_contrast * (d0 / distance.max(1e-3)).min(1.0);
        let poled = need > 0.0 && self.has_pole(img, [ma, mb], [width, height], need);
        let corner = |da: f64, db: f64| {
            let (a, b) = (ma + da, mb + db);
            [cr * a + sr * b + cx, -sr * a + cr * b + cy]
        };
        let (hw, hh) = (0.5 * width, 0.5 * height);
        let d = Detection {
            color,
            pixels: c.pixels,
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
        };
        Some((d, poled))
    }
}

/// Pixel `(x, y)`'s centre turned back by the roll `[sin, cos, cx, cy]` (see
/// [`Detector::turn`]).
#[inline(always)]
fn turned([sr, cr, cx, cy]: [f64; 4], x: usize, y: usize) -> (f64, f64) {
    let (u, v) = (x as f64 + 0.5 - cx, y as f64 + 0.5 - cy);
    (cr * u - sr * v, sr * u + cr * v)
}

/// The first of `row` for which `test` holds, looked for 16 at a time (a search the compiler
/// vectorises).
#[inline(always)]
fn first(row: &[f32], test: impl Fn(f32) -> bool) -> Option<usize> {
    let mut chunks = row.chunks_exact(16);
    let mut at = 0;
    for c in &mut chunks {
        if c.iter().fold(false, |any, &v| any | test(v)) {
            return c.iter().position(|&v| test(v)).map(|k| at + k);
        }
        at += 16;
    }
    chunks
        .remainder()
        .iter()
        .position(|&v| test(v))
        .map(|k| at + k)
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::{CameraParams, Pose};
    use crate::srgb;

    /// The run-at-a-time fill measures each component as the definition does, pixel by
    /// pixel: the same pixels stamped, count, bounding box, edge, extents in the turned
    /// image and chromaticity sum, on random fields at several rolls.
    #[test]
    fn the_fill_measures_each_component_as_pixel_by_pixel() {
        let (w, h) = (37usize, 23usize);
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 40) as f32 / (1u64 << 24) as f32
        };
        for trial in 0..40 {
            let mut det = Detector::new(&DetectorParams::default());
            let roll = -0.6 + 0.03 * trial as f64;
            det.roll = [roll.sin(), roll.cos(), 18.3, 11.7];
            det.dims = (w, h);
            // blobs of every shape: a smooth field plus noise, thresholded
            let field: Vec<f32> = (0..w * h)
                .map(|i| {
                    let (x, y) = ((i % w) as f32, (i / w) as f32);
                    0.3 * ((x * 0.4 + trial as f32).sin() * (y * 0.5).cos()) + 0.4 * next()
                })
                .collect();
            det.chroma = [field.clone(), field.clone()];
            det.stamp = vec![0; w * h];
            let t = 0.2f32;
            let mut id = 0;
            for start in 0..w * h {
                if field[start] <= t || det.stamp[start] != 0 {
                    continue;
                }
                id += 1;
                let blob = det.fill(0, start, t, id, w, h);
                // the definition: every 4-connected pixel above t, one at a time
                let mut seen = vec![false; w * h];
                let mut todo = vec![start];
                seen[start] = true;
                let (mut n, mut sum, mut edge) = (0usize, 0f64, false);
                let (mut a, mut b) = (
                    [f64::INFINITY, -f64::INFINITY],
                    [f64::INFINITY, -f64::INFINITY],
                );
                let mut bb = [usize::MAX, usize::MAX, 0, 0];
                while let Some(i) = todo.pop() {
                    let (x, y) = (i % w, i / w);
                    assert_eq!(det.stamp[i], id, "pixel {x},{y} of component {id} stamped");
                    n += 1;
                    sum += field[i] as f64;
                    let (u, v) = det.turn(x, y);
                    a = [a[0].min(u), a[1].max(u)];
                    b = [b[0].min(v), b[1].max(v)];
                    bb = [
                        bb[0].min(x),
                        bb[1].min(y),
                        bb[2].max(x + 1),
                        bb[3].max(y + 1),
                    ];
                    edge |= x == 0 || y == 0 || x + 1 == w || y + 1 == h;
                    let mut near = vec![];
                    if x > 0 {
                        near.push(i - 1);
                    }
                    if x + 1 < w {
                        near.push(i + 1);
                    }
                    if y > 0 {
                        near.push(i - w);
                    }
                    if y + 1 < h {
                        near.push(i + w);
                    }
                    for j in near {
                        if field[j] > t && !seen[j] {
                            seen[j] = true;
                            todo.push(j);
                        }
                    }
                }
                let stamped = det.stamp.iter().filter(|&&s| s == id).count();
                assert_eq!(
                    (blob.pixels, stamped),
                    (n, n),
                    "component {id}, trial {trial}"
                );
                assert_eq!(blob.chroma_sum, sum);
                assert_eq!((blob.a, blob.b, blob.edge), (a, b, edge));
                let bbox = blob.bbox;
                assert_eq!([bbox.x0, bbox.y0, bbox.x1, bbox.y1], bb);
            }
            assert!(id > 3, "trial {trial} has components to fill: {id}");
        }
    }

    /// The vectorised search finds the first match as a plain one does, whatever the length.
    #[test]
    fn the_search_finds_the_first_match_at_every_length() {
        for len in [0usize, 1, 15, 16, 17, 31, 32, 33, 100] {
            for at in 0..=len {
                let row: Vec<f32> = (0..len).map(|k| if k == at { 1.0 } else { 0.0 }).collect();
                let want = row.iter().position(|&v| v > 0.5);
                assert_eq!(
                    first(&row, |v| v > 0.5),
                    want,
                    "length {len}, match at {at}"
                );
            }
        }
    }

    /// A navy panel `[x0, x1] x [y0, y1]` (px, continuous) on white snow, each pixel the part
    /// of it the panel covers mixed in linear light.
    fn panel_on_snow(x0: f64, x1: f64, y0: f64, y1: f64) -> Image {
        let (w, h) = (320, 200);
        let mut img = Image::new(w, h);
        let lin = srgb::linear_table();
        let (snow, panel) = ([235u8, 238, 245], [20u8, 40, 150]);
        for y in 0..h {
            for x in 0..w {
                let fx = ((x as f64 + 1.0).min(x1) - (x as f64).max(x0)).clamp(0.0, 1.0);
                let fy = ((y as f64 + 1.0).min(y1) - (y as f64).max(y0)).clamp(0.0, 1.0);
                let f = (fx * fy) as f32;
                img.rgb[y * w + x] = std::array::from_fn(|k| {
                    srgb::encode(f * lin[panel[k] as usize] + (1.0 - f) * lin[snow[k] as usize])
                });
            }
        }
        img
    }

    /// Darkens the columns `[x0, x1]` (px, continuous) from row `y1` up to `y0` to grey, by
    /// the part of each pixel they cover, in linear light.
    fn pole(img: &mut Image, x0: f64, x1: f64, y0: usize, y1: usize) {
        let lin = srgb::linear_table();
        let grey = lin[90];
        for y in y0..y1 {
            for x in (x0.floor() as usize)..=(x1.floor() as usize) {
                let f = ((x as f64 + 1.0).min(x1) - (x as f64).max(x0)).clamp(0.0, 1.0) as f32;
                let px = &mut img.rgb[y * img.width + x];
                *px = px.map(|c| srgb::encode(f * grey + (1.0 - f) * lin[c as usize]));
            }
        }
    }

    fn found(img: &Image) -> usize {
        let cam = Camera::new(&CameraParams::default(), Pose::default());
        let mut det = Detector::new(&DetectorParams::default());
        let mut out = Vec::new();
        det.detect(img, &cam, &mut out);
        out.len()
    }

    /// Paints a navy panel `[x0, x1] x [y0, y1]` (px, continuous) into `img`, each pixel the
    /// part of it the panel covers mixed in linear light with what it showed.
    fn paint_panel(img: &mut Image, x0: f64, x1: f64, y0: f64, y1: f64) {
        let lin = srgb::linear_table();
        let panel = [20u8, 40, 150];
        let w = img.width;
        for y in (y0.floor() as usize)..=(y1.floor() as usize) {
            for x in (x0.floor() as usize)..=(x1.floor() as usize) {
                let fx = ((x as f64 + 1.0).min(x1) - (x as f64).max(x0)).clamp(0.0, 1.0);
                let fy = ((y as f64 + 1.0).min(y1) - (y as f64).max(y0)).clamp(0.0, 1.0);
                let f = (fx * fy) as f32;
                let px = &mut img.rgb[y * w + x];
                *px = std::array::from_fn(|k| {
                    srgb::encode(f * lin[panel[k] as usize] + (1.0 - f) * lin[px[k] as usize])
                });
            }
        }
    }

    /// Where the frame's fences have poles, a panel of their colour and size without is not
    /// taken for one; where none has, panels are fences.
    #[test]
    fn a_panel_without_poles_is_not_a_fence_where_the_fences_have_them() {
        let mut img = panel_on_snow(0.0, 0.0, 0.0, 0.0);
        // three panels of a fence about 10 m away, 12 x 8 px
        let at = [(60.3, 100.4), (150.3, 100.4), (240.3, 100.4)];
        for (x0, y0) in at {
            paint_panel(&mut img, x0, x0 + 12.0, y0, y0 + 8.0);
        }
        assert_eq!(found(&img), 3, "a world whose fences stand without poles");
        // the first two with a pole each, the third without: a box
        for (x0, _) in &at[..2] {
            pole(&mut img, x0 - 0.6, x0 - 0.2, 85, 101);
        }
        let cam = Camera::new(&CameraParams::default(), Pose::default());
        let mut det = Detector::new(&DetectorParams::default());
        let mut out = Vec::new();
        det.detect(&img, &cam, &mut out);
        assert_eq!(out.len(), 2, "{out:?}");
        assert!(out.iter().all(|d| d.centre[0] < 200.0), "{out:?}");
        // one pole met by chance (on the first panel only) does not make a world of poles
        let mut img = panel_on_snow(0.0, 0.0, 0.0, 0.0);
        for (x0, y0) in at {
            paint_panel(&mut img, x0, x0 + 12.0, y0, y0 + 8.0);
        }
        pole(&mut img, at[0].0 - 0.6, at[0].0 - 0.2, 85, 101);
        assert_eq!(found(&img), 3);
    }

    /// The pole test on one panel: none without a pole, one with a pole 0.4 px wide on either
    /// side.
    #[test]
    fn a_pole_narrower_than_a_pixel_is_seen_above_a_corner() {
        // 12 x 8 px: a fence about 10 m away, its poles 0.4 px wide, 15 px above the panel
        let (x0, y0) = (150.3, 100.4);
        let cam = Camera::new(&CameraParams::default(), Pose::default());
        let [cx, cy] = cam.centre;
        let sees = |img: &Image| {
            let mut det = Detector::new(&DetectorParams::default());
            let mut out = Vec::new();
            det.detect(img, &cam, &mut out);
            let centre = [x0 + 6.0 - cx, y0 + 4.0 - cy];
            det.has_pole(img, centre, [12.0, 8.0], 0.02)
        };
        let mut img = panel_on_snow(x0, x0 + 12.0, y0, y0 + 8.0);
        assert!(!sees(&img), "a box of the fence's colour");
        pole(&mut img, x0 - 0.6, x0 - 0.2, 85, 101);
        assert!(sees(&img), "a pole on the left");
        let mut img = panel_on_snow(x0, x0 + 12.0, y0, y0 + 8.0);
        pole(&mut img, x0 + 12.2, x0 + 12.6, 85, 101);
        assert!(sees(&img), "a pole on the right");
    }

    /// The detection's width, height and top-left corner, px, with the camera rolled by
    /// `roll` (rad).
    fn measured_rolled(img: &Image, exponent: f64, roll: f64) -> ([f64; 2], [f64; 2]) {
        let cam = Camera::new(
            &CameraParams::default(),
            Pose {
                roll,
                ..Default::default()
            },
        );
        let mut det = Detector::new(&DetectorParams {
            edge_mix_exponent: exponent,
            pole_min_contrast: 0.0,
            ..Default::default()
        });
        let mut out = Vec::new();
        det.detect(img, &cam, &mut out);
        assert_eq!(out.len(), 1, "{out:?}");
        let c = out[0].corners;
        let d = |p: [f64; 2], q: [f64; 2]| (p[0] - q[0]).hypot(p[1] - q[1]);
        ([d(c[1], c[0]), d(c[3], c[0])], c[0])
    }

    fn measured(img: &Image, exponent: f64) -> [f64; 2] {
        measured_rolled(img, exponent, 0.0).0
    }

    #[test]
    fn edges_mixed_in_linear_light_are_found_where_the_panel_ends() {
        // 18.4 x 12.3 px, its edges at every phase of the pixel grid
        for (x0, y0) in [(150.0, 90.0), (150.3, 90.6), (149.7, 90.25)] {
            let (pw, ph) = (18.4, 12.3);
            let img = panel_on_snow(x0, x0 + pw, y0, y0 + ph);
            // at the level a half-covered pixel shows in linear light (e = 1), in its place
            let ([w, h], tl) = measured_rolled(&img, 1.0, 0.0);
            assert!(
                (tl[0] - x0).abs() < 0.15 && (tl[1] - y0).abs() < 0.15,
                "{tl:?} at {x0}, {y0}"
            );
            assert!(
                (w - pw).abs() < 0.2 && (h - ph).abs() < 0.2,
                "{w} x {h} at {x0}, {y0}"
            );
            // at half the contrast (e = 0) the dark panel's edges come out inside it
            let [w0, h0] = measured(&img, 0.0);
            assert!(w0 < pw - 0.25 && h0 < ph - 0.2, "{w0} x {h0}");
        }
    }

    /// Any image, of any size down to a pixel, with any roll: the detector neither panics nor
    /// reports a non-finite fence (random blocks of fence colours, black and white on snow,
    /// noise).
    #[test]
    fn any_image_is_searched_without_a_panic() {
        let mut state = 0x9E37_79B9_7F4A_7C15u64;
        let mut next = move || {
            // splitmix64
            state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = state;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^ (z >> 31)
        };
        let mut det = Detector::new(&DetectorParams::default());
        let mut out = Vec::new();
        for _ in 0..400 {
            let (w, h) = (1 + (next() % 64) as usize, 1 + (next() % 48) as usize);
            let mut img = Image::new(w, h);
            let base = [235u8, 238, 245];
            img.rgb.iter_mut().for_each(|p| *p = base);
            for _ in 0..(next() % 6) {
                let col = match next() % 4 {
                    0 => [20, 40, 150],
                    1 => [170, 25, 30],
                    2 => [0, 0, 0],
                    _ => [255, 255, 255],
                };
                let (x0, y0) = ((next() as usize) % w, (next() as usize) % h);
                let (bw, bh) = (1 + (next() as usize) % 30, 1 + (next() as usize) % 20);
                for y in y0..(y0 + bh).min(h) {
                    for x in x0..(x0 + bw).min(w) {
                        img.rgb[y * w + x] = col;
                    }
                }
            }
            if next() % 3 == 0 {
                img.rgb
                    .iter_mut()
                    .for_each(|p| *p = p.map(|c| c ^ (next() as u8 & 0x1F)));
            }
            let roll = (next() % 2001) as f64 / 1000.0 - 1.0;
            let cam = Camera::new(
                &CameraParams {
                    width: w,
                    height: h,
                    ..Default::default()
                },
                Pose {
                    roll,
                    ..Default::default()
                },
            );
            det.detect(&img, &cam, &mut out);
            for d in &out {
                assert!(d.distance.is_finite() && d.bearing.is_finite(), "{d:?}");
                assert!(d.corners.iter().flatten().all(|v| v.is_finite()), "{d:?}");
            }
        }
    }

    /// A panel drawn turned by the image's roll (the camera rolled by `roll`, the image the
    /// other way) is measured along its own sides, not the image's rows.
    #[test]
    fn a_rolled_panel_is_measured_along_its_own_sides() {
        let (w, h) = (320usize, 200usize);
        let [cx, cy] = Camera::new(&CameraParams::default(), Pose::default()).centre;
        let roll = 0.3f64;
        let (sr, cr) = roll.sin_cos();
        let (pw, ph, ca, cb) = (24.0, 16.0, 10.0, 8.0);
        let lin = srgb::linear_table();
        let (snow, panel) = ([235u8, 238, 245], [20u8, 40, 150]);
        let mut img = Image::new(w, h);
        // each pixel's covered part from 8 x 8 samples, in the turned image's coordinates
        for y in 0..h {
            for x in 0..w {
                let mut n = 0;
                for j in 0..8 {
                    for i in 0..8 {
                        let u = x as f64 + (i as f64 + 0.5) / 8.0 - cx;
                        let v = y as f64 + (j as f64 + 0.5) / 8.0 - cy;
                        let (a, b) = (cr * u - sr * v, sr * u + cr * v);
                        if (a - ca).abs() <= 0.5 * pw && (b - cb).abs() <= 0.5 * ph {
                            n += 1;
                        }
                    }
                }
                let f = n as f32 / 64.0;
                img.rgb[y * w + x] = std::array::from_fn(|k| {
                    srgb::encode(f * lin[panel[k] as usize] + (1.0 - f) * lin[snow[k] as usize])
                });
            }
        }
        let ([mw, mh], _) = measured_rolled(&img, 1.0, roll);
        assert!(
            (mw - pw).abs() < 0.3 && (mh - ph).abs() < 0.3,
            "{mw} x {mh}"
        );
        // with the roll taken the wrong way it is not measured so (if found at all)
        let wrong = Camera::new(
            &CameraParams::default(),
            Pose {
                roll: -roll,
                ..Default::default()
            },
        );
        let mut det = Detector::new(&DetectorParams {
            edge_mix_exponent: 1.0,
            pole_min_contrast: 0.0,
            ..Default::default()
        });
        let mut out = Vec::new();
        det.detect(&img, &wrong, &mut out);
        let as_drawn = out.iter().any(|d| {
            let c = d.corners;
            let mw = (c[1][0] - c[0][0]).hypot(c[1][1] - c[0][1]);
            let mh = (c[3][0] - c[0][0]).hypot(c[3][1] - c[0][1]);
            (mw - pw).abs() < 0.3 && (mh - ph).abs() < 0.3
        });
        assert!(!as_drawn, "{out:?}");
    }
}
