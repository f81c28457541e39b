//! A small software renderer of the robot's view: the slope's own heightfield (the same surface
//! the plant skis on, shaded from its normals, with a snow texture and fog), the sky, the gates
//! as blue and red fences with their poles, distractors (trees, coloured markers), the robot
//! itself for the chase view, under varying light with exposure and sensor noise.
//! Deterministic for a seed.

use serde::{Deserialize, Serialize};

use crate::camera::Camera;
use crate::srgb;

/// Lighting and image conditions (scenario section `[light]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Light {
    /// Sun elevation, deg (35).
    pub sun_elevation_deg: f64,
    /// Sun azimuth from +x toward +y, deg (150).
    pub sun_azimuth_deg: f64,
    /// Overcast, 0 (clear) to 1 (flat light) (0.2).
    pub overcast: f64,
    /// Exposure gain (1).
    pub exposure: f64,
    /// Sensor noise, standard deviation in 8-bit levels (3; at most 50).
    pub noise: f64,
    /// White balance of the camera, -1 (cool: blue gained 15 %, red cut as much) to 1 (warm)
    /// (0).
    pub white_balance: f64,
}

impl Default for Light {
    fn default() -> Self {
        Self {
            sun_elevation_deg: 35.0,
            sun_azimuth_deg: 150.0,
            overcast: 0.2,
            exposure: 1.0,
            noise: 3.0,
            white_balance: 0.0,
        }
    }
}

/// What the renderer draws besides the camera's own parameters (scenario section `[render]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RenderParams {
    /// Cell of the heightfield the renderer samples from the terrain, m (0.1: the terrain's
    /// irregularities down to their shortest wavelength, 0.5 m).
    pub ground_cell_m: f64,
    /// How far the drawn snow may lie from the heightfield, px (0.5): where the reference
    /// plane's hit is farther off, the hit is refined on the grid. 1 px renders a default
    /// vision run about a fifth faster.
    pub surface_tolerance_px: f64,
    /// Trees and coloured markers beside the course (true).
    pub distractors: bool,
    /// Mean spacing of the trees along the slope, m (6).
    pub tree_spacing_m: f64,
    /// Markers (orange boxes, dark-blue figures) per metre of slope (1/15).
    pub markers_per_m: f64,
    /// Keep every n-th camera frame of a run as PNG in its directory (0: none).
    pub keep_every: u64,
    /// Keep every n-th frame of the chase view (the paper's environment camera, fig. 11) as
    /// PNG in the run's directory (0: none).
    pub chase_every: u64,
    /// Draw the detections into the kept camera frames (false).
    pub annotate: bool,
    /// Chase camera: distance behind the robot, m (3.5).
    pub chase_distance_m: f64,
    /// Chase camera: height above the snow, m (1.8).
    pub chase_height_m: f64,
    /// Domain randomisation (false): each fence's colour drawn from the seed (faded, deep or
    /// bright blues and reds), panels shaded by the sun like the robot's boxes (so some stand
    /// in their own shade), boxes of the fences' own colours on the snow beside the course, and
    /// in `vision eval` the white balance drawn per frame; the detector then meets more than
    /// the colours it was made with.
    pub randomise: bool,
}

impl Default for RenderParams {
    fn default() -> Self {
        Self {
            ground_cell_m: 0.1,
            surface_tolerance_px: 0.5,
            distractors: true,
            tree_spacing_m: 6.0,
            markers_per_m: 1.0 / 15.0,
            keep_every: 0,
            chase_every: 0,
            annotate: false,
            chase_distance_m: 3.5,
            chase_height_m: 1.8,
            randomise: false,
        }
    }
}

/// The snow surface as the renderer sees it: a reference plane `z = a + b_x x + b_y y` and,
/// on a regular grid, the surface's height above it (bilinear between grid points, so the
/// surface is the heightfield mesh of the grid). Outside the grid the plane continues. Coarser
/// copies of the grid (each the 2 x 2 means of the one before) serve distant pixels, whose
/// footprint on the snow spans many cells.
#[derive(Debug, Clone, PartialEq)]
pub struct Ground {
    /// `[a, b_x, b_y]` of the reference plane.
    pub plane: [f64; 3],
    /// x of column 0, m.
    pub x0: f64,
    /// y of row 0, m.
    pub y0: f64,
    /// The grid and its coarser copies, finest first (empty for a plane).
    pub levels: Vec<GridLevel>,
}

/// One resolution of the ground's heightfield.
#[derive(Debug, Clone, PartialEq)]
pub struct GridLevel {
    /// Cell, m.
    pub cell: f64,
    /// `1 / cell`, 1/m.
    pub inv_cell: f64,
    /// Columns (along x).
    pub ncols: usize,
    /// Rows (along y).
    pub nrows: usize,
    /// Height above the plane at the grid points, column by column (`dev[c * nrows + r]`), m.
    pub dev: Vec<f32>,
    /// Lowest and highest point above the plane, m, and the steepest slope of the bilinear
    /// surface in any cell.
    pub min_dev: f32,
    /// See `min_dev`.
    pub max_dev: f32,
    /// See `min_dev`.
    pub max_slope: f32,
}

impl GridLevel {
    /// A level from its points, with their bounds.
    fn new(cell: f64, ncols: usize, nrows: usize, dev: Vec<f32>) -> Self {
        let (mut lo, mut hi, mut slope) = (0.0f32, 0.0f32, 0.0f32);
        for c in 0..ncols {
            for r in 0..nrows {
                let i = c * nrows + r;
                lo = lo.min(dev[i]);
                hi = hi.max(dev[i]);
                if r + 1 < nrows && c + 1 < ncols {
                    let sx = (dev[i + nrows] - dev[i])
                        .abs()
                        .max((dev[i + nrows + 1] - dev[i + 1]).abs());
                    let sy = (dev[i + 1] - dev[i])
                        .abs()
                        .max((dev[i + nrows + 1] - dev[i + nrows]).abs());
                    slope = slope.max((sx * sx + sy * sy).sqrt() / cell as f32);
                }
            }
        }
        Self {
            cell,
            inv_cell: 1.0 / cell,
            ncols,
            nrows,
            dev,
            min_dev: lo,
            max_dev: hi,
            max_slope: slope * 1.01 + 1e-6,
        }
    }

