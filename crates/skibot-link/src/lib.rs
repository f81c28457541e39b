//! The link between the paper's two levels (section 2: the upper level, navigation and vision,
//! and the lower level, stability and joints, on two computers linked by Ethernet/UDP).
//!
//! A frame is a fixed header, a [postcard](https://docs.rs/postcard) payload and, when the link
//! has a key, an HMAC-SHA256 tag over both:
//!
//! | bytes | field |
//! |---|---|
//! | 0-3 | magic `SKBT` |
//! | 4 | version ([`VERSION`]) |
//! | 5 | kind ([`Kind`]) |
//! | 6-7 | flags (bit 0: authenticated), little-endian |
//! | 8-11 | sequence number, little-endian |
//! | 12-15 | payload length, little-endian |
//! | 16.. | payload |
//! | last 32 | HMAC-SHA256 of everything before, with the link's key (when bit 0 is set) |
//!
//! A frame is at most [`MAX_FRAME`] bytes. Decoding checks, in order: size, magic, version, kind,
//! length, authentication, payload; each failure is a [`Rejected`] reason, and an
//! [`Endpoint`] counts them ([`LinkCounts`]) and drops the frame. Without a key an endpoint binds
//! only to a loopback address.

use std::net::{SocketAddr, UdpSocket};
use std::path::Path;
use std::time::{Duration, Instant};

use hmac::{Hmac, Mac};
use serde::{de::DeserializeOwned, Deserialize, Serialize};
use sha2::Sha256;

/// The frames' magic bytes.
pub const MAGIC: [u8; 4] = *b"SKBT";
/// The frame format's version.
pub const VERSION: u8 = 1;
/// Header length, bytes.
pub const HEADER_LEN: usize = 16;
/// Authentication tag length, bytes.
pub const TAG_LEN: usize = 32;
/// Largest frame, bytes.
pub const MAX_FRAME: usize = 2048;
/// Largest payload, bytes.
pub const MAX_PAYLOAD: usize = MAX_FRAME - HEADER_LEN - TAG_LEN;
/// The receive buffer an endpoint asks the system for, bytes (a few camera images' parts).
pub const RECV_BUFFER: usize = 1 << 21;
/// Shortest key, bytes.
pub const MIN_KEY: usize = 16;
const AUTHENTICATED: u16 = 1;

/// What a frame carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum Kind {
    /// The upper level announces itself (payload: what it runs).
    Hello = 1,
    /// The lower level's report for one upper step.
    Input = 2,
    /// The upper level's answer to one input.
    Output = 3,
    /// The run is over.
    Bye = 4,
    /// The upper level's last words after `Bye` (payload: what it estimated).
    Final = 5,
    /// A part of the camera's image for one upper step (a raw payload, not postcard: the
    /// layout is the sender's, see skibot-sim's `split`).
    Image = 6,
    /// The parts of an image that did not arrive (a raw payload: one bit per part).
    Missing = 7,
}

impl Kind {
    fn from_u8(v: u8) -> Option<Self> {
        Some(match v {
            1 => Kind::Hello,
            2 => Kind::Input,
            3 => Kind::Output,
            4 => Kind::Bye,
            5 => Kind::Final,
            6 => Kind::Image,
            7 => Kind::Missing,
            _ => return None,
        })
    }
}

/// Why a frame was dropped.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum Rejected {
    /// Larger than [`MAX_FRAME`].
    #[error("frame of {0} bytes is larger than {MAX_FRAME}")]
    Oversized(usize),
    /// Shorter than its header, or its length field.
    #[error("frame truncated")]
    Truncated,
    /// Not a skibot frame.
    #[error("not a skibot frame (bad magic)")]
    Magic,
    /// Another version of the format.
    #[error("frame version {0}, expected {VERSION}")]
    Version(u8),
    /// Unknown kind.
    #[error("unknown frame kind {0}")]
    Kind(u8),
    /// The length field disagrees with the frame's size.
    #[error("length field disagrees with the frame's size")]
    Length,
    /// Not authenticated where the link has a key, or authenticated where it has none.
    #[error("frame not authenticated as the link requires")]
    Unauthenticated,
    /// The tag does not match: forged or corrupted.
    #[error("authentication tag does not match")]
    Forged,
    /// The payload does not decode.
    #[error("payload does not decode: {0}")]
    Payload(String),
}

