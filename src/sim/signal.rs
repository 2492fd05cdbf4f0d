//! Signal processing for the metrics: a zero-phase Butterworth filter (forward-backward
//! biquads, padded by a Burg autoregressive extrapolation and started from the filter's steady
//! state) and a Hann-windowed FFT peak finder. Written here because the filters must match
//! scipy's `butter` + `sosfiltfilt` conventions exactly and no Rust crate offers zero-phase
//! filtering with this padding; the FFT itself is realfft's.

/// Dominant sinusoid of `x` sampled at `fs`: `(frequency, amplitude)`, from a Hann-windowed FFT
/// with the two-bin Hann interpolation (frequency and scalloping loss corrected). The DC bin is
/// ignored. `None` for fewer than 4 samples or a zero signal.
pub fn spectral_peak(x: &[f64], fs: f64) -> Option<(f64, f64)> {
    let n = x.len();
    if n < 4 || fs.is_nan() || fs <= 0.0 || x.iter().any(|v| !v.is_finite()) {
        return None;
    }
    // the window and its sum kept per thread for the last length (a Monte Carlo batch asks
    // for the same length every run: the same numbers, without n cosines per call)
    thread_local! {
        static HANN: std::cell::RefCell<(Vec<f64>, f64)> =
            const { std::cell::RefCell::new((Vec::new(), 0.0)) };
    }
    let (mut buf, wsum): (Vec<f64>, f64) = HANN.with(|h| {
        let mut h = h.borrow_mut();
        if h.0.len() != n {
            let w: Vec<f64> = (0..n)
                .map(|i| 0.5 - 0.5 * (2.0 * std::f64::consts::PI * i as f64 / n as f64).cos())
                .collect();
            let wsum = w.iter().sum();
            *h = (w, wsum);
        }
        (x.iter().zip(&h.0).map(|(a, b)| a * b).collect(), h.1)
    });
    // one planner per thread: a Monte Carlo batch asks for the same length every run, and the
    // planner hands back the plan it made the first time (the same plan, the same bits)
    thread_local! {
        static PLANNER: std::cell::RefCell<realfft::RealFftPlanner<f64>> =
            std::cell::RefCell::new(realfft::RealFftPlanner::new());
    }
    let fft = PLANNER.with(|p| p.borrow_mut().plan_fft_forward(n));
    let mut spec = fft.make_output_vec();
    fft.process(&mut buf, &mut spec).ok()?;
    let (k, peak) = peak_bin(&spec)?;
    if peak.is_nan() || peak <= 0.0 {
        return None;
    }
    // Hann two-bin interpolation: with alpha = |X(k+-1)| / |X(k)| on the larger neighbour's
    // side, the offset is (2 alpha - 1) / (alpha + 1) bins
    let left = if k > 1 { spec[k - 1].norm() } else { 0.0 };
    let right = spec.get(k + 1).map_or(0.0, |c| c.norm());
    let (side, nb) = if right >= left {
        (1.0, right)
    } else {
        (-1.0, left)
    };
    let alpha = nb / peak;
    let delta = ((2.0 * alpha - 1.0) / (alpha + 1.0)).clamp(0.0, 1.0);
    let d = side * delta;
    // Hann window spectrum at an offset of d bins, relative to its centre: sinc(d) / (1 - d^2)
    let gain = if delta < 1e-12 {
        1.0
    } else {
        let pd = std::f64::consts::PI * delta;
        (pd.sin() / pd) / (1.0 - delta * delta)
    };
    let amp = 2.0 * peak / (wsum * gain);
    let f = (k as f64 + d) * fs / n as f64;
    Some((f, amp))
}

/// The bin past DC with the largest magnitude `|X(k)|` (`Complex::norm`, a `hypot`), the last
/// of equal ones, and that magnitude: the `max_by(total_cmp)` of every bin's norm. A `hypot` is
/// ~20 ns, so the norms are taken only of the bins whose squared magnitude is within 1e-12
/// relative of the largest: a bin whose norm is at least the peak's has a square within
/// ~1e-15 of the largest square (each is within an ulp or two of its exact value), so no other
/// bin can be, or tie with, the peak, and the choice is the same. Where a square can leave the
/// normal range (a non-finite or tiny largest square) every norm is taken.
fn peak_bin(spec: &[realfft::num_complex::Complex<f64>]) -> Option<(usize, f64)> {
    let (mut max_sq, mut finite) = (0.0f64, true);
    for c in spec.iter().skip(1) {
        let q = c.norm_sqr();
        finite &= q.is_finite();
        max_sq = max_sq.max(q);
    }
    // outside the normal range every bin is a candidate, a NaN one too
    let floor = if finite && max_sq > 1e-280 {
        max_sq * (1.0 - 1e-12)
    } else {
        f64::NEG_INFINITY
    };
    spec.iter()
        .enumerate()
        .skip(1)
        .filter(|(_, c)| {
            let q = c.norm_sqr();
            q >= floor || q.is_nan()
        })
        .map(|(k, c)| (k, c.norm()))
        .max_by(|a, b| a.1.total_cmp(&b.1))
}

