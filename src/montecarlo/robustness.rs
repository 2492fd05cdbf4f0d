//! The robustness score rho of one run (issue 15): the smallest of its component margins, so
//! that rho > 0 exactly when the run passes both the decisive Theorem 1 verdict and the ground
//! truth.
//!
//! - A component that passes when `value <= bound` (saturated fraction, harmonic tip RMS,
//!   settling time, overshoot, residual vibration) has the margin `1 - value / bound`.
//! - The pulse decay of each judged module passes when `ratio < threshold`: its margin is
//!   `1 - ratio / threshold`, and a tie (`ratio == threshold`, which fails) gets `-1e-12`.
//! - Components that do not apply to the reference are left out: settling and overshoot on the
//!   harmonic, the tip RMS on a reference with jumps.
//! - A jump that never settles counts the run's length as its settling time.
//! - An undecided pulse test (a decay window cut short, ratio not finite) has margin 0 and
//!   fails.
//! - A missing metric of a component that applies (the run stopped early) has margin -1.
//! - A diverged run (plain or pulsed) has rho = -10.
//!
//! Floating-point ties are resolved towards the verdict: a component that passes by its own
//! test but whose `1 - value / bound` rounds to 0 or below gets the smallest positive margin
//! ([`f64::MIN_POSITIVE`]); one that fails but rounds above 0 gets `-1e-12`. So the sign of rho
//! is the verdict, bit for bit.
//!
//! Subset simulation follows a second score of the same run, [`subset_score`]: rho where the run
//! fails, and where it passes the smaller of rho and each judged module's *log decay margin*
//! ([`decay_log_margin`]), which keeps falling as a pulse transient decays more slowly while
//! `1 - ratio / threshold` stays near 1. Both have the same sign at every run, so the failure
//! domain, and P(fail), are the same (docs/worst.md).
use super::runner::RunRecord;
use crate::config::CheckOptions;

/// rho of a diverged run.
pub const DIVERGED: f64 = -10.0;
/// The margin of a failing tie (a pulse ratio equal to its threshold).
pub const TIE: f64 = -1e-12;
/// The margin of a component whose metric is missing (the run stopped before it could be
/// measured).
pub const MISSING: f64 = -1.0;

/// The margin of a component that passes when `value <= bound`: `1 - value / bound`, its sign
/// forced to the test's outcome.
pub fn margin_le(value: f64, bound: f64) -> f64 {
    let pass = value <= bound;
    let m = if bound != 0.0 {
        1.0 - value / bound
    } else if pass {
        1.0
    } else {
        -1.0
    };
    signed(m, pass)
}

/// The margin of a pulse test that passes when `ratio < threshold`: `1 - ratio / threshold`, a
/// tie `-1e-12`, a non-finite (undecided) ratio 0.
pub fn margin_lt(ratio: f64, threshold: f64) -> f64 {
    if !ratio.is_finite() {
        return 0.0;
    }
    if ratio == threshold {
        return TIE;
    }
    let pass = ratio < threshold;
    let m = if threshold != 0.0 {
        1.0 - ratio / threshold
    } else if pass {
        1.0
    } else {
        -1.0
    };
    signed(m, pass)
}

fn signed(m: f64, pass: bool) -> f64 {
    match (pass, m > 0.0) {
        (true, true) | (false, false) => m,
        (true, false) => f64::MIN_POSITIVE,
        (false, true) => TIE,
    }
}

/// The log decay margin of a passing pulse test (`ratio < threshold`):
/// `ln(threshold / max(ratio, eps)) / ln(threshold / eps)`, `eps` = [`f64::EPSILON`], in
/// `(0, 1]`: 1 for a transient that decays to round-off within its window, 0 at the threshold.
/// The decades of decay left, as a share of the decades between the threshold and round-off.
/// A failing, tied or undecided test, or a threshold at or below `eps`, gives `None` (the
/// linear margin of [`margin_lt`] decides).
pub fn decay_log_margin(ratio: f64, threshold: f64) -> Option<f64> {
    let eps = f64::EPSILON;
    if !(ratio.is_finite() && ratio < threshold && threshold > eps) {
        return None;
    }
    let m = (threshold / ratio.max(eps)).ln() / (threshold / eps).ln();
    Some(signed(m.min(1.0), true))
}

