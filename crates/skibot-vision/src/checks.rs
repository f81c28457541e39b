//! Each vision parameter set checks its own fields (scenario sections `[camera]`, `[light]`,
//! `[detector]`, `[tracker]`, `[render]`), naming them as the scenario file does.

use skibot_model::Checker;

use crate::{CameraParams, DetectorParams, Light, RenderParams, TrackerParams};

impl CameraParams {
    /// Checks every field.
    pub fn check(&self, c: &mut Checker) {
        let cam = self;
        for (f, v) in [("camera.width", cam.width), ("camera.height", cam.height)] {
            if !(16..=4096).contains(&v) {
                c.fail(f, v, "must be between 16 and 4096 pixels");
            }
        }
        c.within("camera.fov_deg", cam.fov_deg, 1.0, 170.0);
        c.within("camera.pitch_deg", cam.pitch_deg, -60.0, 60.0);
    }
}

impl Light {
    /// Checks every field.
    pub fn check(&self, c: &mut Checker) {
        let l = self;
        c.within("light.sun_elevation_deg", l.sun_elevation_deg, -90.0, 90.0);
        c.within("light.sun_azimuth_deg", l.sun_azimuth_deg, -360.0, 360.0);
        c.within("light.overcast", l.overcast, 0.0, 1.0);
        c.within("light.exposure", l.exposure, 0.0, 10.0);
        c.within("light.noise", l.noise, 0.0, crate::render::MAX_NOISE);
        c.within("light.white_balance", l.white_balance, -1.0, 1.0);
    }
}

impl DetectorParams {
    /// Checks every field.
    pub fn check(&self, c: &mut Checker) {
        let d = self;
        c.within("detector.white_quantile", d.white_quantile, 0.0, 1.0);
        if d.levels.is_empty() || d.levels.len() > 32 {
            c.fail(
                "detector.levels",
                format!("{:?}", d.levels),
                "must list 1 to 32 thresholds",
            );
        }
        for (i, l) in d.levels.iter().enumerate() {
            c.within(&format!("detector.levels[{i}]"), *l, -1.0, 1.0);
            if i > 0 && *l <= d.levels[i - 1] {
                c.fail(
                    &format!("detector.levels[{i}]"),
                    l,
                    "must be above the level before it (ascending)",
                );
            }
        }
        c.within("detector.red_max_orange", d.red_max_orange, -1.0, 1.0);
        c.within("detector.min_fill", d.min_fill, 0.0, 1.0);
        c.within("detector.min_contrast", d.min_contrast, 0.0, 2.0);
        c.within(
            "detector.contrast_noise_factor",
            d.contrast_noise_factor,
            0.0,
            100.0,
        );
        // at most a whole frame of the largest camera
        c.count("detector.min_pixels", d.min_pixels as u64, 1, 4096 * 4096);
        // width over height ranges: positive, the least first
        for (field, r) in [
            ("detector.aspect", d.aspect),
            ("detector.refined_aspect", d.refined_aspect),
        ] {
            c.positive(&format!("{field}[0]"), r[0], 100.0);
            c.positive(&format!("{field}[1]"), r[1], 100.0);
            if r[0] > r[1] {
                c.fail(field, format!("{r:?}"), "must be [min, max]");
            }
        }
        c.positive("detector.fence[0]", d.fence[0], 10.0);
        c.positive("detector.fence[1]", d.fence[1], 10.0);
        c.within("detector.width_correction", d.width_correction, 0.1, 10.0);
        c.within("detector.edge_mix_exponent", d.edge_mix_exponent, 0.0, 3.0);
        c.positive("detector.pole_above_m", d.pole_above_m, 10.0);
        c.within("detector.pole_min_contrast", d.pole_min_contrast, 0.0, 1.0);
        c.positive(
            "detector.pole_contrast_distance_m",
            d.pole_contrast_distance_m,
            100.0,
        );
        c.within("detector.yaw_deg", d.yaw_deg, 0.0, 89.0);
    }
}

impl TrackerParams {
    /// Checks every field.
    pub fn check(&self, c: &mut Checker) {
        let t = self;
        c.within("tracker.gain_growing", t.gain_growing, 0.0, 1.0);
        c.within("tracker.gain_shrinking", t.gain_shrinking, 0.0, 1.0);
        c.positive("tracker.match_bearing_deg", t.match_bearing_deg, 180.0);
        c.positive(
            "tracker.match_distance_fraction",
            t.match_distance_fraction,
            10.0,
        );
        c.count(
            "tracker.lost_after_frames",
            u64::from(t.lost_after_frames),
            1,
            10_000,
        );
        c.positive("tracker.max_distance_m", t.max_distance_m, 1000.0);
    }
}

impl RenderParams {
    /// Checks every field.
    pub fn check(&self, c: &mut Checker) {
        let r = self;
        c.within("render.ground_cell_m", r.ground_cell_m, 0.01, 10.0);
        c.count("render.keep_every", r.keep_every, 0, 1_000_000);
        c.count("render.chase_every", r.chase_every, 0, 1_000_000);
        c.within(
            "render.surface_tolerance_px",
            r.surface_tolerance_px,
            0.05,
            10.0,
        );
        c.positive("render.tree_spacing_m", r.tree_spacing_m, 1000.0);
        c.within("render.markers_per_m", r.markers_per_m, 0.0, 10.0);
        c.positive("render.chase_distance_m", r.chase_distance_m, 100.0);
        c.positive("render.chase_height_m", r.chase_height_m, 100.0);
    }
}
