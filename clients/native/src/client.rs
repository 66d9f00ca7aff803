//! The safe Rust client under the C ABI: a Zenoh session that watches the bridges' liveliness
//! tokens, pose subscribers that keep the latest frame and a bounded queue, and the status query.
//!
//! Key expressions (bridge/keys.py): poses on `handtrack/v1/poses/<source_id>`, the status
//! queryable on `handtrack/v1/status/<bridge_id>`, liveliness tokens on
//! `handtrack/v1/alive/bridge/<bridge_id>`. Tokens of other versions (`handtrack/v2/...`) are
//! watched too, so that a newer bridge shows up as incompatible rather than absent.

use std::collections::{HashSet, VecDeque};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use zenoh::sample::{Sample, SampleKind};
use zenoh::{Config, Session, Wait};

use crate::convert::{decode_bridge_status, decode_pose_frame, DecodeError};
use crate::types::*;

/// Prefix of every key of this wire version.
pub const KEY_PREFIX: &str = "handtrack/v1";
/// Liveliness tokens of bridges of every wire version.
pub const ALIVE_ANY_VERSION: &str = "handtrack/*/alive/bridge/*";

/// A failure with its C code and a message that names the bad value.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Error {
    pub code: hb_result,
    pub message: String,
}

impl Error {
    pub fn new(code: hb_result, message: impl Into<String>) -> Self {
        Error {
            code,
            message: message.into(),
        }
    }
}

impl std::fmt::Display for Error {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for Error {}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

fn unix_now_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0)
}

/// The Zenoh configuration for `endpoint`: a peer that connects there (retrying forever, at most
/// one second apart), listens nowhere and does no multicast or gossip scouting.
pub fn endpoint_config(endpoint: &str) -> Result<Config, Error> {
    let bad = |e: zenoh::Error| {
        Error::new(
            hb_result::HB_ERR_INVALID_ARGUMENT,
            format!("bad endpoint {endpoint:?}: {e}"),
        )
    };
    let mut config = Config::default();
    let endpoint_json = format!("[{}]", serde_json_string(endpoint));
    config.insert_json5("mode", "\"peer\"").map_err(bad)?;
    config
        .insert_json5("connect/endpoints", &endpoint_json)
        .map_err(bad)?;
    config.insert_json5("listen/endpoints", "[]").map_err(bad)?;
    config
        .insert_json5("scouting/multicast/enabled", "false")
        .map_err(bad)?;
    config
        .insert_json5("scouting/gossip/enabled", "false")
        .map_err(bad)?;
    config
        .insert_json5(
            "connect/retry",
            r#"{"period_init_ms": 250, "period_max_ms": 1000, "period_increase_factor": 2}"#,
        )
        .map_err(bad)?;
    Ok(config)
}

