//! The robot's perception (paper sections 4-5): what the upper level knows of the gates, made
//! each upper step from what the robot has. A [`Perceiver`] is the block; [`VisionPerceiver`]
//! is the robot's side of the camera: the fence detector on the camera's image with the
//! robot's own camera model (its reported inclination and torso angle, navigation's heading),
//! the size filter that tracks the target, and one frame of latency. The world's side (the
//! rendering of the image from the true pose) and the geometric model of what the camera
//! would see (from the true pose, for runs without pixels) stay with the simulation.

use skibot_msgs::{LowerState, Perception};
use skibot_vision::{
    Camera, CameraParams, Detection, Detector, DetectorParams, GateTracker, Image,
};
use skibot_vision::{Pose, TrackerParams};

/// What a perceiver gets at an upper step.
#[derive(Debug, Clone, Copy)]
pub struct PerceptionInput<'a> {
    /// Simulated time, s.
    pub t: f64,
    /// The lower level's last report.
    pub lower: &'a LowerState,
    /// Navigation's heading estimate, rad (bearings are measured from it).
    pub heading: f64,
    /// The GPS speed, m/s.
    pub gps_speed: f64,
    /// The camera's image of this step, when the world rendered one.
    pub image: Option<&'a Image>,
    /// The camera's true place on the slope `(x, y, heading)`: only for a model that stands in
    /// for the camera and the detector together (the world's geometric model of what the
    /// camera would see); the robot's own perceivers do not read it.
    pub world_pose: [f64; 3],
}

/// A perception block: one report per upper step.
pub trait Perceiver: Send {
    /// The report for this step.
    fn perceive(&mut self, input: &PerceptionInput) -> Perception;
    /// The detections of the last frame (empty without pixels).
    fn detections(&self) -> &[Detection] {
        &[]
    }
}

/// Perception as a block of the schedule: the step's input, to its report.
impl skibot_msgs::Block for Box<dyn Perceiver> {
    type Input<'a> = &'a PerceptionInput<'a>;
    type Output = Perception;

    fn step(&mut self, input: Self::Input<'_>) -> Self::Output {
        self.perceive(input)
    }
}

/// The vision pipeline on the robot's side (buffers allocated once).
#[derive(Debug)]
pub struct VisionPerceiver {
    camera: CameraParams,
    range_m: f64,
    detector: Detector,
    detections: Vec<Detection>,
    tracker: GateTracker,
    /// The last frame's observations: navigation gets them one frame late.
    pending: Perception,
}

impl VisionPerceiver {
    /// The pipeline with the robot's camera model `camera`, the detector and size filter's
    /// settings, and perception's range `range_m` (detections beyond it are dropped).
    pub fn new(
        camera: &CameraParams,
        detector: &DetectorParams,
        tracker: &TrackerParams,
        range_m: f64,
    ) -> Self {
        Self {
            camera: camera.clone(),
            range_m,
            detector: Detector::new(detector),
            detections: Vec::with_capacity(256),
            tracker: GateTracker::new(tracker),
            pending: Perception::nothing(0.0, tracker.max_distance_m),
        }
    }

    /// Grows the detector's buffers on `image` now, so that a run allocates nothing.
    pub fn warm_up(&mut self, image: &Image) {
        let cam = Camera::new(&self.camera, Pose::default());
        self.detector.detect(image, &cam, &mut self.detections);
        self.detections.clear();
    }

    /// The camera as the robot models it: at its own origin, looking along navigation's
    /// dead-reckoned heading (the fences face up the fall line, so their foreshortening
    /// depends on the heading) with the mounting pitch, rolled by the reported
    /// `theta + q3 + psi` (the paper's expected rotation of the fences in the image).
    pub fn robot_camera(&self, lower: &LowerState, heading: f64) -> Camera {
        Camera::new(
            &self.camera,
            Pose {
                position: [0.0; 3],
                heading,
                pitch: self.camera.pitch_deg.to_radians(),
                roll: lower.theta + lower.torso + lower.psi,
            },
        )
    }

    /// This frame's report (detect with the robot's camera model, drop what is beyond range,
    /// filter the sizes, at most [`Perception::CAPACITY`] gates), held for the next step.
    fn report(&mut self, i: &PerceptionInput, image: &Image) -> Perception {
        let cam = self.robot_camera(i.lower, i.heading);
        self.detector.detect(image, &cam, &mut self.detections);
        let range = self.range_m;
        self.detections.retain(|d| d.distance <= range);
        let mut p = Perception {
            t: i.t,
            ..Default::default()
        };
        let (n, target) = self
            .tracker
            .update(i.t, i.gps_speed, &self.detections, &mut p.gates);
        p.count = n;
        p.target = target;
        p
    }
}

impl Perceiver for VisionPerceiver {
    /// The previous frame's report (one frame of latency); this frame's is kept for the next
    /// step. Without an image (the camera gave none) nothing is seen, and the frame in the
    /// pipeline is lost with it.
    fn perceive(&mut self, i: &PerceptionInput) -> Perception {
        match i.image {
            Some(img) => {
                let p = self.report(i, img);
                std::mem::replace(&mut self.pending, p)
            }
            // nothing seen, as far as perception reaches (what the world reports in a camera
            // blackout)
            None => {
                self.pending = Perception::nothing(i.t, self.range_m);
                self.pending
            }
        }
    }

    fn detections(&self) -> &[Detection] {
        &self.detections
    }
}