/// Errors of the link.
#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    /// A socket operation failed.
    #[error("{what}: {source}")]
    Io {
        /// What was being done.
        what: String,
        /// The error.
        source: std::io::Error,
    },
    /// The address is not a socket address.
    #[error("`{0}` is not an address (give IP:PORT, e.g. 127.0.0.1:47000)")]
    Address(String),
    /// A key is needed to bind there.
    #[error("refusing to bind to {0} without a key (link.key_file): an unauthenticated link binds to loopback only")]
    NotLoopback(SocketAddr),
    /// The key file is unusable.
    #[error("link.key_file `{path}`: {why}")]
    Key {
        /// The file.
        path: String,
        /// Why.
        why: String,
    },
    /// A payload too large to send.
    #[error("payload of {0} bytes is larger than {MAX_PAYLOAD}")]
    TooLarge(usize),
    /// Encoding failed.
    #[error("encoding a payload: {0}")]
    Encode(String),
    /// A received payload failed to decode.
    #[error("{0}")]
    Rejected(Rejected),
}

/// A shared secret for HMAC-SHA256.
#[derive(Clone)]
pub struct Key(Vec<u8>);

impl std::fmt::Debug for Key {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Key({} bytes)", self.0.len())
    }
}

impl Key {
    /// A key from bytes (at least [`MIN_KEY`]).
    pub fn new(bytes: &[u8]) -> Option<Self> {
        (bytes.len() >= MIN_KEY).then(|| Self(bytes.to_vec()))
    }

    /// The key in a file: its bytes, without trailing white space; at least [`MIN_KEY`] bytes.
    pub fn from_file(path: &Path) -> Result<Self, LinkError> {
        let err = |why: String| LinkError::Key {
            path: path.display().to_string(),
            why,
        };
        let meta = std::fs::metadata(path).map_err(|e| err(e.to_string()))?;
        if meta.len() > 4096 {
            return Err(err(format!("{} bytes; a key is at most 4096", meta.len())));
        }
        let bytes = skibot_check::read_bounded(path, 4096).map_err(|e| err(e.to_string()))?;
        let end = bytes
            .iter()
            .rposition(|b| !b.is_ascii_whitespace())
            .map_or(0, |i| i + 1);
        Self::new(&bytes[..end])
            .ok_or_else(|| err(format!("{end} bytes; a key has at least {MIN_KEY}")))
    }

    fn mac(&self) -> Hmac<Sha256> {
        // HMAC takes keys of any length
        <Hmac<Sha256> as Mac>::new_from_slice(&self.0).unwrap_or_else(|_| unreachable!())
    }
}

/// A decoded header, with where its payload is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Header {
    /// What the frame carries.
    pub kind: Kind,
    /// Sequence number.
    pub seq: u32,
    /// Payload bytes, from [`HEADER_LEN`].
    pub len: usize,
}

/// Writes a frame into `out`, returning its length.
pub fn encode<T: Serialize>(
    key: Option<&Key>,
    kind: Kind,
    seq: u32,
    payload: &T,
    out: &mut [u8; MAX_FRAME],
) -> Result<usize, LinkError> {
    let body = &mut out[HEADER_LEN..MAX_FRAME - TAG_LEN];
    let len = match postcard::to_slice(payload, body) {
        Ok(b) => b.len(),
        Err(postcard::Error::SerializeBufferFull) => {
            let n = postcard::to_stdvec(payload).map_or(usize::MAX, |v| v.len());
            return Err(LinkError::TooLarge(n));
        }
        Err(e) => return Err(LinkError::Encode(e.to_string())),
    };
    Ok(seal(key, kind, seq, len, out))
}

