//! Progress reporting without printing: long-running library code reports through this
//! trait, and the binary decides whether and how to draw it (a bar on a terminal, nothing
//! when stderr is redirected or `--quiet` is given).

/// A sink for progress of one long task, shared across rayon threads.
pub trait Progress: Sync {
    /// Announces the total amount of work, in the task's own units (rows, tiles, epochs).
    fn start(&self, task: &str, total: u64);
    /// Reports `done` more units finished.
    fn advance(&self, done: u64);
    /// The task is over.
    fn finish(&self) {}
}

/// Reports nothing: the default for library callers.
#[derive(Clone, Copy, Debug, Default)]
pub struct Silent;

impl Progress for Silent {
    fn start(&self, _task: &str, _total: u64) {}
    fn advance(&self, _done: u64) {}
}
