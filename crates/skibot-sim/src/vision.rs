//! The camera in the loop, the world's side: the world renders the robot's view from the
//! plant's true pose; the robot's side (`skibot-perception`) sees only the pixels and what the
//! lower level reports (inclination, torso angle and ground inclination give the image's
//! expected roll, `theta + q3 + psi`), plus the GPS speed for the size filter. Also the chase
//! view, the paper's environment camera (fig. 11), drawn from the true pose.

use skibot_model::dof;
use skibot_model::Vec2;
use skibot_perception::VisionPerceiver;
use skibot_plant::Plant;
use skibot_vision::{Camera, Fence, Ground, Image, Pose, Quad, Renderer, Scene};
use skibot_world::{GateColor, Terrain};

use crate::Scenario;

/// Which camera a kept frame is from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameKind {
    /// The robot's camera on the torso top.
    Camera,
    /// The chase view behind the robot (the paper's environment camera).
    Chase,
}

impl FrameKind {
    /// File name stem.
    pub fn name(self) -> &'static str {
        match self {
            FrameKind::Camera => "camera",
            FrameKind::Chase => "chase",
        }
    }
}

/// The world's side of the camera: the rendered scene and its buffers (allocated once).
pub(crate) struct Vision {
    pub scene: Scene,
    pub renderer: Renderer,
    pub image: Image,
    pub frame: u64,
    pub chase: Image,
    /// A copy of the camera frame with the detections drawn.
    pub annotated: Image,
    pub quads: Vec<Quad>,
}

impl Vision {
    /// The scene of the scenario's course on the terrain's own surface.
    pub fn new(s: &Scenario, terrain: &Terrain) -> Self {
        let c = &s.course;
        let fences = c
            .gates
            .iter()
            .map(|g| Fence {
                x: g.x_m,
                y: g.y_m,
                blue: g.color == GateColor::Blue,
            })
            .collect();
        let e = terrain.extent;
        let ground = Ground::sampled(e, s.render.ground_cell_m, |x, y| terrain.height(x, y));
        let mut scene = Scene::with_distractors(ground, fences, e[1] - e[0], &s.render, s.seed);
        scene.fence = [c.gate_width_m, c.gate_height_m];
        let (w, h) = (s.camera.width, s.camera.height);
        let mut renderer = Renderer::new();
        let mut image = Image::new(w, h);
        // grow the renderer's buffers now, so that the run allocates nothing
        let cam = Camera::new(&s.camera, Pose::default());
        renderer.render(&cam, &scene, &s.light, 0, &mut image);
        Self {
            scene,
            renderer,
            image,
            frame: 0,
            chase: Image::new(w, h),
            annotated: Image::new(w, h),
            quads: Vec::with_capacity(16),
        }
    }

    /// The robot's vision pipeline for the scenario, its buffers grown on `warm` (the
    /// world's first image).
    pub fn perceiver(s: &Scenario, warm: &Image) -> VisionPerceiver {
        let mut p = VisionPerceiver::new(&s.camera, &s.detector, &s.tracker, s.perception.range_m);
        p.warm_up(warm);
        p
    }

    /// The robot camera's true pose: on the torso top, looking along the direction of travel
    /// with the scenario's downward pitch plus the slope's along the path, rolling with
    /// `theta + q3 + psi`.
    pub fn camera_pose(s: &Scenario, plant: &Plant) -> Pose {
        let st = &plant.state;
        let body = &plant.model.robot.body;
        let kin = st.kinematics(&plant.model);
        let top = body.point(&kin, dof::TORSO, Vec2::new(0.0, body.torso_length));
        let (sp, cp) = st.c.phi.sin_cos();
        let g = plant.model.terrain.base_gradient(st.c.x, st.c.y);
        let along = -(g[0] * cp + g[1] * sp);
        Pose {
            position: [
                st.c.x - top.x * sp,
                st.c.y + top.x * cp,
                plant.model.terrain.base_height(st.c.x, st.c.y) + top.y,
            ],
            heading: st.c.phi,
            pitch: s.camera.pitch_deg.to_radians() + along.atan(),
            roll: st.c.q[dof::ROLL] + st.c.q[dof::TORSO] + st.truth.psi_base,
        }
    }

    /// Renders the robot's view into `self.image` (frame number `self.frame`).
    pub fn render_camera(&mut self, s: &Scenario, plant: &Plant) {
        let cam = Camera::new(&s.camera, Self::camera_pose(s, plant));
        self.renderer.render(
            &cam,
            &self.scene,
            &s.light,
            s.seed ^ self.frame,
            &mut self.image,
        );
    }

