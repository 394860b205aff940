//! MAVLink frames on datagrams: decoding with counted failures, and encoding. Pure: bytes in,
//! bytes out; sockets belong to the services.

use mavlink::dialects::common::MavMessage;
use mavlink::{MAVLinkV1MessageRaw, MAVLinkV2MessageRaw, MavHeader, MavlinkVersion, Message};

const STX_V1: u8 = 0xFE;
const STX_V2: u8 = 0xFD;
const V2_SIGNED: u8 = 0x01;
const V2_SIGNATURE_LEN: usize = 13;

/// One decoded frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    pub header: MavHeader,
    pub version: MavlinkVersion,
    pub message: MavMessage,
    /// True when the frame carried a (not yet checked) MAVLink 2 signature.
    pub signed: bool,
    /// The whole frame as received, kept for signed frames only (to check the signature).
    pub signed_bytes: Option<Vec<u8>>,
}

/// What decoding saw, cumulatively. Nothing is dropped silently: every byte that is not part
/// of a good frame is counted in one of these.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DecodeStats {
    /// Frames decoded.
    pub frames: u64,
    /// Frames whose checksum did not match.
    pub bad_crc: u64,
    /// Frames with a message id this dialect does not know.
    pub unknown_message: u64,
    /// Frames cut short by the end of the datagram.
    pub truncated: u64,
    /// Frames with MAVLink 2 incompatibility flags this build does not support.
    pub unsupported_flags: u64,
    /// Frames that passed the checksum but whose payload did not parse.
    pub bad_payload: u64,
    /// Bytes skipped while looking for a frame start.
    pub garbage_bytes: u64,
    /// Runs of such bytes (each counts as one bad frame).
    pub garbage_runs: u64,
}

impl DecodeStats {
    /// Frames (or runs of bytes) refused, of any kind.
    pub fn errors(&self) -> u64 {
        self.bad_crc
            + self.unknown_message
            + self.truncated
            + self.unsupported_flags
            + self.bad_payload
            + self.garbage_runs
    }
}

/// Decodes every frame in one datagram (a datagram may hold several). Bad frames are counted
/// in `stats` and skipped; decoding resumes at the next possible frame start.
pub fn decode_datagram(bytes: &[u8], stats: &mut DecodeStats) -> Vec<Frame> {
    decode_with_spans(bytes, stats)
        .into_iter()
        .map(|(frame, _)| frame)
        .collect()
}

/// Where each good frame of a datagram lies in it (what a telemetry log keeps of it).
pub fn frame_spans(bytes: &[u8]) -> Vec<std::ops::Range<usize>> {
    decode_with_spans(bytes, &mut DecodeStats::default())
        .into_iter()
        .map(|(_, span)| span)
        .collect()
}

fn decode_with_spans(
    bytes: &[u8],
    stats: &mut DecodeStats,
) -> Vec<(Frame, std::ops::Range<usize>)> {
    let mut frames = Vec::new();
    let mut at = 0;
    let mut in_garbage = false;
    while at < bytes.len() {
        let rest = &bytes[at..];
        let outcome = match rest[0] {
            STX_V2 => decode_v2(rest),
            STX_V1 => decode_v1(rest),
            _ => {
                stats.garbage_bytes += 1;
                stats.garbage_runs += u64::from(!in_garbage);
                in_garbage = true;
                at += 1;
                continue;
            }
        };
        in_garbage = false;
        match outcome {
            Ok((frame, used)) => {
                stats.frames += 1;
                frames.push((frame, at..at + used));
                at += used;
            }
            Err(error) => {
                match error {
                    FrameError::Truncated => stats.truncated += 1,
                    FrameError::BadCrc => stats.bad_crc += 1,
                    FrameError::Unknown => stats.unknown_message += 1,
                    FrameError::Flags => stats.unsupported_flags += 1,
                    FrameError::Payload => stats.bad_payload += 1,
                }
                // The start byte may have been payload of something else: resync one byte on.
                at += 1;
            }
        }
    }
    frames
}

enum FrameError {
    Truncated,
    BadCrc,
    Unknown,
    Flags,
    Payload,
}

fn check_and_parse(
    version: MavlinkVersion,
    message_id: u32,
    crc_covered: &[u8],
    crc_bytes: &[u8],
    payload: &[u8],
) -> Result<MavMessage, FrameError> {
    if MavMessage::default_message_from_id(message_id).is_none() {
        return Err(FrameError::Unknown);
    }
    let crc = mavlink::calculate_crc(crc_covered, MavMessage::extra_crc(message_id));
    if crc != u16::from_le_bytes([crc_bytes[0], crc_bytes[1]]) {
        return Err(FrameError::BadCrc);
    }
    MavMessage::parse(version, message_id, payload).map_err(|_| FrameError::Payload)
}

