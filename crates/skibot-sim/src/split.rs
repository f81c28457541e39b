//! The upper level in another process, over the UDP link (paper section 2: the lower level on
//! its real-time target, the upper level on a PC, linked by Ethernet/UDP).
//!
//! The lower level (`skibot lower --listen ADDR`, or `skibot run --split`) runs the plant, the
//! sensors, the world's side of the camera and the lower level; the upper level
//! (`skibot upper --connect ADDR`) runs navigation or the radius programme. Frames are those of
//! `skibot-link`:
//!
//! 1. The upper level sends `Hello` (the protocol and its scenario's digest) until the lower
//!    level answers `Hello`; a different scenario is refused on both sides.
//! 2. At each upper step the lower level sends `Input(seq)` ([`UpperInput`]) and waits for
//!    `Output(seq)` ([`UpperOutput`]): lock-step, so a split run logs what an in-process run
//!    logs, byte for byte. Or, asynchronous ([`SplitParams::asynchronous`], for real time), it
//!    sends `Input(seq)` once and takes the newest answer that has come back since the last
//!    step without waiting: the command is then one upper step late, as on a real robot whose
//!    levels run on their own clocks. It sends again every [`RESEND`] and gives up after
//!    [`SplitParams::answer_timeout`]: the step then has no command and the lower level's
//!    watchdog takes over if that goes on. The upper level answers a repeated input with its
//!    cached answer (it never steps twice) and drops older ones as replays; the lower level
//!    drops answers to other steps.
//!
//!    With vision, the robot's vision runs in the upper level, as in the paper: the lower
//!    level's process renders the camera's image (the world's side of the camera) and sends it
//!    before the step's input as `Image(seq)` parts, each a 12-byte head (width and height,
//!    u16; the part's index and the count of parts, u32; little-endian) and the next at most
//!    [`PART_BYTES`] bytes of the image's `r g b` rows, authenticated like every frame. The
//!    input says whether an image went with it; the upper level answers only once it holds
//!    every part (it asks for those lost with `Missing(seq)`, one bit per part, and the lower
//!    level sends them and the input again; in lock-step every part is also sent again with a
//!    resent input), runs the detector and
//!    the size filter on it with its own camera model, and answers the perception navigation
//!    used, which the lower level logs. A camera blackout sends no image.
//! 3. At the end the lower level sends `Bye`; the upper level answers `Final` with its gate
//!    estimates and exits.

use std::net::SocketAddr;
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};
use skibot_link::{Endpoint, Key, Kind, LinkCounts, LinkError, MAX_PAYLOAD};
use skibot_nav::Landmark;
use skibot_perception::{Perceiver, PerceptionInput};
use skibot_vision::{Image, Pose};

use crate::scenario::{Scenario, Upper};
use crate::upper::{LocalUpper, UpperInput, UpperLevel, UpperOutput};
use crate::vision::CameraWorker;
use crate::PerceptionSource;

/// The protocol's version (in `Hello`; 2: the camera's image parts, `UpperInput::frame` and
/// `UpperOutput::perception`).
pub const PROTOCOL: u32 = 2;
/// How often an unanswered frame is sent again.
pub const RESEND: Duration = Duration::from_millis(50);
/// Most gate estimates `Final` carries.
const MAX_FINAL: usize = 32;
/// Bytes of an image part's own head.
const PART_HEAD: usize = 12;
/// Image bytes in a part (the last may carry fewer).
pub const PART_BYTES: usize = MAX_PAYLOAD - PART_HEAD;

/// The robot's vision runs in the upper level (see the module's step 2).
fn upper_sees(s: &Scenario) -> bool {
    s.upper == Upper::Navigation && s.perception.source == PerceptionSource::Vision
}

