//! A run as an MCAP file (`run.mcap`) with Foxglove's schemas, for Foxglove or Lichtblick:
//!
//! | topic | schema (JSON) | what |
//! |---|---|---|
//! | `/skibot/log` | `skibot.LogRow` | every row of `log.csv`, each column a number (docs/model.md, Log) |
//! | `/tf` | `foxglove.FrameTransform` | `world` to `robot`: the robot's path position on the snow and heading |
//! | `/skibot/scene` | `foxglove.SceneUpdate` | at 0 s the slope (a triangle mesh with its bumps) and the gates' fences; then the robot's skis, legs, pelvis and torso in `robot` from the logged state |
//! | `/skibot/camera`, `/skibot/chase` | `foxglove.CompressedImage` | the frames the run saved (`render.keep_every`, `render.chase_every`), PNG, at their upper step's time |
//!
//! The Foxglove schemas are Foxglove's own JSON Schemas (`@foxglove/schemas` 2.1.0, in
//! `schemas/`), stored in the file; every message the writer makes validates against them.
//!
//! Log time is the simulated time. The world frame is the scenario's: x down the fall line,
//! y to the left, z up.

pub mod gltf;

use std::collections::BTreeMap;
use std::io::{Seek, Write};

use serde_json::{json, Value};
use skibot_report::Log;

/// Errors writing the file.
#[derive(Debug, thiserror::Error)]
pub enum McapError {
    /// The MCAP writer failed.
    #[error("writing MCAP: {0}")]
    Mcap(#[from] mcap::McapError),
    /// The log lacks a column the scene needs.
    #[error("the log has no column `{0}`")]
    Column(&'static str),
    /// Writing the file failed.
    #[error("writing: {0}")]
    Io(String),
}

/// A gate's fence.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fence {
    /// Position, m.
    pub x: f64,
    /// Position, m.
    pub y: f64,
    /// Blue (else red).
    pub blue: bool,
}

/// What the file shows besides the log.
pub struct Scene<'a> {
    /// The fences.
    pub fences: &'a [Fence],
    /// Fence width and height, m.
    pub fence: [f64; 2],
    /// Ski length, m.
    pub ski_length: f64,
    /// Torso length, m.
    pub torso_length: f64,
    /// The slope's extent `[x0, x1, y0, y1]`, m, and its height.
    pub extent: [f64; 4],
    /// Height of the snow at `(x, y)`, m.
    pub ground: &'a dyn Fn(f64, f64) -> f64,
    /// Period of the robot's scene updates and transforms, s (1/30: the camera's rate).
    pub every_s: f64,
}

fn stamp(t: f64) -> Value {
    let t = t.max(0.0);
    let sec = t.floor();
    json!({"sec": sec as u64, "nsec": ((t - sec) * 1e9).round().min(999_999_999.0) as u64})
}

fn quat_yaw(a: f64) -> Value {
    json!({"x": 0.0, "y": 0.0, "z": (0.5 * a).sin(), "w": (0.5 * a).cos()})
}

fn quat_roll(a: f64) -> Value {
    json!({"x": (0.5 * a).sin(), "y": 0.0, "z": 0.0, "w": (0.5 * a).cos()})
}

fn pose(p: [f64; 3], q: Value) -> Value {
    json!({"position": {"x": p[0], "y": p[1], "z": p[2]}, "orientation": q})
}

fn cube(p: [f64; 3], q: Value, size: [f64; 3], rgba: [f64; 4]) -> Value {
    json!({
        "pose": pose(p, q),
        "size": {"x": size[0], "y": size[1], "z": size[2]},
        "color": {"r": rgba[0], "g": rgba[1], "b": rgba[2], "a": rgba[3]},
    })
}

fn entity(
    t: f64,
    frame: &str,
    id: &str,
    cubes: Vec<Value>,
    lines: Vec<Value>,
    tris: Vec<Value>,
) -> Value {
    json!({
        "timestamp": stamp(t), "frame_id": frame, "id": id,
        "lifetime": {"sec": 0, "nsec": 0}, "frame_locked": true, "metadata": [],
        "arrows": [], "cubes": cubes, "spheres": [], "cylinders": [], "lines": lines,
        "triangles": tris, "texts": [], "models": [],
    })
}

/// Foxglove's own JSON Schemas of the messages written (`schemas/README.md`).
const FRAME_TRANSFORM: &[u8] = include_bytes!("../schemas/foxglove.FrameTransform.json");
const SCENE_UPDATE: &[u8] = include_bytes!("../schemas/foxglove.SceneUpdate.json");
const COMPRESSED_IMAGE: &[u8] = include_bytes!("../schemas/foxglove.CompressedImage.json");

