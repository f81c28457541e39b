//! Figures of a run, in the manner of the paper's: the path on the slope with the gates
//! (fig. 12), the skis' ground reaction forces (fig. 13), the ZMP's deviation from the MSP with
//! the 0.5 b_sr line (figs. 14 and 17), inclination, ground inclination, target angle, distance to
//! the gate and speed (fig. 16), and the path reconstructed by velocity integration with the
//! estimated gates (fig. 19). Each as PNG and SVG, and an `index.html` beside the summary.

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;

/// Errors writing the report.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// Path.
        path: String,
        /// Cause.
        source: std::io::Error,
    },
    /// The log is not the CSV `skibot run` writes.
    #[error("{path}: {reason}")]
    Log {
        /// Path.
        path: String,
        /// What is wrong.
        reason: String,
    },
    /// Drawing failed.
    #[error("drawing {figure}: {reason}")]
    Draw {
        /// Figure name.
        figure: String,
        /// Cause.
        reason: String,
    },
}

/// A run's log, by column.
#[derive(Debug, Clone, Default)]
pub struct Log {
    names: Vec<String>,
    columns: Vec<Vec<f64>>,
}

impl Log {
    /// Reads `log.csv`.
    pub fn read(path: &Path) -> Result<Self, ReportError> {
        let p = path.display().to_string();
        // an hour's run logged at every tick is about 2 GB
        let text =
            skibot_check::read_text_bounded(path, 4 << 30).map_err(|source| ReportError::Io {
                path: p.clone(),
                source,
            })?;
        let mut lines = text.lines();
        let header = lines.next().ok_or_else(|| ReportError::Log {
            path: p.clone(),
            reason: "empty".into(),
        })?;
        let names: Vec<String> = header.split(',').map(str::to_string).collect();
        let mut columns = vec![Vec::new(); names.len()];
        for (i, line) in lines.enumerate() {
            let vals: Vec<&str> = line.split(',').collect();
            if vals.len() != names.len() {
                return Err(ReportError::Log {
                    path: p,
                    reason: format!(
                        "row {} has {} values, the header {}",
                        i + 2,
                        vals.len(),
                        names.len()
                    ),
                });
            }
            for (c, v) in columns.iter_mut().zip(vals) {
                c.push(v.parse().unwrap_or(f64::NAN));
            }
        }
        Ok(Self { names, columns })
    }

    /// The column names, in the log's order.
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// Rows in the log.
    pub fn rows(&self) -> usize {
        self.columns.first().map_or(0, Vec::len)
    }

    /// A column by name (empty when absent).
    pub fn col(&self, name: &str) -> &[f64] {
        self.names
            .iter()
            .position(|n| n == name)
            .map_or(&[][..], |i| &self.columns[i][..])
    }
}

/// A gate to mark on the path.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mark {
    /// Position, m.
    pub x: f64,
    /// Position, m.
    pub y: f64,
    /// Blue (else red).
    pub blue: bool,
}

struct Series<'a> {
    label: &'a str,
    x: &'a [f64],
    y: Vec<f64>,
    color: RGBColor,
}

fn range(vals: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in vals.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if hi - lo < 1e-9 {
        return (lo - 0.5, hi + 0.5);
    }
    let pad = 0.05 * (hi - lo);
    (lo - pad, hi + pad)
}

const FONT: &[u8] = include_bytes!("../../../assets/DejaVuSans.ttf");

fn register_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