/// One second-order section `b0 + b1 z^-1 + b2 z^-2 / (1 + a1 z^-1 + a2 z^-2)`, transposed
/// direct form II.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Biquad {
    /// Numerator `[b0, b1, b2]`.
    pub b: [f64; 3],
    /// Denominator `[a1, a2]` (`a0 = 1`).
    pub a: [f64; 2],
}

impl Biquad {
    /// DC gain `H(1)`.
    pub fn dc_gain(&self) -> f64 {
        (self.b[0] + self.b[1] + self.b[2]) / (1.0 + self.a[0] + self.a[1])
    }
}

/// A zero-phase filter: Butterworth sections run forward then backward (`filtfilt`), so the
/// magnitude is squared and the phase cancels.
///
/// Written here because no well-kept Rust crate offers a forward-backward filter with edge
/// padding and steady-state initial conditions (the `scipy.signal.sosfiltfilt` behaviour the
/// metric definitions rely on); the design is the textbook bilinear transform of the analogue
/// Butterworth prototype, prewarped at the corner, one biquad per conjugate pole pair.
#[derive(Clone, Debug, PartialEq)]
pub struct ZeroPhase {
    sections: Vec<Biquad>,
    /// Samples of odd-reflection padding at each end (clipped to the signal length).
    pub pad: usize,
}

pub(crate) fn butter_sections(fc: f64, fs: f64, order: usize, high: bool) -> Vec<Biquad> {
    let k = (std::f64::consts::PI * fc / fs).tan();
    let pairs = order.div_ceil(2).max(1);
    let n = 2 * pairs;
    (0..pairs)
        .map(|i| {
            let theta = std::f64::consts::PI * (2 * i + 1) as f64 / (2 * n) as f64;
            let q = 1.0 / (2.0 * theta.cos());
            let norm = 1.0 / (1.0 + k / q + k * k);
            let a = [2.0 * (k * k - 1.0) * norm, (1.0 - k / q + k * k) * norm];
            let b = if high {
                [norm, -2.0 * norm, norm]
            } else {
                let b0 = k * k * norm;
                [b0, 2.0 * b0, b0]
            };
            Biquad { b, a }
        })
        .collect()
}

impl ZeroPhase {
    /// Butterworth low-pass of (even-rounded) `order` at `fc` Hz, sample rate `fs`.
    pub fn lowpass(fc: f64, fs: f64, order: usize) -> Self {
        Self {
            sections: butter_sections(fc, fs, order, false),
            pad: pad_for(fc, fs),
        }
    }
    /// Butterworth high-pass at `fc` Hz.
    pub fn highpass(fc: f64, fs: f64, order: usize) -> Self {
        Self {
            sections: butter_sections(fc, fs, order, true),
            pad: pad_for(fc, fs),
        }
    }
    /// Band-pass `[f_lo, f_hi]`: a high-pass at `f_lo` cascaded with a low-pass at `f_hi`, each
    /// of `order` (for bands as wide as an octave or more this is the practical equivalent of
    /// the low-pass-to-band-pass transformed design). The low-pass is dropped when `f_hi` is at
    /// or above Nyquist.
    pub fn bandpass(f_lo: f64, f_hi: f64, fs: f64, order: usize) -> Self {
        let mut sections = butter_sections(f_lo, fs, order, true);
        if f_hi < 0.5 * fs {
            sections.extend(butter_sections(f_hi, fs, order, false));
        }
        Self {
            sections,
            pad: pad_for(f_lo, fs),
        }
    }
    /// The sections, in order.
    pub fn sections(&self) -> &[Biquad] {
        &self.sections
    }

    /// Forward-backward filtering of `x`, padded at each end by an autoregressive extrapolation
    /// of the signal (odd reflection for short signals) and started from the steady state of the
    /// first padded value at each pass, so the transients of the edges land in the padding.
    ///
    /// Why not scipy's odd reflection alone: it matches value and slope at the edge but shifts
    /// the padded mean by twice the edge value of any oscillation, and a high-pass answers that
    /// step with a ringing at its corner that lasts several of its time constants (15 % of a
    /// 15 Hz sine's amplitude a period inside a 0.5 s segment). A Burg AR model continues a sum
    /// of sinusoids and a smooth trend as they are.
    pub fn filtfilt(&self, x: &[f64]) -> Vec<f64> {
        match self.padded(x) {
            Err(done) => done,
            Ok(mut ext) => {
                self.pass(&mut ext.samples);
                ext.samples.reverse();
                self.pass(&mut ext.samples);
                ext.finish()
            }
        }
    }

