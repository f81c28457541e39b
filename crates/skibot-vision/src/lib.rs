//! The robot's eyes: the camera of the paper (320 x 200, 78 degrees, on the torso top), a
//! renderer of its view of the slope, and the detector of the blue and red gate fences.

pub mod camera;
mod checks;
pub mod detect;
pub mod eval;
pub mod io;
pub mod render;
mod srgb;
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

#[cfg(test)]
mod heightfield_tests {
    use super::*;

    /// A slope with a 40 cm hump and centimetre waves on a 5 cm grid.
    fn hump(x: f64, y: f64) -> f64 {
        let tan = 7f64.to_radians().tan();
        let r2 = (x - 14.0).powi(2) + (y - 1.0).powi(2);
        -tan * x + 0.4 * (-r2 / 4.0).exp() + 0.01 * (1.7 * x).sin() * (1.1 * y).cos()
    }

    #[test]
    fn the_snow_is_where_a_ray_march_on_the_heightfield_finds_it() {
        let ground = Ground::sampled([0.0, 40.0, -10.0, 10.0], 0.05, hump);
        // the grid's own surface (bilinear between its points) is what the renderer draws
        let tan = 7f64.to_radians().tan();
        let scene = Scene::new(ground.clone(), vec![]);
        let pose = Pose {
            position: [5.0, 0.3, -tan * 5.0 + 0.9],
            heading: 0.1,
            pitch: 8f64.to_radians(),
            roll: 0.2,
        };
        let cam = Camera::new(&CameraParams::default(), pose);
        let mut img = Image::new(320, 200);
        let mut r = Renderer::new();
        r.render(&cam, &scene, &Light::default(), 1, &mut img);
        let (mut checked, mut refined, mut worst) = (0, 0, 0.0f64);
        for v in (100..200).step_by(7) {
            for u in (0..320).step_by(11) {
                let ray = cam.ray(u as f64 + 0.5, v as f64 + 0.5);
                // march in 1 cm steps to the first point below the surface, then bisect
                let below = |s: f64| {
                    let p = cam.pose.position;
                    p[2] + s * ray[2] < ground.height(p[0] + s * ray[0], p[1] + s * ray[1])
                };
                let mut s = 0.05;
                while s < 60.0 && !below(s) {
                    s += 0.01;
                }
                if s >= 60.0 {
                    continue;
                }
                let (mut lo, mut hi) = (s - 0.01, s);
                for _ in 0..30 {
                    let m = 0.5 * (lo + hi);
                    if below(m) {
                        hi = m;
                    } else {
                        lo = m;
                    }
                }
                let got = r.depth()[v * 320 + u] as f64;
                // the renderer's hit lies on the surface to within half a pixel of the image
                // (it refines on the heightfield only where the plane's hit is farther off),
                // and its depth is the march's where it refined
                let p = cam.pose.position;
                let hit = [
                    p[0] + got * ray[0],
                    p[1] + got * ray[1],
                    p[2] + got * ray[2],
                ];
                let off_px = (hit[2] - ground.height(hit[0], hit[1])).abs() * cam.focal / got;
                worst = worst.max(off_px);
                assert!(
                    off_px < 0.55,
                    "pixel ({u}, {v}): {off_px} px off the surface"
                );
                if (ground.height(hit[0], hit[1]) - (-tan * hit[0])).abs() > got / cam.focal {
                    assert!(
                        (got - hi).abs() < 0.02 + 0.01 * hi,
                        "pixel ({u}, {v}): {got} vs {hi}"
                    );
                    refined += 1;
                }
                checked += 1;
            }
        }
        println!("{checked} pixels ({refined} on the hump), worst {worst:.2} px off the surface");
        assert!(checked > 300);
        assert!(refined > 20);
    }

    #[test]
    fn the_hump_is_drawn_and_shaded() {
        // the same view over the plane and over the hump differ where the hump is
        let tan = 7f64.to_radians().tan();
        let pose = Pose {
            position: [5.0, 0.3, -tan * 5.0 + 0.9],
            heading: 0.0,
            pitch: 8f64.to_radians(),
            roll: 0.0,
        };
        let cam = Camera::new(&CameraParams::default(), pose);
        let light = Light {
            noise: 0.0,
            ..Default::default()
        };
        let mut a = Image::new(320, 200);
        let mut b = Image::new(320, 200);
        let mut r = Renderer::new();
        r.render(
            &cam,
            &Scene::new(Ground::plane(tan), vec![]),
            &light,
            1,
            &mut a,
        );
        let ground = Ground::sampled([0.0, 40.0, -10.0, 10.0], 0.05, hump);
        r.render(&cam, &Scene::new(ground, vec![]), &light, 1, &mut b);
        let changed = a.rgb.iter().zip(&b.rgb).filter(|(p, q)| p != q).count();
        // the hump's uphill flank, 8 m ahead and 1 m left, is changed
        let (px, _) = cam.project([13.0, 1.0, hump(13.0, 1.0)]).unwrap();
        let i = px[1] as usize * 320 + px[0] as usize;
        assert_ne!(a.rgb[i], b.rgb[i]);
        assert!(changed > 2000, "{changed} pixels changed");
    }

    #[test]
    fn extra_quads_are_drawn_in_front_of_the_snow() {
        let tan = 7f64.to_radians().tan();
        let cam = Camera::new(
            &CameraParams::default(),
            Pose {
                position: [0.0, 0.0, 1.5],
                heading: 0.0,
                pitch: 20f64.to_radians(),
                roll: 0.0,
            },
        );
        let scene = Scene::new(Ground::plane(tan), vec![]);
        let light = Light::default();
        let quad = Quad {
            corners: [
                [3.5, -0.1, -tan * 3.5],
                [3.5, 0.1, -tan * 3.5],
                [3.5, 0.1, -tan * 3.5 + 0.6],
                [3.5, -0.1, -tan * 3.5 + 0.6],
            ],
            color: [200.0, 20.0, 200.0],
        };
        let mut img = Image::new(320, 200);
        let mut r = Renderer::new();
        r.render_with(&cam, &scene, &light, 1, &[quad], &mut img);
        let (px, _) = cam.project([3.5, 0.0, -tan * 3.5 + 0.3]).unwrap();
        let p = img.rgb[px[1] as usize * 320 + px[0] as usize];
        assert!(p[0] > 100 && p[1] < 60 && p[2] > 100, "{p:?}");
    }
}
