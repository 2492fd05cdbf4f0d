//! The Monte Carlo engine: uncertainty specifications, unit-cube samplers and per-run seeds,
//! the parallel runner, shards and their merge; parameter sweeps of the check batch and the
//! analysis of recorded time series.
pub mod analyze;
pub mod check;
pub mod compare;
pub mod error;
pub mod fragility;
pub mod incremental;
pub mod parts;
pub mod progress;
pub mod robustness;
pub mod runner;
pub mod runs_csv;
pub mod sampling;
pub mod sensitivity;
pub mod shard;
pub mod sobol_indices;
pub mod summary;
pub mod sweep;
pub mod tune;
/// The uncertainty specifications live with the configuration ([`crate::config::uncertainty`]).
pub use crate::config::uncertainty;
pub mod validation;
pub mod worst;

pub use error::{McError, McResult, StepContext};
