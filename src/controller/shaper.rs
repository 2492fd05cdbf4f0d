//! Zero-vibration input shaping (Singer and Seering 1990): the tip reference convolved with the
//! ZV or ZVD impulse sequence of the modelled beam mode, followed by the PD loop on the cart.
//!
//! With the mode's natural frequency `omega`, damping ratio `zeta`, damped period
//! `T_d = 2 pi / (omega sqrt(1 - zeta^2))` and `K = exp(-zeta pi / sqrt(1 - zeta^2))`:
//!
//! - ZV: amplitudes `1/(1+K)`, `K/(1+K)` at `0`, `T_d/2`;
//! - ZVD: amplitudes `1, 2K, K^2` over `(1+K)^2` at `0`, `T_d/2`, `T_d`.
//!
//! The shaped reference is `r_s(t) = sum_i A_i y_d(t - t_i)`, evaluated at the exact delayed
//! times (the reference is analytic); before `t = 0` the reference holds its `t = 0` value.
use super::pd::{PdController, PdParams};
use super::{Controller, ControllerError, Measurement, Reference, Signals};
use crate::plant::PhysicalParams;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Which shaper.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ShaperKind {
    /// Zero vibration: two impulses.
    Zv,
    /// Zero vibration and derivative: three impulses.
    Zvd,
}

/// The shaped mode (`[controller.shaper]`); by default the nominal rigid model's beam mode
/// (`omega = sqrt(k_e / m_e)`, damping `c_e / (2 sqrt(k_e m_e))`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShaperParams {
    /// Natural frequency of the shaped mode, Hz (default: the nominal rigid model's).
    #[serde(default)]
    pub frequency_hz: Option<f64>,
    /// Its damping ratio, in `[0, 1)` (default: the nominal rigid model's).
    #[serde(default)]
    pub damping: Option<f64>,
}

/// One shaped baseline's own settings (`[controller.zv]`, `[controller.zvd]`, written by
/// `mmi tune`): its PD gains and shaped mode, used in place of `[controller.pd]` and
/// `[controller.shaper]` so that ZV and ZVD can each have their own tuning.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShapedParams {
    /// Proportional gain of the PD loop, N/m.
    pub kp: f64,
    /// Derivative gain of the PD loop, N s/m.
    pub kd: f64,
    /// Natural frequency of the shaped mode, Hz.
    pub frequency_hz: f64,
    /// Its damping ratio, in `[0, 1)`.
    pub damping: f64,
}

impl ShapedParams {
    /// The shaper and PD settings these stand for.
    pub fn split(&self) -> (ShaperParams, PdParams) {
        (
            ShaperParams {
                frequency_hz: Some(self.frequency_hz),
                damping: Some(self.damping),
            },
            PdParams {
                kp: self.kp,
                kd: self.kd,
            },
        )
    }
}

impl ShaperParams {
    /// The shaped mode `(omega rad/s, zeta)`: the overrides, else the nominal rigid model's
    /// beam mode.
    pub fn mode(&self, nominal: &PhysicalParams) -> (f64, f64) {
        let omega = self
            .frequency_hz
            .map_or_else(|| nominal.rigid_omega(), |f| 2.0 * PI * f);
        let zeta = self
            .damping
            .unwrap_or_else(|| nominal.c_e() / (2.0 * (nominal.k_e() * nominal.m_e()).sqrt()));
        (omega, zeta)
    }
}

/// The impulse sequence `(time s, amplitude)` of a ZV or ZVD shaper for the mode `omega`
/// (rad/s, > 0) and `zeta` (in `[0, 1)`). The amplitudes sum to one.
pub fn impulses(
    kind: ShaperKind,
    omega: f64,
    zeta: f64,
) -> Result<Vec<(f64, f64)>, ControllerError> {
    if !(omega.is_finite() && omega > 0.0) {
        bail_invalid!("the shaped mode's frequency must be finite and > 0 (got {omega} rad/s)");
    }
    if !(zeta.is_finite() && (0.0..1.0).contains(&zeta)) {
        bail_invalid!("the shaped mode's damping ratio must lie in [0, 1) (got {zeta})");
    }
    let root = (1.0 - zeta * zeta).sqrt();
    let k = (-zeta * PI / root).exp();
    let half = PI / (omega * root); // T_d / 2
    Ok(match kind {
        ShaperKind::Zv => vec![(0.0, 1.0 / (1.0 + k)), (half, k / (1.0 + k))],
        ShaperKind::Zvd => {
            let d = (1.0 + k) * (1.0 + k);
            vec![(0.0, 1.0 / d), (half, 2.0 * k / d), (2.0 * half, k * k / d)]
        }
    })
}

