//! Bandwidth rules as scipy's `gaussian_kde` defines them (Scott, Silverman, a scalar factor:
//! kernel covariance = factor^2 x data covariance, a full matrix in 2-D), an `adjust`
//! multiplier, the improved Sheather-Jones rule of Botev, Grotowski and Kroese (2010),
//! computed from the binned data, and the robust rules: Silverman's robust scale
//! `min(sigma, IQR / 1.349)` (R's `bw.nrd0`, KDEpy) in 1-D, a quantile-based robust kernel
//! covariance in 2-D, and `auto` (ISJ with the robust rule as fallback in 1-D, the robust
//! covariance in 2-D). The bandwidth used is always returned as the factor and as `h` (1-D
//! kernel standard deviation) or `H` (2-D kernel covariance), with the rule asked for and the
//! rule actually used (they differ when `auto` falls back).
use super::accum::Accumulator1;
use super::fixed::{Moments1, Moments2};
use super::StatsError;
use rustfft::num_complex::Complex;
use serde::{Deserialize, Serialize};
use std::str::FromStr;

/// How the bandwidth is chosen.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BandwidthRule {
    /// The robust default: ISJ in 1-D, falling back to [`BandwidthRule::RobustSilverman`]
    /// when ISJ finds no root; the robust kernel covariance in 2-D.
    Auto,
    /// 1-D: `h = 0.9 min(sigma, IQR / 1.349) neff^(-1/5)` (R's `bw.nrd0`, KDEpy's
    /// `silverman`). 2-D: `H = neff^(-1/3) S` with `S` the robust scatter (per-axis scales
    /// `min(sigma, IQR / 1.349)`, Gnanadesikan-Kettenring correlation from the IQRs of the
    /// standardised sum and difference).
    #[serde(rename = "robust-silverman")]
    RobustSilverman,
    /// Scott: factor `neff^(-1/(d+4))`.
    Scott,
    /// Silverman: factor `(neff (d+2) / 4)^(-1/(d+4))`.
    Silverman,
    /// Improved Sheather-Jones (Botev et al. 2010), 1-D only.
    Isj,
    /// A fixed factor (scipy's scalar `bw_method`).
    Factor(f64),
}

impl FromStr for BandwidthRule {
    type Err = StatsError;

    /// `auto`, `isj`, `robust-silverman`, `scott`, `silverman` (any case) or a finite
    /// positive number.
    fn from_str(s: &str) -> Result<Self, StatsError> {
        match s.trim().to_ascii_lowercase().as_str() {
            "auto" => Ok(BandwidthRule::Auto),
            "robust-silverman" | "robust_silverman" | "nrd0" => Ok(BandwidthRule::RobustSilverman),
            "scott" => Ok(BandwidthRule::Scott),
            "silverman" => Ok(BandwidthRule::Silverman),
            "isj" => Ok(BandwidthRule::Isj),
            t => match t.parse::<f64>() {
                Ok(v) if v.is_finite() && v > 0.0 => Ok(BandwidthRule::Factor(v)),
                Ok(v) => Err(StatsError::InvalidBandwidth {
                    what: "factor",
                    value: v,
                }),
                Err(_) => Err(StatsError::UnknownBandwidth(s.to_string())),
            },
        }
    }
}

impl std::fmt::Display for BandwidthRule {
    /// The name `mmi kde --bandwidth` accepts (`auto`, `robust-silverman`, ..., or the
    /// factor).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            BandwidthRule::Auto => f.write_str("auto"),
            BandwidthRule::RobustSilverman => f.write_str("robust-silverman"),
            BandwidthRule::Scott => f.write_str("scott"),
            BandwidthRule::Silverman => f.write_str("silverman"),
            BandwidthRule::Isj => f.write_str("isj"),
            BandwidthRule::Factor(v) => write!(f, "{v}"),
        }
    }
}

/// Scott's factor `neff^(-1/(d+4))`.
pub fn scott_factor(neff: f64, d: usize) -> f64 {
    neff.powf(-1.0 / (d as f64 + 4.0))
}