#[allow(clippy::too_many_arguments)]
fn chart<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    xlabel: &str,
    ylabel: &str,
    series: &[Series],
    hlines: &[f64],
    marks: &[(Mark, bool)],
    yrange: Option<(f64, f64)>,
) -> Result<(), String> {
    let (x0, x1) = range(
        series
            .iter()
            .flat_map(|s| s.x.iter().copied())
            .chain(marks.iter().map(|m| m.0.x)),
    );
    let (y0, y1) = yrange.unwrap_or_else(|| {
        range(
            series
                .iter()
                .flat_map(|s| s.y.iter().copied())
                .chain(marks.iter().map(|m| m.0.y))
                .chain(hlines.iter().copied()),
        )
    });
    let mut c = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 16))
        .margin(8)
        .x_label_area_size(32)
        .y_label_area_size(56)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| e.to_string())?;
    c.configure_mesh()
        .x_desc(xlabel)
        .y_desc(ylabel)
        .label_style(("sans-serif", 12))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(|e| e.to_string())?;
    for &h in hlines {
        c.draw_series(LineSeries::new([(x0, h), (x1, h)], BLACK.stroke_width(1)))
            .map_err(|e| e.to_string())?;
    }
    for s in series {
        let color = s.color;
        let pts =
            s.x.iter()
                .copied()
                .zip(s.y.iter().copied())
                .filter(|(a, b)| a.is_finite() && b.is_finite());
        c.draw_series(LineSeries::new(pts, color.stroke_width(1)))
            .map_err(|e| e.to_string())?
            .label(s.label)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2))
            });
    }
    for (m, hollow) in marks {
        let color = if m.blue {
            RGBColor(30, 60, 220)
        } else {
            RGBColor(220, 30, 30)
        };
        let style = if *hollow {
            color.stroke_width(2)
        } else {
            color.filled()
        };
        c.draw_series(std::iter::once(Rectangle::new(
            [(m.x - 0.3, m.y - 0.3), (m.x + 0.3, m.y + 0.3)],
            style,
        )))
        .map_err(|e| e.to_string())?;
    }
    if !series.is_empty() {
        c.configure_series_labels()
            .label_font(("sans-serif", 11))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(|e| e.to_string())?;
    }
    Ok(())
}

const C1: RGBColor = RGBColor(31, 119, 180);
const C2: RGBColor = RGBColor(255, 127, 14);
const C3: RGBColor = RGBColor(44, 160, 44);
const C4: RGBColor = RGBColor(214, 39, 40);

fn ratio(a: &[f64], b: &[f64]) -> Vec<f64> {
    a.iter()
        .zip(b)
        .map(|(x, y)| if *y > 0.0 { x / y } else { f64::NAN })
        .collect()
}

fn deg(a: &[f64]) -> Vec<f64> {
    a.iter().map(|v| v.to_degrees()).collect()
}

/// A line on the slope to draw beside the run's path: its label, `x` and `y`.
pub type Line<'a> = (&'a str, &'a [f64], &'a [f64]);

/// The figures [`write_figures`] draws, each as `NAME.png` and `NAME.svg`.
pub const FIGURES: [&str; 5] = ["path", "forces", "zmp", "inclination", "reconstruction"];