    /// Height above the plane and its gradient at grid coordinates `(x, y)` from the grid's
    /// origin, m (zero outside the grid).
    #[inline(always)]
    fn sample(&self, x: f64, y: f64) -> (f64, f64, f64) {
        let inv = self.inv_cell;
        let fx = x * inv;
        let fy = y * inv;
        if !(fx >= 0.0 && fy >= 0.0) {
            return (0.0, 0.0, 0.0);
        }
        // the cell: round(f - 1/2), the floor but at the cells' edges, where either cell gives
        // the same value
        let (ci, ri) = (round_i(fx - 0.5), round_i(fy - 0.5));
        if ci < 0 || ri < 0 || ci + 1 >= self.ncols as i64 || ri + 1 >= self.nrows as i64 {
            return (0.0, 0.0, 0.0);
        }
        let (c, r) = (ci as usize, ri as usize);
        let (tx, ty) = (fx - ci as f64, fy - ri as f64);
        // column-major: neighbours across the slope (in y) are next to each other in memory,
        // as the pixels of an image row mostly are on the snow
        let i = c * self.nrows + r;
        let z00 = self.dev[i] as f64;
        let z01 = self.dev[i + 1] as f64;
        let z10 = self.dev[i + self.nrows] as f64;
        let z11 = self.dev[i + self.nrows + 1] as f64;
        let a = z00 + (z10 - z00) * tx;
        let b = z01 + (z11 - z01) * tx;
        (
            a + (b - a) * ty,
            ((z10 - z00) + (z11 - z10 - z01 + z00) * ty) * inv,
            (b - a) * inv,
        )
    }

    /// The grid of every second point, each the [1/4, 1/2, 1/4] mean of its neighbours along
    /// both axes (so its points stay where the finer grid's are), or `None` when this one is
    /// already small.
    fn coarser(&self) -> Option<Self> {
        if self.ncols < 8 || self.nrows < 8 {
            return None;
        }
        let (nc, nr) = ((self.ncols - 1) / 2 + 1, (self.nrows - 1) / 2 + 1);
        let at = |c: isize, r: isize| {
            let c = c.clamp(0, self.ncols as isize - 1) as usize;
            let r = r.clamp(0, self.nrows as isize - 1) as usize;
            self.dev[c * self.nrows + r]
        };
        let w = [0.25f32, 0.5, 0.25];
        let mut dev = Vec::with_capacity(nc * nr);
        for c in 0..nc as isize {
            for r in 0..nr as isize {
                let mut z = 0.0;
                for (j, wj) in w.iter().enumerate() {
                    for (i, wi) in w.iter().enumerate() {
                        z += wj * wi * at(2 * c + i as isize - 1, 2 * r + j as isize - 1);
                    }
                }
                dev.push(z);
            }
        }
        Some(Self::new(2.0 * self.cell, nc, nr, dev))
    }
}

impl Ground {
    /// A plane slope `z = -tan x`.
    pub fn plane(tan_slope: f64) -> Self {
        Self {
            plane: [0.0, -tan_slope, 0.0],
            x0: 0.0,
            y0: 0.0,
            levels: Vec::new(),
        }
    }

    /// The surface `height(x, y)` sampled every `cell` over `[x_min, x_max, y_min, y_max]`,
    /// with the least-squares plane of the samples as reference.
    pub fn sampled(extent: [f64; 4], cell: f64, height: impl Fn(f64, f64) -> f64) -> Self {
        let ncols = ((extent[1] - extent[0]) / cell).ceil().max(1.0) as usize + 1;
        let nrows = ((extent[3] - extent[2]) / cell).ceil().max(1.0) as usize + 1;
        let mut z = Vec::with_capacity(ncols * nrows);
        // normal equations of z = a + bx x + by y, in coordinates centred on the grid
        let (xc, yc) = (
            0.5 * (ncols - 1) as f64 * cell,
            0.5 * (nrows - 1) as f64 * cell,
        );
        let (mut sz, mut sxz, mut syz, mut sxx, mut syy) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for c in 0..ncols {
            for r in 0..nrows {
                let (x, y) = (extent[0] + c as f64 * cell, extent[2] + r as f64 * cell);
                let h = height(x, y);
                z.push(h);
                let (dx, dy) = (c as f64 * cell - xc, r as f64 * cell - yc);
                sz += h;
                sxz += dx * h;
                syz += dy * h;
                sxx += dx * dx;
                syy += dy * dy;
            }
        }
        // on a full regular grid the centred x and y are uncorrelated
        let n = (ncols * nrows) as f64;
        let bx = if sxx > 0.0 { sxz / sxx } else { 0.0 };
        let by = if syy > 0.0 { syz / syy } else { 0.0 };
        let a = sz / n - bx * (extent[0] + xc) - by * (extent[2] + yc);
        let mut dev = Vec::with_capacity(z.len());
        for c in 0..ncols {
            for r in 0..nrows {
                let (x, y) = (extent[0] + c as f64 * cell, extent[2] + r as f64 * cell);
                dev.push((z[c * nrows + r] - (a + bx * x + by * y)) as f32);
            }
        }
        let mut levels = vec![GridLevel::new(cell, ncols, nrows, dev)];
        while levels.len() < MAX_LEVELS {
            match levels.last().and_then(GridLevel::coarser) {
                Some(l) => levels.push(l),
                None => break,
            }
        }
        Self {
            plane: [a, bx, by],
            x0: extent[0],
            y0: extent[2],
            levels,
        }
    }

    /// Height above the plane and its gradient at `(x, y)` on the finest grid (zero outside
    /// it).
    #[inline]
    pub fn deviation(&self, x: f64, y: f64) -> (f64, f64, f64) {
        self.deviation_at(0, x, y)
    }

    /// The same on grid `level` (clamped to the coarsest).
    #[inline(always)]
    pub fn deviation_at(&self, level: usize, x: f64, y: f64) -> (f64, f64, f64) {
        match self
            .levels
            .get(level.min(self.levels.len().saturating_sub(1)))
        {
            Some(l) => l.sample(x - self.x0, y - self.y0),
            None => (0.0, 0.0, 0.0),
        }
    }

    /// Snow height at `(x, y)`, m.
    #[inline]
    pub fn height(&self, x: f64, y: f64) -> f64 {
        let [a, bx, by] = self.plane;
        a + bx * x + by * y + self.deviation(x, y).0
    }
}

/// Coarsest level kept of the ground's grid.
const MAX_LEVELS: usize = 8;

/// A gate fence in the scene.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fence {
    /// Centre on the snow, m.
    pub x: f64,
    /// Centre on the snow, m.
    pub y: f64,
    /// Blue (else red).
    pub blue: bool,
}

/// A planar convex quad in the world, shaded by the sun (the faces of the robot's boxes in the chase view).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quad {
    /// Corners in order, m.
    pub corners: [[f64; 3]; 4],
    /// Colour before lighting, 8-bit levels.
    pub color: [f64; 3],
}

/// The scene: the snow and what stands on it.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    /// The snow surface.
    pub ground: Ground,
    /// Fence width and height, m.
    pub fence: [f64; 2],
    /// Pole height, m.
    pub pole_height: f64,
    /// The gates.
    pub fences: Vec<Fence>,
    /// Trees: position and height, m.
    pub trees: Vec<[f64; 3]>,
    /// Coloured markers that are not gates: position, and whether orange (else dark blue, tall
    /// and thin like a person).
    pub markers: Vec<([f64; 2], bool)>,
    /// How far the drawn snow may lie from the heightfield, px.
    pub surface_tolerance_px: f64,
    /// Each fence's own colour before lighting (empty: the standard blue and red).
    pub fence_colors: Vec<[f64; 3]>,
    /// Panels shaded by the sun by their facing (false: lit evenly).
    pub shaded_fences: bool,
    /// Boxes on the snow (position, colour before lighting): distractors of the fences' colours.
    pub boxes: Vec<([f64; 2], [f64; 3])>,
}

