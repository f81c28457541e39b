//! The paper's filtering of the fence-size estimate (section 6.1): "we have improved the vision
//! size estimation using filtering, which assumes that the size of the detected object is
//! increasing", and its output when the gate is lost (fig. 16: "the angle drops to 0 value and
//! the distance is set to the maximal distance when the vision system loses the tracked
//! object").
//!
//! Each fence seen is a track. Between frames its distance is predicted from the robot's speed
//! (the GPS speed the upper level has) toward it; a measurement that makes the fence nearer
//! (larger) than predicted is taken with a high gain, one that makes it farther (smaller) with
//! a low gain: a blob loses pixels to light, edges and partial occlusion far more often than it
//! gains them, so a fence that shrinks is mostly a bad measurement. The tracked target is the
//! nearest track ahead; when no track is seen for some frames the target is lost.

use serde::{Deserialize, Serialize};
use skibot_msgs::{FenceColor, GateObservation, Perception};

use crate::detect::Detection;

/// Filter parameters (scenario section `[tracker]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrackerParams {
    /// Gain on a measurement that makes the fence larger (nearer) than predicted (0.5).
    pub gain_growing: f64,
    /// Gain on a measurement that makes the fence smaller (farther) than predicted (0.25;
    /// lower gains bias the distances near: 0.1 gave a median error of -2.8 % against -1.7 %
    /// on a default run with vision, seed 3).
    pub gain_shrinking: f64,
    /// A detection continues a track of its colour within this bearing, deg (6).
    pub match_bearing_deg: f64,
    /// ... and within this fraction of the track's distance (0.4).
    pub match_distance_fraction: f64,
    /// Frames without a detection after which a track is dropped (5).
    pub lost_after_frames: u32,
    /// Distance reported for a lost target, m (20: the perception's range).
    pub max_distance_m: f64,
}

impl Default for TrackerParams {
    fn default() -> Self {
        Self {
            gain_growing: 0.5,
            gain_shrinking: 0.25,
            match_bearing_deg: 6.0,
            match_distance_fraction: 0.4,
            lost_after_frames: 5,
            max_distance_m: 20.0,
        }
    }
}

/// One tracked fence.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Track {
    color: FenceColor,
    bearing: f64,
    distance: f64,
    /// Frames since it was last seen.
    missed: u32,
    /// Frames it was seen.
    seen: u32,
    /// Seen in this frame.
    updated: bool,
}

/// Most fences tracked at once.
pub const MAX_TRACKS: usize = 8;

/// The filter with its tracks (fixed capacity: it allocates nothing).
#[derive(Debug, Clone, Default)]
pub struct GateTracker {
    /// Parameters.
    pub p: TrackerParams,
    tracks: [Track; MAX_TRACKS],
    count: usize,
    t: Option<f64>,
}

impl GateTracker {
    /// A tracker.
    pub fn new(p: &TrackerParams) -> Self {
        Self {
            p: p.clone(),
            ..Default::default()
        }
    }

