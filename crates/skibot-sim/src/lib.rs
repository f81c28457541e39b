//! The simulation: one simulated clock and a static schedule (docs/model.md, Schedule and rates).
//!
//! Every control tick (1 kHz by default): the sensors are sampled from the plant; at the
//! navigation rate (30 Hz) the upper level (here the radius [`programme`]) issues a
//! [`LowerCommand`]; the low-level controller turns the sensor frame and the command into motor
//! commands; the plant advances one tick in `sim.substeps` sub-steps. All of a tick's messages are
//! kept in one preallocated [`TickRecord`], which is what gets logged.

pub mod faults;
pub mod feasibility;
pub mod log;
pub mod optimal;
pub mod programme;
pub mod realtime;
pub mod scenario;
pub mod schedule;
pub mod split;
pub mod summary;
pub mod upper;
pub mod vision;

use std::io::Write;

use schedule::Stage;
use skibot_control::{ControlDetail, LowLevelController};
use skibot_model::RobotModel;
use skibot_msgs::Block;
pub use skibot_msgs::FenceColor;
use skibot_msgs::Perception;
use skibot_msgs::{LowerCommand, LowerState, MotorCommand, SensorFrame};
use skibot_nav::NavDetail;
use skibot_perception::{Perceiver, PerceptionInput};
pub use skibot_plant::perception::Source as PerceptionSource;
use skibot_plant::perception::{GateTruth, GeometricPerception};
use skibot_plant::{Continuous, Plant, PlantError, PlantModel, Sensors, Truth};
use skibot_world::GateColor;
use skibot_world::Terrain;
use upper::{LocalUpper, UpperInput, UpperLevel};

pub use scenario::{Prepared, Scenario, ScenarioError, Upper, PRESETS};
pub use summary::{GateResult, Outcome, Summary};
pub use vision::FrameKind;
use vision::Vision;

/// Every message and the ground truth of one tick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TickRecord {
    /// Tick number.
    pub tick: u64,
    /// Time at the start of the tick, s.
    pub t: f64,
    /// Sensor frame the controller read.
    pub sensor: SensorFrame,
    /// Command from the upper level in force.
    pub command: LowerCommand,
    /// Motor command the controller sent.
    pub motor: MotorCommand,
    /// State the lower level reported up.
    pub lower: LowerState,
    /// The controller's internals.
    pub detail: ControlDetail,
    /// Plant state after the tick.
    pub plant: Continuous,
    /// Plant ground truth of the tick.
    pub truth: Truth,
    /// Distance travelled, m.
    pub distance: f64,
    /// What perception reported at the last navigation step.
    pub perception: Perception,
    /// Navigation's internals at the last navigation step.
    pub nav: NavDetail,
}

/// The messages of the tick being run, as its stages pass them on: its record, and what the
/// guard, the watchdog and perception flagged on the way.
#[derive(Debug, Clone, Copy)]
struct Tick {
    rec: TickRecord,
    /// The guard replaced a reading.
    rejected: bool,
    /// The watchdog holds the robot.
    held: bool,
    /// Perception has an image for an upper level that sees.
    frame: bool,
}

/// The world's geometric model of what the camera would see (`[perception] source =
/// "geometric"`): from the camera's true place and the gates' true places, with the model's
/// noise, range and field of view; a stand-in for the camera and the detector together.
struct GeometricPerceiver {
    model: GeometricPerception,
    gates: Vec<GateTruth>,
}

impl Perceiver for GeometricPerceiver {
    fn perceive(&mut self, i: &PerceptionInput) -> Perception {
        let [x, y, heading] = i.world_pose;
        self.model.observe(i.t, x, y, heading, &self.gates)
    }
}

/// The course's gates as the world knows them.
fn gate_truths(s: &Scenario) -> Vec<GateTruth> {
    s.course
        .gates
        .iter()
        .map(|g| GateTruth {
            x: g.x_m,
            y: g.y_m,
            color: match g.color {
                GateColor::Blue => FenceColor::Blue,
                GateColor::Red => FenceColor::Red,
            },
        })
        .collect()
}