/// Silverman's factor `(neff (d+2) / 4)^(-1/(d+4))`.
pub fn silverman_factor(neff: f64, d: usize) -> f64 {
    (neff * (d as f64 + 2.0) / 4.0).powf(-1.0 / (d as f64 + 4.0))
}

/// A 1-D bandwidth as used.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Bandwidth1 {
    /// The rule asked for.
    pub rule: BandwidthRule,
    /// The rule that chose it (differs from `rule` when `auto` fell back or resolved).
    pub rule_used: BandwidthRule,
    /// `h / sigma` (including `adjust`), with `sigma` the weighted data standard deviation.
    pub factor: f64,
    /// Kernel standard deviation, data units.
    pub h: f64,
}

/// A 2-D bandwidth as used.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Bandwidth2 {
    /// The rule asked for.
    pub rule: BandwidthRule,
    /// The rule that chose it (`robust-silverman` for `auto`).
    pub rule_used: BandwidthRule,
    /// The factor (including `adjust`): `H = factor^2 x data covariance`.
    pub factor: f64,
    /// Kernel covariance matrix, data units squared.
    pub cov: [[f64; 2]; 2],
}

fn check_adjust(adjust: f64) -> Result<(), StatsError> {
    if adjust.is_finite() && adjust > 0.0 {
        Ok(())
    } else {
        Err(StatsError::InvalidBandwidth {
            what: "adjust",
            value: adjust,
        })
    }
}

fn check_n(n: u64) -> Result<(), StatsError> {
    if n < 2 {
        Err(StatsError::TooFewSamples { n, needed: 2 })
    } else {
        Ok(())
    }
}

/// The factor of a moment formula rule (Scott, Silverman, factor), before `adjust`; `None`
/// for the rules that need more than the moments (ISJ, robust, auto).
pub fn rule_factor(rule: BandwidthRule, neff: f64, d: usize) -> Option<f64> {
    match rule {
        BandwidthRule::Scott => Some(scott_factor(neff, d)),
        BandwidthRule::Silverman => Some(silverman_factor(neff, d)),
        BandwidthRule::Factor(f) => Some(f),
        BandwidthRule::Isj | BandwidthRule::Auto | BandwidthRule::RobustSilverman => None,
    }
}

/// Silverman's robust scale `min(sigma, IQR / 1.349)`; `sigma` alone when the IQR is zero (a
/// sample with more than half its weight on one value), as R's `bw.nrd0`.
pub fn robust_scale(sigma: f64, iqr: f64) -> f64 {
    let r = iqr / 1.349;
    if r.is_finite() && r > 0.0 {
        sigma.min(r)
    } else {
        sigma
    }
}

/// The 1-D robust rule: `h = 0.9 min(sigma, IQR / 1.349) neff^(-1/5)` times `adjust`
/// (`rule` is the rule asked for, `auto` or `robust-silverman`).
pub fn robust_silverman1(
    m: &Moments1,
    iqr: f64,
    rule: BandwidthRule,
    adjust: f64,
) -> Result<Bandwidth1, StatsError> {
    check_adjust(adjust)?;
    let sigma = checked_std(m)?;
    let s = robust_scale(sigma, iqr);
    let h = 0.9 * s * m.neff().powf(-0.2) * adjust;
    Ok(Bandwidth1 {
        rule,
        rule_used: BandwidthRule::RobustSilverman,
        factor: h / sigma,
        h,
    })
}

/// The robust scatter of a 2-D sample from its quantiles: per-axis scales
/// `s_i = min(sigma_i, IQR_i / 1.349)` and the Gnanadesikan-Kettenring correlation
/// `rho = (a^2 - b^2) / (a^2 + b^2)`, with `a` and `b` the robust scales of
/// `x / s_x + y / s_y` and `x / s_x - y / s_y`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct RobustScatter {
    /// Robust standard deviations of x and y.
    pub scale: [f64; 2],
    /// Robust correlation.
    pub rho: f64,
}

