//! Theorem 2 at level A, the paper's: each sliding module alone, its input applied as
//! designed, the plant step being the controller's own two-step Adams-Bashforth (AB2) map with
//! the true parameters `p`. The map is written in coordinates where `s(k)` is a state variable
//! (`e' = s - L e`), so `s(k+1) = alpha(p, z) s(k) + beta(p, z)` splits uniquely: `alpha` is
//! the closed form of `docs/theorem2.md`, `beta` everything else, with the model mismatch, the
//! ignored disturbance, the reference-prediction remainder, the input deviation (actuator lag
//! for the base, the saturation piece for the actuator) and the AB2 / zero-order-hold remainder
//! of the true plant as explicit terms.
//!
//! The module states `z` are taken from recorded traces ([`base_states`],
//! [`actuator_states`]); on the trace of a draw with parameters `p`, `alpha(p, z_k) s(k) +
//! beta(p, z_k)` reproduces the recorded `s(k+1)` to rounding (tested), so the empirical
//! residual `|s(k+1) - alpha s(k)|` is `|beta|` on that draw's own states.
use super::robust::RobustError;
use crate::controller::generalized::{ab2, LowPassDerivative};
use crate::controller::mmi::MmiParams;
use crate::plant::PhysicalParams;
use crate::sim::Trace;
use serde::{Deserialize, Serialize};

/// A discrete sliding module's design: slope `L`, proximity `rho`, sample period `T`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Design {
    /// Slope `L` of `s = e' + L e`, 1/s.
    pub slope: f64,
    /// Proximity coefficient `rho`.
    pub proximity: f64,
    /// Sample period `T`, s.
    pub t: f64,
}

impl Design {
    /// The base module's design of an MMI parameter set.
    pub fn base(par: &MmiParams, t: f64) -> Self {
        Self {
            slope: par.base.slope,
            proximity: par.base.proximity,
            t,
        }
    }
    /// The actuator module's design of an MMI parameter set.
    pub fn actuator(par: &MmiParams, t: f64) -> Self {
        Self {
            slope: par.actuator.slope,
            proximity: par.actuator.proximity,
            t,
        }
    }
}

/// The base module's state at sample k in sliding coordinates (`x' = x_d' + s - L e`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct BaseState {
    /// `s_x(k)`.
    pub s: f64,
    /// `e_x(k) = x - x_d`, m.
    pub e: f64,
    /// Cart position `x(k)`, m.
    pub x: f64,
    /// Tip position `y(k)`, m.
    pub y: f64,
    /// Tip velocity `y'(k)`, m/s.
    pub yd: f64,
    /// `x(k-1)`, m.
    pub x_prev: f64,
    /// `x'(k-1)`, m/s.
    pub xd_prev: f64,
    /// `y(k-1)`, m.
    pub y_prev: f64,
    /// `y'(k-1)`, m/s.
    pub yd_prev: f64,
    /// Actuator force `F(k-1)`, N.
    pub f_prev: f64,
    /// `x_d'(k)`, m/s.
    pub x_d_rate: f64,
    /// `x_d''(k)` (the controller's low-pass second derivative), m/s^2.
    pub x_d_acc: f64,
    /// `x_d'(k-1)`, m/s.
    pub x_d_rate_prev: f64,
    /// `x_d''(k-1)`, m/s^2.
    pub x_d_acc_prev: f64,
    /// Reference-prediction remainder: the AB2 predictions of `x_d`, `x_d'` against the
    /// reference the controller actually produces at k+1, `(x^_d' - x_d') + L (x^_d - x_d)`.
    pub ref_rem: f64,
    /// Input deviation `F(k) - F_d(k)` (the actuator does not deliver `F_d` within a sample), N.
    pub input_dev: f64,
    /// AB2 / zero-order-hold remainder of the true plant over the sample.
    pub hold_rem: f64,
}

/// The actuator module's state at sample k in sliding coordinates (`F' = F_f' + s - L e`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ActuatorState {
    /// `s_F(k)`.
    pub s: f64,
    /// `e_F(k) = F - F_f`, N.
    pub e: f64,
    /// Force `F(k)`, N.
    pub f: f64,
    /// `F(k-1)`, N.
    pub f_prev: f64,
    /// `F'(k-1)`, N/s.
    pub fd_prev: f64,
    /// Command `u(k-1)` as issued, N.
    pub u_prev: f64,
    /// `F_f'(k)`, N/s.
    pub f_f_rate: f64,
    /// `F_f(k+1)` (exactly known to the controller: its own filter), N.
    pub f_f_next: f64,
    /// `F_f'(k+1)`, N/s.
    pub f_f_rate_next: f64,
    /// Saturation piece `u - u_raw`, N (the command applied minus the one designed).
    pub sat_dev: f64,
    /// AB2 / zero-order-hold remainder of the true actuator over the sample.
    pub hold_rem: f64,
}

