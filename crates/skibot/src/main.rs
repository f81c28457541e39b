//! `skibot`: the skiing robot simulator's command line.

use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::AtomicBool;
use std::sync::{Arc, OnceLock};
use std::time::Instant;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand, ValueEnum};
use skibot_model::RobotModel;
use skibot_sim::{Scenario, ScenarioError, Simulation};

#[derive(Parser)]
#[command(
    name = "skibot",
    version,
    about = "A skiing robot on a ski slope: simulator and autonomy stack"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// What `run` and `lower` share: the scenario, the outputs and how the run goes.
#[derive(clap::Args)]
struct RunArgs {
    /// Scenario file (TOML); omit for the built-in default (the paper's experiment).
    scenario: Option<PathBuf>,
    /// Run a built-in scenario instead: `paper` (the default) or `carving`.
    #[arg(long, conflicts_with = "scenario")]
    preset: Option<String>,
    /// Output directory: summary.json, scenario.toml, log.csv.
    #[arg(long, default_value = "runs/latest")]
    out: PathBuf,
    /// Override the scenario's seed.
    #[arg(long)]
    seed: Option<u64>,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
    /// Do not write the time-series log.
    #[arg(long)]
    no_log: bool,
    /// Override a scenario value: `--set control.torso_locked=true` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    sets: Vec<String>,
    /// Do not draw the figures and index.html.
    #[arg(long)]
    no_figures: bool,
    /// Hold the run to the wall clock: the lower level at rates.control_hz, the upper at
    /// rates.navigation_hz (vision included); summary.json reports each level's deadline
    /// misses and jitter.
    #[arg(long)]
    realtime: bool,
    /// With --split or as `skibot lower`, and --realtime: the lower level never waits for the
    /// upper level; each upper step sends its input and takes the newest answer that has come
    /// back, one upper step late, as two levels on their own clocks do.
    #[arg(long, requires = "realtime")]
    async_upper: bool,
    /// The UDP link's key (overrides the scenario's `link.key_file`).
    #[arg(long)]
    key_file: Option<PathBuf>,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scenario (the built-in default when none is given) and write its results.
    Run {
        #[command(flatten)]
        run: RunArgs,
        /// Also run the same scenario with the torso locked (into DIR/locked) and draw its ZMP
        /// beside this run's (the paper's figs. 14 and 17).
        #[arg(long)]
        compare_torso: bool,
        /// Run the upper level (navigation or the programme) in a second process linked over
        /// UDP on loopback, in lock-step: the same log as in one process (paper section 2).
        #[arg(long)]
        split: bool,
        /// Stream the run to a page in the browser (printed address, loopback): the slope, the
        /// gates and the robot live, the chase camera beside a free view. The run starts when
        /// the page is opened; add --realtime to watch it at the pace of the wall clock.
        #[arg(long)]
        live: bool,
        /// The live view's port (0: any free port, printed).
        #[arg(long, default_value_t = 0, requires = "live")]
        port: u16,
        /// Also stream the live run to Foxglove or Lichtblick through the Foxglove SDK's
        /// WebSocket server on this port (loopback; 0: any free port, printed; Foxglove's
        /// default is 8765): /tf, /skibot/robot, /skibot/scene, /skibot/state.
        #[arg(long, requires = "live")]
        foxglove_port: Option<u16>,
    },
    /// The lower level (plant, sensors, stability control) of a split run: listens on ADDR for
    /// `skibot upper --connect ADDR` with the same scenario, then runs and writes as `run` does.
    Lower {
        /// Address to listen on, IP:PORT (loopback only without a key).
        #[arg(long)]
        listen: String,
        #[command(flatten)]
        run: RunArgs,
    },
    /// The upper level (perception's answer to navigation, or the radius programme) of a split
    /// run: connects to `skibot lower --listen ADDR` and answers it until the run ends.
    Upper {
        /// The lower level's address, IP:PORT.
        #[arg(long)]
        connect: String,
        /// Scenario file (TOML), the lower level's; omit for the built-in default.
        scenario: Option<PathBuf>,
        /// Run a built-in scenario instead.
        #[arg(long, conflicts_with = "scenario")]
        preset: Option<String>,
        /// Override the scenario's seed.
        #[arg(long)]
        seed: Option<u64>,
        /// Override a scenario value (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
        /// The UDP link's key (overrides the scenario's `link.key_file`).
        #[arg(long)]
        key_file: Option<PathBuf>,
    },
    /// Draw the figures and index.html of a run directory again (optionally with the ZMP of a
    /// torso-locked run of the same scenario beside it).
    Figures {
        /// Run directory (with log.csv, summary.json, scenario.toml).
        dir: PathBuf,
        /// A torso-locked run's directory.
        #[arg(long)]
        locked: Option<PathBuf>,
    },
    /// Run a scenario over many seeds in parallel (noise, terrain and generated courses all
    /// follow the seed) and summarise the runs; `sweep merge` joins shards.
    #[command(args_conflicts_with_subcommands = true)]
    Sweep {
        #[command(subcommand)]
        command: Option<SweepCommand>,
        /// Scenario file (TOML); omit for the built-in default.
        scenario: Option<PathBuf>,
        /// Run a built-in scenario instead.
        #[arg(long, conflicts_with = "scenario")]
        preset: Option<String>,
        /// Number of seeds (1 to 1000000).
        #[arg(long, default_value_t = 100, value_parser = clap::value_parser!(u64).range(1..=1_000_000))]
        seeds: u64,
        /// First seed.
        #[arg(long, default_value_t = 1)]
        first: u64,
        /// Output directory: runs.csv, sweep.json.
        #[arg(long, default_value = "runs/sweep")]
        out: PathBuf,
        /// Override a scenario value (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
        /// Continue a sweep that was stopped: the runs already in OUT/runs.jsonl are kept and
        /// only the others are made (the scenario must be the one it was started with).
        #[arg(long)]
        resume: bool,
        /// Run only shard K of N (`K/N`, K from 0): the seeds whose offset from --first leaves
        /// K when divided by N, so that N machines share a sweep; `sweep merge` joins them.
        #[arg(long, value_name = "K/N")]
        shard: Option<String>,
    },
    /// Compute the quickest line through the gates for this robot (its turn limits against its
    /// speed, the slope's gain, friction and drag, the edge changes) and write optimal.json and
    /// optimal.png/svg.
    Optimal {
        /// Scenario file (TOML); omit for the built-in default.
        scenario: Option<PathBuf>,
        /// A built-in scenario instead.
        #[arg(long, conflicts_with = "scenario")]
        preset: Option<String>,
        /// Output directory.
        #[arg(long, default_value = "runs/optimal")]
        out: PathBuf,
        /// Override the scenario's seed (generated courses follow it).
        #[arg(long)]
        seed: Option<u64>,
        /// Override a scenario value (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
    },
    /// The robot's camera and vision.
    Vision {
        #[command(subcommand)]
        command: VisionCommand,
    },
    /// Scenario files.
    Scenario {
        #[command(subcommand)]
        command: ScenarioCommand,
    },
    /// The robot's model.
    Model {
        #[command(subcommand)]
        command: ModelCommand,
    },
    /// Replay a run in 3D in the browser: serves a page on loopback (the address is printed)
    /// with the slope, gates and robot animated, the chase camera beside a free view, a time
    /// slider, and the run's summary and figures.
    View {
        /// Run directory.
        dir: PathBuf,
        /// Port on 127.0.0.1 (0: any free one).
        #[arg(long, default_value_t = 8080)]
        port: u16,
    },
    /// A run in another format.
    Export {
        #[command(subcommand)]
        command: ExportCommand,
    },
}

