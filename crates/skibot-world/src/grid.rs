//! A regular height grid with bilinear interpolation, and ESRI ASCII grid (`.asc`) import.

use std::path::Path;

/// What an imported elevation grid may hold, checked before anything is allocated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridLimits {
    /// Most nodes (`ncols x nrows`): 2.5e7, 100 MB of heights.
    pub max_nodes: u64,
    /// Cell size range, m.
    pub cell_m: [f64; 2],
    /// Longest side, m.
    pub max_extent_m: f64,
    /// Largest distance of the origin from zero, m.
    pub max_origin_m: f64,
    /// Largest height, m.
    pub max_height_m: f64,
}

/// The limits of [`HeightGrid::parse_esri_ascii`].
pub const GRID_LIMITS: GridLimits = GridLimits {
    max_nodes: 25_000_000,
    cell_m: [0.01, 100.0],
    max_extent_m: 20_000.0,
    max_origin_m: 1e7,
    max_height_m: 10_000.0,
};

/// Heights on a regular grid: `z[row * ncols + col]` at `(x0 + col * cell, y0 + row * cell)`.
#[derive(Debug, Clone, PartialEq)]
pub struct HeightGrid {
    /// Columns (along x).
    pub ncols: usize,
    /// Rows (along y).
    pub nrows: usize,
    /// x of column 0, m.
    pub x0: f64,
    /// y of row 0, m.
    pub y0: f64,
    /// Cell size, m.
    pub cell: f64,
    /// Heights, row-major with row 0 at `y0`, m.
    pub z: Vec<f32>,
}

/// Errors reading an elevation grid.
#[derive(Debug, thiserror::Error)]
pub enum GridError {
    /// The file could not be read.
    #[error("cannot read elevation grid {path}: {source}")]
    Io {
        /// File path.
        path: String,
        /// Cause.
        source: std::io::Error,
    },
    /// The file is not a valid ESRI ASCII grid.
    #[error("elevation grid {path}, line {line}: {reason}")]
    Format {
        /// File path.
        path: String,
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        reason: String,
    },
}

/// Catmull-Rom weights of the four neighbours at parameter `t` in `[0, 1]`, and their
/// derivatives with respect to `t`.
#[inline]
fn catmull_rom(t: f64) -> ([f64; 4], [f64; 4]) {
    let t2 = t * t;
    let t3 = t2 * t;
    (
        [
            0.5 * (-t3 + 2.0 * t2 - t),
            0.5 * (3.0 * t3 - 5.0 * t2 + 2.0),
            0.5 * (-3.0 * t3 + 4.0 * t2 + t),
            0.5 * (t3 - t2),
        ],
        [
            0.5 * (-3.0 * t2 + 4.0 * t - 1.0),
            0.5 * (9.0 * t2 - 10.0 * t),
            0.5 * (-9.0 * t2 + 8.0 * t + 1.0),
            0.5 * (3.0 * t2 - 2.0 * t),
        ],
    )
}

impl HeightGrid {
    /// Bilinear height at `(x, y)`; clamped to the grid's edge outside it.
    #[inline]
    pub fn height(&self, x: f64, y: f64) -> f64 {
        let fx = ((x - self.x0) / self.cell).clamp(0.0, (self.ncols - 1) as f64);
        let fy = ((y - self.y0) / self.cell).clamp(0.0, (self.nrows - 1) as f64);
        let c = (fx as usize).min(self.ncols.saturating_sub(2));
        let r = (fy as usize).min(self.nrows.saturating_sub(2));
        let (tx, ty) = (fx - c as f64, fy - r as f64);
        let i = r * self.ncols + c;
        let z00 = self.z[i] as f64;
        let z10 = self.z[i + 1] as f64;
        let z01 = self.z[i + self.ncols] as f64;
        let z11 = self.z[i + self.ncols + 1] as f64;
        let a = z00 + (z10 - z00) * tx;
        let b = z01 + (z11 - z01) * tx;
        a + (b - a) * ty
    }