/// Errors of a run.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The plant diverged.
    #[error(transparent)]
    Plant(#[from] PlantError),
    /// The log could not be written.
    #[error("writing the log: {0}")]
    Io(#[from] std::io::Error),
}

/// A simulation built from a validated scenario.
pub struct Simulation {
    /// The scenario being run.
    pub scenario: Scenario,
    /// The robot's own model: the design its controllers and estimators use (the plant's is the
    /// robot as built, `plant.model.robot`).
    pub model: RobotModel,
    /// The plant.
    pub plant: Plant,
    sensors: Sensors,
    controller: LowLevelController,
    dt: f64,
    tick: u64,
    seq: u32,
    command: LowerCommand,
    record: TickRecord,
    tracker: summary::Tracker,
    /// The tick's stages in order with their rates, read from the schedule.
    stages: Vec<(Stage, f64)>,
    /// The upper level: navigation or the radius programme, in this process or over the link.
    upper: Box<dyn UpperLevel>,
    perception: Perception,
    nav: NavDetail,
    vision: Option<Vision>,
    /// Perception: the robot's vision pipeline on the world's images, or the world's
    /// geometric model of what the camera would see.
    perceiver: Box<dyn Perceiver>,
    optimal: Option<optimal::OptimalLine>,
    /// Set from outside (a signal handler) to stop [`Simulation::run`] at the next tick.
    interrupt: Option<std::sync::Arc<std::sync::atomic::AtomicBool>>,
    /// The link from the upper level to the lower level.
    link: faults::Link,
    /// The lower level's watchdog on the commands and guard on the sensors.
    watchdog: skibot_control::Watchdog,
    guard: skibot_control::SensorGuard,
    /// Fault state: the GPS reading held through an outage, the stuck encoder's reading.
    gps_hold: (f64, f64),
    stuck: Option<f64>,
    /// Ticks the watchdog held the robot.
    held_ticks: u64,
    /// When set, the run is held to the wall clock.
    pacer: Option<realtime::Pacer>,
    /// Motor commands from outside, in place of the low-level controller's.
    motor_override: Option<MotorCommand>,
}

impl Simulation {
    /// Builds the simulation (the scenario must have been resolved and validated; `terrain` is
    /// what validation built).
    pub fn new(scenario: &Scenario, terrain: Terrain) -> Self {
        let s = scenario;
        // the robot's own model (the design) for its controllers and estimators; the plant is
        // the robot as built
        let model = RobotModel::new(&s.robot, &s.ski, &s.motor);
        let (robot, ski, motor) = s.mismatch.as_built(&s.robot, &s.ski, &s.motor);
        let dt = 1.0 / s.rates.control_hz;
        let pm = PlantModel {
            robot: RobotModel::new(&robot, &ski, &motor),
            terrain,
            snow: s.snow.clone(),
            contact: s.contact.clone(),
            substeps: s.sim.substeps,
            integrator: s.sim.integrator,
            joint_limits: true,
        };
        let c = &s.course;
        let plant = Plant::new(
            pm,
            [c.start_x_m, c.start_y_m],
            c.start_heading_deg.to_radians(),
            c.start_speed_mps,
            &s.initial,
        );
        let sensors = Sensors::new(&s.sensors, s.motor.gear_ratio, s.seed);
        let controller = LowLevelController::new(&model, &s.control, dt);
        // the quickest line for this robot, the yardstick of the run's time
        let optimal = (s.optimal.enabled && s.upper == Upper::Navigation)
            .then(|| optimal::optimal_line_remembered(s, &plant.model.terrain).ok())
            .flatten();
        let tracker =
            summary::Tracker::new(s, &plant.model.terrain, optimal.as_ref().map(|o| o.time_s));
        let upper = Box::new(LocalUpper::new(s, &model));
        let vision = s.renders().then(|| Vision::new(s, &plant.model.terrain));
        let perceiver: Box<dyn Perceiver> = match &vision {
            Some(v) if s.perception.source == PerceptionSource::Vision => {
                Box::new(Vision::perceiver(s, &v.image))
            }
            _ => Box::new(GeometricPerceiver {
                model: GeometricPerception::new(&s.perception, s.seed),
                gates: gate_truths(s),
            }),
        };
        Self {
            scenario: s.clone(),
            model,
            sensors,
            controller,
            dt,
            tick: 0,
            seq: 0,
            command: LowerCommand {
                stance_height: s.programme.stance_height_m,
                ..Default::default()
            },
            record: TickRecord::default(),
            tracker,
            stages: schedule::stages(s),
            upper,
            perception: Perception::nothing(0.0, s.perception.range_m),
            nav: NavDetail::default(),
            perceiver,
            vision,
            optimal,
            interrupt: None,
            link: faults::Link::new(&s.link, s.seed),
            watchdog: skibot_control::Watchdog::new(&s.lower),
            guard: skibot_control::SensorGuard::new(&s.lower, s.motor.gear_ratio, dt),
            gps_hold: (0.0, -1.0),
            stuck: None,
            held_ticks: 0,
            pacer: None,
            motor_override: None,
            plant,
        }
    }

    /// A flag that, once set, stops [`Simulation::run`] at the next tick with outcome
    /// `interrupted` (the log flushed and the summary written up to the time reached).
    pub fn set_interrupt(&mut self, flag: std::sync::Arc<std::sync::atomic::AtomicBool>) {
        self.interrupt = Some(flag);
    }

    fn interrupted(&self) -> bool {
        self.interrupt
            .as_ref()
            .is_some_and(|f| f.load(std::sync::atomic::Ordering::Relaxed))
    }

    /// The sensor faults of the scenario at `t`: a GPS outage holds the last fix, a stuck
    /// encoder its reading.
    fn sensor_faults(&mut self, t: f64, mut s: SensorFrame) -> SensorFrame {
        let f = &self.scenario.faults;
        if faults::within(&f.gps_outage, t) {
            (s.gps_speed, s.gps_time) = self.gps_hold;
            s.gps_fresh = false;
        } else {
            self.gps_hold = (s.gps_speed, s.gps_time);
        }
        s.force[0] += faults::push(&f.force_sensor_spike, t);
        if faults::within(&f.encoder_stuck, t) {
            s.encoders[0] = *self.stuck.get_or_insert(s.encoders[0]);
        } else {
            self.stuck = None;
        }
        s
    }

    /// Holds [`Simulation::run`] to the wall clock (`--realtime`): the lower level at
    /// `rates.control_hz`, the upper level at `rates.navigation_hz`; the summary then reports
    /// each level's deadline statistics.
    pub fn set_realtime(&mut self) {
        let upper = 1.0 / self.scenario.rates.navigation_hz;
        self.pacer = Some(realtime::Pacer::new(self.dt, upper));
    }

    /// Replaces the upper level (by default the scenario's, in this process), e.g. with a
    /// [`split::RemoteUpper`] answering over the UDP link.
    pub fn set_upper(&mut self, mut upper: Box<dyn UpperLevel>) {
        if upper.renders() {
            if let Some(v) = &self.vision {
                upper.attach_camera(v.worker(&self.scenario));
            }
        }
        self.upper = upper;
    }

    /// What the link did so far.
    pub fn link_counts(&self) -> faults::LinkCounts {
        self.link.counts
    }

    /// Ticks in which the watchdog held the robot so far.
    pub fn held_ticks(&self) -> u64 {
        self.held_ticks
    }

    /// Control tick length, s.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// The upper level's stage runs at this tick (the schedule's rate for it).
    fn upper_level_due(&self) -> bool {
        let control = self.scenario.rates.control_hz;
        self.stages
            .iter()
            .any(|&(st, hz)| st == Stage::Upper && schedule::due(hz, control, self.tick))
    }

    /// Perception for the upper step at `t`: the camera and vision, or the geometric model of
    /// what the camera would see, from the true pose (the world's side of the camera). A camera
    /// blackout delivers no image. When the upper level [sees](UpperLevel::sees), the image is
    /// its to perceive: returns whether there is one to hand it.
    fn perceive(&mut self, t: f64, up: &LowerState, gps_speed: f64) -> bool {
        // the camera looks along the direction of travel from above the skis
        let st = &self.plant.state;
        let tr = &st.truth;
        let lat = 0.5 * (tr.point[0][0] + tr.point[1][0]);
        let (x, y) = (st.c.x - lat * st.c.phi.sin(), st.c.y + lat * st.c.phi.cos());
        let by_vision = self.scenario.perception.source == PerceptionSource::Vision;
        let blackout = faults::within(&self.scenario.faults.camera_blackout, t);
        // an upper level that renders is given the camera's pose instead of its image
        let renders = self.upper.renders();
        let image = match self.vision.as_mut() {
            Some(v) if by_vision => {
                v.frame += 1;
                if renders {
                    if !blackout {
                        let pose = Vision::camera_pose(&self.scenario, &self.plant);
                        self.upper.shoot(pose, self.scenario.seed ^ v.frame);
                    }
                } else {
                    v.render_camera(&self.scenario, &self.plant);
                }
                Some(&v.image)
            }
            _ => None,
        }
        .filter(|_| !blackout);
        if self.upper.sees() {
            return image.is_some();
        }
        self.perception = Block::step(
            &mut self.perceiver,
            &PerceptionInput {
                t,
                lower: up,
                heading: self.upper.heading(),
                gps_speed,
                image,
                world_pose: [x, y, st.c.phi],
            },
        );
        if blackout {
            self.perception = Perception::nothing(t, self.scenario.perception.range_m);
        }
        false
    }

    /// Runs one control tick and returns its record: the schedule's stages in order
    /// ([`schedule::stages`]), each when its rate is due, passing the tick's messages on in
    /// one [`Tick`].
    pub fn step(&mut self) -> Result<&TickRecord, PlantError> {
        let control = self.scenario.rates.control_hz;
        let mut k = Tick {
            rec: TickRecord {
                tick: self.tick + 1,
                t: self.tick as f64 * self.dt,
                command: self.command,
                ..Default::default()
            },
            rejected: false,
            held: false,
            frame: false,
        };
        for i in 0..self.stages.len() {
            let (stage, hz) = self.stages[i];
            if schedule::due(hz, control, self.tick) {
                self.run_stage(stage, &mut k)?;
            }
        }
        self.tick += 1;
        let st = &self.plant.state;
        k.rec.plant = st.c;
        k.rec.truth = st.truth;
        k.rec.distance = st.distance;
        k.rec.perception = self.perception;
        k.rec.nav = self.nav;
        self.record = k.rec;
        self.tracker.observe(&self.record, &self.scenario);
        Ok(&self.record)
    }

    /// One stage of the tick.
    fn run_stage(&mut self, stage: Stage, k: &mut Tick) -> Result<(), PlantError> {
        match stage {
            Stage::Sensors => {
                let m = self.plant.measure(self.dt);
                k.rec.sensor = Block::step(&mut self.sensors, (&m, self.dt));
            }
            Stage::Guard => {
                let raw = self.sensor_faults(k.rec.t, k.rec.sensor);
                // the lower level refuses readings outside their physical range
                (k.rec.sensor, k.rejected) =
                    Block::step(&mut self.guard, (&raw, &self.record.motor));
            }
            Stage::Perception => self.perception_stage(k),
            Stage::Upper => self.upper_stage(k),
            Stage::Link => {
                // the lower level follows the newest command it holds while it is fresh
                let received = Block::step(&mut self.link, self.tick);
                let (command, held) = Block::step(&mut self.watchdog, (k.rec.t, received.as_ref()));
                self.command = command;
                k.rec.command = command;
                k.held = held;
                self.held_ticks += u64::from(held);
            }
            Stage::Lower => {
                let (motor, mut lower, detail) =
                    Block::step(&mut self.controller, (&k.rec.sensor, &self.command));
                // a lower level from outside (a learning agent) drives the motors instead
                k.rec.motor = self.motor_override.unwrap_or(motor);
                if k.held {
                    lower.mode |= skibot_msgs::mode::WATCHDOG;
                }
                if k.rejected {
                    lower.mode |= skibot_msgs::mode::SENSOR_REJECTED;
                }
                (k.rec.lower, k.rec.detail) = (lower, detail);
            }
            Stage::Plant => {
                self.plant.state.push = faults::push(&self.scenario.faults.force_spike, k.rec.t);
                Block::step(&mut self.plant, (self.dt, &k.rec.motor))?;
            }
        }
        Ok(())
    }

    /// The perception stage: the upper step's perception (or, when the upper level sees, its
    /// image), for navigation only.
    fn perception_stage(&mut self, k: &mut Tick) {
        let up = self.record.lower;
        k.frame = self.scenario.upper == Upper::Navigation
            && self.perceive(k.rec.t, &up, k.rec.sensor.gps_speed);
    }

    /// The upper level's stage: its step on the tick's input, its command down the link.
    fn upper_stage(&mut self, k: &mut Tick) {
        let t = k.rec.t;
        self.seq += 1;
        let input = UpperInput {
            t,
            seq: self.seq,
            lower: self.record.lower,
            gps_speed: k.rec.sensor.gps_speed,
            perception: self.perception,
            frame: k.frame,
        };
        let image = self
            .vision
            .as_ref()
            .map(|v| &v.image)
            .filter(|_| k.frame && !self.upper.renders());
        let answer = Block::step(&mut self.upper, (&input, image));
        if self.scenario.upper == Upper::Navigation {
            if let Some(a) = &answer {
                self.nav = a.nav;
            }
            // an upper level that sees reports what it perceived
            // (no answer this step: what it last reported stands)
            if let Some(a) = answer.filter(|_| self.upper.sees()) {
                self.perception = a.perception;
            }
        }
        // the upper level's command goes down the link, unless the upper level is silent
        if let Some(a) = answer.filter(|_| !faults::within(&self.scenario.faults.upper_silent, t)) {
            self.link
                .send(a.command, self.tick, self.dt, self.upper_period());
        }
    }

    /// The robot camera's true pose now (the world's, not what the robot knows).
    pub fn camera_pose(&self) -> skibot_vision::Pose {
        Vision::camera_pose(&self.scenario, &self.plant)
    }

    /// The detections in the last camera frame, when perception is vision.
    pub fn detections(&self) -> &[skibot_vision::Detection] {
        self.perceiver.detections()
    }

    /// Renders the robot's view now (whatever the perception), into the frame buffer, and
    /// returns it.
    pub fn render_camera(&mut self) -> Option<&skibot_vision::Image> {
        let v = self.vision.as_mut()?;
        // made already for this step's perception, unless the upper level renders its own or
        // the frame was handed over
        if self.scenario.perception.source != PerceptionSource::Vision
            || self.upper.renders()
            || v.taken
        {
            v.render_camera(&self.scenario, &self.plant);
        }
        if self.scenario.render.annotate {
            // field by field: a derived clone_from would allocate a new buffer
            v.annotated.width = v.image.width;
            v.annotated.height = v.image.height;
            v.annotated.rgb.clear();
            v.annotated.rgb.extend_from_slice(&v.image.rgb);
            skibot_vision::annotate(&mut v.annotated, self.perceiver.detections());
            return Some(&v.annotated);
        }
        Some(&v.image)
    }

    /// Renders the robot's view now (as [`Simulation::render_camera`]) and hands its buffer
    /// over, leaving a fresh one in its place: for a caller that keeps the frame (as a numpy
    /// array, say) without copying it.
    pub fn take_camera(&mut self) -> Option<skibot_vision::Image> {
        self.render_camera()?;
        let annotate = self.scenario.render.annotate;
        let v = self.vision.as_mut()?;
        let img = if annotate {
            &mut v.annotated
        } else {
            &mut v.image
        };
        let fresh = skibot_vision::Image::new(img.width, img.height);
        let out = std::mem::replace(img, fresh);
        // the camera's own buffer is the fresh one now: render into it when next asked
        v.taken |= !annotate;
        Some(out)
    }

    /// Renders the chase view (the paper's environment camera) now, and returns it.
    pub fn render_chase(&mut self) -> Option<&skibot_vision::Image> {
        let v = self.vision.as_mut()?;
        v.render_chase(&self.scenario, &self.plant);
        Some(&v.chase)
    }

    /// The quickest line through the gates for this robot, when `optimal.enabled` and
    /// navigation drives the run.
    pub fn optimal(&self) -> Option<&optimal::OptimalLine> {
        self.optimal.as_ref()
    }

    /// The gates navigation has estimated so far (paper fig. 19).
    pub fn landmarks(&self) -> &[skibot_nav::Landmark] {
        self.upper.landmarks()
    }

    /// The state reported up by the lower level in the last tick.
    pub fn lower_state(&self) -> &LowerState {
        &self.record.lower
    }

    /// Whether the run has ended, and how.
    pub fn outcome(&self) -> Option<Outcome> {
        let s = &self.plant.state;
        if s.fallen.is_some() {
            return Some(Outcome::Fell);
        }
        if !self.plant.model.terrain.contains(s.c.x, s.c.y) {
            return Some(Outcome::OffCourse);
        }
        if s.c.x >= self.scenario.course.finish_x_m {
            return Some(if self.tracker.all_gates_passed() {
                Outcome::Finished
            } else {
                Outcome::MissedGate
            });
        }
        if s.t >= self.scenario.sim.duration_s - 1e-9 {
            return Some(Outcome::Timeout);
        }
        None
    }

    /// Writes the last tick's log row, with the plant evaluated at the logged state for replay.
    fn log_row<W: Write>(&self, w: &mut W) -> std::io::Result<()> {
        let replay = self
            .plant
            .evaluate_now(&self.record.truth.motor_torque)
            .ok();
        log::write_row(w, &self.record, replay.as_ref())
    }

    /// Runs to the end, logging every `sim.log_every`-th tick to `log` (CSV) and calling
    /// `progress(t)` now and then. The summary is returned even when the plant diverged (its
    /// outcome says so); only a failing log writer is an error.
    pub fn run<W: Write>(
        &mut self,
        log: Option<&mut W>,
        progress: impl FnMut(f64),
    ) -> Result<Summary, SimError> {
        self.run_with_frames(log, progress, |_, _, _| Ok(()))
    }

    /// [`Simulation::run`], handing every `render.keep_every`-th camera frame and every
    /// `render.chase_every`-th chase frame (counted in upper-level steps, 30 Hz) to `frames`
    /// with its kind and number.
    pub fn run_with_frames<W: Write>(
        &mut self,
        log: Option<&mut W>,
        progress: impl FnMut(f64),
        frames: impl FnMut(FrameKind, u64, &skibot_vision::Image) -> std::io::Result<()>,
    ) -> Result<Summary, SimError> {
        self.run_observed(log, progress, frames, |_| {})
    }

    /// [`Simulation::run_with_frames`], handing every tick's record to `observe` as well (a
    /// live view).
    pub fn run_observed<W: Write>(
        &mut self,
        log: Option<&mut W>,
        mut progress: impl FnMut(f64),
        mut frames: impl FnMut(FrameKind, u64, &skibot_vision::Image) -> std::io::Result<()>,
        mut observe: impl FnMut(&TickRecord),
    ) -> Result<Summary, SimError> {
        let (keep, chase) = (
            self.scenario.render.keep_every,
            self.scenario.render.chase_every,
        );
        let mut last_seq = 0;
        let every = self.scenario.sim.log_every.max(1) as u64;
        let mut log = log;
        if let Some(w) = log.as_deref_mut() {
            log::write_header(w)?;
            w.flush()?;
        }
        // the log reaches the file at least every simulated second, at a row's end, so that a
        // run killed outright leaves a readable log up to its last second
        let flush_every = (1.0 / self.dt).round().max(1.0) as u64;
        let outcome = loop {
            if self.interrupted() {
                break Outcome::Interrupted;
            }
            let upper = self.upper_level_due();
            let began = match self.pacer.as_mut() {
                Some(p) => Some(p.wait(self.tick)),
                None => None,
            };
            let stepped = self.step().map(|_| ());
            if let (Some(p), Some(b)) = (self.pacer.as_mut(), began) {
                p.record(self.tick.saturating_sub(1), b, upper);
            }
            match stepped {
                Ok(_) => {}
                Err(e) => {
                    self.tracker.error = Some(e.to_string());
                    break Outcome::Diverged;
                }
            }
            observe(&self.record);
            if self.tick.is_multiple_of(every) || self.tick == 1 {
                if let Some(w) = log.as_deref_mut() {
                    self.log_row(w)?;
                }
            }
            if self.tick.is_multiple_of(flush_every) {
                if let Some(w) = log.as_deref_mut() {
                    w.flush()?;
                }
            }
            if self.tick.is_multiple_of(250) {
                progress(self.plant.state.t);
            }
            if self.seq != last_seq {
                last_seq = self.seq;
                let n = self.seq as u64;
                if keep > 0 && n.is_multiple_of(keep) {
                    if let Some(img) = self.render_camera() {
                        frames(FrameKind::Camera, n, img)?;
                    }
                }
                if chase > 0 && n.is_multiple_of(chase) {
                    if let Some(img) = self.render_chase() {
                        frames(FrameKind::Chase, n, img)?;
                    }
                }
            }
            if let Some(o) = self.outcome() {
                break o;
            }
        };
        if let Some(w) = log {
            if !self.tick.is_multiple_of(every) {
                self.log_row(w)?;
            }
            w.flush()?;
        }
        progress(self.plant.state.t);
        Ok(self.summary(outcome))
    }

    /// Ends the run with `outcome` (the upper level told so) and summarises it: what
    /// [`Simulation::run`] returns, for a run stepped from outside.
    pub fn summary(&mut self, outcome: Outcome) -> Summary {
        self.upper.finish();
        let mut summary = self.tracker.summary(
            outcome,
            &self.scenario,
            self.plant.state.t,
            self.plant.state.distance,
        );
        summary.watchdog_held_s = self.held_ticks as f64 * self.dt;
        summary.sensor_rejections = self.guard.rejected;
        summary.link = self.link.counts;
        summary.realtime = self.pacer.as_ref().map(|p| p.report());
        summary.udp = self.upper.link();
        summary
    }

    /// Sends `command` down the link now, as the upper level's answer to the step just made
    /// (for an upper level stepped from outside, e.g. Python): it reaches the lower level at the
    /// next tick, through the link's faults. Nothing is sent while the scenario says the upper
    /// level is silent.
    pub fn send_command(&mut self, command: LowerCommand) {
        let t = self.tick.saturating_sub(1) as f64 * self.dt;
        if faults::within(&self.scenario.faults.upper_silent, t) {
            return;
        }
        let command = LowerCommand {
            t,
            seq: self.seq,
            ..command
        };
        self.link
            .send(command, self.tick, self.dt, self.upper_period());
    }

    /// The upper level's period in control ticks (the link holds reordered commands that long).
    fn upper_period(&self) -> u64 {
        let r = &self.scenario.rates;
        (r.control_hz / r.navigation_hz).round().max(1.0) as u64
    }

    /// Drives the motors with `motor` from now on in place of the low-level controller's
    /// commands (the controller still runs and reports; `None` gives the motors back to it):
    /// the lower level's task stepped from outside.
    pub fn set_motor_override(&mut self, motor: Option<MotorCommand>) {
        self.motor_override = motor;
    }

    /// The last tick's record.
    pub fn record(&self) -> &TickRecord {
        &self.record
    }

    /// Gates passed on the required side so far.
    pub fn gates_passed(&self) -> usize {
        self.tracker.gates_passed()
    }
}