    /// `(self.filtfilt(x), other.filtfilt(y))`, the two filters' passes side by side, sample
    /// by sample over their common length ([`pass_pair`]): each signal gets the operations of
    /// its own `filtfilt`, so the bits are the same, but the two recursions (each a chain of
    /// dependent operations per sample) overlap instead of following each other.
    pub fn filtfilt_pair(&self, x: &[f64], other: &ZeroPhase, y: &[f64]) -> (Vec<f64>, Vec<f64>) {
        match (self.padded(x), other.padded(y)) {
            (Ok(mut a), Ok(mut b)) => {
                pass_pair(
                    &self.sections,
                    &mut a.samples,
                    &other.sections,
                    &mut b.samples,
                );
                a.samples.reverse();
                b.samples.reverse();
                pass_pair(
                    &self.sections,
                    &mut a.samples,
                    &other.sections,
                    &mut b.samples,
                );
                (a.finish(), b.finish())
            }
            _ => (self.filtfilt(x), other.filtfilt(y)),
        }
    }

    /// The padded signal [`Self::filtfilt`] passes over, or (`Err`) its whole result for a
    /// signal too short or not finite.
    fn padded(&self, x: &[f64]) -> Result<Padded, Vec<f64>> {
        let n = x.len();
        if n == 0 {
            return Err(Vec::new());
        }
        if n == 1 || x.iter().any(|v| !v.is_finite()) {
            let g: f64 = self.sections.iter().map(|s| s.dc_gain()).product();
            if n == 1 {
                return Err(vec![x[0] * g * g]);
            }
            // nothing meaningful to filter; keep the non-finite values visible
            return Err(x
                .iter()
                .map(|v| if v.is_finite() { 0.0 } else { *v })
                .collect());
        }
        let p = self.pad;
        let (left, right) = if n >= 4 * AR_ORDER {
            let rev: Vec<f64> = x[..n.min(AR_FIT)].iter().rev().copied().collect();
            let mut left = ar_extend(&rev, p);
            left.reverse();
            (left, ar_extend(x, p))
        } else {
            let p = p.min(n - 1);
            (
                (1..=p).rev().map(|i| 2.0 * x[0] - x[i]).collect(),
                (1..=p).map(|i| 2.0 * x[n - 1] - x[n - 1 - i]).collect(),
            )
        };
        let lp = left.len();
        let mut ext = Vec::with_capacity(n + lp + right.len());
        ext.extend_from_slice(&left);
        ext.extend_from_slice(x);
        ext.extend_from_slice(&right);
        Ok(Padded {
            samples: ext,
            left: lp,
            len: n,
        })
    }

    /// One pass of the cascade over `x`, in place: the sections for up to four at a time
    /// sample by sample ([`pass_fixed`]), more one after the other.
    fn pass(&self, x: &mut [f64]) {
        pass_sections(&self.sections, x);
    }
}

impl Biquad {
    /// The state `(z1, z2)` at rest under a constant input `level` (scipy's `lfilter_zi` for
    /// one section).
    #[inline(always)]
    fn rest_state(&self, level: f64) -> (f64, f64) {
        let g = self.dc_gain();
        ((g - self.b[0]) * level, (self.b[2] - self.a[1] * g) * level)
    }

    /// One sample through the section (transposed direct form II).
    #[inline(always)]
    fn step(&self, xin: f64, z1: &mut f64, z2: &mut f64) -> f64 {
        let y = self.b[0] * xin + *z1;
        *z1 = self.b[1] * xin - self.a[0] * y + *z2;
        *z2 = self.b[2] * xin - self.a[1] * y;
        y
    }
}

/// A padded signal between the passes of [`ZeroPhase::filtfilt`].
struct Padded {
    samples: Vec<f64>,
    /// Samples of padding before the signal.
    left: usize,
    /// The signal's length.
    len: usize,
}

impl Padded {
    /// The signal's stretch after the backward pass (the samples still reversed).
    fn finish(mut self) -> Vec<f64> {
        self.samples.reverse();
        self.samples[self.left..self.left + self.len].to_vec()
    }
}

/// The state of `S` sections in cascade: each section's `(z1, z2)`.
struct Cascade<'a, const S: usize> {
    sec: &'a [Biquad; S],
    z1: [f64; S],
    z2: [f64; S],
}

impl<'a, const S: usize> Cascade<'a, S> {
    /// The sections at rest under the first input `x0` (each under its input's level).
    #[inline(always)]
    fn at_rest(sec: &'a [Biquad; S], x0: f64) -> Self {
        let (mut z1, mut z2) = ([0.0; S], [0.0; S]);
        let mut level = x0;
        for j in 0..S {
            (z1[j], z2[j]) = sec[j].rest_state(level);
            level *= sec[j].dc_gain();
        }
        Self { sec, z1, z2 }
    }

