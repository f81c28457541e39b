//! `skibot run --live`: the running simulation streamed to a page in the browser (the paper's
//! virtual environment, fed live from the simulation): an HTTP server on loopback (hyper,
//! through axum) serves the page and three.js (vendored), and a WebSocket at `/live` sends the
//! scene once (the slope, the fences) and then the robot's bodies about every 1/30 s of
//! simulated time.
//!
//! Messages (JSON text): `{"type":"scene","slope":[x,y,z,...],"fences":[[cx,cy,cz,sx,sy,sz,r,g,b],...]}`
//! (world frame, z up), then `{"type":"frame","t":..,"pose":[x,y,z,phi],"v":..,"cop":..,
//! "boxes":[[cy,cz,roll,sx,sy,sz,r,g,b],...]}` (the robot's bodies in its frame: x forward, y
//! left, z up) and at the end `{"type":"end","outcome":".."}`. A viewer that cannot keep up
//! misses frames (the oldest of the [`QUEUE`] it has not read); the run never waits for it.

use std::net::SocketAddr;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender};
use std::sync::Arc;
use std::time::Duration;

use anyhow::{Context, Result};
use axum::extract::ws::{Message, Utf8Bytes, WebSocket, WebSocketUpgrade};
use serde_json::json;
use tokio::sync::{broadcast, watch};

use crate::Invalid;

const PAGE: &str = include_str!("../web/live.html");
/// Messages a viewer may fall behind by before it misses the oldest.
pub(crate) const QUEUE: usize = 256;
/// How long the server waits at the end for its viewers to take the last message.
const LINGER: Duration = Duration::from_secs(2);

/// The live view's server, on its own thread.
pub(crate) struct Live {
    tx: broadcast::Sender<Utf8Bytes>,
    stop: watch::Sender<bool>,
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
        let (listener, addr) = match crate::view::loopback_listener(port)? {
            Ok(v) => v,
            Err(e) => return Ok(Err(e)),
        };
        let (tx, _) = broadcast::channel::<Utf8Bytes>(QUEUE);
        let (stop, stopped) = watch::channel(false);
        let (ctx, connected) = sync_channel::<()>(1);
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_io()
            .enable_time()
            .build()
            .context("the live view's runtime")?;
        let viewers = Viewers {
            scene: Utf8Bytes::from(scene),
            tx: tx.clone(),
            connected: ctx,
            active: Arc::new(AtomicUsize::new(0)),
        };
        let thread = std::thread::spawn(move || {
            if let Err(e) = rt.block_on(serve(listener, viewers, stopped)) {
                eprintln!("live view: {e:#}");
            }
        });
        Ok(Ok(Self {
            tx,
            stop,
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

    /// Sends the tick's frame if it is due; never blocks (a viewer that is behind misses the
    /// oldest).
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
        // no viewer: nothing to do
        let _ = self.tx.send(Utf8Bytes::from(msg.to_string()));
    }

    /// Says the run is over and lets the viewers go.
    pub(crate) fn finish(self, outcome: &str) {
        let Self {
            tx,
            stop,
            thread,
            foxglove,
            ..
        } = self;
        if let Some(f) = foxglove {
            f.finish();
        }
        // the end goes to every viewer however far behind (it is the newest); then the server
        // stops once they have it
        let end = json!({"type": "end", "outcome": outcome}).to_string();
        let _ = tx.send(Utf8Bytes::from(end));
        let _ = stop.send(true);
        if let Some(t) = thread {
            let _ = t.join();
        }
    }
}

/// What each viewer's connection needs.
#[derive(Clone)]
struct Viewers {
    scene: Utf8Bytes,
    tx: broadcast::Sender<Utf8Bytes>,
    connected: SyncSender<()>,
    active: Arc<AtomicUsize>,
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

/// Serves the page, three.js and the WebSocket until told to stop, then waits (at most
/// [`LINGER`]) for the viewers to take the last message.
async fn serve(
    listener: std::net::TcpListener,
    viewers: Viewers,
    mut stopped: watch::Receiver<bool>,
) -> Result<()> {
    use axum::http::{header, StatusCode, Uri};
    use axum::response::IntoResponse;
    let active = viewers.active.clone();
    let app = axum::Router::new()
        .route(
            "/live",
            axum::routing::get(move |ws: WebSocketUpgrade| {
                let v = viewers.clone();
                async move { ws.on_upgrade(move |socket| viewer(socket, v)) }
            }),
        )
        .fallback(|uri: Uri| async move {
            let path = uri.path();
            if path == "/" {
                ([(header::CONTENT_TYPE, "text/html; charset=utf-8")], PAGE).into_response()
            } else if let Some((_, b)) = crate::view::VENDOR.iter().find(|(p, _)| *p == path) {
                ([(header::CONTENT_TYPE, "text/javascript")], *b).into_response()
            } else {
                (StatusCode::NOT_FOUND, "not found").into_response()
            }
        });
    let listener = tokio::net::TcpListener::from_std(listener)?;
    let mut until = stopped.clone();
    let server = axum::serve(listener, app).with_graceful_shutdown(async move {
        let _ = until.wait_for(|s| *s).await;
    });
    let server = tokio::spawn(async move { server.await });
    // once told to stop, the server's open requests and the viewers' last messages get
    // `LINGER` between them, counted from the stop, whatever a client does
    let _ = stopped.wait_for(|s| *s).await;
    let deadline = tokio::time::Instant::now() + LINGER;
    let served = tokio::time::timeout_at(deadline, async {
        let r = server.await;
        while active.load(Ordering::SeqCst) > 0 {
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
        r
    })
    .await;
    if let Ok(Ok(Err(e))) = served {
        return Err(e).context("serving the live view");
    }
    Ok(())
}

/// One viewer: the scene, then every message of the run until the end (those it falls too far
/// behind on are skipped).
async fn viewer(mut socket: WebSocket, v: Viewers) {
    v.active.fetch_add(1, Ordering::SeqCst);
    let mut rx = v.tx.subscribe();
    if socket.send(Message::Text(v.scene.clone())).await.is_ok() {
        let _ = v.connected.try_send(());
        loop {
            match rx.recv().await {
                Ok(m) => {
                    let end = m.as_str().contains("\"type\":\"end\"");
                    if socket.send(Message::Text(m)).await.is_err() {
                        break;
                    }
                    if end {
                        let _ = socket.send(Message::Close(None)).await;
                        break;
                    }
                }
                Err(broadcast::error::RecvError::Lagged(_)) => continue,
                Err(broadcast::error::RecvError::Closed) => break,
            }
        }
    }
    v.active.fetch_sub(1, Ordering::SeqCst);
}