impl RobustScatter {
    /// The covariance matrix `[[s_x^2, rho s_x s_y], [rho s_x s_y, s_y^2]]`.
    pub fn cov(&self) -> [[f64; 2]; 2] {
        let [a, b] = self.scale;
        [[a * a, self.rho * a * b], [self.rho * a * b, b * b]]
    }
}

/// The 2-D robust rule: `H = f^2 S`, `S` the robust scatter, `f = neff^(-1/6)` (Silverman's
/// 2-D factor) times `adjust`.
pub fn robust_bandwidth2(
    m: &Moments2,
    scatter: &RobustScatter,
    rule: BandwidthRule,
    adjust: f64,
) -> Result<Bandwidth2, StatsError> {
    check_adjust(adjust)?;
    check_n(m.n())?;
    for (axis, v) in scatter.scale.into_iter().enumerate() {
        if !(v.is_finite() && v > 0.0) {
            return Err(StatsError::ZeroVariance {
                axis,
                variance: v * v,
            });
        }
    }
    let c = scatter.cov();
    let det = c[0][0] * c[1][1] - c[0][1] * c[0][1];
    if scatter.rho.is_nan()
        || scatter.rho.abs() >= 1.0
        || det.is_nan()
        || det <= 1e-12 * c[0][0] * c[1][1]
    {
        return Err(StatsError::SingularCovariance { det });
    }
    let f = silverman_factor(m.neff(), 2) * adjust;
    let f2 = f * f;
    Ok(Bandwidth2 {
        rule,
        rule_used: BandwidthRule::RobustSilverman,
        factor: f,
        cov: [[f2 * c[0][0], f2 * c[0][1]], [f2 * c[0][1], f2 * c[1][1]]],
    })
}

/// The data standard deviation from moments, rejecting fewer than two samples and zero
/// variance.
pub fn checked_std(m: &Moments1) -> Result<f64, StatsError> {
    check_n(m.n())?;
    let var = m.variance();
    if !(var.is_finite() && var > 0.0) {
        return Err(StatsError::ZeroVariance {
            axis: 0,
            variance: var,
        });
    }
    Ok(var.sqrt())
}

/// A formula bandwidth (Scott, Silverman, factor) from merged moments. ISJ needs the binned
/// data (see [`isj`]), the robust rules quantiles (see [`robust_silverman1`]).
pub fn bandwidth1(
    m: &Moments1,
    rule: BandwidthRule,
    adjust: f64,
) -> Result<Bandwidth1, StatsError> {
    check_adjust(adjust)?;
    let sigma = checked_std(m)?;
    if let BandwidthRule::Factor(f) = rule {
        if !(f.is_finite() && f > 0.0) {
            return Err(StatsError::InvalidBandwidth {
                what: "factor",
                value: f,
            });
        }
    }
    let f = rule_factor(rule, m.neff(), 1).ok_or(StatsError::NeedsSample(rule))? * adjust;
    Ok(Bandwidth1 {
        rule,
        rule_used: rule,
        factor: f,
        h: f * sigma,
    })
}

/// A 2-D bandwidth matrix `H = factor^2 x covariance` from merged moments.
pub fn bandwidth2(
    m: &Moments2,
    rule: BandwidthRule,
    adjust: f64,
) -> Result<Bandwidth2, StatsError> {
    check_adjust(adjust)?;
    check_n(m.n())?;
    if let BandwidthRule::Factor(f) = rule {
        if !(f.is_finite() && f > 0.0) {
            return Err(StatsError::InvalidBandwidth {
                what: "factor",
                value: f,
            });
        }
    }
    let c = m.covariance();
    for (axis, v) in [c[0][0], c[1][1]].into_iter().enumerate() {
        if !(v.is_finite() && v > 0.0) {
            return Err(StatsError::ZeroVariance { axis, variance: v });
        }
    }
    let det = c[0][0] * c[1][1] - c[0][1] * c[0][1];
    // Relative test: the determinant of a rank-one matrix is rounding noise of this size.
    if det.is_nan() || det <= 1e-12 * c[0][0] * c[1][1] {
        return Err(StatsError::SingularCovariance { det });
    }
    let f = rule_factor(rule, m.neff(), 2).ok_or(StatsError::NeedsSample(rule))? * adjust;
    let f2 = f * f;
    Ok(Bandwidth2 {
        rule,
        rule_used: rule,
        factor: f,
        cov: [[f2 * c[0][0], f2 * c[0][1]], [f2 * c[0][1], f2 * c[1][1]]],
    })
}

