//! Quantiles and the robust scatter of a sample: what the robust bandwidth rules and the
//! robust grids need. Unweighted quantiles are numpy's default (linear interpolation between
//! order statistics, Hyndman-Fan type 7); weighted ones put the k-th sorted value at
//! probability (weight before it) / (total weight - last weight) and interpolate linearly,
//! which is type 7 again for equal weights.
use super::bandwidth::{robust_scale, RobustScatter};
use super::StatsError;

/// The default probability of the lower bulk quantile of the robust grids (0.1 %).
pub const Q_LO: f64 = 0.001;
/// The default probability of the upper bulk quantile of the robust grids (99.9 %).
pub const Q_HI: f64 = 0.999;

/// The `ps` quantiles (each in `[0, 1]`) of `xs`, weighted by `ws` when given. `xs` must be
/// finite and non-empty, `ws` finite, non-negative, with positive sum.
pub fn quantiles(xs: &[f64], ws: Option<&[f64]>, ps: &[f64]) -> Result<Vec<f64>, StatsError> {
    if xs.is_empty() {
        return Err(StatsError::TooFewSamples { n: 0, needed: 1 });
    }
    if let Some(&p) = ps.iter().find(|p| !(0.0..=1.0).contains(*p)) {
        return Err(StatsError::InvalidProbability(p));
    }
    match ws {
        None => Ok(unweighted(xs, ps)),
        Some(ws) => weighted(xs, ws, ps),
    }
}

fn unweighted(xs: &[f64], ps: &[f64]) -> Vec<f64> {
    let mut v = xs.to_vec();
    let n = v.len();
    // Ascending probabilities narrow the slice each selection works on.
    let mut order: Vec<usize> = (0..ps.len()).collect();
    order.sort_by(|&a, &b| ps[a].total_cmp(&ps[b]));
    let mut out = vec![0.0; ps.len()];
    let mut start = 0;
    for &i in &order {
        let pos = ps[i] * (n - 1) as f64;
        let k = (pos.floor() as usize).min(n - 1);
        let frac = pos - k as f64;
        let k = k.max(start);
        let (_, &mut a, rest) = v[start..].select_nth_unstable_by(k - start, f64::total_cmp);
        let b = if frac > 0.0 && !rest.is_empty() {
            rest.iter().copied().fold(f64::INFINITY, f64::min)
        } else {
            a
        };
        out[i] = a + frac * (b - a);
        start = k;
    }
    out
}

fn weighted(xs: &[f64], ws: &[f64], ps: &[f64]) -> Result<Vec<f64>, StatsError> {
    if xs.len() != ws.len() {
        return Err(StatsError::LengthMismatch {
            left: xs.len(),
            right: ws.len(),
        });
    }
    let mut pairs: Vec<(f64, f64)> = xs
        .iter()
        .zip(ws)
        .filter(|(_, &w)| w > 0.0)
        .map(|(&x, &w)| (x, w))
        .collect();
    if pairs.is_empty() {
        return Err(StatsError::Empty);
    }
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
    let total: f64 = pairs.iter().map(|p| p.1).sum();
    // Type 7 with weights: value k sits at (weight before it) / (total - last weight), which
    // is k / (n - 1) for equal weights.
    let span = total - pairs[pairs.len() - 1].1;
    let mut mids = Vec::with_capacity(pairs.len());
    let mut acc = 0.0;
    for &(_, w) in &pairs {
        mids.push(if span > 0.0 { acc / span } else { 0.0 });
        acc += w;
    }
    Ok(ps
        .iter()
        .map(|&p| {
            let k = mids.partition_point(|&m| m < p);
            if k == 0 {
                pairs[0].0
            } else if k >= pairs.len() {
                pairs[pairs.len() - 1].0
            } else {
                let (m0, m1) = (mids[k - 1], mids[k]);
                let t = if m1 > m0 { (p - m0) / (m1 - m0) } else { 0.0 };
                pairs[k - 1].0 + t * (pairs[k].0 - pairs[k - 1].0)
            }
        })
        .collect())
}

/// The interquartile range of `xs` (weighted when `ws` is given).
pub fn iqr(xs: &[f64], ws: Option<&[f64]>) -> Result<f64, StatsError> {
    let q = quantiles(xs, ws, &[0.25, 0.75])?;
    Ok(q[1] - q[0])
}

/// The robust scatter ([`RobustScatter`]) of `(xs, ys)`, weighted when `ws` is given, with
/// `sigma` the two moment standard deviations (the scale is `min(sigma, IQR / 1.349)` per
/// axis).
pub fn robust_scatter(
    xs: &[f64],
    ys: &[f64],
    ws: Option<&[f64]>,
    sigma: [f64; 2],
) -> Result<RobustScatter, StatsError> {
    if xs.len() != ys.len() {
        return Err(StatsError::LengthMismatch {
            left: xs.len(),
            right: ys.len(),
        });
    }
    let sx = robust_scale(sigma[0], iqr(xs, ws)?);
    let sy = robust_scale(sigma[1], iqr(ys, ws)?);
    for (axis, s) in [sx, sy].into_iter().enumerate() {
        if !(s.is_finite() && s > 0.0) {
            return Err(StatsError::ZeroVariance {
                axis,
                variance: s * s,
            });
        }
    }
    let u: Vec<f64> = xs.iter().zip(ys).map(|(x, y)| x / sx + y / sy).collect();
    let su = robust_scale(f64::INFINITY, iqr(&u, ws)?);
    let v: Vec<f64> = xs.iter().zip(ys).map(|(x, y)| x / sx - y / sy).collect();
    let sv = robust_scale(f64::INFINITY, iqr(&v, ws)?);
    // A zero IQR of the sum or the difference: the bulk lies on a line.
    let (a2, b2) = (
        if su.is_finite() { su * su } else { 0.0 },
        if sv.is_finite() { sv * sv } else { 0.0 },
    );
    let rho = if a2 + b2 > 0.0 {
        (a2 - b2) / (a2 + b2)
    } else {
        0.0
    };
    Ok(RobustScatter {
        scale: [sx, sy],
        rho,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn type7_quantiles() {
        let xs = [3.0, 1.0, 4.0, 1.0, 5.0, 9.0, 2.0, 6.0];
        // numpy.percentile(xs, [0, 25, 50, 90, 100]) = [1, 1.75, 3.5, 6.9, 9]
        let q = quantiles(&xs, None, &[0.5, 0.0, 0.25, 0.9, 1.0]).unwrap();
        let want = [3.5, 1.0, 1.75, 6.9, 9.0];
        for (a, b) in q.iter().zip(want) {
            assert!((a - b).abs() < 1e-12, "{q:?}");
        }
    }

    #[test]
    fn weighted_equal_weights_is_type7() {
        let xs: Vec<f64> = (0..1001).map(|i| i as f64).collect();
        let ws = vec![1.0; xs.len()];
        let q = quantiles(&xs, Some(&ws), &[0.25, 0.5]).unwrap();
        assert!(
            (q[0] - 250.0).abs() < 1e-9 && (q[1] - 500.0).abs() < 1e-9,
            "{q:?}"
        );
    }
}
