//! Exact (Clopper-Pearson) confidence bounds of a binomial proportion `k / n`, from the Beta
//! quantiles of statrs: two-sided `[Beta(alpha/2; k, n-k+1), Beta(1-alpha/2; k+1, n-k)]`
//! (0 and 1 at the ends) and the one-sided bounds `Beta(alpha; k, n-k+1)` (lower) and
//! `Beta(1-alpha; k+1, n-k)` (upper), with `alpha = 1 - confidence`.
use statrs::distribution::{Beta, ContinuousCDF};

fn beta_quantile(a: f64, b: f64, p: f64) -> f64 {
    match Beta::new(a, b) {
        Ok(d) => d.inverse_cdf(p.clamp(0.0, 1.0)),
        Err(_) => f64::NAN,
    }
}

fn alpha(confidence: f64) -> f64 {
    (1.0 - confidence).clamp(0.0, 1.0)
}

/// The one-sided lower bound of the proportion at `confidence` (0 when `k == 0`; 0 for
/// `n == 0`). `k` above `n` is read as `n`.
pub fn clopper_pearson_lower(k: u64, n: u64, confidence: f64) -> f64 {
    let k = k.min(n);
    if k == 0 {
        return 0.0;
    }
    beta_quantile(k as f64, (n - k + 1) as f64, alpha(confidence))
}

/// The one-sided upper bound of the proportion at `confidence` (1 when `k == n`, also for
/// `n == 0`). `k` above `n` is read as `n`.
pub fn clopper_pearson_upper(k: u64, n: u64, confidence: f64) -> f64 {
    let k = k.min(n);
    if k == n {
        return 1.0;
    }
    beta_quantile((k + 1) as f64, (n - k) as f64, 1.0 - alpha(confidence))
}

/// The two-sided interval of the proportion at `confidence` (`(0, 1)` for `n == 0`).
pub fn clopper_pearson(k: u64, n: u64, confidence: f64) -> (f64, f64) {
    let half = 1.0 - alpha(confidence) / 2.0;
    (
        clopper_pearson_lower(k, n, half),
        clopper_pearson_upper(k, n, half),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_values() {
        // 0 of 59: the one-sided upper bound at 95 % is 1 - 0.05^(1/59) = 0.0495
        let u = clopper_pearson_upper(0, 59, 0.95);
        assert!((u - (1.0 - 0.05f64.powf(1.0 / 59.0))).abs() < 1e-9, "{u}");
        // 0 of n two-sided: upper 1 - (alpha/2)^(1/n)
        let (lo, hi) = clopper_pearson(0, 100, 0.95);
        assert_eq!(lo, 0.0);
        assert!((hi - (1.0 - 0.025f64.powf(0.01))).abs() < 1e-9);
        // n of n: lower (alpha/2)^(1/n)
        let (lo, hi) = clopper_pearson(10, 10, 0.95);
        assert_eq!(hi, 1.0);
        assert!((lo - 0.025f64.powf(0.1)).abs() < 1e-9);
        // 5 of 10 (R: binom.test(5, 10)$conf.int = 0.187086 0.812914)
        let (lo, hi) = clopper_pearson(5, 10, 0.95);
        assert!((lo - 0.187086).abs() < 1e-5 && (hi - 0.812914).abs() < 1e-5);
        assert_eq!(clopper_pearson(0, 0, 0.95), (0.0, 1.0));
    }

    #[test]
    fn one_sided_bounds_are_tighter_than_two_sided() {
        let (lo, hi) = clopper_pearson(3, 1000, 0.95);
        let (l1, u1) = (
            clopper_pearson_lower(3, 1000, 0.95),
            clopper_pearson_upper(3, 1000, 0.95),
        );
        assert!(lo < l1 && l1 < 0.003 && 0.003 < u1 && u1 < hi);
    }
}
