//! The finite-element beam on its moving support: the virtual experiment (in place of the
//! paper's ANSYS APDL model). Euler-Bernoulli Hermite-cubic elements with consistent mass, a
//! tip point mass, clamped on the cart; modal reduction with the base kept physical; strain
//! gauges and the least-squares tip estimate (P21).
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

/// `mmi modes` (placeholder until the FE beam lands).
pub fn run_modes(_args: &crate::cli::ModesArgs) -> anyhow::Result<()> {
    anyhow::bail!("mmi modes: the finite-element beam is not built yet")
}
