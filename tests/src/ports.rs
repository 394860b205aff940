//! Ports for listeners that start later (from below the kernel's ephemeral range), and the
//! sockets the tests own.

use std::net::UdpSocket;
use std::time::{Duration, Instant};

/// A UDP port on 127.0.0.1 for a listener that starts later (a GCS the autopilot sends to).
///
/// Handing over an OS-chosen port means binding, dropping and letting the listener rebind it,
/// and in between any `bind(0)` (another test's sim link, a script's socket) may be given the
/// same port. So the port comes from below the kernel's ephemeral range, which `bind(0)` never
/// hands out, and no port is handed out twice by this process ([`handed_out_port`]).
pub fn free_udp_port() -> u16 {
    handed_out_port(|port| UdpSocket::bind(("127.0.0.1", port)).is_ok())
}

/// The first port below the ephemeral range, from an offset by process id (so concurrent test
/// processes start apart), that this process never handed out and `free` says is free.
fn handed_out_port(free: impl Fn(u16) -> bool) -> u16 {
    use std::sync::Mutex;
    static HANDED_OUT: Mutex<Vec<u16>> = Mutex::new(Vec::new());
    let ephemeral_low: u16 = std::fs::read_to_string("/proc/sys/net/ipv4/ip_local_port_range")
        .ok()
        .and_then(|range| range.split_whitespace().next()?.parse().ok())
        .unwrap_or(32768);
    let low = 10_000u16.min(ephemeral_low / 2);
    let span = u32::from(ephemeral_low - low);
    let start = (std::process::id() * 97) % span;
    let mut handed_out = HANDED_OUT.lock().unwrap_or_else(|e| e.into_inner());
    (0..span)
        .map(|i| low + ((start + i) % span) as u16)
        .find(|port| !handed_out.contains(port) && free(*port))
        .inspect(|port| handed_out.push(*port))
        .expect("a free port below the ephemeral range")
}

/// A UDP socket on 127.0.0.1:`port` (0: a free one) whose reads give up after 200 ms, so
/// wait loops can check their deadline.
pub fn local_socket(port: u16) -> UdpSocket {
    let socket = UdpSocket::bind(("127.0.0.1", port)).expect("bind a local UDP port");
    socket
        .set_read_timeout(Some(Duration::from_millis(200)))
        .expect("read timeout");
    socket
}

/// The next datagram on `socket` (one made by [`local_socket`]), waiting up to 10 s however
/// loaded the machine: its length in `buffer` and its sender.
pub fn receive_any(socket: &UdpSocket, buffer: &mut [u8]) -> (usize, std::net::SocketAddr) {
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        if let Ok(received) = socket.recv_from(buffer) {
            return received;
        }
        assert!(
            Instant::now() < deadline,
            "nothing arrived on {:?} within 10 s",
            socket.local_addr()
        );
    }
}

/// A TCP port on 127.0.0.1 for a server that starts later (see [`free_udp_port`]).
pub fn free_tcp_port() -> u16 {
    handed_out_port(|port| std::net::TcpListener::bind(("127.0.0.1", port)).is_ok())
}

/// Waits until something accepts TCP connections on the port (a server that just started).
pub fn wait_for_tcp(port: u16) {
    let deadline = Instant::now() + Duration::from_secs(30);
    while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
        assert!(
            Instant::now() < deadline,
            "nothing listens on port {port} after 30 s"
        );
        // Polling a port that has no other way to announce itself.
        std::thread::sleep(Duration::from_millis(50));
    }
}