impl Scene {
    /// A scene without distractors.
    pub fn new(ground: Ground, fences: Vec<Fence>) -> Self {
        Self {
            ground,
            fence: [0.6, 0.4],
            pole_height: 1.2,
            fences,
            trees: Vec::new(),
            markers: Vec::new(),
            surface_tolerance_px: 0.5,
            fence_colors: Vec::new(),
            shaded_fences: false,
            boxes: Vec::new(),
        }
    }

    /// A scene with seeded distractors beside the course over `length` m of slope.
    pub fn with_distractors(
        ground: Ground,
        fences: Vec<Fence>,
        length: f64,
        p: &RenderParams,
        seed: u64,
    ) -> Self {
        let mut s = Self::new(ground, fences);
        s.surface_tolerance_px = p.surface_tolerance_px;
        if p.randomise {
            s.randomise(length, p.distractors, seed);
        }
        if !p.distractors {
            return s;
        }
        let mut r = Rng(seed ^ 0x7EE5);
        let mut x = 0.0;
        let spacing = p.tree_spacing_m.max(0.1);
        while x < length {
            x += spacing * (0.5 + r.uniform());
            let side = if r.uniform() < 0.5 { -1.0 } else { 1.0 };
            s.trees.push([
                x,
                side * (7.0 + 10.0 * r.uniform()),
                2.0 + 3.0 * r.uniform(),
            ]);
        }
        for _ in 0..(length * p.markers_per_m.max(0.0)) as usize {
            let side = if r.uniform() < 0.5 { -1.0 } else { 1.0 };
            s.markers.push((
                [length * r.uniform(), side * (4.0 + 4.0 * r.uniform())],
                r.uniform() < 0.5,
            ));
        }
        s
    }
}

/// Standard fence colours before lighting, 8-bit levels.
const FENCE_BLUE: [f64; 3] = [25.0, 70.0, 210.0];
const FENCE_RED: [f64; 3] = [215.0, 35.0, 35.0];

/// A fence colour drawn around `base`: faded toward grey by up to 45 %, brightness 0.6-1.15,
/// and the hue turned a little (blues toward cyan or violet, reds a little toward orange or
/// toward crimson).
fn varied_color(base: [f64; 3], r: &mut Rng) -> [f64; 3] {
    let fade = 0.45 * r.uniform();
    let gain = 0.6 + 0.55 * r.uniform();
    let turn = r.uniform() - 0.5;
    let grey = (base[0] + base[1] + base[2]) / 3.0;
    let mut c = [0.0; 3];
    for j in 0..3 {
        c[j] = base[j] + fade * (grey - base[j]);
    }
    // the hue's turn moves level from the dominant channel's neighbours
    if base[2] > base[0] {
        c[1] += 50.0 * turn.max(0.0);
        c[0] += 50.0 * (-turn).max(0.0);
    } else {
        // (toward orange only a little: orange is a distractor's colour, not a fence's)
        c[1] += 25.0 * turn.max(0.0);
        c[2] += 40.0 * (-turn).max(0.0);
    }
    c.map(|v| (v * gain).clamp(0.0, 255.0))
}

impl Scene {
    /// Domain randomisation: fence colours and shading, and (with `distractors`) boxes of the
    /// fences' colours over `length` m, from `seed`.
    fn randomise(&mut self, length: f64, distractors: bool, seed: u64) {
        let mut r = Rng(seed ^ 0xD0_4A11);
        self.fence_colors = self
            .fences
            .iter()
            .map(|f| varied_color(if f.blue { FENCE_BLUE } else { FENCE_RED }, &mut r))
            .collect();
        self.shaded_fences = true;
        if distractors {
            for _ in 0..(length / 20.0) as usize {
                let side = if r.uniform() < 0.5 { -1.0 } else { 1.0 };
                let base = if r.uniform() < 0.5 {
                    FENCE_BLUE
                } else {
                    FENCE_RED
                };
                let at = [length * r.uniform(), side * (3.5 + 5.0 * r.uniform())];
                self.boxes.push((at, varied_color(base, &mut r)));
            }
        }
    }
}

/// A deterministic generator (splitmix64).
#[derive(Debug, Clone)]
pub struct Rng(pub u64);
impl Rng {
    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// An RGB image, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct Image {
    /// Width, px.
    pub width: usize,
    /// Height, px.
    pub height: usize,
    /// Pixels, `[r, g, b]`.
    pub rgb: Vec<[u8; 3]>,
}

impl Image {
    /// A black image.
    pub fn new(width: usize, height: usize) -> Self {
        Self {
            width,
            height,
            rgb: vec![[0; 3]; width * height],
        }
    }
    /// The pixels as one byte slice, `r g b r g b ...`.
    pub fn bytes(&self) -> &[u8] {
        self.rgb.as_flattened()
    }
}

/// `x` rounded to the nearest integer, for `|x| < 2^51` (outside that, some integer): adding
/// 1.5 2^52 leaves the integer in the mantissa's low bits, without the saturating conversion's
/// range checks.
#[inline(always)]
fn round_i(x: f64) -> i64 {
    const MAGIC: f64 = 6_755_399_441_055_744.0;
    ((x + MAGIC).to_bits() as i64).wrapping_sub(MAGIC.to_bits() as i64)
}

/// A hash of a grid square in [0, 1].
#[inline(always)]
fn hash2(ix: i32, iy: i32) -> f64 {
    let mut z = (ix as u32).wrapping_mul(0x9E37_79B1) ^ (iy as u32).wrapping_mul(0x85EB_CA77);
    z = (z ^ (z >> 15)).wrapping_mul(0xC2B2_AE3D);
    ((z ^ (z >> 13)) & 0xFFFF) as f64 * (1.0 / 65535.0)
}

/// The renderer with its depth buffer (reused between frames: once grown to the image's size,
/// rendering allocates nothing).
#[derive(Debug, Clone, Default)]
pub struct Renderer {
    depth: Vec<f32>,
    fog: Vec<f64>,
    scratch: RowScratch,
}

/// Largest sensor noise drawn, 8-bit levels (its uniform draw then stays within +-87 levels).
pub const MAX_NOISE: f64 = 50.0;

/// Steps of the sky's colour table over the sine of the elevation.
const SKY_STEPS: usize = 1024;

/// Steps of the fog table per metre of depth, and its length (to 512 m).
const FOG_STEPS_PER_M: f64 = 4.0;
const FOG_LEN: usize = 2048;