    /// Height and gradient `(z, dz/dx, dz/dy)` at `(x, y)` by Catmull-Rom bicubic interpolation:
    /// it passes through the grid's heights and is continuous with its slope (C1), so contact
    /// forces that depend on the slope and on the rate at which the terrain passes under a ski
    /// do not jump at cell edges. Clamped to the grid's edge outside it.
    #[inline]
    pub fn sample(&self, x: f64, y: f64) -> (f64, f64, f64) {
        let fx = ((x - self.x0) / self.cell).clamp(0.0, (self.ncols - 1) as f64);
        let fy = ((y - self.y0) / self.cell).clamp(0.0, (self.nrows - 1) as f64);
        let c = (fx as usize).min(self.ncols.saturating_sub(2));
        let r = (fy as usize).min(self.nrows.saturating_sub(2));
        let (tx, ty) = (fx - c as f64, fy - r as f64);
        let (wx, dx) = catmull_rom(tx);
        let (wy, dy) = catmull_rom(ty);
        // inside the grid the 4 x 4 nodes are four runs of four in the rows (no clamping)
        if c >= 1 && c + 2 < self.ncols && r >= 1 && r + 2 < self.nrows {
            let (mut z, mut zx, mut zy) = (0.0, 0.0, 0.0);
            for (j, (wyj, dyj)) in wy.iter().zip(dy.iter()).enumerate() {
                let start = (r + j - 1) * self.ncols + c - 1;
                let run = &self.z[start..start + 4];
                let (mut a, mut ad) = (0.0, 0.0);
                for ((v, w), d) in run.iter().zip(wx.iter()).zip(dx.iter()) {
                    let v = *v as f64;
                    a += w * v;
                    ad += d * v;
                }
                z += wyj * a;
                zx += wyj * ad;
                zy += dyj * a;
            }
            return (z, zx / self.cell, zy / self.cell);
        }
        self.sample_clamped(c, r, (wx, dx), (wy, dy))
    }

    /// [`HeightGrid::sample`]'s sum over the 4 x 4 nodes around cell `(c, r)` with the nodes
    /// beyond the grid's edge clamped to it.
    fn sample_clamped(
        &self,
        c: usize,
        r: usize,
        (wx, dx): ([f64; 4], [f64; 4]),
        (wy, dy): ([f64; 4], [f64; 4]),
    ) -> (f64, f64, f64) {
        let (nc, nr) = (self.ncols as isize, self.nrows as isize);
        let (mut z, mut zx, mut zy) = (0.0, 0.0, 0.0);
        for (j, (wyj, dyj)) in wy.iter().zip(dy.iter()).enumerate() {
            let rr = (r as isize + j as isize - 1).clamp(0, nr - 1) as usize;
            let row = &self.z[rr * self.ncols..(rr + 1) * self.ncols];
            let (mut a, mut ad) = (0.0, 0.0);
            for i in 0..4 {
                let cc = (c as isize + i as isize - 1).clamp(0, nc - 1) as usize;
                let v = row[cc] as f64;
                a += wx[i] * v;
                ad += dx[i] * v;
            }
            z += wyj * a;
            zx += wyj * ad;
            zy += dyj * a;
        }
        (z, zx / self.cell, zy / self.cell)
    }

    /// The extent `[x_min, x_max, y_min, y_max]`, m.
    pub fn extent(&self) -> [f64; 4] {
        [
            self.x0,
            self.x0 + (self.ncols - 1) as f64 * self.cell,
            self.y0,
            self.y0 + (self.nrows - 1) as f64 * self.cell,
        ]
    }

