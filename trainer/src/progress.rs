//! Progress reporting for long training runs, kept behind a trait so the learners stay free of
//! terminal I/O (the binary passes a progress bar, tests pass [`Silent`]).

/// Receives the iteration count (episodes or generations) and a short status line.
pub trait Progress: Sync {
    fn update(&self, done: u64, message: &str);
}

/// Reports nothing.
#[derive(Debug, Clone, Copy)]
pub struct Silent;

impl Progress for Silent {
    fn update(&self, _done: u64, _message: &str) {}
}