macro_rules! coords {
    ($t:ty, $n:expr, [$($f:ident),*]) => {
        impl $t {
            /// Number of coordinates.
            pub const N: usize = $n;
            /// Coordinate names, in the order of [`Self::to_array`].
            pub const NAMES: [&'static str; $n] = [$(stringify!($f)),*];
            /// The coordinates as an array (envelope boxes).
            pub fn to_array(&self) -> [f64; $n] {
                [$(self.$f),*]
            }
            /// The state from its coordinates (inverse of [`Self::to_array`]).
            pub fn from_array(a: &[f64]) -> Self {
                let mut it = a.iter().copied();
                Self { $($f: it.next().unwrap_or(0.0)),* }
            }
        }
    };
}
coords!(
    BaseState,
    17,
    [
        s,
        e,
        x,
        y,
        yd,
        x_prev,
        xd_prev,
        y_prev,
        yd_prev,
        f_prev,
        x_d_rate,
        x_d_acc,
        x_d_rate_prev,
        x_d_acc_prev,
        ref_rem,
        input_dev,
        hold_rem
    ]
);
coords!(
    ActuatorState,
    11,
    [
        s,
        e,
        f,
        f_prev,
        fd_prev,
        u_prev,
        f_f_rate,
        f_f_next,
        f_f_rate_next,
        sat_dev,
        hold_rem
    ]
);

/// Forces on the base other than the actuator's: beam, minus foundation, plus the disturbance
/// when `with_disturbance` (the controller's model has none).
#[inline]
fn base_forces(p: &PhysicalParams, x: f64, xd: f64, y: f64, yd: f64, with_dist: bool) -> f64 {
    base_forces_k(p, p.k_e(), p.c_e(), x, xd, y, yd, with_dist)
}

/// [`base_forces`] with `p`'s `k_e` and `c_e` given (computed once per parameter set).
#[inline]
#[allow(clippy::too_many_arguments)]
fn base_forces_k(
    p: &PhysicalParams,
    k_e: f64,
    c_e: f64,
    x: f64,
    xd: f64,
    y: f64,
    yd: f64,
    with_dist: bool,
) -> f64 {
    let d = y - x;
    let beam = k_e * d + c_e * (yd - xd) + p.k_e3 * d * d * d;
    let dist = if with_dist { p.disturbance(xd) } else { 0.0 };
    beam - p.foundation_force(x, xd) + dist
}

/// Cart velocity of a base state with `s(k) = s`.
#[inline]
fn base_velocity(d: &Design, z: &BaseState, s: f64) -> f64 {
    z.x_d_rate + s - d.slope * z.e
}

/// The base module's one-step map `s(k+1)` at level A: the controller's force `F_d` (nominal
/// `p0`) plus the held input deviation, applied to the AB2 map of the true base `p`, plus the
/// explicit remainders.
pub fn base_map(p: &PhysicalParams, p0: &PhysicalParams, d: &Design, z: &BaseState, s: f64) -> f64 {
    BaseMap::new(p, p0, d).map(z, s)
}

/// `d/dx'` of [`base_forces`] at velocity `xd` and `x^2 = x2` from the terms `c` of
/// [`BaseAlpha`] (true plant with the disturbance, nominal without):
/// `-c_e - (c1 + 2 c2 |x'| + c3 (x^2 - x_v^2)) - 3 D3 x'^2`. The one form of every `alpha`
/// evaluation here, so each gives the same bits.
#[inline]
fn velocity_derivative(c: &[f64; 6], xd: f64, x2: f64, with_dist: bool) -> f64 {
    let found = c[1] + c[2] * xd.abs() + c[3] * (x2 - c[4]);
    let dist = if with_dist { c[5] * xd * xd } else { 0.0 };
    -c[0] - found + dist
}

/// The half of [`BaseMap::map`] that reads only the state and the nominal plant `p0` (its
/// `[k_e, c_e, m_b]` in `k0`): the velocity, the controller's force `F_d`, the predicted
/// reference rate and tracking error.
struct NominalHalf {
    xd: f64,
    f_d: f64,
    x_d_rate_next: f64,
    e_next: f64,
}

#[inline]
fn nominal_half(
    p0: &PhysicalParams,
    k0: [f64; 3],
    d: &Design,
    z: &BaseState,
    s: f64,
) -> NominalHalf {
    let (l, t) = (d.slope, d.t);
    let [k_e0, c_e0, m_b0] = k0;
    let xd = base_velocity(d, z, s);
    let rest0 = base_forces_k(p0, k_e0, c_e0, z.x, xd, z.y, z.yd, false) / m_b0;
    let ax_prev0 = (base_forces_k(
        p0, k_e0, c_e0, z.x_prev, z.xd_prev, z.y_prev, z.yd_prev, false,
    ) + z.f_prev)
        / m_b0;
    // x(k+1) - x^_d(k+1), both predicted by AB2
    let e_next = z.e + t * (1.5 * (xd - z.x_d_rate) - 0.5 * (z.xd_prev - z.x_d_rate_prev));
    let x_d_rate_next = ab2(z.x_d_rate, z.x_d_acc, z.x_d_acc_prev, t);
    let a = xd + t * (1.5 * rest0 - 0.5 * ax_prev0) - x_d_rate_next + l * e_next;
    let f_d = (d.proximity * s - a) / (1.5 * t / m_b0);
    NominalHalf {
        xd,
        f_d,
        x_d_rate_next,
        e_next,
    }
}

/// [`base_map`] and [`base_beta`] with the parameter-only part (`m_b`, `k_e`, `c_e` of both
/// plants: square roots and powers) computed once per parameter set instead of at every
/// state, for level A's beta searches; the same IEEE operations in the same order, so the
/// values are bit-identical (`base_map_prepared_gives_the_closed_forms_bits`).
#[derive(Clone, Copy, Debug)]
pub struct BaseMap<'a> {
    p: &'a PhysicalParams,
    p0: &'a PhysicalParams,
    d: Design,
    /// `(k_e, c_e, m_b)` of the true plant and of the nominal one.
    true_terms: [f64; 3],
    nominal_terms: [f64; 3],
    alpha: BaseAlpha,
}

