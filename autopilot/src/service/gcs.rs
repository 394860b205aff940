//! The GCS links, sans sockets: who each link answers (its last peer), the outbox, signing both
//! ways, STATUSTEXT chunking, and the accounting of bad and refused frames. The service hands
//! in datagrams with their sender and takes out datagrams with their destinations.

use std::net::SocketAddr;
use std::time::{Duration, Instant};

use mavlink::Message;
use mavlink::dialects::common::{MavSeverity, STATUSTEXT_DATA};
use sitl_link::signing::{Check, Signer, SigningKey, Verifier};
use sitl_link::{DecodeStats, Frame, MavMessage, Sender};

/// Where a message goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dest {
    /// Every link that has a peer.
    All,
    /// One link (the one a request came on).
    Link(usize),
}

/// How often a refusal by signing is logged, at most.
const SIGNING_LOG_EVERY: Duration = Duration::from_secs(5);
/// How often bad frames are summed up in the log, at most.
const BAD_FRAMES_LOG_EVERY: Duration = Duration::from_secs(10);
/// Longest STATUSTEXT text, bytes; longer texts go out in chunks.
const STATUSTEXT_LEN: usize = 50;

/// The STATUSTEXT frames of `text`: one if it fits, else 50-byte chunks sharing `id`
/// (MAVLink 2 STATUSTEXT chunking).
pub fn statustext_chunks(severity: MavSeverity, text: &str, id: u16) -> Vec<STATUSTEXT_DATA> {
    let bytes = text.as_bytes();
    if bytes.len() <= STATUSTEXT_LEN {
        return vec![STATUSTEXT_DATA {
            severity,
            text: text.into(),
            id: 0,
            chunk_seq: 0,
        }];
    }
    bytes
        .chunks(STATUSTEXT_LEN)
        .enumerate()
        .map(|(i, chunk)| STATUSTEXT_DATA {
            severity,
            text: String::from_utf8_lossy(chunk).as_ref().into(),
            id,
            chunk_seq: i as u8,
        })
        .collect()
}

/// One encoded frame and where it goes: (link index, peer) pairs.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Datagram {
    pub to: Vec<(usize, SocketAddr)>,
    pub bytes: Vec<u8>,
}

/// GCS frames refused by signing (a key is set), by reason.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SigningRefusals {
    /// Not signed (HEARTBEAT is the one message allowed unsigned).
    pub unsigned: u64,
    /// Signed with another key, or damaged.
    pub bad_signature: u64,
    /// Our key, but not newer than the last frame of its stream: a replay.
    pub replayed: u64,
}

impl SigningRefusals {
    pub fn total(&self) -> u64 {
        self.unsigned + self.bad_signature + self.replayed
    }
}

/// All GCS links of the autopilot.
#[derive(Debug)]
pub struct GcsLinks {
    /// Per link: where to send (the default peer of a udpout link, then whoever spoke last).
    peers: Vec<Option<SocketAddr>>,
    outbox: Vec<(Dest, MavMessage)>,
    sender: Sender,
    verifier: Option<Verifier>,
    statustext_id: u16,
    /// Frames that did not decode, over all GCS links.
    pub decode: DecodeStats,
    /// Frames refused by signing, by reason.
    pub signing_refused: SigningRefusals,
    last_signing_log: Option<Instant>,
    /// Bad frames already summed up in a log line, and when.
    logged_bad_frames: (u64, Option<Instant>),
}

impl GcsLinks {
    /// Links with these default peers, speaking as `system_id` component `component_id`; with
    /// a key, everything sent is signed and everything received but HEARTBEAT must be.
    pub fn new(
        default_peers: Vec<Option<SocketAddr>>,
        system_id: u8,
        component_id: u8,
        signing: Option<SigningKey>,
    ) -> Self {
        Self {
            peers: default_peers,
            outbox: Vec::new(),
            sender: Sender::new(
                system_id,
                component_id,
                signing.clone().map(|key| Signer::new(key, 1)),
            ),
            verifier: signing.map(Verifier::new),
            statustext_id: 0,
            decode: DecodeStats::default(),
            signing_refused: SigningRefusals::default(),
            last_signing_log: None,
            logged_bad_frames: (0, None),
        }
    }

    pub fn push(&mut self, dest: Dest, message: MavMessage) {
        self.outbox.push((dest, message));
    }

