//! The multimodule imitative (MMI) controller (P2-P17).
use super::GParams;
use serde::{Deserialize, Serialize};

/// A discrete sliding-mode module: `s = e' + slope e`, target `s(k+1) = proximity s(k)`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SlidingParams {
    /// Slope `L` of the sliding function, 1/s.
    pub slope: f64,
    /// Proximity coefficient `rho` in [0, 1) (P12).
    pub proximity: f64,
}

/// The MMI parameter set (P18).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MmiParams {
    /// Number of cascaded linear imitative pre-filter stages before the output filter.
    pub prefilter_stages: usize,
    /// Pre-filter stage `G`.
    pub prefilter: GParams,
    /// Output (tip) desired-trajectory filter `G` (P4-P5).
    pub output_filter: GParams,
    /// Tip law `G_C`: the tip acceleration asked of the beam.
    pub tip_law: GParams,
    /// Base sliding mode (P8-P13).
    pub base: SlidingParams,
    /// Actuator force desired-trajectory filter `G` (P14-P15).
    pub force_filter: GParams,
    /// Actuator sliding mode (P16-P17).
    pub actuator: SlidingParams,
    /// Low-pass derivative constant (P6) of the first derivatives of `x_d`, `F_d`, s.
    pub derivative_tau: f64,
    /// Low-pass derivative constant of the second derivatives, s.
    pub second_derivative_tau: f64,
    /// The reference feed-forward is blended in over this time at the start, s.
    pub feedforward_ramp: f64,
}
