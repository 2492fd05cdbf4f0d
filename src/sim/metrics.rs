//! Tracking metrics of one recorded run (SPEC section 6, the `metrics.json` of `mmi simulate`).
//! The signal processing they need (zero-phase Butterworth filter, FFT peak finder) is in
//! [`crate::sim::signal`].
//!
//! Definitions (every window is on the recorded samples; a diverged run is measured over what
//! was recorded, and says so in `stop` and `diverged_at_s`):
//!
//! - **tip error** `e = y - y_d`, against the *prescribed* reference, over `t >= t_start`, for
//!   every reference. For the rectangle this window contains the transitions after each jump, so
//!   `tip_rms_error_m` there measures mostly how fast the jumps are followed;
//!   `tip_rms_error_settled_m` is the error over each evaluated hold after its settling time.
//! - **evaluated jumps**: the jumps of the reference whose whole hold interval (from the jump to
//!   the next one) lies inside the recorded run. For a table reference the last hold ends at the
//!   end of the run.
//! - **settling time** of a jump: from the jump to the first sample after which
//!   `|y - y_d| <= settle_band |jump|` holds until the end of the hold. A jump whose last sample
//!   is outside the band did not settle: it is counted in `jumps_unsettled` and makes
//!   `settling_time_s` null (not settled is worse than any number).
//! - **overshoot** of a jump: `max(sgn(jump) (y - y_d), 0) / |jump|` over its hold.
//! - **residual vibration**: max `|w_bp|`, `w = y - x` band-passed to `[f1/2, 3 f1]`, over
//!   `t >= t_start` for a reference without jumps, and over each evaluated hold after its
//!   settling time (the second half of the hold when it did not settle) for one with jumps.
//!   Each evaluation segment is filtered on its own, so the jump transients outside it do not
//!   leak in (a forward-backward filter spreads a transient both ways); it is padded at both
//!   ends by an autoregressive extrapolation and started from the filter's steady state, so the
//!   edge transients land in the padding (see [`ZeroPhase::filtfilt`]).
//! - **saturated sample**: `|u_raw| >= u_max` or `|u| >= u_max` (relative tolerance 1e-9, so a
//!   command clamped exactly at the bound counts). `saturated_fraction` is over every sample,
//!   `saturated_fraction_after_start` over `t >= t_start` (SPEC 3c's "after the start-up").
//! - **chatter**: over `t >= t_start`, `u` minus its slow part (zero-phase low-pass at `3 f1`, the
//!   top of the band where the modelled dynamics live), Hann-windowed FFT; the dominant bin,
//!   refined by the Hann interpolation, gives `chatter_hz` and the amplitude `chatter_amplitude_n`
//!   of the equivalent sinusoid; `chatter_rms_n` is the RMS of the fast part.
//!
//! A metric that has no samples to be computed on is `null` in JSON.
use crate::config::MetricOptions;
use crate::controller::Reference;
pub use crate::sim::signal::{spectral_peak, Biquad, ZeroPhase};
use crate::sim::{Sample, Trace};
use serde::Serialize;

/// Order of each Butterworth half (high-pass and low-pass) of the residual band-pass. Four is
/// flat to 0.5 % at the first mode after the double (forward-backward) pass, and puts the 0.7 Hz
/// quasi-static deflection more than 80 dB down.
pub const BAND_ORDER: usize = 4;

/// The tracking metrics of one run. Field names are the `metrics.json` keys.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Metrics {
    /// Reference name (`harmonic`, `rectangular`, `table`).
    pub reference: String,
    /// Start of the metric windows, s.
    pub t_start_s: f64,
    /// RMS of `y - y_d` over `t >= t_start`, m.
    pub tip_rms_error_m: Option<f64>,
    /// Max `|y - y_d|` over `t >= t_start`, m.
    pub tip_max_error_m: Option<f64>,
    /// RMS of `y - y_d` over every evaluated hold after its settling time (references with
    /// jumps only), m.
    pub tip_rms_error_settled_m: Option<f64>,
    /// Max `|w|` of the band-passed tip deflection in the residual windows, m.
    pub residual_vibration_m: Option<f64>,
    /// Residual band `[f1/2, 3 f1]`, Hz (the low-pass half is dropped above Nyquist).
    pub residual_band_hz: [f64; 2],
    /// Worst settling time over the evaluated jumps, s (null without jumps or if one did not
    /// settle).
    pub settling_time_s: Option<f64>,
    /// Worst overshoot over the evaluated jumps, fraction of the jump (null without jumps).
    pub overshoot_fraction: Option<f64>,
    /// Jumps whose whole hold lies inside the run.
    pub jumps_evaluated: usize,
    /// Evaluated jumps that did not settle within their hold.
    pub jumps_unsettled: usize,
    /// Each evaluated jump, in time order.
    pub jumps: Vec<JumpMetrics>,
    /// Max `|u|` over the run, N.
    pub peak_command_n: Option<f64>,
    /// Fraction of all samples at or beyond the command bound.
    pub saturated_fraction: Option<f64>,
    /// Fraction of the samples with `t >= t_start` at or beyond the command bound.
    pub saturated_fraction_after_start: Option<f64>,
    /// Dominant frequency of the fast part of `u` after the start-up, Hz.
    pub chatter_hz: Option<f64>,
    /// Amplitude of the dominant sinusoid of the fast part of `u`, N.
    pub chatter_amplitude_n: Option<f64>,
    /// RMS of the fast part of `u` after the start-up, N.
    pub chatter_rms_n: Option<f64>,
    /// How the run ended (`horizon`, `diverged`).
    pub stop: String,
    /// Time of divergence, s.
    pub diverged_at_s: Option<f64>,
}