impl Renderer {
    /// A renderer.
    pub fn new() -> Self {
        Self::default()
    }

    /// The last frame's depth along the optical axis per pixel, m (infinite for the sky).
    pub fn depth(&self) -> &[f32] {
        &self.depth
    }

    /// Renders the camera's view of the scene into `img`; `seed` draws the frame's noise.
    pub fn render(
        &mut self,
        cam: &Camera,
        scene: &Scene,
        light: &Light,
        seed: u64,
        img: &mut Image,
    ) {
        self.render_with(cam, scene, light, seed, &[], img);
    }

    /// Renders the scene and the `extra` quads (the robot, in the chase view).
    pub fn render_with(
        &mut self,
        cam: &Camera,
        scene: &Scene,
        light: &Light,
        seed: u64,
        extra: &[Quad],
        img: &mut Image,
    ) {
        let (w, h) = (cam.width, cam.height);
        img.width = w;
        img.height = h;
        img.rgb.resize(w * h, [0; 3]);
        self.depth.resize(w * h, f32::INFINITY);
        let p = cam.pose.position;
        let g = &scene.ground;
        let [pa, bx, by] = g.plane;
        // the camera's height below the plane (negative above it): the plane along the ray
        // r is hit at s = h0 / (n . r), n = (-b_x, -b_y, 1)
        let h0 = pa + bx * p[0] + by * p[1] - p[2];
        // the tolerance on the snow's place, as a height per metre of depth
        let half_px = scene.surface_tolerance_px.clamp(0.01, 100.0) / cam.focal;
        let lod = g.levels.first().map_or(0.0, |l| 2.0 / (cam.focal * l.cell));
        let (se, ce) = light.sun_elevation_deg.to_radians().sin_cos();
        let (sa, ca) = light.sun_azimuth_deg.to_radians().sin_cos();
        let sun = [ce * ca, ce * sa, se];
        let oc = light.overcast.clamp(0.0, 1.0);
        let ex = light.exposure;
        let sky_top = [70.0 + 120.0 * oc, 120.0 + 80.0 * oc, 210.0 - 10.0 * oc];
        let sky_low = [200.0 + 30.0 * oc, 215.0 + 20.0 * oc, 235.0];
        // the sky's gradient against the square root of the elevation's sine, in SKY_STEPS
        let mut sky = [[0u8; 3]; SKY_STEPS + 1];
        for (k, c) in sky.iter_mut().enumerate() {
            let e = (k as f64 / SKY_STEPS as f64).sqrt();
            for j in 0..3 {
                c[j] = ((sky_low[j] + (sky_top[j] - sky_low[j]) * e) * ex).clamp(0.0, 255.0) as u8;
            }
        }
        let horizon = [
            (sky_low[0] * ex).clamp(0.0, 255.0) as u8,
            (sky_low[1] * ex).clamp(0.0, 255.0) as u8,
            (sky_low[2] * ex).clamp(0.0, 255.0) as u8,
        ];
        let base = [236.0 * ex, 240.0 * ex, 248.0 * ex];
        // the plane's normal factor, and the light's constant and diffuse parts
        let gp2 = bx * bx + by * by;
        let np2 = 1.0 / (1.0 + gp2);
        let np = np2.sqrt();
        let (l0, l1) = (0.55 + 0.45 * oc * 0.8, 0.45 * (1.0 - oc));
        // fog against depth s: 1 / (1 + q + q^2 / 2), q = s / 120 m
        let fog_lut = &mut self.fog;
        if fog_lut.len() != FOG_LEN {
            fog_lut.clear();
            fog_lut.extend((0..FOG_LEN).map(|k| {
                let q = k as f64 / FOG_STEPS_PER_M / 120.0;
                1.0 / (1.0 + q + 0.5 * q * q)
            }));
        }
        let haze = [sky_low[0] * ex, sky_low[1] * ex, sky_low[2] * ex];
        // the ray is linear in the column: one addition a pixel
        let r0 = cam.ray(0.5, 0.5);
        let du = {
            let a = cam.ray(1.5, 0.5);
            [a[0] - r0[0], a[1] - r0[1], a[2] - r0[2]]
        };
        let dv = {
            let a = cam.ray(0.5, 1.5);
            [a[0] - r0[0], a[1] - r0[1], a[2] - r0[2]]
        };
        let bg = Background {
            p,
            plane: [bx, by],
            h0,
            half_px,
            lod,
            sun,
            gp2,
            np,
            np2,
            light: [l0, l1],
            base,
            haze,
            sky,
            horizon,
            r0,
            du,
            dv,
        };
        if g.levels.is_empty() {
            bg.rows::<false>(
                g,
                &self.fog,
                w,
                h,
                &mut img.rgb,
                &mut self.depth,
                &mut self.scratch,
            );
        } else {
            bg.rows::<true>(
                g,
                &self.fog,
                w,
                h,
                &mut img.rgb,
                &mut self.depth,
                &mut self.scratch,
            );
        }
        let depth = &mut self.depth;
        let lit = |base: [f64; 3]| {
            let f = 0.6 + 0.4 * ((1.0 - oc) * se.max(0.0) + oc * 0.7);
            [base[0] * f * ex, base[1] * f * ex, base[2] * f * ex]
        };
        // trees: a dark cone on a trunk, as two quads facing the camera
        let (sy, cy) = cam.pose.heading.sin_cos();
        let side = [-sy, cy];
        for tr in &scene.trees {
            let z0 = g.height(tr[0], tr[1]);
            let half = 0.35 * tr[2];
            let crown = [
                [
                    tr[0] - side[0] * half,
                    tr[1] - side[1] * half,
                    z0 + 0.3 * tr[2],
                ],
                [
                    tr[0] + side[0] * half,
                    tr[1] + side[1] * half,
                    z0 + 0.3 * tr[2],
                ],
                [tr[0] + side[0] * 0.05, tr[1] + side[1] * 0.05, z0 + tr[2]],
                [tr[0] - side[0] * 0.05, tr[1] - side[1] * 0.05, z0 + tr[2]],
            ];
            fill_quad(cam, &crown, lit([30.0, 70.0, 35.0]), img, depth);
            let trunk = [
                [tr[0] - side[0] * 0.1, tr[1] - side[1] * 0.1, z0],
                [tr[0] + side[0] * 0.1, tr[1] + side[1] * 0.1, z0],
                [
                    tr[0] + side[0] * 0.1,
                    tr[1] + side[1] * 0.1,
                    z0 + 0.3 * tr[2],
                ],
                [
                    tr[0] - side[0] * 0.1,
                    tr[1] - side[1] * 0.1,
                    z0 + 0.3 * tr[2],
                ],
            ];
            fill_quad(cam, &trunk, lit([70.0, 50.0, 35.0]), img, depth);
        }
        // markers: orange boxes, and tall thin dark-blue figures
        for (m, orange) in &scene.markers {
            let z0 = g.height(m[0], m[1]);
            let (wd, ht, col) = if *orange {
                (0.5, 0.5, [230.0, 120.0, 20.0])
            } else {
                (0.25, 1.5, [25.0, 35.0, 110.0])
            };
            let quad = [
                [m[0], m[1] - 0.5 * wd, z0],
                [m[0], m[1] + 0.5 * wd, z0],
                [m[0], m[1] + 0.5 * wd, z0 + ht],
                [m[0], m[1] - 0.5 * wd, z0 + ht],
            ];
            fill_quad(cam, &quad, lit(col), img, depth);
        }
        // boxes of the fences' colours, about a panel's width and height (so that shape does not
        // tell them from a fence): the face toward the camera and the top
        for (b, col) in &scene.boxes {
            let z0 = g.height(b[0], b[1]);
            let (hw, ht, hd) = (0.3, 0.35, 0.2);
            let front = Quad {
                corners: [
                    [b[0] - hd, b[1] - hw, z0],
                    [b[0] - hd, b[1] + hw, z0],
                    [b[0] - hd, b[1] + hw, z0 + ht],
                    [b[0] - hd, b[1] - hw, z0 + ht],
                ],
                color: *col,
            };
            let top = Quad {
                corners: [
                    [b[0] - hd, b[1] - hw, z0 + ht],
                    [b[0] - hd, b[1] + hw, z0 + ht],
                    [b[0] + hd, b[1] + hw, z0 + ht],
                    [b[0] + hd, b[1] - hw, z0 + ht],
                ],
                color: *col,
            };
            for q in [front, top] {
                fill_quad(cam, &q.corners, shade(&q, p, sun, oc, ex), img, depth);
            }
        }
        // the gates: a fence panel facing uphill, between two poles
        for (i, f) in scene.fences.iter().enumerate() {
            let z0 = g.height(f.x, f.y);
            let col = match scene.fence_colors.get(i) {
                Some(c) => *c,
                None if f.blue => FENCE_BLUE,
                None => FENCE_RED,
            };
            let (hw, hh) = (0.5 * scene.fence[0], scene.fence[1]);
            let panel = [
                [f.x, f.y - hw, z0 + 0.02],
                [f.x, f.y + hw, z0 + 0.02],
                [f.x, f.y + hw, z0 + 0.02 + hh],
                [f.x, f.y - hw, z0 + 0.02 + hh],
            ];
            let panel_col = if scene.shaded_fences {
                shade(
                    &Quad {
                        corners: panel,
                        color: col,
                    },
                    p,
                    sun,
                    oc,
                    ex,
                )
            } else {
                lit(col)
            };
            fill_quad(cam, &panel, panel_col, img, depth);
            for s in [-1.0, 1.0] {
                let y = f.y + s * hw;
                let pole = [
                    [f.x, y - 0.015, z0],
                    [f.x, y + 0.015, z0],
                    [f.x, y + 0.015, z0 + scene.pole_height],
                    [f.x, y - 0.015, z0 + scene.pole_height],
                ];
                fill_thin_quad(cam, &pole, lit(col), img, depth);
            }
        }
        // the extra quads (the robot's boxes) shaded by the sun: diffuse on the face turned to
        // the camera, and the sky's light by how much the face looks up
        for q in extra {
            fill_quad(cam, &q.corners, shade(q, p, sun, oc, ex), img, depth);
        }
        if light.white_balance != 0.0 {
            // the camera's white balance: red and blue gains, through a table per channel
            let wb = light.white_balance.clamp(-1.0, 1.0);
            let gains = [1.0 + 0.15 * wb, 1.0, 1.0 - 0.15 * wb];
            let mut lut = [[0u8; 256]; 3];
            for (j, t) in lut.iter_mut().enumerate() {
                for (v, o) in t.iter_mut().enumerate() {
                    *o = (v as f64 * gains[j]).round().clamp(0.0, 255.0) as u8;
                }
            }
            for px in img.rgb.iter_mut() {
                for j in 0..3 {
                    px[j] = lut[j][px[j] as usize];
                }
            }
        }
        if light.noise > 0.0 {
            // uniform noise of the given standard deviation in each channel, from a hash of the
            // pixel's index and the seed
            let k = (light.noise.min(MAX_NOISE) * 12f64.sqrt() * 256.0) as i32;
            let s32 = (seed ^ (seed >> 32)) as u32;
            // one hash draws four pixels' noise; the noise is the same in the three channels
            // (a luminance noise, which leaves the hue of dark colours alone)
            let mut quads = img.rgb.chunks_exact_mut(4);
            let add = |px: &mut [u8; 3], b: u32| {
                let b = (b & 0xFF) as i32 - 128;
                // |b k| < 2^23 for noise below 50 levels (validated): n fits an i8
                let n = ((b * k) >> 16) as i8;
                for ch in px.iter_mut() {
                    *ch = ch.saturating_add_signed(n);
                }
            };
            let hash = |i: u32| {
                let mut x = i.wrapping_mul(0x9E37_79B1) ^ s32;
                x ^= x >> 16;
                x = x.wrapping_mul(0x85EB_CA6B);
                x ^= x >> 13;
                x = x.wrapping_mul(0xC2B2_AE35);
                x ^ (x >> 16)
            };
            let mut n = 0u32;
            for q in &mut quads {
                let x = hash(n);
                n += 1;
                for (j, px) in q.iter_mut().enumerate() {
                    add(px, x >> (8 * j));
                }
            }
            let x = hash(n);
            for (j, px) in quads.into_remainder().iter_mut().enumerate() {
                add(px, x >> (8 * j));
            }
        }
    }
}