/// The score subset simulation follows: rho where the run fails (`rho <= 0`); where it passes,
/// the smallest of rho and [`decay_log_margin`] of each judged module. Same sign as rho at
/// every run (a passing run's log margins are all in `(0, 1]`), so `{score <= 0}` is the
/// failure domain; unlike rho it keeps falling as a judged module's pulse transient decays more
/// slowly, the precursor of the failures of paper.toml (docs/worst.md).
pub fn subset_score(r: &RunRecord, ck: &CheckOptions, judged: [bool; 3]) -> f64 {
    let rho = r.robustness;
    if rho.is_nan() || rho <= 0.0 {
        return rho;
    }
    (0..3)
        .filter(|&m| judged[m])
        .filter_map(|m| decay_log_margin(r.decay_ratio_max[m], ck.decay_threshold))
        .fold(rho, f64::min)
}

/// The component margins of one run (`None`: left out).
#[derive(Clone, Debug, PartialEq)]
pub struct Margins {
    /// Saturated fraction against `check.saturation_max`.
    pub saturation: f64,
    /// Harmonic tip RMS against the ground truth.
    pub tip_rms: Option<f64>,
    /// Worst settling time against the ground truth (jumps only).
    pub settling: Option<f64>,
    /// Worst overshoot against the ground truth (jumps only).
    pub overshoot: Option<f64>,
    /// Residual vibration against the ground truth.
    pub residual: f64,
    /// Pulse decay per module (`None`: module not judged).
    pub pulse: [Option<f64>; 3],
    /// The plain run stopped before the horizon without diverging (margin -1, else none).
    pub stopped_early: Option<f64>,
}

impl Margins {
    /// The smallest margin.
    pub fn min(&self) -> f64 {
        let mut v = vec![self.saturation, self.residual];
        v.extend(self.tip_rms);
        v.extend(self.settling);
        v.extend(self.overshoot);
        v.extend(self.pulse.iter().flatten());
        v.extend(self.stopped_early);
        v.into_iter().fold(f64::INFINITY, f64::min)
    }
}

/// The component margins of a run record (not diverged).
pub fn margins(
    r: &RunRecord,
    ck: &CheckOptions,
    duration: f64,
    has_jumps: bool,
    judged: [bool; 3],
) -> Margins {
    let gt = &ck.ground_truth;
    let opt = |v: Option<f64>, b: f64| v.map_or(MISSING, |x| margin_le(x, b));
    Margins {
        saturation: margin_le(r.saturated_fraction, ck.saturation_max),
        tip_rms: (!has_jumps).then(|| opt(r.tip_rms_error_m, gt.harmonic_rms_max_m)),
        settling: has_jumps.then(|| {
            // never settles: the run's length, and a fail whatever the bound
            match r.settling_time_s {
                Some(t) => margin_le(t, gt.settle_max_s),
                None => signed(margin_le(duration, gt.settle_max_s), false),
            }
        }),
        overshoot: has_jumps.then(|| opt(r.overshoot_fraction, gt.overshoot_max)),
        residual: opt(r.residual_vibration_m, gt.residual_max_m),
        pulse: std::array::from_fn(|m| {
            // a pulse without response leaves the test undecided: margin 0, a fail
            judged[m].then(|| {
                if r.decay_undecided[m] {
                    0.0
                } else {
                    margin_lt(r.decay_ratio_max[m], ck.decay_threshold)
                }
            })
        }),
        stopped_early: (r.stop != "horizon").then_some(MISSING),
    }
}

