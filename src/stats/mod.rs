//! The statistics engine: histograms, 1-D and 2-D Gaussian kernel density estimates (linear
//! binning onto a fine grid, zero-padded FFT convolution), bandwidth rules (robust `auto`
//! default, ISJ, robust Silverman, scipy's Scott and Silverman, a numeric factor), mergeable accumulators and an exact direct-sum oracle. It knows
//! nothing of control: every function takes plain samples or an accumulator of them.
//!
//! The data path for a Monte Carlo study:
//!
//! ```text
//! Grid1/Grid2 fixed up front (config or deterministic pilot)
//!   -> Accumulator1/Accumulator2 per run, thread or shard (integer cells: merge is exact)
//!   -> merge in any order (bit-identical), serialise partial results as JSON
//!   -> Kde1/Kde2::from_accumulator: bandwidth from the merged moments, FFT convolution
//!   -> quantiles, box and quadrant masses, highest-density regions
//! ```
//!
//! For one sample held in memory, [`kde1()`] and [`kde2()`] choose the grid from the data.
pub mod accum;
pub mod bandwidth;
pub mod binomial;
pub mod exact;
mod fft;
pub mod fixed;
pub mod grid;
pub mod hist;
pub mod kde1;
pub mod kde2;
pub mod npy;
pub mod quantile;
pub mod robust;
pub mod seeds;
pub mod subset;

pub use accum::{Accumulator1, Accumulator2};
pub use bandwidth::{Bandwidth1, Bandwidth2, BandwidthRule, RobustScatter};
pub use fixed::{Moments1, Moments2};
pub use grid::{Grid1, Grid2};
pub use hist::{Histogram1, Histogram2};
pub use kde1::{kde1, Bounds, Kde1, Kde1Options};
pub use kde2::{kde2, Kde2, Kde2Options};

/// Errors of the statistics engine; each carries the numbers that caused it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StatsError {
    /// A grid needs finite limits `lo < hi` and at least two nodes.
    #[error(
        "invalid grid: lo = {lo}, hi = {hi}, nodes = {nodes} (need finite lo < hi, nodes >= 2)"
    )]
    InvalidGrid {
        /// Lower limit.
        lo: f64,
        /// Upper limit.
        hi: f64,
        /// Number of nodes.
        nodes: usize,
    },
    /// Two accumulators or histograms on different grids cannot be merged.
    #[error("cannot merge: grids differ ({left} vs {right})")]
    GridMismatch {
        /// The receiving grid, described.
        left: String,
        /// The other grid, described.
        right: String,
    },
    /// Fewer samples than the estimate needs.
    #[error("too few samples: {n} (need at least {needed})")]
    TooFewSamples {
        /// Samples seen (inside and outside the grid).
        n: u64,
        /// Samples needed.
        needed: u64,
    },
    /// The data have zero (or negative, from rounding) variance along an axis.
    #[error("zero variance along axis {axis} (variance {variance:e}): no bandwidth rule applies")]
    ZeroVariance {
        /// 0 for x, 1 for y.
        axis: usize,
        /// The variance found.
        variance: f64,
    },
    /// The 2-D data covariance is singular (perfectly correlated data).
    #[error("singular covariance (determinant {det:e}): the data lie on a line")]
    SingularCovariance {
        /// The determinant found.
        det: f64,
    },
    /// A bandwidth factor, `adjust` or a bandwidth that is not a finite positive number.
    #[error("invalid bandwidth {what} = {value}: must be finite and > 0")]
    InvalidBandwidth {
        /// Which parameter.
        what: &'static str,
        /// Its value.
        value: f64,
    },
    /// A bandwidth rule name that is not known.
    #[error(
        "unknown bandwidth `{0}`: expected auto, isj, robust-silverman, scott, silverman or a positive number"
    )]
    UnknownBandwidth(String),
    /// A rule that needs the sample (quantiles, binned data), asked of moments alone.
    #[error("the `{0}` bandwidth needs the sample or its binned grid, not only its moments")]
    NeedsSample(BandwidthRule),
    /// ISJ is a 1-D rule.
    #[error("the ISJ bandwidth is defined in 1-D only")]
    IsjIn2d,
    /// The ISJ fixed-point equation has no root on the searched interval.
    #[error(
        "ISJ: no root of the fixed-point equation in t <= {t_max} (data too few or too spiky)"
    )]
    IsjNoRoot {
        /// Largest t searched (in units of the squared grid length).
        t_max: f64,
    },
    /// A weight that is negative or not finite.
    #[error("invalid weight {weight} at index {index}: weights must be finite and >= 0")]
    InvalidWeight {
        /// Index of the sample.
        index: usize,
        /// The weight.
        weight: f64,
    },
    /// A sample that is not finite (NaN or infinite).
    #[error("non-finite sample {value} at index {index}")]
    NonFinite {
        /// Index of the sample.
        index: usize,
        /// The value.
        value: f64,
    },
    /// Samples and weights (or x and y) of different lengths.
    #[error("length mismatch: {left} vs {right}")]
    LengthMismatch {
        /// First length.
        left: usize,
        /// Second length.
        right: usize,
    },
    /// A reflection bound that is not an edge of the accumulator's grid, or data beyond it.
    #[error("bound {bound} is not usable: {reason}")]
    InvalidBound {
        /// The bound.
        bound: f64,
        /// Why.
        reason: String,
    },
    /// A probability outside [0, 1] (quantile, HDR mass).
    #[error("probability {0} outside [0, 1]")]
    InvalidProbability(f64),
    /// No weight on the grid: nothing to estimate from.
    #[error("no weight inside the grid")]
    Empty,
}

impl crate::error::ExitStatus for StatsError {
    /// Never: the statistics see only numbers the layers above checked.
    fn is_user_input(&self) -> bool {
        false
    }
}
