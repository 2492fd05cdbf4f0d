//! Exact (Clopper-Pearson) confidence bounds on a binomial proportion, and the three-way
//! verdict built on them.
//!
//! With `k` successes in `n` trials and `alpha = 1 - confidence`:
//!
//! - two-sided interval `[B(alpha/2; k, n-k+1), B(1-alpha/2; k+1, n-k)]`, with 0 at `k = 0`
//!   and 1 at `k = n` ([`clopper_pearson`]);
//! - one-sided lower bound `B(alpha; k, n-k+1)` ([`clopper_pearson_lower`]) and upper bound
//!   `B(1-alpha; k+1, n-k)` ([`clopper_pearson_upper`]),
//!
//! where `B(p; a, b)` is the `p`-quantile of the Beta(a, b) distribution (statrs'
//! `inv_beta_reg`). The intervals are conservative: their coverage is at least `confidence`
//! for every true proportion.
//!
//! [`decide`] says "pass" when the one-sided lower bound reaches the level, "fail" when the
//! one-sided upper bound is below it, and "undecided" otherwise; [`runs_needed`] is the
//! smallest run count at which the observed fraction, if it held, would decide.
use serde::{Deserialize, Serialize};
use statrs::function::beta::inv_beta_reg;

/// The `p`-quantile of Beta(a, b), `a, b > 0`.
fn beta_quantile(p: f64, a: f64, b: f64) -> f64 {
    if p <= 0.0 {
        return 0.0;
    }
    if p >= 1.0 {
        return 1.0;
    }
    inv_beta_reg(a, b, p).clamp(0.0, 1.0)
}

/// `alpha = 1 - confidence`, with a confidence outside (0, 1) read as NaN (every bound is then
/// NaN; [`crate::config`] refuses such a confidence before it gets here).
fn alpha_of(confidence: f64) -> f64 {
    if confidence > 0.0 && confidence < 1.0 {
        1.0 - confidence
    } else {
        f64::NAN
    }
}

/// Lower bound at tail probability `tail` for a real-valued count `k` of `n` (the Beta
/// quantile is defined for real shapes: [`runs_needed`] uses that).
fn lower_real(k: f64, n: f64, tail: f64) -> f64 {
    if tail.is_nan() {
        return f64::NAN;
    }
    if k <= 0.0 {
        0.0
    } else {
        beta_quantile(tail, k, n - k + 1.0)
    }
}

/// Upper bound at tail probability `tail` (real `k` as in [`lower_real`]).
fn upper_real(k: f64, n: f64, tail: f64) -> f64 {
    if tail.is_nan() {
        return f64::NAN;
    }
    if k >= n {
        1.0
    } else {
        beta_quantile(1.0 - tail, k + 1.0, n - k)
    }
}

/// The two-sided Clopper-Pearson interval of `k` successes in `n` trials at `confidence`
/// (e.g. 0.95). `n = 0` gives `(0, 1)`; a `k` above `n` is read as `n`.
pub fn clopper_pearson(k: u64, n: u64, confidence: f64) -> (f64, f64) {
    let k = k.min(n);
    let a = alpha_of(confidence);
    (
        lower_real(k as f64, n as f64, a / 2.0),
        upper_real(k as f64, n as f64, a / 2.0),
    )
}

/// The one-sided lower Clopper-Pearson bound `B(alpha; k, n-k+1)` (0 at `k = 0`).
pub fn clopper_pearson_lower(k: u64, n: u64, confidence: f64) -> f64 {
    let k = k.min(n);
    lower_real(k as f64, n as f64, alpha_of(confidence))
}

/// The one-sided upper Clopper-Pearson bound `B(1-alpha; k+1, n-k)` (1 at `k = n`).
pub fn clopper_pearson_upper(k: u64, n: u64, confidence: f64) -> f64 {
    let k = k.min(n);
    upper_real(k as f64, n as f64, alpha_of(confidence))
}

/// A three-way verdict on "the true proportion reaches the level".
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Decision {
    /// The one-sided lower bound reaches the level.
    Pass,
    /// The one-sided upper bound is below the level.
    Fail,
    /// Neither: more runs are needed.
    Undecided,
}

