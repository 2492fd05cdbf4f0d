//! Fixed-point accumulation: weights and moments held as integers so that sums are exact and
//! therefore independent of order, thread count and shard split (floating-point sums are not
//! associative; integer sums are, even when they wrap). A weight is stored in units of 2^-32,
//! moment terms in units of 2^-52 of the reference scale.
use super::StatsError;
use serde::{Deserialize, Serialize};

/// Fixed-point units per unit of weight: a unit weight is exactly `2^32`.
pub const WEIGHT_ONE: f64 = 4_294_967_296.0;
const MOMENT_ONE: f64 = 4_503_599_627_370_496.0; // 2^52
const I64_SAFE: f64 = 4.611_686_018_427_388e18; // 2^62

/// A weight in fixed-point units (rounded to nearest, saturating for absurdly large weights).
#[inline]
pub fn quantize_weight(w: f64) -> u64 {
    (w * WEIGHT_ONE + 0.5) as u64
}

/// A moment term in fixed-point units; the i64 fast path covers every in-grid sample and the
/// i128 conversion (a slow library call) only the rare far-outside one.
#[inline]
fn fx(v: f64) -> i128 {
    let s = v * MOMENT_ONE;
    if s.abs() < I64_SAFE {
        s as i64 as i128
    } else {
        s as i128
    }
}

/// Terms below this in fixed-point units (`2^52`) are summed in `i64` blocks of [`BLOCK`]
/// terms, which cannot overflow (`BLOCK * 2^52 < 2^63`).
const SMALL: f64 = 4_503_599_627_370_496.0;

/// A term in fixed-point units below [`SMALL`] (NaN is not).
#[inline(always)]
fn is_small(s: f64) -> bool {
    s.abs() < SMALL
}

/// Terms per `i64` block of [`unit_sums`].
const BLOCK: usize = 1024;

// a block's sum of terms below `SMALL` stays inside the i64 range
const _: () = assert!((BLOCK as f64) * SMALL < i64::MAX as f64);

/// `sum_i fx(term(i)[k])` for `i < n`, each `k`, in wrapping `i128`: the sums of the unit-weight
/// moments. Integer addition is exact and associative, so the order in which the terms are
/// added does not matter: terms below [`SMALL`] (every sample inside its grid's box) are summed
/// in `i64` blocks, branch-free, which the compiler vectorizes (the AVX-512DQ copy converts
/// eight doubles at once); a block holding a larger term adds those through [`fx`] in a second
/// pass. Same bits as adding `fx` of every term (`the_blocked_sums_equal_the_term_by_term_sums`).
#[inline]
fn unit_sums<const K: usize>(n: usize, term: impl Fn(usize) -> [f64; K]) -> [i128; K] {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx512dq") {
        // SAFETY: the CPU reports the features.
        return unsafe { unit_sums_avx512(n, term) };
    }
    unit_sums_impl(n, term)
}

/// [`unit_sums`] compiled for AVX-512F and DQ (packed double-to-integer conversion).
///
/// # Safety
/// The CPU must support AVX-512F and AVX-512DQ.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq")]
unsafe fn unit_sums_avx512<const K: usize>(
    n: usize,
    term: impl Fn(usize) -> [f64; K],
) -> [i128; K] {
    unit_sums_impl(n, term)
}

#[inline(always)]
fn unit_sums_impl<const K: usize>(n: usize, term: impl Fn(usize) -> [f64; K]) -> [i128; K] {
    let mut tot = [0i128; K];
    let mut start = 0;
    while start < n {
        let end = (start + BLOCK).min(n);
        let (mut block, mut large) = ([0i64; K], false);
        for i in start..end {
            let t = term(i);
            for k in 0..K {
                let s = t[k] * MOMENT_ONE;
                let small = is_small(s);
                large |= !small;
                let s = if small { s } else { 0.0 };
                // SAFETY: `s` is finite and below 2^52 in magnitude, so it fits an i64 (the
                // checked `as` would add a saturation test per term that keeps the loop scalar)
                block[k] = block[k].wrapping_add(unsafe { s.to_int_unchecked::<i64>() });
            }
        }
        if large {
            for i in start..end {
                let t = term(i);
                for k in 0..K {
                    if !is_small(t[k] * MOMENT_ONE) {
                        tot[k] = tot[k].wrapping_add(fx(t[k]));
                    }
                }
            }
        }
        for k in 0..K {
            tot[k] = tot[k].wrapping_add(block[k] as i128);
        }
        start = end;
    }
    tot
}

