//! Child processes: killed when dropped, waited for with a timeout, interrupted as Ctrl-C;
//! their output as text.

use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

/// Kills the child when dropped, so a failing test leaves no process behind.
#[derive(Debug)]
pub struct Guard(pub Child);

impl Drop for Guard {
    fn drop(&mut self) {
        // The whole group when the child leads one (see interrupt_and_wait), so a launcher's
        // children do not outlive a failed test; otherwise that kill finds no group.
        let pid = self.0.id().to_string();
        let _ = Command::new("kill")
            .args(["-KILL", "--", &format!("-{pid}")])
            .stderr(Stdio::null())
            .status();
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

pub fn wait_with_timeout(mut child: Child, timeout: Duration) -> Output {
    let deadline = Instant::now() + timeout;
    loop {
        match child.try_wait().expect("poll child") {
            Some(_) => return child.wait_with_output().expect("collect output"),
            None if Instant::now() >= deadline => {
                let _ = child.kill();
                let out = child.wait_with_output().expect("collect output");
                panic!(
                    "script timed out after {timeout:?}\nstdout:\n{}\nstderr:\n{}",
                    String::from_utf8_lossy(&out.stdout),
                    String::from_utf8_lossy(&out.stderr)
                );
            }
            // Polling a child process: there is no message to await here.
            None => std::thread::sleep(Duration::from_millis(20)),
        }
    }
}

pub fn stdout(out: &Output) -> String {
    String::from_utf8_lossy(&out.stdout).into_owned()
}

pub fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// stdout and stderr, for assertion messages.
pub fn describe(out: &Output) -> String {
    format!(
        "exit {:?}\nstdout:\n{}\nstderr:\n{}",
        out.status.code(),
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

/// SIGINT (as Ctrl-C) to the process group `child` leads (spawned with `process_group(0)`)
/// and wait for it to exit. The group, as a terminal's Ctrl-C, so a launcher (the
/// rerun-sdk's Python `rerun` script) and the program under it both hear it. A child that
/// inherited SIGINT ignored (from a shell without job control) must reset it first: see
/// tests/tests/recording.rs.
pub fn interrupt_and_wait(child: &mut Child) {
    let pid = child.id().to_string();
    let _ = Command::new("kill")
        .args(["-INT", "--", &format!("-{pid}")])
        .status();
    let deadline = Instant::now() + Duration::from_secs(10);
    while child.try_wait().ok().flatten().is_none() {
        assert!(
            Instant::now() < deadline,
            "process group {pid} still running 10 s after SIGINT"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}