impl<'a> BaseMap<'a> {
    /// The parameter-only part for the true plant `p` and the controller's nominal `p0`.
    pub fn new(p: &'a PhysicalParams, p0: &'a PhysicalParams, d: &Design) -> Self {
        Self {
            p,
            p0,
            d: *d,
            true_terms: [p.k_e(), p.c_e(), p.m_b()],
            nominal_terms: [p0.k_e(), p0.c_e(), p0.m_b()],
            alpha: BaseAlpha::new(p, p0, d),
        }
    }

    /// `s(k+1)` from state `z` with `s(k) = s` ([`base_map`]).
    #[inline]
    pub fn map(&self, z: &BaseState, s: f64) -> f64 {
        let (p, d) = (self.p, &self.d);
        let (l, t) = (d.slope, d.t);
        let [k_e, c_e, m_b] = self.true_terms;
        let NominalHalf {
            xd,
            f_d,
            x_d_rate_next,
            e_next,
        } = nominal_half(self.p0, self.nominal_terms, d, z, s);
        let acc = (f_d + z.input_dev + base_forces_k(p, k_e, c_e, z.x, xd, z.y, z.yd, true)) / m_b;
        let acc_prev = (z.f_prev
            + base_forces_k(p, k_e, c_e, z.x_prev, z.xd_prev, z.y_prev, z.yd_prev, true))
            / m_b;
        let xd_next = ab2(xd, acc, acc_prev, t);
        xd_next - x_d_rate_next + l * e_next + z.ref_rem + z.hold_rem
    }

    /// `beta = s(k+1) - alpha s(k)` at state `z` ([`base_beta`]).
    #[inline]
    pub fn beta(&self, z: &BaseState) -> f64 {
        self.map(z, z.s) - self.alpha.at(z) * z.s
    }
}

