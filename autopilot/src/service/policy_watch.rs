//! The policy-file watch: the file the autopilot flies is looked at every [`POLICY_POLL`]; a
//! new version is read once it has stayed unchanged for one look (an in-place write is never
//! read half-written), and flown if it is a valid policy file.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant, SystemTime};

use policy::Policy;

/// How often the policy file is looked at.
pub const POLICY_POLL: Duration = Duration::from_millis(250);

/// What identifies one version of a file: length, modification time, inode.
type Fingerprint = (u64, Option<SystemTime>, u64);

fn fingerprint(path: &Path) -> Option<Fingerprint> {
    let meta = std::fs::metadata(path).ok()?;
    #[cfg(unix)]
    let inode = std::os::unix::fs::MetadataExt::ino(&meta);
    #[cfg(not(unix))]
    let inode = 0;
    Some((meta.len(), meta.modified().ok(), inode))
}

/// What a look at the file found.
pub enum PolicyChange {
    /// A new, valid version: fly it.
    Loaded(Box<dyn Policy>),
    /// A new version that is not a valid policy file, and why.
    Refused(String),
    /// The file is gone (the running policy stays).
    Gone,
}

/// The watched policy file.
#[derive(Debug)]
pub struct PolicyWatch {
    path: PathBuf,
    seen: Option<Fingerprint>,
    /// A version seen changed at the last look, waiting to stay unchanged for one more.
    pending: Option<Option<Fingerprint>>,
    next_poll: Instant,
}

impl std::fmt::Debug for PolicyChange {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PolicyChange::Loaded(policy) => write!(f, "Loaded({})", policy.name()),
            PolicyChange::Refused(reason) => write!(f, "Refused({reason:?})"),
            PolicyChange::Gone => write!(f, "Gone"),
        }
    }
}

impl PolicyWatch {
    /// Watches `path`, whose current version is the one flying.
    pub fn new(path: PathBuf, now: Instant) -> Self {
        Self {
            seen: fingerprint(&path),
            path,
            pending: None,
            next_poll: now + POLICY_POLL,
        }
    }

    /// The file's name, for messages.
    pub fn file_name(&self) -> String {
        self.path.file_name().map_or_else(
            || self.path.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        )
    }

    /// Looks at the file if a poll is due.
    pub fn poll(&mut self, now: Instant) -> Option<PolicyChange> {
        if now < self.next_poll {
            return None;
        }
        self.next_poll = now + POLICY_POLL;
        let current = fingerprint(&self.path);
        if current == self.seen {
            self.pending = None;
            return None;
        }
        if self.pending != Some(current) {
            self.pending = Some(current);
            return None;
        }
        self.pending = None;
        self.seen = current;
        if current.is_none() {
            return Some(PolicyChange::Gone);
        }
        Some(
            match policy::load_file(&self.path).and_then(|file| {
                file.to_policy().map_err(|source| policy::LoadError::File {
                    path: self.path.clone(),
                    source,
                })
            }) {
                Ok(policy) => PolicyChange::Loaded(policy),
                Err(error) => PolicyChange::Refused(error.reason()),
            },
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const HEURISTIC: &str = r#"{"kind": "heuristic", "format_version": 1, "gains": {"ky": 1.0, "kx": 0.5, "abs_pitch_delta": 0.1, "abs_thrust_delta": 0.3}}"#;

    /// A fresh folder, removed when the guard drops.
    fn temp_dir(name: &str) -> tempfile::TempDir {
        tempfile::Builder::new()
            .prefix(&format!("policy-watch-{name}-"))
            .tempdir()
            .unwrap()
    }

    /// Polls at every period from `t` until something changes, up to `polls` looks.
    fn poll_until(watch: &mut PolicyWatch, t: &mut Instant, polls: u32) -> Option<PolicyChange> {
        for _ in 0..polls {
            *t += POLICY_POLL;
            if let Some(change) = watch.poll(*t) {
                return Some(change);
            }
        }
        None
    }

    #[test]
    fn a_new_version_is_read_after_one_unchanged_look() {
        let dir = temp_dir("new");
        let path = dir.path().join("policy.json");
        std::fs::write(&path, HEURISTIC).unwrap();
        let t0 = Instant::now();
        let mut watch = PolicyWatch::new(path.clone(), t0);
        assert_eq!(watch.file_name(), "policy.json");
        let mut t = t0;
        assert!(poll_until(&mut watch, &mut t, 4).is_none(), "unchanged");
        std::fs::write(&path, format!("{HEURISTIC}\n")).unwrap();
        assert!(
            watch.poll(t + POLICY_POLL / 2).is_none(),
            "not due between polls"
        );
        t += POLICY_POLL;
        assert!(watch.poll(t).is_none(), "first look: changed, waits");
        t += POLICY_POLL;
        let Some(PolicyChange::Loaded(policy)) = watch.poll(t) else {
            panic!("second look loads")
        };
        assert_eq!(policy.name(), "heuristic");
        assert!(poll_until(&mut watch, &mut t, 4).is_none(), "read once");
    }

    #[test]
    fn a_file_still_changing_is_not_read() {
        let dir = temp_dir("changing");
        let path = dir.path().join("policy.json");
        std::fs::write(&path, HEURISTIC).unwrap();
        let mut t = Instant::now();
        let mut watch = PolicyWatch::new(path.clone(), t);
        for i in 0..5 {
            // A different half-written file at every look.
            std::fs::write(&path, &HEURISTIC[..20 + i]).unwrap();
            t += POLICY_POLL;
            assert!(watch.poll(t).is_none());
        }
        t += POLICY_POLL;
        assert!(matches!(watch.poll(t), Some(PolicyChange::Refused(_))));
    }

    #[test]
    fn damaged_and_deleted_files_are_reported() {
        let dir = temp_dir("damaged");
        let path = dir.path().join("policy.json");
        std::fs::write(&path, HEURISTIC).unwrap();
        let mut t = Instant::now();
        let mut watch = PolicyWatch::new(path.clone(), t);
        std::fs::write(&path, r#"{"kind": "neural"}"#).unwrap();
        let Some(PolicyChange::Refused(reason)) = poll_until(&mut watch, &mut t, 3) else {
            panic!("refused")
        };
        assert!(reason.contains("format_version"), "{reason}");
        std::fs::remove_file(&path).unwrap();
        assert!(matches!(
            poll_until(&mut watch, &mut t, 3),
            Some(PolicyChange::Gone)
        ));
    }
}