/// A camera frame of the run, PNG-encoded.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Which camera: `camera` (the robot's, fig. 18) or `chase` (the environment's, fig. 11);
    /// written on `/skibot/<name>` as `foxglove.CompressedImage`.
    pub camera: &'static str,
    /// Simulated time, s.
    pub t: f64,
    /// The PNG file's bytes.
    pub png: Vec<u8>,
}

/// Writes `log`, `scene` and the rendered `frames` (in time order per camera) as MCAP into
/// `out`.
pub fn write<W: Write + Seek>(
    out: W,
    log: &Log,
    scene: &Scene,
    frames: &[Frame],
) -> Result<(), McapError> {
    // no message indexes and no schema and channel records in the summary: the crate writes
    // them in hash order, which would make the same run's file differ from one process to the
    // next (readers find them in the data and scan the chunks instead)
    let mut w = mcap::WriteOptions::new()
        .compression(None)
        .profile("")
        .emit_message_indexes(false)
        .emit_summary_records(false)
        .create(out)?;
    let none = BTreeMap::new();
    // schemas and channels
    let mut row_props = serde_json::Map::new();
    for n in log.names() {
        row_props.insert(n.clone(), json!({"type": "number"}));
    }
    let row_schema = serde_json::to_vec(&json!({
        "title": "skibot.LogRow", "type": "object", "properties": row_props
    }))
    .unwrap_or_default();
    let s_row = w.add_schema("skibot.LogRow", "jsonschema", &row_schema)?;
    let s_tf = w.add_schema("foxglove.FrameTransform", "jsonschema", FRAME_TRANSFORM)?;
    let s_scene = w.add_schema("foxglove.SceneUpdate", "jsonschema", SCENE_UPDATE)?;
    let c_row = w.add_channel(s_row, "/skibot/log", "json", &none)?;
    let c_tf = w.add_channel(s_tf, "/tf", "json", &none)?;
    let c_scene = w.add_channel(s_scene, "/skibot/scene", "json", &none)?;
    // the cameras' channels, in a fixed order, only when there are frames
    let mut c_img = [None, None];
    for (k, name) in ["camera", "chase"].into_iter().enumerate() {
        if frames.iter().any(|f| f.camera == name) {
            let s_img = w.add_schema("foxglove.CompressedImage", "jsonschema", COMPRESSED_IMAGE)?;
            c_img[k] = Some(w.add_channel(s_img, &format!("/skibot/{name}"), "json", &none)?);
        }
    }
    let mut frames_left = frames.iter().peekable();
    let mut seq = [0u32; 5];
    let mut put = |w: &mut mcap::Writer<W>, ch: u16, k: usize, t: f64, v: &Value| {
        seq[k] += 1;
        let ns = (t.max(0.0) * 1e9).round() as u64;
        let data = serde_json::to_vec(v).unwrap_or_default();
        w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: ch,
                sequence: seq[k],
                log_time: ns,
                publish_time: ns,
            },
            &data,
        )
    };
    // the slope and the gates, once
    put(&mut w, c_scene, 2, 0.0, &static_scene(scene))?;
    let track = Track::new(log)?;
    let t = track.t;
    let names = log.names();
    let columns: Vec<&[f64]> = names.iter().map(|n| log.col(n)).collect();
    let mut next = f64::NEG_INFINITY;
    for i in 0..log.rows() {
        let mut row = serde_json::Map::new();
        for (n, c) in names.iter().zip(&columns) {
            let v = c[i];
            row.insert(
                n.clone(),
                if v.is_finite() { json!(v) } else { Value::Null },
            );
        }
        // the frames taken up to this row
        while let Some(f) = frames_left.next_if(|f| f.t <= t[i] + 1e-9) {
            let k = usize::from(f.camera == "chase");
            if let Some(ch) = c_img[k] {
                use base64::Engine;
                let img = json!({
                    "timestamp": stamp(f.t), "frame_id": f.camera, "format": "png",
                    "data": base64::engine::general_purpose::STANDARD.encode(&f.png),
                });
                put(&mut w, ch, 3 + k, f.t, &img)?;
            }
        }
        put(&mut w, c_row, 0, t[i], &Value::Object(row))?;
        if t[i] + 1e-9 < next {
            continue;
        }
        next = t[i] + scene.every_s;
        let [x, y, phi] = track.pose(i);
        let z = (scene.ground)(x, y);
        let tf = json!({
            "timestamp": stamp(t[i]), "parent_frame_id": "world", "child_frame_id": "robot",
            "translation": {"x": x, "y": y, "z": z}, "rotation": quat_yaw(phi),
        });
        put(&mut w, c_tf, 1, t[i], &tf)?;
        let robot = robot_entity(t[i], &track.boxes(i, scene));
        put(
            &mut w,
            c_scene,
            2,
            t[i],
            &json!({"deletions": [], "entities": [robot]}),
        )?;
    }
    w.finish()?;
    Ok(())
}

