//! The GCS links' traffic as a MAVLink telemetry log, as MAVProxy and QGroundControl write
//! `.tlog` files: each frame, received or sent, after the time it passed as a big-endian u64
//! of microseconds since 1970. pymavlink's `mavlogdump.py` and MAVExplorer read it. Frames are
//! kept as they were on the wire (signatures included); a datagram's bytes that are not a good
//! frame are left out, as a reader could not resync on them.

use std::io::{self, Write};

/// Writes a telemetry log to `W`.
#[derive(Debug)]
pub struct TlogWriter<W: Write> {
    out: W,
}

impl<W: Write> TlogWriter<W> {
    pub fn new(out: W) -> Self {
        Self { out }
    }

    /// Every good frame of a datagram received at `unix_usec`.
    pub fn received(&mut self, datagram: &[u8], unix_usec: u64) -> io::Result<()> {
        for span in sitl_link::codec::frame_spans(datagram) {
            self.frame(&datagram[span], unix_usec)?;
        }
        Ok(())
    }

    /// A frame sent at `unix_usec` (once, however many links it went to).
    pub fn sent(&mut self, frame: &[u8], unix_usec: u64) -> io::Result<()> {
        self.frame(frame, unix_usec)
    }

    fn frame(&mut self, bytes: &[u8], unix_usec: u64) -> io::Result<()> {
        self.out.write_all(&unix_usec.to_be_bytes())?;
        self.out.write_all(bytes)
    }

    pub fn flush(&mut self) -> io::Result<()> {
        self.out.flush()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::common::{HEARTBEAT_DATA, MavMessage};
    use sitl_link::Sender;

    #[test]
    fn frames_follow_their_big_endian_microseconds_and_garbage_is_left_out() {
        let mut sender = Sender::new(1, 1, None);
        let heartbeat = sender.encode(&MavMessage::HEARTBEAT(HEARTBEAT_DATA::default()), 0.0);
        let mut datagram = vec![0x00, 0x42];
        datagram.extend_from_slice(&heartbeat);
        datagram.extend_from_slice(&heartbeat);
        let mut log = TlogWriter::new(Vec::new());
        log.received(&datagram, 0x0102_0304_0506_0708).unwrap();
        log.sent(&heartbeat, 1).unwrap();
        let mut expected = Vec::new();
        for stamp in [0x0102_0304_0506_0708u64, 0x0102_0304_0506_0708, 1] {
            expected.extend_from_slice(&stamp.to_be_bytes());
            expected.extend_from_slice(&heartbeat);
        }
        assert_eq!(log.out, expected);
    }
}