    /// Renders the chase view: behind the robot and above it, looking at its torso, with the
    /// robot drawn from its true configuration.
    pub fn render_chase(&mut self, s: &Scenario, plant: &Plant) {
        let st = &plant.state;
        let terrain = &plant.model.terrain;
        let (sp, cp) = st.c.phi.sin_cos();
        let d = s.render.chase_distance_m;
        let (cx, cy) = (st.c.x - d * cp, st.c.y - d * sp);
        let eye_z = terrain.height(cx, cy) + s.render.chase_height_m;
        let look_z = terrain.base_height(st.c.x, st.c.y) + 0.5;
        let pose = Pose {
            position: [cx, cy, eye_z],
            heading: st.c.phi,
            pitch: ((eye_z - look_z) / d).atan(),
            roll: 0.0,
        };
        let cam = Camera::new(&s.camera, pose);
        robot_quads(plant, pose.position, 0.5 * s.ski.length_m, &mut self.quads);
        self.renderer.render_with(
            &cam,
            &self.scene,
            &s.light,
            s.seed ^ self.frame ^ 0xC4A5E,
            &self.quads,
            &mut self.chase,
        );
    }
}

/// The robot as flat quads facing the eye: skis on the snow, legs, pelvis, torso and camera.
fn robot_quads(plant: &Plant, eye: [f64; 3], half_ski: f64, out: &mut Vec<Quad>) {
    out.clear();
    let st = &plant.state;
    let body = &plant.model.robot.body;
    let kin = st.kinematics(&plant.model);
    let (sp, cp) = st.c.phi.sin_cos();
    let z0 = plant.model.terrain.base_height(st.c.x, st.c.y);
    // the lateral plane S to the world: lateral offset to the left of the path, height above
    // the base surface
    let world = |v: Vec2| [st.c.x - v.x * sp, st.c.y + v.x * cp, z0 + v.y];
    let half_d = 0.5 * body.ski_distance;
    let hip = [
        body.point(&kin, dof::ROLL, Vec2::new(half_d, 0.0)),
        body.point(&kin, dof::ROLL, Vec2::new(-half_d, 0.0)),
    ];
    let foot = [
        body.point(&kin, dof::LEFT, Vec2::zeros()),
        body.point(&kin, dof::RIGHT, Vec2::zeros()),
    ];
    let pelvis = body.point(&kin, dof::TORSO, Vec2::zeros());
    let top = body.point(&kin, dof::TORSO, Vec2::new(0.0, body.torso_length));
    let cam = body.point(&kin, dof::TORSO, Vec2::new(0.0, body.torso_length + 0.06));
    for f in foot {
        let c = world(f);
        let (ax, ay) = (half_ski * cp, half_ski * sp);
        let (lx, ly) = (-0.045 * sp, 0.045 * cp);
        out.push(Quad {
            corners: [
                [c[0] - ax - lx, c[1] - ay - ly, c[2] + 0.01],
                [c[0] + ax - lx, c[1] + ay - ly, c[2] + 0.01],
                [c[0] + ax + lx, c[1] + ay + ly, c[2] + 0.01],
                [c[0] - ax + lx, c[1] - ay + ly, c[2] + 0.01],
            ],
            color: [230.0, 180.0, 30.0],
        });
    }
    let mut segment = |a: Vec2, b: Vec2, width: f64, color: [f64; 3]| {
        let (a, b) = (world(a), world(b));
        let m = [
            0.5 * (a[0] + b[0]) - eye[0],
            0.5 * (a[1] + b[1]) - eye[1],
            0.5 * (a[2] + b[2]) - eye[2],
        ];
        let d = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
        // across the segment, facing the eye
        let n = [
            d[1] * m[2] - d[2] * m[1],
            d[2] * m[0] - d[0] * m[2],
            d[0] * m[1] - d[1] * m[0],
        ];
        let l = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt().max(1e-9);
        let k = 0.5 * width / l;
        let n = [n[0] * k, n[1] * k, n[2] * k];
        out.push(Quad {
            corners: [
                [a[0] - n[0], a[1] - n[1], a[2] - n[2]],
                [b[0] - n[0], b[1] - n[1], b[2] - n[2]],
                [b[0] + n[0], b[1] + n[1], b[2] + n[2]],
                [a[0] + n[0], a[1] + n[1], a[2] + n[2]],
            ],
            color,
        });
    };
    for k in 0..2 {
        segment(hip[k], foot[k], 0.05, [70.0, 75.0, 85.0]);
    }
    segment(hip[0], hip[1], 0.08, [50.0, 50.0, 60.0]);
    segment(pelvis, top, 0.16, [190.0, 195.0, 205.0]);
    segment(top, cam, 0.08, [20.0, 20.0, 20.0]);
}