/// What the background pass (snow and sky) needs of the frame.
struct Background {
    p: [f64; 3],
    plane: [f64; 2],
    h0: f64,
    half_px: f64,
    lod: f64,
    sun: [f64; 3],
    gp2: f64,
    np: f64,
    np2: f64,
    light: [f64; 2],
    base: [f64; 3],
    haze: [f64; 3],
    sky: [[u8; 3]; SKY_STEPS + 1],
    horizon: [u8; 3],
    r0: [f64; 3],
    du: [f64; 3],
    dv: [f64; 3],
}

impl Background {
    /// Snow (a ray cast on the reference plane, refined on the heightfield when `GRID`) and
    /// sky, row by row in three passes: the plane's hits, the heightfield there, the colours.
    #[allow(clippy::too_many_arguments)]
    fn rows<const GRID: bool>(
        &self,
        g: &Ground,
        fog_lut: &[f64],
        w: usize,
        h: usize,
        rgb: &mut [[u8; 3]],
        depth: &mut [f32],
        scratch: &mut RowScratch,
    ) {
        let Self {
            p,
            plane: [bx, by],
            h0,
            half_px,
            lod,
            sun,
            gp2,
            np,
            np2,
            light: [l0, l1],
            base,
            haze,
            sky,
            horizon,
            r0,
            du,
            dv,
        } = *self;
        scratch.resize(w);
        let RowScratch {
            s: ss,
            x: xs,
            y: ys,
            gx: gxs,
            gy: gys,
            todo,
            cols,
        } = scratch;
        // slices of the row's length: the indexing below needs no bounds checks
        let (ss, xs, ys) = (&mut ss[..w], &mut xs[..w], &mut ys[..w]);
        let (gxs, gys, cols) = (&mut gxs[..w], &mut gys[..w], &cols[..w]);
        for v in 0..h {
            let rv = [
                r0[0] + v as f64 * dv[0],
                r0[1] + v as f64 * dv[1],
                r0[2] + v as f64 * dv[2],
            ];
            // the plane along each ray of the row (rays are linear in the column)
            for u in 0..w {
                let uf = cols[u];
                let r = [rv[0] + uf * du[0], rv[1] + uf * du[1], rv[2] + uf * du[2]];
                let den = r[2] - bx * r[0] - by * r[1];
                let s = if den < -1e-9 { h0 / den } else { -1.0 };
                ss[u] = s;
                xs[u] = p[0] + s * r[0];
                ys[u] = p[1] + s * r[1];
            }
            // the heightfield's height and slope at the hits; where it stands off the plane by
            // more than half a pixel, Newton along the ray
            if GRID {
                for u in 0..w {
                    let s = ss[u];
                    if s <= 0.0 {
                        gxs[u] = 0.0;
                        gys[u] = 0.0;
                        continue;
                    }
                    // the grid whose cell matches the pixel's footprint on the snow (about
                    // twice its width across, for the grazing view): the ratio's exponent
                    let level = ((s * lod).to_bits() >> 52).saturating_sub(1023) as usize;
                    let (d, dx, dy) = g.deviation_at(level, xs[u], ys[u]);
                    gxs[u] = dx;
                    gys[u] = dy;
                    if d.abs() > s * half_px {
                        todo.push((u as u32, level as u32));
                    }
                }
                // the pixels whose plane hit is off the surface by more than half a pixel
                for &(u, level) in todo.iter() {
                    let u = u as usize;
                    let uf = cols[u];
                    let r = [rv[0] + uf * du[0], rv[1] + uf * du[1], rv[2] + uf * du[2]];
                    let den = r[2] - bx * r[0] - by * r[1];
                    let (s, x, y, _, dx, dy) =
                        refine(g, level as usize, p, r, den, h0, half_px, ss[u]);
                    (ss[u], xs[u], ys[u], gxs[u], gys[u]) = (s, x, y, dx, dy);
                }
                todo.clear();
            }
            let row = &mut rgb[v * w..(v + 1) * w];
            let drow = &mut depth[v * w..(v + 1) * w];
            for u in 0..w {
                let s = ss[u];
                if s > 0.0 {
                    // Lambert shading from the surface's normal (-G, 1) / |(-G, 1)|, with
                    // G = G_plane + dG; 1/|(-G, 1)| to second order in |G|^2 - |G_plane|^2
                    let (dx, dy) = if GRID { (gxs[u], gys[u]) } else { (0.0, 0.0) };
                    let (sgx, sgy) = (bx + dx, by + dy);
                    let dn = sgx * sgx + sgy * sgy - gp2;
                    let norm = np * (1.0 - dn * np2 * (0.5 - 0.375 * dn * np2));
                    let diffuse = ((sun[2] - sun[0] * sgx - sun[1] * sgy) * norm).max(0.0);
                    let lum = l0 + l1 * diffuse;
                    // the snow's grain: a value per 25 cm square
                    let tex = 0.96
                        + 0.06 * hash2(round_i(xs[u] * 4.0) as i32, round_i(ys[u] * 4.0) as i32);
                    let fog =
                        fog_lut[round_i((s * FOG_STEPS_PER_M).min((FOG_LEN - 1) as f64)) as usize];
                    let k = fog * lum * tex;
                    let f1 = 1.0 - fog;
                    row[u] = [
                        round_i((base[0] * k + f1 * haze[0]).min(255.0)) as u8,
                        round_i((base[1] * k + f1 * haze[1]).min(255.0)) as u8,
                        round_i((base[2] * k + f1 * haze[2]).min(255.0)) as u8,
                    ];
                    drow[u] = s as f32;
                } else {
                    drow[u] = f32::INFINITY;
                    let uf = cols[u];
                    let r = [rv[0] + uf * du[0], rv[1] + uf * du[1], rv[2] + uf * du[2]];
                    row[u] = if r[2] <= 0.0 {
                        horizon
                    } else {
                        let rr = r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
                        let el = r[2] / rr.sqrt();
                        sky[round_i((el * SKY_STEPS as f64).min(SKY_STEPS as f64)) as usize]
                    };
                }
            }
        }
    }
}