#[inline]
fn check_weight(index: usize, w: f64) -> Result<(), StatsError> {
    if w.is_finite() && w >= 0.0 {
        Ok(())
    } else {
        Err(StatsError::InvalidWeight { index, weight: w })
    }
}

pub(crate) fn validate_weights(ws: &[f64]) -> Result<(), StatsError> {
    match ws.iter().position(|w| !(w.is_finite() && *w >= 0.0)) {
        Some(i) => check_weight(i, ws[i]),
        None => Ok(()),
    }
}

pub(crate) fn validate_samples(xs: &[f64]) -> Result<(), StatsError> {
    // blocks tested without an early exit (which the compiler vectorizes); the first
    // non-finite sample searched for only in a block that has one
    const B: usize = 256;
    let bad = |c: &[f64]| c.iter().fold(false, |bad, x| bad | !x.is_finite());
    let first_bad_block = xs.chunks(B).position(bad);
    let Some(b) = first_bad_block else {
        return Ok(());
    };
    match xs[b * B..]
        .iter()
        .position(|x| !x.is_finite())
        .map(|i| b * B + i)
    {
        Some(i) => Err(StatsError::NonFinite {
            index: i,
            value: xs[i],
        }),
        None => Ok(()),
    }
}

/// Weighted moments of 1-D data about a fixed reference (`u = (x - center) / scale`), merged
/// exactly. Variance follows `numpy.cov(x, aweights=w)`, as scipy's `gaussian_kde` does.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Moments1 {
    center: FixedF64,
    scale: FixedF64,
    n: u64,
    sw: u128,
    sw2: u128,
    su: i128,
    suu: i128,
}

