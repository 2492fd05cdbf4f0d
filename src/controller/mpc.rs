//! Linear MPC on the rigid model with the actuator states, command and force bounds as
//! constraints, one QP per sample, warm-started.
use super::{Controller, Measurement, Reference, Signals};
use crate::plant::PhysicalParams;
use serde::{Deserialize, Serialize};

/// MPC settings (`[controller.mpc]`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MpcParams {}

/// The MPC controller.
#[derive(Clone, Debug)]
pub struct MpcController {
    sig: Signals,
}

impl MpcController {
    /// Design on the nominal model at sample period `t`.
    pub fn new(_p: &MpcParams, _nominal: &PhysicalParams, _t: f64) -> anyhow::Result<Self> {
        Ok(Self {
            sig: Signals::default(),
        })
    }
}

impl Controller for MpcController {
    fn name(&self) -> &'static str {
        "mpc"
    }
    fn reset(&mut self) {
        self.sig = Signals::default();
    }
    fn step(&mut self, _k: usize, _m: &Measurement, _r: &Reference) -> f64 {
        todo!("MPC")
    }
    fn signals(&self) -> Signals {
        self.sig
    }
}