/// The metrics of one evaluated jump.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct JumpMetrics {
    /// Jump time, s.
    pub t_s: f64,
    /// Jump size, m.
    pub size_m: f64,
    /// Settling time after the jump, s (null: did not settle within its hold).
    pub settling_time_s: Option<f64>,
    /// Overshoot, fraction of the jump.
    pub overshoot_fraction: f64,
    /// Residual vibration over the hold after settling (its second half if unsettled), m.
    pub residual_vibration_m: Option<f64>,
}

/// Compute the metrics of `trace`, run on `reference`, with the first beam mode at
/// `first_mode_hz` (the FE plant's first natural frequency, or the rigid equivalent's
/// `rigid_omega() / 2 pi`) and the command bound `u_max`. Never panics: what cannot be computed (empty
/// window, non-positive sample period or mode frequency) is `None`.
pub fn compute(
    trace: &Trace,
    reference: &Reference,
    opts: &MetricOptions,
    first_mode_hz: f64,
    u_max: f64,
) -> Metrics {
    let s = &trace.samples;
    let dt = trace.sample_period;
    let fs = if dt > 0.0 && dt.is_finite() {
        1.0 / dt
    } else {
        f64::NAN
    };
    let t_start = opts.t_start;
    let err = |k: usize| s[k].y - s[k].y_d;
    // the samples from the start-up on, in order (read without an index per sample)
    let s_after = || s.iter().filter(move |x| x.t >= t_start);
    let tip_rms_error_m = rms(s_after().map(|x| x.y - x.y_d));
    let tip_max_error_m = max_abs(s_after().map(|x| x.y - x.y_d));

    let band = [0.5 * first_mode_hz, 3.0 * first_mode_hz];
    let band_ok = fs.is_finite() && band[0] > 0.0 && band[0].is_finite() && band[0] < 0.5 * fs;
    let bandpass = if band_ok {
        Some(ZeroPhase::bandpass(band[0], band[1], fs, BAND_ORDER))
    } else {
        None
    };

    let holds = evaluated_holds(trace, reference, opts.settle_band);
    let t_end = s.last().map_or(0.0, |x| x.t + dt.max(0.0));
    let has_jumps = !jumps_bounded(reference, t_end, s.len()).is_empty();

    // the command's slow part for the chatter, when its low-pass applies
    let u_after: Vec<f64> = s_after().map(|x| x.u).collect();
    let f_slow = 3.0 * first_mode_hz;
    let chatter_on = fs.is_finite() && first_mode_hz > 0.0;
    let chatter_lp = (chatter_on && chatter_filters(&u_after, fs, f_slow))
        .then(|| ZeroPhase::lowpass(f_slow, fs, BAND_ORDER));
    let mut chatter_slow = None;

    let mut jumps = Vec::with_capacity(holds.len());
    let (residual_vibration_m, tip_rms_error_settled_m) = if has_jumps {
        let mut resid: Option<f64> = None;
        let mut settled_err = Vec::new();
        for h in &holds {
            let mut hold_resid = None;
            let from = match h.settle_index {
                Some(i) => i,
                None => h.start + (h.end - h.start) / 2,
            };
            if h.settle_index.is_some() {
                settled_err.extend((from..h.end).map(err));
            }
            if let Some(bp) = &bandpass {
                let w: Vec<f64> = s[from..h.end].iter().map(|x| x.w).collect();
                if let Some(m) = max_abs(bp.filtfilt(&w).into_iter()) {
                    resid = Some(resid.map_or(m, |r: f64| r.max(m)));
                    hold_resid = Some(m);
                }
            }
            jumps.push(JumpMetrics {
                t_s: h.t_jump,
                size_m: h.size,
                settling_time_s: h.settle_time,
                overshoot_fraction: h.overshoot,
                residual_vibration_m: hold_resid,
            });
        }
        (resid, rms(settled_err.into_iter()))
    } else if let (Some(bp), Some(lp)) = (&bandpass, &chatter_lp) {
        // the two zero-phase filters of the run side by side: their bits, in less time
        let w: Vec<f64> = s_after().map(|x| x.w).collect();
        let (band, slow) = bp.filtfilt_pair(&w, lp, &u_after);
        chatter_slow = Some(slow);
        (max_abs(band.into_iter()), None)
    } else {
        let resid = bandpass.as_ref().and_then(|bp| {
            let w: Vec<f64> = s_after().map(|x| x.w).collect();
            max_abs(bp.filtfilt(&w).into_iter())
        });
        (resid, None)
    };

    let settling_time_s = if holds.is_empty() || holds.iter().any(|h| h.settle_time.is_none()) {
        None
    } else {
        holds
            .iter()
            .filter_map(|h| h.settle_time)
            .fold(None, |a: Option<f64>, v| Some(a.map_or(v, |a| a.max(v))))
    };
    let overshoot_fraction = holds
        .iter()
        .map(|h| h.overshoot)
        .fold(None, |a: Option<f64>, v| Some(a.map_or(v, |a| a.max(v))));
    let jumps_unsettled = holds.iter().filter(|h| h.settle_time.is_none()).count();

    let peak_command_n = max_abs(s.iter().map(|x| x.u));
    let is_sat = |x: &Sample| {
        let lim = u_max * (1.0 - 1e-9);
        let raw = x.u_raw;
        (raw.is_finite() && raw.abs() >= lim) || x.u.abs() >= lim || !x.u.is_finite()
    };
    let frac = |samples: &mut dyn Iterator<Item = &Sample>| {
        let (mut n, mut m) = (0usize, 0usize);
        for x in samples {
            n += 1;
            if is_sat(x) {
                m += 1;
            }
        }
        (n > 0).then(|| m as f64 / n as f64)
    };
    let saturated_fraction = frac(&mut s.iter());
    let saturated_fraction_after_start = frac(&mut s_after());

    let chatter = if chatter_on {
        chatter(&u_after, fs, chatter_lp.as_ref(), chatter_slow)
    } else {
        None
    };

    Metrics {
        reference: reference.name().to_string(),
        t_start_s: t_start,
        tip_rms_error_m,
        tip_max_error_m,
        tip_rms_error_settled_m,
        residual_vibration_m,
        residual_band_hz: band,
        settling_time_s,
        overshoot_fraction,
        jumps_evaluated: holds.len(),
        jumps_unsettled,
        jumps,
        peak_command_n,
        saturated_fraction,
        saturated_fraction_after_start,
        chatter_hz: chatter.and_then(|c| c.0),
        chatter_amplitude_n: chatter.map(|c| c.1),
        chatter_rms_n: chatter.map(|c| c.2),
        stop: trace.stop.label().to_string(),
        diverged_at_s: match trace.stop {
            crate::sim::StopReason::Diverged { t, .. } => Some(t),
            crate::sim::StopReason::Horizon => None,
        },
    }
}