/// An `f64` compared and hashed by its bits, so that moments can be `Eq`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(transparent)]
struct FixedF64(#[serde(with = "f64_bits")] u64);

mod f64_bits {
    use serde::{Deserialize, Deserializer, Serializer};
    pub fn serialize<S: Serializer>(b: &u64, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_f64(f64::from_bits(*b))
    }
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<u64, D::Error> {
        Ok(f64::deserialize(d)?.to_bits())
    }
}

impl FixedF64 {
    fn get(self) -> f64 {
        f64::from_bits(self.0)
    }
}

impl Moments1 {
    /// Empty moments about `center`, scaled by `scale` (choose the data's rough centre and
    /// half-range so that in-range terms keep full precision).
    pub fn new(center: f64, scale: f64) -> Self {
        let scale = if scale.is_finite() && scale > 0.0 {
            scale
        } else {
            1.0
        };
        let center = if center.is_finite() { center } else { 0.0 };
        Moments1 {
            center: FixedF64(center.to_bits()),
            scale: FixedF64(scale.to_bits()),
            n: 0,
            sw: 0,
            sw2: 0,
            su: 0,
            suu: 0,
        }
    }

    /// Add one sample of weight `w` (assumed finite and >= 0; see the accumulators for checks).
    pub fn add(&mut self, x: f64, w: f64) {
        self.add_slice(&[x], Some(&[w]));
    }

    /// Add samples, optionally weighted (weights assumed valid). Each term is quantised on
    /// its own, so the sums do not depend on how samples are split into slices.
    pub fn add_slice(&mut self, xs: &[f64], ws: Option<&[f64]>) {
        let c = self.center.get();
        let inv = 1.0 / self.scale.get();
        let (mut su, mut suu) = (0i128, 0i128);
        match ws {
            None => {
                [su, suu] = unit_sums(xs.len(), |i| {
                    let u = (xs[i] - c) * inv;
                    [u, u * u]
                });
                let q = quantize_weight(1.0) as u128;
                let n = xs.len() as u128;
                self.sw = self.sw.wrapping_add(q * n);
                self.sw2 = self.sw2.wrapping_add(q * q * n);
            }
            Some(ws) => {
                let (mut sw, mut sw2) = (0u128, 0u128);
                for (&x, &w) in xs.iter().zip(ws) {
                    let q = quantize_weight(w);
                    let w = q as f64 / WEIGHT_ONE;
                    let u = (x - c) * inv;
                    sw = sw.wrapping_add(q as u128);
                    sw2 = sw2.wrapping_add((q as u128).wrapping_mul(q as u128));
                    su = su.wrapping_add(fx(w * u));
                    suu = suu.wrapping_add(fx(w * u * u));
                }
                self.sw = self.sw.wrapping_add(sw);
                self.sw2 = self.sw2.wrapping_add(sw2);
            }
        }
        self.n += xs.len() as u64;
        self.su = self.su.wrapping_add(su);
        self.suu = self.suu.wrapping_add(suu);
    }

    /// Merge `other` (same reference) into `self`; exact, so order never matters.
    pub fn merge(&mut self, other: &Moments1) -> Result<(), StatsError> {
        if self.center != other.center || self.scale != other.scale {
            return Err(StatsError::GridMismatch {
                left: format!("moments about {} / {}", self.center.get(), self.scale.get()),
                right: format!(
                    "moments about {} / {}",
                    other.center.get(),
                    other.scale.get()
                ),
            });
        }
        self.n += other.n;
        self.sw = self.sw.wrapping_add(other.sw);
        self.sw2 = self.sw2.wrapping_add(other.sw2);
        self.su = self.su.wrapping_add(other.su);
        self.suu = self.suu.wrapping_add(other.suu);
        Ok(())
    }

    /// Number of samples.
    pub fn n(&self) -> u64 {
        self.n
    }

    /// Sum of weights.
    pub fn sum_weights(&self) -> f64 {
        self.sw as f64 / WEIGHT_ONE
    }

    /// Effective sample size `(sum w)^2 / sum w^2` (equal to `n` for unit weights).
    pub fn neff(&self) -> f64 {
        let sw = self.sw as f64 / WEIGHT_ONE;
        let sw2 = self.sw2 as f64 / (WEIGHT_ONE * WEIGHT_ONE);
        if sw2 > 0.0 {
            sw * sw / sw2
        } else {
            0.0
        }
    }

    /// Weighted mean.
    pub fn mean(&self) -> f64 {
        let sw = self.sum_weights();
        self.center.get() + self.scale.get() * (self.su as f64 / MOMENT_ONE) / sw
    }

    /// Weighted, bias-corrected variance (`numpy.cov` with `aweights`: divisor
    /// `sum w - sum w^2 / sum w`, which is `n - 1` for unit weights).
    pub fn variance(&self) -> f64 {
        let sw = self.sum_weights();
        let sw2 = self.sw2 as f64 / (WEIGHT_ONE * WEIGHT_ONE);
        let su = self.su as f64 / MOMENT_ONE;
        let suu = self.suu as f64 / MOMENT_ONE;
        let ss = suu - su * su / sw;
        let s = self.scale.get();
        s * s * ss / (sw - sw2 / sw)
    }
}

/// Weighted moments of 2-D data about a fixed reference, merged exactly (see [`Moments1`]).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Moments2 {
    center: [FixedF64; 2],
    scale: [FixedF64; 2],
    n: u64,
    sw: u128,
    sw2: u128,
    su: i128,
    sv: i128,
    suu: i128,
    svv: i128,
    suv: i128,
}

impl Moments2 {
    /// Empty moments about `center`, scaled by `scale`, per axis.
    pub fn new(center: [f64; 2], scale: [f64; 2]) -> Self {
        let f = |c: f64| FixedF64(if c.is_finite() { c } else { 0.0 }.to_bits());
        let g = |s: f64| FixedF64(if s.is_finite() && s > 0.0 { s } else { 1.0 }.to_bits());
        Moments2 {
            center: [f(center[0]), f(center[1])],
            scale: [g(scale[0]), g(scale[1])],
            n: 0,
            sw: 0,
            sw2: 0,
            su: 0,
            sv: 0,
            suu: 0,
            svv: 0,
            suv: 0,
        }
    }

    /// Add one sample of weight `w` (assumed finite and >= 0).
    pub fn add(&mut self, x: f64, y: f64, w: f64) {
        self.add_slice(&[x], &[y], Some(&[w]));
    }

