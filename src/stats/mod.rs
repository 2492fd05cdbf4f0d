//! The statistics engine: histograms, 1-D and 2-D Gaussian kernel density estimates (binned
//! and FFT-convolved), bandwidth rules, mergeable accumulators. It knows nothing of control.
pub mod cmd;