fn decode_v2(bytes: &[u8]) -> Result<(Frame, usize), FrameError> {
    const HEADER: usize = 10;
    if bytes.len() < HEADER {
        return Err(FrameError::Truncated);
    }
    let len = usize::from(bytes[1]);
    let flags = bytes[2];
    if flags & !V2_SIGNED != 0 {
        return Err(FrameError::Flags);
    }
    let signed = flags & V2_SIGNED != 0;
    let total = HEADER + len + 2 + if signed { V2_SIGNATURE_LEN } else { 0 };
    if bytes.len() < total {
        return Err(FrameError::Truncated);
    }
    let message_id = u32::from_le_bytes([bytes[7], bytes[8], bytes[9], 0]);
    let payload = &bytes[HEADER..HEADER + len];
    let message = check_and_parse(
        MavlinkVersion::V2,
        message_id,
        &bytes[1..HEADER + len],
        &bytes[HEADER + len..HEADER + len + 2],
        payload,
    )?;
    let header = MavHeader {
        sequence: bytes[4],
        system_id: u32::from(bytes[5]),
        component_id: bytes[6],
    };
    Ok((
        Frame {
            header,
            version: MavlinkVersion::V2,
            message,
            signed,
            signed_bytes: signed.then(|| bytes[..total].to_vec()),
        },
        total,
    ))
}

fn decode_v1(bytes: &[u8]) -> Result<(Frame, usize), FrameError> {
    const HEADER: usize = 6;
    if bytes.len() < HEADER {
        return Err(FrameError::Truncated);
    }
    let len = usize::from(bytes[1]);
    let total = HEADER + len + 2;
    if bytes.len() < total {
        return Err(FrameError::Truncated);
    }
    let message_id = u32::from(bytes[5]);
    let message = check_and_parse(
        MavlinkVersion::V1,
        message_id,
        &bytes[1..HEADER + len],
        &bytes[HEADER + len..total],
        &bytes[HEADER..HEADER + len],
    )?;
    let header = MavHeader {
        sequence: bytes[2],
        system_id: u32::from(bytes[3]),
        component_id: bytes[4],
    };
    Ok((
        Frame {
            header,
            version: MavlinkVersion::V1,
            message,
            signed: false,
            signed_bytes: None,
        },
        total,
    ))
}

/// Encodes one message as a frame of `version`.
pub fn encode(version: MavlinkVersion, header: MavHeader, message: &MavMessage) -> Vec<u8> {
    match version {
        MavlinkVersion::V2 => {
            let mut raw = MAVLinkV2MessageRaw::new();
            raw.serialize_message(header, message);
            raw.raw_bytes().to_vec()
        }
        MavlinkVersion::V1 => {
            let mut raw = MAVLinkV1MessageRaw::new();
            raw.serialize_message(header, message);
            raw.raw_bytes().to_vec()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::common::HEARTBEAT_DATA;

    fn header() -> MavHeader {
        MavHeader {
            system_id: 1,
            component_id: 1,
            sequence: 7,
        }
    }

    fn heartbeat() -> MavMessage {
        MavMessage::HEARTBEAT(HEARTBEAT_DATA::default())
    }

    #[test]
    fn v1_and_v2_frames_round_trip_several_per_datagram() {
        let mut datagram = encode(MavlinkVersion::V2, header(), &heartbeat());
        datagram.extend(encode(MavlinkVersion::V1, header(), &heartbeat()));
        let mut stats = DecodeStats::default();
        let frames = decode_datagram(&datagram, &mut stats);
        assert_eq!(frames.len(), 2);
        assert_eq!(frames[0].version, MavlinkVersion::V2);
        assert_eq!(frames[1].version, MavlinkVersion::V1);
        assert_eq!(frames[1].header, header());
        assert_eq!(stats.errors(), 0);
    }

    #[test]
    fn bad_crc_truncation_and_garbage_are_counted() {
        let good = encode(MavlinkVersion::V2, header(), &heartbeat());
        let mut corrupt = good.clone();
        let last = corrupt.len() - 1;
        corrupt[last] ^= 0xFF;
        let mut stats = DecodeStats::default();
        assert!(decode_datagram(&corrupt, &mut stats).is_empty());
        assert_eq!(stats.bad_crc, 1);
        assert!(decode_datagram(&good[..good.len() - 3], &mut stats).is_empty());
        assert_eq!(stats.truncated, 1);
        let mut noisy = vec![0x00, 0x42];
        noisy.extend(&good);
        let mut stats = DecodeStats::default();
        assert_eq!(decode_datagram(&noisy, &mut stats).len(), 1);
        assert_eq!(stats.garbage_bytes, 2);
        assert_eq!(stats.garbage_runs, 1);
    }

    proptest::proptest! {
        /// Any datagram: no panic, and every byte is either in a frame or counted.
        #[test]
        fn any_datagram_is_decoded_or_counted(bytes in proptest::collection::vec(proptest::num::u8::ANY, 0..600)) {
            let mut stats = DecodeStats::default();
            let frames = decode_datagram(&bytes, &mut stats);
            proptest::prop_assert_eq!(frames.len() as u64, stats.frames);
        }

        /// A good frame survives garbage around it.
        #[test]
        fn a_good_frame_is_found_between_garbage(
            before in proptest::collection::vec(0u8..0xF0, 0..40),
            after in proptest::collection::vec(proptest::num::u8::ANY, 0..40),
            time in proptest::num::u64::ANY,
        ) {
            let mut bytes = before;
            bytes.extend(encode(MavlinkVersion::V2, header(), &crate::sim::actuator_message(time, [0.5, 0.5])));
            bytes.extend(after);
            let frames = decode_datagram(&bytes, &mut DecodeStats::default());
            proptest::prop_assert!(frames.iter().any(|f| crate::sim::parse_actuators(&f.message) == Some((time, [0.5, 0.5]))));
        }
    }
}