/// Writes the figures for a run into `dir` and returns their file stems; `optimal` is the
/// quickest line through the gates, drawn beside the path.
pub fn write_figures(
    dir: &Path,
    log: &Log,
    gates: &[Mark],
    estimates: &[Mark],
    locked: Option<&Log>,
    optimal: Option<Line>,
) -> Result<Vec<String>, ReportError> {
    register_font();
    let t = log.col("t");
    let mut made = Vec::new();
    let sizes = [
        (1000, 360),
        (1000, 340),
        (1000, 380),
        (1000, 900),
        (1000, 360),
    ];
    let figs: Vec<(&str, (u32, u32))> = FIGURES.iter().copied().zip(sizes).collect();
    for (name, size) in figs {
        let png = dir.join(format!("{name}.png"));
        let svg = dir.join(format!("{name}.svg"));
        let draw_on = |which: &str| -> Result<(), String> {
            macro_rules! body {
                ($root:expr) => {{
                    let root = $root;
                    root.fill(&WHITE).map_err(|e| e.to_string())?;
                    match name {
                        "path" => {
                            let marks: Vec<(Mark, bool)> = gates.iter().map(|g| (*g, false)).collect();
                            let mut s = vec![Series { label: "robot", x: log.col("x"), y: log.col("y").to_vec(), color: C1 }];
                            if let Some((label, x, y)) = optimal {
                                s.push(Series { label, x, y: y.to_vec(), color: C2 });
                            }
                            chart(&root, "Path on the slope (fig. 12)", "x down the fall line [m]", "y [m]",
                                &s, &[], &marks, None)?;
                        }
                        "forces" => chart(&root, "Ground reaction forces of both skis (fig. 13)", "t [s]", "normal force [N]",
                            &[Series { label: "left ski", x: t, y: log.col("fn_l").to_vec(), color: C1 },
                              Series { label: "right ski", x: t, y: log.col("fn_r").to_vec(), color: C2 }],
                            &[], &[], None)?,
                        "zmp" => {
                            let mut s = vec![
                                Series { label: "model ZMP (eqs. 14-15)", x: t, y: ratio(log.col("zmp_model"), log.col("b_sr_model")), color: C1 },
                                Series { label: "same legs, torso fixed (fig. 17)", x: t, y: ratio(log.col("zmp_fixed_torso"), log.col("b_sr_model")), color: C2 },
                                Series { label: "true centre of pressure", x: t, y: ratio(log.col("cop_dev"), log.col("b_sr")), color: C3 },
                            ];
                            if let Some(l) = locked {
                                s.push(Series { label: "model ZMP, torso locked run", x: l.col("t"), y: ratio(l.col("zmp_model"), l.col("b_sr_model")), color: C4 });
                            }
                            chart(&root, "ZMP deviation from the MSP over b_sr (figs. 14, 17); lines at +-0.5", "t [s]", "(y_ZMP - y_MSP) / b_sr",
                                &s, &[0.5, -0.5], &[], Some((-1.05, 1.05)))?;
                        }
                        "inclination" => {
                            let parts = root.split_evenly((5, 1));
                            chart(&parts[0], "Inclination (fig. 16)", "t [s]", "theta [deg]",
                                &[Series { label: "desired", x: t, y: deg(log.col("theta_cmd")), color: C2 },
                                  Series { label: "limited", x: t, y: deg(log.col("theta_lim")), color: C3 },
                                  Series { label: "real", x: t, y: deg(log.col("theta")), color: C1 },
                                  Series { label: "margin", x: t, y: deg(log.col("margin_min")), color: RGBColor(150, 150, 150) },
                                  Series { label: "margin", x: t, y: deg(log.col("margin_max")), color: RGBColor(150, 150, 150) }],
                                &[], &[], None)?;
                            chart(&parts[1], "Local ground inclination", "t [s]", "psi [deg]",
                                &[Series { label: "true", x: t, y: deg(log.col("psi")), color: C1 },
                                  Series { label: "estimated", x: t, y: deg(log.col("psi_est")), color: C2 }],
                                &[], &[], None)?;
                            chart(&parts[2], "Target angle", "t [s]", "phi - phi_o [deg]",
                                &[Series { label: "seen by vision (0 when lost)", x: t, y: deg(log.col("seen_bearing")), color: C1 },
                                  Series { label: "navigation's, to its current gate", x: t, y: deg(log.col("target_angle")), color: C2 }],
                                &[], &[], None)?;
                            chart(&parts[3], "Distance to the gate", "t [s]", "d_o [m]",
                                &[Series { label: "seen by vision (maximal when lost)", x: t, y: log.col("seen_distance").to_vec(), color: C1 },
                                  Series { label: "navigation's", x: t, y: log.col("gate_distance").to_vec(), color: C2 }],
                                &[], &[], None)?;
                            chart(&parts[4], "Speed", "t [s]", "v [m/s]",
                                &[Series { label: "true", x: t, y: log.col("v").to_vec(), color: C1 },
                                  Series { label: "GPS", x: t, y: log.col("sens_gps").to_vec(), color: C2 }],
                                &[], &[], None)?;
                        }
                        _ => {
                            let mut marks: Vec<(Mark, bool)> = gates.iter().map(|g| (*g, true)).collect();
                            marks.extend(estimates.iter().map(|g| (*g, false)));
                            chart(&root, "Path by velocity integration and estimated gates (fig. 19; hollow: true gates)", "x [m]", "y [m]",
                                &[Series { label: "true path", x: log.col("x"), y: log.col("y").to_vec(), color: C1 },
                                  Series { label: "reconstructed", x: log.col("nav_x"), y: log.col("nav_y").to_vec(), color: C2 }],
                                &[], &marks, None)?;
                        }
                    }
                    root.present().map_err(|e| e.to_string())?;
                }};
            }
            if which == "png" {
                body!(BitMapBackend::new(&png, size).into_drawing_area());
            } else {
                body!(SVGBackend::new(&svg, size).into_drawing_area());
            }
            Ok(())
        };
        for which in ["png", "svg"] {
            draw_on(which).map_err(|reason| ReportError::Draw {
                figure: format!("{name}.{which}"),
                reason,
            })?;
        }
        made.push(name.to_string());
    }
    Ok(made)
}

