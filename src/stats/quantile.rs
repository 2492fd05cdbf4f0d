//! The project's one quantile definition, and distribution-free confidence intervals of a
//! quantile from order statistics.
//!
//! [`quantile`] is linear interpolation between order statistics (R's type 7, numpy's
//! default `numpy.quantile`): with the `n` values sorted, `h = (n - 1) q` and the quantile
//! `x[floor h] + (h - floor h) (x[ceil h] - x[floor h])`. Every median and 95th percentile of
//! the Monte Carlo summaries (`mmi check`, `mmi compare`, `mmi sweep`) uses it.
//!
//! [`quantile_ci`] is the interval `[x_(l), x_(u)]` of two order statistics (1-based ranks)
//! with `B ~ Binomial(n, q)` the count of values below the true quantile: `l` is the largest
//! rank with `P(B <= l - 1) <= alpha/2` and `u` the smallest with `P(B <= u - 1) >= 1 -
//! alpha/2`. Its coverage is at least `confidence` for every continuous distribution. An end
//! is `None` when no rank reaches it (too few values: with `n` values the lower end of the
//! 95th percentile exists from `n = 1` on, but its upper end needs
//! `1 - 0.95^n >= 1 - alpha/2`, i.e. `n >= 72` at 95 %).
use statrs::distribution::{Binomial, DiscreteCDF};

/// The `q`-quantile (`0 <= q <= 1`) of `v` by linear interpolation (type 7); NaNs are left
/// out; `None` when nothing is left.
pub fn quantile(v: &[f64], q: f64) -> Option<f64> {
    let mut s: Vec<f64> = v.iter().copied().filter(|x| !x.is_nan()).collect();
    if s.is_empty() {
        return None;
    }
    s.sort_by(f64::total_cmp);
    Some(quantile_sorted(&s, q))
}

/// [`quantile`] of values already sorted ascending, without NaN (and not empty).
pub fn quantile_sorted(s: &[f64], q: f64) -> f64 {
    if s.is_empty() {
        return f64::NAN;
    }
    let h = (s.len() - 1) as f64 * q.clamp(0.0, 1.0);
    let lo = h.floor() as usize;
    let hi = h.ceil() as usize;
    s[lo] + (h - lo as f64) * (s[hi] - s[lo])
}

/// The 1-based ranks `(l, u)` of the order statistics bounding the `q`-quantile of `n`
/// values at `confidence` (see the module text); `None` for an end no rank reaches.
pub fn quantile_ci_ranks(n: usize, q: f64, confidence: f64) -> (Option<usize>, Option<usize>) {
    if n == 0 || !(confidence > 0.0 && confidence < 1.0) || !(0.0..=1.0).contains(&q) {
        return (None, None);
    }
    let half = (1.0 - confidence) / 2.0;
    let Ok(b) = Binomial::new(q, n as u64) else {
        return (None, None);
    };
    // P(B <= j) for j = 0..n (non-decreasing)
    let cdf = |j: usize| b.cdf(j as u64);
    let mut l = None;
    for r in 1..=n {
        if cdf(r - 1) <= half {
            l = Some(r);
        } else {
            break;
        }
    }
    let u = (1..=n).find(|&r| cdf(r - 1) >= 1.0 - half);
    (l, u)
}

/// The distribution-free interval of the `q`-quantile of `v` (NaNs left out) at `confidence`:
/// `[x_(l), x_(u)]` of [`quantile_ci_ranks`], an end `None` when no rank reaches it.
pub fn quantile_ci(v: &[f64], q: f64, confidence: f64) -> [Option<f64>; 2] {
    let mut s: Vec<f64> = v.iter().copied().filter(|x| !x.is_nan()).collect();
    s.sort_by(f64::total_cmp);
    quantile_ci_sorted(&s, q, confidence)
}

/// [`quantile_ci`] of values already sorted ascending, without NaN.
pub fn quantile_ci_sorted(s: &[f64], q: f64, confidence: f64) -> [Option<f64>; 2] {
    let (l, u) = quantile_ci_ranks(s.len(), q, confidence);
    [l.map(|r| s[r - 1]), u.map(|r| s[r - 1])]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantile_is_numpys_linear_rule() {
        // numpy.quantile([1, 2, 3, 4], [0.5, 0.95, 0, 1]) = 2.5, 3.85, 1, 4
        let v = [4.0, 1.0, 3.0, 2.0];
        assert_eq!(quantile(&v, 0.5), Some(2.5));
        assert!((quantile(&v, 0.95).unwrap() - 3.85).abs() < 1e-12);
        assert_eq!(quantile(&v, 0.0), Some(1.0));
        assert_eq!(quantile(&v, 1.0), Some(4.0));
        let w: Vec<f64> = (0..=100).map(f64::from).collect();
        assert_eq!(quantile(&w, 0.95), Some(95.0));
        assert_eq!(quantile(&[], 0.5), None);
        assert_eq!(quantile(&[f64::NAN, 7.0], 0.5), Some(7.0));
    }

    #[test]
    fn median_ranks_match_the_published_table() {
        // the classical table of the median's interval (e.g. Conover, Practical
        // Nonparametric Statistics): n = 20 at 95 %: x(6) .. x(15); n = 10: x(2) .. x(9);
        // n = 100: x(40) .. x(61)
        assert_eq!(quantile_ci_ranks(20, 0.5, 0.95), (Some(6), Some(15)));
        assert_eq!(quantile_ci_ranks(10, 0.5, 0.95), (Some(2), Some(9)));
        assert_eq!(quantile_ci_ranks(100, 0.5, 0.95), (Some(40), Some(61)));
        // 5 values: P(B = 0) = 1/32 > 0.025: no order statistic bounds the median at 95 %
        assert_eq!(quantile_ci_ranks(5, 0.5, 0.95), (None, None));
    }

    #[test]
    fn p95_upper_end_needs_enough_values() {
        // upper end exists when 1 - 0.95^n >= 0.975: n >= 72
        assert_eq!(quantile_ci_ranks(71, 0.95, 0.95).1, None);
        assert_eq!(quantile_ci_ranks(72, 0.95, 0.95).1, Some(72));
        let (l, u) = quantile_ci_ranks(200, 0.95, 0.95);
        let (l, u) = (l.unwrap(), u.unwrap());
        assert!(l < 190 && 190 < u && u <= 200, "{l} {u}");
    }

    #[test]
    fn the_interval_brackets_the_estimate() {
        let v: Vec<f64> = (0..200).map(|i| ((i * 37) % 200) as f64).collect();
        for q in [0.5, 0.95] {
            let [lo, hi] = quantile_ci(&v, q, 0.95);
            let x = quantile(&v, q).unwrap();
            assert!(lo.unwrap() <= x && x <= hi.unwrap(), "{q}");
        }
    }
}
