//! The one policy loader every binary uses: `heuristic` or a policy file, refused with the file
//! named.

use std::path::{Path, PathBuf};

use crate::error::PolicyError;
use crate::heuristic::{Heuristic, HeuristicGains};
use crate::observation::Policy;
use crate::policy_file::{PolicyFile, PolicyFileError};

/// What to fly: the seed's controller, or a policy file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum PolicySource {
    /// `heuristic`: the seed's controller with the configured gains.
    Heuristic,
    /// Any other text: a policy file path.
    File(PathBuf),
}

impl PolicySource {
    /// `heuristic` or a path, as the `--policy` flags take it.
    pub fn parse(text: &str) -> Self {
        if text == "heuristic" {
            PolicySource::Heuristic
        } else {
            PolicySource::File(PathBuf::from(text))
        }
    }

    /// The file, when the source is one.
    pub fn path(&self) -> Option<&Path> {
        match self {
            PolicySource::Heuristic => None,
            PolicySource::File(path) => Some(path),
        }
    }
}

/// Why a policy could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    #[error("reading policy file {path}")]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("policy file {path}")]
    File {
        path: PathBuf,
        #[source]
        source: PolicyFileError,
    },
    #[error("heuristic gains")]
    Gains(#[source] PolicyError),
}

impl LoadError {
    /// Why, without the file name (for messages that name the file already).
    pub fn reason(&self) -> String {
        match self {
            LoadError::Read { source, .. } => source.to_string(),
            LoadError::File { source, .. } => source.to_string(),
            LoadError::Gains(source) => source.to_string(),
        }
    }
}

/// Reads and fully checks a policy file.
pub fn load_file(path: &Path) -> Result<PolicyFile, LoadError> {
    let text = std::fs::read_to_string(path).map_err(|source| LoadError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    PolicyFile::from_json_str(&text).map_err(|source| LoadError::File {
        path: path.to_path_buf(),
        source,
    })
}

/// The policy `source` names; `gains` are the heuristic's when it is `heuristic`.
pub fn load(source: &PolicySource, gains: HeuristicGains) -> Result<Box<dyn Policy>, LoadError> {
    match source {
        PolicySource::Heuristic => Ok(Box::new(Heuristic::new(gains).map_err(LoadError::Gains)?)),
        PolicySource::File(path) => {
            load_file(path)?
                .to_policy()
                .map_err(|source| LoadError::File {
                    path: path.clone(),
                    source,
                })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A file in a folder that is removed when the returned guard drops.
    fn temp_file(name: &str, text: &str) -> (tempfile::TempDir, PathBuf) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(name);
        std::fs::write(&path, text).unwrap();
        (dir, path)
    }

    #[test]
    fn heuristic_or_a_path() {
        assert_eq!(PolicySource::parse("heuristic"), PolicySource::Heuristic);
        let file = PolicySource::parse("policies/neural.json");
        assert_eq!(file.path(), Some(Path::new("policies/neural.json")));
        let policy = load(&PolicySource::Heuristic, HeuristicGains::default()).unwrap();
        assert_eq!(policy.name(), "heuristic");
    }

    #[test]
    fn a_heuristic_file_loads() {
        let (_dir, path) = temp_file(
            "heuristic.json",
            r#"{"kind": "heuristic", "format_version": 1, "gains": {"ky": 1.0, "kx": 0.5, "abs_pitch_delta": 0.1, "abs_thrust_delta": 0.3}}"#,
        );
        let policy = load(&PolicySource::File(path), HeuristicGains::default()).unwrap();
        assert_eq!(policy.name(), "heuristic");
    }

    #[test]
    fn errors_name_the_file_once_and_the_reason_apart() {
        let missing = PolicySource::File(PathBuf::from("/nonexistent/p.json"));
        let Err(error) = load(&missing, HeuristicGains::default()) else {
            panic!("a missing file loads")
        };
        assert_eq!(error.to_string(), "reading policy file /nonexistent/p.json");
        assert!(!error.reason().contains("p.json"), "{}", error.reason());
        let (_dir, broken) = temp_file("broken.json", "{\"kind\": \"neural\"");
        let error = load_file(&broken).unwrap_err();
        assert!(matches!(error, LoadError::File { .. }));
        assert!(
            error.reason().starts_with("not valid JSON"),
            "{}",
            error.reason()
        );
    }
}
