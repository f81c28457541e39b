//! The robot's eyes: the camera of the paper (320 x 200, 78 degrees, on the torso top), a
//! renderer of its view of the slope, and the detector of the blue and red gate fences.

pub mod camera;
pub mod detect;
pub mod eval;
pub mod render;
pub mod track;

pub use camera::{Camera, CameraParams, Pose};
pub use detect::{annotate, Detection, Detector, DetectorParams};
pub use render::{Fence, Ground, Image, Light, Quad, RenderParams, Renderer, Scene};
pub use track::{GateTracker, TrackerParams};

#[cfg(test)]
mod tests {
    use super::*;

    fn view(fences: Vec<Fence>, pose: Pose, light: &Light) -> (Image, Camera) {
        let cam = Camera::new(&CameraParams::default(), pose);
        let scene = Scene::with_distractors(
            Ground::plane(7f64.to_radians().tan()),
            fences,
            80.0,
            &RenderParams::default(),
            3,
        );
        let mut img = Image::new(320, 200);
        Renderer::new().render(&cam, &scene, light, 1, &mut img);
        (img, cam)
    }

    fn pose_at(x: f64, y: f64, heading: f64, roll: f64) -> Pose {
        let tan = 7f64.to_radians().tan();
        Pose {
            position: [x, y, -tan * x + 0.9],
            heading,
            pitch: 8f64.to_radians(),
            roll,
        }
    }

    #[test]
    fn finds_a_fence_with_its_bearing_and_distance() {
        for (dist, lateral, heading, roll) in [
            (8.0, 1.0, 0.0, 0.0),
            (12.0, -2.0, 0.2, 0.25),
            (5.0, 0.5, -0.1, -0.3),
        ] {
            let g = Fence {
                x: 10.0 + dist,
                y: lateral,
                blue: true,
            };
            let (img, cam) = view(
                vec![g],
                pose_at(10.0, 0.0, heading, roll),
                &Light::default(),
            );
            let mut det = Detector::new(&DetectorParams::default());
            let mut out = Vec::new();
            det.detect(&img, &cam, &mut out);
            let blue: Vec<_> = out
                .iter()
                .filter(|d| d.color == skibot_msgs::FenceColor::Blue)
                .collect();
            assert_eq!(blue.len(), 1, "{out:?}");
            let d = blue[0];
            let true_bearing = lateral.atan2(dist) - heading;
            let true_dist = (dist * dist + lateral * lateral).sqrt();
            assert!(
                (d.bearing - true_bearing).abs() < 1f64.to_radians(),
                "bearing {} vs {}",
                d.bearing,
                true_bearing
            );
            assert!(
                (d.distance - true_dist).abs() < 0.1 * true_dist,
                "distance {} vs {}",
                d.distance,
                true_dist
            );
        }
    }

    #[test]
    fn light_changes_do_not_hide_the_fences_and_distractors_are_rejected() {
        let fences = vec![
            Fence {
                x: 18.0,
                y: -1.5,
                blue: true,
            },
            Fence {
                x: 24.0,
                y: 1.5,
                blue: false,
            },
        ];
        for light in [
            Light::default(),
            Light {
                overcast: 1.0,
                exposure: 0.6,
                ..Default::default()
            },
            Light {
                sun_elevation_deg: 10.0,
                exposure: 1.3,
                noise: 6.0,
                ..Default::default()
            },
        ] {
            let (img, cam) = view(fences.clone(), pose_at(10.0, 0.0, 0.0, 0.1), &light);
            let mut det = Detector::new(&DetectorParams::default());
            let mut out = Vec::new();
            det.detect(&img, &cam, &mut out);
            let blue = out
                .iter()
                .filter(|d| d.color == skibot_msgs::FenceColor::Blue)
                .count();
            let red = out
                .iter()
                .filter(|d| d.color == skibot_msgs::FenceColor::Red)
                .count();
            assert_eq!((blue, red), (1, 1), "{light:?}: {out:?}");
        }
    }
}

#[cfg(test)]
mod distractor_tests {
    use super::*;

    #[test]
    fn dark_blue_figures_and_orange_boxes_are_not_gates() {
        let tan = 7f64.to_radians().tan();
        let mut scene = Scene::new(Ground::plane(tan), vec![]);
        scene.markers = vec![
            ([12.0, 1.0], false),
            ([14.0, -1.0], true),
            ([20.0, 3.0], false),
            ([25.0, -3.0], true),
        ];
        scene.trees = vec![[18.0, 4.0, 3.0], [22.0, -5.0, 4.0]];
        for (x, roll) in [(5.0, 0.0), (9.0, 0.2), (0.0, -0.3)] {
            let cam = Camera::new(
                &CameraParams::default(),
                Pose {
                    position: [x, 0.0, -tan * x + 0.9],
                    heading: 0.0,
                    pitch: 8f64.to_radians(),
                    roll,
                },
            );
            let mut img = Image::new(320, 200);
            Renderer::new().render(&cam, &scene, &Light::default(), 2, &mut img);
            let mut det = Detector::new(&DetectorParams::default());
            let mut out = Vec::new();
            det.detect(&img, &cam, &mut out);
            assert!(out.is_empty(), "from x = {x}: {out:?}");
        }
    }
}

#[cfg(test)]
mod eval_tests {
    #[test]
    fn the_detector_scores_on_rendered_frames() {
        // a slope with centimetre waves, sampled as the renderer's heightfield
        let tan = 7f64.to_radians().tan();
        let ground = super::Ground::sampled([0.0, 140.0, -20.0, 20.0], 0.1, |x, y| {
            -tan * x + 0.01 * (1.3 * x).sin() * (0.9 * y).cos()
        });
        let r = super::eval::evaluate(
            &super::CameraParams::default(),
            &super::DetectorParams::default(),
            ground,
            &super::RenderParams::default(),
            200,
            5,
        );
        println!("{r:#?}");
        assert!(r.visible_within_15m > 100);
        assert!(r.detection_rate > 0.9, "{r:?}");
        assert!(r.bearing_error_deg[0] < 1.0, "{r:?}");
        assert!(r.distance_error_median < 0.1, "{r:?}");
    }
}