/// One state prepared for [`BaseMap::beta_max_abs`]: what [`BaseMap::beta`] computes from the
/// state and the nominal plant alone (the velocity, the controller's force with the held
/// input deviation, the predicted reference terms, the nominal part of `alpha`), and the
/// state's own numbers the true plant's forces read.
#[derive(Clone, Copy, Debug)]
struct BetaState {
    s: f64,
    xd: f64,
    f_d_dev: f64,
    x_d_rate_next: f64,
    l_e_next: f64,
    ref_rem: f64,
    hold_rem: f64,
    x: f64,
    y: f64,
    yd: f64,
    x_prev: f64,
    xd_prev: f64,
    y_prev: f64,
    yd_prev: f64,
    f_prev: f64,
    x2: f64,
    g_nominal: f64,
}

/// States prepared once for the beta searches' many box points ([`BaseMap::beta_max_abs`]).
#[derive(Clone, Debug)]
pub struct BaseBetaStates(Vec<BetaState>);

impl BaseBetaStates {
    /// The states `z` of the design `d` about the nominal plant `p0` (those of the
    /// [`BaseMap`]s they are used with).
    pub fn new(z: &[BaseState], p0: &PhysicalParams, d: &Design) -> Self {
        let k0 = [p0.k_e(), p0.c_e(), p0.m_b()];
        let c = BaseAlpha::new(p0, p0, d).nominal_terms;
        Self(
            z.iter()
                .map(|z| {
                    let s = z.s;
                    let h = nominal_half(p0, k0, d, z, s);
                    BetaState {
                        s,
                        xd: h.xd,
                        f_d_dev: h.f_d + z.input_dev,
                        x_d_rate_next: h.x_d_rate_next,
                        l_e_next: d.slope * h.e_next,
                        ref_rem: z.ref_rem,
                        hold_rem: z.hold_rem,
                        x: z.x,
                        y: z.y,
                        yd: z.yd,
                        x_prev: z.x_prev,
                        xd_prev: z.xd_prev,
                        y_prev: z.y_prev,
                        yd_prev: z.yd_prev,
                        f_prev: z.f_prev,
                        x2: z.x * z.x,
                        g_nominal: velocity_derivative(&c, h.xd, z.x * z.x, false),
                    }
                })
                .collect(),
        )
    }
}

impl BaseMap<'_> {
    /// The largest `|beta|` over the states `z` (0 for none, NaNs passed over): bit for bit
    /// the fold of `|`[`BaseMap::beta`]`|` over them, with the nominal half of each state's
    /// map prepared once.
    pub fn beta_max_abs(&self, z: &BaseBetaStates) -> f64 {
        let (p, t) = (self.p, self.d.t);
        let [k_e, c_e, m_b] = self.true_terms;
        let al = &self.alpha;
        z.0.iter()
            .map(|z| {
                let acc =
                    (z.f_d_dev + base_forces_k(p, k_e, c_e, z.x, z.xd, z.y, z.yd, true)) / m_b;
                let acc_prev = (z.f_prev
                    + base_forces_k(p, k_e, c_e, z.x_prev, z.xd_prev, z.y_prev, z.yd_prev, true))
                    / m_b;
                let xd_next = ab2(z.xd, acc, acc_prev, t);
                let map = xd_next - z.x_d_rate_next + z.l_e_next + z.ref_rem + z.hold_rem;
                // `BaseAlpha::at` with the nominal term prepared
                let dg = velocity_derivative(&al.true_terms, z.xd, z.x2, true) - z.g_nominal;
                (map - al.of_dg(dg) * z.s).abs()
            })
            .fold(0.0, f64::max)
    }
}

/// Closed form of the base's `alpha = d s(k+1) / d s(k)` at level A (docs/theorem2.md, (A3)):
/// `1 - (1 - rho) mu + 1.5 L T (1 - mu) + 1.5 T (g_p' - g_0') / m_b`, `mu = m_b0 / m_b`, `g'`
/// the velocity derivative of the non-actuator base forces (true with the disturbance, nominal
/// without).
pub fn base_alpha(p: &PhysicalParams, p0: &PhysicalParams, d: &Design, z: &BaseState) -> f64 {
    BaseAlpha::new(p, p0, d).at(z)
}

