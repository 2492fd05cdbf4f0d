//! The Monte Carlo layer's error: [`McError`], with the errors of the layers below chained
//! (`#[source]` / `#[from]`), and [`StepContext`] to name the step that failed.
use crate::config::ConfigError;
use crate::controller::ControllerError;
use crate::error::ExitStatus;
use crate::io::IoError;
use crate::plant::fe::FeError;
use crate::sim::SimError;
use crate::stability::RobustError;
use crate::stats::StatsError;

/// The results of the Monte Carlo layer.
pub type McResult<T> = Result<T, McError>;

/// Errors of the Monte Carlo batches (check, compare, sweep, sensitivity, worst, fragility,
/// tune, validation), of their shard parts and of the files they read.
#[derive(Debug, thiserror::Error)]
pub enum McError {
    /// Bad input from the user: a flag, a part file, a table column, a level; the message
    /// names it and why (exit code 2).
    #[error("{0}")]
    Input(String),
    /// A step of a batch failed; `step` names it (`Theorem 2`, `running lqr`, ...), the cause
    /// is chained.
    #[error("{step}")]
    Step {
        /// The step.
        step: String,
        /// The cause.
        #[source]
        source: Box<McError>,
    },
    /// A batch that cannot go on for a reason that is not the user's (a worker thread
    /// panicked, a file lacks what a validation case edits): exit code 1.
    #[error("{0}")]
    Failed(String),
    /// A CSV table could not be written.
    #[error(transparent)]
    Csv(#[from] csv::Error),
    /// The experiment (or a specification checked by config).
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// Building a run (FE beam, gauges, baselines).
    #[error(transparent)]
    Sim(#[from] SimError),
    /// A controller design.
    #[error(transparent)]
    Controller(#[from] ControllerError),
    /// The FE beam.
    #[error(transparent)]
    Fe(#[from] FeError),
    /// A statistic.
    #[error(transparent)]
    Stats(#[from] StatsError),
    /// The robust (Theorem 2) analysis.
    #[error(transparent)]
    Robust(#[from] RobustError),
    /// An output folder or file.
    #[error(transparent)]
    Io(#[from] IoError),
    /// JSON encoding or decoding.
    #[error(transparent)]
    Json(#[from] serde_json::Error),
    /// TOML encoding (an edited experiment).
    #[error(transparent)]
    Toml(#[from] toml::ser::Error),
}

impl ExitStatus for McError {
    /// Bad input ([`McError::Input`], a [`ConfigError`], a refused output folder), also when
    /// wrapped in a [`McError::Step`].
    fn is_user_input(&self) -> bool {
        match self {
            McError::Input(_) => true,
            McError::Step { source, .. } => source.is_user_input(),
            McError::Failed(_) | McError::Csv(_) => false,
            McError::Config(e) => e.is_user_input(),
            McError::Sim(e) => e.is_user_input(),
            McError::Controller(e) => e.is_user_input(),
            McError::Fe(e) => e.is_user_input(),
            McError::Stats(e) => e.is_user_input(),
            McError::Robust(e) => e.is_user_input(),
            McError::Io(e) => e.is_user_input(),
            McError::Json(_) | McError::Toml(_) => false,
        }
    }
}

/// Name the step that failed: `.step("Theorem 2")`, `.with_step(|| format!("running {k}"))`
/// (the message reads `step: cause`).
pub trait StepContext<T> {
    /// Wrap the error in [`McError::Step`] named `step`.
    fn step(self, step: &str) -> McResult<T>;
    /// Wrap the error in [`McError::Step`] named by `f()` (evaluated only on error).
    fn with_step(self, f: impl FnOnce() -> String) -> McResult<T>;
}

impl<T, E: Into<McError>> StepContext<T> for Result<T, E> {
    fn step(self, step: &str) -> McResult<T> {
        self.with_step(|| step.to_string())
    }

    fn with_step(self, f: impl FnOnce() -> String) -> McResult<T> {
        self.map_err(|e| McError::Step {
            step: f(),
            source: Box::new(e.into()),
        })
    }
}
