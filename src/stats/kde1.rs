//! 1-D Gaussian kernel density estimate: the binned grid of an [`Accumulator1`] convolved by
//! FFT with the Gaussian kernel sampled on the grid, cut at 8 standard deviations. For a sample
//! in memory, [`kde1`] picks an internal grid with spacing at most `h / 8` whose every k-th node
//! is a point of the requested output grid, so the output needs no interpolation.
//!
//! The grid of [`kde1`] comes from the bulk of the data, in this order: the bulk's quantiles
//! `q_lo`, `q_hi` (0.1 % and 99.9 % by default), the bandwidth `h`, the output grid
//! `[q_lo - c h, q_hi + c h]` (`c` the cut), and the binning grid, that range widened by
//! another `c h` on each side. A sample left out of the binning lies at least `c h` from every
//! output point; the count and weight left out are reported ([`Kde1::outside`],
//! [`Kde1::outside_fraction`]).
//!
//! Linear binning blurs each sample by a variance of `step^2 / 6` on average; the kernel is
//! narrowed by exactly that, which removes the leading binning error (`O(step^2)` becomes
//! `O(step^4)`).
use super::accum::Accumulator1;
use super::bandwidth::{bandwidth1, isj, robust_silverman1, Bandwidth1, BandwidthRule};
use super::fft::convolve1;
use super::fixed::{validate_samples, validate_weights, Moments1, WEIGHT_ONE};
use super::grid::Grid1;
use super::robust::{quantiles, Q_HI, Q_LO};
use super::StatsError;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Known limits of the data, where the density is reflected (a saturated quantity cannot
/// exceed its bound). The estimate is `f(x) + f(2a - x) + f(2b - x)` inside, zero outside.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Bounds {
    /// Lower limit.
    pub lower: Option<f64>,
    /// Upper limit.
    pub upper: Option<f64>,
}

/// How the 1-D estimate is made.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Kde1Options {
    /// The bandwidth rule.
    pub rule: BandwidthRule,
    /// Multiplier applied to the rule's bandwidth.
    pub adjust: f64,
    /// Reflection limits.
    pub bounds: Bounds,
}

impl Default for Kde1Options {
    fn default() -> Self {
        Kde1Options {
            rule: BandwidthRule::Auto,
            adjust: 1.0,
            bounds: Bounds::default(),
        }
    }
}

/// The output grid of [`kde1`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct GridSpec1 {
    /// Number of output points.
    pub points: usize,
    /// Margin beyond the bulk quantiles, in bandwidths, of the output grid; the binning grid
    /// extends another `cut` bandwidths.
    pub cut: f64,
    /// Fixed output limits instead of the bulk quantiles plus margin.
    pub range: Option<(f64, f64)>,
    /// Probabilities of the bulk quantiles `q_lo`, `q_hi` (0.1 %, 99.9 %).
    pub bulk: (f64, f64),
}

impl Default for GridSpec1 {
    fn default() -> Self {
        GridSpec1 {
            points: 512,
            cut: 5.0,
            range: None,
            bulk: (Q_LO, Q_HI),
        }
    }
}

/// Kernel cut-off in standard deviations.
const KERNEL_CUT: f64 = 8.0;
/// Largest internal grid of the data path.
const MAX_FINE_NODES: usize = 1 << 22;
/// Nodes of the grid on which ISJ is computed (Botev's choice).
const ISJ_NODES: usize = 1 << 14;

/// A 1-D density estimate on its internal grid, with the bandwidth used.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Kde1 {
    fine: Grid1,
    density: Vec<f64>,
    out: Grid1,
    stride: usize,
    offset: usize,
    bandwidth: Bandwidth1,
    n: u64,
    neff: f64,
    bounds: Bounds,
    outside_n: u64,
    outside_fraction: f64,
}