impl Decision {
    /// `"pass"`, `"fail"` or `"undecided"` (as serialized).
    pub fn as_str(self) -> &'static str {
        match self {
            Decision::Pass => "pass",
            Decision::Fail => "fail",
            Decision::Undecided => "undecided",
        }
    }

    /// `"PASS"`, `"FAIL"` or `"UNDECIDED"` (for verdict lines).
    pub fn upper(self) -> &'static str {
        match self {
            Decision::Pass => "PASS",
            Decision::Fail => "FAIL",
            Decision::Undecided => "UNDECIDED",
        }
    }
}

fn decide_real(k: f64, n: f64, level: f64, tail: f64) -> Decision {
    if n <= 0.0 || tail.is_nan() {
        return Decision::Undecided;
    }
    if lower_real(k, n, tail) >= level {
        Decision::Pass
    } else if upper_real(k, n, tail) < level {
        Decision::Fail
    } else {
        Decision::Undecided
    }
}

/// The verdict of `k` passing runs of `n` against `level` at `confidence`: pass when
/// [`clopper_pearson_lower`] `>= level`, fail when [`clopper_pearson_upper`] `< level`,
/// undecided otherwise (and always for `n = 0`).
pub fn decide(k: u64, n: u64, level: f64, confidence: f64) -> Decision {
    decide_real(k.min(n) as f64, n as f64, level, alpha_of(confidence))
}