/// The slope as a triangle mesh (a 1 m grid with its bumps) and the fences on their poles.
fn static_scene(s: &Scene) -> Value {
    let points: Vec<Value> = s
        .slope_triangles()
        .iter()
        .map(|p| json!({"x": p[0], "y": p[1], "z": p[2]}))
        .collect();
    let snow = json!({
        "pose": pose([0.0; 3], quat_yaw(0.0)), "points": points,
        "color": {"r": Scene::SNOW[0], "g": Scene::SNOW[1], "b": Scene::SNOW[2], "a": 1.0}, "colors": [], "indices": [],
    });
    let cubes = s
        .fence_boxes()
        .iter()
        .map(|(_, b)| cube(b.centre, quat_roll(b.roll), b.size, b.rgba))
        .collect();
    json!({"deletions": [], "entities": [
        entity(0.0, "world", "slope", vec![], vec![], vec![snow]),
        entity(0.0, "world", "gates", cubes, vec![], vec![]),
    ]})
}

impl Scene<'_> {
    /// Colour of the snow.
    pub const SNOW: [f64; 4] = [0.93, 0.95, 1.0, 1.0];

    /// The slope as triangles (three corners each, in order): a grid of about 1 m cells over
    /// the extent, at most 400 x 100, with the snow's height.
    pub fn slope_triangles(&self) -> Vec<[f64; 3]> {
        let [x0, x1, y0, y1] = self.extent;
        let nx = (x1 - x0).ceil().clamp(1.0, 400.0) as usize;
        let ny = (y1 - y0).ceil().clamp(1.0, 100.0) as usize;
        let p = |i: usize, j: usize| {
            let (x, y) = (
                x0 + (x1 - x0) * i as f64 / nx as f64,
                y0 + (y1 - y0) * j as f64 / ny as f64,
            );
            [x, y, (self.ground)(x, y)]
        };
        let mut out = Vec::with_capacity(6 * nx * ny);
        for i in 0..nx {
            for j in 0..ny {
                for (a, b) in [
                    (i, j),
                    (i + 1, j),
                    (i + 1, j + 1),
                    (i, j),
                    (i + 1, j + 1),
                    (i, j + 1),
                ] {
                    out.push(p(a, b));
                }
            }
        }
        out
    }

    /// Each fence's panel and its two poles as boxes in the world, with the fence's index: the
    /// panel faces uphill (its normal along x), its bottom 5 cm above the snow, the 1.2 m poles
    /// at its ends.
    pub fn fence_boxes(&self) -> Vec<(usize, BodyBox)> {
        let mut out = Vec::with_capacity(3 * self.fences.len());
        for (k, f) in self.fences.iter().enumerate() {
            let g = (self.ground)(f.x, f.y);
            let rgba = if f.blue {
                [0.05, 0.25, 0.8, 1.0]
            } else {
                [0.8, 0.08, 0.08, 1.0]
            };
            out.push((
                k,
                BodyBox {
                    name: "fence",
                    centre: [f.x, f.y, g + 0.05 + 0.5 * self.fence[1]],
                    roll: 0.0,
                    size: [0.01, self.fence[0], self.fence[1]],
                    rgba,
                },
            ));
            for (side, name) in [(-0.5, "right_pole"), (0.5, "left_pole")] {
                out.push((
                    k,
                    BodyBox {
                        name,
                        centre: [f.x, f.y + side * self.fence[0], g + 0.6],
                        roll: 0.0,
                        size: [0.02, 0.02, 1.2],
                        rgba: [0.5, 0.5, 0.55, 1.0],
                    },
                ));
            }
        }
        out
    }
}