/// Draws `lines` on the slope with the gates as `DIR/NAME.png` and `.svg`.
pub fn write_line_figure(
    dir: &Path,
    name: &str,
    title: &str,
    gates: &[Mark],
    lines: &[Line],
) -> Result<(), ReportError> {
    register_font();
    let marks: Vec<(Mark, bool)> = gates.iter().map(|g| (*g, false)).collect();
    let colors = [C1, C2, C3, C4];
    let series: Vec<Series> = lines
        .iter()
        .enumerate()
        .map(|(i, (label, x, y))| Series {
            label,
            x,
            y: y.to_vec(),
            color: colors[i % colors.len()],
        })
        .collect();
    let png = dir.join(format!("{name}.png"));
    let svg = dir.join(format!("{name}.svg"));
    let draw = |which: &str| -> Result<(), String> {
        macro_rules! body {
            ($root:expr) => {{
                let root = $root;
                root.fill(&WHITE).map_err(|e| e.to_string())?;
                chart(
                    &root,
                    title,
                    "x down the fall line [m]",
                    "y [m]",
                    &series,
                    &[],
                    &marks,
                    None,
                )?;
                root.present().map_err(|e| e.to_string())?;
            }};
        }
        if which == "png" {
            body!(BitMapBackend::new(&png, (1000, 360)).into_drawing_area());
        } else {
            body!(SVGBackend::new(&svg, (1000, 360)).into_drawing_area());
        }
        Ok(())
    };
    for which in ["png", "svg"] {
        draw(which).map_err(|reason| ReportError::Draw {
            figure: format!("{name}.{which}"),
            reason,
        })?;
    }
    Ok(())
}

/// The run's summary as a table a reader takes in at a glance: outcome, gates, times, stability,
/// with units and sensible rounding (empty when the summary does not parse).
pub fn summary_table(summary_json: &str) -> String {
    let Ok(v) = serde_json::from_str::<serde_json::Value>(summary_json) else {
        return String::new();
    };
    let num = |k: &str| v.get(k).and_then(|x| x.as_f64());
    let mut rows: Vec<(String, String)> = Vec::new();
    let mut row = |name: &str, value: String| rows.push((name.to_string(), value));
    if let Some(o) = v.get("outcome").and_then(|x| x.as_str()) {
        row("outcome", o.replace('_', " "));
    }
    if let (Some(p), Some(t)) = (v.get("gates_passed"), v.get("gates_total")) {
        row("gates passed", format!("{p} of {t}"));
    }
    let fixed = |x: f64, d: usize, unit: &str| format!("{x:.d$} {unit}").trim_end().to_string();
    for (k, name, d, unit, scale) in [
        ("time_s", "time", 2, "s", 1.0),
        ("optimal_time_s", "quickest line", 2, "s", 1.0),
        ("distance_m", "distance", 1, "m", 1.0),
        ("max_speed_mps", "top speed", 2, "m/s", 1.0),
        ("final_speed_mps", "final speed", 2, "m/s", 1.0),
        (
            "max_zmp_deviation_ratio",
            "true CoP, largest (of b_sr)",
            2,
            "",
            1.0,
        ),
        (
            "time_beyond_half_fraction",
            "time beyond half the support",
            1,
            "%",
            100.0,
        ),
        (
            "model_max_zmp_deviation_ratio",
            "model ZMP, largest (of b_sr)",
            2,
            "",
            1.0,
        ),
        ("min_stability_index", "stability index, least", 2, "", 1.0),
        ("max_ski_force_n", "largest ski force", 0, "N", 1.0),
        ("target_lost_fraction", "target lost", 1, "%", 100.0),
        ("watchdog_held_s", "watchdog held", 2, "s", 1.0),
    ] {
        if let Some(x) = num(k) {
            row(name, fixed(x * scale, d, unit));
        }
    }
    if let Some(r) = num("time_vs_optimal") {
        row(
            "time over the quickest line",
            format!("{:+.1} %", 100.0 * (r - 1.0)),
        );
    }
    if let Some(f) = v.get("course_feasible").and_then(|x| x.as_bool()) {
        row("course feasible", if f { "yes" } else { "no" }.to_string());
    }
    if let Some(s) = v.get("seed") {
        row("seed", s.to_string());
    }
    let esc = |s: &str| {
        s.replace('&', "&amp;")
            .replace('<', "&lt;")
            .replace('>', "&gt;")
    };
    let mut html = String::from("<table class=\"summary\">\n");
    for (k, val) in rows {
        html.push_str(&format!(
            "<tr><td>{}</td><td class=\"v\">{}</td></tr>\n",
            esc(&k),
            esc(&val)
        ));
    }
    html.push_str("</table>\n");
    html
}