/// Writes a frame with the raw `payload` (at most [`MAX_PAYLOAD`] bytes) into `out`, returning
/// its length.
pub fn encode_raw(
    key: Option<&Key>,
    kind: Kind,
    seq: u32,
    payload: &[u8],
    out: &mut [u8; MAX_FRAME],
) -> Result<usize, LinkError> {
    if payload.len() > MAX_PAYLOAD {
        return Err(LinkError::TooLarge(payload.len()));
    }
    out[HEADER_LEN..HEADER_LEN + payload.len()].copy_from_slice(payload);
    Ok(seal(key, kind, seq, payload.len(), out))
}

/// The header and tag around a payload of `len` bytes already in place.
fn seal(key: Option<&Key>, kind: Kind, seq: u32, len: usize, out: &mut [u8; MAX_FRAME]) -> usize {
    out[0..4].copy_from_slice(&MAGIC);
    out[4] = VERSION;
    out[5] = kind as u8;
    let flags: u16 = if key.is_some() { AUTHENTICATED } else { 0 };
    out[6..8].copy_from_slice(&flags.to_le_bytes());
    out[8..12].copy_from_slice(&seq.to_le_bytes());
    out[12..16].copy_from_slice(&(len as u32).to_le_bytes());
    let end = HEADER_LEN + len;
    match key {
        Some(k) => {
            let mut mac = k.mac();
            mac.update(&out[..end]);
            out[end..end + TAG_LEN].copy_from_slice(&mac.finalize().into_bytes());
            end + TAG_LEN
        }
        None => end,
    }
}

/// Checks a received frame (size, magic, version, kind, length, authentication) and returns
/// its header; the payload is `bytes[HEADER_LEN..HEADER_LEN + len]`.
pub fn decode_header(key: Option<&Key>, bytes: &[u8]) -> Result<Header, Rejected> {
    if bytes.len() > MAX_FRAME {
        return Err(Rejected::Oversized(bytes.len()));
    }
    if bytes.len() < HEADER_LEN {
        return Err(Rejected::Truncated);
    }
    if bytes[0..4] != MAGIC {
        return Err(Rejected::Magic);
    }
    if bytes[4] != VERSION {
        return Err(Rejected::Version(bytes[4]));
    }
    let kind = Kind::from_u8(bytes[5]).ok_or(Rejected::Kind(bytes[5]))?;
    let flags = u16::from_le_bytes([bytes[6], bytes[7]]);
    let seq = u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]);
    let len = u32::from_le_bytes([bytes[12], bytes[13], bytes[14], bytes[15]]) as usize;
    let authenticated = flags & AUTHENTICATED != 0;
    if authenticated != key.is_some() || flags & !AUTHENTICATED != 0 {
        return Err(Rejected::Unauthenticated);
    }
    let tag = if authenticated { TAG_LEN } else { 0 };
    let Some(end) = HEADER_LEN.checked_add(len) else {
        return Err(Rejected::Length);
    };
    if end.checked_add(tag) != Some(bytes.len()) {
        return Err(if end + tag > bytes.len() && len <= MAX_PAYLOAD {
            Rejected::Truncated
        } else {
            Rejected::Length
        });
    }
    if let Some(k) = key {
        let mut mac = k.mac();
        mac.update(&bytes[..end]);
        mac.verify_slice(&bytes[end..])
            .map_err(|_| Rejected::Forged)?;
    }
    Ok(Header { kind, seq, len })
}

/// SHA-256 of `bytes` (both levels compare their scenarios' digests before a run).
pub fn digest(bytes: &[u8]) -> [u8; 32] {
    use sha2::Digest;
    Sha256::digest(bytes).into()
}

/// Decodes a payload (the whole of it must be used).
pub fn decode_payload<T: DeserializeOwned>(payload: &[u8]) -> Result<T, Rejected> {
    match postcard::take_from_bytes::<T>(payload) {
        Ok((v, [])) => Ok(v),
        Ok(_) => Err(Rejected::Payload("bytes left over".into())),
        Err(e) => Err(Rejected::Payload(e.to_string())),
    }
}