    /// Parses an ESRI ASCII grid. The header gives `ncols`, `nrows`, `xllcorner` or `xllcenter`,
    /// `yllcorner` or `yllcenter`, `cellsize` and optionally `NODATA_value`; the data rows run from
    /// north (largest y) to south. Cell centres become grid nodes, so the cell size is honoured.
    /// A UTF-8 byte-order mark and lines starting with `#` are skipped; a header given twice,
    /// a centre origin mixed with a corner one, and sizes or heights beyond [`GRID_LIMITS`] are
    /// refused before anything is allocated.
    pub fn parse_esri_ascii(text: &str, path: &str) -> Result<Self, GridError> {
        let err = |line: usize, reason: String| GridError::Format {
            path: path.to_string(),
            line,
            reason,
        };
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        let mut lines = text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim_start().starts_with('#'))
            .peekable();
        let mut header: [Option<(f64, usize)>; 7] = [None; 7];
        const KEYS: [&str; 7] = [
            "ncols",
            "nrows",
            "xllcorner",
            "yllcorner",
            "xllcenter",
            "yllcenter",
            "cellsize",
        ];
        let mut nodata = None;
        while let Some((i, line)) = lines.peek().copied() {
            let mut parts = line.split_whitespace();
            let Some(key) = parts.next() else {
                lines.next();
                continue;
            };
            if key.parse::<f64>().is_ok() || key.starts_with('-') {
                break;
            }
            let value = parts
                .next()
                .ok_or_else(|| err(i + 1, format!("header `{key}` has no value")))?;
            let num: f64 = value
                .parse()
                .map_err(|_| err(i + 1, format!("header `{key}` = `{value}` is not a number")))?;
            if !num.is_finite() {
                return Err(err(
                    i + 1,
                    format!("header `{key}` = `{value}` is not finite"),
                ));
            }
            let lower = key.to_ascii_lowercase();
            if lower == "nodata_value" {
                if nodata.is_some() {
                    return Err(err(i + 1, format!("header `{key}` is given twice")));
                }
                nodata = Some(num);
            } else if let Some(k) = KEYS.iter().position(|k| *k == lower) {
                if let Some((_, first)) = header[k] {
                    return Err(err(
                        i + 1,
                        format!("header `{key}` is given twice (first on line {first})"),
                    ));
                }
                header[k] = Some((num, i + 1));
            } else {
                return Err(err(i + 1, format!("unknown header `{key}`")));
            }
            lines.next();
        }
        let need = |k: usize, name: &str| {
            header[k]
                .map(|(v, _)| v)
                .ok_or_else(|| err(1, format!("header `{name}` is missing")))
        };
        let ncols = need(0, "ncols")?;
        let nrows = need(1, "nrows")?;
        let cell = need(6, "cellsize")?;
        let center = match (header[2], header[3], header[4], header[5]) {
            (Some(_), Some(_), None, None) => false,
            (None, None, Some(_), Some(_)) => true,
            (None, None, None, None) | (None, None, _, None) | (None, None, None, _) => {
                return Err(err(
                    1,
                    "header `xllcorner` and `yllcorner` (or `xllcenter` and `yllcenter`) is missing"
                        .into(),
                ))
            }
            (Some(_), None, None, None) | (None, Some(_), None, None) => {
                return Err(err(
                    1,
                    "header `xllcorner` and `yllcorner` must be given together".into(),
                ))
            }
            _ => {
                return Err(err(
                    1,
                    "a corner origin (`xllcorner`, `yllcorner`) mixed with a centre origin (`xllcenter`, `yllcenter`)".into(),
                ))
            }
        };
        let xll = header[if center { 4 } else { 2 }].map_or(0.0, |v| v.0);
        let yll = header[if center { 5 } else { 3 }].map_or(0.0, |v| v.0);
        let l = GRID_LIMITS;
        if ncols < 2.0 || nrows < 2.0 || ncols.fract() != 0.0 || nrows.fract() != 0.0 {
            return Err(err(
                1,
                format!(
                    "ncols and nrows must be whole numbers of at least 2, found {ncols} x {nrows}"
                ),
            ));
        }
        if ncols * nrows > l.max_nodes as f64 {
            return Err(err(
                1,
                format!(
                    "ncols x nrows = {ncols} x {nrows} is more than {} nodes",
                    l.max_nodes
                ),
            ));
        }
        if !(cell >= l.cell_m[0] && cell <= l.cell_m[1]) {
            return Err(err(
                1,
                format!(
                    "cellsize must be between {} and {} m, found {cell}",
                    l.cell_m[0], l.cell_m[1]
                ),
            ));
        }
        let span = (ncols.max(nrows) - 1.0) * cell;
        if span > l.max_extent_m {
            return Err(err(
                1,
                format!(
                    "the grid spans {span} m ({ncols} x {nrows} cells of {cell} m), more than {} m",
                    l.max_extent_m
                ),
            ));
        }
        if xll.abs() > l.max_origin_m || yll.abs() > l.max_origin_m {
            return Err(err(
                1,
                format!(
                    "the origin ({xll}, {yll}) is more than {} m from zero",
                    l.max_origin_m
                ),
            ));
        }
        let (ncols, nrows) = (ncols as usize, nrows as usize);
        let expected = ncols * nrows;
        let mut values = Vec::with_capacity(expected);
        let mut last_line = 1;
        for (i, line) in lines {
            last_line = i + 1;
            for tok in line.split_whitespace() {
                let v: f64 = tok
                    .parse()
                    .map_err(|_| err(i + 1, format!("`{tok}` is not a number")))?;
                if Some(v) == nodata || !v.is_finite() {
                    return Err(err(
                        i + 1,
                        format!(
                            "cell {} holds no data ({tok}); fill the hole before importing",
                            values.len()
                        ),
                    ));
                }
                if v.abs() > l.max_height_m {
                    return Err(err(
                        i + 1,
                        format!(
                            "cell {} is {tok} m high, beyond +-{} m",
                            values.len(),
                            l.max_height_m
                        ),
                    ));
                }
                if values.len() == expected {
                    return Err(err(
                        i + 1,
                        format!("more than the {expected} heights of {ncols} x {nrows}"),
                    ));
                }
                values.push(v as f32);
            }
        }
        if values.len() != expected {
            return Err(err(
                last_line,
                format!(
                    "expected {expected} heights ({ncols} x {nrows}), found {}",
                    values.len()
                ),
            ));
        }
        // flip rows: file row 0 is the northernmost
        let mut z = vec![0.0f32; expected];
        for r in 0..nrows {
            let src = &values[(nrows - 1 - r) * ncols..(nrows - r) * ncols];
            z[r * ncols..(r + 1) * ncols].copy_from_slice(src);
        }
        let half = if center { 0.0 } else { 0.5 * cell };
        Ok(Self {
            ncols,
            nrows,
            x0: xll + half,
            y0: yll + half,
            cell,
            z,
        })
    }

    /// Reads an ESRI ASCII grid file.
    pub fn read_esri_ascii(path: &Path) -> Result<Self, GridError> {
        let p = path.display().to_string();
        // 25e6 nodes (the most a grid may have) of up to 20 characters each
        let text =
            skibot_check::read_text_bounded(path, 512 << 20).map_err(|source| GridError::Io {
                path: p.clone(),
                source,
            })?;
        Self::parse_esri_ascii(&text, &p)
    }

    /// Writes the grid as ESRI ASCII (cell-centre convention).
    pub fn to_esri_ascii(&self) -> String {
        let mut s = format!(
            "ncols {}\nnrows {}\nxllcenter {}\nyllcenter {}\ncellsize {}\n",
            self.ncols, self.nrows, self.x0, self.y0, self.cell
        );
        for r in (0..self.nrows).rev() {
            let row: Vec<String> = self.z[r * self.ncols..(r + 1) * self.ncols]
                .iter()
                .map(|v| format!("{v}"))
                .collect();
            s.push_str(&row.join(" "));
            s.push('\n');
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const ASC: &str = "ncols 3\nnrows 2\nxllcorner 10\nyllcorner 20\ncellsize 2\nNODATA_value -9999\n1 2 3\n4 5 6\n";

    #[test]
    fn esri_rows_run_north_to_south_and_cell_size_is_honoured() {
        let g = HeightGrid::parse_esri_ascii(ASC, "t.asc").unwrap();
        // lower-left cell centre is (11, 21) and holds the first value of the last row
        assert_eq!(g.height(11.0, 21.0), 4.0);
        assert_eq!(g.height(15.0, 21.0), 6.0);
        assert_eq!(g.height(11.0, 23.0), 1.0);
        assert_eq!(g.height(13.0, 22.0), 3.5);
        assert_eq!(g.extent(), [11.0, 15.0, 21.0, 23.0]);
        let back = HeightGrid::parse_esri_ascii(&g.to_esri_ascii(), "b.asc").unwrap();
        assert_eq!(back, g);
    }

    #[test]
    fn bicubic_passes_through_the_nodes_and_its_gradient_is_the_derivative() {
        let mut g = HeightGrid {
            ncols: 8,
            nrows: 6,
            x0: -1.0,
            y0: 2.0,
            cell: 0.5,
            z: vec![0.0; 48],
        };
        for (i, v) in g.z.iter_mut().enumerate() {
            *v = ((i as f32) * 0.37).sin();
        }
        for r in 1..5 {
            for c in 1..7 {
                let (z, _, _) = g.sample(-1.0 + c as f64 * 0.5, 2.0 + r as f64 * 0.5);
                assert!((z - g.z[r * 8 + c] as f64).abs() < 1e-6);
            }
        }
        let h = 1e-6;
        for (x, y) in [(0.3, 3.1), (1.26, 2.77), (0.0, 3.0)] {
            let (_, zx, zy) = g.sample(x, y);
            let fx = (g.sample(x + h, y).0 - g.sample(x - h, y).0) / (2.0 * h);
            let fy = (g.sample(x, y + h).0 - g.sample(x, y - h).0) / (2.0 * h);
            assert!(
                (zx - fx).abs() < 1e-5 && (zy - fy).abs() < 1e-5,
                "({x},{y})"
            );
        }
        // the interior's unclamped sum is the clamped one, bit for bit
        for k in 0..200 {
            let (x, y) = (
                -1.0 + 3.5 * (k as f64 * 0.618).fract(),
                2.0 + 2.5 * (k as f64 * 0.377).fract(),
            );
            let fx = (x - g.x0) / g.cell;
            let fy = (y - g.y0) / g.cell;
            let (c, r) = ((fx as usize).min(6), (fy as usize).min(4));
            let w = (catmull_rom(fx - c as f64), catmull_rom(fy - r as f64));
            assert_eq!(
                g.sample(x, y),
                g.sample_clamped(c, r, w.0, w.1),
                "({x}, {y})"
            );
        }
        // continuous slope across a cell edge
        let (_, a, _) = g.sample(0.5 - 1e-9, 3.2);
        let (_, b, _) = g.sample(0.5 + 1e-9, 3.2);
        assert!((a - b).abs() < 1e-5);
    }

    #[test]
    fn bad_grids_name_the_line() {
        let e = HeightGrid::parse_esri_ascii(&ASC.replace("5 6", "x 6"), "t.asc").unwrap_err();
        assert!(e.to_string().contains("line 8"), "{e}");
        let e = HeightGrid::parse_esri_ascii(&ASC.replace("5 6", "-9999 6"), "t.asc").unwrap_err();
        assert!(e.to_string().contains("no data"), "{e}");
        let e = HeightGrid::parse_esri_ascii(&ASC.replace("4 5 6\n", ""), "t.asc").unwrap_err();
        assert!(e.to_string().contains("expected 6 heights"), "{e}");
        let e =
            HeightGrid::parse_esri_ascii(&ASC.replace("cellsize 2\n", ""), "t.asc").unwrap_err();
        assert!(e.to_string().contains("cellsize"), "{e}");
    }

    #[test]
    fn headers_out_of_range_are_refused_before_allocating() {
        for (from, to, says) in [
            ("xllcorner 10", "xllcorner nan", "not finite"),
            ("xllcorner 10", "xllcorner inf", "not finite"),
            ("xllcorner 10", "xllcorner 1e300", "from zero"),
            ("ncols 3", "ncols 10000000000", "nodes"),
            ("ncols 3\nnrows 2", "ncols 1e9\nnrows 1e9", "nodes"),
            ("cellsize 2", "cellsize 15000", "cellsize must be between"),
            ("cellsize 2", "cellsize 0", "cellsize must be between"),
            ("ncols 3", "ncols 3\nncols 3", "given twice"),
            ("yllcorner 20", "yllcenter 20", "mixed"),
            ("yllcorner 20\n", "", "together"),
            ("4 5 6", "4 5 1e300", "beyond"),
            ("4 5 6", "4 5 6 7", "more than the 6 heights"),
        ] {
            let text = ASC.replace(from, to);
            let e = HeightGrid::parse_esri_ascii(&text, "t.asc").unwrap_err();
            assert!(e.to_string().contains(says), "{to}: {e}");
        }
    }

    #[test]
    fn a_byte_order_mark_and_comment_lines_are_skipped() {
        let text = format!(
            "\u{feff}# exported by a GIS\n{}",
            ASC.replace("1 2 3", "# north row\n1 2 3")
        );
        let g = HeightGrid::parse_esri_ascii(&text, "t.asc").unwrap();
        let plain = HeightGrid::parse_esri_ascii(ASC, "t.asc").unwrap();
        assert_eq!(g, plain);
    }
}