    /// A STATUSTEXT to every link, chunked when long.
    pub fn status(&mut self, severity: MavSeverity, text: &str) {
        self.statustext_id = self.statustext_id.wrapping_add(1).max(1);
        for chunk in statustext_chunks(severity, text, self.statustext_id) {
            self.outbox.push((Dest::All, MavMessage::STATUSTEXT(chunk)));
        }
    }

    /// A datagram from `from` on link `link`: its frames that pass signing. A datagram with a
    /// good frame makes `from` the link's peer.
    pub fn receive(
        &mut self,
        link: usize,
        bytes: &[u8],
        from: SocketAddr,
        now: Instant,
    ) -> Vec<Frame> {
        let frames = sitl_link::decode_datagram(bytes, &mut self.decode);
        if !frames.is_empty()
            && let Some(peer) = self.peers.get_mut(link)
        {
            *peer = Some(from);
        }
        frames
            .into_iter()
            .filter(|frame| self.signature_accepted(frame, now))
            .collect()
    }

    /// With signing on, only HEARTBEAT may come unsigned; the rest needs our key and a newer
    /// timestamp than its stream's last.
    fn signature_accepted(&mut self, frame: &Frame, now: Instant) -> bool {
        let Some(verifier) = self.verifier.as_mut() else {
            return true;
        };
        if matches!(frame.message, MavMessage::HEARTBEAT(_)) {
            return true;
        }
        let check = frame
            .signed_bytes
            .as_deref()
            .map_or(Check::Unsigned, |bytes| verifier.check(bytes));
        if check == Check::Valid {
            return true;
        }
        let refused = &mut self.signing_refused;
        match check {
            Check::Unsigned => refused.unsigned += 1,
            Check::BadSignature => refused.bad_signature += 1,
            Check::Replayed => refused.replayed += 1,
            Check::Valid => {}
        }
        if self
            .last_signing_log
            .is_none_or(|t| now.duration_since(t) >= SIGNING_LOG_EVERY)
        {
            self.last_signing_log = Some(now);
            tracing::warn!(
                ?check,
                message = frame.message.message_name(),
                refused = self.signing_refused.total(),
                "GCS frame refused by signing"
            );
        }
        false
    }

    /// Encodes the outbox: each message once, with the datagram's destinations. `unix_secs`
    /// stamps signatures.
    pub fn drain(&mut self, unix_secs: f64) -> Vec<Datagram> {
        let outbox = std::mem::take(&mut self.outbox);
        outbox
            .into_iter()
            .map(|(dest, message)| {
                let bytes = self.sender.encode(&message, unix_secs);
                let to = self
                    .peers
                    .iter()
                    .enumerate()
                    .filter(|&(i, _)| dest == Dest::All || dest == Dest::Link(i))
                    .filter_map(|(i, peer)| peer.map(|p| (i, p)))
                    .collect();
                Datagram { to, bytes }
            })
            .collect()
    }

    /// A log line when frames were refused since the last one: the first at once, later ones
    /// at most every 10 s.
    pub fn log_bad_frames(&mut self, sim: DecodeStats, now: Instant) {
        let gcs = self.decode;
        let total = gcs.errors() + sim.errors();
        let (logged, at) = self.logged_bad_frames;
        if total == logged || at.is_some_and(|at| now.duration_since(at) < BAD_FRAMES_LOG_EVERY) {
            return;
        }
        self.logged_bad_frames = (total, Some(now));
        tracing::warn!(
            gcs_bad_crc = gcs.bad_crc,
            gcs_truncated = gcs.truncated,
            gcs_unknown = gcs.unknown_message,
            gcs_garbage_runs = gcs.garbage_runs,
            sim_bad_frames = sim.errors(),
            "bad frames refused: {} since start",
            total
        );
    }

    /// Messages waiting to be sent (for tests of the parts that fill the outbox).
    pub fn pending(&self) -> &[(Dest, MavMessage)] {
        &self.outbox
    }
}

#[cfg(test)]
mod tests {
    use mavlink::dialects::common::{COMMAND_LONG_DATA, HEARTBEAT_DATA};
    use mavlink::{MavHeader, MavlinkVersion};

    use super::*;

    fn addr(port: u16) -> SocketAddr {
        SocketAddr::from(([127, 0, 0, 1], port))
    }

    fn command() -> MavMessage {
        MavMessage::COMMAND_LONG(COMMAND_LONG_DATA::default())
    }