/// The robot's path and state from a log: the columns the scenes are drawn from.
pub struct Track<'a> {
    /// Time, s.
    pub t: &'a [f64],
    x: &'a [f64],
    y: &'a [f64],
    phi: &'a [f64],
    q: [&'a [f64]; 4],
    cp: [&'a [f64]; 4],
}

impl<'a> Track<'a> {
    /// The track of `log`; an error names a missing column.
    pub fn new(log: &'a Log) -> Result<Self, McapError> {
        let col = |name: &'static str| {
            let c = log.col(name);
            if c.len() == log.rows() {
                Ok(c)
            } else {
                Err(McapError::Column(name))
            }
        };
        Ok(Self {
            t: col("t")?,
            x: col("x")?,
            y: col("y")?,
            phi: col("phi")?,
            q: [col("q_y")?, col("q_z")?, col("q_roll")?, col("q_torso")?],
            cp: [
                col("cp_l_y")?,
                col("cp_l_z")?,
                col("cp_r_y")?,
                col("cp_r_z")?,
            ],
        })
    }

    /// The rows at least `every_s` apart, from the first.
    pub fn samples(&self, every_s: f64) -> Vec<usize> {
        let mut out = Vec::new();
        let mut next = f64::NEG_INFINITY;
        for (i, &t) in self.t.iter().enumerate() {
            if t + 1e-9 >= next {
                out.push(i);
                next = t + every_s;
            }
        }
        out
    }

    /// Row `i`'s position on the slope and heading: `[x, y, phi]`.
    pub fn pose(&self, i: usize) -> [f64; 3] {
        [self.x[i], self.y[i], self.phi[i]]
    }

    /// Row `i`'s bodies in the robot's frame.
    pub fn boxes(&self, i: usize, s: &Scene) -> [BodyBox; 6] {
        robot_boxes(
            self.q.map(|c| c[i]),
            self.cp.map(|c| c[i]),
            s.ski_length,
            s.torso_length,
        )
    }
}

/// One of the robot's bodies drawn as a box in the robot's frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyBox {
    /// Which body.
    pub name: &'static str,
    /// Centre, m (x forward, y left, z up).
    pub centre: [f64; 3],
    /// Roll about x, rad.
    pub roll: f64,
    /// Size along x, y, z, m.
    pub size: [f64; 3],
    /// Colour, RGBA 0-1.
    pub rgba: [f64; 4],
}

/// The robot's boxes from the logged state: skis at the contact points, pelvis and torso
/// rolled, and the two legs from the pelvis's ends to the skis (q = [y, z, roll, torso],
/// contacts = left y, z, right y, z; the lateral plane is the frame's y-z plane).
pub fn robot_boxes(q: [f64; 4], cp: [f64; 4], ski_length: f64, torso_length: f64) -> [BodyBox; 6] {
    let [qy, qz, roll, torso] = q;
    let ski = |name, y: f64, z: f64| BodyBox {
        name,
        centre: [0.0, y, z + 0.01],
        roll: 0.0,
        size: [ski_length, 0.07, 0.02],
        rgba: [0.9, 0.5, 0.1, 1.0],
    };
    let dark = [0.25, 0.27, 0.3, 1.0];
    let a = roll + torso;
    let half = 0.5 * torso_length;
    let (hw_y, hw_z) = (0.15 * roll.cos(), 0.15 * roll.sin());
    let leg = |name, from: [f64; 2], to: [f64; 2]| {
        let (dy, dz) = (to[0] - from[0], to[1] - from[1]);
        BodyBox {
            name,
            centre: [0.0, 0.5 * (from[0] + to[0]), 0.5 * (from[1] + to[1])],
            // a box along z turned to the segment
            roll: (-dy).atan2(dz),
            size: [0.03, 0.03, dy.hypot(dz)],
            rgba: dark,
        }
    };
    [
        ski("left_ski", cp[0], cp[1]),
        ski("right_ski", cp[2], cp[3]),
        BodyBox {
            name: "pelvis",
            centre: [0.0, qy, qz],
            roll,
            size: [0.12, 0.32, 0.08],
            rgba: [0.35, 0.37, 0.4, 1.0],
        },
        BodyBox {
            name: "torso",
            centre: [0.0, qy - half * a.sin(), qz + half * a.cos()],
            roll: a,
            size: [0.08, 0.08, torso_length],
            rgba: [0.2, 0.22, 0.25, 1.0],
        },
        leg("left_leg", [qy + hw_y, qz + hw_z], [cp[0], cp[1] + 0.02]),
        leg("right_leg", [qy - hw_y, qz - hw_z], [cp[2], cp[3] + 0.02]),
    ]
}

fn robot_entity(t: f64, boxes: &[BodyBox]) -> Value {
    let cubes = boxes
        .iter()
        .map(|b| cube(b.centre, quat_roll(b.roll), b.size, b.rgba))
        .collect();
    entity(t, "robot", "robot", cubes, vec![], vec![])
}
