//! `skibot run --live`: the running simulation streamed to a page in the browser (the paper's
//! virtual environment, fed live from the simulation): an HTTP server on loopback serves the
//! page and three.js (vendored), and a WebSocket at `/live` sends the scene once (the slope, the
//! fences) and then the robot's bodies about every 1/30 s of simulated time.
//!
//! Messages (JSON text): `{"type":"scene","slope":[x,y,z,...],"fences":[[cx,cy,cz,sx,sy,sz,r,g,b],...]}`
//! (world frame, z up), then `{"type":"frame","t":..,"pose":[x,y,z,phi],"v":..,"cop":..,
//! "boxes":[[cy,cz,roll,sx,sy,sz,r,g,b],...]}` (the robot's bodies in its frame: x forward, y
//! left, z up) and at the end `{"type":"end","outcome":".."}`. A viewer that cannot keep up
//! misses frames; the run never waits for it.

use std::io::{Read, Write};
use std::net::SocketAddr;
use std::sync::mpsc::{sync_channel, Receiver, SyncSender, TrySendError};
use std::time::Duration;

use anyhow::Result;
use serde_json::json;
use tungstenite::protocol::Role;
use tungstenite::{Message, WebSocket};

use crate::Invalid;

const PAGE: &str = include_str!("../web/live.html");

/// A byte stream of an upgraded HTTP connection.
trait Stream: Read + Write + Send {}
impl<T: Read + Write + Send> Stream for T {}

/// The live view's server, on its own thread.
pub(crate) struct Live {
    tx: SyncSender<String>,
    connected: Receiver<()>,
    thread: Option<std::thread::JoinHandle<()>>,
    /// The page's address.
    pub(crate) addr: SocketAddr,
    next_t: f64,
    every_s: f64,
    /// The same frames to Foxglove (`--foxglove-port`).
    foxglove: Option<crate::foxglove_live::FoxgloveLive>,
}

impl Live {
    /// Starts serving on `127.0.0.1:port` (0: any free port) with the scene message `scene`.
    pub(crate) fn start(
        port: u16,
        scene: String,
        every_s: f64,
        foxglove: Option<crate::foxglove_live::FoxgloveLive>,
    ) -> Result<std::result::Result<Self, Invalid>> {
        let (server, addr) = match crate::view::loopback_server(port)? {
            Ok(v) => v,
            Err(e) => return Ok(Err(e)),
        };
        let (tx, rx) = sync_channel::<String>(256);
        let (ctx, connected) = sync_channel::<()>(1);
        let thread = std::thread::spawn(move || serve(server, scene, rx, ctx));
        Ok(Ok(Self {
            tx,
            connected,
            thread: Some(thread),
            addr,
            next_t: 0.0,
            every_s,
            foxglove,
        }))
    }

    /// Waits for the first viewer (or for `timeout`); whether one came.
    pub(crate) fn wait_for_viewer(&self, timeout: Duration) -> bool {
        self.connected.recv_timeout(timeout).is_ok()
    }

    /// Sends the tick's frame if it is due; never blocks (a full queue drops it).
    pub(crate) fn observe(
        &mut self,
        r: &skibot_sim::TickRecord,
        s: &skibot_sim::Scenario,
        ground: f64,
    ) {
        if r.t + 1e-9 < self.next_t {
            return;
        }
        self.next_t = r.t + self.every_s;
        if let Some(f) = self.foxglove.as_mut() {
            f.observe(r, s, ground);
        }
        let c = &r.plant;
        let tr = &r.truth;
        let boxes = bodies(r, s);
        // in the robot's frame the bodies are in its lateral plane: y, z and the roll
        let boxes: Vec<[f64; 9]> = boxes
            .iter()
            .map(|b| packed(b, [b.centre[1], b.centre[2], b.roll]))
            .collect();
        let ratio = tr.cop_ratio();
        let msg = json!({
            "type": "frame", "t": r.t, "pose": [c.x, c.y, ground, c.phi], "v": c.v,
            "cop": ratio, "boxes": boxes,
        });
        self.send(msg.to_string());
    }

    fn send(&self, msg: String) {
        match self.tx.try_send(msg) {
            Ok(()) | Err(TrySendError::Full(_)) | Err(TrySendError::Disconnected(_)) => {}
        }
    }

    /// Says the run is over and lets the viewers go.
    pub(crate) fn finish(self, outcome: &str) {
        let Self {
            tx,
            thread,
            foxglove,
            ..
        } = self;
        if let Some(f) = foxglove {
            f.finish();
        }
        // the end is sent however full the queue is; then the closed channel ends the server
        let _ = tx.send(json!({"type": "end", "outcome": outcome}).to_string());
        drop(tx);
        if let Some(t) = thread {
            let _ = t.join();
        }
    }
}