/// One evaluated hold: samples `start..end` after a jump of `size` at `t_jump`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hold {
    /// Jump time, s.
    pub t_jump: f64,
    /// Jump size, m.
    pub size: f64,
    /// First sample of the hold.
    pub start: usize,
    /// One past the last sample of the hold.
    pub end: usize,
    /// First sample from which the error stays in the band (None: not settled).
    pub settle_index: Option<usize>,
    /// Settling time after the jump, s.
    pub settle_time: Option<f64>,
    /// Overshoot, fraction of `|size|`.
    pub overshoot: f64,
}

/// The holds of `reference` whose whole interval lies inside the recorded run, with their
/// settling and overshoot (see the module docs).
pub fn evaluated_holds(trace: &Trace, reference: &Reference, settle_band: f64) -> Vec<Hold> {
    let s = &trace.samples;
    let dt = trace.sample_period;
    if s.is_empty() || dt.is_nan() || dt <= 0.0 {
        return Vec::new();
    }
    let t_end = s[s.len() - 1].t + dt;
    // one period of look-ahead finds the jump that closes the last hold inside the run
    let jumps = jumps_bounded(reference, t_end + 2.0 * (t_end - s[0].t).max(dt), s.len());
    let eps = 1e-9 * dt.max(1.0);
    let mut out = Vec::new();
    for (j, &(t_jump, size)) in jumps.iter().enumerate() {
        if t_jump > t_end || size == 0.0 || !size.is_finite() {
            continue;
        }
        let t_next = match (jumps.get(j + 1), reference) {
            (Some(&(tn, _)), _) => tn,
            (None, Reference::Table { .. }) => t_end,
            (None, _) => continue,
        };
        if t_next > t_end + eps {
            continue;
        }
        let start = s.partition_point(|x| x.t < t_jump - eps);
        let end = s.partition_point(|x| x.t < t_next - eps);
        if end <= start {
            continue;
        }
        let band = settle_band * size.abs();
        let e = |k: usize| s[k].y - s[k].y_d;
        let last_out = (start..end)
            .rev()
            .find(|&k| e(k).abs() > band || e(k).is_nan());
        let settle_index = match last_out {
            None => Some(start),
            Some(k) if k + 1 < end => Some(k + 1),
            Some(_) => None,
        };
        let settle_time = settle_index.map(|i| (s[i].t - t_jump).max(0.0));
        let overshoot = (start..end)
            .map(|k| (size.signum() * e(k)).max(0.0) / size.abs())
            .fold(0.0, f64::max);
        out.push(Hold {
            t_jump,
            size,
            start,
            end,
            settle_index,
            settle_time,
            overshoot,
        });
    }
    out
}

