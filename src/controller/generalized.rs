//! The generalized tracking error (P2) and the numerical helpers shared by every module:
//! the low-pass derivative (P6) and the two-step Adams-Bashforth prediction (P3).
use super::lanes::{Lane, L2};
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
    pub fn eval<V: Lane>(&self, e: V, r: V) -> V {
        V::splat(self.lam) * spow(e, self.gam) + V::splat(self.mu) * spow(r, self.nu)
    }

    /// `G` of the predictive error: `G(e + h e', e' + h e'')`.
    #[inline]
    pub fn eval_predictive<V: Lane>(&self, e: V, ed: V, edd: V) -> V {
        let h = V::splat(self.h);
        self.eval(e + h * ed, ed + h * edd)
    }
}

/// Signed power `|v|^p sgn(v)`, with the linear case exact and fast.
#[inline]
pub fn spow<V: Lane>(v: V, p: f64) -> V {
    if p == 1.0 {
        v
    } else {
        v.map(|v| v.abs().powf(p).copysign(v))
    }
}

/// Low-pass numerical derivative (P6), backward-Euler form of `s / (tau s + 1)`:
/// `z'_f(k) = (tau z'_f(k-1) + z(k) - z(k-1)) / (tau + T)`.
///
/// `V` is [`L2`] for two runs' derivatives side by side ([`LowPassDerivative::pair`]).
#[derive(Clone, Copy, Debug)]
pub struct LowPassDerivative<V = f64> {
    tau: f64,
    t: f64,
    /// `1 / (tau + T)`, the update's divisor as a multiplier (a division is a long serial
    /// step in the controllers' chains; a multiply by the reciprocal is one rounding more).
    inv: f64,
    prev: Option<V>,
    rate: V,
}

impl<V: Lane> LowPassDerivative<V> {
    /// Feed the next sample, get the filtered rate. The first sample gives rate 0.
    #[inline]
    pub fn update(&mut self, z: V) -> V {
        if let Some(p) = self.prev {
            self.rate = (V::splat(self.tau) * self.rate + z - p) * V::splat(self.inv);
        }
        self.prev = Some(z);
        self.rate
    }
}

impl LowPassDerivative {
    /// This derivative's state in every lane of `V`.
    #[inline]
    pub fn splat_lanes<V: Lane>(&self) -> LowPassDerivative<V> {
        LowPassDerivative {
            tau: self.tau,
            t: self.t,
            inv: self.inv,
            prev: self.prev.map(V::splat),
            rate: V::splat(self.rate),
        }
    }
}

impl LowPassDerivative<L2> {
    /// Two derivatives side by side, when they have the same constants (to the bit) and both
    /// or neither have seen a sample.
    #[inline]
    pub fn pair(a: &LowPassDerivative, b: &LowPassDerivative) -> Option<Self> {
        let same = a.tau.to_bits() == b.tau.to_bits() && a.t.to_bits() == b.t.to_bits();
        let prev = match (a.prev, b.prev) {
            (Some(pa), Some(pb)) => Some(L2::new(pa, pb)),
            (None, None) => None,
            _ => return None,
        };
        same.then_some(Self {
            tau: a.tau,
            t: a.t,
            inv: a.inv,
            prev,
            rate: L2::new(a.rate, b.rate),
        })
    }

    /// Lane `l`'s derivative.
    #[inline]
    pub fn lane(&self, l: usize) -> LowPassDerivative {
        LowPassDerivative {
            tau: self.tau,
            t: self.t,
            inv: self.inv,
            prev: self.prev.map(|p| p.0[l]),
            rate: self.rate.0[l],
        }
    }
}

impl LowPassDerivative {
    /// A derivative with time constant `tau` at sample period `t`.
    pub fn new(tau: f64, t: f64) -> Self {
        Self {
            tau,
            t,
            inv: 1.0 / (tau + t),
            prev: None,
            rate: 0.0,
        }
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
pub fn ab2<V: Lane>(z: V, f: V, f_prev: V, t: f64) -> V {
    z + V::splat(t) * (V::splat(1.5) * f - V::splat(0.5) * f_prev)
}
