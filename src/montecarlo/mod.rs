//! The Monte Carlo engine: uncertainty specifications, unit-cube samplers and per-run seeds,
//! the parallel runner, shards and their merge; parameter sweeps of the check batch and the
//! analysis of recorded time series.
pub mod analyze;
pub mod check;
pub mod compare;
pub mod incremental;
pub mod parts;
pub mod robustness;
pub mod runner;
pub mod sampling;
pub mod sensitivity;
pub mod slurm;
pub mod sobol_indices;
pub mod sweep;
pub mod tune;
pub mod uncertainty;
pub mod validation;
pub mod worst;