/// The ISJ bandwidth `h` (data units) of the data binned in `acc`, with `adjust` applied.
///
/// Botev's algorithm on the grid as the unit interval: the cosine coefficients of the binned
/// masses (a DCT-II), then the root `t*` of `t = xi gamma^[7](t)`; `h = sqrt(t*) L` with `L`
/// the grid length. The grid should cover the data with margin and have >= 2^10 nodes.
pub fn isj(acc: &Accumulator1, adjust: f64) -> Result<Bandwidth1, StatsError> {
    check_adjust(adjust)?;
    let sigma = checked_std(acc.moments())?;
    let masses = acc.masses();
    let step = acc.grid().step();
    let h = isj_from_masses(&masses, step, acc.moments().neff())? * adjust;
    Ok(Bandwidth1 {
        rule: BandwidthRule::Isj,
        rule_used: BandwidthRule::Isj,
        factor: h / sigma,
        h,
    })
}

/// ISJ from binned masses on nodes `step` apart (treated as cells of width `step`), for
/// `neff` effective samples. Returns `h` in data units.
pub fn isj_from_masses(masses: &[f64], step: f64, neff: f64) -> Result<f64, StatsError> {
    let m = masses.len();
    let total: f64 = masses.iter().sum();
    if total <= 0.0 {
        return Err(StatsError::Empty);
    }
    let p: Vec<f64> = masses.iter().map(|v| v / total).collect();
    let a = dct2(&p);
    // Botev's a2 = (a_k / 2)^2 with his a_k = 2 sum p_j cos(pi k (2j+1) / 2m), k >= 1.
    let ksq: Vec<f64> = (1..m).map(|k| (k * k) as f64).collect();
    let a2: Vec<f64> = a[1..].iter().map(|c| c * c).collect();
    let n = neff;
    let fp = |t: f64| fixed_point(t, n, &ksq, &a2);
    let t = find_root(fp, n)?;
    Ok(t.sqrt() * step * m as f64)
}

/// `t - xi gamma^[l](t)` with `l = 7` (Botev et al. 2010, eq. (29) and their reference code).
fn fixed_point(t: f64, n: f64, ksq: &[f64], a2: &[f64]) -> f64 {
    use std::f64::consts::PI;
    let l = 7;
    let sum = |s: i32, time: f64| -> f64 {
        ksq.iter()
            .zip(a2)
            .map(|(&i, &a)| i.powi(s) * a * (-i * PI * PI * time).exp())
            .sum::<f64>()
    };
    let mut f = 2.0 * PI.powi(2 * l) * sum(l, t);
    for s in (2..l).rev() {
        let k0: f64 = (1..=2 * s - 1)
            .step_by(2)
            .map(|v| v as f64)
            .product::<f64>()
            / (2.0 * PI).sqrt();
        let c = (1.0 + 0.5f64.powf(s as f64 + 0.5)) / 3.0;
        let time = (2.0 * c * k0 / n / f).powf(2.0 / (3.0 + 2.0 * s as f64));
        f = 2.0 * PI.powi(2 * s) * sum(s, time);
    }
    t - (2.0 * n * PI.sqrt() * f).powf(-0.4)
}

