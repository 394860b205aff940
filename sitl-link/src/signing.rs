//! MAVLink 2 message signing: a shared 32-byte key, SHA-256 signatures, and per-stream
//! timestamps that only go forward (replays are refused). Pure: the caller passes the time.

use std::collections::HashMap;

use mavlink::{MAVLinkV2MessageRaw, MavHeader};
use sha2::{Digest, Sha256};

use mavlink::dialects::common::MavMessage;

/// Timestamps count 10 µs units since 2015-01-01 00:00 UTC (the MAVLink convention).
pub const EPOCH_2015_UNIX_SECS: u64 = 1_420_070_400;

/// The 10 µs units since 2015-01-01 for a Unix time in seconds.
pub fn timestamp_from_unix_secs(unix_secs: f64) -> u64 {
    ((unix_secs - EPOCH_2015_UNIX_SECS as f64).max(0.0) * 100_000.0) as u64
}

/// A signing secret.
#[derive(Clone, PartialEq, Eq)]
pub struct SigningKey([u8; 32]);

impl std::fmt::Debug for SigningKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        // Never print the secret.
        f.write_str("SigningKey(..)")
    }
}

/// Why a key file was refused.
#[derive(Debug, thiserror::Error, PartialEq)]
#[error("signing key: {0}")]
pub struct SigningKeyError(&'static str);

impl SigningKey {
    /// A key file holds 64 hexadecimal digits (the 32 bytes), or else a passphrase whose
    /// SHA-256 is the key (as MAVProxy's `signing setup PASSPHRASE`). Surrounding whitespace
    /// is ignored.
    pub fn from_file_text(text: &str) -> Result<Self, SigningKeyError> {
        let text = text.trim();
        if text.is_empty() {
            return Err(SigningKeyError("the file is empty"));
        }
        let is_hex = text.len() == 64 && text.bytes().all(|b| b.is_ascii_hexdigit());
        let mut key = [0u8; 32];
        if is_hex {
            for (i, byte) in key.iter_mut().enumerate() {
                *byte = u8::from_str_radix(&text[2 * i..2 * i + 2], 16)
                    .map_err(|_| SigningKeyError("not hexadecimal"))?;
            }
        } else {
            key.copy_from_slice(&Sha256::digest(text.as_bytes()));
        }
        Ok(Self(key))
    }

    pub fn bytes(&self) -> &[u8; 32] {
        &self.0
    }
}

fn signature(key: &SigningKey, raw: &MAVLinkV2MessageRaw) -> [u8; 6] {
    let mut out = [0u8; 6];
    raw.calculate_signature(key.bytes(), &mut out);
    out
}

/// Signs outgoing frames; timestamps strictly increase even within one 10 µs tick.
#[derive(Debug)]
pub struct Signer {
    key: SigningKey,
    link_id: u8,
    last_timestamp: u64,
}

impl Signer {
    pub fn new(key: SigningKey, link_id: u8) -> Self {
        Self {
            key,
            link_id,
            last_timestamp: 0,
        }
    }

    /// A signed MAVLink 2 frame; `now` in 10 µs units since 2015.
    pub fn encode(&mut self, header: MavHeader, message: &MavMessage, now: u64) -> Vec<u8> {
        self.last_timestamp = now.max(self.last_timestamp + 1);
        let mut raw = MAVLinkV2MessageRaw::new();
        raw.serialize_message_for_signing(header, message);
        raw.signature_timestamp_bytes_mut()
            .copy_from_slice(&self.last_timestamp.to_le_bytes()[..6]);
        *raw.signature_link_id_mut() = self.link_id;
        let value = signature(&self.key, &raw);
        raw.signature_value_mut().copy_from_slice(&value);
        raw.raw_bytes().to_vec()
    }
}

/// What a received frame's signature says.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Check {
    Valid,
    Unsigned,
    /// Signed, but not with our key (or damaged).
    BadSignature,
    /// Signed with our key, but not newer than the last frame of its stream.
    Replayed,
}

/// Checks signatures and refuses replays, per (link id, system, component) stream.
#[derive(Debug)]
pub struct Verifier {
    key: SigningKey,
    streams: HashMap<(u8, u8, u8), u64>,
}

impl Verifier {
    pub fn new(key: SigningKey) -> Self {
        Self {
            key,
            streams: HashMap::new(),
        }
    }