#[derive(Subcommand)]
enum ExportCommand {
    /// The run in DIR as binary glTF (DIR/run.glb unless --out): the slope, the gates and the
    /// robot animated from its log, for Blender or any glTF viewer.
    Gltf {
        /// Run directory (with scenario.toml and log.csv).
        dir: PathBuf,
        /// Output file.
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

#[derive(Subcommand)]
enum ScenarioCommand {
    /// Print the complete default scenario (or a preset), to copy and edit.
    Default {
        /// A built-in scenario: `paper` (the default) or `carving`.
        #[arg(long)]
        preset: Option<String>,
    },
    /// Validate a scenario without running it, and print whether its course is feasible for
    /// this robot (and why not), gate by gate.
    Check {
        /// Scenario file (TOML); omit for the built-in default.
        scenario: Option<PathBuf>,
        /// A built-in scenario instead: `paper` or `carving`.
        #[arg(long, conflicts_with = "scenario")]
        preset: Option<String>,
        /// Override a scenario value (repeatable), e.g. `--set terrain.slope_deg=10`.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
        /// Seed (generated courses and the terrain follow it).
        #[arg(long)]
        seed: Option<u64>,
    },
    /// Print the static schedule: each block of a control tick, in order, with its rate, what
    /// it reads and what it writes.
    Schedule {
        /// Scenario file (TOML); omit for the built-in default.
        scenario: Option<PathBuf>,
        /// A built-in scenario instead.
        #[arg(long, conflicts_with = "scenario")]
        preset: Option<String>,
    },
}

#[derive(Subcommand)]
enum SweepCommand {
    /// Join sweeps of the same scenario (shards, or sweeps of other seeds) into one: runs.csv,
    /// sweep.json, runs.jsonl and sweep.toml in OUT, as one sweep of all their seeds would
    /// have written them.
    Merge {
        /// Sweep directories.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
    },
}

#[derive(Subcommand)]
enum VisionCommand {
    /// Run a scenario with vision perception and write every n-th camera frame as PNG
    /// (camera_NNNNN.png; with --chase also the chase view, chase_NNNNN.png).
    Render {
        /// Scenario file (TOML); omit for the built-in default.
        scenario: Option<PathBuf>,
        /// Output directory.
        #[arg(long, default_value = "runs/frames")]
        out: PathBuf,
        /// Keep every n-th frame (30 frames a second).
        #[arg(long, default_value_t = 30)]
        every: u64,
        /// Stop after this many simulated seconds.
        #[arg(long, default_value_t = 30.0)]
        seconds: f64,
        /// Draw the detections into the camera frames.
        #[arg(long)]
        annotate: bool,
        /// Also write the chase view (the paper's environment camera, fig. 11).
        #[arg(long)]
        chase: bool,
        /// Keep the scenario's perception (the frames are rendered, not used) instead of
        /// switching it to vision.
        #[arg(long)]
        geometric: bool,
    },
    /// Score the detector on rendered frames against the ground truth.
    Eval {
        /// Scenario file (TOML) whose terrain, camera, detector and renderer settings are
        /// used; omit for the built-in default.
        scenario: Option<PathBuf>,
        /// Frames to render.
        #[arg(long, default_value_t = 1000)]
        frames: usize,
        /// Seed of the poses, lighting and distractors.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Score an image set instead (DIR/truth.json in the layout of docs/vision-set.md, from
        /// any renderer or camera), with the scenario's detector.
        #[arg(long, value_name = "DIR")]
        images: Option<PathBuf>,
        /// Override a scenario value (repeatable), e.g. `--set detector.yaw_deg=15`.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
    },
    /// Write an image set from skibot's own renderer in the layout `vision eval --images` reads
    /// (DIR/truth.json and the frames as PNG).
    ExportSet {
        /// Scenario file (TOML) whose terrain, camera and renderer settings are used.
        scenario: Option<PathBuf>,
        /// Output directory.
        #[arg(long, default_value = "runs/vision-set")]
        out: PathBuf,
        /// Frames to render.
        #[arg(long, default_value_t = 200)]
        frames: usize,
        /// Seed of the poses, lighting and distractors.
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
    /// Print the fences found in PNG or JPEG images as JSON (the format read from the file's
    /// content, not its name; an image that cannot be read gets an entry with its error, and
    /// the exit code is 2 once all are done).
    #[command(allow_negative_numbers = true)]
    Detect {
        /// Images.
        images: Vec<PathBuf>,
        /// Take the camera's field of view and pitch and the detector's settings (fence size
        /// included) from this scenario; the flags below override them.
        #[arg(long)]
        scenario: Option<PathBuf>,
        /// Camera heading of the optical axis, deg (bearings are measured from it).
        #[arg(long, default_value_t = 0.0)]
        heading_deg: f64,
        /// Camera roll, deg (positive: right side down; the robot's theta + q3 + psi).
        #[arg(long, default_value_t = 0.0)]
        roll_deg: f64,
        /// Camera pitch down, deg [scenario: camera.pitch_deg, 8].
        #[arg(long)]
        pitch_deg: Option<f64>,
        /// Horizontal field of view, deg [scenario: camera.fov_deg, 78].
        #[arg(long)]
        fov_deg: Option<f64>,
        /// Fence width, m [scenario: detector.fence, 0.6].
        #[arg(long)]
        fence_width_m: Option<f64>,
        /// Fence height, m [scenario: detector.fence, 0.4].
        #[arg(long)]
        fence_height_m: Option<f64>,
    },
}

#[derive(Clone, Copy, ValueEnum)]
enum Format {
    Mjcf,
    Urdf,
}

#[derive(Subcommand)]
enum ModelCommand {
    /// Write the lateral-plane model for an independent engine.
    Export {
        /// Format.
        #[arg(long, value_enum, default_value = "mjcf")]
        format: Format,
        /// Scenario whose robot to export; omit for the default robot.
        #[arg(long)]
        scenario: Option<PathBuf>,
        /// Output file; standard output when omitted.
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

mod foxglove_live;
mod live;
mod rundir;
mod split;
mod sweep;
mod view;

/// A scenario problem: reported with exit code 2.
pub(crate) struct Invalid(pub(crate) String);

fn preset(name: &str) -> std::result::Result<Scenario, Invalid> {
    Scenario::preset(name).ok_or_else(|| {
        Invalid(format!(
            "--preset {name}: unknown; the presets are {}",
            skibot_sim::PRESETS.join(", ")
        ))
    })
}

fn load(path: Option<&Path>) -> std::result::Result<(Scenario, PathBuf, String), Invalid> {
    match path {
        None => Ok((Scenario::default(), PathBuf::from("."), "default".into())),
        Some(p) => {
            let s = Scenario::read(p).map_err(|e| Invalid(e.to_string()))?;
            let dir = p
                .parent()
                .map(Path::to_path_buf)
                .unwrap_or_else(|| PathBuf::from("."));
            Ok((s, dir, p.display().to_string()))
        }
    }
}

pub(crate) fn report(e: &ScenarioError) -> Invalid {
    match e {
        ScenarioError::Invalid { path, errors } => {
            let mut s = format!("invalid scenario {path}:");
            for err in errors {
                s.push_str(&format!("\n  {err}"));
            }
            Invalid(s)
        }
        other => Invalid(other.to_string()),
    }
}

fn parse_sets(sets: &[String]) -> std::result::Result<Vec<(String, String)>, Invalid> {
    sets.iter()
        .map(|kv| {
            kv.split_once('=')
                .map(|(k, v)| (k.trim().to_string(), v.trim().to_string()))
                .ok_or_else(|| Invalid(format!("--set {kv}: expected KEY=VALUE")))
        })
        .collect()
}

/// The scenario a command asks for: file or preset, with overrides.
fn scenario_for(
    scenario: Option<&Path>,
    preset_name: Option<&str>,
    sets: &[String],
) -> std::result::Result<(Scenario, PathBuf, String), Invalid> {
    let (s, dir, name) = match preset_name {
        Some(n) => preset(n).map(|s| (s, PathBuf::from("."), n.to_string()))?,
        None => load(scenario)?,
    };
    let sets = parse_sets(sets)?;
    let s = if sets.is_empty() {
        s
    } else {
        s.with_overrides(&sets).map_err(|e| report(&e))?
    };
    Ok((s, dir, name))
}

/// The course's gates as marks for the figures.
fn gate_marks(s: &Scenario) -> Vec<skibot_report::Mark> {
    s.course
        .gates
        .iter()
        .map(|g| skibot_report::Mark {
            x: g.x_m,
            y: g.y_m,
            blue: g.color == skibot_world::GateColor::Blue,
        })
        .collect()
}

/// What the MCAP and glTF files draw besides the log: the scenario's gates, fence, skis and
/// torso, and its terrain.
fn with_scene<R>(
    s: &Scenario,
    terrain: &skibot_world::Terrain,
    f: impl FnOnce(&skibot_mcap::Scene) -> R,
) -> R {
    let fences: Vec<skibot_mcap::Fence> = gate_marks(s)
        .iter()
        .map(|m| skibot_mcap::Fence {
            x: m.x,
            y: m.y,
            blue: m.blue,
        })
        .collect();
    let ground = |x: f64, y: f64| terrain.height(x, y);
    f(&skibot_mcap::Scene {
        fences: &fences,
        fence: [s.course.gate_width_m, s.course.gate_height_m],
        ski_length: s.ski.length_m,
        torso_length: s.robot.torso_length_m,
        extent: terrain.extent,
        ground: &ground,
        every_s: 1.0 / s.rates.navigation_hz,
    })
}

/// The course's feasibility for the scenario's robot (`scenario check`): the verdict, why not,
/// each pair of gates with when the robot gets there as the test reckons it, the speed, the
/// radius its line needs and the robot's, and when it reaches the finish.
fn print_feasibility(s: &Scenario, terrain: &skibot_world::Terrain) {
    let Some(f) = skibot_sim::feasibility::assess(s, terrain) else {
        println!("course: no gates");
        return;
    };
    if f.feasible {
        println!("course: feasible for this robot");
    } else {
        println!("course: not feasible for this robot: {}", f.reason);
    }
    println!(
        "gate  arrival (s)   speed (m/s)  start wide (m)  line needs (m)  robot turns (m)  limit     edge change (m)  feasible"
    );
    for p in &f.pairs {
        println!(
            "{:>4}  {:>12.1}  {:>11.1}  {:>14.2}  {:>14.1}  {:>15.1}  {:<8}  {:>15.1}  {}",
            p.gate,
            p.arrival_s,
            p.speed_mps,
            p.allowance_m,
            p.needed_radius_m,
            p.robot_radius_m,
            format!("{:?}", p.limit).to_lowercase(),
            p.edge_change_m,
            if p.feasible { "yes" } else { "no" }
        );
    }
    println!(
        "finish at {:.1} s (of sim.duration_s = {:.1} s)",
        f.finish_s, s.sim.duration_s
    );
}

/// `export gltf DIR`: the run as binary glTF.
fn export_gltf(dir: &Path, out: Option<&Path>) -> Result<std::result::Result<(), Invalid>> {
    let path = dir.join("scenario.toml");
    let s = match Scenario::read(&path) {
        Ok(s) => s,
        Err(e) => return Ok(Err(Invalid(e.to_string()))),
    };
    let p = match s.prepare(dir, &path.display().to_string()) {
        Ok(p) => p,
        Err(e) => return Ok(Err(report(&e))),
    };
    let log = match skibot_report::Log::read(&dir.join("log.csv")) {
        Ok(l) => l,
        Err(e) => return Ok(Err(Invalid(format!("{e} (run without --no-log)")))),
    };
    let target = out.map_or_else(|| dir.join("run.glb"), Path::to_path_buf);
    let mut bytes = Vec::new();
    let written = with_scene(&p.scenario, &p.terrain, |scene| {
        skibot_mcap::gltf::write(&mut bytes, &log, scene)
    });
    if let Err(e) = written {
        return Ok(Err(Invalid(format!("{}: {e}", dir.display()))));
    }
    rundir::write_atomic(&target, bytes)
        .with_context(|| format!("writing {}", target.display()))?;
    println!("{}", target.display());
    Ok(Ok(()))
}

/// Writes `DIR/run.mcap` from the run's log (whole, under a temporary name then renamed).
fn write_mcap(out: &Path, s: &Scenario, terrain: &skibot_world::Terrain) -> Result<()> {
    let log = skibot_report::Log::read(&out.join("log.csv"))?;
    let path = out.join("run.mcap");
    let tmp = out.join(format!(".run.mcap.{}.tmp", std::process::id()));
    let f = std::fs::File::create(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
    let frames = run_frames(&out.join("frames"), s)?;
    with_scene(s, terrain, |scene| {
        skibot_mcap::write(std::io::BufWriter::new(f), &log, scene, &frames)
    })
    .with_context(|| format!("writing {}", path.display()))?;
    std::fs::rename(&tmp, &path).with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

/// A saved frame: its camera (`camera` or `chase`), its time and its file name.
pub(crate) struct SavedFrame {
    pub(crate) camera: &'static str,
    pub(crate) t: f64,
    pub(crate) name: String,
}

/// The frames a run saved in `dir` (`camera_NNNNN.png`, `chase_...`, frame `N` being upper
/// step `N`), in time order.
pub(crate) fn saved_frames(dir: &Path, s: &Scenario) -> Vec<SavedFrame> {
    let mut out: Vec<SavedFrame> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().to_string();
            let (camera, n) = match name.strip_suffix(".png")?.split_once('_')? {
                ("camera", n) => ("camera", n),
                ("chase", n) => ("chase", n),
                _ => return None,
            };
            let t = s.upper_step_time(n.parse().ok()?);
            Some(SavedFrame { camera, t, name })
        })
        .collect();
    out.sort_by(|a, b| a.t.total_cmp(&b.t).then(a.camera.cmp(b.camera)));
    out
}

/// The camera and chase frames a run saved, with their images, for run.mcap.
fn run_frames(dir: &Path, s: &Scenario) -> Result<Vec<skibot_mcap::Frame>> {
    saved_frames(dir, s)
        .into_iter()
        .map(|f| {
            let png =
                std::fs::read(dir.join(&f.name)).with_context(|| format!("reading {}", f.name))?;
            Ok(skibot_mcap::Frame {
                camera: f.camera,
                t: f.t,
                png,
            })
        })
        .collect()
}

/// Draws a run directory's figures and index.html.
fn figures(
    dir: &Path,
    s: &Scenario,
    estimates: &[skibot_report::Mark],
    locked: Option<&Path>,
) -> Result<()> {
    let log = skibot_report::Log::read(&dir.join("log.csv"))?;
    let locked = match locked {
        Some(l) => Some(skibot_report::Log::read(&l.join("log.csv"))?),
        None => None,
    };
    let gates = gate_marks(s);
    // the quickest line, when the run wrote it
    let optimal: Option<skibot_sim::optimal::OptimalLine> =
        std::fs::read_to_string(dir.join("optimal.json"))
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok());
    let line = optimal.as_ref().map(|o| {
        (
            o.line.iter().map(|p| p.x).collect::<Vec<_>>(),
            o.line.iter().map(|p| p.y).collect::<Vec<_>>(),
        )
    });
    let made = skibot_report::write_figures(
        dir,
        &log,
        &gates,
        estimates,
        locked.as_ref(),
        line.as_ref()
            .map(|(x, y)| ("quickest line (optimal.json)", &x[..], &y[..])),
    )?;
    let summary = std::fs::read_to_string(dir.join("summary.json")).unwrap_or_default();
    skibot_report::write_index(dir, &format!("skibot run: {}", s.name), &summary, &made)?;
    Ok(())
}

/// The scenario loaded (file or preset, with the overrides and the seed), resolved and
/// validated, with its directory, its name and the terrain validation built.
fn prepared(
    scenario: Option<&Path>,
    preset_name: Option<&str>,
    sets: &[String],
    seed: Option<u64>,
) -> std::result::Result<(Scenario, PathBuf, String, skibot_world::Terrain), Invalid> {
    let (mut s, dir, name) = scenario_for(scenario, preset_name, sets)?;
    if let Some(seed) = seed {
        s.seed = seed;
    }
    let p = s.prepare(&dir, &name).map_err(|e| report(&e))?;
    Ok((p.scenario, dir, name, p.terrain))
}

/// `skibot optimal`: the quickest line through the gates, as optimal.json and a figure.
fn optimal(
    scenario: Option<&Path>,
    preset_name: Option<&str>,
    sets: &[String],
    out: &Path,
    seed: Option<u64>,
) -> Result<std::result::Result<(), Invalid>> {
    let (s, _, _, terrain) = match prepared(scenario, preset_name, sets, seed) {
        Ok(v) => v,
        Err(e) => return Ok(Err(e)),
    };
    let line = skibot_sim::optimal::optimal_line(&s, &terrain)
        .map_err(|e| anyhow::anyhow!("no optimal line: {e}"))?;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let json = serde_json::to_string_pretty(&line)?;
    rundir::write_atomic(out.join("optimal.json"), format!("{json}\n"))
        .with_context(|| format!("writing {}/optimal.json", out.display()))?;
    let gates = gate_marks(&s);
    let x: Vec<f64> = line.line.iter().map(|p| p.x).collect();
    let y: Vec<f64> = line.line.iter().map(|p| p.y).collect();
    skibot_report::write_line_figure(
        out,
        "optimal",
        &format!("Quickest line for this robot: {:.2} s", line.time_s),
        &gates,
        &[("quickest line", &x, &y)],
    )?;
    println!("{:.3}", line.time_s);
    eprintln!(
        "quickest line: {:.3} s (written to {})",
        line.time_s,
        out.display()
    );
    Ok(Ok(()))
}

#[allow(clippy::too_many_arguments)]
/// The arguments that give a child `skibot upper` the same scenario as this run.
fn child_args(
    scenario: Option<&Path>,
    preset: Option<&str>,
    sets: &[String],
    seed: Option<u64>,
) -> Vec<String> {
    let mut a = Vec::new();
    if let Some(p) = scenario {
        a.push(
            std::path::absolute(p)
                .unwrap_or_else(|_| p.to_path_buf())
                .display()
                .to_string(),
        );
    }
    if let Some(p) = preset {
        a.extend(["--preset".to_string(), p.to_string()]);
    }
    for s in sets {
        a.extend(["--set".to_string(), s.clone()]);
    }
    if let Some(seed) = seed {
        a.extend(["--seed".to_string(), seed.to_string()]);
    }
    a
}

fn run(
    args: &RunArgs,
    compare_torso: bool,
    live: Option<(u16, Option<u16>)>,
    side: &split::UpperSide,
) -> Result<std::result::Result<(), Invalid>> {
    let RunArgs {
        scenario,
        preset,
        out,
        seed,
        quiet,
        no_log,
        sets,
        no_figures,
        realtime,
        async_upper,
        key_file,
    } = args;
    let (scenario, preset_name, out, key_file) = (
        scenario.as_deref(),
        preset.as_deref(),
        out.as_path(),
        key_file.as_deref(),
    );
    let (quiet, no_log, no_figures, realtime, seed) =
        (*quiet, *no_log, *no_figures, *realtime, *seed);
    let (s, dir, name, terrain) = match prepared(scenario, preset_name, sets, seed) {
        Ok(v) => v,
        Err(e) => return Ok(Err(e)),
    };
    let claim = match rundir::RunDir::claim(out, true)? {
        Ok(c) => c,
        Err(e) => return Ok(Err(e)),
    };
    rundir::write_atomic(out.join("scenario.toml"), s.to_toml())
        .with_context(|| format!("writing {}/scenario.toml", out.display()))?;
    let mut sim = Simulation::new(&s, terrain);
    if *async_upper && matches!(side, split::UpperSide::Local) {
        return Ok(Err(Invalid(
            "--async-upper: the upper level runs in this process; add --split or use `skibot lower`"
                .into(),
        )));
    }
    let child = match split::attach(&mut sim, &s, &dir, key_file, side, *async_upper)? {
        Ok(c) => c,
        Err(e) => return Ok(Err(e)),
    };
    sim.set_interrupt(interrupt_flag());
    if realtime {
        sim.set_realtime();
    }
    let bar = if quiet {
        indicatif::ProgressBar::hidden()
    } else {
        let b = indicatif::ProgressBar::new((s.sim.duration_s * 1000.0) as u64);
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "{spinner} [{bar:40}] {pos}/{len} ms simulated  {msg}",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
            .progress_chars("=> "),
        );
        b
    };
    let started = Instant::now();
    let log_path = out.join("log.csv");
    let frames_dir = out.join("frames");
    if s.render.keep_every > 0 || s.render.chase_every > 0 {
        std::fs::create_dir_all(&frames_dir)
            .with_context(|| format!("creating {}", frames_dir.display()))?;
    }
    let mut save = |kind: skibot_sim::FrameKind, n: u64, img: &skibot_vision::Image| {
        save_png(&frames_dir, kind, n, img)
    };
    // the live view: the page first, the run once a viewer is there
    let mut live = match live {
        Some((port, foxglove_port)) => {
            let msg = with_scene(&s, &sim.plant.model.terrain, live::scene_message);
            let foxglove = match foxglove_port {
                Some(p) => {
                    let f = match with_scene(&s, &sim.plant.model.terrain, |scene| {
                        foxglove_live::FoxgloveLive::start(p, scene)
                    }) {
                        Ok(f) => f,
                        Err(e) => return Ok(Err(Invalid(e))),
                    };
                    println!(
                        "Foxglove: ws://127.0.0.1:{} (open a connection in Foxglove)",
                        f.port
                    );
                    Some(f)
                }
                None => None,
            };
            match live::Live::start(port, msg, 1.0 / s.rates.navigation_hz, foxglove)? {
                Ok(l) => Some((l, sim.plant.model.terrain.clone())),
                Err(e) => return Ok(Err(e)),
            }
        }
        None => None,
    };
    if let Some((l, _)) = &live {
        println!(
            "live view: http://{}/ (the run starts when the page is open)",
            l.addr
        );
        let stop = interrupt_flag();
        while !l.wait_for_viewer(std::time::Duration::from_millis(200)) {
            if stop.load(std::sync::atomic::Ordering::Relaxed) {
                break;
            }
        }
    }
    let mut observe = |r: &skibot_sim::TickRecord| {
        if let Some((l, terrain)) = live.as_mut() {
            let ground = terrain.height(r.plant.x, r.plant.y);
            l.observe(r, &s, ground);
        }
    };
    let summary = if no_log {
        sim.run_observed::<std::fs::File>(
            None,
            |t| bar.set_position((t * 1000.0) as u64),
            &mut save,
            &mut observe,
        )
        .with_context(|| format!("writing frames to {}", frames_dir.display()))?
    } else {
        let f = std::fs::File::create(&log_path)
            .with_context(|| format!("creating {}", log_path.display()))?;
        let mut w = BufWriter::with_capacity(1 << 20, f);
        sim.run_observed(
            Some(&mut w),
            |t| bar.set_position((t * 1000.0) as u64),
            &mut save,
            &mut observe,
        )
        .with_context(|| format!("writing {} or frames", log_path.display()))?
    };
    if let Some((l, _)) = live.take() {
        l.finish(&format!("{:?}", summary.outcome).to_lowercase());
    }
    let wall = started.elapsed().as_secs_f64();
    bar.finish_and_clear();
    split::wait(child)?;
    let json = serde_json::to_string_pretty(&summary)?;
    rundir::write_atomic(out.join("summary.json"), format!("{json}\n"))
        .with_context(|| format!("writing {}/summary.json", out.display()))?;
    let optimal_path = out.join("optimal.json");
    match sim.optimal() {
        Some(o) => rundir::write_atomic(&optimal_path, serde_json::to_string_pretty(o)? + "\n")
            .with_context(|| format!("writing {}", optimal_path.display()))?,
        // no line for this run: a previous run's in the same folder must not be drawn
        None if optimal_path.exists() => std::fs::remove_file(&optimal_path)
            .with_context(|| format!("removing {}", optimal_path.display()))?,
        None => {}
    }
    if !no_log {
        write_mcap(out, &s, &sim.plant.model.terrain)?;
    }
    if summary.outcome == skibot_sim::Outcome::Interrupted {
        eprintln!(
            "interrupted at t = {:.3} s: summary.json says so and the log runs to that tick (written to {})",
            summary.time_s,
            out.display()
        );
        claim.release();
        std::process::exit(INTERRUPTED.into());
    }
    if !no_log && !no_figures {
        let estimates: Vec<skibot_report::Mark> = sim
            .landmarks()
            .iter()
            .map(|l| skibot_report::Mark {
                x: l.x,
                y: l.y,
                blue: l.color == skibot_sim::FenceColor::Blue,
            })
            .collect();
        // the gates navigation estimated, for the 3D replay
        let marks: Vec<serde_json::Value> = estimates
            .iter()
            .map(|m| serde_json::json!({"x": m.x, "y": m.y, "blue": m.blue}))
            .collect();
        rundir::write_atomic(
            out.join("estimates.json"),
            serde_json::to_string(&marks)? + "\n",
        )
        .with_context(|| format!("writing {}/estimates.json", out.display()))?;
        let locked_dir = out.join("locked");
        let locked = if compare_torso {
            let mut l = s.clone();
            l.control.torso_locked = true;
            let (l, terrain) = match l.prepare(&dir, &name) {
                Ok(p) => (p.scenario, p.terrain),
                Err(e) => return Ok(Err(report(&e))),
            };
            std::fs::create_dir_all(&locked_dir)
                .with_context(|| format!("creating {}", locked_dir.display()))?;
            let path = locked_dir.join("log.csv");
            let f = std::fs::File::create(&path)
                .with_context(|| format!("creating {}", path.display()))?;
            let mut w = BufWriter::with_capacity(1 << 20, f);
            let ls = Simulation::new(&l, terrain).run(Some(&mut w), |_| {})?;
            rundir::write_atomic(
                locked_dir.join("summary.json"),
                serde_json::to_string_pretty(&ls)? + "\n",
            )?;
            rundir::write_atomic(locked_dir.join("scenario.toml"), l.to_toml())?;
            eprintln!(
                "torso locked: model ZMP max {:.3} b_sr (controlled {:.3}), true CoP max {:.3} b_sr (controlled {:.3})",
                ls.model_max_zmp_deviation_ratio,
                summary.model_max_zmp_deviation_ratio,
                ls.max_zmp_deviation_ratio,
                summary.max_zmp_deviation_ratio
            );
            Some(locked_dir.as_path())
        } else {
            None
        };
        figures(out, &s, &estimates, locked)?;
    }
    println!("{json}");
    eprintln!(
        "{:.2} s simulated in {:.3} s wall clock: {:.0} x real time (written to {})",
        summary.time_s,
        wall,
        summary.time_s / wall.max(1e-9),
        out.display()
    );
    if let Some(r) = summary.realtime {
        for (name, d) in [("lower", r.lower), ("upper", r.upper)] {
            eprintln!(
                "{name} level: {} ticks, {} deadline misses, jitter p50 {:.0} / p99 {:.0} / max {:.0} us, work p50 {:.0} / p99 {:.0} / max {:.0} us",
                d.ticks,
                d.misses,
                d.jitter_us[0],
                d.jitter_us[1],
                d.jitter_us[2],
                d.work_us[0],
                d.work_us[1],
                d.work_us[2]
            );
        }
    }
    Ok(Ok(()))
}

/// The scenario's own snow surface for the renderer, continued as its plane past its end.
fn vision_ground(s: &Scenario, terrain: &skibot_world::Terrain) -> skibot_vision::Ground {
    skibot_vision::Ground::sampled(terrain.extent, s.render.ground_cell_m, |x, y| {
        terrain.height(x, y)
    })
}

/// Reads a PNG or JPEG image, the decoder chosen by the file's content, not its name.
fn read_image(path: &Path) -> std::result::Result<skibot_vision::Image, String> {
    skibot_vision::io::read(path)
}

/// `vision eval --images DIR`: the scenario's detector scored on an image set.
fn eval_set(s: &Scenario, dir: &Path) -> Result<std::result::Result<(), Invalid>> {
    let truth = dir.join("truth.json");
    let text = match skibot_check::read_text_bounded(&truth, 256 << 20) {
        Ok(t) => t,
        Err(e) => return Ok(Err(Invalid(format!("{}: {e}", truth.display())))),
    };
    let set: skibot_vision::eval::ImageSet = match serde_json::from_str(&text) {
        Ok(v) => v,
        Err(e) => return Ok(Err(Invalid(format!("{}: {e}", truth.display())))),
    };
    if set.format != skibot_vision::eval::SET_FORMAT {
        return Ok(Err(Invalid(format!(
            "{}: format \"{}\", expected \"{}\"",
            truth.display(),
            set.format,
            skibot_vision::eval::SET_FORMAT
        ))));
    }
    let mut det = skibot_vision::Detector::new(&s.detector);
    let mut scorer = skibot_vision::eval::SetScorer::default();
    let mut out = Vec::new();
    for (i, f) in set.frames.iter().enumerate() {
        let c = &f.camera;
        let sane = c.fov_deg > 1.0
            && c.fov_deg < 170.0
            && c.pitch_deg.is_finite()
            && c.roll_deg.is_finite();
        if !sane {
            return Ok(Err(Invalid(format!(
                "{}: frames[{i}].camera: field of view, pitch and roll must be finite (field of view 1 to 170 deg)",
                truth.display()
            ))));
        }
        let path = dir.join(&f.image);
        let img = match read_image(&path) {
            Ok(i) => i,
            Err(e) => return Ok(Err(Invalid(format!("{}: {e}", path.display())))),
        };
        if (img.width, img.height) != (c.width, c.height) {
            return Ok(Err(Invalid(format!(
                "{}: {}x{} px, truth.json says frames[{i}].camera is {}x{}",
                path.display(),
                img.width,
                img.height,
                c.width,
                c.height
            ))));
        }
        let cam = skibot_vision::Camera::new(
            &skibot_vision::CameraParams {
                width: c.width,
                height: c.height,
                fov_deg: c.fov_deg,
                pitch_deg: c.pitch_deg,
            },
            skibot_vision::Pose {
                position: [0.0; 3],
                heading: 0.0,
                pitch: c.pitch_deg.to_radians(),
                roll: c.roll_deg.to_radians(),
            },
        );
        det.detect(&img, &cam, &mut out);
        scorer.add(f, &out);
    }
    let mut report = serde_json::to_value(scorer.report())?;
    report["set"] = serde_json::json!({"renderer": set.renderer, "dir": dir.display().to_string()});
    println!("{}", serde_json::to_string_pretty(&report)?);
    Ok(Ok(()))
}

/// Writes one kept frame as `DIR/<kind>_<n>.png`.
fn save_png(
    dir: &Path,
    kind: skibot_sim::FrameKind,
    n: u64,
    img: &skibot_vision::Image,
) -> std::io::Result<()> {
    write_png(&dir.join(format!("{}_{n:05}.png", kind.name())), img)
}

/// Writes an image as PNG.
fn write_png(path: &Path, img: &skibot_vision::Image) -> std::io::Result<()> {
    let f = std::io::BufWriter::new(std::fs::File::create(path)?);
    let enc = image::codecs::png::PngEncoder::new(f);
    image::ImageEncoder::write_image(
        enc,
        img.bytes(),
        img.width as u32,
        img.height as u32,
        image::ColorType::Rgb8,
    )
    .map_err(|e| std::io::Error::other(format!("{}: {e}", path.display())))
}

/// A closed pipe ends the program quietly, as it does other command-line tools
/// (`skibot sweep | head -1`): the default action of SIGPIPE, which Rust's runtime turns off.
fn quiet_broken_pipe() {
    #[cfg(unix)]
    // SAFETY: setting a signal's disposition to its default, before any thread is started
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

/// The flag that SIGINT and SIGTERM set (registered once): runs and sweeps stop at the next
/// tick, write what they have and say they were interrupted; a second signal ends the program
/// at once.
pub(crate) fn interrupt_flag() -> Arc<AtomicBool> {
    static FLAG: OnceLock<Arc<AtomicBool>> = OnceLock::new();
    FLAG.get_or_init(|| {
        let flag = Arc::new(AtomicBool::new(false));
        for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
            // without the handlers the signals keep their default action: a run is then not
            // summarised, but it still stops
            let _ = signal_hook::flag::register_conditional_shutdown(sig, 130, flag.clone());
            let _ = signal_hook::flag::register(sig, flag.clone());
        }
        flag
    })
    .clone()
}

/// The exit code of an interrupted run or sweep (128 + SIGINT, as shells report it).
pub(crate) const INTERRUPTED: u8 = 130;

fn main() -> ExitCode {
    quiet_broken_pipe();
    let cli = Cli::parse();
    let result: Result<std::result::Result<(), Invalid>> = match cli.command {
        Command::Run {
            run: args,
            compare_torso,
            split,
            live,
            port,
            foxglove_port,
        } => {
            let side = if split {
                split::UpperSide::Split(child_args(
                    args.scenario.as_deref(),
                    args.preset.as_deref(),
                    &args.sets,
                    args.seed,
                ))
            } else {
                split::UpperSide::Local
            };
            run(
                &args,
                compare_torso,
                live.then_some((port, foxglove_port)),
                &side,
            )
        }
        Command::Lower { listen, run: args } => match skibot_link::parse_addr(&listen) {
            Ok(addr) => run(&args, false, None, &split::UpperSide::Listen(addr)),
            Err(e) => Ok(Err(Invalid(format!("--listen: {e}")))),
        },
        Command::Upper {
            connect,
            scenario,
            preset,
            seed,
            sets,
            key_file,
        } => match prepared(scenario.as_deref(), preset.as_deref(), &sets, seed) {
            Ok((s, dir, _, _)) => split::upper(&connect, &s, &dir, key_file.as_deref()),
            Err(e) => Ok(Err(e)),
        },
        Command::Figures { dir, locked } => (|| {
            let s = match Scenario::read(&dir.join("scenario.toml")) {
                Ok(s) => s,
                Err(e) => return Ok(Err(Invalid(e.to_string()))),
            };
            figures(&dir, &s, &[], locked.as_deref())?;
            println!("figures and index.html written to {}", dir.display());
            Ok(Ok(()))
        })(),
        Command::Sweep {
            command: Some(SweepCommand::Merge { dirs, out }),
            ..
        } => sweep::merge(&dirs, &out),
        Command::Sweep {
            command: None,
            scenario,
            preset,
            seeds,
            first,
            out,
            sets,
            quiet,
            resume,
            shard,
        } => match sweep::parse_shard(shard.as_deref()) {
            Ok(shard) => sweep::sweep(
                scenario_for(scenario.as_deref(), preset.as_deref(), &sets),
                first,
                seeds,
                &out,
                quiet,
                resume,
                shard,
            ),
            Err(e) => Ok(Err(e)),
        },
        Command::Optimal {
            scenario,
            preset,
            out,
            seed,
            sets,
        } => optimal(scenario.as_deref(), preset.as_deref(), &sets, &out, seed),
        Command::Vision { command } => match command {
            VisionCommand::Render {
                scenario,
                out,
                every,
                seconds,
                annotate,
                chase,
                geometric,
            } => (|| {
                let (mut s, dir, name) = match load(scenario.as_deref()) {
                    Ok(v) => v,
                    Err(e) => return Ok(Err(e)),
                };
                if !geometric {
                    s.perception.source = skibot_sim::PerceptionSource::Vision;
                }
                s.render.keep_every = every.max(1);
                s.render.annotate = annotate;
                if chase {
                    s.render.chase_every = every.max(1);
                }
                s.sim.duration_s = seconds;
                let (s, terrain) = match s.prepare(&dir, &name) {
                    Ok(p) => (p.scenario, p.terrain),
                    Err(e) => return Ok(Err(report(&e))),
                };
                std::fs::create_dir_all(&out)
                    .with_context(|| format!("creating {}", out.display()))?;
                let mut sim = Simulation::new(&s, terrain);
                let mut written = 0;
                sim.run_with_frames::<std::fs::File>(
                    None,
                    |_| {},
                    |kind, n, img| {
                        written += 1;
                        save_png(&out, kind, n, img)
                    },
                )
                .with_context(|| format!("writing frames to {}", out.display()))?;
                println!("{written} frames written to {}", out.display());
                Ok(Ok(()))
            })(),
            VisionCommand::Eval {
                scenario,
                images: Some(set_dir),
                sets,
                ..
            } => match prepared(scenario.as_deref(), None, &sets, None) {
                // validated as a run's scenario is, though only its camera and detector are used
                Ok((s, _, _, _)) => eval_set(&s, &set_dir),
                Err(e) => Ok(Err(e)),
            },
            VisionCommand::ExportSet {
                scenario,
                out,
                frames,
                seed,
            } => (|| {
                let (s, _, _, terrain) = match prepared(scenario.as_deref(), None, &[], Some(seed))
                {
                    Ok(v) => v,
                    Err(e) => return Ok(Err(e)),
                };
                let ground = vision_ground(&s, &terrain);
                std::fs::create_dir_all(&out)
                    .with_context(|| format!("creating {}", out.display()))?;
                let set = skibot_vision::eval::render_set(
                    &s.camera,
                    ground,
                    &s.render,
                    frames,
                    seed,
                    |name, img| write_png(&out.join(name), img),
                )
                .with_context(|| format!("writing frames to {}", out.display()))?;
                rundir::write_atomic(
                    out.join("truth.json"),
                    serde_json::to_string_pretty(&set)? + "\n",
                )
                .with_context(|| format!("writing {}/truth.json", out.display()))?;
                eprintln!(
                    "{frames} frames and truth.json written to {}",
                    out.display()
                );
                Ok(Ok(()))
            })(),
            VisionCommand::Eval {
                scenario,
                frames,
                seed,
                images: None,
                sets,
            } => (|| {
                let (s, _, _, terrain) =
                    match prepared(scenario.as_deref(), None, &sets, Some(seed)) {
                        Ok(v) => v,
                        Err(e) => return Ok(Err(e)),
                    };
                let ground = vision_ground(&s, &terrain);
                let r = skibot_vision::eval::evaluate(
                    &s.camera,
                    &s.detector,
                    ground,
                    &s.render,
                    frames,
                    seed,
                );
                println!("{}", serde_json::to_string_pretty(&r)?);
                Ok(Ok(()))
            })(),
            VisionCommand::Detect {
                images,
                scenario,
                heading_deg,
                roll_deg,
                pitch_deg,
                fov_deg,
                fence_width_m,
                fence_height_m,
            } => (|| {
                let (mut s, dir, name) = match scenario.as_deref() {
                    Some(p) => match scenario_for(Some(p), None, &[]) {
                        Ok(v) => v,
                        Err(e) => return Ok(Err(e)),
                    },
                    None => (
                        Scenario::default(),
                        PathBuf::from("."),
                        "default".to_string(),
                    ),
                };
                let flags = [
                    ("--heading-deg", Some(heading_deg)),
                    ("--roll-deg", Some(roll_deg)),
                    ("--pitch-deg", pitch_deg),
                    ("--fov-deg", fov_deg),
                    ("--fence-width-m", fence_width_m),
                    ("--fence-height-m", fence_height_m),
                ];
                for (name, v) in flags {
                    if v.is_some_and(|v| !v.is_finite()) {
                        return Ok(Err(Invalid(format!("{name} must be a finite number"))));
                    }
                }
                if let Some(v) = pitch_deg {
                    s.camera.pitch_deg = v;
                }
                if let Some(v) = fov_deg {
                    s.camera.fov_deg = v;
                }
                if let Some(v) = fence_width_m {
                    s.detector.fence[0] = v;
                }
                if let Some(v) = fence_height_m {
                    s.detector.fence[1] = v;
                }
                if !(1.0..=170.0).contains(&s.camera.fov_deg) {
                    return Ok(Err(Invalid(format!(
                        "field of view {} deg: must be between 1 and 170",
                        s.camera.fov_deg
                    ))));
                }
                if !(s.detector.fence[0] > 0.0 && s.detector.fence[1] > 0.0) {
                    return Ok(Err(Invalid(format!(
                        "fence size {:?} m: must be positive",
                        s.detector.fence
                    ))));
                }
                // the scenario with the flags in it checked as a run's is
                let s = match s.prepare(&dir, &name) {
                    Ok(p) => p.scenario,
                    Err(e) => return Ok(Err(report(&e))),
                };
                let mut det = skibot_vision::Detector::new(&s.detector);
                let mut all = Vec::new();
                let mut unreadable = 0usize;
                for path in &images {
                    let frame = match read_image(path) {
                        Ok(i) => i,
                        Err(e) => {
                            unreadable += 1;
                            eprintln!("{}: {e}", path.display());
                            all.push(serde_json::json!({
                                "image": path.display().to_string(),
                                "error": e,
                            }));
                            continue;
                        }
                    };
                    let (w, h) = (frame.width, frame.height);
                    let cam = skibot_vision::Camera::new(
                        &skibot_vision::CameraParams {
                            width: w,
                            height: h,
                            ..s.camera.clone()
                        },
                        skibot_vision::Pose {
                            position: [0.0; 3],
                            heading: heading_deg.to_radians(),
                            pitch: s.camera.pitch_deg.to_radians(),
                            roll: roll_deg.to_radians(),
                        },
                    );
                    let mut out = Vec::new();
                    det.detect(&frame, &cam, &mut out);
                    all.push(serde_json::json!({
                        "image": path.display().to_string(),
                        "camera": {
                            "width": w, "height": h, "fov_deg": s.camera.fov_deg,
                            "pitch_deg": s.camera.pitch_deg, "roll_deg": roll_deg,
                            "heading_deg": heading_deg, "focal_px": cam.focal,
                        },
                        "fence_m": s.detector.fence,
                        "detections": out,
                    }));
                }
                println!("{}", serde_json::to_string_pretty(&all)?);
                if unreadable > 0 {
                    return Ok(Err(Invalid(format!(
                        "{unreadable} of {} images could not be read",
                        images.len()
                    ))));
                }
                Ok(Ok(()))
            })(),
        },
        Command::Scenario { command } => match command {
            ScenarioCommand::Default { preset: name } => Ok(match name {
                Some(n) => preset(&n).map(|s| print!("{}", s.to_toml())),
                None => {
                    print!("{}", Scenario::default().to_toml());
                    Ok(())
                }
            }),
            ScenarioCommand::Schedule { scenario, preset } => {
                Ok(
                    prepared(scenario.as_deref(), preset.as_deref(), &[], None).map(|(s, ..)| {
                        println!(
                            "| block | rate (Hz) | stage of the tick | reads | writes | code |"
                        );
                        println!("|---|---|---|---|---|---|");
                        for b in skibot_sim::schedule::blocks(&s) {
                            println!(
                                "| {} | {} | {} | {} | {} | {} |",
                                b.name,
                                b.rate_hz,
                                b.stage.name(),
                                b.reads,
                                b.writes,
                                b.code
                            );
                        }
                    }),
                )
            }
            ScenarioCommand::Check {
                scenario,
                preset,
                sets,
                seed,
            } => {
                // the same lifecycle as `run`: what is valid here runs there
                Ok(
                    prepared(scenario.as_deref(), preset.as_deref(), &sets, seed).map(
                        |(s, _, name, terrain)| {
                            println!("{name}: valid");
                            print_feasibility(&s, &terrain);
                        },
                    ),
                )
            }
        },
        Command::Export {
            command: ExportCommand::Gltf { dir, out },
        } => export_gltf(&dir, out.as_deref()),
        Command::View { dir, port } => view::serve(&dir, port, |d| export_gltf(d, None)),
        Command::Model { command } => match command {
            ModelCommand::Export {
                format,
                scenario,
                out,
            } => (|| {
                let (s, _, _) = match load(scenario.as_deref()) {
                    Ok(v) => v,
                    Err(e) => return Ok(Err(e)),
                };
                // the simulated robot: the design with the scenario's [mismatch]
                let (r, k, mo) = s.mismatch.as_built(&s.robot, &s.ski, &s.motor);
                let m = RobotModel::new(&r, &k, &mo);
                let text = match format {
                    Format::Mjcf => skibot_model::export::mjcf(&m),
                    Format::Urdf => skibot_model::export::urdf(&m),
                };
                match out {
                    Some(p) => std::fs::write(&p, text)
                        .with_context(|| format!("writing {}", p.display()))?,
                    None => print!("{text}"),
                }
                Ok(Ok(()))
            })(),
        },
    };
    match result {
        Ok(Ok(())) => ExitCode::SUCCESS,
        Ok(Err(Invalid(msg))) => {
            eprintln!("error: {msg}");
            ExitCode::from(2)
        }
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