/// The root of the fixed-point function, searched on `[0, tol]` with `tol` doubled until the
/// sign changes (as Botev's reference code), then bisected to full precision.
fn find_root(f: impl Fn(f64) -> f64, n: f64) -> Result<f64, StatsError> {
    let nn = n.clamp(50.0, 1050.0);
    let mut tol = 1e-12 + 0.01 * (nn - 50.0) / 1000.0;
    let mut lo = 0.0;
    let mut flo = f(f64::MIN_POSITIVE);
    loop {
        let fhi = f(tol);
        if flo.is_finite() && fhi.is_finite() && flo < 0.0 && fhi > 0.0 {
            break;
        }
        if fhi.is_finite() && fhi < 0.0 {
            lo = tol;
            flo = fhi;
        }
        if tol >= 0.1 {
            return Err(StatsError::IsjNoRoot { t_max: tol });
        }
        tol = (2.0 * tol).min(0.1);
    }
    // Illinois (modified regula falsi): bracketed like bisection, superlinear like the
    // secant; each evaluation costs six passes over the coefficients.
    let mut hi = tol;
    let mut fhi = f(hi);
    let mut side = 0i32;
    for _ in 0..200 {
        let mut mid = (lo * fhi - hi * flo) / (fhi - flo);
        if !(mid > lo && mid < hi) {
            mid = 0.5 * (lo + hi);
        }
        let v = f(mid);
        if v.is_nan() {
            return Err(StatsError::IsjNoRoot { t_max: tol });
        }
        if v < 0.0 {
            lo = mid;
            flo = v;
            if side == -1 {
                fhi *= 0.5;
            }
            side = -1;
        } else {
            hi = mid;
            fhi = v;
            if side == 1 {
                flo *= 0.5;
            }
            side = 1;
        }
        if hi - lo <= 1e-15 * hi || v == 0.0 {
            break;
        }
    }
    Ok(0.5 * (lo + hi))
}

/// `X_k = sum_j x_j cos(pi k (2 j + 1) / (2 m))`, by one complex FFT of the even/odd
/// reordering (Makhoul 1980).
fn dct2(x: &[f64]) -> Vec<f64> {
    let m = x.len();
    let mut v: Vec<Complex<f64>> = Vec::with_capacity(m);
    v.extend(x.iter().step_by(2).map(|&r| Complex::new(r, 0.0)));
    let odd_start = if m % 2 == 0 { m - 1 } else { m - 2 };
    v.extend((0..m / 2).map(|i| Complex::new(x[odd_start - 2 * i], 0.0)));
    let fft = rustfft::FftPlanner::<f64>::new().plan_fft_forward(m);
    fft.process(&mut v);
    v.iter()
        .enumerate()
        .map(|(k, c)| {
            let w = Complex::from_polar(1.0, -std::f64::consts::PI * k as f64 / (2.0 * m as f64));
            (w * c).re
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dct2_matches_definition() {
        for m in [8usize, 9, 16] {
            let x: Vec<f64> = (0..m).map(|i| ((i * 37) % 11) as f64 - 4.0).collect();
            let y = dct2(&x);
            for (k, yk) in y.iter().enumerate() {
                let d: f64 = x
                    .iter()
                    .enumerate()
                    .map(|(j, xj)| {
                        xj * (std::f64::consts::PI * k as f64 * (2 * j + 1) as f64 / (2 * m) as f64)
                            .cos()
                    })
                    .sum();
                assert!((yk - d).abs() < 1e-10, "m {m} k {k}: {yk} vs {d}");
            }
        }
    }

    #[test]
    fn parses_rules() {
        assert_eq!(
            "Scott".parse::<BandwidthRule>().unwrap(),
            BandwidthRule::Scott
        );
        assert_eq!(
            "0.3".parse::<BandwidthRule>().unwrap(),
            BandwidthRule::Factor(0.3)
        );
        assert!(matches!(
            "-1".parse::<BandwidthRule>(),
            Err(StatsError::InvalidBandwidth { .. })
        ));
        assert!(matches!(
            "nan".parse::<BandwidthRule>(),
            Err(StatsError::InvalidBandwidth { .. })
        ));
        assert!(matches!(
            "wide".parse::<BandwidthRule>(),
            Err(StatsError::UnknownBandwidth(_))
        ));
    }
}