    /// Takes one frame's detections at time `t` with the robot at `speed` m/s and writes the
    /// filtered observations (nearest first, at most `out.len()`) into `out`; returns how many
    /// were written and the tracked target (the nearest fence; bearing 0, the maximal distance
    /// and confidence 0 when lost).
    pub fn update(
        &mut self,
        t: f64,
        speed: f64,
        detections: &[Detection],
        out: &mut [GateObservation],
    ) -> (usize, GateObservation) {
        let dt = self.t.map_or(0.0, |t0| (t - t0).max(0.0));
        self.t = Some(t);
        let speed = if speed.is_finite() {
            speed.max(0.0)
        } else {
            0.0
        };
        // predict: the robot closes on each fence at v cos(bearing)
        for tr in &mut self.tracks[..self.count] {
            tr.distance = (tr.distance - speed * dt * tr.bearing.cos().max(0.0)).max(0.1);
            tr.updated = false;
        }
        let mb = self.p.match_bearing_deg.to_radians();
        for d in detections {
            if !(d.distance.is_finite() && d.bearing.is_finite()) {
                continue;
            }
            // the nearest unmatched track of the colour within the gates
            let mut best: Option<(usize, f64)> = None;
            for (i, tr) in self.tracks[..self.count].iter().enumerate() {
                if tr.updated || tr.color != d.color {
                    continue;
                }
                let db = (tr.bearing - d.bearing).abs();
                let dd = (tr.distance - d.distance).abs();
                if db <= mb && dd <= self.p.match_distance_fraction * tr.distance {
                    let cost = db / mb + dd / tr.distance.max(0.1);
                    if best.is_none_or(|(_, c)| cost < c) {
                        best = Some((i, cost));
                    }
                }
            }
            match best {
                Some((i, _)) => {
                    let tr = &mut self.tracks[i];
                    let g = if d.distance < tr.distance {
                        self.p.gain_growing
                    } else {
                        self.p.gain_shrinking
                    };
                    tr.distance += g * (d.distance - tr.distance);
                    tr.bearing = d.bearing;
                    tr.missed = 0;
                    tr.seen += 1;
                    tr.updated = true;
                }
                None if self.count < MAX_TRACKS => {
                    self.tracks[self.count] = Track {
                        color: d.color,
                        bearing: d.bearing,
                        distance: d.distance,
                        missed: 0,
                        seen: 1,
                        updated: true,
                    };
                    self.count += 1;
                }
                None => {}
            }
        }
        // age and drop the tracks not seen
        let mut k = 0;
        for i in 0..self.count {
            let mut tr = self.tracks[i];
            if !tr.updated {
                tr.missed += 1;
            }
            if tr.missed < self.p.lost_after_frames.max(1) {
                self.tracks[k] = tr;
                k += 1;
            }
        }
        self.count = k;
        let tracks = &mut self.tracks[..self.count];
        tracks.sort_by(|a, b| a.distance.total_cmp(&b.distance));
        // the frame's observations: the tracks seen now, with their filtered distance
        let mut n = 0;
        for tr in tracks.iter().filter(|tr| tr.updated) {
            if n == out.len() {
                break;
            }
            out[n] = GateObservation {
                t,
                color: tr.color,
                bearing: tr.bearing,
                distance: tr.distance,
                confidence: (tr.seen as f64 / 5.0).min(1.0),
            };
            n += 1;
        }
        let target = match n {
            0 => Perception::nothing(t, self.p.max_distance_m).target,
            _ => out[0],
        };
        (n, target)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn det(color: FenceColor, bearing: f64, distance: f64) -> Detection {
        Detection {
            color,
            pixels: 100,
            centre: [0.0; 2],
            corners: [[0.0; 2]; 4],
            angle: 0.0,
            bearing,
            distance,
        }
    }

    #[test]
    fn a_fence_that_shrinks_is_distrusted_and_one_that_grows_is_followed() {
        let mut tr = GateTracker::new(&TrackerParams::default());
        let mut out = [GateObservation::default(); 4];
        // approaching at 2 m/s from 10 m, frames every 1/30 s; every third measurement is
        // 30 % too far (a blob that lost pixels)
        let (v, dt) = (2.0, 1.0 / 30.0);
        let mut worst_filtered: f64 = 0.0;
        let mut worst_raw: f64 = 0.0;
        for k in 0..60 {
            let t = k as f64 * dt;
            let truth = 10.0 - v * t;
            let meas = if k % 3 == 2 { 1.3 * truth } else { truth };
            let (n, target) = tr.update(t, v, &[det(FenceColor::Red, 0.0, meas)], &mut out);
            assert_eq!(n, 1);
            assert_eq!(target.color, FenceColor::Red);
            if k > 5 {
                worst_filtered = worst_filtered.max((target.distance - truth).abs() / truth);
                worst_raw = worst_raw.max((meas - truth).abs() / truth);
            }
        }
        assert!(worst_raw > 0.29);
        // an outlier moves the estimate by a quarter of its error, and the next good
        // measurements pull it back at half the distance each
        assert!(worst_filtered < 0.1, "filtered error {worst_filtered}");
    }

    #[test]
    fn a_lost_target_reports_angle_zero_and_the_maximal_distance() {
        let p = TrackerParams::default();
        let mut tr = GateTracker::new(&p);
        let mut out = [GateObservation::default(); 4];
        let (n, target) = tr.update(0.0, 2.0, &[det(FenceColor::Blue, 0.2, 8.0)], &mut out);
        assert_eq!(n, 1);
        assert!((target.bearing - 0.2).abs() < 1e-12);
        assert!(target.confidence > 0.0);
        let (n, target) = tr.update(0.1, 2.0, &[], &mut out);
        assert_eq!(n, 0);
        assert_eq!(target.bearing, 0.0);
        assert_eq!(target.distance, p.max_distance_m);
        assert_eq!(target.confidence, 0.0);
        // the track survives a few missed frames: seen again, it continues from its estimate
        let (_, target) = tr.update(0.2, 2.0, &[det(FenceColor::Blue, 0.21, 9.0)], &mut out);
        assert!(target.distance < 8.0, "{}", target.distance);
    }

    #[test]
    fn fences_of_two_colours_are_separate_tracks_and_nearest_comes_first() {
        let mut tr = GateTracker::new(&TrackerParams::default());
        let mut out = [GateObservation::default(); 4];
        let (n, target) = tr.update(
            0.0,
            3.0,
            &[
                det(FenceColor::Blue, 0.1, 12.0),
                det(FenceColor::Red, 0.1, 6.0),
            ],
            &mut out,
        );
        assert_eq!(n, 2);
        assert_eq!(target.color, FenceColor::Red);
        assert_eq!(out[1].color, FenceColor::Blue);
        // garbage is ignored, not tracked
        let (n, _) = tr.update(
            0.1,
            f64::NAN,
            &[det(FenceColor::Red, f64::NAN, 3.0)],
            &mut out,
        );
        assert_eq!(n, 0);
    }
}