/// Writes `index.html`: the summary beside the figures.
pub fn write_index(
    dir: &Path,
    title: &str,
    summary_json: &str,
    figures: &[String],
) -> Result<PathBuf, ReportError> {
    let esc = |s: &str| {
        s.replace('&', "&amp;")
            .replace('<', "&lt;")
            .replace('>', "&gt;")
    };
    let mut html = format!(
        "<!doctype html>\n<html><head><meta charset=\"utf-8\"><title>{t}</title>\n<style>body{{font-family:sans-serif;margin:1.5em;max-width:1100px}} table.summary{{float:right;margin-left:1em;border-collapse:collapse;font-size:13px}} table.summary td{{padding:2px 8px;border-bottom:1px solid #ddd}} table.summary td.v{{text-align:right;font-variant-numeric:tabular-nums}} pre{{background:#f4f4f4;padding:1em;font-size:11px}} img{{max-width:760px;display:block;margin-bottom:1em}}</style></head><body>\n<h1>{t}</h1>\n{table}<details><summary>summary.json</summary><pre>{s}</pre></details>\n",
        t = esc(title),
        table = summary_table(summary_json),
        s = esc(summary_json)
    );
    for f in figures {
        html.push_str(&format!(
            "<a href=\"{f}.svg\"><img src=\"{f}.png\" alt=\"{f}\"></a>\n"
        ));
    }
    // the run's kept camera and chase frames, side by side where both were kept
    let mut frames: Vec<String> = std::fs::read_dir(dir.join("frames"))
        .map(|d| {
            d.filter_map(|e| e.ok())
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| n.ends_with(".png"))
                .collect()
        })
        .unwrap_or_default();
    frames.sort_by(|a, b| {
        let key = |n: &str| n.rsplit('_').next().unwrap_or("").to_string();
        key(a).cmp(&key(b)).then(a.cmp(b))
    });
    if !frames.is_empty() {
        html.push_str("<h2>Frames</h2>\n<div>\n");
        for f in &frames {
            let f = esc(f);
            html.push_str(&format!(
                "<img src=\"frames/{f}\" alt=\"{f}\" title=\"{f}\" style=\"display:inline-block;margin:2px\">\n"
            ));
        }
        html.push_str("</div>\n");
    }
    html.push_str("</body></html>\n");
    let path = dir.join("index.html");
    std::fs::write(&path, html).map_err(|source| ReportError::Io {
        path: path.display().to_string(),
        source,
    })?;
    Ok(path)
}

#[cfg(test)]
mod summary_table_tests {
    use super::summary_table;

    #[test]
    fn the_summary_reads_as_a_table_with_units() {
        let t = summary_table(
            r#"{"outcome":"missed_gate","gates_passed":3,"gates_total":4,"time_s":18.8319999,
               "max_zmp_deviation_ratio":0.4312,"time_beyond_half_fraction":0.0123,
               "time_vs_optimal":1.0332,"course_feasible":true,"seed":7}"#,
        );
        for want in [
            "missed gate",
            "3 of 4",
            "18.83 s",
            "0.43",
            "1.2 %",
            "+3.3 %",
            "yes",
        ] {
            assert!(t.contains(want), "{want} not in {t}");
        }
        assert_eq!(summary_table("not json"), "");
    }
}
