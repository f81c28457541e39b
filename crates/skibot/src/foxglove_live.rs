//! `skibot run --live --foxglove-port P`: the running simulation also streamed to Foxglove (or
//! Lichtblick) through the Foxglove SDK's WebSocket server on loopback, with the topics of
//! `run.mcap` where they apply: `/tf` (`foxglove.FrameTransform`, world to robot),
//! `/skibot/robot` (`foxglove.SceneUpdate`: the robot's six bodies in its frame),
//! `/skibot/scene` (`foxglove.SceneUpdate`: the slope as a triangle mesh of its 1 m grid with the
//! bumps, as in `run.mcap`, and the fences on their poles, world frame, sent whenever a viewer
//! subscribes to it, so that one that connects late sees them too) and `/skibot/state` (JSON: time,
//! speed, the true centre of pressure over b_sr, the pelvis roll, the position).

use foxglove::schemas::{
    Color, CubePrimitive, FrameTransform, Point3, Pose, Quaternion, SceneEntity, SceneUpdate,
    Timestamp, TriangleListPrimitive, Vector3,
};
use foxglove::{Channel, ChannelBuilder, RawChannel, WebSocketServerHandle};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// Asks for the static scene to be sent when a viewer subscribes to its topic.
struct SceneOnSubscribe(Arc<AtomicBool>);

impl foxglove::websocket::ServerListener for SceneOnSubscribe {
    fn on_subscribe(
        &self,
        _client: foxglove::websocket::Client,
        channel: foxglove::websocket::ChannelView,
    ) {
        if channel.topic() == "/skibot/scene" {
            self.0.store(true, Ordering::Relaxed);
        }
    }
}

/// The Foxglove side of the live view.
pub(crate) struct FoxgloveLive {
    server: WebSocketServerHandle,
    tf: Channel<FrameTransform>,
    robot: Channel<SceneUpdate>,
    scene: Channel<SceneUpdate>,
    state: Arc<RawChannel>,
    /// The slope and the fences.
    statics: SceneUpdate,
    /// A viewer subscribed to the scene since it was last sent.
    scene_wanted: Arc<AtomicBool>,
    /// The server's port.
    pub(crate) port: u16,
}

fn stamp(t: f64) -> Timestamp {
    let s = t.max(0.0);
    Timestamp::new(s.floor() as u32, ((s - s.floor()) * 1e9) as u32)
}

fn cube(b: &skibot_mcap::BodyBox, centre: [f64; 3]) -> CubePrimitive {
    let (s, c) = (0.5 * b.roll).sin_cos();
    CubePrimitive {
        pose: Some(Pose {
            position: Some(Vector3 {
                x: centre[0],
                y: centre[1],
                z: centre[2],
            }),
            orientation: Some(Quaternion {
                x: s,
                y: 0.0,
                z: 0.0,
                w: c,
            }),
        }),
        size: Some(Vector3 {
            x: b.size[0],
            y: b.size[1],
            z: b.size[2],
        }),
        color: Some(Color {
            r: b.rgba[0],
            g: b.rgba[1],
            b: b.rgba[2],
            a: b.rgba[3],
        }),
    }
}

impl FoxgloveLive {
    /// Starts the server on `127.0.0.1:port` (0: any free port) with the scene's slope and fences; why
    /// not (the port taken), in words.
    pub(crate) fn start(port: u16, scene: &skibot_mcap::Scene) -> Result<Self, String> {
        let scene_wanted = Arc::new(AtomicBool::new(false));
        let server = foxglove::WebSocketServer::new()
            .name("skibot")
            .listener(Arc::new(SceneOnSubscribe(scene_wanted.clone())))
            .bind("127.0.0.1", port)
            .start_blocking()
            .map_err(|e| format!("--foxglove-port {port}: {e}"))?;
        let port = server.port();
        let state = ChannelBuilder::new("/skibot/state")
            .message_encoding("json")
            .build_raw()
            .map_err(|e| format!("the Foxglove channel /skibot/state: {e}"))?;
        let snow = skibot_mcap::Scene::SNOW;
        let slope = TriangleListPrimitive {
            pose: None,
            points: scene
                .slope_triangles()
                .iter()
                .map(|p| Point3 {
                    x: p[0],
                    y: p[1],
                    z: p[2],
                })
                .collect(),
            color: Some(Color {
                r: snow[0],
                g: snow[1],
                b: snow[2],
                a: snow[3],
            }),
            colors: Vec::new(),
            indices: Vec::new(),
        };
        let statics = SceneUpdate {
            deletions: Vec::new(),
            entities: vec![
                SceneEntity {
                    frame_id: "world".into(),
                    id: "slope".into(),
                    triangles: vec![slope],
                    ..Default::default()
                },
                SceneEntity {
                    frame_id: "world".into(),
                    id: "fences".into(),
                    cubes: scene
                        .fence_boxes()
                        .iter()
                        .map(|(_, b)| cube(b, b.centre))
                        .collect(),
                    ..Default::default()
                },
            ],
        };
        Ok(Self {
            server,
            tf: Channel::new("/tf"),
            robot: Channel::new("/skibot/robot"),
            scene: Channel::new("/skibot/scene"),
            state,
            statics,
            scene_wanted,
            port,
        })
    }

    /// Logs the tick's frame (called at the live view's rate).
    pub(crate) fn observe(
        &mut self,
        r: &skibot_sim::TickRecord,
        s: &skibot_sim::Scenario,
        ground: f64,
    ) {
        let c = &r.plant;
        let tr = &r.truth;
        let ts = stamp(r.t);
        if self.scene_wanted.swap(false, Ordering::Relaxed) {
            let mut statics = self.statics.clone();
            for e in &mut statics.entities {
                e.timestamp = Some(ts);
            }
            self.scene.log(&statics);
        }
        let (sz, cz) = (0.5 * c.phi).sin_cos();
        self.tf.log(&FrameTransform {
            timestamp: Some(ts),
            parent_frame_id: "world".into(),
            child_frame_id: "robot".into(),
            translation: Some(Vector3 {
                x: c.x,
                y: c.y,
                z: ground,
            }),
            rotation: Some(Quaternion {
                x: 0.0,
                y: 0.0,
                z: sz,
                w: cz,
            }),
        });
        let boxes = crate::live::bodies(r, s);
        self.robot.log(&SceneUpdate {
            deletions: Vec::new(),
            entities: vec![SceneEntity {
                timestamp: Some(ts),
                frame_id: "robot".into(),
                id: "robot".into(),
                cubes: boxes.iter().map(|b| cube(b, b.centre)).collect(),
                ..Default::default()
            }],
        });
        let state = serde_json::json!({
            "t": r.t, "v": c.v, "cop_ratio": tr.cop_ratio(),
            "roll": c.q[2], "x": c.x, "y": c.y,
        });
        self.state.log(state.to_string().as_bytes());
    }

    /// Stops the server once the clients have been sent what was logged (a graceful shutdown:
    /// dropping the handle would cut the last messages off).
    pub(crate) fn finish(self) {
        // the SDK drops what is still queued for a client when it stops, and a run outpaces a
        // slow client: a moment for the queues to drain first
        if self.server.client_count() > 0 {
            std::thread::sleep(std::time::Duration::from_millis(300));
        }
        self.server.stop().wait_blocking();
    }
}