/// A confidence in percent as short as it stays exact to 0.01 % (`95`, `99.84`).
pub fn percent(c_percent: f64) -> String {
    let r = (c_percent * 100.0).round() / 100.0;
    let s = format!("{r:.2}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// The search stops here: a fraction this close to the level needs more runs than anyone
/// will run.
const RUNS_NEEDED_CAP: u64 = 1 << 40;

/// The smallest run count `m` at which the observed fraction `p = k/n`, if it held (`p m`
/// passing runs of `m`, the Clopper-Pearson bounds taken at that real count, where the Beta
/// quantile is defined and increases smoothly with `m`), would decide. `None` when `n = 0`,
/// when `p` equals the level (no run count decides) or when more than 2^40 runs would be
/// needed. When `k` of `n` already decides, the answer is at most `n`.
pub fn runs_needed(k: u64, n: u64, level: f64, confidence: f64) -> Option<u64> {
    let tail = alpha_of(confidence);
    if n == 0 || tail.is_nan() {
        return None;
    }
    let p = k.min(n) as f64 / n as f64;
    if p == level {
        return None;
    }
    let decided = |m: u64| decide_real(p * m as f64, m as f64, level, tail) != Decision::Undecided;
    // gallop to a deciding count, then bisect (at a fixed fraction, the lower bound rises and
    // the upper bound falls with m)
    let mut hi = 1u64;
    while !decided(hi) {
        if hi >= RUNS_NEEDED_CAP {
            return None;
        }
        hi *= 2;
    }
    let mut lo = hi / 2; // undecided (or 0)
    while hi - lo > 1 {
        let mid = lo + (hi - lo) / 2;
        if decided(mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Some(hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    #[test]
    fn zero_and_all_successes_have_closed_forms() {
        for n in [1u64, 5, 20, 59, 200, 2000] {
            for c in [0.9, 0.95, 0.99] {
                let a: f64 = 1.0 - c;
                let nf = n as f64;
                // 0 of n: [0, 1 - (alpha/2)^(1/n)]; one-sided upper 1 - alpha^(1/n)
                let (lo, hi) = clopper_pearson(0, n, c);
                assert_eq!(lo, 0.0);
                assert!(close(hi, 1.0 - (a / 2.0).powf(1.0 / nf), 1e-9), "{n} {c}");
                assert!(close(
                    clopper_pearson_upper(0, n, c),
                    1.0 - a.powf(1.0 / nf),
                    1e-9
                ));
                assert_eq!(clopper_pearson_lower(0, n, c), 0.0);
                // n of n: [(alpha/2)^(1/n), 1]; one-sided lower alpha^(1/n)
                let (lo, hi) = clopper_pearson(n, n, c);
                assert_eq!(hi, 1.0);
                assert!(close(lo, (a / 2.0).powf(1.0 / nf), 1e-9), "{n} {c}");
                assert!(close(
                    clopper_pearson_lower(n, n, c),
                    a.powf(1.0 / nf),
                    1e-9
                ));
                assert_eq!(clopper_pearson_upper(n, n, c), 1.0);
            }
        }
    }

    #[test]
    fn textbook_values() {
        // 5 of 20 at 95 %: [0.0866, 0.4910] (e.g. R's binom.test(5, 20))
        let (lo, hi) = clopper_pearson(5, 20, 0.95);
        assert!(close(lo, 0.08657, 5e-5), "{lo}");
        assert!(close(hi, 0.49105, 5e-5), "{hi}");
        // 199 of 200 at 95 %: binom.test(199, 200) gives [0.97245, 0.99987]
        let (lo, hi) = clopper_pearson(199, 200, 0.95);
        assert!(close(lo, 0.97245, 5e-5), "{lo}");
        assert!(close(hi, 0.99987, 5e-5), "{hi}");
        // one-sided: binom.test(199, 200, alternative = "greater") lower 0.97650
        assert!(close(clopper_pearson_lower(199, 200, 0.95), 0.97650, 5e-5));
    }

    #[test]
    fn the_interval_contains_the_fraction_and_widens_with_confidence() {
        for (k, n) in [(1u64, 3u64), (7, 10), (50, 100), (190, 200)] {
            let p = k as f64 / n as f64;
            let (a, b) = clopper_pearson(k, n, 0.9);
            let (c, d) = clopper_pearson(k, n, 0.99);
            assert!(a <= p && p <= b);
            assert!(c < a && d > b);
            assert!(clopper_pearson_lower(k, n, 0.95) > clopper_pearson(k, n, 0.95).0);
        }
        assert_eq!(clopper_pearson(0, 0, 0.95), (0.0, 1.0));
        assert!(clopper_pearson(1, 2, 1.0).0.is_nan());
    }

    #[test]
    fn decision_rule_cases() {
        // 20 of 20 cannot show 95 % at 95 % confidence (lower 0.05^(1/20) = 0.861)
        assert_eq!(decide(20, 20, 0.95, 0.95), Decision::Undecided);
        // 59 of 59 can (0.05^(1/59) = 0.9505), 58 of 58 cannot (0.9496)
        assert_eq!(decide(59, 59, 0.95, 0.95), Decision::Pass);
        assert_eq!(decide(58, 58, 0.95, 0.95), Decision::Undecided);
        // 199 of 200: lower 0.9767 >= 0.95
        assert_eq!(decide(199, 200, 0.95, 0.95), Decision::Pass);
        // 0 of 8: upper 1 - 0.05^(1/8) = 0.312 < 0.95
        assert_eq!(decide(0, 8, 0.95, 0.95), Decision::Fail);
        // 6 of 8: upper 0.9536 >= 0.95: undecided
        assert_eq!(decide(6, 8, 0.95, 0.95), Decision::Undecided);
        // 150 of 200 (75 %): upper 0.80 < 0.95
        assert_eq!(decide(150, 200, 0.95, 0.95), Decision::Fail);
        assert_eq!(decide(0, 0, 0.95, 0.95), Decision::Undecided);
        assert_eq!(
            serde_json::to_string(&Decision::Undecided).unwrap(),
            "\"undecided\""
        );
    }

    #[test]
    fn runs_needed_cases() {
        // no failure: 59 runs are the least that show 95 % at 95 % confidence
        assert_eq!(runs_needed(20, 20, 0.95, 0.95), Some(59));
        assert_eq!(runs_needed(58, 58, 0.95, 0.95), Some(59));
        // at 99 % confidence: ceil(ln 0.01 / ln 0.95) = 90
        assert_eq!(runs_needed(10, 10, 0.95, 0.99), Some(90));
        // the fraction equals the level: never decides
        assert_eq!(runs_needed(19, 20, 0.95, 0.95), None);
        // 6 of 8 (75 %) decides "fail" at some m; the answer decides and one fewer does not
        let m = runs_needed(6, 8, 0.95, 0.95).unwrap();
        assert!(m > 8);
        let dec = |m: u64| decide_real(0.75 * m as f64, m as f64, 0.95, 0.05);
        assert_eq!(dec(m), Decision::Fail);
        assert_eq!(dec(m - 1), Decision::Undecided);
        // 97 of 100 passing: decides "pass" eventually, with more runs than 100
        let m = runs_needed(97, 100, 0.95, 0.95).unwrap();
        assert!(m > 100);
        assert_eq!(
            decide_real(0.97 * m as f64, m as f64, 0.95, 0.05),
            Decision::Pass
        );
        assert_eq!(runs_needed(0, 0, 0.95, 0.95), None);
    }
}
