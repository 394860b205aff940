//! The sending end of one link: who we are (system, component), the frame sequence, and the
//! signer when the link is signed.

use mavlink::dialects::common::MavMessage;
use mavlink::{MavHeader, MavlinkVersion};

use crate::codec::encode;
use crate::signing::{Signer, timestamp_from_unix_secs};

/// Encodes our messages for one link: MAVLink 2, our ids, a sequence that wraps at 256, signed
/// with the link's key if it has one.
#[derive(Debug)]
pub struct Sender {
    system_id: u8,
    component_id: u8,
    sequence: u8,
    signer: Option<Signer>,
}

impl Sender {
    pub fn new(system_id: u8, component_id: u8, signer: Option<Signer>) -> Self {
        Self {
            system_id,
            component_id,
            sequence: 0,
            signer,
        }
    }

    /// The header of the next frame (the sequence advances).
    pub fn next_header(&mut self) -> MavHeader {
        self.sequence = self.sequence.wrapping_add(1);
        MavHeader {
            system_id: u32::from(self.system_id),
            component_id: self.component_id,
            sequence: self.sequence,
        }
    }

    /// One frame of `message`; `unix_secs` (the wall clock) stamps a signature.
    pub fn encode(&mut self, message: &MavMessage, unix_secs: f64) -> Vec<u8> {
        let header = self.next_header();
        match self.signer.as_mut() {
            Some(signer) => signer.encode(header, message, timestamp_from_unix_secs(unix_secs)),
            None => encode(MavlinkVersion::V2, header, message),
        }
    }
}

#[cfg(test)]
mod tests {
    use mavlink::dialects::common::HEARTBEAT_DATA;

    use super::*;
    use crate::signing::{Check, SigningKey, Verifier};
    use crate::{DecodeStats, decode_datagram};

    fn heartbeat() -> MavMessage {
        MavMessage::HEARTBEAT(HEARTBEAT_DATA::default())
    }

    #[test]
    fn frames_carry_our_ids_and_a_wrapping_sequence() {
        let mut sender = Sender::new(3, 1, None);
        let mut stats = DecodeStats::default();
        let sequences: Vec<u8> = (0..300)
            .map(|_| {
                let frames = decode_datagram(&sender.encode(&heartbeat(), 0.0), &mut stats);
                assert_eq!(frames[0].header.system_id, 3);
                assert_eq!(frames[0].header.component_id, 1);
                assert!(!frames[0].signed);
                frames[0].header.sequence
            })
            .collect();
        assert_eq!(sequences[0], 1);
        assert_eq!(sequences[254], 255);
        assert_eq!(sequences[255], 0);
        assert_eq!(stats.errors(), 0);
    }

    #[test]
    fn a_signed_sender_signs_with_the_time_given() {
        let key = SigningKey::from_file_text("a passphrase").unwrap();
        let mut sender = Sender::new(1, 1, Some(Signer::new(key.clone(), 1)));
        let mut verifier = Verifier::new(key);
        let unix_secs = 1.8e9;
        let bytes = sender.encode(&heartbeat(), unix_secs);
        assert_eq!(verifier.check(&bytes), Check::Valid);
        // A clock that steps back still signs newer frames: the signer keeps time going forward.
        let later = sender.encode(&heartbeat(), unix_secs - 1.0);
        assert_eq!(verifier.check(&later), Check::Valid);
        assert_eq!(verifier.check(&later), Check::Replayed);
    }
}