/// Sends the parts of `img` for which `wanted` holds as the `Image(seq)` parts to `to` (no
/// allocation).
fn send_image(
    ep: &mut Endpoint,
    to: SocketAddr,
    seq: u32,
    img: &Image,
    wanted: impl Fn(usize) -> bool,
) -> Result<(), LinkError> {
    let bytes = img.bytes();
    let count = bytes.len().div_ceil(PART_BYTES) as u32;
    let mut part = [0u8; MAX_PAYLOAD];
    part[0..2].copy_from_slice(&(img.width as u16).to_le_bytes());
    part[2..4].copy_from_slice(&(img.height as u16).to_le_bytes());
    part[8..12].copy_from_slice(&count.to_le_bytes());
    for (k, chunk) in bytes
        .chunks(PART_BYTES)
        .enumerate()
        .filter(|(k, _)| wanted(*k))
    {
        part[4..8].copy_from_slice(&(k as u32).to_le_bytes());
        part[PART_HEAD..PART_HEAD + chunk.len()].copy_from_slice(chunk);
        ep.send_payload_bytes(to, Kind::Image, seq, &part[..PART_HEAD + chunk.len()])?;
    }
    Ok(())
}

/// Part `k` is marked in the bit set `bits` (`Missing`'s payload).
fn marked(bits: &[u8], k: usize) -> bool {
    bits.get(k / 8).is_some_and(|b| b & (1 << (k % 8)) != 0)
}

/// The upper level's side of the camera: the image of the newest step put together from its
/// `Image` parts (buffers allocated once, at the camera's size). Any bytes may be given as a
/// part: what does not fit is refused, never a panic (the fuzz target `frame` checks).
#[derive(Debug)]
pub struct ImageAssembly {
    image: Image,
    seq: u32,
    got: Vec<bool>,
    have: usize,
}

impl ImageAssembly {
    /// An empty assembly for images of `width` x `height` px.
    pub fn new(width: usize, height: usize) -> Self {
        let image = Image::new(width, height);
        let parts = image.bytes().len().div_ceil(PART_BYTES);
        Self {
            image,
            seq: 0,
            got: vec![false; parts],
            have: 0,
        }
    }

    /// Takes the part `p` of step `seq`; `false` when it is not a part of this camera's
    /// images (malformed). Parts of an older step than the newest are ignored.
    pub fn take(&mut self, seq: u32, p: &[u8]) -> bool {
        if p.len() < PART_HEAD {
            return false;
        }
        let u16_at = |i: usize| u16::from_le_bytes([p[i], p[i + 1]]) as usize;
        let u32_at = |i: usize| u32::from_le_bytes([p[i], p[i + 1], p[i + 2], p[i + 3]]) as usize;
        let (w, h, index, count) = (u16_at(0), u16_at(2), u32_at(4), u32_at(8));
        let total = self.image.rgb.len() * 3;
        if (w, h) != (self.image.width, self.image.height)
            || count != self.got.len()
            || index >= count
            || p.len() - PART_HEAD != PART_BYTES.min(total - index * PART_BYTES)
        {
            return false;
        }
        if seq < self.seq {
            return true;
        }
        if seq > self.seq {
            self.seq = seq;
            self.got.fill(false);
            self.have = 0;
        }
        if !self.got[index] {
            let start = index * PART_BYTES;
            self.image.rgb.as_flattened_mut()[start..start + p.len() - PART_HEAD]
                .copy_from_slice(&p[PART_HEAD..]);
            self.got[index] = true;
            self.have += 1;
        }
        true
    }

    /// Every part of step `seq` is here.
    pub fn complete(&self, seq: u32) -> bool {
        self.seq == seq && self.have == self.got.len()
    }

    /// The image put together so far.
    pub fn image(&self) -> &Image {
        &self.image
    }

    /// The parts of step `seq` not here, one bit each, into `bits`; their bytes.
    pub fn missing(&self, seq: u32, bits: &mut [u8; MAX_PAYLOAD]) -> usize {
        let n = self.got.len().div_ceil(8).min(MAX_PAYLOAD);
        bits[..n].fill(0);
        for (k, got) in self.got.iter().enumerate().take(n * 8) {
            if !(*got && self.seq == seq) {
                bits[k / 8] |= 1 << (k % 8);
            }
        }
        n
    }
}

/// `Hello`'s payload.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Hello {
    /// [`PROTOCOL`].
    pub protocol: u32,
    /// SHA-256 of the scenario (its TOML as `Scenario::to_toml` writes it).
    pub scenario: [u8; 32],
}

impl Hello {
    fn of(s: &Scenario) -> Self {
        Self {
            protocol: PROTOCOL,
            scenario: skibot_link::digest(s.to_toml().as_bytes()),
        }
    }
}