/// [`base_alpha`] with everything that depends only on the parameters computed once, for the
/// extreme over many states at one box point (level A's searches evaluate it ~10^7 times a
/// search): `at` does the same IEEE operations in the same order as the closed form, so the
/// values are bit-identical (`base_alpha_prepared_gives_the_closed_forms_bits`); what moves out of
/// the state loop is `m_b`, `mu`, the two `c_e` (a square root and powers each) and the
/// constant head of the sum.
#[derive(Clone, Copy, Debug)]
pub struct BaseAlpha {
    d: Design,
    /// `1 - (1 - rho) mu + 1.5 L T (1 - mu)`.
    head: f64,
    m_b: f64,
    /// `(c_e, c1, 2 c2, c3, x_v^2, -3 D3)` of the true plant and of the nominal one.
    true_terms: [f64; 6],
    nominal_terms: [f64; 6],
}

impl BaseAlpha {
    /// The parameter-only part of [`base_alpha`] for the true plant `p`.
    pub fn new(p: &PhysicalParams, p0: &PhysicalParams, d: &Design) -> Self {
        let (l, t) = (d.slope, d.t);
        let m_b = p.m_b();
        let mu = p0.m_b() / m_b;
        let terms =
            |q: &PhysicalParams| [q.c_e(), q.c1, 2.0 * q.c2, q.c3, q.x_v * q.x_v, -3.0 * q.d3];
        Self {
            d: *d,
            head: 1.0 - (1.0 - d.proximity) * mu + 1.5 * l * t * (1.0 - mu),
            m_b,
            true_terms: terms(p),
            nominal_terms: terms(p0),
        }
    }

    /// `alpha` at state `z`.
    #[inline]
    pub fn at(&self, z: &BaseState) -> f64 {
        let xd = base_velocity(&self.d, z, z.s);
        let x2 = z.x * z.x;
        let dg = velocity_derivative(&self.true_terms, xd, x2, true)
            - velocity_derivative(&self.nominal_terms, xd, x2, false);
        self.of_dg(dg)
    }

    /// `alpha` of a state's `dg` (the true minus the nominal velocity derivative).
    #[inline]
    fn of_dg(&self, dg: f64) -> f64 {
        self.head + 1.5 * self.d.t * dg / self.m_b
    }
}

/// States prepared for [`BaseAlpha::extreme`]: per state the parameter-free parts of
/// [`BaseAlpha::at`] (the velocity `x'`, `x^2`, and the whole nominal-plant term), computed
/// once for every box point of a search instead of at each.
#[derive(Clone, Debug)]
pub struct BaseAlphaStates {
    xd: Vec<f64>,
    x2: Vec<f64>,
    g_nominal: Vec<f64>,
}

impl BaseAlphaStates {
    /// The states `z` of the design `d` about the nominal plant `p0` (those of the
    /// [`BaseAlpha`]s they are used with).
    pub fn new(z: &[BaseState], p0: &PhysicalParams, d: &Design) -> Self {
        let c = BaseAlpha::new(p0, p0, d).nominal_terms;
        let xd: Vec<f64> = z.iter().map(|z| base_velocity(d, z, z.s)).collect();
        let x2 = z.iter().map(|z| z.x * z.x).collect();
        let g_nominal = z
            .iter()
            .zip(&xd)
            .map(|(z, &xd)| velocity_derivative(&c, xd, z.x * z.x, false))
            .collect();
        Self { xd, x2, g_nominal }
    }

    /// Number of states.
    pub fn len(&self) -> usize {
        self.xd.len()
    }

    /// No state.
    pub fn is_empty(&self) -> bool {
        self.xd.is_empty()
    }
}

