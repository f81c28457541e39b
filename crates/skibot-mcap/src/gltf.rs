//! A run as glTF 2.0 (`run.glb`, binary): the slope with its bumps, the gates' fences on their
//! poles and the robot's bodies animated from the log, for Blender or any glTF viewer. The
//! scenario's world is z up; a root node turns it into glTF's y up.

use serde_json::{json, Value};
use skibot_report::Log;

use crate::{McapError, Scene, Track};

/// The file's parts as they are built: binary data and the JSON's arrays.
#[derive(Default)]
struct Builder {
    bin: Vec<u8>,
    views: Vec<Value>,
    accessors: Vec<Value>,
}

impl Builder {
    /// Adds floats as an accessor of `kind` (`SCALAR`, `VEC3`, `VEC4`) and returns its index.
    fn floats(&mut self, data: &[f32], kind: &str, min_max: bool) -> usize {
        let width = match kind {
            "SCALAR" => 1,
            "VEC3" => 3,
            _ => 4,
        };
        while !self.bin.len().is_multiple_of(4) {
            self.bin.push(0);
        }
        let offset = self.bin.len();
        for v in data {
            self.bin.extend_from_slice(&v.to_le_bytes());
        }
        self.views.push(json!({
            "buffer": 0, "byteOffset": offset, "byteLength": data.len() * 4
        }));
        let mut acc = json!({
            "bufferView": self.views.len() - 1, "componentType": 5126,
            "count": data.len() / width, "type": kind,
        });
        if min_max {
            let mut lo = vec![f32::INFINITY; width];
            let mut hi = vec![f32::NEG_INFINITY; width];
            for (i, v) in data.iter().enumerate() {
                lo[i % width] = lo[i % width].min(*v);
                hi[i % width] = hi[i % width].max(*v);
            }
            acc["min"] = json!(lo);
            acc["max"] = json!(hi);
        }
        self.accessors.push(acc);
        self.accessors.len() - 1
    }
}

fn quat_roll(a: f64) -> [f32; 4] {
    [(0.5 * a).sin() as f32, 0.0, 0.0, (0.5 * a).cos() as f32]
}

fn quat_yaw(a: f64) -> [f32; 4] {
    [0.0, 0.0, (0.5 * a).sin() as f32, (0.5 * a).cos() as f32]
}

/// A unit cube centred on the origin, as 12 triangles.
fn unit_cube() -> Vec<f32> {
    let c = [
        [-0.5, -0.5, -0.5],
        [0.5, -0.5, -0.5],
        [0.5, 0.5, -0.5],
        [-0.5, 0.5, -0.5],
        [-0.5, -0.5, 0.5],
        [0.5, -0.5, 0.5],
        [0.5, 0.5, 0.5],
        [-0.5, 0.5, 0.5],
    ];
    let faces = [
        [0, 2, 1, 0, 3, 2],
        [4, 5, 6, 4, 6, 7],
        [0, 1, 5, 0, 5, 4],
        [2, 3, 7, 2, 7, 6],
        [1, 2, 6, 1, 6, 5],
        [3, 0, 4, 3, 4, 7],
    ];
    faces
        .iter()
        .flatten()
        .flat_map(|&i| c[i].map(|v: f64| v as f32))
        .collect()
}