/// Errors of the split.
#[derive(Debug, thiserror::Error)]
pub enum SplitError {
    /// The link failed.
    #[error(transparent)]
    Link(#[from] LinkError),
    /// Nobody came.
    #[error("no upper level said hello within {0:.0} s")]
    NoUpper(f64),
    /// Nobody answered.
    #[error("no lower level answered at {addr} within {secs:.0} s")]
    NoLower {
        /// Where.
        addr: SocketAddr,
        /// How long.
        secs: f64,
    },
    /// The other side runs something else.
    #[error("the other level runs {0}: start both with the same scenario file")]
    Mismatch(&'static str),
    /// The lower level went quiet in the middle of a run.
    #[error("the lower level sent nothing for {0:.0} s")]
    LowerSilent(f64),
}

/// Timing of the split (not part of the scenario: how long to wait for a process).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SplitParams {
    /// How long the lower level waits for the upper's hello, and the upper for the lower's.
    pub connect_timeout: Duration,
    /// How long the lower level waits for an answer before going on without one.
    pub answer_timeout: Duration,
    /// How long the upper level waits for the next frame before it gives up.
    pub idle_timeout: Duration,
    /// The lower level never waits for an answer (see the module's step 2).
    pub asynchronous: bool,
}

impl Default for SplitParams {
    fn default() -> Self {
        Self {
            connect_timeout: Duration::from_secs(30),
            answer_timeout: Duration::from_secs(2),
            idle_timeout: Duration::from_secs(30),
            asynchronous: false,
        }
    }
}

/// The lower level's side: the upper level, as it answers over the link.
#[derive(Debug)]
pub struct RemoteUpper {
    ep: Endpoint,
    peer: SocketAddr,
    hello: Hello,
    heading: f64,
    landmarks: Vec<Landmark>,
    params: SplitParams,
    /// Asynchronous: the newest step answered and applied.
    applied: u32,
    /// The robot's vision runs in the upper level.
    sees: bool,
    /// The last `Missing` bit set.
    missing: Box<[u8; MAX_PAYLOAD]>,
    /// Asynchronous with vision: the thread that sends each step's image and input.
    sender: Option<Sender>,
    /// The world's camera, until the sender's thread takes it.
    camera: Option<CameraWorker>,
    /// This step's camera pose and frame seed.
    shot: Option<(Pose, u64)>,
}

/// A step's input for the [`Sender`], with the camera's pose and frame seed to render its
/// image from (none in a camera blackout).
struct Outgoing {
    input: UpperInput,
    shot: Option<(Pose, u64)>,
}

/// Asynchronous with vision: a thread with the world's camera that renders each step's image
/// and sends its parts and then the input, in order, so that the lower level's loop only hands
/// over the camera's pose (rendering and the 97 parts take a few milliseconds).
struct Sender {
    tx: Option<std::sync::mpsc::SyncSender<Outgoing>>,
    thread: Option<std::thread::JoinHandle<LinkCounts>>,
    /// Steps the thread was too far behind to take.
    unsent: u64,
}

impl std::fmt::Debug for Sender {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Sender")
            .field("unsent", &self.unsent)
            .finish()
    }
}

impl Sender {
    fn start(mut ep: Endpoint, peer: SocketAddr, mut camera: CameraWorker) -> Self {
        let (tx, rx) = std::sync::mpsc::sync_channel::<Outgoing>(4);
        let thread = std::thread::spawn(move || {
            while let Ok(Outgoing { mut input, shot }) = rx.recv() {
                match shot {
                    Some((pose, seed)) => {
                        let img = camera.render(pose, seed);
                        let _ = send_image(&mut ep, peer, input.seq, img, |_| true);
                    }
                    None => input.frame = false,
                }
                let _ = ep.send(peer, Kind::Input, input.seq, &input);
            }
            ep.counts
        });
        Self {
            tx: Some(tx),
            thread: Some(thread),
            unsent: 0,
        }
    }

    /// Queues the step's input with the camera's pose `shot`, never waiting.
    fn send(&mut self, input: &UpperInput, shot: Option<(Pose, u64)>) {
        if let Some(tx) = &self.tx {
            let queued = tx.try_send(Outgoing {
                input: *input,
                shot,
            });
            self.unsent += u64::from(queued.is_err());
        }
    }

