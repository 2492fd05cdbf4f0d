//! The generalized tracking error (P2) and the numerical helpers shared by every module:
//! the low-pass derivative (P6) and the two-step Adams-Bashforth prediction (P3).
use serde::{Deserialize, Serialize};

/// Parameters of a generalized tracking error `G(e, r) = lam |e|^gam sgn(e) + mu |r|^nu sgn(r)`
/// with predictive horizon `h` (`e_p = e + h e'`, `r_p = e' + h e''`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GParams {
    /// Gain on the error, `lam`.
    pub lam: f64,
    /// Exponent on the error, `gam`.
    pub gam: f64,
    /// Gain on the rate, `mu`.
    pub mu: f64,
    /// Exponent on the rate, `nu`.
    pub nu: f64,
    /// Prediction horizon `h`, s.
    #[serde(default)]
    pub h: f64,
}

impl GParams {
    /// Linear `G` written as a second-order system: `lam = w^2`, `mu = 2 z w`.
    pub fn linear(w: f64, z: f64) -> Self {
        Self {
            lam: w * w,
            gam: 1.0,
            mu: 2.0 * z * w,
            nu: 1.0,
            h: 0.0,
        }
    }

    /// `G(e, r)`.
    #[inline]
    pub fn eval(&self, e: f64, r: f64) -> f64 {
        self.lam * spow(e, self.gam) + self.mu * spow(r, self.nu)
    }

    /// `G` of the predictive error: `G(e + h e', e' + h e'')`.
    #[inline]
    pub fn eval_predictive(&self, e: f64, ed: f64, edd: f64) -> f64 {
        self.eval(e + self.h * ed, ed + self.h * edd)
    }
}

/// Signed power `|v|^p sgn(v)`, with the linear case exact and fast.
#[inline]
pub fn spow(v: f64, p: f64) -> f64 {
    if p == 1.0 {
        v
    } else {
        v.abs().powf(p).copysign(v)
    }
}

/// Low-pass numerical derivative (P6), backward-Euler form of `s / (tau s + 1)`:
/// `z'_f(k) = (tau z'_f(k-1) + z(k) - z(k-1)) / (tau + T)`.
#[derive(Clone, Copy, Debug)]
pub struct LowPassDerivative {
    tau: f64,
    t: f64,
    prev: Option<f64>,
    rate: f64,
}

impl LowPassDerivative {
    /// A derivative with time constant `tau` at sample period `t`.
    pub fn new(tau: f64, t: f64) -> Self {
        Self {
            tau,
            t,
            prev: None,
            rate: 0.0,
        }
    }
    /// Feed the next sample, get the filtered rate. The first sample gives rate 0.
    #[inline]
    pub fn update(&mut self, z: f64) -> f64 {
        if let Some(p) = self.prev {
            self.rate = (self.tau * self.rate + z - p) / (self.tau + self.t);
        }
        self.prev = Some(z);
        self.rate
    }
    /// Shift the remembered previous sample by `dz` (a known jump excluded from the rate).
    pub fn shift(&mut self, dz: f64) {
        if let Some(p) = self.prev.as_mut() {
            *p += dz;
        }
    }
    /// Current rate.
    pub fn rate(&self) -> f64 {
        self.rate
    }
    /// Forget the state.
    pub fn reset(&mut self) {
        self.prev = None;
        self.rate = 0.0;
    }
}

/// Two-step Adams-Bashforth increment (P3): `z(k+1) = z(k) + T (3 f(k) - f(k-1)) / 2`.
#[inline]
pub fn ab2(z: f64, f: f64, f_prev: f64, t: f64) -> f64 {
    z + t * (1.5 * f - 0.5 * f_prev)
}