/// The bandwidth of `rule` for binned or in-memory data: `isj` computes ISJ, `iqr` the
/// interquartile range (only called by the robust rules).
fn choose1(
    rule: BandwidthRule,
    adjust: f64,
    moments: &Moments1,
    isj_bw: impl FnOnce() -> Result<Bandwidth1, StatsError>,
    iqr: impl FnOnce() -> Result<f64, StatsError>,
) -> Result<Bandwidth1, StatsError> {
    match rule {
        BandwidthRule::Isj => isj_bw(),
        BandwidthRule::Auto => match isj_bw() {
            Ok(b) => Ok(Bandwidth1 {
                rule: BandwidthRule::Auto,
                ..b
            }),
            Err(StatsError::IsjNoRoot { .. }) => {
                robust_silverman1(moments, iqr()?, BandwidthRule::Auto, adjust)
            }
            Err(e) => Err(e),
        },
        BandwidthRule::RobustSilverman => robust_silverman1(moments, iqr()?, rule, adjust),
        r => bandwidth1(moments, r, adjust),
    }
}

impl Kde1 {
    /// Estimate from an accumulator, the bandwidth chosen from its merged moments (Scott,
    /// Silverman, factor), from its binned grid (ISJ, `auto`) or from the moments' standard
    /// deviation and the binned quartiles (robust Silverman, `auto`'s fallback). Output on the
    /// accumulator's grid (see [`Kde1::set_output`]).
    pub fn from_accumulator(acc: &Accumulator1, opts: &Kde1Options) -> Result<Kde1, StatsError> {
        let bw = choose1(
            opts.rule,
            opts.adjust,
            acc.moments(),
            || isj(acc, opts.adjust),
            || Ok(acc.quantile(0.75)? - acc.quantile(0.25)?),
        )?;
        Self::with_bandwidth(acc, bw, opts.bounds)
    }

    /// Estimate from an accumulator with a given bandwidth. Reflection bounds must be the
    /// grid's limits.
    pub fn with_bandwidth(
        acc: &Accumulator1,
        bw: Bandwidth1,
        bounds: Bounds,
    ) -> Result<Kde1, StatsError> {
        if !(bw.h.is_finite() && bw.h > 0.0) {
            return Err(StatsError::InvalidBandwidth {
                what: "h",
                value: bw.h,
            });
        }
        let g = *acc.grid();
        for (b, edge) in [(bounds.lower, g.lo()), (bounds.upper, g.hi())] {
            if let Some(b) = b {
                if b != edge {
                    return Err(StatsError::InvalidBound {
                        bound: b,
                        reason: format!("reflection needs the bound at the grid edge {edge}"),
                    });
                }
            }
        }
        let total = acc.total_weight() * WEIGHT_ONE;
        if total <= 0.0 {
            return Err(StatsError::Empty);
        }
        let m = g.nodes();
        let d = g.step();
        let s2 = bw.h * bw.h;
        // The binning correction (module docs); skipped when the grid is too coarse for it.
        let s2k = if s2 > 2.0 * d * d / 6.0 {
            s2 - d * d / 6.0
        } else {
            s2
        };
        let r = ((KERNEL_CUT * bw.h / d).ceil() as usize).clamp(1, m);
        let mut k: Vec<f64> = (0..=2 * r)
            .map(|i| {
                let x = (i as f64 - r as f64) * d;
                (-0.5 * x * x / s2k).exp()
            })
            .collect();
        // Normalising the sampled kernel keeps the mass exact even on a coarse grid.
        let ks: f64 = k.iter().sum::<f64>();
        for v in &mut k {
            *v /= ks * total * d;
        }
        let c: Vec<f64> = acc.raw_counts().iter().map(|&v| v as f64).collect();
        let y = convolve1(&c, &k, r);
        let mut dens: Vec<f64> = y[r..r + m].to_vec();
        if bounds.lower.is_some() {
            // f(lo + i d) += f(lo - i d), extended index r - i; the bound node doubles.
            for (i, v) in dens.iter_mut().enumerate().take(r + 1) {
                *v += y[r - i];
            }
        }
        if bounds.upper.is_some() {
            for i in 0..=r.min(m - 1) {
                dens[m - 1 - i] += y[r + m - 1 + i];
            }
        }
        for v in &mut dens {
            *v = v.max(0.0);
        }
        let (below, above) = acc.outside_weight();
        Ok(Kde1 {
            fine: g,
            density: dens,
            out: g,
            stride: 1,
            offset: 0,
            bandwidth: bw,
            n: acc.n(),
            neff: acc.moments().neff(),
            bounds,
            outside_n: acc.outside_n(),
            outside_fraction: (below + above) / acc.total_weight(),
        })
    }

