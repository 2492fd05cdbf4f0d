//! The finite-element beam on its moving support: the virtual experiment (in place of the
//! paper's ANSYS APDL model). Euler-Bernoulli Hermite-cubic elements with consistent mass, a
//! tip point mass, clamped on the cart ([`model`]); modal reduction with the base kept physical,
//! stepped exactly in its linear part ([`plant`]); the mode count chosen by convergence
//! ([`modes`]); strain gauges and the least-squares tip estimate (P21) ([`gauges`]).
//!
//! Monte Carlo builds one [`FeModel`] per parameter draw (the eigen-decomposition is the
//! expensive part: [`FeModel::build_lowest`] takes ~3 ms for the few modes kept, the dense
//! [`FeModel::build`] of all 200 ~25 ms) and plants from it with [`FePlant::from_model`], with a
//! mode count chosen once on the nominal plant ([`choose_modes`]).
pub mod gauges;
pub mod model;
pub mod modes;
pub mod plant;

pub use gauges::{
    calibrate_gauges, calibrate_gauges_with, estimate_tip, FitStats, GaugeCalibration,
};
pub use model::{exact_frequencies_hz, FeModel};
pub use modes::{choose_modes, ConvergenceRow, ModeConvergence};
pub use plant::FePlant;
use serde::{Deserialize, Serialize};

/// Options of the finite-element beam.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FeOptions {
    /// Number of Hermite beam elements (nodes = elements + 1, numbered 1.. from the clamp).
    pub elements: usize,
    /// Modes kept in the modal model; 0 chooses by convergence (adding a mode changes the tip
    /// response by less than `mode_tolerance` relative).
    pub modes: usize,
    /// Convergence tolerance of the automatic mode count.
    #[serde(default = "default_mode_tolerance")]
    pub mode_tolerance: f64,
    /// Elements carrying the two strain gauges, numbered from 1 at the clamp (element j spans
    /// nodes j and j+1): the paper's gauges between nodes 30-31 and 70-71 are elements 30, 70.
    pub gauge_elements: [usize; 2],
}

fn default_mode_tolerance() -> f64 {
    1e-4
}

/// Errors building or running the finite-element beam (each carries the numbers).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FeError {
    /// A parameter or option is out of its valid range.
    #[error("finite-element beam: `{field}` = {value}: {reason}")]
    Invalid {
        /// The parameter or option.
        field: String,
        /// Its value.
        value: f64,
        /// Why it is rejected.
        reason: &'static str,
    },
    /// A matrix that must be symmetric positive definite is not.
    #[error("finite-element beam: the {what} is not positive definite")]
    NotPositiveDefinite {
        /// Which matrix.
        what: &'static str,
    },
    /// More modes asked for than the beam has degrees of freedom (or none).
    #[error(
        "finite-element beam: {requested} modes requested, the beam has {available} (at least 1)"
    )]
    ModeCount {
        /// Modes requested.
        requested: usize,
        /// Degrees of freedom of the beam.
        available: usize,
    },
    /// The exact discrete transition over one substep is not finite.
    #[error("finite-element beam: the transition matrix over dt = {dt:e} s is not finite")]
    Transition {
        /// The substep, s.
        dt: f64,
    },
    /// The automatic mode count did not converge.
    #[error("finite-element beam: the tip response did not converge to {tolerance:e} with up to {tried} modes (last relative change {last_change:e})")]
    NoConvergence {
        /// Modes tried.
        tried: usize,
        /// The tolerance asked for.
        tolerance: f64,
        /// The last relative change measured.
        last_change: f64,
    },
    /// A forced run used for the mode count or the gauge calibration diverged.
    #[error("finite-element beam: the {what} run diverged at sample {sample}")]
    Diverged {
        /// Which run.
        what: &'static str,
        /// Sample index.
        sample: usize,
    },
}

impl crate::error::ExitStatus for FeError {
    /// Never: the experiment's values were checked by config (as today: exit code 1).
    fn is_user_input(&self) -> bool {
        false
    }
}

/// The model and mode count `fe` asks for: the lowest modes by subspace iteration (enough for
/// the automatic count to converge, the full dense solution if it needs more), and
/// `fe.modes`, or the count chosen by [`choose_modes`] when `fe.modes == 0`.
pub fn model_and_modes(
    p: &crate::plant::PhysicalParams,
    fe: &FeOptions,
    sample_period: f64,
    substeps: usize,
) -> Result<(FeModel, usize), FeError> {
    let dofs = 2 * fe.elements;
    if fe.modes > 0 {
        return Ok((
            FeModel::build_lowest(p, fe, fe.modes.min(dofs.max(1)))?,
            fe.modes,
        ));
    }
    let low = FeModel::build_lowest(p, fe, 16.min(dofs.max(1)))?;
    match choose_modes(&low, fe.mode_tolerance, sample_period, substeps) {
        Ok(c) => Ok((low, c.chosen)),
        Err(FeError::NoConvergence { .. }) if low.modes_available() < dofs => {
            let full = FeModel::build(p, fe)?;
            let c = choose_modes(&full, fe.mode_tolerance, sample_period, substeps)?;
            Ok((full, c.chosen))
        }
        Err(e) => Err(e),
    }
}