    /// Add pairs `(xs[i], ys[i])`, optionally weighted (weights assumed valid); each term is
    /// quantised on its own.
    pub fn add_slice(&mut self, xs: &[f64], ys: &[f64], ws: Option<&[f64]>) {
        let (cx, cy) = (self.center[0].get(), self.center[1].get());
        let (ix, iy) = (1.0 / self.scale[0].get(), 1.0 / self.scale[1].get());
        let (mut su, mut sv, mut suu, mut svv, mut suv) = (0i128, 0i128, 0i128, 0i128, 0i128);
        let n = xs.len().min(ys.len());
        match ws {
            None => {
                let (xs, ys) = (&xs[..n], &ys[..n]);
                [su, sv, suu, svv, suv] = unit_sums(n, |i| {
                    let u = (xs[i] - cx) * ix;
                    let v = (ys[i] - cy) * iy;
                    [u, v, u * u, v * v, u * v]
                });
                let q = quantize_weight(1.0) as u128;
                self.sw = self.sw.wrapping_add(q * n as u128);
                self.sw2 = self.sw2.wrapping_add(q * q * n as u128);
            }
            Some(ws) => {
                let (mut sw, mut sw2) = (0u128, 0u128);
                for ((&x, &y), &w) in xs.iter().zip(ys).zip(ws) {
                    let q = quantize_weight(w);
                    let w = q as f64 / WEIGHT_ONE;
                    let u = (x - cx) * ix;
                    let v = (y - cy) * iy;
                    sw = sw.wrapping_add(q as u128);
                    sw2 = sw2.wrapping_add((q as u128).wrapping_mul(q as u128));
                    let (wu, wv) = (w * u, w * v);
                    su = su.wrapping_add(fx(wu));
                    sv = sv.wrapping_add(fx(wv));
                    suu = suu.wrapping_add(fx(wu * u));
                    svv = svv.wrapping_add(fx(wv * v));
                    suv = suv.wrapping_add(fx(wu * v));
                }
                self.sw = self.sw.wrapping_add(sw);
                self.sw2 = self.sw2.wrapping_add(sw2);
            }
        }
        self.n += n as u64;
        self.su = self.su.wrapping_add(su);
        self.sv = self.sv.wrapping_add(sv);
        self.suu = self.suu.wrapping_add(suu);
        self.svv = self.svv.wrapping_add(svv);
        self.suv = self.suv.wrapping_add(suv);
    }

    /// Merge `other` (same reference) into `self`; exact.
    pub fn merge(&mut self, other: &Moments2) -> Result<(), StatsError> {
        if self.center != other.center || self.scale != other.scale {
            return Err(StatsError::GridMismatch {
                left: "2-D moments reference".into(),
                right: "a different reference".into(),
            });
        }
        self.n += other.n;
        self.sw = self.sw.wrapping_add(other.sw);
        self.sw2 = self.sw2.wrapping_add(other.sw2);
        self.su = self.su.wrapping_add(other.su);
        self.sv = self.sv.wrapping_add(other.sv);
        self.suu = self.suu.wrapping_add(other.suu);
        self.svv = self.svv.wrapping_add(other.svv);
        self.suv = self.suv.wrapping_add(other.suv);
        Ok(())
    }

    /// Number of samples.
    pub fn n(&self) -> u64 {
        self.n
    }

    /// Sum of weights.
    pub fn sum_weights(&self) -> f64 {
        self.sw as f64 / WEIGHT_ONE
    }

    /// Effective sample size `(sum w)^2 / sum w^2`.
    pub fn neff(&self) -> f64 {
        let sw = self.sum_weights();
        let sw2 = self.sw2 as f64 / (WEIGHT_ONE * WEIGHT_ONE);
        if sw2 > 0.0 {
            sw * sw / sw2
        } else {
            0.0
        }
    }

    /// Weighted mean `[x, y]`.
    pub fn mean(&self) -> [f64; 2] {
        let sw = self.sum_weights();
        [
            self.center[0].get() + self.scale[0].get() * (self.su as f64 / MOMENT_ONE) / sw,
            self.center[1].get() + self.scale[1].get() * (self.sv as f64 / MOMENT_ONE) / sw,
        ]
    }