impl BaseAlpha {
    /// The largest (`take_max`) or smallest [`BaseAlpha::at`] over the states `z` (`-inf` or
    /// `+inf` for none, NaNs passed over), bit for bit the fold of `at` over them: `at` is
    /// `head + 1.5 T dg / m_b` of the state's `dg`, non-decreasing in `dg` (IEEE rounding is
    /// monotone, `1.5 T > 0`, `m_b > 0`), so the extreme of `at` is `at` of the extreme `dg`,
    /// and the division is done once. Otherwise (a non-positive or non-finite `m_b`, never for
    /// a physical plant) each state's `alpha` is taken.
    pub fn extreme(&self, z: &BaseAlphaStates, take_max: bool) -> f64 {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU reports the feature.
            return unsafe { self.extreme_avx512(z, take_max) };
        }
        self.extreme_impl(z, take_max)
    }

    /// [`Self::extreme`] compiled for AVX-512F: eight states at a time (the beta searches'
    /// array-of-states loops gained nothing from the same copy). The extreme of a set is the
    /// same value in any order of comparison (NaNs are passed over either way); only a zero
    /// extreme could come out with the other sign, which `of_dg` maps to the same `head + 0`.
    /// So the bits are the baseline copy's (`tests/robust.rs`,
    /// `base_alpha_extreme_is_the_fold_of_at`).
    ///
    /// # Safety
    /// The CPU must support AVX-512F.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    unsafe fn extreme_avx512(&self, z: &BaseAlphaStates, take_max: bool) -> f64 {
        self.extreme_impl(z, take_max)
    }

    #[inline(always)]
    fn extreme_impl(&self, z: &BaseAlphaStates, take_max: bool) -> f64 {
        let pick = |a: f64, b: f64| if take_max { a.max(b) } else { a.min(b) };
        let init = if take_max {
            f64::NEG_INFINITY
        } else {
            f64::INFINITY
        };
        let dgs =
            z.xd.iter()
                .zip(&z.x2)
                .zip(&z.g_nominal)
                .map(|((&xd, &x2), &gn)| velocity_derivative(&self.true_terms, xd, x2, true) - gn);
        let scale = 1.5 * self.d.t;
        let finite = scale.is_finite() && self.m_b.is_finite() && self.head.is_finite();
        if finite && scale > 0.0 && self.m_b > 0.0 {
            // NaN only from a NaN `dg`, and `+-inf` to `+-inf`: the fold's start and its
            // passing over NaNs carry through the map
            self.of_dg(dgs.fold(init, pick))
        } else {
            dgs.map(|dg| self.of_dg(dg)).fold(init, pick)
        }
    }
}

/// The SPEC's base form for an ideal actuator and a forward-Euler step, velocity-independent
/// forces and the slope term dropped: `1 - (1 - rho) m_b0 / m_b`.
pub fn base_alpha_euler(p: &PhysicalParams, p0: &PhysicalParams, rho: f64) -> f64 {
    1.0 - (1.0 - rho) * p0.m_b() / p.m_b()
}

/// `beta = s(k+1) - alpha s(k)` of the base at level A.
pub fn base_beta(p: &PhysicalParams, p0: &PhysicalParams, d: &Design, z: &BaseState) -> f64 {
    BaseMap::new(p, p0, d).beta(z)
}

/// The actuator module's one-step map `s(k+1)` at level A: the controller's `u_raw` (nominal
/// `wa0`, `za0`) plus the held saturation piece, applied to the AB2 map of the true actuator.
pub fn actuator_map(
    p: &PhysicalParams,
    p0: &PhysicalParams,
    d: &Design,
    z: &ActuatorState,
    s: f64,
) -> f64 {
    ActuatorNominal::new(p0, d, z, s).map(p, d.t)
}

/// What [`actuator_map`] computes of a state from the nominal model and the design only (the
/// rate the sliding variable implies, the AB2 force, the command), the same for every true
/// plant: prepared once per state for the beta searches' many box points
/// ([`ActuatorBetaStates::beta_max_abs`]).
#[derive(Clone, Copy, Debug)]
struct ActuatorNominal {
    s: f64,
    f: f64,
    f_prev: f64,
    fd: f64,
    fd_prev: f64,
    u: f64,
    u_prev: f64,
    f_f_rate_next: f64,
    /// `L (F(k+1) - F_f(k+1))`, added after `- F_f'(k+1)` as the map adds it.
    l_gap_next: f64,
    hold_rem: f64,
}

impl ActuatorNominal {
    /// The nominal half of the map of state `z` at the sliding variable `s`.
    #[inline]
    fn new(p0: &PhysicalParams, d: &Design, z: &ActuatorState, s: f64) -> Self {
        let (l, t) = (d.slope, d.t);
        let (wa0, za0) = (p0.act_omega, p0.act_zeta);
        let fd = z.f_f_rate + s - l * z.e;
        let f_next = ab2(z.f, fd, z.fd_prev, t);
        let fdd_free0 = -wa0 * wa0 * z.f - 2.0 * za0 * wa0 * fd;
        let fdd_prev0 = -wa0 * wa0 * z.f_prev - 2.0 * za0 * wa0 * z.fd_prev + wa0 * wa0 * z.u_prev;
        let a_f = fd + t * (1.5 * fdd_free0 - 0.5 * fdd_prev0) - z.f_f_rate_next
            + l * (f_next - z.f_f_next);
        let u_raw = (d.proximity * s - a_f) / (1.5 * t * wa0 * wa0);
        Self {
            s,
            f: z.f,
            f_prev: z.f_prev,
            fd,
            fd_prev: z.fd_prev,
            u: u_raw + z.sat_dev,
            u_prev: z.u_prev,
            f_f_rate_next: z.f_f_rate_next,
            l_gap_next: l * (f_next - z.f_f_next),
            hold_rem: z.hold_rem,
        }
    }