    /// Report the density on `out`, a grid whose nodes are nodes of the internal grid (a
    /// sub-range of it, possibly coarser by an integer stride).
    pub fn set_output(&mut self, out: Grid1) -> Result<(), StatsError> {
        let Some((offset, stride)) = self.fine.subgrid(&out) else {
            return Err(StatsError::GridMismatch {
                left: self.fine.describe(),
                right: out.describe(),
            });
        };
        self.out = out;
        self.offset = offset;
        self.stride = stride;
        Ok(())
    }

    /// Number of samples left out of the binning grid (beyond the output range by at least
    /// `cut` bandwidths for [`kde1`]).
    pub fn outside(&self) -> u64 {
        self.outside_n
    }

    /// Their share of the total weight.
    pub fn outside_fraction(&self) -> f64 {
        self.outside_fraction
    }

    /// The bandwidth used.
    pub fn bandwidth(&self) -> &Bandwidth1 {
        &self.bandwidth
    }

    /// Number of samples.
    pub fn n(&self) -> u64 {
        self.n
    }

    /// Effective sample size used by the rules.
    pub fn neff(&self) -> f64 {
        self.neff
    }

    /// The output grid (the requested one for [`kde1`], the accumulator's otherwise).
    pub fn grid(&self) -> &Grid1 {
        &self.out
    }

    /// The density at the output grid's points.
    pub fn values(&self) -> Vec<f64> {
        self.density[self.offset..]
            .iter()
            .step_by(self.stride)
            .take(self.out.nodes())
            .copied()
            .collect()
    }

    /// The internal grid and the density on it.
    pub fn fine(&self) -> (&Grid1, &[f64]) {
        (&self.fine, &self.density)
    }

    /// Bandwidth over internal grid spacing; at least 8 for full accuracy.
    pub fn resolution(&self) -> f64 {
        self.bandwidth.h / self.fine.step()
    }

    /// The density at `x`, by cubic (Catmull-Rom) interpolation on the internal grid; zero
    /// outside it.
    pub fn eval(&self, x: f64) -> f64 {
        cubic_at(&self.fine, &self.density, x)
    }

    /// The density on another grid, by [`Kde1::eval`].
    pub fn resample(&self, g: &Grid1) -> Vec<f64> {
        (0..g.nodes()).map(|i| self.eval(g.x(i))).collect()
    }

    /// Probability mass in `[a, b]` (trapezoid rule on the internal grid).
    pub fn mass(&self, a: f64, b: f64) -> f64 {
        let g = &self.fine;
        let (a, b) = (a.max(g.lo()), b.min(g.hi()));
        if a >= b {
            return 0.0;
        }
        let d = g.step();
        let ia = ((a - g.lo()) / d).ceil() as usize;
        let ib = (((b - g.lo()) / d).floor() as usize).min(g.nodes() - 1);
        if ia > ib {
            return 0.5 * (self.eval(a) + self.eval(b)) * (b - a);
        }
        let mut s = 0.0;
        for i in ia..ib {
            s += 0.5 * (self.density[i] + self.density[i + 1]) * d;
        }
        s += 0.5 * (self.eval(a) + self.density[ia]) * (g.x(ia) - a);
        s += 0.5 * (self.eval(b) + self.density[ib]) * (b - g.x(ib));
        s
    }

    /// The reflection bounds used.
    pub fn bounds(&self) -> Bounds {
        self.bounds
    }
}

pub(crate) fn cubic_at(g: &Grid1, v: &[f64], x: f64) -> f64 {
    if !(x >= g.lo() && x <= g.hi()) {
        return 0.0;
    }
    let t = (x - g.lo()) / g.step();
    let m = v.len();
    let i = (t as usize).min(m - 2);
    let f = t - i as f64;
    let at = |k: isize| v[k.clamp(0, m as isize - 1) as usize];
    let (p0, p1, p2, p3) = (
        at(i as isize - 1),
        at(i as isize),
        at(i as isize + 1),
        at(i as isize + 2),
    );
    let r = p1
        + 0.5
            * f
            * (p2 - p0
                + f * (2.0 * p0 - 5.0 * p1 + 4.0 * p2 - p3 + f * (3.0 * (p1 - p2) + p3 - p0)));
    r.max(0.0)
}