    /// One sample through every section.
    #[inline(always)]
    fn step(&mut self, v: f64) -> f64 {
        let mut y = v;
        for j in 0..S {
            y = self.sec[j].step(y, &mut self.z1[j], &mut self.z2[j]);
        }
        y
    }
}

/// The passes of two cascades `a` over `xa` and `b` over `xb`, in place, sample by sample
/// side by side over their common length and then the longer one alone: each signal gets
/// [`ZeroPhase::pass`]'s operations. Cascades of two or four sections (Butterworth low- and
/// high-passes and band-passes of order three or four); others pass one after the other.
fn pass_pair(a: &[Biquad], xa: &mut [f64], b: &[Biquad], xb: &mut [f64]) {
    match (a.len(), b.len()) {
        (2, 2) => pass_fixed_pair::<2, 2>(a, xa, b, xb),
        (2, 4) => pass_fixed_pair::<2, 4>(a, xa, b, xb),
        (4, 2) => pass_fixed_pair::<4, 2>(a, xa, b, xb),
        (4, 4) => pass_fixed_pair::<4, 4>(a, xa, b, xb),
        _ => {
            pass_sections(a, xa);
            pass_sections(b, xb);
        }
    }
}

#[inline(always)]
fn pass_fixed_pair<const SA: usize, const SB: usize>(
    a: &[Biquad],
    xa: &mut [f64],
    b: &[Biquad],
    xb: &mut [f64],
) {
    let (Ok(sa), Ok(sb)) = (<&[Biquad; SA]>::try_from(a), <&[Biquad; SB]>::try_from(b)) else {
        return;
    };
    let (Some(&a0), Some(&b0)) = (xa.first(), xb.first()) else {
        pass_fixed::<SA>(a, xa);
        pass_fixed::<SB>(b, xb);
        return;
    };
    let (mut ca, mut cb) = (Cascade::at_rest(sa, a0), Cascade::at_rest(sb, b0));
    let m = xa.len().min(xb.len());
    let (ha, ta) = xa.split_at_mut(m);
    let (hb, tb) = xb.split_at_mut(m);
    for (va, vb) in ha.iter_mut().zip(hb.iter_mut()) {
        *va = ca.step(*va);
        *vb = cb.step(*vb);
    }
    for v in ta {
        *v = ca.step(*v);
    }
    for v in tb {
        *v = cb.step(*v);
    }
}

/// [`ZeroPhase::pass`] of the sections `sections`.
fn pass_sections(sections: &[Biquad], x: &mut [f64]) {
    match sections.len() {
        0 => {}
        1 => pass_fixed::<1>(sections, x),
        2 => pass_fixed::<2>(sections, x),
        3 => pass_fixed::<3>(sections, x),
        4 => pass_fixed::<4>(sections, x),
        _ => {
            let mut level = x[0];
            for s in sections {
                let (mut z1, mut z2) = s.rest_state(level);
                for v in x.iter_mut() {
                    *v = s.step(*v, &mut z1, &mut z2);
                }
                level *= s.dc_gain();
            }
        }
    }
}

/// One pass of `S` sections in cascade over `x`, each sample through all of them before the
/// next: every section sees the same inputs (the previous section's outputs) and does the same
/// operations as section after section over the whole signal, so the bits are the same, but
/// the `S` recursions (each a chain of four dependent operations per sample) overlap instead of
/// following each other. Each section starts at rest under its input's first value, as
/// section by section.
#[inline(always)]
fn pass_fixed<const S: usize>(sections: &[Biquad], x: &mut [f64]) {
    let Ok(sec) = <&[Biquad; S]>::try_from(sections) else {
        return;
    };
    let Some(&x0) = x.first() else {
        return;
    };
    let mut c = Cascade::at_rest(sec, x0);
    for v in x.iter_mut() {
        *v = c.step(*v);
    }
}

/// Order of the autoregressive model that extends a segment at its edges.
pub(crate) const AR_ORDER: usize = 16;

/// Samples at each edge the autoregressive model is fitted to (2 s at 1 kHz).
pub(crate) const AR_FIT: usize = 2048;