    /// Checks one whole MAVLink 2 frame (as received).
    pub fn check(&mut self, frame: &[u8]) -> Check {
        const SIGNED: u8 = 0x01;
        if frame.len() < 10 || frame[0] != 0xFD || frame[2] & SIGNED == 0 {
            return Check::Unsigned;
        }
        let mut buffer = [0u8; mavlink::consts::MAX_FRAME_SIZE];
        if frame.len() > buffer.len() {
            return Check::BadSignature;
        }
        buffer[..frame.len()].copy_from_slice(frame);
        let raw = MAVLinkV2MessageRaw::from_bytes_unparsed(buffer);
        if signature(&self.key, &raw) != raw.signature_value() {
            return Check::BadSignature;
        }
        let stream = (raw.signature_link_id(), frame[5], frame[6]);
        let timestamp = raw.signature_timestamp();
        match self.streams.get(&stream) {
            Some(&last) if timestamp <= last => Check::Replayed,
            _ => {
                self.streams.insert(stream, timestamp);
                Check::Valid
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{DecodeStats, decode_datagram};
    use mavlink::dialects::common::HEARTBEAT_DATA;

    fn key(text: &str) -> SigningKey {
        SigningKey::from_file_text(text).unwrap()
    }

    fn header() -> MavHeader {
        MavHeader {
            system_id: 255,
            component_id: 190,
            sequence: 1,
        }
    }

    #[test]
    fn signed_frames_verify_and_replays_are_refused() {
        let shared = key(&"ab".repeat(32));
        let mut signer = Signer::new(shared.clone(), 3);
        let message = MavMessage::HEARTBEAT(HEARTBEAT_DATA::default());
        let first = signer.encode(header(), &message, 1_000);
        let second = signer.encode(header(), &message, 1_000);
        let mut verifier = Verifier::new(shared);
        assert_eq!(verifier.check(&first), Check::Valid);
        assert_eq!(
            verifier.check(&second),
            Check::Valid,
            "same tick, later timestamp"
        );
        assert_eq!(
            verifier.check(&second),
            Check::Replayed,
            "the latest frame again, at once"
        );
        assert_eq!(verifier.check(&first), Check::Replayed, "an older frame");
        // Streams are apart: another link id starts its own timestamps.
        let mut other_link = Signer::new(key(&"ab".repeat(32)), 4);
        assert_eq!(
            verifier.check(&other_link.encode(header(), &message, 500)),
            Check::Valid
        );
        let frames = decode_datagram(&first, &mut DecodeStats::default());
        assert!(frames[0].signed, "the decoder reads signed frames too");
        let mut other = Verifier::new(key("another passphrase"));
        assert_eq!(other.check(&second), Check::BadSignature);
        let plain = crate::encode(mavlink::MavlinkVersion::V2, header(), &message);
        assert_eq!(other.check(&plain), Check::Unsigned);
    }

    #[test]
    fn timestamps_count_10_us_since_2015() {
        let epoch = EPOCH_2015_UNIX_SECS as f64;
        assert_eq!(timestamp_from_unix_secs(epoch), 0);
        assert_eq!(timestamp_from_unix_secs(epoch + 1.5), 150_000);
        assert_eq!(timestamp_from_unix_secs(epoch + 86_400.0), 8_640_000_000);
        assert_eq!(timestamp_from_unix_secs(epoch - 10.0), 0, "before 2015: 0");
    }

    /// What is not a signed MAVLink 2 frame is `Unsigned`; a signed-looking frame that is too
    /// short or too long to check is `BadSignature`, never a panic.
    #[test]
    fn frames_the_verifier_cannot_check() {
        let mut verifier = Verifier::new(key("k"));
        assert_eq!(verifier.check(&[]), Check::Unsigned);
        assert_eq!(
            verifier.check(&[0xFD, 0, 0x01]),
            Check::Unsigned,
            "too short"
        );
        let mut v1 = vec![0u8; 20];
        v1[0] = 0xFE;
        v1[2] = 0x01;
        assert_eq!(
            verifier.check(&v1),
            Check::Unsigned,
            "MAVLink 1 has no signature"
        );
        let mut unsigned_v2 = vec![0u8; 20];
        unsigned_v2[0] = 0xFD;
        assert_eq!(verifier.check(&unsigned_v2), Check::Unsigned, "flag clear");
        let mut ten = vec![0u8; 10];
        ten[0] = 0xFD;
        ten[2] = 0x01;
        assert_eq!(verifier.check(&ten), Check::BadSignature);
        let mut long = vec![0u8; mavlink::consts::MAX_FRAME_SIZE + 1];
        long[0] = 0xFD;
        long[2] = 0x01;
        assert_eq!(verifier.check(&long), Check::BadSignature);
        // A good frame with one signature byte changed.
        let mut signer = Signer::new(key("k"), 0);
        let mut frame = signer.encode(
            header(),
            &MavMessage::HEARTBEAT(HEARTBEAT_DATA::default()),
            5,
        );
        let last = frame.len() - 1;
        frame[last] ^= 1;
        assert_eq!(verifier.check(&frame), Check::BadSignature);
    }

    /// The longest frame there is (255 payload bytes, signed: 280 bytes) is checked, not
    /// refused for its length.
    #[test]
    fn a_frame_of_the_largest_size_verifies() {
        use mavlink::dialects::common::ENCAPSULATED_DATA_DATA;
        let mut signer = Signer::new(key("k"), 0);
        let message = MavMessage::ENCAPSULATED_DATA(ENCAPSULATED_DATA_DATA {
            seqnr: 1,
            data: [0xA5; 253],
        });
        let frame = signer.encode(header(), &message, 7);
        assert_eq!(frame.len(), 10 + 255 + 2 + 13);
        assert_eq!(Verifier::new(key("k")).check(&frame), Check::Valid);
    }

    #[test]
    fn the_key_never_prints() {
        assert_eq!(format!("{:?}", key("secret")), "SigningKey(..)");
    }

    #[test]
    fn key_files() {
        assert_eq!(key(&"00".repeat(32)).bytes(), &[0u8; 32]);
        assert_ne!(key("secret"), key("secret2"));
        assert_eq!(key(" secret\n"), key("secret"));
        assert!(SigningKey::from_file_text("  \n").is_err());
        // Only 64 hexadecimal digits are read as bytes; anything else is a passphrase.
        let passphrase = |text: &str| Sha256::digest(text.as_bytes()).to_vec();
        assert_eq!(
            key(&"z".repeat(64)).bytes().to_vec(),
            passphrase(&"z".repeat(64))
        );
        assert_eq!(
            key(&"a".repeat(63)).bytes().to_vec(),
            passphrase(&"a".repeat(63))
        );
        assert_eq!(key(&"a1".repeat(32)).bytes(), &[0xA1; 32]);
    }
}
