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

use super::{Controller, Measurement, Reference, Signals};

/// The PD baseline controller.
#[derive(Clone, Debug)]
pub struct PdController {
    gains: PdParams,
    u_max: f64,
    t: f64,
    sig: Signals,
}

impl PdController {
    /// A PD controller with saturation `u_max` at sample period `t`.
    pub fn new(gains: PdParams, u_max: f64, t: f64) -> Self {
        Self {
            gains,
            u_max,
            t,
            sig: Signals::default(),
        }
    }

    /// Sample period, s.
    pub fn sample_period(&self) -> f64 {
        self.t
    }

    /// The PD law toward the tip reference `(y, rate)`: the saturated command, with the
    /// signals recorded (PD has no module references: the tip reference stands in for all).
    pub fn track(&mut self, y: f64, rate: f64, m: &Measurement) -> f64 {
        let u_raw = self.gains.kp * (y - m.x) + self.gains.kd * (rate - m.xd);
        let u = u_raw.clamp(-self.u_max, self.u_max);
        self.sig = Signals::baseline((y, rate), (y, rate), u, u_raw);
        u
    }
}

impl Controller for PdController {
    fn name(&self) -> &'static str {
        "pd"
    }
    fn box_clone(&self) -> Option<Box<dyn Controller>> {
        Some(Box::new(self.clone()))
    }
    fn reset(&mut self) {
        self.sig = Signals::default();
    }
    fn step(&mut self, k: usize, m: &Measurement, r: &Reference) -> f64 {
        let tk = k as f64 * self.t;
        let y_d = r.value(tk);
        let (rate, _) = r.smooth_derivatives(tk, self.t);
        self.track(y_d, rate, m)
    }
    fn signals(&self) -> Signals {
        self.sig
    }
}