/// The fixed-point reference (centre, scale) from a pilot, the first 4096 samples: every
/// caller computes the same one, and in-range terms keep full precision.
pub(crate) fn pilot_reference(xs: &[f64]) -> (f64, f64) {
    let p = &xs[..xs.len().min(4096)];
    let (a, b) = p
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        });
    let c = 0.5 * (a + b);
    let s = 0.5 * (b - a);
    if s.is_finite() && s > 0.0 {
        (c, s)
    } else if c.is_finite() && c != 0.0 {
        (c, c.abs())
    } else {
        (0.0, 1.0)
    }
}

/// Minimum, maximum and whether all values are finite, in a loop the compiler vectorises
/// (`f64::min` carries NaN rules that keep it scalar; NaN is caught by the finiteness flag).
pub(crate) fn range_of(xs: &[f64]) -> (f64, f64, bool) {
    let (mut lo, mut hi, mut finite) = (f64::INFINITY, f64::NEG_INFINITY, true);
    for &x in xs {
        lo = if x < lo { x } else { lo };
        hi = if x > hi { x } else { hi };
        finite &= x.abs() < f64::INFINITY;
    }
    (lo, hi, finite)
}

/// Chunk length of the data-path scans.
const SCAN: usize = 1 << 16;

/// One parallel pass over the sample: minimum, maximum, rejection of non-finite values, and
/// the moments.
pub(crate) fn scan1(xs: &[f64], ws: Option<&[f64]>) -> Result<(f64, f64, Moments1), StatsError> {
    let (c, s) = pilot_reference(xs);
    let parts: Vec<(f64, f64, bool, Moments1)> = xs
        .par_chunks(SCAN)
        .enumerate()
        .map(|(k, ch)| {
            let (lo, hi, ok) = range_of(ch);
            let mut m = Moments1::new(c, s);
            m.add_slice(ch, ws.map(|w| &w[k * SCAN..k * SCAN + ch.len()]));
            (lo, hi, ok, m)
        })
        .collect();
    if parts.iter().any(|p| !p.2) {
        validate_samples(xs)?;
    }
    let mut m = Moments1::new(c, s);
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for p in &parts {
        lo = lo.min(p.0);
        hi = hi.max(p.1);
        m.merge(&p.3)?;
    }
    Ok((lo, hi, m))
}

