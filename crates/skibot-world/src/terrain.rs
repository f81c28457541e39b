//! The ski slope's surface: a smooth base (a plane of the given inclination, or an imported
//! elevation grid) plus seeded irregularities (docs/model.md, Ski and snow: `H = base + bumps`).

use rayon::prelude::*;
use std::path::Path;

use noise::{NoiseFn, Perlin};
use serde::{Deserialize, Serialize};
use skibot_model::Checker;

use crate::grid::{GridError, HeightGrid};

/// Terrain parameters (scenario section `[terrain]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TerrainParams {
    /// Inclination of the plane base slope, falling along `+x`, deg (paper: 7).
    pub slope_deg: f64,
    /// Length of the slope along `x`, from `x = 0`, m (120).
    pub length_m: f64,
    /// Width of the slope across, centred on `y = 0`, m (40).
    pub width_m: f64,
    /// An ESRI ASCII elevation grid (`.asc`) to use as the base surface instead of the plane,
    /// relative to the scenario file; empty for none (""). Its x and y are the grid's own, and the
    /// slope's extent becomes the grid's.
    pub elevation_grid: String,
    /// RMS height of the irregularities, m (0.005).
    pub bumps_rms_m: f64,
    /// Shortest wavelength of the irregularities, m (0.5).
    pub bumps_min_wavelength_m: f64,
    /// Longest wavelength of the irregularities, m (5).
    pub bumps_max_wavelength_m: f64,
    /// Grid spacing on which the irregularities are sampled, m (0.1).
    pub bumps_cell_m: f64,
}

impl Default for TerrainParams {
    fn default() -> Self {
        Self {
            slope_deg: 7.0,
            length_m: 120.0,
            width_m: 40.0,
            elevation_grid: String::new(),
            bumps_rms_m: 0.005,
            bumps_min_wavelength_m: 0.5,
            bumps_max_wavelength_m: 5.0,
            bumps_cell_m: 0.1,
        }
    }
}

impl TerrainParams {
    /// Validates every field, naming it under `prefix`.
    pub fn check(&self, prefix: &str, c: &mut Checker) {
        let f = |n: &str| format!("{prefix}.{n}");
        c.within(&f("slope_deg"), self.slope_deg, -45.0, 45.0);
        c.positive(&f("length_m"), self.length_m, 2e4);
        c.positive(&f("width_m"), self.width_m, 2e4);
        // a ski run is at most a few kilometres long and its bumps a few decimetres high
        c.within(&f("length_m"), self.length_m, 0.0, 20_000.0);
        c.within(&f("width_m"), self.width_m, 0.0, 20_000.0);
        c.within(&f("bumps_rms_m"), self.bumps_rms_m, 0.0, 2.0);
        c.positive(
            &f("bumps_min_wavelength_m"),
            self.bumps_min_wavelength_m,
            1000.0,
        );
        c.positive(
            &f("bumps_max_wavelength_m"),
            self.bumps_max_wavelength_m,
            1000.0,
        );
        c.within(
            &f("bumps_max_wavelength_m"),
            self.bumps_max_wavelength_m,
            0.0,
            1000.0,
        );
        c.positive(&f("bumps_cell_m"), self.bumps_cell_m, 10.0);
        if self.bumps_max_wavelength_m < self.bumps_min_wavelength_m {
            c.fail(
                &f("bumps_max_wavelength_m"),
                self.bumps_max_wavelength_m,
                "must not be below terrain.bumps_min_wavelength_m",
            );
        }
        if self.bumps_cell_m.is_finite()
            && self.bumps_min_wavelength_m.is_finite()
            && self.bumps_cell_m > self.bumps_min_wavelength_m / 4.0
        {
            c.fail(
                &f("bumps_cell_m"),
                self.bumps_cell_m,
                "must be at most a quarter of terrain.bumps_min_wavelength_m to resolve the bumps",
            );
        }
        let cells = (self.length_m / self.bumps_cell_m) * (self.width_m / self.bumps_cell_m);
        if self.bumps_cell_m > 0.0 && (cells.is_nan() || cells > MAX_BUMP_CELLS) {
            c.fail(
                &f("bumps_cell_m"),
                self.bumps_cell_m,
                "gives more than 5e7 grid cells over the slope (or is too fine to count them); use a coarser grid or a smaller slope",
            );
        }
    }
}