/// Writes the run as a binary glTF file into `out`.
pub fn write(out: &mut impl std::io::Write, log: &Log, scene: &Scene) -> Result<(), McapError> {
    let mut b = Builder::default();
    let mut materials: Vec<Value> = Vec::new();
    let mut meshes: Vec<Value> = Vec::new();
    let mut nodes: Vec<Value> = Vec::new();
    let material = |rgba: [f64; 4], materials: &mut Vec<Value>| {
        let m = json!({"pbrMetallicRoughness": {"baseColorFactor": rgba, "metallicFactor": 0.0, "roughnessFactor": 0.8}});
        match materials.iter().position(|x| *x == m) {
            Some(i) => i,
            None => {
                materials.push(m);
                materials.len() - 1
            }
        }
    };
    // the slope
    let snow: Vec<f32> = scene
        .slope_triangles()
        .iter()
        .flat_map(|p| p.map(|v| v as f32))
        .collect();
    let snow_acc = b.floats(&snow, "VEC3", true);
    let m_snow = material(Scene::SNOW, &mut materials);
    meshes.push(json!({"name": "snow", "primitives": [{"attributes": {"POSITION": snow_acc}, "material": m_snow}]}));
    nodes.push(json!({"name": "slope", "mesh": 0}));
    let cube_acc = b.floats(&unit_cube(), "VEC3", true);
    // one cube mesh per colour
    let box_mesh = |rgba: [f64; 4], meshes: &mut Vec<Value>, materials: &mut Vec<Value>| {
        let m = material(rgba, materials);
        let prim = json!({"primitives": [{"attributes": {"POSITION": cube_acc}, "material": m}]});
        match meshes.iter().position(|x| *x == prim) {
            Some(i) => i,
            None => {
                meshes.push(prim);
                meshes.len() - 1
            }
        }
    };
    let mut world_children = vec![0usize];
    // the fences on their poles
    for (k, f) in scene.fence_boxes() {
        let mesh = box_mesh(f.rgba, &mut meshes, &mut materials);
        let name = if f.name == "fence" {
            format!("fence_{k}")
        } else {
            format!("fence_{k}_{}", f.name)
        };
        nodes.push(json!({
            "name": name, "mesh": mesh, "translation": f.centre, "scale": f.size,
        }));
        world_children.push(nodes.len() - 1);
    }
    // the robot: a root moved along the path, its bodies moved in it
    let track = Track::new(log)?;
    let samples = track.samples(scene.every_s);
    let times: Vec<f32> = samples.iter().map(|&i| track.t[i] as f32).collect();
    let time_acc = b.floats(&times, "SCALAR", true);
    let mut root_t = Vec::new();
    let mut root_r = Vec::new();
    let boxes: Vec<_> = samples
        .iter()
        .map(|&i| {
            let [x, y, phi] = track.pose(i);
            root_t.extend_from_slice(&[x as f32, y as f32, (scene.ground)(x, y) as f32]);
            root_r.extend_from_slice(&quat_yaw(phi));
            track.boxes(i, scene)
        })
        .collect();
    let mut samplers = Vec::new();
    let mut channels = Vec::new();
    let mut animate = |node: usize, path: &str, acc: usize, samplers: &mut Vec<Value>| {
        samplers.push(json!({"input": time_acc, "output": acc, "interpolation": "LINEAR"}));
        channels
            .push(json!({"sampler": samplers.len() - 1, "target": {"node": node, "path": path}}));
    };
    let robot = nodes.len();
    nodes.push(json!({"name": "robot", "children": []}));
    world_children.push(robot);
    let tr = b.floats(&root_t, "VEC3", false);
    let rr = b.floats(&root_r, "VEC4", false);
    animate(robot, "translation", tr, &mut samplers);
    animate(robot, "rotation", rr, &mut samplers);
    let mut robot_children = Vec::new();
    if let Some(first) = boxes.first() {
        for (k, body) in first.iter().enumerate() {
            let mesh = box_mesh(body.rgba, &mut meshes, &mut materials);
            let node = nodes.len();
            nodes.push(json!({"name": body.name, "mesh": mesh}));
            robot_children.push(node);
            let mut tt = Vec::new();
            let mut rr = Vec::new();
            let mut ss = Vec::new();
            for s in &boxes {
                let bb = s[k];
                tt.extend(bb.centre.map(|v| v as f32));
                rr.extend_from_slice(&quat_roll(bb.roll));
                ss.extend(bb.size.map(|v| v as f32));
            }
            let (a, r, s) = (
                b.floats(&tt, "VEC3", false),
                b.floats(&rr, "VEC4", false),
                b.floats(&ss, "VEC3", false),
            );
            animate(node, "translation", a, &mut samplers);
            animate(node, "rotation", r, &mut samplers);
            animate(node, "scale", s, &mut samplers);
        }
    }
    nodes[robot]["children"] = json!(robot_children);
    // z up to glTF's y up: -90 degrees about x
    let h = std::f64::consts::FRAC_1_SQRT_2;
    nodes.push(json!({"name": "world", "rotation": [-h, 0.0, 0.0, h], "children": world_children}));
    let world = nodes.len() - 1;
    while !b.bin.len().is_multiple_of(4) {
        b.bin.push(0);
    }
    let doc = json!({
        "asset": {"version": "2.0", "generator": "skibot"},
        "scene": 0,
        "scenes": [{"name": "run", "nodes": [world]}],
        "nodes": nodes,
        "meshes": meshes,
        "materials": materials,
        "animations": [{"name": "run", "samplers": samplers, "channels": channels}],
        "buffers": [{"byteLength": b.bin.len()}],
        "bufferViews": b.views,
        "accessors": b.accessors,
    });
    let mut text = serde_json::to_vec(&doc).unwrap_or_default();
    while !text.len().is_multiple_of(4) {
        text.push(b' ');
    }
    let total = 12 + 8 + text.len() + 8 + b.bin.len();
    let io = |e: std::io::Error| McapError::Io(e.to_string());
    out.write_all(b"glTF").map_err(io)?;
    out.write_all(&2u32.to_le_bytes()).map_err(io)?;
    out.write_all(&(total as u32).to_le_bytes()).map_err(io)?;
    out.write_all(&(text.len() as u32).to_le_bytes())
        .map_err(io)?;
    out.write_all(b"JSON").map_err(io)?;
    out.write_all(&text).map_err(io)?;
    out.write_all(&(b.bin.len() as u32).to_le_bytes())
        .map_err(io)?;
    out.write_all(b"BIN\0").map_err(io)?;
    out.write_all(&b.bin).map_err(io)?;
    Ok(())
}