/// One row's ray hits, reused between rows and frames.
#[derive(Debug, Clone, Default)]
struct RowScratch {
    s: Vec<f64>,
    x: Vec<f64>,
    y: Vec<f64>,
    gx: Vec<f64>,
    gy: Vec<f64>,
    /// Pixels of the row to refine on the heightfield, with their grid level.
    todo: Vec<(u32, u32)>,
    /// The column numbers as floats.
    cols: Vec<f64>,
}

impl RowScratch {
    fn resize(&mut self, w: usize) {
        for v in [
            &mut self.s,
            &mut self.x,
            &mut self.y,
            &mut self.gx,
            &mut self.gy,
        ] {
            v.resize(w, 0.0);
        }
        self.todo.reserve(w);
        if self.cols.len() != w {
            self.cols.clear();
            self.cols.extend((0..w).map(|u| u as f64));
        }
    }
}

/// The first hit of the ray `p + s r` on the heightfield where it stands off the plane by more
/// than half a pixel at the plane's hit: a march from where the ray enters the slab between
/// the grid's lowest and highest points, each step the gap to the surface over the fastest
/// the gap can close (the grid's steepest slope bounds it), so it never steps through a hump;
/// then Newton on `f(s) = p_z + s r_z - H(p + s r)` from just in front of the surface. Returns
/// the hit's `s`, its `x, y`, and the height above the plane with its gradient there.
#[inline(never)]
#[allow(clippy::too_many_arguments)]
fn refine(
    g: &Ground,
    level: usize,
    p: [f64; 3],
    r: [f64; 3],
    den: f64,
    h0: f64,
    half_px: f64,
    s_plane: f64,
) -> (f64, f64, f64, f64, f64, f64) {
    let Some(l) = g.levels.get(level.min(g.levels.len().saturating_sub(1))) else {
        return (
            s_plane,
            p[0] + s_plane * r[0],
            p[1] + s_plane * r[1],
            0.0,
            0.0,
            0.0,
        );
    };
    let at = |s: f64| {
        let (x, y) = (p[0] + s * r[0], p[1] + s * r[1]);
        let (d, dx, dy) = l.sample(x - g.x0, y - g.y0);
        // the ray's height above the plane, minus the surface's
        (s * den - h0 - d, x, y, d, dx, dy)
    };
    // the ray is above the slab before s_enter and below it after s_exit (den < 0)
    let s_enter = ((h0 + l.max_dev as f64) / den).max(0.05);
    let s_exit = (h0 + l.min_dev as f64) / den;
    let rxy = (r[0] * r[0] + r[1] * r[1]).sqrt();
    let rate = -den + l.max_slope as f64 * rxy;
    // a ray that crosses the slab within two cells cannot pass over a hump and come down
    // behind it: Newton from the plane's hit finds the first hit
    let thin = (s_exit - s_enter) * rxy < 2.0 * l.cell;
    let mut s = if thin { s_plane } else { s_enter.min(s_plane) };
    let mut hit = at(s);
    for _ in 0..if thin { 0 } else { 128 } {
        if hit.0 < 2.0 * s * half_px || s >= s_exit {
            break;
        }
        s = (s + hit.0 / rate).min(s_exit);
        hit = at(s);
    }
    // Newton until the hit is within a quarter of a pixel of the surface (the gap, seen from
    // s away, spans gap / s focal lengths)
    for _ in 0..4 {
        let fp = den - (hit.4 * r[0] + hit.5 * r[1]);
        if hit.0.abs() < 0.5 * s * half_px || fp > -1e-9 {
            break;
        }
        s -= hit.0 / fp;
        hit = at(s);
    }
    (s, hit.1, hit.2, hit.3, hit.4, hit.5)
}