    /// The map `s(k+1)` with the true actuator of `p` (sample period `t`): `F'(k+1)` by AB2
    /// under the command and the previous command clamped to the true bound.
    #[inline]
    fn map(&self, p: &PhysicalParams, t: f64) -> f64 {
        let (wa, za) = (p.act_omega, p.act_zeta);
        let fdd = wa * wa * (self.u - self.f) - 2.0 * za * wa * self.fd;
        let u_prev = self.u_prev.clamp(-p.u_max, p.u_max);
        let fdd_prev = wa * wa * (u_prev - self.f_prev) - 2.0 * za * wa * self.fd_prev;
        let fd_next = ab2(self.fd, fdd, fdd_prev, t);
        fd_next - self.f_f_rate_next + self.l_gap_next + self.hold_rem
    }
}

/// Actuator states prepared once for the beta searches' many box points.
#[derive(Clone, Debug)]
pub struct ActuatorBetaStates {
    states: Vec<ActuatorNominal>,
}

impl ActuatorBetaStates {
    /// The states `z` of the design `d` about the nominal plant `p0`.
    pub fn new(z: &[ActuatorState], p0: &PhysicalParams, d: &Design) -> Self {
        Self {
            states: z
                .iter()
                .map(|z| ActuatorNominal::new(p0, d, z, z.s))
                .collect(),
        }
    }

    /// The largest `|`[`actuator_beta`]`|` of the true plant `p` over the states (0 for none,
    /// NaNs passed over), bit for bit the fold of `actuator_beta(p, p0, d, z).abs()` over
    /// them: the nominal half of each map prepared, `alpha` computed once.
    pub fn beta_max_abs(&self, p: &PhysicalParams, p0: &PhysicalParams, d: &Design) -> f64 {
        let alpha = actuator_alpha(p, p0, d);
        self.states
            .iter()
            .map(|z| (z.map(p, d.t) - alpha * z.s).abs())
            .fold(0.0, f64::max)
    }
}

/// Closed form of the actuator's `alpha` at level A (docs/theorem2.md, (B3)):
/// `1 - (1 - rho) nu + 1.5 L T (1 - nu) + 3 T (za0 wa0 nu - za wa)`, `nu = wa^2 / wa0^2`.
pub fn actuator_alpha(p: &PhysicalParams, p0: &PhysicalParams, d: &Design) -> f64 {
    let (l, t) = (d.slope, d.t);
    let (wa0, za0, wa, za) = (p0.act_omega, p0.act_zeta, p.act_omega, p.act_zeta);
    let nu = (wa / wa0).powi(2);
    1.0 - (1.0 - d.proximity) * nu + 1.5 * l * t * (1.0 - nu) + 3.0 * t * (za0 * wa0 * nu - za * wa)
}

/// `beta = s(k+1) - alpha s(k)` of the actuator at level A.
pub fn actuator_beta(
    p: &PhysicalParams,
    p0: &PhysicalParams,
    d: &Design,
    z: &ActuatorState,
) -> f64 {
    actuator_map(p, p0, d, z, z.s) - actuator_alpha(p, p0, d) * z.s
}

fn check_trace(trace: &Trace) -> Result<(), RobustError> {
    if trace.samples.len() < 4 {
        return Err(RobustError::TraceTooShort {
            len: trace.samples.len(),
            need: 4,
        });
    }
    Ok(())
}

