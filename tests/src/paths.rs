//! Where things are: the built binaries, the repository, the shipped policies, the venv's
//! Python, and the test folders every file a test writes goes into.

use std::path::{Path, PathBuf};

/// A built binary of the workspace (`scripts/test` builds them before testing).
pub fn bin(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    let dir = exe
        .parent()
        .and_then(Path::parent)
        .expect("target/<profile>/deps");
    let path = dir.join(name);
    assert!(
        path.exists(),
        "{} is missing: build the binaries first (`cargo build --workspace --bins`, as scripts/test does)",
        path.display()
    );
    path
}

/// The repository root. The crate's folder is read when the test runs (cargo and nextest set
/// it): a test binary cargo reuses from a clone elsewhere, sharing the target directory, reads
/// this clone's files.
pub fn repo() -> PathBuf {
    let manifest_dir =
        std::env::var("CARGO_MANIFEST_DIR").unwrap_or_else(|_| env!("CARGO_MANIFEST_DIR").into());
    Path::new(&manifest_dir)
        .parent()
        .expect("repo root")
        .to_path_buf()
}

/// A shipped policy file, `policies/<name>.json`.
pub fn shipped_policy(name: &str) -> String {
    let path = repo().join("policies").join(format!("{name}.json"));
    assert!(
        path.exists(),
        "{} is missing (scripts/train-policies makes it)",
        path.display()
    );
    path.to_str().expect("UTF-8 path").to_owned()
}

/// The Python of the pinned venv (`SITL_PYTHON`, set by scripts/test).
pub fn python() -> PathBuf {
    let path = std::env::var_os("SITL_PYTHON").map(PathBuf::from).expect(
        "SITL_PYTHON is not set: run the tests with scripts/test, which makes the venv of gcs-scripts/requirements.txt",
    );
    assert!(
        path.exists(),
        "SITL_PYTHON={} does not exist",
        path.display()
    );
    path
}

/// A fresh folder for one test's files, removed (with everything in it) when dropped; it
/// derefs to its path. Declare it before the processes that use it, so they stop first.
#[derive(Debug)]
pub struct TestDir(tempfile::TempDir);

impl std::ops::Deref for TestDir {
    type Target = Path;
    fn deref(&self) -> &Path {
        self.0.path()
    }
}

impl AsRef<Path> for TestDir {
    fn as_ref(&self) -> &Path {
        self.0.path()
    }
}

/// A fresh [`TestDir`] named after the test (`sitl-NAME-XXXXXX` in the temp folder).
pub fn temp_dir(name: &str) -> TestDir {
    TestDir(
        tempfile::Builder::new()
            .prefix(&format!("sitl-{name}-"))
            .tempdir()
            .expect("create a temp dir"),
    )
}

/// `--state-dir` in `dir` for one autopilot: every autopilot a test starts keeps its state
/// in a test folder, never in the clone or the user's state directory.
pub fn state_dir_args(dir: &Path) -> [String; 2] {
    [
        "--state-dir".to_owned(),
        dir.join("state").to_str().expect("a UTF-8 path").to_owned(),
    ]
}