/// A quad's colour under the sun `sun` (unit vector toward it) seen from `eye`: the face's
/// normal turned to the eye, a diffuse share by the sun's angle (none under full overcast) and
/// the sky's by how much it looks up, times the exposure.
fn shade(q: &Quad, eye: [f64; 3], sun: [f64; 3], oc: f64, ex: f64) -> [f64; 3] {
    let c = &q.corners;
    let d1 = [c[2][0] - c[0][0], c[2][1] - c[0][1], c[2][2] - c[0][2]];
    let d2 = [c[3][0] - c[1][0], c[3][1] - c[1][1], c[3][2] - c[1][2]];
    let mut n = [
        d1[1] * d2[2] - d1[2] * d2[1],
        d1[2] * d2[0] - d1[0] * d2[2],
        d1[0] * d2[1] - d1[1] * d2[0],
    ];
    let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt().max(1e-12);
    let mid = [
        0.25 * (c[0][0] + c[1][0] + c[2][0] + c[3][0]),
        0.25 * (c[0][1] + c[1][1] + c[2][1] + c[3][1]),
        0.25 * (c[0][2] + c[1][2] + c[2][2] + c[3][2]),
    ];
    let toward = n[0] * (eye[0] - mid[0]) + n[1] * (eye[1] - mid[1]) + n[2] * (eye[2] - mid[2]);
    let s = if toward < 0.0 { -1.0 / len } else { 1.0 / len };
    n = [n[0] * s, n[1] * s, n[2] * s];
    let diffuse = (n[0] * sun[0] + n[1] * sun[1] + n[2] * sun[2]).max(0.0);
    let sky = 0.5 + 0.5 * n[2];
    let f = 0.25 + 0.75 * (1.0 - oc) * diffuse + (0.25 + 0.35 * oc) * sky;
    [
        q.color[0] * f * ex,
        q.color[1] * f * ex,
        q.color[2] * f * ex,
    ]
}

/// A quad's corners in the image and its mean depth; `None` when a corner is behind the camera.
fn project_quad(cam: &Camera, q: &[[f64; 3]; 4]) -> Option<([[f64; 2]; 4], f64)> {
    let mut pts = [[0.0f64; 2]; 4];
    let mut z = 0.0;
    for (k, c) in q.iter().enumerate() {
        let (px, d) = cam.project(*c)?;
        pts[k] = px;
        z += 0.25 * d;
    }
    Some((pts, z))
}

/// The image rows a projected quad spans, clipped to an image `h` px high.
fn quad_rows(pts: &[[f64; 2]; 4], h: f64) -> Option<std::ops::RangeInclusive<usize>> {
    let ys = pts.iter().map(|p| p[1]);
    let ymin = ys.clone().fold(f64::INFINITY, f64::min).max(0.0).floor() as usize;
    let ymax = ys.fold(f64::NEG_INFINITY, f64::max).min(h - 1.0).ceil() as usize;
    (ymin <= ymax && (ymax as f64) < h).then_some(ymin..=ymax)
}

/// Where the row through `yc` crosses the projected quad's edges: its span `[lo, hi]`, px.
fn row_span(pts: &[[f64; 2]; 4], yc: f64) -> Option<(f64, f64)> {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for k in 0..4 {
        let (a, b) = (pts[k], pts[(k + 1) % 4]);
        if (a[1] <= yc && b[1] > yc) || (b[1] <= yc && a[1] > yc) {
            let x = a[0] + (yc - a[1]) / (b[1] - a[1]) * (b[0] - a[0]);
            lo = lo.min(x);
            hi = hi.max(x);
        }
    }
    lo.is_finite().then_some((lo, hi))
}

/// A pixel `cover` of which a surface of linear colour `lin_col` covers, over what it shows:
/// the two mixed in linear light, as light mixes on a sensor.
fn blend(px: &mut [u8; 3], lin_col: [f32; 3], cover: f32) {
    let lin = srgb::linear_table();
    for j in 0..3 {
        px[j] = srgb::encode(cover * lin_col[j] + (1.0 - cover) * lin[px[j] as usize]);
    }
}

/// Sub-rows a pixel row is sampled at for the coverage of a quad's edges.
const AA_ROWS: usize = 4;