    /// Sends what is queued and stops; its counts, with the steps it was too far behind to
    /// take.
    fn stop(&mut self) -> LinkCounts {
        self.tx = None;
        let c = self
            .thread
            .take()
            .and_then(|t| t.join().ok())
            .unwrap_or_default();
        LinkCounts {
            unsent: self.unsent,
            ..c
        }
    }
}

impl RemoteUpper {
    /// Binds the lower level's end of the link at `addr` (see [`RemoteUpper::accept`]).
    pub fn bind(addr: SocketAddr, key: Option<Key>) -> Result<Endpoint, SplitError> {
        Ok(Endpoint::bind(addr, key)?)
    }

    /// Waits on `ep` for an upper level running `scenario` to say hello, and answers it.
    pub fn accept(
        mut ep: Endpoint,
        scenario: &Scenario,
        params: SplitParams,
    ) -> Result<Self, SplitError> {
        let hello = Hello::of(scenario);
        let deadline = Instant::now() + params.connect_timeout;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            let Some(r) = ep.recv(left, None)? else {
                return Err(SplitError::NoUpper(params.connect_timeout.as_secs_f64()));
            };
            if r.header.kind != Kind::Hello {
                continue;
            }
            let Ok(theirs) = ep.payload::<Hello>(&r) else {
                continue;
            };
            ep.send(r.from, Kind::Hello, 0, &hello)?;
            if theirs.protocol != PROTOCOL {
                return Err(SplitError::Mismatch("another protocol version"));
            }
            if theirs != hello {
                return Err(SplitError::Mismatch("another scenario"));
            }
            let c = &scenario.course;
            return Ok(Self {
                ep,
                peer: r.from,
                hello,
                heading: c.start_heading_deg.to_radians(),
                landmarks: Vec::new(),
                params,
                applied: 0,
                sees: upper_sees(scenario),
                missing: Box::new([0; MAX_PAYLOAD]),
                sender: None,
                camera: None,
                shot: None,
            });
        }
    }

    /// The answer to step `seq`, waiting at most until `deadline`; `image` goes before the
    /// input each time it is sent.
    fn answer(
        &mut self,
        seq: u32,
        input: &UpperInput,
        image: Option<&Image>,
        deadline: Instant,
    ) -> Option<UpperOutput> {
        loop {
            let now = Instant::now();
            if now >= deadline {
                self.ep.counts.timeouts += 1;
                return None;
            }
            if let Some(img) = image {
                send_image(&mut self.ep, self.peer, seq, img, |_| true).ok()?;
            }
            self.ep.send(self.peer, Kind::Input, seq, input).ok()?;
            let until = (now + RESEND).min(deadline);
            while let Ok(Some(r)) = self.ep.recv(
                until.saturating_duration_since(Instant::now()),
                Some(self.peer),
            ) {
                match r.header.kind {
                    Kind::Output if r.header.seq == seq => {
                        if let Ok(out) = self.ep.payload::<UpperOutput>(&r) {
                            return Some(out);
                        }
                    }
                    // parts of this step's image lost: those again, then the input
                    Kind::Missing if r.header.seq == seq => {
                        let Some(img) = image else { continue };
                        let bits = self.ep.payload_bytes(&r);
                        let n = bits.len().min(MAX_PAYLOAD);
                        self.missing[..n].copy_from_slice(&bits[..n]);
                        let bits = &self.missing[..n];
                        send_image(&mut self.ep, self.peer, seq, img, |k| marked(bits, k)).ok()?;
                        self.ep.send(self.peer, Kind::Input, seq, input).ok()?;
                    }
                    Kind::Output => self.ep.counts.replayed += 1,
                    // a hello again (the answer to it was lost): answer it again
                    Kind::Hello => {
                        let h = self.hello;
                        let _ = self.ep.send(self.peer, Kind::Hello, 0, &h);
                    }
                    _ => {}
                }
            }
        }
    }
}