fn serde_json_string(text: &str) -> String {
    let mut out = String::from("\"");
    for c in text.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            c if (c as u32) < 0x20 => out.push_str(&format!("\\u{:04x}", c as u32)),
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

#[derive(Default)]
struct Bridges {
    compatible: HashSet<String>,
    other_version: HashSet<String>,
    ever_connected: bool,
}

/// What every handle of one session shares: the bridges seen alive and the schema verdict.
#[derive(Default)]
struct Link {
    bridges: Mutex<Bridges>,
    last_frame_incompatible: AtomicBool,
    closed: AtomicBool,
}

impl Link {
    fn state(&self) -> hb_connection_state {
        use hb_connection_state::*;
        if self.closed.load(Ordering::Acquire) {
            return HB_STATE_CLOSED;
        }
        if self.last_frame_incompatible.load(Ordering::Acquire) {
            return HB_STATE_INCOMPATIBLE;
        }
        let b = lock(&self.bridges);
        if !b.compatible.is_empty() {
            HB_STATE_CONNECTED
        } else if !b.other_version.is_empty() {
            HB_STATE_INCOMPATIBLE
        } else if b.ever_connected {
            HB_STATE_RECONNECTING
        } else {
            HB_STATE_DISCONNECTED
        }
    }

    fn on_token(&self, sample: &Sample) {
        let key = sample.key_expr().as_str();
        let compatible = key.split('/').nth(1) == KEY_PREFIX.split('/').nth(1);
        let mut b = lock(&self.bridges);
        let set = if compatible {
            &mut b.compatible
        } else {
            &mut b.other_version
        };
        match sample.kind() {
            SampleKind::Put => {
                set.insert(key.to_owned());
            }
            SampleKind::Delete => {
                set.remove(key);
            }
        }
        if !b.compatible.is_empty() {
            b.ever_connected = true;
        }
    }
}

/// A Zenoh session to the bridges.
pub struct Client {
    session: Session,
    link: Arc<Link>,
    _alive: zenoh::pubsub::Subscriber<()>,
}

impl Client {
    /// Opens a session from a Zenoh JSON5 configuration (the same text as `--config FILE`).
    pub fn open_config(json5: &str) -> Result<Client, Error> {
        let config = Config::from_json5(json5).map_err(|e| {
            Error::new(
                hb_result::HB_ERR_INVALID_ARGUMENT,
                format!("bad zenoh JSON5 config: {e}"),
            )
        })?;
        Self::open(config)
    }

    /// Opens a peer session that connects to `endpoint`, e.g. `tcp/127.0.0.1:7447`. Succeeds
    /// without a bridge there: the state stays HB_STATE_DISCONNECTED while Zenoh retries.
    pub fn open_endpoint(endpoint: &str) -> Result<Client, Error> {
        Self::open(endpoint_config(endpoint)?)
    }

    fn open(config: Config) -> Result<Client, Error> {
        let session = zenoh::open(config).wait().map_err(|e| {
            Error::new(
                hb_result::HB_ERR_ZENOH,
                format!("cannot open the zenoh session: {e}"),
            )
        })?;
        let link = Arc::new(Link::default());
        let on_token = Arc::clone(&link);
        let alive = session
            .liveliness()
            .declare_subscriber(ALIVE_ANY_VERSION)
            .history(true)
            .callback(move |sample| on_token.on_token(&sample))
            .wait()
            .map_err(|e| {
                Error::new(
                    hb_result::HB_ERR_ZENOH,
                    format!("cannot watch bridge liveliness: {e}"),
                )
            })?;
        Ok(Client {
            session,
            link,
            _alive: alive,
        })
    }

    /// What the session knows about the bridge (never blocks).
    pub fn state(&self) -> hb_connection_state {
        self.link.state()
    }

    /// Subscribes to the poses of `source_id` (one key chunk, or `*` for every source), with a
    /// queue of `queue_capacity` frames for `PoseSubscriber::poll_next` (0: latest only).
    pub fn subscribe(
        &self,
        source_id: &str,
        queue_capacity: usize,
    ) -> Result<PoseSubscriber, Error> {
        if source_id.is_empty() || source_id.contains('/') {
            return Err(Error::new(
                hb_result::HB_ERR_INVALID_ARGUMENT,
                format!("bad source id {source_id:?}: must be one non-empty key chunk without '/'"),
            ));
        }
        let key = format!("{KEY_PREFIX}/poses/{source_id}");
        let shared = Arc::new(Mutex::new(Slot::new(queue_capacity)));
        let (sink, link) = (Arc::clone(&shared), Arc::clone(&self.link));
        let subscriber = self
            .session
            .declare_subscriber(&key)
            .callback(move |sample| on_frame(&sink, &link, &sample))
            .wait()
            .map_err(|e| {
                Error::new(
                    hb_result::HB_ERR_INVALID_ARGUMENT,
                    format!("cannot subscribe to {key:?}: {e}"),
                )
            })?;
        Ok(PoseSubscriber {
            slot: shared,
            link: Arc::clone(&self.link),
            _subscriber: subscriber,
        })
    }

    /// Asks every bridge for its status, waiting at most `timeout`; fills at most `out.len()`.
    /// Returns how many were filled; blocks, so call it off the game thread or once at start.
    pub fn query_status(
        &self,
        timeout: Duration,
        out: &mut [hb_bridge_status],
    ) -> Result<usize, Error> {
        let key = format!("{KEY_PREFIX}/status/*");
        let replies = self
            .session
            .get(&key)
            .timeout(timeout)
            .wait()
            .map_err(|e| {
                Error::new(
                    hb_result::HB_ERR_ZENOH,
                    format!("status query on {key:?} failed: {e}"),
                )
            })?;
        let (mut filled, mut incompatible, mut malformed) = (0usize, None, None);
        while let Ok(reply) = replies.recv() {
            let Ok(sample) = reply.result() else { continue };
            let mut status = hb_bridge_status::default();
            match decode_bridge_status(&sample.payload().to_bytes(), &mut status) {
                Ok(()) if filled < out.len() => {
                    out[filled] = status;
                    filled += 1;
                }
                Ok(()) => {}
                Err(e @ DecodeError::Incompatible(_)) => incompatible = Some(e),
                Err(e) => malformed = Some(e),
            }
        }
        match (filled, incompatible, malformed) {
            (0, Some(e), _) => Err(Error::new(hb_result::HB_ERR_INCOMPATIBLE, e.to_string())),
            (0, None, Some(e)) => Err(Error::new(
                hb_result::HB_ERR_DECODE,
                format!("status reply: {e}"),
            )),
            (0, None, None) => Err(Error::new(
                hb_result::HB_ERR_TIMEOUT,
                format!(
                    "no bridge answered on {key:?} within {} ms",
                    timeout.as_millis()
                ),
            )),
            (n, _, _) => Ok(n),
        }
    }

    /// Closes the session; subscribers keep their last frames and report HB_STATE_CLOSED.
    pub fn close(self) {
        drop(self);
    }
}

impl Drop for Client {
    fn drop(&mut self) {
        self.link.closed.store(true, Ordering::Release);
        let _ = self.session.close().wait();
    }
}

struct Slot {
    latest: Box<hb_pose_frame>,
    latest_returned: u64,
    queue: VecDeque<hb_pose_frame>,
    capacity: usize,
    stats: hb_subscriber_stats,
}

impl Slot {
    fn new(capacity: usize) -> Slot {
        Slot {
            latest: Box::default(),
            latest_returned: 0,
            queue: VecDeque::with_capacity(capacity),
            capacity,
            stats: hb_subscriber_stats::default(),
        }
    }

    fn accept(&mut self, frame: &mut hb_pose_frame) {
        let s = &mut self.stats;
        if s.frames_received > 0 && frame.frame_number > s.last_frame_number + 1 {
            s.frames_missing += frame.frame_number - s.last_frame_number - 1;
        }
        s.frames_received += 1;
        s.last_frame_number = frame.frame_number;
        frame.sequence = s.frames_received;
        *self.latest = *frame;
        if self.capacity > 0 {
            if self.queue.len() == self.capacity {
                self.queue.pop_front();
                self.stats.frames_dropped += 1;
            }
            self.queue.push_back(*frame);
        }
    }
}

fn on_frame(slot: &Mutex<Slot>, link: &Link, sample: &Sample) {
    let mut frame = hb_pose_frame::default();
    let decoded = decode_pose_frame(&sample.payload().to_bytes(), &mut frame);
    frame.client_receive_ns = unix_now_ns();
    let mut slot = lock(slot);
    match decoded {
        Ok(()) => {
            link.last_frame_incompatible.store(false, Ordering::Release);
            slot.accept(&mut frame);
        }
        Err(DecodeError::Incompatible(_)) => {
            link.last_frame_incompatible.store(true, Ordering::Release);
            slot.stats.frames_incompatible += 1;
        }
        Err(DecodeError::Malformed(_)) => slot.stats.frames_malformed += 1,
    }
}

/// The pose stream of one source: the latest frame and a bounded FIFO of recent frames.
pub struct PoseSubscriber {
    slot: Arc<Mutex<Slot>>,
    link: Arc<Link>,
    _subscriber: zenoh::pubsub::Subscriber<()>,
}

impl PoseSubscriber {
    /// Copies the latest frame into `out`: HB_OK when it is new since the previous call,
    /// HB_NO_NEW_FRAME when it is the same again, HB_NO_FRAME (out untouched) before any frame.
    /// Never blocks on the network and never allocates.
    pub fn poll_latest(&self, out: &mut hb_pose_frame) -> hb_result {
        let mut slot = lock(&self.slot);
        let seq = slot.latest.sequence;
        if seq == 0 {
            return hb_result::HB_NO_FRAME;
        }
        *out = *slot.latest;
        if seq == slot.latest_returned {
            hb_result::HB_NO_NEW_FRAME
        } else {
            slot.latest_returned = seq;
            hb_result::HB_OK
        }
    }

    /// Moves the oldest queued frame into `out` (HB_OK), or HB_NO_FRAME when the queue is empty.
    pub fn poll_next(&self, out: &mut hb_pose_frame) -> hb_result {
        match lock(&self.slot).queue.pop_front() {
            Some(frame) => {
                *out = frame;
                hb_result::HB_OK
            }
            None => hb_result::HB_NO_FRAME,
        }
    }

    /// Counters since the subscription started.
    pub fn stats(&self) -> hb_subscriber_stats {
        lock(&self.slot).stats
    }

    /// The state of the session this subscriber belongs to.
    pub fn state(&self) -> hb_connection_state {
        self.link.state()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_endpoint_is_rejected_with_its_text() {
        let err = endpoint_config("not an endpoint").err().unwrap();
        assert_eq!(err.code, hb_result::HB_ERR_INVALID_ARGUMENT);
        assert!(err.message.contains("not an endpoint"), "{}", err.message);
        assert!(endpoint_config("tcp/127.0.0.1:7447").is_ok());
    }

    #[test]
    fn queue_drops_oldest_and_counts_gaps() {
        let mut slot = Slot::new(2);
        for n in [1u64, 2, 5] {
            let mut f = hb_pose_frame {
                frame_number: n,
                ..Default::default()
            };
            slot.accept(&mut f);
        }
        assert_eq!(slot.stats.frames_received, 3);
        assert_eq!(slot.stats.frames_missing, 2);
        assert_eq!(slot.stats.frames_dropped, 1);
        assert_eq!(
            slot.queue
                .iter()
                .map(|f| f.frame_number)
                .collect::<Vec<_>>(),
            vec![2, 5]
        );
        assert_eq!(slot.latest.sequence, 3);
    }
}