/// A PD loop fed the shaped tip reference.
#[derive(Clone, Debug)]
pub struct ShapedPd {
    kind: ShaperKind,
    impulses: Vec<(f64, f64)>,
    /// The PD loop the shaped reference feeds.
    pd: PdController,
}

impl ShapedPd {
    /// A shaped PD controller on the nominal model `nominal` at sample period `t`: the mode of
    /// `shaper` (see [`ShaperParams::mode`]), the PD gains `pd`, saturation at `nominal.u_max`.
    pub fn new(
        kind: ShaperKind,
        shaper: &ShaperParams,
        pd: PdParams,
        nominal: &PhysicalParams,
        t: f64,
    ) -> Result<Self, ControllerError> {
        let (omega, zeta) = shaper.mode(nominal);
        if !(t.is_finite() && t > 0.0) {
            bail_invalid!("the sample period must be > 0 (got {t} s)");
        }
        Ok(Self {
            kind,
            impulses: impulses(kind, omega, zeta)?,
            pd: PdController::new(pd, nominal.u_max, t),
        })
    }

    /// The impulse sequence `(time s, amplitude)` in use.
    pub fn impulses(&self) -> &[(f64, f64)] {
        &self.impulses
    }

    /// The shaped reference and its rate (of the continuous part) at `t`:
    /// `sum_i A_i (y_d, y_d')(t - t_i)`, the reference held at its `t = 0` value before `0`.
    pub fn shaped(&self, r: &Reference, t: f64) -> (f64, f64) {
        let mut v = 0.0;
        let mut rate = 0.0;
        for &(ti, a) in &self.impulses {
            let td = t - ti;
            if td < 0.0 {
                v += a * r.value(0.0);
            } else {
                v += a * r.value(td);
                rate += a * r.smooth_derivatives(td, self.pd.sample_period()).0;
            }
        }
        (v, rate)
    }
}

impl Controller for ShapedPd {
    fn name(&self) -> &'static str {
        match self.kind {
            ShaperKind::Zv => "zv",
            ShaperKind::Zvd => "zvd",
        }
    }
    fn box_clone(&self) -> Option<Box<dyn Controller>> {
        Some(Box::new(self.clone()))
    }
    fn reset(&mut self) {
        self.pd.reset();
    }
    fn step(&mut self, k: usize, m: &Measurement, r: &Reference) -> f64 {
        let tk = k as f64 * self.pd.sample_period();
        let (y_s, rate) = self.shaped(r, tk);
        self.pd.track(y_s, rate, m)
    }
    fn signals(&self) -> Signals {
        self.pd.signals()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn amplitudes_sum_to_one_and_times_are_half_periods() {
        let (w, z): (f64, f64) = (2.0 * PI * 15.0, 0.05);
        let td = 2.0 * PI / (w * (1.0 - z * z).sqrt());
        let k = (-z * PI / (1.0 - z * z).sqrt()).exp();
        for kind in [ShaperKind::Zv, ShaperKind::Zvd] {
            let imp = impulses(kind, w, z).unwrap();
            let s: f64 = imp.iter().map(|i| i.1).sum();
            assert!((s - 1.0).abs() < 1e-14, "{kind:?} sum {s}");
            for (n, &(t, _)) in imp.iter().enumerate() {
                assert!((t - n as f64 * td / 2.0).abs() < 1e-15, "{kind:?} time {n}");
            }
        }
        let zv = impulses(ShaperKind::Zv, w, z).unwrap();
        assert!((zv[1].1 / zv[0].1 - k).abs() < 1e-14);
        let zvd = impulses(ShaperKind::Zvd, w, z).unwrap();
        assert!((zvd[1].1 / zvd[0].1 - 2.0 * k).abs() < 1e-13);
        assert!((zvd[2].1 / zvd[0].1 - k * k).abs() < 1e-13);
        // undamped: equal halves, and 1/4, 1/2, 1/4
        let zv0 = impulses(ShaperKind::Zv, w, 0.0).unwrap();
        assert_eq!((zv0[0].1, zv0[1].1), (0.5, 0.5));
        let zvd0 = impulses(ShaperKind::Zvd, w, 0.0).unwrap();
        assert_eq!((zvd0[0].1, zvd0[1].1, zvd0[2].1), (0.25, 0.5, 0.25));
    }

    #[test]
    fn bad_modes_are_errors() {
        assert!(impulses(ShaperKind::Zv, 0.0, 0.1).is_err());
        assert!(impulses(ShaperKind::Zv, f64::NAN, 0.1).is_err());
        assert!(impulses(ShaperKind::Zvd, 10.0, 1.0).is_err());
        assert!(impulses(ShaperKind::Zvd, 10.0, -0.1).is_err());
    }
}
