//! The Monte Carlo engine: uncertainty specifications, unit-cube samplers and per-run seeds,
//! the parallel runner, shards and their merge.
pub mod check;
pub mod cmd;
pub mod incremental;
pub mod runner;
pub mod sampling;
pub mod uncertainty;