/// Most cells of the irregularities' grid (5e7, 200 MB).
pub const MAX_BUMP_CELLS: f64 = 5e7;

/// The smooth base surface.
#[derive(Debug, Clone, PartialEq)]
pub enum Base {
    /// `z = -tan(slope) x`.
    Plane {
        /// `tan(slope)`.
        tan_slope: f64,
    },
    /// An imported elevation grid.
    Grid(HeightGrid),
}

/// The slope: base surface, irregularities and extent. Constant during a run.
#[derive(Debug, Clone, PartialEq)]
pub struct Terrain {
    /// The base surface.
    pub base: Base,
    /// The irregularities, if any.
    pub bumps: Option<HeightGrid>,
    /// `[x_min, x_max, y_min, y_max]` of the skiable area, m.
    pub extent: [f64; 4],
}

/// Errors building the terrain.
#[derive(Debug, thiserror::Error)]
pub enum TerrainError {
    /// The elevation grid could not be read.
    #[error("terrain.elevation_grid: {0}")]
    Grid(#[from] GridError),
    /// The irregularities' grid over the slope would be too large.
    #[error("terrain.bumps_cell_m = {cell}: {cells:.3e} cells over the slope's {width} x {length} m, more than {MAX_BUMP_CELLS:e}; use a coarser grid or a smaller slope")]
    TooManyCells {
        /// The cell, m.
        cell: f64,
        /// The cells it would take.
        cells: f64,
        /// The slope's extent, m.
        length: f64,
        /// The slope's width, m.
        width: f64,
    },
}

impl Terrain {
    /// Builds the terrain; `dir` resolves a relative elevation grid path; `seed` seeds the
    /// irregularities.
    pub fn new(p: &TerrainParams, dir: &Path, seed: u64) -> Result<Self, TerrainError> {
        let (base, extent) = if p.elevation_grid.is_empty() {
            (
                Base::Plane {
                    tan_slope: p.slope_deg.to_radians().tan(),
                },
                [0.0, p.length_m, -0.5 * p.width_m, 0.5 * p.width_m],
            )
        } else {
            let g = HeightGrid::read_esri_ascii(&dir.join(&p.elevation_grid))?;
            let e = g.extent();
            (Base::Grid(g), e)
        };
        if p.bumps_rms_m > 0.0 {
            let (length, width) = (extent[1] - extent[0] + 4.0, extent[3] - extent[2] + 4.0);
            let cells = (length / p.bumps_cell_m) * (width / p.bumps_cell_m);
            if cells.is_nan() || cells > MAX_BUMP_CELLS {
                return Err(TerrainError::TooManyCells {
                    cell: p.bumps_cell_m,
                    cells,
                    length,
                    width,
                });
            }
        }
        let bumps = (p.bumps_rms_m > 0.0).then(|| bump_grid(p, extent, seed));
        Ok(Self {
            base,
            bumps,
            extent,
        })
    }

    /// A plane slope without irregularities.
    pub fn plane(slope_deg: f64, length: f64, width: f64) -> Self {
        Self {
            base: Base::Plane {
                tan_slope: slope_deg.to_radians().tan(),
            },
            bumps: None,
            extent: [0.0, length, -0.5 * width, 0.5 * width],
        }
    }

    /// Base surface height at `(x, y)`, m.
    #[inline]
    pub fn base_height(&self, x: f64, y: f64) -> f64 {
        match &self.base {
            Base::Plane { tan_slope } => -tan_slope * x,
            Base::Grid(g) => g.height(x, y),
        }
    }