/// What an endpoint sent, received and dropped (the summary's `link.udp` section).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct LinkCounts {
    /// Frames sent.
    pub sent: u64,
    /// Frames accepted.
    pub received: u64,
    /// Dropped: larger than a frame may be.
    pub oversized: u64,
    /// Dropped: not a well-formed frame of this version.
    pub malformed: u64,
    /// Dropped: not authenticated as the link requires, or with a tag that does not match.
    pub forged: u64,
    /// Dropped: well-formed and authenticated, but from an address other than the peer's.
    pub stranger: u64,
    /// Dropped: a sequence number already seen or older (replays, stale answers).
    pub replayed: u64,
    /// Waits for an answer that timed out.
    pub timeouts: u64,
    /// Steps an asynchronous sender was too far behind to send (their inputs never left).
    #[serde(default)]
    pub unsent: u64,
}

/// What one read of the socket gave.
enum Read {
    /// A frame that passed.
    Frame(Received),
    /// A datagram that did not (counted).
    Dropped,
    /// None came.
    Nothing,
}

/// A received frame: its sender and header; the payload stays in the endpoint's buffer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Received {
    /// The sender.
    pub from: SocketAddr,
    /// The header.
    pub header: Header,
}

/// A UDP endpoint of the link: one socket, the key, the counts.
#[derive(Debug)]
pub struct Endpoint {
    socket: UdpSocket,
    key: Option<Key>,
    buf: Box<[u8; MAX_FRAME + 1]>,
    out: Box<[u8; MAX_FRAME]>,
    /// What went through.
    pub counts: LinkCounts,
}

/// Parses `IP:PORT`.
pub fn parse_addr(addr: &str) -> Result<SocketAddr, LinkError> {
    addr.parse()
        .map_err(|_| LinkError::Address(addr.to_string()))
}

impl Endpoint {
    /// Binds to `addr` (`IP:PORT`; port 0 picks one). Without a key only a loopback address
    /// is allowed.
    pub fn bind(addr: SocketAddr, key: Option<Key>) -> Result<Self, LinkError> {
        if key.is_none() && !addr.ip().is_loopback() {
            return Err(LinkError::NotLoopback(addr));
        }
        let socket = UdpSocket::bind(addr).map_err(|source| LinkError::Io {
            what: format!("binding {addr}"),
            source,
        })?;
        // room for a camera image's parts in a burst (the system may grant less)
        let _ = socket2::SockRef::from(&socket).set_recv_buffer_size(RECV_BUFFER);
        Ok(Self {
            socket,
            key,
            buf: Box::new([0; MAX_FRAME + 1]),
            out: Box::new([0; MAX_FRAME]),
            counts: LinkCounts::default(),
        })
    }

    /// A second endpoint on the same socket (the same address and key; counts of its own),
    /// for another thread to send from.
    pub fn try_clone(&self) -> Result<Self, LinkError> {
        let socket = self.socket.try_clone().map_err(|source| LinkError::Io {
            what: "cloning the socket".into(),
            source,
        })?;
        Ok(Self {
            socket,
            key: self.key.clone(),
            buf: Box::new([0; MAX_FRAME + 1]),
            out: Box::new([0; MAX_FRAME]),
            counts: LinkCounts::default(),
        })
    }

    /// The bound address.
    pub fn local_addr(&self) -> Result<SocketAddr, LinkError> {
        self.socket.local_addr().map_err(|source| LinkError::Io {
            what: "reading the bound address".into(),
            source,
        })
    }

    /// Sends one frame to `to`.
    pub fn send<T: Serialize>(
        &mut self,
        to: SocketAddr,
        kind: Kind,
        seq: u32,
        payload: &T,
    ) -> Result<(), LinkError> {
        let n = encode(self.key.as_ref(), kind, seq, payload, &mut self.out)?;
        self.send_bytes(to, n)
    }

    /// Sends one frame with a raw payload (at most [`MAX_PAYLOAD`] bytes) to `to`.
    pub fn send_payload_bytes(
        &mut self,
        to: SocketAddr,
        kind: Kind,
        seq: u32,
        payload: &[u8],
    ) -> Result<(), LinkError> {
        let n = encode_raw(self.key.as_ref(), kind, seq, payload, &mut self.out)?;
        self.send_bytes(to, n)
    }