/// The robot's six bodies at the tick, in its frame (x forward, y left, z up), from the true
/// configuration: what the page and Foxglove both draw.
pub(crate) fn bodies(
    r: &skibot_sim::TickRecord,
    s: &skibot_sim::Scenario,
) -> [skibot_mcap::BodyBox; 6] {
    let (c, tr) = (&r.plant, &r.truth);
    skibot_mcap::robot_boxes(
        [c.q[0], c.q[1], c.q[2], c.q[5]],
        [
            tr.point[0][0],
            tr.point[0][1],
            tr.point[1][0],
            tr.point[1][1],
        ],
        s.ski.length_m,
        s.robot.torso_length_m,
    )
}

/// A box as the page reads it: three placement numbers, its size, its colour.
fn packed(b: &skibot_mcap::BodyBox, place: [f64; 3]) -> [f64; 9] {
    let [r, g, bl, _] = b.rgba;
    [
        place[0], place[1], place[2], b.size[0], b.size[1], b.size[2], r, g, bl,
    ]
}

/// The scene message: the slope's triangles and the fences' boxes, world frame.
pub(crate) fn scene_message(scene: &skibot_mcap::Scene) -> String {
    let slope: Vec<f32> = scene
        .slope_triangles()
        .iter()
        .flat_map(|p| p.map(|v| v as f32))
        .collect();
    let fences: Vec<[f64; 9]> = scene
        .fence_boxes()
        .iter()
        .map(|(_, b)| packed(b, b.centre))
        .collect();
    json!({"type": "scene", "slope": slope, "fences": fences}).to_string()
}

fn serve(
    server: tiny_http::Server,
    scene: String,
    rx: Receiver<String>,
    connected: SyncSender<()>,
) {
    let mut viewers: Vec<WebSocket<Box<dyn Stream>>> = Vec::new();
    let mut open = true;
    while open || !viewers.is_empty() {
        // 1. requests: the page, three.js, and WebSocket upgrades
        while let Ok(Some(req)) = server.recv_timeout(Duration::from_millis(2)) {
            if let Some(ws) = answer(req, &scene) {
                viewers.push(ws);
                let _ = connected.try_send(());
            }
        }
        // 2. what the run sent, to every viewer (a viewer that fails is let go)
        let mut ended = false;
        loop {
            match rx.try_recv() {
                Ok(msg) => {
                    ended |= msg.contains("\"type\":\"end\"");
                    viewers.retain_mut(|v| v.send(Message::text(msg.clone())).is_ok());
                }
                Err(std::sync::mpsc::TryRecvError::Empty) => break,
                Err(std::sync::mpsc::TryRecvError::Disconnected) => {
                    open = false;
                    break;
                }
            }
        }
        if ended || !open {
            for mut v in viewers.drain(..) {
                let _ = v.close(None);
                let _ = v.flush();
            }
            if !open {
                return;
            }
        }
    }
}

/// Answers one request; a WebSocket upgrade at `/live` becomes a viewer (sent the scene).
fn answer(req: tiny_http::Request, scene: &str) -> Option<WebSocket<Box<dyn Stream>>> {
    let url = req.url().split('?').next().unwrap_or("").to_string();
    let header = |k: &str, v: &str| tiny_http::Header::from_bytes(k.as_bytes(), v.as_bytes()).ok();
    if url == "/live" {
        let key = req
            .headers()
            .iter()
            .find(|h| h.field.equiv("Sec-WebSocket-Key"))
            .map(|h| h.value.as_str().to_string())?;
        let accept = tungstenite::handshake::derive_accept_key(key.as_bytes());
        let mut resp = tiny_http::Response::empty(101);
        for (k, v) in [
            ("Upgrade", "websocket"),
            ("Connection", "Upgrade"),
            ("Sec-WebSocket-Accept", accept.as_str()),
        ] {
            resp.add_header(header(k, v)?);
        }
        let stream: Box<dyn Stream> = Box::new(req.upgrade("websocket", resp));
        let mut ws = WebSocket::from_raw_socket(stream, Role::Server, None);
        ws.send(Message::text(scene.to_string())).ok()?;
        return Some(ws);
    }
    let (body, kind): (Vec<u8>, &str) = if url == "/" {
        (PAGE.as_bytes().to_vec(), "text/html; charset=utf-8")
    } else if let Some((_, b)) = crate::view::VENDOR.iter().find(|(p, _)| *p == url) {
        (b.to_vec(), "text/javascript")
    } else {
        let _ = req.respond(tiny_http::Response::from_string("not found").with_status_code(404));
        return None;
    };
    let mut resp = tiny_http::Response::from_data(body);
    if let Some(h) = header("Content-Type", kind) {
        resp.add_header(h);
    }
    let _ = req.respond(resp);
    None
}
