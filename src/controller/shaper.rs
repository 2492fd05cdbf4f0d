//! Zero-vibration input shaping (Singer and Seering): the tip reference convolved with the ZV
//! or ZVD impulse sequence of the modelled beam mode, followed by the PD loop on the cart.
use super::pd::PdParams;
use super::{Controller, Measurement, Reference, Signals};
use crate::plant::PhysicalParams;
use serde::{Deserialize, Serialize};

/// Which shaper.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ShaperKind {
    /// Zero vibration: two impulses.
    Zv,
    /// Zero vibration and derivative: three impulses.
    Zvd,
}

/// The shaped mode (`[controller.shaper]`); by default the rigid equivalent's mode.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShaperParams {
    /// Natural frequency of the shaped mode, Hz (default: the nominal rigid model's).
    #[serde(default)]
    pub frequency_hz: Option<f64>,
    /// Its damping ratio (default: the nominal rigid model's).
    #[serde(default)]
    pub damping: Option<f64>,
}

/// A PD loop fed the shaped tip reference.
#[derive(Clone, Debug)]
pub struct ShapedPd {
    kind: ShaperKind,
    sig: Signals,
}

impl ShapedPd {
    /// A shaped PD controller on the nominal model `nominal` at sample period `t`.
    pub fn new(
        kind: ShaperKind,
        _shaper: &ShaperParams,
        _pd: PdParams,
        _nominal: &PhysicalParams,
        _t: f64,
    ) -> anyhow::Result<Self> {
        Ok(Self {
            kind,
            sig: Signals::default(),
        })
    }
}

impl Controller for ShapedPd {
    fn name(&self) -> &'static str {
        match self.kind {
            ShaperKind::Zv => "zv",
            ShaperKind::Zvd => "zvd",
        }
    }
    fn reset(&mut self) {
        self.sig = Signals::default();
    }
    fn step(&mut self, _k: usize, _m: &Measurement, _r: &Reference) -> f64 {
        todo!("ZV/ZVD shaper")
    }
    fn signals(&self) -> Signals {
        self.sig
    }
}