    fn header() -> MavHeader {
        MavHeader {
            system_id: 255,
            component_id: 190,
            sequence: 0,
        }
    }

    #[test]
    fn long_texts_are_chunked_with_a_shared_id() {
        let short = statustext_chunks(MavSeverity::MAV_SEVERITY_INFO, "hello", 9);
        assert_eq!((short.len(), short[0].id), (1, 0));
        let text = "x".repeat(120);
        let chunks = statustext_chunks(MavSeverity::MAV_SEVERITY_ERROR, &text, 9);
        assert_eq!(chunks.len(), 3);
        assert!(chunks.iter().all(|c| c.id == 9));
        assert_eq!(
            chunks.iter().map(|c| c.chunk_seq).collect::<Vec<_>>(),
            [0, 1, 2]
        );
        assert_eq!(chunks[2].text.to_str().unwrap(), &text[100..]);
    }

    #[test]
    fn each_link_answers_its_last_peer() {
        let t0 = Instant::now();
        let mut links = GcsLinks::new(vec![Some(addr(14550)), None], 1, 1, None);
        links.push(Dest::All, command());
        let out = links.drain(0.0);
        assert_eq!(out[0].to, vec![(0, addr(14550))], "link 1 has no peer yet");
        let bytes = sitl_link::encode(MavlinkVersion::V2, header(), &command());
        assert_eq!(links.receive(1, &bytes, addr(5000), t0).len(), 1);
        assert_eq!(links.receive(0, &bytes, addr(6000), t0).len(), 1);
        links.push(Dest::Link(1), command());
        links.push(Dest::All, command());
        let out = links.drain(0.0);
        assert_eq!(out[0].to, vec![(1, addr(5000))]);
        assert_eq!(out[1].to, vec![(0, addr(6000)), (1, addr(5000))]);
        // Garbage is counted and changes no peer.
        assert!(links.receive(1, &[0u8; 8], addr(7000), t0).is_empty());
        assert_eq!(links.decode.garbage_runs, 1);
        links.push(Dest::Link(1), command());
        assert_eq!(links.drain(0.0)[0].to, vec![(1, addr(5000))]);
    }

    #[test]
    fn signing_refuses_unsigned_and_foreign_frames_but_heartbeats() {
        let t0 = Instant::now();
        let key = SigningKey::from_file_text("ours").unwrap();
        let mut links = GcsLinks::new(vec![None], 1, 1, Some(key.clone()));
        let unsigned = sitl_link::encode(MavlinkVersion::V2, header(), &command());
        assert!(links.receive(0, &unsigned, addr(1), t0).is_empty());
        let heartbeat = MavMessage::HEARTBEAT(HEARTBEAT_DATA::default());
        let unsigned_heartbeat = sitl_link::encode(MavlinkVersion::V2, header(), &heartbeat);
        assert_eq!(links.receive(0, &unsigned_heartbeat, addr(1), t0).len(), 1);
        let mut foreign = Signer::new(SigningKey::from_file_text("theirs").unwrap(), 0);
        let wrong = foreign.encode(header(), &command(), 1_000);
        assert!(links.receive(0, &wrong, addr(1), t0).is_empty());
        let mut ours = Signer::new(key, 0);
        let good = ours.encode(header(), &command(), 1_000);
        assert_eq!(links.receive(0, &good, addr(1), t0).len(), 1);
        assert!(
            links.receive(0, &good, addr(1), t0).is_empty(),
            "the same frame again is a replay"
        );
        let later = ours.encode(header(), &command(), 2_000);
        assert_eq!(links.receive(0, &later, addr(1), t0).len(), 1);
        assert!(
            links.receive(0, &good, addr(1), t0).is_empty(),
            "an older frame again is a replay"
        );
        assert_eq!(
            links.signing_refused,
            SigningRefusals {
                unsigned: 1,
                bad_signature: 1,
                replayed: 2
            }
        );
    }

    #[test]
    fn statustext_ids_advance_and_skip_zero() {
        let mut links = GcsLinks::new(vec![None], 1, 1, None);
        links.statustext_id = u16::MAX;
        links.status(MavSeverity::MAV_SEVERITY_INFO, &"y".repeat(60));
        let MavMessage::STATUSTEXT(first) = &links.pending()[0].1 else {
            panic!()
        };
        assert_eq!(first.id, 1);
    }
}
