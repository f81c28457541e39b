//! Rendering and detecting one 320 x 200 frame of the default course, and detecting on the
//! frames of the Blender set in the repository (`assets/vision-set`, the frames the OpenCV
//! baseline of `tools/vision_opencv_baseline.py` is timed on).
//! Run: `cargo bench -p skibot-vision --bench frame`.

use skibot_vision::{
    Camera, CameraParams, Detector, DetectorParams, Fence, Ground, Image, Light, Pose,
    RenderParams, Renderer, Scene,
};

fn main() {
    divan::main();
}

fn setup() -> (Camera, Scene) {
    let tan = 7f64.to_radians().tan();
    let fences = (0..4)
        .map(|i| Fence {
            x: 15.0 + 15.0 * i as f64,
            y: if i % 2 == 0 { -1.5 } else { 1.5 },
            blue: i % 2 == 0,
        })
        .collect();
    let scene = Scene::with_distractors(
        Ground::plane(tan),
        fences,
        80.0,
        &RenderParams::default(),
        1,
    );
    let pose = Pose {
        position: [8.0, 0.0, -tan * 8.0 + 0.9],
        heading: 0.05,
        pitch: 8f64.to_radians(),
        roll: 0.15,
    };
    (Camera::new(&CameraParams::default(), pose), scene)
}

#[divan::bench(sample_count = 100)]
fn render_frame(bencher: divan::Bencher) {
    let (cam, scene) = setup();
    let mut img = Image::new(320, 200);
    let mut renderer = Renderer::new();
    let light = Light::default();
    bencher.bench_local(|| renderer.render(&cam, &scene, &light, 1, &mut img));
}

#[divan::bench(sample_count = 100)]
fn detect_frame(bencher: divan::Bencher) {
    let (cam, scene) = setup();
    let mut img = Image::new(320, 200);
    Renderer::new().render(&cam, &scene, &Light::default(), 1, &mut img);
    let mut det = Detector::new(&DetectorParams::default());
    let mut out = Vec::new();
    bencher.bench_local(|| {
        det.detect(&img, &cam, &mut out);
        out.len()
    });
}

/// The detector on each frame of the Blender tuning set in turn (decoded once, each with its
/// own camera roll and pitch): the time per frame is this bench's over the frames' count.
#[divan::bench(sample_count = 20)]
fn detect_blender_set(bencher: divan::Bencher) {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/vision-set");
    let text = std::fs::read_to_string(dir.join("truth.json")).expect("the set's truth.json");
    let set: skibot_vision::eval::ImageSet = serde_json::from_str(&text).expect("the set");
    let frames: Vec<(Image, Camera)> = set
        .frames
        .iter()
        .map(|f| {
            let img = skibot_vision::io::read(&dir.join(&f.image)).expect("a frame");
            let c = &f.camera;
            let params = CameraParams {
                width: c.width,
                height: c.height,
                fov_deg: c.fov_deg,
                pitch_deg: c.pitch_deg,
            };
            let pose = Pose {
                position: [0.0; 3],
                heading: 0.0,
                pitch: c.pitch_deg.to_radians(),
                roll: c.roll_deg.to_radians(),
            };
            (img, Camera::new(&params, pose))
        })
        .collect();
    let mut det = Detector::new(&DetectorParams::default());
    let mut out = Vec::new();
    println!("detect_blender_set: {} frames a pass", frames.len());
    bencher.bench_local(|| {
        let mut n = 0;
        for (img, cam) in &frames {
            det.detect(img, cam, &mut out);
            n += out.len();
        }
        n
    });
}

#[divan::bench(sample_count = 100)]
fn render_frame_no_noise(bencher: divan::Bencher) {
    let (cam, scene) = setup();
    let mut img = Image::new(320, 200);
    let mut renderer = Renderer::new();
    let light = Light {
        noise: 0.0,
        ..Default::default()
    };
    bencher.bench_local(|| renderer.render(&cam, &scene, &light, 1, &mut img));
}

/// The same view on a heightfield: the plane with 5 mm bumps on a 0.1 m grid.
#[divan::bench(sample_count = 100)]
fn render_frame_heightfield(bencher: divan::Bencher) {
    let (cam, mut scene) = setup();
    let tan = 7f64.to_radians().tan();
    scene.ground = Ground::sampled([0.0, 120.0, -20.0, 20.0], 0.1, |x, y| {
        -tan * x + 0.004 * (2.1 * x + 0.3 * y).sin() + 0.003 * (1.7 * y - 0.4 * x).cos()
    });
    let mut img = Image::new(320, 200);
    let mut renderer = Renderer::new();
    let light = Light::default();
    bencher.bench_local(|| renderer.render(&cam, &scene, &light, 1, &mut img));
}

/// The default scenario's own terrain: the 7 degree plane with 5 mm RMS irregularities, sampled
/// every 0.1 m, as a vision run renders it.
#[divan::bench(sample_count = 100)]
fn render_frame_default_terrain(bencher: divan::Bencher) {
    let (cam, mut scene) = setup();
    let p = skibot_world::TerrainParams::default();
    let terrain = skibot_world::Terrain::new(&p, std::path::Path::new("."), 1).expect("terrain");
    scene.ground = Ground::sampled(terrain.extent, 0.1, |x, y| terrain.height(x, y));
    let mut img = Image::new(320, 200);
    let mut renderer = Renderer::new();
    let light = Light::default();
    bencher.bench_local(|| renderer.render(&cam, &scene, &light, 1, &mut img));
}
