//! The PD baseline: the cart driven from the tip reference, same saturation as MMI.
use serde::{Deserialize, Serialize};

/// PD gains: `u = kp (y_d - x) + kd (y_d' - x')`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PdParams {
    /// Proportional gain, N/m.
    pub kp: f64,
    /// Derivative gain, N s/m.
    pub kd: f64,
}