impl RemoteUpper {
    /// Asynchronous: the newest answer that has come back since the last step (none if none
    /// has), then this step's image and input, sent once (with vision, from a thread of their
    /// own: [`Sender`]).
    fn step_async(&mut self, input: &UpperInput, image: Option<&Image>) -> Option<UpperOutput> {
        let mut newest: Option<(u32, UpperOutput)> = None;
        while let Ok(Some(r)) = self.ep.try_recv(Some(self.peer)) {
            match r.header.kind {
                Kind::Output if r.header.seq > self.applied => {
                    let seq = r.header.seq;
                    if let Ok(out) = self.ep.payload::<UpperOutput>(&r) {
                        if newest.as_ref().is_none_or(|(s, _)| seq > *s) {
                            newest = Some((seq, out));
                        }
                    }
                }
                Kind::Output => self.ep.counts.replayed += 1,
                Kind::Hello => {
                    let h = self.hello;
                    let _ = self.ep.send(self.peer, Kind::Hello, 0, &h);
                }
                _ => {}
            }
        }
        if self.sender.is_none() && self.camera.is_some() {
            if let Ok(ep) = self.ep.try_clone() {
                let camera = self.camera.take();
                self.sender = camera.map(|c| Sender::start(ep, self.peer, c));
            }
        }
        let shot = self.shot.take();
        match self.sender.as_mut() {
            Some(s) => s.send(input, shot),
            None => {
                // no thread: the image made here
                let shot = shot.zip(self.camera.as_mut());
                let image = image.or(shot.map(|((pose, seed), cam)| cam.render(pose, seed)));
                let mut input = *input;
                input.frame = image.is_some();
                if let Some(img) = image {
                    let _ = send_image(&mut self.ep, self.peer, input.seq, img, |_| true);
                }
                let _ = self.ep.send(self.peer, Kind::Input, input.seq, &input);
            }
        }
        let (seq, out) = newest?;
        self.applied = seq;
        self.heading = out.heading;
        Some(out)
    }
}

impl UpperLevel for RemoteUpper {
    fn step(&mut self, input: &UpperInput, image: Option<&Image>) -> Option<UpperOutput> {
        if self.params.asynchronous {
            return self.step_async(input, image);
        }
        let deadline = Instant::now() + self.params.answer_timeout;
        let out = self.answer(input.seq, input, image, deadline)?;
        self.heading = out.heading;
        Some(out)
    }

    fn sees(&self) -> bool {
        self.sees
    }

    fn renders(&self) -> bool {
        self.sees && self.params.asynchronous
    }

    fn attach_camera(&mut self, camera: CameraWorker) {
        self.camera = Some(camera);
    }

    fn shoot(&mut self, pose: Pose, seed: u64) {
        self.shot = Some((pose, seed));
    }

    fn heading(&self) -> f64 {
        self.heading
    }

    fn landmarks(&self) -> &[Landmark] {
        &self.landmarks
    }

    fn finish(&mut self) {
        if let Some(s) = self.sender.as_mut() {
            let c = s.stop();
            let e = &mut self.ep.counts;
            e.sent += c.sent;
            e.unsent += c.unsent;
        }
        let deadline = Instant::now() + Duration::from_secs(1);
        while Instant::now() < deadline {
            if self.ep.send(self.peer, Kind::Bye, 0, &()).is_err() {
                return;
            }
            let until = Instant::now() + RESEND;
            while let Ok(Some(r)) = self.ep.recv(
                until.saturating_duration_since(Instant::now()),
                Some(self.peer),
            ) {
                if r.header.kind == Kind::Final {
                    if let Ok(l) = self.ep.payload::<Vec<Landmark>>(&r) {
                        self.landmarks = l;
                        return;
                    }
                }
            }
        }
    }

    fn link(&self) -> Option<LinkCounts> {
        Some(self.ep.counts)
    }
}

/// What the upper level did over a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct ServeReport {
    /// Steps it made.
    pub steps: u64,
    /// Inputs answered from the cache (the lower level sent again).
    pub repeated: u64,
    /// Camera images put together and perceived here (vision in the upper level).
    pub frames: u64,
    /// Inputs whose image had lost parts, asked for again.
    pub missing: u64,
    /// The link's counts.
    pub link: LinkCounts,
}