/// rho of a run: [`DIVERGED`] when the plain or the pulsed run diverged, else the smallest
/// margin of [`margins`].
pub fn robustness(
    r: &RunRecord,
    diverged: bool,
    ck: &CheckOptions,
    duration: f64,
    has_jumps: bool,
    judged: [bool; 3],
) -> f64 {
    if diverged {
        DIVERGED
    } else {
        margins(r, ck, duration, has_jumps, judged).min()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn le_margins_are_relative_and_ties_pass() {
        assert!((margin_le(0.5, 1.0) - 0.5).abs() < 1e-15);
        assert!((margin_le(1.5, 1.0) + 0.5).abs() < 1e-15);
        // a tie passes: smallest positive margin, never 0
        assert_eq!(margin_le(2.0, 2.0), f64::MIN_POSITIVE);
        assert!(margin_le(0.0, 0.0) > 0.0);
        assert!(margin_le(1e-9, 0.0) < 0.0);
        assert!(margin_le(f64::INFINITY, 1.0) < 0.0);
    }

    #[test]
    fn pulse_margins_tie_fails_and_undecided_is_zero() {
        assert!((margin_lt(0.05, 0.1) - 0.5).abs() < 1e-15);
        assert_eq!(margin_lt(0.1, 0.1), TIE);
        assert!(margin_lt(0.2, 0.1) < 0.0);
        assert_eq!(margin_lt(f64::INFINITY, 0.1), 0.0);
        assert_eq!(margin_lt(f64::NAN, 0.1), 0.0);
    }

    #[test]
    fn sign_is_forced_to_the_verdict_under_rounding() {
        // the next float above the bound fails even where 1 - v/b would round to 0
        let b = 0.3f64;
        let v = f64::from_bits(b.to_bits() + 1);
        assert!(margin_le(v, b) < 0.0);
        let v = f64::from_bits(b.to_bits() - 1);
        assert!(margin_le(v, b) > 0.0);
    }

    fn record() -> RunRecord {
        RunRecord {
            tip_rms_error_m: Some(0.5e-3),
            tip_max_error_m: Some(1e-3),
            residual_vibration_m: Some(0.05e-3),
            settling_time_s: Some(0.3),
            overshoot_fraction: Some(0.01),
            peak_command_n: Some(10.0),
            decay_ratio_max: [0.01, 0.02, 0.5],
            decay_pass: [true, true, false],
            ..RunRecord::fixture()
        }
    }

    #[test]
    fn an_undecided_pulse_test_has_margin_zero_and_fails() {
        let ck = CheckOptions::default();
        let mut r = record();
        assert!(margins(&r, &ck, 10.0, false, [true, true, false]).min() > 0.0);
        // a pulse without response: its ratio reads 0 but the test is undecided
        r.decay_ratio_max[1] = 0.0;
        r.decay_undecided[1] = true;
        let m = margins(&r, &ck, 10.0, false, [true, true, false]);
        assert_eq!(m.pulse[1], Some(0.0));
        assert!(m.min() <= 0.0);
    }

    #[test]
    fn components_left_out_by_reference_and_judgement() {
        let ck = CheckOptions::default();
        let r = record();
        let m = margins(&r, &ck, 10.0, false, [true, true, false]);
        assert!(m.settling.is_none() && m.overshoot.is_none() && m.tip_rms.is_some());
        assert!(m.pulse[2].is_none());
        assert!(m.min() > 0.0);
        // judging the actuator (ratio 0.5 > 0.1) makes the run fail
        let m = margins(&r, &ck, 10.0, false, [true; 3]);
        assert!(m.min() < 0.0);
        let m = margins(&r, &ck, 10.0, true, [true, true, false]);
        assert!(m.tip_rms.is_none() && m.settling.is_some());
    }

    #[test]
    fn never_settling_counts_the_run_length_and_fails() {
        let ck = CheckOptions::default();
        let mut r = record();
        r.settling_time_s = None;
        let m = margins(&r, &ck, 10.0, true, [true, true, false]);
        let s = m.settling.unwrap();
        assert!((s - (1.0 - 10.0 / ck.ground_truth.settle_max_s)).abs() < 1e-12);
        // even with a bound beyond the run's length
        let m = margins(&r, &ck, 0.1, true, [true, true, false]);
        assert!(m.settling.unwrap() < 0.0);
    }

    #[test]
    fn decay_log_margin_falls_with_the_decades_left_and_is_positive_exactly_when_it_passes() {
        let thr = 0.1;
        let full = (thr / f64::EPSILON).ln();
        for (ratio, want) in [
            (1e-3, (thr / 1e-3).ln() / full),
            (1e-9, (thr / 1e-9).ln() / full),
        ] {
            let m = decay_log_margin(ratio, thr).unwrap();
            assert!((m - want).abs() < 1e-14, "{ratio}: {m} vs {want}");
        }
        assert_eq!(decay_log_margin(0.0, thr), Some(1.0));
        assert_eq!(decay_log_margin(1e-20, thr), Some(1.0));
        // monotone: a slower decay, a smaller margin
        let r: Vec<f64> = (1..60).map(|k| 10f64.powf(-(k as f64) / 4.0)).collect();
        for w in r.windows(2) {
            assert!(decay_log_margin(w[0], thr) <= decay_log_margin(w[1], thr));
        }
        // just below the threshold: positive; at or above: none (the linear margin decides)
        let below = f64::from_bits(thr.to_bits() - 1);
        assert!(decay_log_margin(below, thr).unwrap() > 0.0);
        assert_eq!(decay_log_margin(thr, thr), None);
        assert_eq!(decay_log_margin(0.5, thr), None);
        assert_eq!(decay_log_margin(f64::NAN, thr), None);
    }

    #[test]
    fn subset_score_has_the_sign_of_rho_on_every_component_mix() {
        // a grid of records passing and failing by each component
        let ck = CheckOptions::default();
        let judged = [true, true, true];
        let mut n = 0;
        for &sat in &[0.0, 0.005, 0.01, 0.02] {
            for &tip in &[0.2e-3, 0.9e-3, 1.0e-3, 1.5e-3] {
                for &ratio in &[0.0, 1e-12, 1e-4, 0.05, 0.0999, 0.1, 0.5, f64::INFINITY] {
                    for &undecided in &[false, true] {
                        for diverged in [false, true] {
                            let mut r = record();
                            r.saturated_fraction = sat;
                            r.tip_rms_error_m = Some(tip);
                            r.decay_ratio_max = [1e-9, ratio, 1e-6];
                            r.decay_undecided = [false, undecided, false];
                            r.robustness = robustness(&r, diverged, &ck, 10.0, false, judged);
                            let g = subset_score(&r, &ck, judged);
                            assert_eq!(g > 0.0, r.robustness > 0.0, "{sat} {tip} {ratio}");
                            assert!(g <= r.robustness);
                            if r.robustness <= 0.0 {
                                assert_eq!(g, r.robustness);
                            }
                            n += 1;
                        }
                    }
                }
            }
        }
        assert_eq!(n, 4 * 4 * 8 * 2 * 2);
        // the log margin sees the slower decay that rho does not
        let mut a = record();
        a.decay_ratio_max = [1e-10, 1e-10, 1e-10];
        let mut b = a.clone();
        b.decay_ratio_max = [1e-10, 1e-3, 1e-10];
        for r in [&mut a, &mut b] {
            r.robustness = robustness(r, false, &ck, 10.0, false, judged);
        }
        assert_eq!(a.robustness, b.robustness);
        assert!(subset_score(&b, &ck, judged) < subset_score(&a, &ck, judged));
    }

    #[test]
    fn diverged_is_minus_ten() {
        let ck = CheckOptions::default();
        assert_eq!(
            robustness(&record(), true, &ck, 10.0, false, [true; 3]),
            DIVERGED
        );
    }
}