    fn send_bytes(&mut self, to: SocketAddr, n: usize) -> Result<(), LinkError> {
        // another thread's endpoint on the same socket may have switched it to non-blocking
        // for a moment (`try_recv`): a full send buffer then says so instead of waiting, and
        // the send is tried again as a blocking one would have waited (for a second at most)
        let deadline = Instant::now() + Duration::from_secs(1);
        loop {
            match self.socket.send_to(&self.out[..n], to) {
                Ok(_) => break,
                Err(e)
                    if e.kind() == std::io::ErrorKind::WouldBlock && Instant::now() < deadline =>
                {
                    std::thread::sleep(Duration::from_micros(50));
                }
                Err(source) => {
                    return Err(LinkError::Io {
                        what: format!("sending to {to}"),
                        source,
                    })
                }
            }
        }
        self.counts.sent += 1;
        Ok(())
    }

    /// Sends raw bytes (for tests that forge frames).
    pub fn send_raw(&mut self, to: SocketAddr, bytes: &[u8]) -> Result<(), LinkError> {
        self.socket
            .send_to(bytes, to)
            .map_err(|source| LinkError::Io {
                what: format!("sending to {to}"),
                source,
            })?;
        Ok(())
    }

    /// The next well-formed, authenticated frame within `timeout` (from `peer` only, when
    /// given); frames that fail are counted and dropped. `None` when the time is up.
    pub fn recv(
        &mut self,
        timeout: Duration,
        peer: Option<SocketAddr>,
    ) -> Result<Option<Received>, LinkError> {
        let deadline = Instant::now() + timeout;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Ok(None);
            }
            self.socket
                .set_read_timeout(Some(left))
                .map_err(|source| LinkError::Io {
                    what: "setting the read timeout".into(),
                    source,
                })?;
            match self.read_one(peer)? {
                Read::Frame(r) => return Ok(Some(r)),
                Read::Dropped => continue,
                Read::Nothing => return Ok(None),
            }
        }
    }

    /// The next well-formed, authenticated frame that has already arrived (from `peer` only,
    /// when given), without waiting; `None` when there is none.
    pub fn try_recv(&mut self, peer: Option<SocketAddr>) -> Result<Option<Received>, LinkError> {
        let mode = |s: &UdpSocket, on: bool| {
            s.set_nonblocking(on).map_err(|source| LinkError::Io {
                what: "switching the socket's blocking mode".into(),
                source,
            })
        };
        mode(&self.socket, true)?;
        let r = loop {
            match self.read_one(peer) {
                Ok(Read::Frame(r)) => break Ok(Some(r)),
                Ok(Read::Dropped) => continue,
                Ok(Read::Nothing) => break Ok(None),
                Err(e) => break Err(e),
            }
        };
        mode(&self.socket, false)?;
        r
    }

    /// One datagram as the socket's mode reads it: checked (a forged one may claim the peer's
    /// address), then its sender.
    fn read_one(&mut self, peer: Option<SocketAddr>) -> Result<Read, LinkError> {
        let (n, from) = match self.socket.recv_from(&mut self.buf[..]) {
            Ok(v) => v,
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) =>
            {
                return Ok(Read::Nothing)
            }
            // a peer's port closed (ICMP on some systems): keep listening
            Err(e) if e.kind() == std::io::ErrorKind::ConnectionRefused => {
                return Ok(Read::Dropped)
            }
            Err(source) => {
                return Err(LinkError::Io {
                    what: "receiving".into(),
                    source,
                })
            }
        };
        Ok(match decode_header(self.key.as_ref(), &self.buf[..n]) {
            Ok(_) if peer.is_some_and(|p| p != from) => {
                self.counts.stranger += 1;
                Read::Dropped
            }
            Ok(header) => {
                self.counts.received += 1;
                Read::Frame(Received { from, header })
            }
            Err(r) => {
                self.count(&r);
                Read::Dropped
            }
        })
    }

    /// Counts a dropped frame under its reason.
    pub fn count(&mut self, r: &Rejected) {
        match r {
            Rejected::Oversized(_) => self.counts.oversized += 1,
            Rejected::Unauthenticated | Rejected::Forged => self.counts.forged += 1,
            _ => self.counts.malformed += 1,
        }
    }

    /// The raw payload of the last received frame `r`.
    pub fn payload_bytes(&self, r: &Received) -> &[u8] {
        &self.buf[HEADER_LEN..HEADER_LEN + r.header.len]
    }

    /// The payload of the last received frame.
    pub fn payload<T: DeserializeOwned>(&mut self, r: &Received) -> Result<T, Rejected> {
        let p = &self.buf[HEADER_LEN..HEADER_LEN + r.header.len];
        let v = decode_payload(p);
        if let Err(e) = &v {
            self.counts.received -= 1;
            let e = e.clone();
            self.count(&e);
        }
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, PartialEq, Serialize, Deserialize)]
    struct P {
        a: f64,
        b: [u32; 3],
    }

    fn key() -> Key {
        Key::new(b"0123456789abcdef-test").unwrap()
    }

    #[test]
    fn frames_round_trip_with_and_without_a_key() {
        let p = P {
            a: -1.25e-300,
            b: [1, 2, u32::MAX],
        };
        for k in [None, Some(key())] {
            let mut out = [0u8; MAX_FRAME];
            let n = encode(k.as_ref(), Kind::Input, 7, &p, &mut out).unwrap();
            let h = decode_header(k.as_ref(), &out[..n]).unwrap();
            assert_eq!((h.kind, h.seq), (Kind::Input, 7));
            let back: P = decode_payload(&out[HEADER_LEN..HEADER_LEN + h.len]).unwrap();
            assert_eq!(back, p);
        }
    }

    #[test]
    fn bad_frames_are_rejected_with_their_reason() {
        let p = P { a: 1.0, b: [0; 3] };
        let k = key();
        let mut out = [0u8; MAX_FRAME];
        let n = encode(Some(&k), Kind::Output, 3, &p, &mut out).unwrap();
        let good = out[..n].to_vec();
        // a flipped payload bit: forged
        let mut f = good.clone();
        f[HEADER_LEN] ^= 1;
        assert_eq!(decode_header(Some(&k), &f), Err(Rejected::Forged));
        // another key: forged
        let other = Key::new(b"another key, also long").unwrap();
        assert_eq!(decode_header(Some(&other), &good), Err(Rejected::Forged));
        // no key where one is required, and the reverse
        assert_eq!(decode_header(None, &good), Err(Rejected::Unauthenticated));
        let n2 = encode(None, Kind::Output, 3, &p, &mut out).unwrap();
        assert_eq!(
            decode_header(Some(&k), &out[..n2]),
            Err(Rejected::Unauthenticated)
        );
        // cut short, too long, wrong magic, version, kind
        assert_eq!(
            decode_header(Some(&k), &good[..10]),
            Err(Rejected::Truncated)
        );
        assert_eq!(
            decode_header(Some(&k), &good[..good.len() - 1]),
            Err(Rejected::Truncated)
        );
        let mut long = good.clone();
        long.push(0);
        assert_eq!(decode_header(Some(&k), &long), Err(Rejected::Length));
        assert_eq!(
            decode_header(Some(&k), &vec![0u8; MAX_FRAME + 1]),
            Err(Rejected::Oversized(MAX_FRAME + 1))
        );
        let mut m = good.clone();
        m[0] = b'X';
        assert_eq!(decode_header(Some(&k), &m), Err(Rejected::Magic));
        let mut v = good.clone();
        v[4] = 9;
        assert_eq!(decode_header(Some(&k), &v), Err(Rejected::Version(9)));
        let mut kd = good.clone();
        kd[5] = 77;
        assert_eq!(decode_header(Some(&k), &kd), Err(Rejected::Kind(77)));
        // a length field near u32::MAX does not overflow
        let mut l = good;
        l[12..16].copy_from_slice(&u32::MAX.to_le_bytes());
        assert!(decode_header(Some(&k), &l).is_err());
        // a payload of another type
        assert!(decode_payload::<P>(&[1, 2]).is_err());
    }

    #[test]
    fn payloads_too_large_are_refused_before_sending() {
        let big = vec![7u8; MAX_PAYLOAD + 1];
        let mut out = [0u8; MAX_FRAME];
        assert!(matches!(
            encode(None, Kind::Final, 1, &big, &mut out),
            Err(LinkError::TooLarge(_))
        ));
        assert!(matches!(
            encode_raw(None, Kind::Image, 1, &big, &mut out),
            Err(LinkError::TooLarge(n)) if n == MAX_PAYLOAD + 1
        ));
    }

    #[test]
    fn raw_payloads_round_trip_and_are_authenticated() {
        let bytes: Vec<u8> = (0..MAX_PAYLOAD).map(|i| (i * 7 % 251) as u8).collect();
        let k = key();
        let mut a = Endpoint::bind(parse_addr("127.0.0.1:0").unwrap(), Some(k.clone())).unwrap();
        let mut b = Endpoint::bind(parse_addr("127.0.0.1:0").unwrap(), Some(k.clone())).unwrap();
        let to = b.local_addr().unwrap();
        a.send_payload_bytes(to, Kind::Image, 9, &bytes).unwrap();
        let r = b.recv(Duration::from_secs(2), None).unwrap().unwrap();
        assert_eq!((r.header.kind, r.header.seq), (Kind::Image, 9));
        assert_eq!(b.payload_bytes(&r), &bytes[..]);
        // a flipped pixel byte is forged
        let mut out = [0u8; MAX_FRAME];
        let n = encode_raw(Some(&k), Kind::Image, 9, &bytes, &mut out).unwrap();
        assert_eq!(n, MAX_FRAME);
        out[HEADER_LEN + 100] ^= 4;
        assert_eq!(decode_header(Some(&k), &out[..n]), Err(Rejected::Forged));
    }

    #[test]
    fn without_a_key_only_loopback_binds() {
        let any = parse_addr("0.0.0.0:0").unwrap();
        assert!(matches!(
            Endpoint::bind(any, None),
            Err(LinkError::NotLoopback(_))
        ));
        assert!(Endpoint::bind(parse_addr("127.0.0.1:0").unwrap(), None).is_ok());
        assert!(parse_addr("localhost").is_err());
    }

    #[test]
    fn an_endpoint_counts_what_it_drops() {
        let k = key();
        let mut a = Endpoint::bind(parse_addr("127.0.0.1:0").unwrap(), Some(k.clone())).unwrap();
        let mut b = Endpoint::bind(parse_addr("127.0.0.1:0").unwrap(), Some(k)).unwrap();
        let to = b.local_addr().unwrap();
        a.send_raw(to, b"garbage").unwrap();
        a.send_raw(to, &vec![0u8; MAX_FRAME + 10]).unwrap();
        let mut out = [0u8; MAX_FRAME];
        let n = encode(None, Kind::Input, 1, &1u32, &mut out).unwrap();
        a.send_raw(to, &out[..n]).unwrap();
        a.send(to, Kind::Input, 2, &5u32).unwrap();
        let r = b.recv(Duration::from_secs(2), None).unwrap().unwrap();
        assert_eq!(r.header.seq, 2);
        assert_eq!(b.payload::<u32>(&r).unwrap(), 5);
        assert_eq!(b.counts.malformed, 1);
        assert_eq!(b.counts.oversized, 1);
        assert_eq!(b.counts.forged, 1);
        assert_eq!(b.counts.received, 1);
        assert!(b.recv(Duration::from_millis(20), None).unwrap().is_none());
    }

    #[test]
    fn a_key_file_is_read_and_checked() {
        let dir = std::env::temp_dir().join(format!("skibot-link-key-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let good = dir.join("good");
        std::fs::write(&good, "a secret of enough bytes\n").unwrap();
        assert!(Key::from_file(&good).is_ok());
        let short = dir.join("short");
        std::fs::write(&short, "short\n").unwrap();
        let e = Key::from_file(&short).unwrap_err().to_string();
        assert!(
            e.contains("link.key_file") && e.contains("at least 16"),
            "{e}"
        );
        assert!(Key::from_file(&dir.join("missing")).is_err());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
