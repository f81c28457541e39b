//! The camera in the loop, the world's side: the world renders the robot's view from the
//! plant's true pose; the robot's side (`skibot-perception`) sees only the pixels and what the
//! lower level reports (inclination, torso angle and ground inclination give the image's
//! expected roll, `theta + q3 + psi`), plus the GPS speed for the size filter. Also the chase
//! view, the paper's environment camera (fig. 11), drawn from the true pose.

use nalgebra::Vector3;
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

/// The world's side of the camera on a thread of its own (an upper level in another process
/// that takes the camera's image as the robot's camera would give it, without the lower level's
/// loop waiting for the rendering): renders a [`Pose`] as [`Vision::render_camera`] does.
#[derive(Debug, Clone)]
pub struct CameraWorker {
    scene: Scene,
    renderer: Renderer,
    light: skibot_vision::Light,
    camera: skibot_vision::CameraParams,
    image: Image,
}

impl CameraWorker {
    /// The camera's image from `pose`, with the sensor noise of frame seed `seed`.
    pub fn render(&mut self, pose: Pose, seed: u64) -> &Image {
        let cam = Camera::new(&self.camera, pose);
        self.renderer
            .render(&cam, &self.scene, &self.light, seed, &mut self.image);
        &self.image
    }
}

/// The world's side of the camera: the rendered scene and its buffers (allocated once).
pub(crate) struct Vision {
    pub scene: Scene,
    pub renderer: Renderer,
    pub image: Image,
    /// The image was handed over ([`crate::Simulation::take_camera`]): the buffer is a fresh
    /// one, to be rendered again before it is shown.
    pub taken: bool,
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
            taken: false,
            frame: 0,
            chase: Image::new(w, h),
            annotated: Image::new(w, h),
            quads: Vec::with_capacity(ROBOT_FACES),
        }
    }

    /// The world's camera for another thread: a copy of the scene, its own renderer and image.
    pub fn worker(&self, s: &Scenario) -> CameraWorker {
        CameraWorker {
            scene: self.scene.clone(),
            renderer: self.renderer.clone(),
            light: s.light.clone(),
            camera: s.camera.clone(),
            image: self.image.clone(),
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
        self.taken = false;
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

/// The most faces the robot's nine boxes give (six each; at most three are drawn).
const ROBOT_FACES: usize = 9 * 6;

/// The robot in the chase view as shaded boxes of its real proportions, from its true
/// configuration: the skis (the ski's length, 9 cm wide), each leg as thigh and shank with the
/// knee forward (segment length `l`, knee angle from the extension `e = 2 l cos q`), the pelvis
/// bar between the hips, the torso (0.2 m across, its inertia's box) and the camera on top.
/// Only the faces turned to the eye are kept; the renderer shades each by the sun.
fn robot_quads(plant: &Plant, eye: [f64; 3], half_ski: f64, out: &mut Vec<Quad>) {
    out.clear();
    out.reserve(ROBOT_FACES);
    let st = &plant.state;
    let body = &plant.model.robot.body;
    let l = plant.model.robot.legs.segment;
    let kin = st.kinematics(&plant.model);
    let (sp, cp) = st.c.phi.sin_cos();
    let z0 = plant.model.terrain.base_height(st.c.x, st.c.y);
    // the lateral plane S to the world: lateral offset to the left of the path, height above
    // the base surface
    let world = |v: Vec2| [st.c.x - v.x * sp, st.c.y + v.x * cp, z0 + v.y];
    let along = [cp, sp, 0.0];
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
    // the lateral direction of the lateral plane, in the world
    let lateral = [-sp, cp, 0.0];
    let up = [0.0, 0.0, 1.0];
    let mut cuboid = |a: [f64; 3], b: [f64; 3], across: [f64; 3], w: f64, t: f64, color| {
        push_box(a, b, across, w, t, color, eye, out);
    };
    for f in foot {
        let c = world(f);
        let c = [c[0], c[1], c[2] + 0.012];
        let a = [c[0] - half_ski * cp, c[1] - half_ski * sp, c[2]];
        let b = [c[0] + half_ski * cp, c[1] + half_ski * sp, c[2]];
        cuboid(a, b, lateral, 0.09, 0.02, [230.0, 180.0, 30.0]);
    }
    for k in 0..2 {
        let (h, f) = (world(hip[k]), world(foot[k]));
        let e = ((h[0] - f[0]).powi(2) + (h[1] - f[1]).powi(2) + (h[2] - f[2]).powi(2)).sqrt();
        // the knee forward of the hip-foot line by l sin q
        let ahead = (l * l - 0.25 * e * e).max(0.0).sqrt();
        let knee = [
            0.5 * (h[0] + f[0]) + ahead * along[0],
            0.5 * (h[1] + f[1]) + ahead * along[1],
            0.5 * (h[2] + f[2]),
        ];
        cuboid(h, knee, lateral, 0.05, 0.05, [70.0, 75.0, 85.0]);
        cuboid(knee, f, lateral, 0.05, 0.05, [70.0, 75.0, 85.0]);
    }
    cuboid(
        world(hip[0]),
        world(hip[1]),
        up,
        0.08,
        0.1,
        [50.0, 50.0, 60.0],
    );
    cuboid(
        world(pelvis),
        world(top),
        lateral,
        0.2,
        0.14,
        [190.0, 195.0, 205.0],
    );
    cuboid(
        world(top),
        world(cam),
        lateral,
        0.08,
        0.08,
        [20.0, 20.0, 20.0],
    );
}

/// A box along `a` to `b`, `w` m wide along `across` (made square to the axis) and `t` m
/// thick, as the faces of it turned to `eye`.
#[allow(clippy::too_many_arguments)]
fn push_box(
    a: [f64; 3],
    b: [f64; 3],
    across: [f64; 3],
    w: f64,
    t: f64,
    color: [f64; 3],
    eye: [f64; 3],
    out: &mut Vec<Quad>,
) {
    let (a, b, across, eye) = (
        Vector3::from(a),
        Vector3::from(b),
        Vector3::from(across),
        Vector3::from(eye),
    );
    let u = (b - a).normalize();
    let v = (across - u * across.dot(&u)).normalize();
    let n = u.cross(&v);
    let mid = 0.5 * (a + b);
    // the box's three axes with its half extents along them
    let axes = [(u, 0.5 * (b - a).norm()), (v, 0.5 * w), (n, 0.5 * t)];
    for i in 0..3 {
        let (d, e) = axes[i];
        let (p, ep) = axes[(i + 1) % 3];
        let (q, eq) = axes[(i + 2) % 3];
        for s in [1.0, -1.0] {
            // the face whose outward normal is s d
            let c = mid + d * (s * e);
            if (d * s).dot(&(eye - c)) <= 0.0 {
                continue;
            }
            let corner = |sp: f64, sq: f64| (c + p * (sp * ep) + q * (sq * eq)).into();
            out.push(Quad {
                corners: [
                    corner(-1.0, -1.0),
                    corner(1.0, -1.0),
                    corner(1.0, 1.0),
                    corner(-1.0, 1.0),
                ],
                color,
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::push_box;

    #[test]
    fn a_box_shows_the_faces_turned_to_the_eye() {
        let mut out = Vec::new();
        let (a, b) = ([0.0, 0.0, 0.0], [1.0, 0.0, 0.0]);
        // from a corner: a long side, the top and an end
        push_box(
            a,
            b,
            [0.0, 1.0, 0.0],
            0.2,
            0.1,
            [1.0; 3],
            [3.0, 2.0, 2.0],
            &mut out,
        );
        assert_eq!(out.len(), 3);
        // from far along the axis: the end only
        out.clear();
        push_box(
            a,
            b,
            [0.0, 1.0, 0.0],
            0.2,
            0.1,
            [1.0; 3],
            [50.0, 0.0, 0.0],
            &mut out,
        );
        assert_eq!(out.len(), 1);
        let x = out[0].corners.iter().map(|c| c[0]);
        assert!(x.clone().all(|x| (x - 1.0).abs() < 1e-12));
        // square to the axis whatever `across` leans: 0.2 m wide, 0.1 m thick
        out.clear();
        push_box(
            a,
            b,
            [0.5, 1.0, 0.0],
            0.2,
            0.1,
            [1.0; 3],
            [50.0, 0.0, 0.0],
            &mut out,
        );
        let c = out[0].corners;
        let d = |p: [f64; 3], q: [f64; 3]| {
            ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt()
        };
        let mut sides = [d(c[0], c[1]), d(c[1], c[2])];
        sides.sort_by(f64::total_cmp);
        assert!(
            (sides[0] - 0.1).abs() < 1e-12 && (sides[1] - 0.2).abs() < 1e-12,
            "{sides:?}"
        );
    }
}