    /// Gradient of the base surface `(dz/dx, dz/dy)`.
    #[inline]
    pub fn base_gradient(&self, x: f64, y: f64) -> [f64; 2] {
        match &self.base {
            Base::Plane { tan_slope } => [-tan_slope, 0.0],
            Base::Grid(g) => {
                let h = g.cell;
                [
                    (g.height(x + h, y) - g.height(x - h, y)) / (2.0 * h),
                    (g.height(x, y + h) - g.height(x, y - h)) / (2.0 * h),
                ]
            }
        }
    }

    /// Snow surface height and its gradient `(H, dH/dx, dH/dy)` at `(x, y)`.
    #[inline]
    pub fn sample(&self, x: f64, y: f64) -> (f64, f64, f64) {
        let (mut z, mut zx, mut zy) = match &self.base {
            Base::Plane { tan_slope } => (-tan_slope * x, -tan_slope, 0.0),
            Base::Grid(g) => g.sample(x, y),
        };
        if let Some(b) = &self.bumps {
            let (h, hx, hy) = b.sample(x, y);
            z += h;
            zx += hx;
            zy += hy;
        }
        (z, zx, zy)
    }

    /// Height of the irregularities at `(x, y)`, m.
    #[inline]
    pub fn bump(&self, x: f64, y: f64) -> f64 {
        self.bumps.as_ref().map_or(0.0, |g| g.height(x, y))
    }

    /// Snow surface height `H = base + bumps`, m.
    #[inline]
    pub fn height(&self, x: f64, y: f64) -> f64 {
        self.base_height(x, y) + self.bump(x, y)
    }

    /// `tan(slope)` when the base surface is the plane slope (no elevation grid).
    pub fn plane_tan_slope(&self) -> Option<f64> {
        match &self.base {
            Base::Plane { tan_slope } => Some(*tan_slope),
            Base::Grid(_) => None,
        }
    }