/// A 1-D estimate of a sample in memory: moments and bulk quantiles, the bandwidth, then the
/// output grid (`[q_lo - cut h, q_hi + cut h]`, or `spec.range`, clipped to the bounds) and
/// the binning grid (`cut h` wider on each unbounded side, `k` times finer than the output
/// grid, spacing <= h / 8), binning and convolution.
pub fn kde1(
    xs: &[f64],
    ws: Option<&[f64]>,
    opts: &Kde1Options,
    spec: &GridSpec1,
) -> Result<Kde1, StatsError> {
    validate_samples(xs)?;
    if let Some(ws) = ws {
        if ws.len() != xs.len() {
            return Err(StatsError::LengthMismatch {
                left: xs.len(),
                right: ws.len(),
            });
        }
        validate_weights(ws)?;
    }
    if xs.len() < 2 {
        return Err(StatsError::TooFewSamples {
            n: xs.len() as u64,
            needed: 2,
        });
    }
    if !(spec.cut.is_finite() && spec.cut >= 0.0) {
        return Err(StatsError::InvalidBandwidth {
            what: "cut",
            value: spec.cut,
        });
    }
    let (lo, hi, moments) = scan1(xs, ws)?;
    if moments.sum_weights() <= 0.0 {
        return Err(StatsError::Empty);
    }
    if lo == hi {
        return Err(StatsError::ZeroVariance {
            axis: 0,
            variance: 0.0,
        });
    }
    if let Some(l) = opts.bounds.lower.filter(|&l| lo < l) {
        return Err(StatsError::InvalidBound {
            bound: l,
            reason: format!("a sample ({lo}) lies below it"),
        });
    }
    if let Some(u) = opts.bounds.upper.filter(|&u| hi > u) {
        return Err(StatsError::InvalidBound {
            bound: u,
            reason: format!("a sample ({hi}) lies above it"),
        });
    }
    let q = quantiles(xs, ws, &[spec.bulk.0, 0.25, 0.75, spec.bulk.1])?;
    let (q_lo, q_hi, iqr) = (q[0], q[3], q[2] - q[1]);
    let bw = choose1(
        opts.rule,
        opts.adjust,
        &moments,
        || {
            // Botev's grid, the data range plus a tenth on each side, but no wider than the
            // bulk plus its half-width (or ten robust bandwidths): far outliers would
            // otherwise leave the bulk a few nodes of the 2^14.
            let h0 = robust_silverman1(&moments, iqr, BandwidthRule::RobustSilverman, 1.0)?.h;
            let w = (0.5 * (q_hi - q_lo)).max(10.0 * h0);
            let r = hi - lo;
            let g = Grid1::new(
                (lo - r / 10.0).max(q_lo - w),
                (hi + r / 10.0).min(q_hi + w),
                ISJ_NODES,
            )?;
            let mut acc = Accumulator1::new(g);
            acc.par_bin_with_moments(xs, ws, moments.clone())?;
            isj(&acc, opts.adjust)
        },
        || Ok(iqr),
    )?;
    let h = bw.h;
    let c = spec.cut;
    let (mut a, mut b) = spec.range.unwrap_or((q_lo - c * h, q_hi + c * h));
    let (mut clip_lo, mut clip_hi) = (false, false);
    if let Some(l) = opts.bounds.lower.filter(|&l| a <= l) {
        a = l;
        clip_lo = true;
    }
    if let Some(u) = opts.bounds.upper.filter(|&u| b >= u) {
        b = u;
        clip_hi = true;
    }
    let out = Grid1::new(a, b, spec.points)?;
    let mut k = ((8.0 * out.step() / h).ceil() as usize).max(1);
    k = k.min(((MAX_FINE_NODES - 1) / (spec.points - 1)).max(1));
    // The binning margin in internal nodes, for `k` (zero on a side clipped to a bound).
    let margin = |k: usize, clipped: bool| -> usize {
        if clipped {
            0
        } else {
            ((c * h * k as f64 / out.step()).ceil() as usize).min(MAX_FINE_NODES)
        }
    };
    let nodes = |k: usize| (spec.points - 1) * k + 1 + margin(k, clip_lo) + margin(k, clip_hi);
    while k > 1 && nodes(k) > MAX_FINE_NODES {
        k -= 1;
    }
    let (e_lo, e_hi) = (margin(k, clip_lo), margin(k, clip_hi));
    let room = MAX_FINE_NODES.saturating_sub((spec.points - 1) * k + 1) / 2;
    let (e_lo, e_hi) = (e_lo.min(room), e_hi.min(room));
    let d = out.step() / k as f64;
    let fine = Grid1::new(
        a - e_lo as f64 * d,
        b + e_hi as f64 * d,
        (spec.points - 1) * k + 1 + e_lo + e_hi,
    )?;
    let mut acc = Accumulator1::new(fine);
    acc.par_bin_with_moments(xs, ws, moments)?;
    let bounds = Bounds {
        lower: opts.bounds.lower.filter(|&l| l == fine.lo()),
        upper: opts.bounds.upper.filter(|&u| u == fine.hi()),
    };
    let mut kde = Kde1::with_bandwidth(&acc, bw, bounds)?;
    kde.out = out;
    kde.stride = k;
    kde.offset = e_lo;
    Ok(kde)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reflection_keeps_mass_inside() {
        let xs: Vec<f64> = (0..2000).map(|i| (i as f64 / 2000.0).powi(2)).collect();
        let opts = Kde1Options {
            bounds: Bounds {
                lower: Some(0.0),
                upper: None,
            },
            ..Default::default()
        };
        let k = kde1(&xs, None, &opts, &GridSpec1::default()).unwrap();
        assert_eq!(k.grid().lo(), 0.0);
        let m = k.mass(0.0, k.grid().hi());
        assert!((m - 1.0).abs() < 1e-6, "{m}");
        // Without reflection a third of the kernel mass of the points near 0 would be lost.
        assert!(k.eval(0.0) > k.eval(0.2));
    }

    #[test]
    fn sample_beyond_bound_is_rejected() {
        let opts = Kde1Options {
            bounds: Bounds {
                lower: Some(0.0),
                upper: None,
            },
            ..Default::default()
        };
        let r = kde1(&[-0.1, 0.5, 1.0], None, &opts, &GridSpec1::default());
        assert!(matches!(r, Err(StatsError::InvalidBound { .. })));
    }
}
