//! The exact direct-sum estimate, `O(n)` per evaluation point: the oracle the FFT engine is
//! tested against, and the right tool for a handful of points.
use super::kde1::Bounds;
use rayon::prelude::*;

/// Exact 1-D Gaussian KDE at each of `at`: `sum_i w_i phi_h(x - x_i) / sum_i w_i`, with the
/// reflected images `2a - x_i`, `2b - x_i` added for known limits (zero beyond them).
pub fn density1(xs: &[f64], ws: Option<&[f64]>, h: f64, bounds: Bounds, at: &[f64]) -> Vec<f64> {
    let sw: f64 = ws.map_or(xs.len() as f64, |w| w.iter().sum());
    let c = 1.0 / (h * (2.0 * std::f64::consts::PI).sqrt() * sw);
    let inv = 1.0 / h;
    at.par_iter()
        .map(|&x| {
            if bounds.lower.is_some_and(|a| x < a) || bounds.upper.is_some_and(|b| x > b) {
                return 0.0;
            }
            let k = |d: f64| (-0.5 * (d * inv) * (d * inv)).exp();
            let term = |xi: f64| {
                let mut s = k(x - xi);
                if let Some(a) = bounds.lower {
                    s += k(x - (2.0 * a - xi));
                }
                if let Some(b) = bounds.upper {
                    s += k(x - (2.0 * b - xi));
                }
                s
            };
            let s: f64 = match ws {
                Some(ws) => xs.iter().zip(ws).map(|(&xi, &w)| w * term(xi)).sum(),
                None => xs.iter().map(|&xi| term(xi)).sum(),
            };
            s * c
        })
        .collect()
}

/// Exact 2-D Gaussian KDE with kernel covariance `cov` at each of `at`.
pub fn density2(
    xs: &[f64],
    ys: &[f64],
    ws: Option<&[f64]>,
    cov: [[f64; 2]; 2],
    at: &[(f64, f64)],
) -> Vec<f64> {
    let sw: f64 = ws.map_or(xs.len() as f64, |w| w.iter().sum());
    let det = cov[0][0] * cov[1][1] - cov[0][1] * cov[1][0];
    let (ia, ib, ic) = (cov[1][1] / det, -cov[0][1] / det, cov[0][0] / det);
    let c = 1.0 / (2.0 * std::f64::consts::PI * det.sqrt() * sw);
    at.par_iter()
        .map(|&(x, y)| {
            let k = |xi: f64, yi: f64| {
                let (dx, dy) = (x - xi, y - yi);
                (-0.5 * (ia * dx * dx + 2.0 * ib * dx * dy + ic * dy * dy)).exp()
            };
            let s: f64 = match ws {
                Some(ws) => xs
                    .iter()
                    .zip(ys)
                    .zip(ws)
                    .map(|((&a, &b), &w)| w * k(a, b))
                    .sum(),
                None => xs.iter().zip(ys).map(|(&a, &b)| k(a, b)).sum(),
            };
            s * c
        })
        .collect()
}
