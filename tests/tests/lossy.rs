//! A lossy link between pymavlink and the autopilot: a UDP proxy that drops 20% of datagrams,
//! duplicates 10% and reorders 10% (seeded, so a failure replays). Uploads still complete,
//! and what is stored and downloaded is exactly the last complete upload.

#![allow(
    clippy::unwrap_used,
    reason = "a panic in a test helper is a test failure"
)]

use std::net::{SocketAddr, UdpSocket};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Duration;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sitl_tests::*;

/// Forwards between the autopilot (which sends to `autopilot_side`) and a pymavlink client
/// listening on `client_port`, mangling datagrams both ways.
struct LossyProxy {
    stop: Arc<AtomicBool>,
    pub dropped: Arc<AtomicU64>,
    pub forwarded: Arc<AtomicU64>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl LossyProxy {
    fn start(autopilot_side: u16, client_port: u16, seed: u64) -> LossyProxy {
        let from_autopilot = UdpSocket::bind(("127.0.0.1", autopilot_side)).unwrap();
        from_autopilot
            .set_read_timeout(Some(Duration::from_millis(5)))
            .unwrap();
        let to_client = UdpSocket::bind("127.0.0.1:0").unwrap();
        to_client
            .set_read_timeout(Some(Duration::from_millis(5)))
            .unwrap();
        let client: SocketAddr = format!("127.0.0.1:{client_port}").parse().unwrap();
        let stop = Arc::new(AtomicBool::new(false));
        let dropped = Arc::new(AtomicU64::new(0));
        let forwarded = Arc::new(AtomicU64::new(0));
        let (stop2, dropped2, forwarded2) = (stop.clone(), dropped.clone(), forwarded.clone());
        let thread = std::thread::spawn(move || {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let mut autopilot: Option<SocketAddr> = None;
            // One held-back datagram per direction, released after the next one (reordering),
            // or after 20 ms if none comes.
            let mut held: [Option<(Vec<u8>, std::time::Instant)>; 2] = [None, None];
            let mut buffer = [0u8; 4096];
            while !stop2.load(Ordering::Relaxed) {
                let mut inbound = Vec::new();
                if let Ok((n, from)) = from_autopilot.recv_from(&mut buffer) {
                    autopilot = Some(from);
                    inbound.push((0usize, buffer[..n].to_vec()));
                }
                if let Ok((n, _)) = to_client.recv_from(&mut buffer) {
                    inbound.push((1usize, buffer[..n].to_vec()));
                }
                for (direction, bytes) in inbound {
                    let send = |bytes: &[u8]| match direction {
                        0 => drop(to_client.send_to(bytes, client)),
                        _ => {
                            if let Some(to) = autopilot {
                                drop(from_autopilot.send_to(bytes, to));
                            }
                        }
                    };
                    let roll: f64 = rng.random();
                    if roll < 0.2 {
                        dropped2.fetch_add(1, Ordering::Relaxed);
                        continue;
                    }
                    forwarded2.fetch_add(1, Ordering::Relaxed);
                    if roll < 0.3 && held[direction].is_none() {
                        held[direction] = Some((bytes, std::time::Instant::now()));
                        continue;
                    }
                    send(&bytes);
                    if roll < 0.4 {
                        send(&bytes); // duplicated
                    }
                    if let Some((late, _)) = held[direction].take() {
                        send(&late);
                    }
                }
                for (direction, slot) in held.iter_mut().enumerate() {
                    if slot
                        .as_ref()
                        .is_some_and(|(_, at)| at.elapsed() > Duration::from_millis(20))
                    {
                        let (late, _) = slot.take().unwrap();
                        match direction {
                            0 => drop(to_client.send_to(&late, client)),
                            _ => {
                                if let Some(to) = autopilot {
                                    drop(from_autopilot.send_to(&late, to));
                                }
                            }
                        }
                    }
                }
            }
        });
        LossyProxy {
            stop,
            dropped,
            forwarded,
            thread: Some(thread),
        }
    }
}

impl Drop for LossyProxy {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

#[test]
fn uploads_over_a_lossy_link_complete_and_are_never_mixed() {
    let stack = Stack::start("heuristic", 1);
    let client_port = free_udp_port();
    let proxy = LossyProxy::start(stack.gcs_ports[0], client_port, 20261214);
    let connect = format!("udpin:127.0.0.1:{client_port}");
    let dir = temp_dir("lossy");
    let first: Vec<(f64, f64)> = (0..12).map(|i| (-0.6 + 0.1 * f64::from(i), 0.2)).collect();
    let second: Vec<(f64, f64)> = (0..9).map(|i| (0.5 - 0.1 * f64::from(i), -0.3)).collect();
    for points in [&first, &second] {
        let csv = waypoints_csv(&dir, "wp.csv", points);
        let up = upload(
            &connect,
            &csv,
            &["--no-start", "--timeout", "120"],
            Duration::from_secs(150),
        );
        assert!(up.status.success(), "{}", describe(&up));
    }
    let down = script(
        "download_mission.py",
        &["--connect", &connect],
        Duration::from_secs(150),
    );
    assert!(down.status.success(), "{}", describe(&down));
    let expected: Vec<String> = std::iter::once(format!("count {}", second.len()))
        .chain(
            second
                .iter()
                .enumerate()
                .map(|(i, (x, y))| format!("{i},1,{x:.4},{y:.4}")),
        )
        .collect();
    assert_eq!(stdout(&down).lines().collect::<Vec<_>>(), expected);
    let (dropped, forwarded) = (
        proxy.dropped.load(Ordering::Relaxed),
        proxy.forwarded.load(Ordering::Relaxed),
    );
    eprintln!("lossy proxy: {dropped} dropped, {forwarded} forwarded");
    assert!(dropped > 10, "the link was not lossy: {dropped} dropped");
}