/// The jumps up to `horizon`, or none when there would be more than about four per sample (a
/// rectangle faster than the sampling has no hold to evaluate, and listing its jumps could
/// exhaust the memory).
fn jumps_bounded(reference: &Reference, horizon: f64, n_samples: usize) -> Vec<(f64, f64)> {
    if let Reference::Rectangular { omega, .. } = reference {
        let count = horizon * omega.abs() / std::f64::consts::PI;
        if !count.is_finite() || count > 4.0 * n_samples as f64 + 16.0 {
            return Vec::new();
        }
    }
    if !horizon.is_finite() {
        return Vec::new();
    }
    reference.jumps(horizon)
}

// not inlined: inside `compute` the running sums and maxima were kept on the stack (a
// store-to-load delay on every sample's chain); alone, in registers
#[inline(never)]
fn rms(it: impl Iterator<Item = f64>) -> Option<f64> {
    let (mut n, mut s2) = (0usize, 0.0);
    for v in it {
        n += 1;
        s2 += v * v;
    }
    (n > 0).then(|| (s2 / n as f64).sqrt())
}

#[inline(never)]
fn max_abs(it: impl Iterator<Item = f64>) -> Option<f64> {
    // a plain running maximum from -inf (the first value's own maximum with it) and a flag:
    // the same values as folding into an `Option` (which the compiler kept in memory)
    let (mut m, mut any) = (f64::NEG_INFINITY, false);
    for v in it {
        // a NaN wins: a non-finite signal must not look small
        let a = if v.is_nan() { f64::INFINITY } else { v.abs() };
        // `m.max(a)` without its NaN handling (neither is NaN): one `maxsd` on the chain
        m = if a > m { a } else { m };
        any = true;
    }
    any.then_some(m)
}

/// Whether [`chatter`] low-passes `u` (a long enough finite command, a corner below Nyquist).
fn chatter_filters(u: &[f64], fs: f64, f_slow: f64) -> bool {
    u.len() >= 16 && u.iter().all(|v| v.is_finite()) && f_slow < 0.5 * fs
}