/// The upper level's side: connects to the lower level at `lower`, then answers its inputs
/// with the scenario's upper level until `Bye`.
pub fn serve(
    lower: SocketAddr,
    key: Option<Key>,
    scenario: &Scenario,
    params: SplitParams,
) -> Result<ServeReport, SplitError> {
    let local: SocketAddr = if lower.ip().is_loopback() {
        ([127, 0, 0, 1], 0).into()
    } else if lower.is_ipv4() {
        ([0, 0, 0, 0], 0).into()
    } else {
        (std::net::Ipv6Addr::UNSPECIFIED, 0).into()
    };
    let mut ep = Endpoint::bind(local, key)?;
    let hello = Hello::of(scenario);
    // 1. hello until the lower level answers
    let deadline = Instant::now() + params.connect_timeout;
    loop {
        if Instant::now() >= deadline {
            return Err(SplitError::NoLower {
                addr: lower,
                secs: params.connect_timeout.as_secs_f64(),
            });
        }
        ep.send(lower, Kind::Hello, 0, &hello)?;
        if let Some(r) = ep.recv(RESEND * 4, Some(lower))? {
            if r.header.kind == Kind::Hello {
                match ep.payload::<Hello>(&r) {
                    Ok(h) if h == hello => break,
                    Ok(_) => return Err(SplitError::Mismatch("another scenario")),
                    Err(_) => {}
                }
            }
        }
    }
    // 2. answer each step once, the same answer to a repeated input
    let model = skibot_model::RobotModel::new(&scenario.robot, &scenario.ski, &scenario.motor);
    let mut upper = LocalUpper::new(scenario, &model);
    // the robot's vision, with the camera's image put together from its parts
    let cam = &scenario.camera;
    let mut vision = upper_sees(scenario).then(|| {
        let assembly = ImageAssembly::new(cam.width, cam.height);
        let perceiver = crate::vision::Vision::perceiver(scenario, &assembly.image);
        (assembly, perceiver)
    });
    let mut last: Option<(u32, UpperOutput)> = None;
    let (mut steps, mut repeated, mut frames, mut missing) = (0, 0, 0, 0);
    let mut bits = Box::new([0u8; MAX_PAYLOAD]);
    loop {
        let Some(r) = ep.recv(params.idle_timeout, Some(lower))? else {
            return Err(SplitError::LowerSilent(params.idle_timeout.as_secs_f64()));
        };
        match r.header.kind {
            Kind::Input => {
                let seq = r.header.seq;
                match last {
                    Some((s, out)) if s == seq => {
                        repeated += 1;
                        ep.send(lower, Kind::Output, seq, &out)?;
                    }
                    Some((s, _)) if seq < s => ep.counts.replayed += 1,
                    _ => {
                        let Ok(mut input) = ep.payload::<UpperInput>(&r) else {
                            continue;
                        };
                        if input.seq != seq {
                            ep.counts.malformed += 1;
                            continue;
                        }
                        if let Some((assembly, perceiver)) = vision.as_mut() {
                            // an image not whole yet: ask for the parts it lacks
                            if input.frame && !assembly.complete(seq) {
                                missing += 1;
                                let n = assembly.missing(seq, &mut bits);
                                ep.send_payload_bytes(lower, Kind::Missing, seq, &bits[..n])?;
                                continue;
                            }
                            frames += u64::from(input.frame);
                            input.perception = perceiver.perceive(&PerceptionInput {
                                t: input.t,
                                lower: &input.lower,
                                heading: upper.heading(),
                                gps_speed: input.gps_speed,
                                image: input.frame.then_some(assembly.image()),
                                world_pose: [0.0; 3],
                            });
                        }
                        let Some(out) = upper.step(&input, None) else {
                            continue;
                        };
                        steps += 1;
                        last = Some((seq, out));
                        ep.send(lower, Kind::Output, seq, &out)?;
                    }
                }
            }
            Kind::Image => {
                let ok = match vision.as_mut() {
                    Some((assembly, _)) => assembly.take(r.header.seq, ep.payload_bytes(&r)),
                    None => false,
                };
                if !ok {
                    ep.counts.received -= 1;
                    ep.counts.malformed += 1;
                }
            }
            Kind::Bye => {
                let l = upper.landmarks();
                let l = l[..l.len().min(MAX_FINAL)].to_vec();
                // said a few times: a lost Final only loses the figure's estimates
                for _ in 0..3 {
                    ep.send(lower, Kind::Final, 0, &l)?;
                }
                return Ok(ServeReport {
                    steps,
                    repeated,
                    frames,
                    missing,
                    link: ep.counts,
                });
            }
            _ => {}
        }
    }
}