/// Burg's AR coefficients `a[0] = 1, a[1..=order]` of `x` (zero mean assumed):
/// `x[n] ~ -sum a[k] x[n - k]`. Burg's recursion keeps every reflection coefficient within
/// [-1, 1], so the model is stable and its extrapolation cannot blow up.
///
/// The backward errors are double-buffered: stage `m` writes `b_new[i] = b[i - 1] + k f[i]`
/// into a second buffer (the rows below `m + 1`, stale there, are never read again), so the
/// update is one forward pass over three distinct slices, which vectorizes, instead of an
/// in-place pass in reverse; each entry gets the same operations, so the bits are those of
/// the in-place recursion (`burg_double_buffered_gives_the_in_place_bits`).
#[inline(always)]
pub(crate) fn burg(x: &[f64], order: usize) -> Vec<f64> {
    let n = x.len();
    let mut f = x.to_vec();
    let mut b = x.to_vec();
    let mut b_new = x.to_vec();
    let mut a = vec![1.0];
    let mut old = Vec::with_capacity(order + 1);
    for m in 0..order.min(n.saturating_sub(1)) {
        let (num, den) = burg_sums(&f[m + 1..], &b[m..n - 1]);
        if den.is_nan() || den <= 0.0 {
            break;
        }
        let k = -2.0 * num / den;
        let (fu, bp, bn) = (&mut f[m + 1..n], &b[m..n - 1], &mut b_new[m + 1..n]);
        for ((fi, &bi), bo) in fu.iter_mut().zip(bp).zip(bn.iter_mut()) {
            let f0 = *fi;
            *fi = f0 + k * bi;
            *bo = bi + k * f0;
        }
        std::mem::swap(&mut b, &mut b_new);
        a.push(0.0);
        old.clear();
        old.extend_from_slice(&a);
        for j in 1..=m + 1 {
            a[j] = old[j] + k * old[m + 1 - j];
        }
    }
    a
}

/// Burg's sums `(sum f[i] b[i], sum f[i]^2 + b[i]^2)` over two equal-length slices, in four
/// interleaved partial sums: a single running sum is a chain of dependent additions (four
/// cycles each), which made Burg's recursion the costliest part of the metrics.
#[inline(always)]
pub(crate) fn burg_sums(f: &[f64], b: &[f64]) -> (f64, f64) {
    let (mut num, mut den) = ([0.0f64; 4], [0.0f64; 4]);
    let (fc, bc) = (f.chunks_exact(4), b.chunks_exact(4));
    let (f_rest, b_rest) = (fc.remainder(), bc.remainder());
    // one pass per sum (the same operations in the same order): in one pass the compiler
    // paired each lane's two sums in a register instead of keeping four lanes of one sum
    for (fq, bq) in fc.clone().zip(bc.clone()) {
        for l in 0..4 {
            num[l] += fq[l] * bq[l];
        }
    }
    for (fq, bq) in fc.zip(bc) {
        for l in 0..4 {
            den[l] += fq[l] * fq[l] + bq[l] * bq[l];
        }
    }
    let mut num = (num[0] + num[1]) + (num[2] + num[3]);
    let mut den = (den[0] + den[1]) + (den[2] + den[3]);
    for (fi, bi) in f_rest.iter().zip(b_rest) {
        num += fi * bi;
        den += fi * fi + bi * bi;
    }
    (num, den)
}

/// `len` samples continuing `x` past its end by its Burg AR model (around its mean).
///
/// The model is fitted to the last [`AR_FIT`] samples only: it continues the signal at the edge,
/// which its recent past describes (a 16-pole model needs a few hundred samples), and Burg's
/// recursion costs `AR_ORDER` passes over what it is given.
pub(crate) fn ar_extend(x: &[f64], len: usize) -> Vec<f64> {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx512f") {
        // SAFETY: the CPU reports the feature.
        return unsafe { ar_extend_avx512(x, len) };
    }
    ar_extend_impl(x, len)
}

/// [`ar_extend`] compiled for AVX-512F: Burg's update of the prediction errors eight at a
/// time and its four partial sums in one register. Every sum keeps its order (Burg's four
/// interleaved partial sums are written out, the others are sequential folds the compiler does
/// not reorder), so the bits are the baseline copy's.
///
/// # Safety
/// The CPU must support AVX-512F.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn ar_extend_avx512(x: &[f64], len: usize) -> Vec<f64> {
    ar_extend_impl(x, len)
}

#[inline(always)]
fn ar_extend_impl(x: &[f64], len: usize) -> Vec<f64> {
    let x = &x[x.len().saturating_sub(AR_FIT)..];
    let mean = x.iter().sum::<f64>() / x.len() as f64;
    let z: Vec<f64> = x.iter().map(|v| v - mean).collect();
    let a = burg(&z, AR_ORDER);
    let mut hist: Vec<f64> = z;
    hist.reserve(len);
    match <&[f64; AR_ORDER]>::try_from(&a[1..]) {
        // The full model (Burg stops early only on a degenerate signal; its order is at most
        // the fitted length minus one, so the history holds a window): the sum over a window
        // of fixed size, kept in a register. Written as the general loop, the running sum went
        // through memory at each term (a store-forwarding delay on the recursion's chain).
        Ok(c) if hist.len() >= AR_ORDER => {
            for _ in 0..len {
                let m = hist.len();
                let win: &[f64; AR_ORDER] = hist[m - AR_ORDER..m].try_into().expect("window");
                // from -0.0 as `Iterator::sum`, in the same order: the same bits
                let mut acc = -0.0;
                for k in 0..AR_ORDER {
                    acc += c[k] * win[AR_ORDER - 1 - k];
                }
                hist.push(-acc);
            }
        }
        _ => {
            for _ in 0..len {
                let m = hist.len();
                let next = -(1..a.len()).map(|k| a[k] * hist[m - k]).sum::<f64>();
                hist.push(next);
            }
        }
    }
    hist[x.len()..].iter().map(|v| v + mean).collect()
}