/// Fills a planar convex quad (world corners) with a flat colour, depth-tested, its edges
/// anti-aliased as a camera's optics and sensor would: each pixel takes the part of it the quad
/// covers (exact across the row, at four sub-rows down it), mixed in linear light with what is
/// drawn behind it; the depth is the quad's where it covers at least half the pixel.
fn fill_quad(cam: &Camera, q: &[[f64; 3]; 4], col: [f64; 3], img: &mut Image, depth: &mut [f32]) {
    let Some((pts, z)) = project_quad(cam, q) else {
        return;
    };
    let w = cam.width as f64;
    let Some(rows) = quad_rows(&pts, cam.height as f64) else {
        return;
    };
    if pts.iter().all(|p| p[0] < 0.0) || pts.iter().all(|p| p[0] >= w) {
        return;
    }
    let rgb = [
        col[0].clamp(0.0, 255.0) as u8,
        col[1].clamp(0.0, 255.0) as u8,
        col[2].clamp(0.0, 255.0) as u8,
    ];
    let lin = srgb::linear_table();
    let lin_rgb = rgb.map(|c| lin[c as usize]);
    let zf = z as f32;
    for v in rows {
        // the spans of the sub-rows, and the columns every one of them covers whole
        let mut spans = [(0.0f64, 0.0f64); AA_ROWS];
        let (mut lo_all, mut hi_all) = (f64::INFINITY, f64::NEG_INFINITY);
        let (mut lo_in, mut hi_in) = (f64::NEG_INFINITY, f64::INFINITY);
        for (k, sp) in spans.iter_mut().enumerate() {
            let yc = v as f64 + (k as f64 + 0.5) / AA_ROWS as f64;
            *sp = row_span(&pts, yc).unwrap_or((f64::INFINITY, f64::NEG_INFINITY));
            lo_all = lo_all.min(sp.0);
            hi_all = hi_all.max(sp.1);
            lo_in = lo_in.max(sp.0);
            hi_in = hi_in.min(sp.1);
        }
        if lo_all >= hi_all || hi_all <= 0.0 || lo_all >= w {
            continue;
        }
        let u0 = lo_all.floor().max(0.0) as usize;
        let u1 = (hi_all.ceil() - 1.0).min(w - 1.0).max(0.0) as usize;
        for u in u0..=u1 {
            let (x0, x1) = (u as f64, u as f64 + 1.0);
            let i = v * cam.width + u;
            if zf >= depth[i] {
                continue;
            }
            if x0 >= lo_in && x1 <= hi_in {
                depth[i] = zf;
                img.rgb[i] = rgb;
                continue;
            }
            let cover = spans
                .iter()
                .map(|&(lo, hi)| (hi.min(x1) - lo.max(x0)).clamp(0.0, 1.0))
                .sum::<f64>() as f32
                / AA_ROWS as f32;
            if cover <= 0.0 {
                continue;
            }
            blend(&mut img.rgb[i], lin_rgb, cover);
            if cover >= 0.5 {
                depth[i] = zf;
            }
        }
    }
}

/// Fills a thin upright quad (a pole) with its colour by how much of each pixel's row it covers,
/// mixed in linear light with what is behind, so that a pole narrower than a pixel still shows,
/// faintly, as a real camera's would; depth-tested, and it hides what is behind only where it
/// covers half the pixel.
fn fill_thin_quad(
    cam: &Camera,
    q: &[[f64; 3]; 4],
    col: [f64; 3],
    img: &mut Image,
    depth: &mut [f32],
) {
    let Some((pts, z)) = project_quad(cam, q) else {
        return;
    };
    let w = cam.width as f64;
    let Some(rows) = quad_rows(&pts, cam.height as f64) else {
        return;
    };
    let lin = srgb::linear_table();
    let lin_col = col.map(|c| lin[c.clamp(0.0, 255.0) as u8 as usize]);
    for v in rows {
        let Some((lo, hi)) = row_span(&pts, v as f64 + 0.5) else {
            continue;
        };
        if hi < 0.0 || lo >= w {
            continue;
        }
        for u in (lo.floor().max(0.0) as usize)..=(hi.floor().min(w - 1.0) as usize) {
            let cover = (hi.min(u as f64 + 1.0) - lo.max(u as f64)).clamp(0.0, 1.0);
            let i = v * cam.width + u;
            if cover <= 0.0 || (z as f32) >= depth[i] {
                continue;
            }
            blend(&mut img.rgb[i], lin_col, cover as f32);
            if cover >= 0.5 {
                depth[i] = z as f32;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::{shade, Fence, Ground, Quad, RenderParams, Scene};

    fn quad(normal_up: bool) -> Quad {
        // a unit square facing up (z) or facing the x axis
        let corners = if normal_up {
            [
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [1.0, 1.0, 0.0],
                [0.0, 1.0, 0.0],
            ]
        } else {
            [
                [0.0, 0.0, 0.0],
                [0.0, 1.0, 0.0],
                [0.0, 1.0, 1.0],
                [0.0, 0.0, 1.0],
            ]
        };
        Quad {
            corners,
            color: [200.0, 200.0, 200.0],
        }
    }

    #[test]
    fn faces_are_shaded_by_the_sun_and_the_sky() {
        let eye = [-3.0, 0.5, 3.0];
        // a low sun from -x lights the face turned to -x more than the top
        let low_sun = [-0.94, 0.0, 0.34];
        let (top, side) = (
            shade(&quad(true), eye, low_sun, 0.0, 1.0),
            shade(&quad(false), eye, low_sun, 0.0, 1.0),
        );
        assert!(side[0] > top[0], "{side:?} {top:?}");
        // under full overcast the face that looks up gets more of the sky
        let (top, side) = (
            shade(&quad(true), eye, low_sun, 1.0, 1.0),
            shade(&quad(false), eye, low_sun, 1.0, 1.0),
        );
        assert!(top[0] > side[0], "{side:?} {top:?}");
        // a face turned away from the eye is shaded as the side the eye sees (two-sided)
        let behind = [3.0, 0.5, 3.0];
        let a = shade(&quad(false), behind, [1.0, 0.0, 0.0], 0.0, 1.0);
        let b = shade(&quad(false), eye, [-1.0, 0.0, 0.0], 0.0, 1.0);
        assert!((a[0] - b[0]).abs() < 1e-9);
        // exposure scales it
        let c = shade(&quad(true), eye, low_sun, 0.3, 2.0);
        let d = shade(&quad(true), eye, low_sun, 0.3, 1.0);
        assert!((c[1] - 2.0 * d[1]).abs() < 1e-9);
    }

    #[test]
    fn randomisation_varies_the_fences_and_leaves_the_default_alone() {
        let fences = vec![
            Fence {
                x: 10.0,
                y: 1.0,
                blue: true,
            },
            Fence {
                x: 20.0,
                y: -1.0,
                blue: false,
            },
        ];
        let ground = Ground::plane(0.1);
        let plain = RenderParams::default();
        let varied = RenderParams {
            randomise: true,
            ..Default::default()
        };
        let a = Scene::with_distractors(ground.clone(), fences.clone(), 100.0, &plain, 3);
        assert!(a.fence_colors.is_empty() && a.boxes.is_empty() && !a.shaded_fences);
        let b = Scene::with_distractors(ground.clone(), fences.clone(), 100.0, &varied, 3);
        let c = Scene::with_distractors(ground.clone(), fences.clone(), 100.0, &varied, 4);
        assert_eq!(
            b,
            Scene::with_distractors(ground, fences, 100.0, &varied, 3)
        );
        assert_ne!(b.fence_colors, c.fence_colors);
        assert_eq!(b.boxes.len(), 5);
        // a varied blue stays blue and a varied red stays red
        let [blue, red] = [b.fence_colors[0], b.fence_colors[1]];
        assert!(blue[2] > blue[0] && blue[2] > blue[1], "{blue:?}");
        assert!(red[0] > red[1] && red[0] > red[2], "{red:?}");
        // the other trees and markers are drawn as without randomisation
        assert_eq!(b.trees, a.trees);
        assert_eq!(b.markers, a.markers);
    }
}