    /// Weighted, bias-corrected covariance matrix (as `numpy.cov` with `aweights`).
    pub fn covariance(&self) -> [[f64; 2]; 2] {
        let sw = self.sum_weights();
        let sw2 = self.sw2 as f64 / (WEIGHT_ONE * WEIGHT_ONE);
        let su = self.su as f64 / MOMENT_ONE;
        let sv = self.sv as f64 / MOMENT_ONE;
        let suu = self.suu as f64 / MOMENT_ONE;
        let svv = self.svv as f64 / MOMENT_ONE;
        let suv = self.suv as f64 / MOMENT_ONE;
        let d = sw - sw2 / sw;
        let (s0, s1) = (self.scale[0].get(), self.scale[1].get());
        let cxx = s0 * s0 * (suu - su * su / sw) / d;
        let cyy = s1 * s1 * (svv - sv * sv / sw) / d;
        let cxy = s0 * s1 * (suv - su * sv / sw) / d;
        [[cxx, cxy], [cxy, cyy]]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The first non-finite sample is found wherever it lies (in the first block, at and
    /// around block edges, in the last, several of them), and finite data passes.
    #[test]
    fn the_blocked_validation_finds_the_first_non_finite_sample() {
        let n = 1100;
        assert!(validate_samples(&vec![1.5; n]).is_ok());
        assert!(validate_samples(&[]).is_ok());
        for bad in [0, 1, 255, 256, 257, 511, 512, 1000, n - 1] {
            for v in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                let mut xs: Vec<f64> = (0..n).map(|i| i as f64 * 0.25 - 3.0).collect();
                xs[bad] = v;
                if bad + 300 < n {
                    xs[bad + 300] = f64::NAN;
                }
                match validate_samples(&xs) {
                    Err(StatsError::NonFinite { index, value }) => {
                        assert_eq!(index, bad);
                        assert_eq!(value.to_bits(), v.to_bits());
                    }
                    other => panic!("{bad}: {other:?}"),
                }
            }
        }
    }

    /// The blocked unit-weight sums give the term-by-term `fx` sums, in the dispatched copy
    /// and the baseline one: terms inside the box, terms past `SMALL` and past the `i64` range
    /// in some blocks, infinities and NaN, at lengths around the block size.
    #[test]
    fn the_blocked_sums_equal_the_term_by_term_sums() {
        use rand::Rng;
        let mut r = rand_pcg::Pcg64Mcg::new(3);
        for n in [0usize, 1, 2, 1023, 1024, 1025, 2049, 5000] {
            for far in [false, true] {
                let xs: Vec<f64> = (0..n)
                    .map(|i| {
                        let x = r.random::<f64>() * 2.0 - 1.0;
                        match (far, i % 997) {
                            (true, 5) => x * 3.0,
                            (true, 6) => x * 5e4,
                            (true, 7) => f64::INFINITY,
                            (true, 8) => f64::NAN,
                            _ => x,
                        }
                    })
                    .collect();
                let term = |i: usize| {
                    let u = xs[i] * 0.999;
                    [u, u * u, -u * 0.5]
                };
                let mut want = [0i128; 3];
                for i in 0..n {
                    for (w, t) in want.iter_mut().zip(term(i)) {
                        *w = w.wrapping_add(fx(t));
                    }
                }
                assert_eq!(unit_sums(n, term), want, "n {n}, far {far}");
                assert_eq!(unit_sums_impl(n, term), want, "n {n}, far {far}");
            }
        }
    }

    #[test]
    fn moments_match_two_pass() {
        let xs: Vec<f64> = (0..1000)
            .map(|i| ((i * 7919) % 1000) as f64 * 0.01 - 3.0)
            .collect();
        let mut m = Moments1::new(2.0, 5.0);
        for &x in &xs {
            m.add(x, 1.0);
        }
        let n = xs.len() as f64;
        let mean = xs.iter().sum::<f64>() / n;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
        assert!((m.mean() - mean).abs() < 1e-13, "{} {}", m.mean(), mean);
        assert!((m.variance() / var - 1.0).abs() < 1e-13);
        assert_eq!(m.neff(), n);
    }

    #[test]
    fn moments_survive_json() {
        let mut m = Moments2::new([0.5, -1.0], [3.0, 2.0]);
        m.add(1.0, 2.0, 0.25);
        m.add(-1e9, 2.0, 3.0);
        let s = serde_json::to_string(&m).unwrap();
        let back: Moments2 = serde_json::from_str(&s).unwrap();
        assert_eq!(back, m);
    }
}