pub(crate) fn pad_for(fc: f64, fs: f64) -> usize {
    // three periods of the lowest corner: the slowest pole's transient (time constant about
    // 1 / (0.38 * 2 pi fc) for order 4) has decayed by e^-7 by then
    let p = (3.0 * fs / fc).ceil();
    if p.is_finite() && p > 0.0 {
        p.min(1e7) as usize
    } else {
        0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `peak_bin` picks the bin and magnitude of the max over every bin's norm, on spectra
    /// built to tie: many bins of one magnitude at random phases (their norms differ in the
    /// last bits, or not at all: 3 + 4i, 4 + 3i, 5), beside random ones, tiny and huge ones
    /// (the fallback). Fails if the candidates' floor is too tight (1e-17) to hold every bin
    /// whose norm can reach the peak's.
    #[test]
    fn the_peak_bin_is_every_norms_max() {
        use rand::{Rng, SeedableRng};
        use realfft::num_complex::Complex;
        let mut rng = rand::rngs::StdRng::seed_from_u64(11);
        let reference = |spec: &[Complex<f64>]| {
            let mag: Vec<f64> = spec.iter().map(|c| c.norm()).collect();
            mag.iter()
                .copied()
                .enumerate()
                .skip(1)
                .max_by(|a, b| a.1.total_cmp(&b.1))
        };
        let mut ties = 0;
        for case in 0..4000 {
            let n = rng.random_range(2..40);
            let scale = [1.0, 1e-150, 1e150, 3e-7][case % 4];
            let r = scale * rng.random_range(0.5..2.0);
            let mut spec: Vec<Complex<f64>> = (0..n)
                .map(|_| {
                    if rng.random_bool(0.5) {
                        Complex::from_polar(r, rng.random_range(0.0..std::f64::consts::TAU))
                    } else {
                        Complex::new(rng.random_range(-r..r), rng.random_range(-r..r))
                    }
                })
                .collect();
            if case % 7 == 0 {
                for (i, c) in spec.iter_mut().enumerate().skip(1) {
                    *c = [
                        Complex::new(3.0, 4.0),
                        Complex::new(4.0, 3.0),
                        Complex::new(5.0, 0.0),
                    ][i % 3]
                        * scale;
                }
            }
            let want = reference(&spec);
            let got = peak_bin(&spec);
            assert_eq!(
                got.map(|(k, v)| (k, v.to_bits())),
                want.map(|(k, v)| (k, v.to_bits())),
                "case {case}"
            );
            let peak = want.map_or(0.0, |w| w.1);
            ties += spec[1..]
                .iter()
                .filter(|c| c.norm() == peak)
                .count()
                .saturating_sub(1);
        }
        assert!(
            ties > 100,
            "only {ties} ties: the test does not test the tie rule"
        );
    }

    /// The per-thread Hann window changes nothing: peaks of signals of alternating lengths
    /// are those found on a fresh thread (an empty cache), bit for bit.
    #[test]
    fn the_kept_window_gives_a_fresh_windows_bits() {
        let sig = |n: usize, f: f64| -> Vec<f64> {
            (0..n)
                .map(|i| {
                    (2.0 * std::f64::consts::PI * f * i as f64 / 1000.0).sin() + 1e-3 * i as f64
                })
                .collect()
        };
        let cases = [(1000, 31.0), (1500, 12.5), (1000, 7.25), (999, 31.0)];
        let here: Vec<_> = cases
            .iter()
            .map(|&(n, f)| spectral_peak(&sig(n, f), 1000.0))
            .collect();
        for (k, &(n, f)) in cases.iter().enumerate() {
            let x = sig(n, f);
            let fresh = std::thread::spawn(move || spectral_peak(&x, 1000.0))
                .join()
                .unwrap();
            let bits = |p: Option<(f64, f64)>| p.map(|(a, b)| (a.to_bits(), b.to_bits()));
            assert!(fresh.is_some());
            assert_eq!(bits(here[k]), bits(fresh), "case {k}");
        }
    }

    /// Burg's recursion as it was, the backward errors updated in place in reverse: the
    /// reference of [`burg`]'s bits.
    fn burg_in_place(x: &[f64], order: usize) -> Vec<f64> {
        let n = x.len();
        let mut f = x.to_vec();
        let mut b = x.to_vec();
        let mut a = vec![1.0];
        let mut old = Vec::with_capacity(order + 1);
        for m in 0..order.min(n.saturating_sub(1)) {
            let (num, den) = burg_sums(&f[m + 1..], &b[m..n - 1]);
            if den.is_nan() || den <= 0.0 {
                break;
            }
            let k = -2.0 * num / den;
            for i in ((m + 1)..n).rev() {
                let (fi, bi) = (f[i], b[i - 1]);
                f[i] = fi + k * bi;
                b[i] = bi + k * fi;
            }
            a.push(0.0);
            old.clear();
            old.extend_from_slice(&a);
            for j in 1..=m + 1 {
                a[j] = old[j] + k * old[m + 1 - j];
            }
        }
        a
    }

    #[test]
    fn burg_double_buffered_gives_the_in_place_bits() {
        use rand::Rng;
        let mut r = rand_pcg::Pcg64Mcg::new(5);
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        for n in [0usize, 1, 2, 3, 5, 16, 17, 40, 333, 2048] {
            let noise: Vec<f64> = (0..n).map(|_| r.random::<f64>() - 0.5).collect();
            let sines: Vec<f64> = (0..n)
                .map(|k| (k as f64 * 0.05).sin() + 0.3 * (k as f64 * 0.71 + 1.0).sin())
                .collect();
            for x in [&noise, &sines] {
                for order in [1, 4, AR_ORDER] {
                    let (a, a0) = (burg(x, order), burg_in_place(x, order));
                    assert_eq!(bits(&a), bits(&a0), "n {n}, order {order}");
                }
            }
        }
        let zeros = vec![0.0; 100];
        assert_eq!(
            bits(&burg(&zeros, AR_ORDER)),
            bits(&burg_in_place(&zeros, AR_ORDER))
        );
    }
    /// Two filters side by side give each one's own bits: low-, high- and band-passes of
    /// orders two to eight (one to eight sections, so the fixed pairs and the fallback),
    /// signals of equal and of different lengths, short ones, one with a NaN.
    #[test]
    fn the_paired_filtfilt_gives_each_filters_bits() {
        use rand::Rng;
        let mut r = rand_pcg::Pcg64Mcg::new(13);
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        let sig = |n: usize, r: &mut rand_pcg::Pcg64Mcg| -> Vec<f64> {
            (0..n)
                .map(|k| (k as f64 * 0.07).sin() + 0.2 * (r.random::<f64>() - 0.5) + 0.5)
                .collect()
        };
        let mut filters = Vec::new();
        for order in [2, 4, 8] {
            filters.push(ZeroPhase::lowpass(40.0, 1000.0, order));
            filters.push(ZeroPhase::highpass(7.0, 1000.0, order));
            filters.push(ZeroPhase::bandpass(7.0, 45.0, 1000.0, order));
        }
        let mut paired = 0;
        for (n, m) in [
            (3000usize, 3000usize),
            (2500, 4000),
            (4000, 900),
            (1, 50),
            (40, 2),
        ] {
            let (x, mut y) = (sig(n, &mut r), sig(m, &mut r));
            if n == 4000 {
                y[17] = f64::NAN;
            }
            for a in &filters {
                for b in &filters {
                    let (fa, fb) = a.filtfilt_pair(&x, b, &y);
                    assert_eq!(bits(&fa), bits(&a.filtfilt(&x)), "{n} {m}");
                    assert_eq!(bits(&fb), bits(&b.filtfilt(&y)), "{n} {m}");
                    let sizes = [a.sections().len(), b.sections().len()];
                    paired +=
                        usize::from(n > 1 && m > 1 && sizes.iter().all(|s| [2, 4].contains(s)));
                }
            }
        }
        assert!(paired > 50, "{paired}");
    }

    /// The extension as it was written before the fixed window (the reference of
    /// [`ar_extend`]'s bits).
    fn ar_extend_reference(x: &[f64], len: usize) -> Vec<f64> {
        let x = &x[x.len().saturating_sub(AR_FIT)..];
        let mean = x.iter().sum::<f64>() / x.len() as f64;
        let z: Vec<f64> = x.iter().map(|v| v - mean).collect();
        let a = burg(&z, AR_ORDER);
        let mut hist: Vec<f64> = z;
        for _ in 0..len {
            let m = hist.len();
            let next = -(1..a.len()).map(|k| a[k] * hist[m - k]).sum::<f64>();
            hist.push(next);
        }
        hist[x.len()..].iter().map(|v| v + mean).collect()
    }

    /// The fixed-window extension has the general loop's bits: noise, sinusoids, a trend,
    /// a signal Burg stops early on (a constant), lengths around the model order.
    #[test]
    fn the_windowed_extension_gives_the_general_loops_bits() {
        use rand::Rng;
        let mut r = rand_pcg::Pcg64Mcg::new(3);
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        let mut fast = 0;
        for n in [2usize, 16, 17, 18, 64, 500, AR_FIT + 1] {
            let noise: Vec<f64> = (0..n).map(|_| r.random::<f64>() - 0.5).collect();
            let sines: Vec<f64> = (0..n)
                .map(|k| (k as f64 * 0.05).sin() - 0.4 * (k as f64 * 0.31).cos() + 1e-3 * k as f64)
                .collect();
            let flat = vec![0.25; n];
            for x in [&noise, &sines, &flat] {
                for len in [0, 1, 300] {
                    let a = ar_extend(x, len);
                    assert_eq!(
                        bits(&a),
                        bits(&ar_extend_reference(x, len)),
                        "n {n}, len {len}"
                    );
                    let mean = x.iter().sum::<f64>() / x.len() as f64;
                    let z: Vec<f64> = x.iter().map(|v| v - mean).collect();
                    fast += usize::from(len > 0 && burg(&z, AR_ORDER).len() == AR_ORDER + 1);
                }
            }
        }
        // the windowed path ran (full models) as well as the general one (the constant)
        assert!(fast >= 8, "{fast}");
    }

    /// The extension as the CPU's best copy computes it ([`ar_extend`], AVX-512F where the CPU
    /// has it) has the baseline copy's bits: signals shorter and longer than the fitted
    /// stretch, noise and sinusoids, extensions from none to longer than the fit.
    #[test]
    fn the_dispatched_extension_gives_the_baseline_bits() {
        use rand::Rng;
        let mut r = rand_pcg::Pcg64Mcg::new(11);
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        for n in [64usize, 100, 333, AR_FIT, AR_FIT + 777] {
            let noisy_sines: Vec<f64> = (0..n)
                .map(|k| {
                    (k as f64 * 0.05).sin()
                        + 0.3 * (k as f64 * 0.71 + 1.0).sin()
                        + 0.01 * (r.random::<f64>() - 0.5)
                        + 2.0
                })
                .collect();
            for len in [0, 1, 17, 600, 2500] {
                let (a, a0) = (
                    ar_extend(&noisy_sines, len),
                    ar_extend_impl(&noisy_sines, len),
                );
                assert_eq!(a.len(), len);
                assert_eq!(bits(&a), bits(&a0), "n {n}, len {len}");
            }
        }
    }

    /// The cascade written section after section over the whole signal (the form before
    /// [`pass_fixed`]), the reference of [`ZeroPhase::pass`].
    fn pass_section_by_section(sections: &[Biquad], x: &mut [f64]) {
        let mut level = x[0];
        for s in sections {
            let g = s.dc_gain();
            let mut z2 = (s.b[2] - s.a[1] * g) * level;
            let mut z1 = (g - s.b[0]) * level;
            for v in x.iter_mut() {
                let xin = *v;
                let y = s.b[0] * xin + z1;
                z1 = s.b[1] * xin - s.a[0] * y + z2;
                z2 = s.b[2] * xin - s.a[1] * y;
                *v = y;
            }
            level *= g;
        }
    }

    /// The pass sample by sample gives the section-by-section pass's bits for every section
    /// count (the fixed forms for one to four, the general one beyond), low-, high- and
    /// band-pass cascades, on noise, a sine with a trend and a step.
    #[test]
    fn the_sample_by_sample_pass_gives_the_section_by_section_bits() {
        use rand::Rng;
        let mut r = rand_pcg::Pcg64Mcg::new(11);
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        let noise: Vec<f64> = (0..3001).map(|_| r.random::<f64>() - 0.5).collect();
        let sine: Vec<f64> = (0..3001)
            .map(|k| (k as f64 * 0.09).sin() + 1e-3 * k as f64 + 2.0)
            .collect();
        let step: Vec<f64> = (0..500).map(|k| if k < 200 { -1.0 } else { 3.0 }).collect();
        let mut seen = std::collections::BTreeSet::new();
        for order in [1, 2, 3, 4, 5, 6, 8, 10] {
            for zp in [
                ZeroPhase::lowpass(40.0, 1000.0, order),
                ZeroPhase::highpass(7.0, 1000.0, order),
                ZeroPhase::bandpass(7.0, 45.0, 1000.0, order),
            ] {
                seen.insert(zp.sections().len());
                for x in [&noise, &sine, &step] {
                    let (mut a, mut b) = (x.clone(), x.clone());
                    zp.pass(&mut a);
                    pass_section_by_section(zp.sections(), &mut b);
                    assert_eq!(
                        bits(&a),
                        bits(&b),
                        "order {order}, {} sections",
                        zp.sections().len()
                    );
                }
            }
        }
        assert!(
            (1..=6).all(|n| seen.contains(&n)),
            "section counts {seen:?}"
        );
    }
}
