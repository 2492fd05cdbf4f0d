//! How a batch reports its progress without knowing the terminal: the batches of this layer
//! take a [`Progress`], the command layer passes one that draws bars on stderr
//! (`crate::commands::progress::Terminal`), library callers and tests pass [`Silent`].
//! Ticks come from the worker threads, so both traits are `Sync`.

/// A counter or spinner started by [`Progress`]: ticked from any thread, finished once.
pub trait Ticker: Send + Sync {
    /// `n` more steps done.
    fn inc(&self, n: u64);
    /// The work is done: remove the bar.
    fn finish(&self);
}

/// Where a batch reports progress.
pub trait Progress: Sync {
    /// A counted task of `len` steps of `what` (`runs`, `points`, `evaluations`, ...).
    fn bar(&self, len: u64, what: &str) -> Box<dyn Ticker>;
    /// Work of unknown length, labelled `what`.
    fn spinner(&self, what: &str) -> Box<dyn Ticker>;
}

/// No progress shown (library callers, tests, `--quiet`).
#[derive(Clone, Copy, Debug, Default)]
pub struct Silent;

struct NoTicks;

impl Ticker for NoTicks {
    fn inc(&self, _: u64) {}
    fn finish(&self) {}
}

impl Progress for Silent {
    fn bar(&self, _: u64, _: &str) -> Box<dyn Ticker> {
        Box::new(NoTicks)
    }
    fn spinner(&self, _: &str) -> Box<dyn Ticker> {
        Box::new(NoTicks)
    }
}