    /// Whether `(x, y)` lies on the slope.
    pub fn contains(&self, x: f64, y: f64) -> bool {
        let e = self.extent;
        x >= e[0] && x <= e[1] && y >= e[2] && y <= e[3]
    }
}

/// Seeded fractal Perlin irregularities: octaves from the longest to the shortest wavelength,
/// each with amplitude proportional to its wavelength, scaled to the requested RMS height.
fn bump_grid(p: &TerrainParams, extent: [f64; 4], seed: u64) -> HeightGrid {
    let margin = 2.0;
    let cell = p.bumps_cell_m;
    let x0 = extent[0] - margin;
    let y0 = extent[2] - margin;
    let ncols = (((extent[1] - extent[0]) + 2.0 * margin) / cell).ceil() as usize + 1;
    let nrows = (((extent[3] - extent[2]) + 2.0 * margin) / cell).ceil() as usize + 1;
    let mut octaves = Vec::new();
    let mut lambda = p.bumps_max_wavelength_m;
    let mut k = 0u32;
    while lambda >= p.bumps_min_wavelength_m * 0.999 && k < 16 {
        let s = (seed as u32) ^ (seed >> 32) as u32;
        octaves.push((
            Perlin::new(s.wrapping_add(k.wrapping_mul(0x9E37_79B9))),
            lambda,
        ));
        lambda *= 0.5;
        k += 1;
    }
    let mut z = vec![0.0f32; ncols * nrows];
    for (n, lam) in &octaves {
        // each octave on its own lattice, 8 samples a wavelength (never finer than the grid),
        // spread onto the grid bilinearly: the long wavelengths cost almost nothing
        let step = (lam / 8.0).max(cell);
        let k = (step / cell).round().max(1.0) as usize;
        let step = k as f64 * cell;
        let (oc, or) = (ncols / k + 2, nrows / k + 2);
        // rows in parallel: every value is computed as it would be in order
        let mut coarse = vec![0.0f64; oc * or];
        coarse.par_chunks_mut(oc).enumerate().for_each(|(r, row)| {
            let y = y0 + r as f64 * step;
            for (c, v) in row.iter_mut().enumerate() {
                let x = x0 + c as f64 * step;
                // offset so lattice points (where Perlin is zero) do not align across octaves
                *v = lam * n.get([x / lam + 0.37, y / lam + 0.61]);
            }
        });
        if k == 1 {
            // the lattice is the grid: the bilinear spread is the lattice's own value
            z.par_chunks_mut(ncols).enumerate().for_each(|(r, row)| {
                let lattice = &coarse[r * oc..r * oc + ncols];
                for (v, a) in row.iter_mut().zip(lattice) {
                    *v += *a as f32;
                }
            });
            continue;
        }
        z.par_chunks_mut(ncols).enumerate().for_each(|(r, row)| {
            let (rr, ty) = (r / k, (r % k) as f64 / k as f64);
            for (c, v) in row.iter_mut().enumerate() {
                let (cc, tx) = (c / k, (c % k) as f64 / k as f64);
                let i = rr * oc + cc;
                let a = coarse[i] + (coarse[i + 1] - coarse[i]) * tx;
                let b = coarse[i + oc] + (coarse[i + oc + 1] - coarse[i + oc]) * tx;
                *v += (a + (b - a) * ty) as f32;
            }
        });
    }
    let sum2: f64 = z.iter().map(|v| (*v as f64) * (*v as f64)).sum();
    let rms = (sum2 / z.len() as f64).sqrt();
    let scale = if rms > 0.0 { p.bumps_rms_m / rms } else { 0.0 };
    for v in &mut z {
        *v = (*v as f64 * scale) as f32;
    }
    HeightGrid {
        ncols,
        nrows,
        x0,
        y0,
        cell,
        z,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plane_slope_has_its_inclination() {
        let t = Terrain::plane(7.0, 100.0, 40.0);
        let g = t.base_gradient(3.0, 1.0);
        assert!((g[0].atan().to_degrees() + 7.0).abs() < 1e-12);
        assert_eq!(t.height(10.0, 5.0), t.base_height(10.0, 5.0));
    }

    #[test]
    fn bumps_are_seeded_and_have_the_requested_rms() {
        let p = TerrainParams {
            length_m: 30.0,
            width_m: 10.0,
            bumps_rms_m: 0.03,
            ..Default::default()
        };
        let a = Terrain::new(&p, Path::new("."), 1).unwrap();
        let b = Terrain::new(&p, Path::new("."), 1).unwrap();
        let c = Terrain::new(&p, Path::new("."), 2).unwrap();
        assert_eq!(a, b);
        assert_ne!(a, c);
        let g = a.bumps.as_ref().unwrap();
        let rms = (g.z.iter().map(|v| (*v as f64).powi(2)).sum::<f64>() / g.z.len() as f64).sqrt();
        assert!((rms - 0.03).abs() < 1e-6, "{rms}");
        // irregularities, not noise: neighbouring cells differ far less than the amplitude
        let step = (a.bump(10.0, 0.0) - a.bump(10.05, 0.0)).abs();
        assert!(step < 0.01, "{step}");
    }

    #[test]
    fn elevation_grid_becomes_the_base() {
        let dir = std::env::temp_dir().join(format!("skibot-terrain-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut asc = String::from("ncols 4\nnrows 3\nxllcorner 0\nyllcorner -1.5\ncellsize 1\n");
        for _ in 0..3 {
            asc.push_str("0 -0.5 -1 -1.5\n");
        }
        std::fs::write(dir.join("s.asc"), asc).unwrap();
        let p = TerrainParams {
            elevation_grid: "s.asc".into(),
            bumps_rms_m: 0.0,
            ..Default::default()
        };
        let t = Terrain::new(&p, &dir, 0).unwrap();
        assert_eq!(t.extent, [0.5, 3.5, -1.0, 1.0]);
        assert!((t.base_height(1.5, 0.0) + 0.5).abs() < 1e-12);
        assert!((t.base_gradient(2.0, 0.0)[0] + 0.5).abs() < 1e-12);
        let missing = TerrainParams {
            elevation_grid: "nope.asc".into(),
            ..Default::default()
        };
        let e = Terrain::new(&missing, &dir, 0).unwrap_err();
        assert!(e.to_string().starts_with("terrain.elevation_grid"), "{e}");
    }
}
