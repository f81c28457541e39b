//! The upper level as a block (paper section 2: navigation and vision above the lower level's
//! stability and joints): at each of its steps it gets an [`UpperInput`] and answers an
//! [`UpperOutput`]. [`LocalUpper`] runs the radius programme or the navigator in this process;
//! `split::RemoteUpper` asks another process over the UDP link. Both are [`UpperLevel`]s, so
//! the simulation's schedule is the same whichever answers.

use serde::{Deserialize, Serialize};
use skibot_model::RobotModel;
use skibot_msgs::{LowerCommand, LowerState, Perception};
use skibot_nav::{Landmark, NavDetail, Navigator};
use skibot_vision::Image;

use crate::programme::{Programme, ProgrammeRunner};
use crate::scenario::{Scenario, Upper};

/// What the upper level gets at one of its steps.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct UpperInput {
    /// Simulated time, s.
    pub t: f64,
    /// The step's sequence number (the command's).
    pub seq: u32,
    /// The lower level's last report.
    pub lower: LowerState,
    /// The GPS speed the lower level last read, m/s.
    pub gps_speed: f64,
    /// What perception reported for this step (the world's geometric model; with vision in an
    /// upper level that [sees](UpperLevel::sees), what it perceives itself replaces it).
    pub perception: Perception,
    /// The camera's image of this step went with the input (to an upper level that sees).
    pub frame: bool,
}

/// What the upper level answers.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct UpperOutput {
    /// The command for the lower level.
    pub command: LowerCommand,
    /// Navigation's internals of the step (default for the programme).
    pub nav: NavDetail,
    /// The heading navigation estimates after the step, rad (the camera's bearings are
    /// measured from it).
    pub heading: f64,
    /// The perception navigation used in the step (the input's, or what an upper level that
    /// sees made of the image), for the lower level's log.
    pub perception: Perception,
}

/// An upper level: navigation or the radius programme, here or elsewhere.
pub trait UpperLevel: Send {
    /// One step, with the camera's image of it when the upper level [sees](UpperLevel::sees)
    /// and the camera gave one. `None`: no answer came (a remote upper level that timed out);
    /// the lower level then gets no command this step.
    fn step(&mut self, input: &UpperInput, image: Option<&Image>) -> Option<UpperOutput>;
    /// It runs the robot's vision itself (an upper level in another process, as in the
    /// paper's split): the simulation hands it each camera image and logs the perception of
    /// its answers, instead of running the vision pipeline in its own process.
    fn sees(&self) -> bool {
        false
    }
    /// It also renders the camera's image itself, from each step's camera pose ([`shoot`]),
    /// with the world's camera it is given ([`attach_camera`]), so that the lower level's loop
    /// does not wait for the rendering.
    ///
    /// [`shoot`]: UpperLevel::shoot
    /// [`attach_camera`]: UpperLevel::attach_camera
    fn renders(&self) -> bool {
        false
    }
    /// The world's camera, for an upper level that [renders](UpperLevel::renders).
    fn attach_camera(&mut self, _camera: crate::vision::CameraWorker) {}
    /// The camera's true pose and frame seed of the step about to be asked, for an upper level
    /// that [renders](UpperLevel::renders).
    fn shoot(&mut self, _pose: skibot_vision::Pose, _seed: u64) {}
    /// The heading navigation estimates now, rad.
    fn heading(&self) -> f64;
    /// The gates estimated so far (paper fig. 19).
    fn landmarks(&self) -> &[Landmark];
    /// The run is over (a remote upper level is told so and sends its estimates).
    fn finish(&mut self) {}
    /// What the link to it did, when it is remote.
    fn link(&self) -> Option<skibot_link::LinkCounts> {
        None
    }
}

/// The upper level as a block of the schedule: the step's input and, for an upper level that
/// sees, the camera's image, to its answer (none when a remote one did not answer).
impl skibot_msgs::Block for Box<dyn UpperLevel> {
    type Input<'a> = (&'a UpperInput, Option<&'a Image>);
    type Output = Option<UpperOutput>;

    fn step(&mut self, (input, image): Self::Input<'_>) -> Self::Output {
        UpperLevel::step(self.as_mut(), input, image)
    }
}

/// The upper level in this process.
#[derive(Debug, Clone)]
pub struct LocalUpper {
    upper: Upper,
    programme: Programme,
    model: RobotModel,
    runner: ProgrammeRunner,
    navigator: Navigator,
}

impl LocalUpper {
    /// The scenario's upper level, with the robot's own model (the design).
    pub fn new(s: &Scenario, model: &RobotModel) -> Self {
        let c = &s.course;
        Self {
            upper: s.upper,
            programme: s.programme.clone(),
            model: model.clone(),
            runner: ProgrammeRunner::new(c.start_heading_deg.to_radians()),
            navigator: Navigator::new(
                &s.navigation,
                model,
                [c.start_x_m, c.start_y_m],
                c.start_heading_deg.to_radians(),
                c.flip_sides,
                s.perception.range_m,
                crate::optimal::turn_limits_remembered(s),
            )
            .with_finish(c.finish_x_m),
        }
    }
}

impl UpperLevel for LocalUpper {
    fn step(&mut self, i: &UpperInput, _image: Option<&Image>) -> Option<UpperOutput> {
        Some(match self.upper {
            Upper::Programme => UpperOutput {
                command: self
                    .runner
                    .command(&self.programme, &self.model, i.t, &i.lower, i.seq),
                nav: NavDetail::default(),
                heading: self.navigator.pose()[2],
                perception: i.perception,
            },
            Upper::Navigation => {
                let (command, nav) =
                    self.navigator
                        .step(i.t, &i.lower, i.gps_speed, &i.perception, i.seq);
                UpperOutput {
                    command,
                    nav,
                    heading: self.navigator.pose()[2],
                    perception: i.perception,
                }
            }
        })
    }

    fn heading(&self) -> f64 {
        self.navigator.pose()[2]
    }

    fn landmarks(&self) -> &[Landmark] {
        self.navigator.landmarks()
    }
}

/// Where an [`ExternalUpper`] leaves each step's input for its caller.
pub type Inbox = std::sync::Arc<std::sync::Mutex<Option<UpperInput>>>;

/// An upper level stepped from outside (Python, a learning agent): each step's input is left
/// in the [`Inbox`] and no answer is given; the caller answers with
/// `Simulation::send_command`, which the lower level gets at the next tick.
#[derive(Debug)]
pub struct ExternalUpper {
    inbox: Inbox,
    heading: f64,
}

impl ExternalUpper {
    /// An external upper level and its inbox; `heading` is what the camera's bearings are
    /// measured from (the course's start heading, rad).
    pub fn new(heading: f64) -> (Self, Inbox) {
        let inbox = Inbox::default();
        (
            Self {
                inbox: inbox.clone(),
                heading,
            },
            inbox,
        )
    }
}

impl UpperLevel for ExternalUpper {
    fn step(&mut self, input: &UpperInput, _image: Option<&Image>) -> Option<UpperOutput> {
        if let Ok(mut b) = self.inbox.lock() {
            *b = Some(*input);
        }
        None
    }

    fn heading(&self) -> f64 {
        self.heading
    }

    fn landmarks(&self) -> &[Landmark] {
        &[]
    }
}
