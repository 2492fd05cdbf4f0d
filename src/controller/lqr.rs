//! LQR on the linearized rigid model with the actuator states, discrete Riccati equation,
//! reference feed-forward.
use super::{Controller, Measurement, Reference, Signals};
use crate::plant::PhysicalParams;
use serde::{Deserialize, Serialize};

/// LQR weights (`[controller.lqr]`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LqrParams {}

/// The LQR controller.
#[derive(Clone, Debug)]
pub struct LqrController {
    sig: Signals,
}

impl LqrController {
    /// Design on the nominal model at sample period `t`.
    pub fn new(_p: &LqrParams, _nominal: &PhysicalParams, _t: f64) -> anyhow::Result<Self> {
        Ok(Self {
            sig: Signals::default(),
        })
    }
}

impl Controller for LqrController {
    fn name(&self) -> &'static str {
        "lqr"
    }
    fn reset(&mut self) {
        self.sig = Signals::default();
    }
    fn step(&mut self, _k: usize, _m: &Measurement, _r: &Reference) -> f64 {
        todo!("LQR")
    }
    fn signals(&self) -> Signals {
        self.sig
    }
}