/// The base states of a trace recorded with the MMI controller `par` on a plant with the true
/// parameters `p` (which fix the hold remainder), for samples `k` in `[2, n-2]` with
/// `t_k >= t_from`, every `stride`-th.
pub fn base_states(
    trace: &Trace,
    par: &MmiParams,
    p: &PhysicalParams,
    t_from: f64,
    stride: usize,
) -> Result<Vec<BaseState>, RobustError> {
    check_trace(trace)?;
    let t = trace.sample_period;
    let l = par.base.slope;
    let sm = &trace.samples;
    // the controller's x_d'' is the low-pass derivative of its x_d': replayed exactly
    let mut acc = LowPassDerivative::new(par.second_derivative_tau, t);
    let x_d_acc: Vec<f64> = sm.iter().map(|s| acc.update(s.x_d_rate)).collect();
    let m_b = p.m_b();
    let accel = |k: usize| {
        let s = &sm[k];
        (s.f + base_forces(p, s.x, s.xd, s.y, s.yd, true)) / m_b
    };
    let mut out = Vec::new();
    for k in (2..sm.len() - 1).step_by(stride.max(1)) {
        let (c, pr, nx) = (&sm[k], &sm[k - 1], &sm[k + 1]);
        if c.t < t_from {
            continue;
        }
        let x_d_next = ab2(c.x_d, c.x_d_rate, pr.x_d_rate, t);
        let x_d_rate_next = ab2(c.x_d_rate, x_d_acc[k], x_d_acc[k - 1], t);
        let x_next = ab2(c.x, c.xd, pr.xd, t);
        let xd_next = ab2(c.xd, accel(k), accel(k - 1), t);
        out.push(BaseState {
            s: c.s_x,
            e: c.x - c.x_d,
            x: c.x,
            y: c.y,
            yd: c.yd,
            x_prev: pr.x,
            xd_prev: pr.xd,
            y_prev: pr.y,
            yd_prev: pr.yd,
            f_prev: pr.f,
            x_d_rate: c.x_d_rate,
            x_d_acc: x_d_acc[k],
            x_d_rate_prev: pr.x_d_rate,
            x_d_acc_prev: x_d_acc[k - 1],
            ref_rem: (x_d_rate_next - nx.x_d_rate) + l * (x_d_next - nx.x_d),
            input_dev: c.f - c.f_d,
            hold_rem: (nx.xd - xd_next) + l * (nx.x - x_next),
        });
    }
    Ok(out)
}

/// The actuator states of a trace (see [`base_states`]).
pub fn actuator_states(
    trace: &Trace,
    par: &MmiParams,
    p: &PhysicalParams,
    t_from: f64,
    stride: usize,
) -> Result<Vec<ActuatorState>, RobustError> {
    check_trace(trace)?;
    let t = trace.sample_period;
    let l = par.actuator.slope;
    let sm = &trace.samples;
    let (wa, za) = (p.act_omega, p.act_zeta);
    let applied = |k: usize| sm[k].u.clamp(-p.u_max, p.u_max);
    let fdd = |k: usize| wa * wa * (applied(k) - sm[k].f) - 2.0 * za * wa * sm[k].fd;
    let mut out = Vec::new();
    for k in (2..sm.len() - 1).step_by(stride.max(1)) {
        let (c, pr, nx) = (&sm[k], &sm[k - 1], &sm[k + 1]);
        if c.t < t_from {
            continue;
        }
        let f_next = ab2(c.f, c.fd, pr.fd, t);
        let fd_next = ab2(c.fd, fdd(k), fdd(k - 1), t);
        out.push(ActuatorState {
            s: c.s_f,
            e: c.f - c.f_f,
            f: c.f,
            f_prev: pr.f,
            fd_prev: pr.fd,
            u_prev: pr.u,
            f_f_rate: c.f_f_rate,
            f_f_next: nx.f_f,
            f_f_rate_next: nx.f_f_rate,
            sat_dev: applied(k) - c.u_raw,
            hold_rem: (nx.fd - fd_next) + l * (nx.f - f_next),
        });
    }
    Ok(out)
}

/// `s(k+1)` recorded after each state of [`base_states`] / [`actuator_states`] with the same
/// `t_from` and `stride` (for residuals): `(s(k), s(k+1))` pairs of the module.
pub fn s_pairs(
    trace: &Trace,
    module: super::robust::Module,
    t_from: f64,
    stride: usize,
) -> Vec<(f64, f64)> {
    let sm = &trace.samples;
    if sm.len() < 4 {
        return Vec::new();
    }
    let pick = |k: usize| match module {
        super::robust::Module::Base => sm[k].s_x,
        super::robust::Module::Actuator => sm[k].s_f,
    };
    (2..sm.len() - 1)
        .step_by(stride.max(1))
        .filter(|&k| sm[k].t >= t_from)
        .map(|k| (pick(k), pick(k + 1)))
        .collect()
}