/// `(frequency Hz, amplitude, rms)` of the dominant component of `u` minus its zero-phase
/// low-pass `lp` (at three times the first mode, when it applies: [`chatter_filters`];
/// otherwise minus its mean); `slow` is that low-pass's output when already computed (with
/// another filter side by side).
/// A command without fast content has no dominant frequency but a zero amplitude and RMS
/// (a clean run must not look like one that could not be measured).
fn chatter(
    u: &[f64],
    fs: f64,
    lp: Option<&ZeroPhase>,
    slow: Option<Vec<f64>>,
) -> Option<(Option<f64>, f64, f64)> {
    if u.len() < 16 || u.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let fast: Vec<f64> = if let Some(lp) = lp {
        let slow = slow.unwrap_or_else(|| lp.filtfilt(u));
        u.iter().zip(&slow).map(|(a, b)| a - b).collect()
    } else {
        let mean = u.iter().sum::<f64>() / u.len() as f64;
        u.iter().map(|a| a - mean).collect()
    };
    let fast_rms = rms(fast.iter().copied())?;
    // below this the fast part is rounding noise of the filter
    let scale = u.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if fast_rms <= 1e-12 * scale.max(1e-300) {
        return Some((None, 0.0, fast_rms));
    }
    match spectral_peak(&fast, fs) {
        Some((f, a)) => Some((Some(f), a, fast_rms)),
        None => Some((None, 0.0, fast_rms)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::signal::*;
    use crate::sim::{StopReason, Trace};
    use std::f64::consts::PI;

    const DT: f64 = 1e-3;

    /// The running maximum is the fold of `f64::max` over the magnitudes, a NaN counted as
    /// infinite, nothing for no sample.
    #[test]
    fn max_abs_is_the_fold_of_the_magnitudes() {
        use rand::Rng;
        let mut r = rand_pcg::Pcg64Mcg::new(19);
        assert_eq!(max_abs(std::iter::empty()), None);
        assert_eq!(
            max_abs([-0.0].into_iter()).map(f64::to_bits),
            Some(0.0f64.to_bits())
        );
        assert_eq!(
            max_abs([1.0, f64::NAN, 2.0].into_iter()),
            Some(f64::INFINITY)
        );
        assert_eq!(
            max_abs([-3.0, 2.0, f64::NEG_INFINITY].into_iter()),
            Some(f64::INFINITY)
        );
        for n in [1, 2, 7, 1000] {
            let v: Vec<f64> = (0..n).map(|_| r.random_range(-5.0..5.0)).collect();
            let want = v.iter().map(|x| x.abs()).fold(f64::NEG_INFINITY, f64::max);
            assert_eq!(max_abs(v.iter().copied()), Some(want));
            assert!(v.iter().any(|x| x.abs() == want));
        }
    }

    #[test]
    fn burg_sums_match_a_plain_sum() {
        let mut r = rand_pcg::Pcg64Mcg::new(7);
        use rand::Rng;
        for n in [0usize, 1, 3, 4, 5, 7, 8, 13, 5000] {
            let f: Vec<f64> = (0..n).map(|_| r.random::<f64>() - 0.5).collect();
            let b: Vec<f64> = (0..n).map(|_| r.random::<f64>() - 0.5).collect();
            let (num, den) = burg_sums(&f, &b);
            let num0: f64 = f.iter().zip(&b).map(|(x, y)| x * y).sum();
            let den0: f64 = f.iter().zip(&b).map(|(x, y)| x * x + y * y).sum();
            assert!(
                (num - num0).abs() <= 1e-12 * (1.0 + num0.abs()),
                "{n}: {num} {num0}"
            );
            assert!(
                (den - den0).abs() <= 1e-12 * (1.0 + den0.abs()),
                "{n}: {den} {den0}"
            );
        }
    }

    #[test]
    fn ar_extension_continues_the_recent_signal() {
        // two sinusoids are an exact AR(4) process: the extension continues them; before the
        // last AR_FIT samples the signal is noise, which a fit to the whole signal would see
        let sines = |k: usize| {
            let t = k as f64 * DT;
            (2.0 * PI * 3.0 * t).sin() + 0.5 * (2.0 * PI * 17.0 * t + 1.0).sin()
        };
        let mut r = rand_pcg::Pcg64Mcg::new(11);
        use rand::Rng;
        let n = 3 * AR_FIT;
        let x: Vec<f64> = (0..n)
            .map(|k| {
                if k < n - AR_FIT {
                    r.random::<f64>() - 0.5
                } else {
                    sines(k)
                }
            })
            .collect();
        let ext = ar_extend(&x, 300);
        // the noise is not seen at all
        assert_eq!(ext, ar_extend(&x[n - AR_FIT..], 300));
        // and the sines go on (Burg's order-16 fit of two lines is close, not exact: 3e-3)
        let err = ext
            .iter()
            .enumerate()
            .map(|(i, v)| (v - sines(n + i)).abs())
            .fold(0.0, f64::max);
        assert!(err < 1e-2, "{err}");
    }

    fn trace_from(n: usize, f: impl Fn(f64, &mut Sample)) -> Trace {
        let samples = (0..n)
            .map(|k| {
                let mut s = Sample {
                    t: k as f64 * DT,
                    ..Default::default()
                };
                f(s.t, &mut s);
                s
            })
            .collect();
        Trace {
            sample_period: DT,
            samples,
            stations: vec![],
            stations_w: vec![],
            stop: StopReason::Horizon,
        }
    }

    fn harmonic() -> Reference {
        Reference::Harmonic {
            amplitude: 0.7,
            omega: 4.398,
        }
    }

    #[test]
    fn sine_error_gives_amplitude_over_root_two() {
        let a = 1e-3;
        let tr = trace_from(10_000, |t, s| {
            s.y_d = 0.7 * (4.398 * t).sin();
            // an integer number of 5 Hz periods in [2, 10) s
            s.y = s.y_d + a * (2.0 * PI * 5.0 * t).sin();
        });
        let m = compute(&tr, &harmonic(), &MetricOptions::default(), 15.67, 3000.0);
        let rms = m.tip_rms_error_m.unwrap();
        assert!((rms - a / 2f64.sqrt()).abs() < 1e-3 * a, "{rms}");
        assert!((m.tip_max_error_m.unwrap() - a).abs() < 1e-6 * a);
        assert_eq!(m.settling_time_s, None);
        assert_eq!(m.overshoot_fraction, None);
        assert_eq!(m.stop, "horizon");
    }

    #[test]
    fn error_before_t_start_is_ignored() {
        let tr = trace_from(5000, |t, s| s.y = if t < 2.0 { 1.0 } else { 0.0 });
        let m = compute(&tr, &harmonic(), &MetricOptions::default(), 15.67, 3000.0);
        assert_eq!(m.tip_rms_error_m, Some(0.0));
    }

    /// Unit step response of `w^2 / (s^2 + 2 z w s + w^2)`.
    fn step2(z: f64, w: f64, t: f64) -> f64 {
        if t < 0.0 {
            return 0.0;
        }
        let wd = w * (1.0 - z * z).sqrt();
        1.0 - (-z * w * t).exp() * ((wd * t).cos() + z / (1.0 - z * z).sqrt() * (wd * t).sin())
    }

    /// The exact 2 % settling time of `step2`: the last time the error is 0.02 (by bisection on
    /// a fine grid, independent of the metric's sample loop).
    fn exact_settling(z: f64, w: f64, horizon: f64) -> f64 {
        let n = 2_000_000;
        let h = horizon / n as f64;
        let mut last = 0.0;
        for i in 0..n {
            let t = i as f64 * h;
            if (step2(z, w, t) - 1.0).abs() > 0.02 {
                last = t;
            }
        }
        last
    }

    #[test]
    fn second_order_step_overshoot_and_settling() {
        let (z, w) = (0.5, 30.0);
        let r = Reference::Rectangular {
            amplitude: 0.7,
            omega: 4.398,
        };
        let jumps = r.jumps(20.0);
        let tr = trace_from(10_000, |t, s| {
            s.y_d = r.value(t);
            // superpose the step responses of every jump
            s.y = jumps.iter().map(|&(tj, a)| a * step2(z, w, t - tj)).sum();
        });
        let m = compute(&tr, &r, &MetricOptions::default(), 15.67, 3000.0);
        let os = m.overshoot_fraction.unwrap();
        let os_exact = (-PI * z / (1.0 - z * z).sqrt()).exp();
        assert!((os - os_exact).abs() < 2e-3, "{os} vs {os_exact}");
        let ts = m.settling_time_s.unwrap();
        let ts_exact = exact_settling(z, w, 0.7);
        // sampled at 1 ms, the metric's settling sample is the first one after the exact time
        assert!(
            ts >= ts_exact - 1e-9 && ts <= ts_exact + 2e-3,
            "{ts} vs {ts_exact}"
        );
        // holds [n p, (n + 1) p) that end by the end of the run (10 s): 13, the 14th would
        // end at 10.0005 s
        let p = PI / 4.398;
        assert_eq!(m.jumps_evaluated, (10.0 / p).floor() as usize);
        assert_eq!(m.jumps_evaluated, 13);
        assert_eq!(m.jumps_unsettled, 0);
        assert_eq!(m.jumps.len(), 13);
        assert_eq!(m.jumps[0].t_s, 0.0);
        assert_eq!(m.jumps[1].size_m, -1.4);
        let worst = m
            .jumps
            .iter()
            .filter_map(|j| j.settling_time_s)
            .fold(0.0, f64::max);
        assert_eq!(Some(worst), m.settling_time_s);
        assert!(m.tip_rms_error_settled_m.unwrap() < 0.02 * 1.4);
    }

    #[test]
    fn unsettled_jump_gives_null_settling() {
        let r = Reference::Rectangular {
            amplitude: 0.7,
            omega: 4.398,
        };
        // the tip never moves
        let tr = trace_from(3000, |t, s| s.y_d = r.value(t));
        let m = compute(&tr, &r, &MetricOptions::default(), 15.67, 3000.0);
        assert_eq!(m.settling_time_s, None);
        assert!(m.jumps_unsettled > 0);
        assert_eq!(m.overshoot_fraction, Some(0.0));
    }

    #[test]
    fn residual_keeps_in_band_sine_and_rejects_slow_deflection() {
        let a = 50e-6;
        let tr = trace_from(10_000, |t, s| {
            s.w = 1.4e-3 * (2.0 * PI * 0.7 * t).sin() + a * (2.0 * PI * 15.0 * t + 0.3).sin();
        });
        let m = compute(&tr, &harmonic(), &MetricOptions::default(), 15.67, 3000.0);
        let r = m.residual_vibration_m.unwrap();
        assert!((r - a).abs() < 0.02 * a, "{r} vs {a}");
        // the slow component alone is 28 times the sine: without the filter it would dominate
        let tr0 = trace_from(10_000, |t, s| s.w = 1.4e-3 * (2.0 * PI * 0.7 * t).sin());
        let m0 = compute(&tr0, &harmonic(), &MetricOptions::default(), 15.67, 3000.0);
        assert!(m0.residual_vibration_m.unwrap() < 1e-3 * a);
    }

    #[test]
    fn residual_on_rectangle_ignores_jump_transients() {
        let r = Reference::Rectangular {
            amplitude: 0.7,
            omega: 4.398,
        };
        let jumps = r.jumps(20.0);
        let a = 20e-6;
        let tr = trace_from(10_000, |t, s| {
            s.y_d = r.value(t);
            s.y = jumps
                .iter()
                .map(|&(tj, j)| j * step2(0.7, 40.0, t - tj))
                .sum();
            // large in-band ringing right after each jump (settles well before the band is
            // reached) plus a small persistent 15 Hz vibration
            let ring: f64 = jumps
                .iter()
                .filter(|&&(tj, _)| t >= tj)
                .map(|&(tj, j)| {
                    0.01 * j * (-(t - tj) / 0.01).exp() * (2.0 * PI * 15.7 * (t - tj)).sin()
                })
                .sum();
            s.w = ring + a * (2.0 * PI * 15.0 * t).sin();
            s.x = s.y - s.w;
        });
        let m = compute(&tr, &r, &MetricOptions::default(), 15.67, 3000.0);
        let res = m.residual_vibration_m.unwrap();
        assert!((res - a).abs() < 0.05 * a, "{res} vs {a}");
    }

    #[test]
    fn chatter_found_at_its_frequency_and_amplitude() {
        let (a, f) = (120.0, 100.0);
        let tr = trace_from(10_000, |t, s| {
            s.u = 500.0 * (4.398 * t).sin()
                + 30.0 * (2.0 * PI * 15.67 * t).sin()
                + a * (2.0 * PI * f * t).sin();
            s.u_raw = s.u;
        });
        let m = compute(&tr, &harmonic(), &MetricOptions::default(), 15.67, 3000.0);
        assert!(
            (m.chatter_hz.unwrap() - f).abs() < 0.05,
            "{:?}",
            m.chatter_hz
        );
        let amp = m.chatter_amplitude_n.unwrap();
        assert!((amp - a).abs() < 0.01 * a, "{amp}");
        assert!((m.chatter_rms_n.unwrap() - a / 2f64.sqrt()).abs() < 0.02 * a);
    }

    #[test]
    fn constant_command_has_no_chatter() {
        let tr = trace_from(5000, |_, s| s.u = 12.0);
        let m = compute(&tr, &harmonic(), &MetricOptions::default(), 15.67, 3000.0);
        assert_eq!(m.chatter_hz, None);
        assert_eq!(m.chatter_amplitude_n, Some(0.0));
        assert!(m.chatter_rms_n.unwrap() < 1e-9);
    }

    #[test]
    fn spectral_peak_between_bins() {
        // 8 s at 1 kHz: bins are 0.125 Hz apart; 101.3 Hz sits 0.4 bin off
        let x: Vec<f64> = (0..8000)
            .map(|k| 7.0 * (2.0 * PI * 101.3 * k as f64 * DT).sin())
            .collect();
        let (f, a) = spectral_peak(&x, 1000.0).unwrap();
        assert!((f - 101.3).abs() < 0.01, "{f}");
        assert!((a - 7.0).abs() < 0.05, "{a}");
    }

    #[test]
    fn saturation_counts_raw_and_clamped() {
        let tr = trace_from(1000, |t, s| {
            let k = (t / DT).round() as usize;
            s.u_raw = if k % 10 == 0 { 5000.0 } else { 10.0 };
            s.u = s.u_raw.clamp(-3000.0, 3000.0);
        });
        let m = compute(&tr, &harmonic(), &MetricOptions::default(), 15.67, 3000.0);
        assert!((m.saturated_fraction.unwrap() - 0.1).abs() < 1e-12);
        assert_eq!(m.peak_command_n, Some(3000.0));
        // the window after t_start is empty in a 1 s run
        assert_eq!(m.saturated_fraction_after_start, None);
        assert_eq!(m.tip_rms_error_m, None);
    }

    #[test]
    fn empty_and_diverged_traces_do_not_panic() {
        let mut tr = trace_from(0, |_, _| {});
        tr.stop = StopReason::Diverged {
            t: 0.5,
            state: [0.0; 6],
        };
        let m = compute(&tr, &harmonic(), &MetricOptions::default(), 15.67, 3000.0);
        assert_eq!(m.stop, "diverged");
        assert_eq!(m.diverged_at_s, Some(0.5));
        assert_eq!(m.peak_command_n, None);
        let j = serde_json::to_value(&m).unwrap();
        assert!(j["tip_rms_error_m"].is_null());
        let tr2 = trace_from(3000, |_, s| s.w = f64::NAN);
        let m2 = compute(&tr2, &harmonic(), &MetricOptions::default(), -1.0, 3000.0);
        assert_eq!(m2.residual_vibration_m, None);
        assert_eq!(m2.chatter_hz, None);
    }

    #[test]
    fn absurd_rectangle_frequency_is_not_enumerated() {
        let r = Reference::Rectangular {
            amplitude: 0.7,
            omega: 1e12,
        };
        let tr = trace_from(3000, |_, _| {});
        let m = compute(&tr, &r, &MetricOptions::default(), 15.67, 3000.0);
        assert_eq!(m.jumps_evaluated, 0);
        assert_eq!(m.settling_time_s, None);
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(48))]
        /// Whatever the samples hold (NaN and infinities included), `compute` returns and its
        /// fractions stay fractions.
        #[test]
        fn compute_is_total(
            vals in proptest::collection::vec(
                proptest::prop_oneof![
                    -1e3f64..1e3,
                    proptest::strategy::Just(f64::NAN),
                    proptest::strategy::Just(f64::INFINITY),
                ],
                0..64,
            ),
            n in 0usize..3000,
            rect in proptest::bool::ANY,
            mode in -5.0f64..100.0,
        ) {
            let tr = trace_from(n, |t, s| {
                let k = (t / DT).round() as usize;
                let v = if vals.is_empty() { 0.0 } else { vals[k % vals.len()] };
                s.y = v;
                s.w = v * 1e-3;
                s.u = v;
                s.u_raw = v;
            });
            let r = if rect {
                Reference::Rectangular { amplitude: 0.7, omega: 4.398 }
            } else {
                harmonic()
            };
            let m = compute(&tr, &r, &MetricOptions { t_start: 0.5, settle_band: 0.02 }, mode, 3000.0);
            for f in [m.saturated_fraction, m.saturated_fraction_after_start].into_iter().flatten() {
                proptest::prop_assert!((0.0..=1.0).contains(&f));
            }
            proptest::prop_assert!(m.jumps_unsettled <= m.jumps_evaluated);
            proptest::prop_assert!(serde_json::to_string(&m).is_ok());
        }
    }

    #[test]
    fn butterworth_corner_is_half_power_per_pass() {
        let fs = 1000.0;
        for (fc, high) in [(7.8, true), (47.0, false)] {
            let secs = butter_sections(fc, fs, 4, high);
            let z = num_complex_exp(2.0 * PI * fc / fs);
            let mut h2 = 1.0;
            for s in &secs {
                h2 *= biquad_mag2(s, z);
            }
            assert!((h2 - 0.5).abs() < 1e-9, "fc {fc}: {h2}");
        }
    }

    fn num_complex_exp(w: f64) -> (f64, f64) {
        (w.cos(), w.sin())
    }

    fn biquad_mag2(s: &Biquad, (c, sn): (f64, f64)) -> f64 {
        // evaluate at z^-1 = e^{-jw}
        let (c2, s2) = (2.0 * c * c - 1.0, 2.0 * sn * c);
        let num = (
            s.b[0] + s.b[1] * c + s.b[2] * c2,
            -(s.b[1] * sn + s.b[2] * s2),
        );
        let den = (1.0 + s.a[0] * c + s.a[1] * c2, -(s.a[0] * sn + s.a[1] * s2));
        (num.0 * num.0 + num.1 * num.1) / (den.0 * den.0 + den.1 * den.1)
    }
}
