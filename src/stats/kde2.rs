//! 2-D Gaussian kernel density estimate with a full bandwidth matrix `H`: the bilinearly
//! binned grid of an [`Accumulator2`] convolved by FFT with the correlated Gaussian sampled on
//! the grid (cut at 8 standard deviations per axis). [`kde2`] bins a sample in memory on a grid
//! 2 to 4 times finer than the output grid, aligned so that output points are internal nodes.
//! As in 1-D, the kernel is narrowed by the binning blur (`step^2 / 6` per axis).
//!
//! The grid of [`kde2`] comes from the bulk, per axis as in 1-D: the quantiles `q_lo`, `q_hi`
//! (0.1 %, 99.9 %), the bandwidth, the output grid `[q_lo - c h, q_hi + c h]` (`h` the
//! kernel standard deviation along the axis, `c` the cut), the binning grid `c h` wider.
//!
//! Also: probability mass in a box or quadrant, and highest-density regions (the level that
//! holds a given mass, the area of that region per quadrant, and whether the region is
//! resolved by the grid: [`HdrRegion`]).
use super::accum::Accumulator2;
use super::bandwidth::{bandwidth2, robust_bandwidth2, Bandwidth2, BandwidthRule, RobustScatter};
use super::fft::convolve2;
use super::fixed::validate_samples;
use super::fixed::{validate_weights, Moments2, WEIGHT_ONE};
use super::grid::{Grid1, Grid2};
use super::kde1::{cubic_at, pilot_reference, range_of, Bounds};
use super::robust::{quantiles, robust_scatter, Q_HI, Q_LO};
use super::StatsError;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// How the 2-D estimate is made.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Kde2Options {
    /// The bandwidth rule (not ISJ).
    pub rule: BandwidthRule,
    /// Multiplier applied to the factor.
    pub adjust: f64,
    /// Reflection limits for x and y.
    pub bounds: [Bounds; 2],
}

impl Default for Kde2Options {
    fn default() -> Self {
        Kde2Options {
            rule: BandwidthRule::Auto,
            adjust: 1.0,
            bounds: [Bounds::default(); 2],
        }
    }
}

/// The output grid of [`kde2`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct GridSpec2 {
    /// Points per axis (`points x points` output).
    pub points: usize,
    /// Margin beyond the bulk quantiles, in kernel standard deviations per axis, of the
    /// output grid; the binning grid extends another `cut` of them.
    pub cut: f64,
    /// Fixed output limits `[(x0, x1), (y0, y1)]` instead of the bulk plus margin.
    pub range: Option<[(f64, f64); 2]>,
    /// Probabilities of the bulk quantiles `q_lo`, `q_hi` per axis (0.1 %, 99.9 %).
    pub bulk: (f64, f64),
}

impl Default for GridSpec2 {
    fn default() -> Self {
        GridSpec2 {
            points: 256,
            cut: 5.0,
            range: None,
            bulk: (Q_LO, Q_HI),
        }
    }
}

/// The 95 % (or other) highest-density region of a [`Kde2`] on its output box, and whether
/// the grid resolves it.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct HdrRegion {
    /// The mass asked for.
    pub mass: f64,
    /// The density level: the region is `{f >= level}`.
    pub level: f64,
    /// The mass the grid holds in all (the level cannot hold more).
    pub grid_mass: f64,
    /// Area of the region inside the output box, per quadrant (order as
    /// [`Kde2::quadrant_masses`]).
    pub area_quadrants: [f64; 4],
    /// Internal-grid nodes of the output box in the region.
    pub cells: usize,
    /// The region's area over the output box's area.
    pub box_fraction: f64,
    /// A node on the output box's edge, or beyond it, lies in the region.
    pub touches_edge: bool,
}

/// Fewest internal-grid nodes a resolved region covers.
pub const HDR_MIN_CELLS: usize = 64;
/// Largest share of the output box a resolved region covers.
pub const HDR_MAX_BOX_FRACTION: f64 = 0.9;

impl HdrRegion {
    /// `None` when resolved: the grid holds the mass, the boundary stays inside the output
    /// box (no edge node in the region), and the region covers at least [`HDR_MIN_CELLS`]
    /// nodes and at most [`HDR_MAX_BOX_FRACTION`] of the box. Otherwise the reason.
    pub fn unresolved_reason(&self) -> Option<String> {
        if self.grid_mass < self.mass {
            Some(format!(
                "the grid holds {:.4} of the mass, less than the region's {}",
                self.grid_mass, self.mass
            ))
        } else if self.touches_edge {
            Some("the region reaches the edge of the grid".into())
        } else if self.cells < HDR_MIN_CELLS {
            Some(format!(
                "the region covers {} grid nodes (fewer than {HDR_MIN_CELLS})",
                self.cells
            ))
        } else if self.box_fraction > HDR_MAX_BOX_FRACTION {
            Some(format!(
                "the region covers {:.1} % of the grid box (more than {} %)",
                100.0 * self.box_fraction,
                100.0 * HDR_MAX_BOX_FRACTION
            ))
        } else {
            None
        }
    }

    /// Resolved (see [`HdrRegion::unresolved_reason`]).
    pub fn resolved(&self) -> bool {
        self.unresolved_reason().is_none()
    }
}

/// The bandwidth of `rule` in 2-D; `scatter` gives the robust scatter (only called by the
/// robust rules).
fn choose2(
    rule: BandwidthRule,
    adjust: f64,
    m: &Moments2,
    scatter: impl FnOnce([f64; 2]) -> Result<RobustScatter, StatsError>,
) -> Result<Bandwidth2, StatsError> {
    match rule {
        BandwidthRule::Isj => Err(StatsError::IsjIn2d),
        BandwidthRule::Auto | BandwidthRule::RobustSilverman => {
            let c = m.covariance();
            for (axis, v) in [c[0][0], c[1][1]].into_iter().enumerate() {
                if !(v.is_finite() && v > 0.0) {
                    return Err(StatsError::ZeroVariance { axis, variance: v });
                }
            }
            let sc = scatter([c[0][0].sqrt(), c[1][1].sqrt()])?;
            robust_bandwidth2(m, &sc, rule, adjust)
        }
        r => bandwidth2(m, r, adjust),
    }
}

const KERNEL_CUT: f64 = 8.0;
/// Largest internal grid per axis of the data path (4.2e6 cells, 34 MB of counts).
const MAX_FINE_2D: usize = 2049;

/// A 2-D density estimate on its internal grid, with the bandwidth used.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Kde2 {
    fine: Grid2,
    density: Vec<f64>,
    out: Grid2,
    stride: [usize; 2],
    offset: [usize; 2],
    bandwidth: Bandwidth2,
    n: u64,
    neff: f64,
    outside_n: u64,
    outside_fraction: f64,
}

impl Kde2 {
    /// Estimate from an accumulator, `H` from its merged moments (Scott, Silverman, factor)
    /// or, for the robust rules, from the moments' standard deviations and the quantiles of
    /// the binned nodes (each node's weight at its position); output on its grid (see
    /// [`Kde2::set_output`]).
    pub fn from_accumulator(acc: &Accumulator2, opts: &Kde2Options) -> Result<Kde2, StatsError> {
        let bw = choose2(opts.rule, opts.adjust, acc.moments(), |sigma| {
            let g = acc.grid();
            let my = g.y.nodes();
            let (mut xs, mut ys, mut ws) = (Vec::new(), Vec::new(), Vec::new());
            for (k, &c) in acc.raw_counts().iter().enumerate() {
                if c > 0 {
                    xs.push(g.x.x(k / my));
                    ys.push(g.y.x(k % my));
                    ws.push(c as f64);
                }
            }
            if ws.is_empty() {
                return Err(StatsError::Empty);
            }
            robust_scatter(&xs, &ys, Some(&ws), sigma)
        })?;
        Self::with_bandwidth(acc, bw, opts.bounds)
    }

    /// Estimate from an accumulator with a given bandwidth matrix. Reflection bounds must be
    /// the grid's limits.
    pub fn with_bandwidth(
        acc: &Accumulator2,
        bw: Bandwidth2,
        bounds: [Bounds; 2],
    ) -> Result<Kde2, StatsError> {
        let h = bw.cov;
        let det = h[0][0] * h[1][1] - h[0][1] * h[1][0];
        if !(h[0][0] > 0.0 && h[1][1] > 0.0 && det > 0.0 && det.is_finite()) {
            return Err(StatsError::SingularCovariance { det });
        }
        let g = *acc.grid();
        for (axis, gg) in [g.x, g.y].iter().enumerate() {
            for (b, edge) in [(bounds[axis].lower, gg.lo()), (bounds[axis].upper, gg.hi())] {
                if let Some(b) = b.filter(|&b| b != edge) {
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
        let (mx, my) = (g.x.nodes(), g.y.nodes());
        let (dx, dy) = (g.x.step(), g.y.step());
        // Binning correction (module docs), when the corrected matrix stays well inside H.
        let (cx, cy) = (dx * dx / 6.0, dy * dy / 6.0);
        let s = if h[0][0] > 2.0 * cx && h[1][1] > 2.0 * cy {
            let s = [[h[0][0] - cx, h[0][1]], [h[1][0], h[1][1] - cy]];
            let d = s[0][0] * s[1][1] - s[0][1] * s[1][0];
            if d > 0.5 * det {
                s
            } else {
                h
            }
        } else {
            h
        };
        let sd = s[0][0] * s[1][1] - s[0][1] * s[1][0];
        let (ia, ib, ic) = (s[1][1] / sd, -s[0][1] / sd, s[0][0] / sd);
        let rx = ((KERNEL_CUT * h[0][0].sqrt() / dx).ceil() as usize).clamp(1, mx);
        let ry = ((KERNEL_CUT * h[1][1].sqrt() / dy).ceil() as usize).clamp(1, my);
        let ky = 2 * ry + 1;
        let mut k = vec![0.0; (2 * rx + 1) * ky];
        k.par_chunks_mut(ky).enumerate().for_each(|(p, row)| {
            let u = (p as f64 - rx as f64) * dx;
            for (q, v) in row.iter_mut().enumerate() {
                let w = (q as f64 - ry as f64) * dy;
                *v = (-0.5 * (ia * u * u + 2.0 * ib * u * w + ic * w * w)).exp();
            }
        });
        let ks: f64 = k.iter().sum();
        let norm = 1.0 / (ks * total * dx * dy);
        let c: Vec<f64> = acc
            .raw_counts()
            .par_iter()
            .map(|&v| v as f64 * norm)
            .collect();
        let mut y = convolve2(&c, mx, my, &k, rx, ry);
        let oy = my + 2 * ry;
        // Fold the reflections: x first over every extended row, then y.
        // The bound row doubles (i = 0): f(a) + f(2a - a).
        if bounds[0].lower.is_some() {
            for i in 0..=rx.min(mx - 1) {
                for q in 0..oy {
                    let v = y[(rx - i) * oy + q];
                    y[(rx + i) * oy + q] += v;
                }
            }
        }
        if bounds[0].upper.is_some() {
            for i in 0..=rx.min(mx - 1) {
                for q in 0..oy {
                    let v = y[(rx + mx - 1 + i) * oy + q];
                    y[(rx + mx - 1 - i) * oy + q] += v;
                }
            }
        }
        let mut dens = vec![0.0; mx * my];
        dens.par_chunks_mut(my).enumerate().for_each(|(i, row)| {
            let src = &y[(rx + i) * oy..(rx + i + 1) * oy];
            for (j, v) in row.iter_mut().enumerate() {
                let mut d = src[ry + j];
                if bounds[1].lower.is_some() && j <= ry {
                    d += src[ry - j];
                }
                if bounds[1].upper.is_some() && my - 1 - j <= ry {
                    d += src[ry + my - 1 + (my - 1 - j)];
                }
                *v = d.max(0.0);
            }
        });
        Ok(Kde2 {
            fine: g,
            density: dens,
            out: g,
            stride: [1, 1],
            offset: [0, 0],
            bandwidth: bw,
            n: acc.n(),
            neff: acc.moments().neff(),
            outside_n: acc.outside_n(),
            outside_fraction: acc.outside_weight() / acc.total_weight(),
        })
    }

    /// Report the density on `out`, whose nodes are nodes of the internal grid (a sub-box,
    /// possibly coarser by integer strides); the highest-density region is judged on it.
    pub fn set_output(&mut self, out: Grid2) -> Result<(), StatsError> {
        let mut off = [0; 2];
        let mut st = [1; 2];
        for (axis, (f, o)) in [(self.fine.x, out.x), (self.fine.y, out.y)]
            .into_iter()
            .enumerate()
        {
            let Some((a, s)) = f.subgrid(&o) else {
                return Err(StatsError::GridMismatch {
                    left: self.fine.describe(),
                    right: out.describe(),
                });
            };
            off[axis] = a;
            st[axis] = s;
        }
        self.out = out;
        self.offset = off;
        self.stride = st;
        Ok(())
    }

    /// Number of samples left out of the binning grid.
    pub fn outside(&self) -> u64 {
        self.outside_n
    }

    /// Their share of the total weight.
    pub fn outside_fraction(&self) -> f64 {
        self.outside_fraction
    }

    /// The highest-density region holding probability `p` (level from every internal node,
    /// the margin beyond the output box included), its area per quadrant about `(cx, cy)`
    /// inside the output box, and what [`HdrRegion::resolved`] needs.
    pub fn hdr_region(&self, p: f64, cx: f64, cy: f64) -> Result<HdrRegion, StatsError> {
        if !(0.0..=1.0).contains(&p) {
            return Err(StatsError::InvalidProbability(p));
        }
        let g = &self.fine;
        let ax = overlaps(&g.x, f64::NEG_INFINITY, f64::INFINITY);
        let ay = overlaps(&g.y, f64::NEG_INFINITY, f64::INFINITY);
        let my = g.y.nodes();
        let mut cells: Vec<(f64, f64)> = self
            .density
            .iter()
            .enumerate()
            .map(|(k, &d)| (d, d * ax[k / my] * ay[k % my]))
            .collect();
        cells.par_sort_unstable_by(|a, b| b.0.total_cmp(&a.0));
        let grid_mass: f64 = cells.iter().map(|c| c.1).sum();
        let mut acc = 0.0;
        let mut level = cells.last().map_or(0.0, |c| c.0);
        for c in &cells {
            acc += c.1;
            if acc >= p {
                level = c.0;
                break;
            }
        }
        let o = &self.out;
        let (x0, x1, y0, y1) = (o.x.lo(), o.x.hi(), o.y.lo(), o.y.hi());
        let boxes = [
            (cx.max(x0), x1, cy.max(y0), y1),
            (x0, cx.min(x1), cy.max(y0), y1),
            (x0, cx.min(x1), y0, cy.min(y1)),
            (cx.max(x0), x1, y0, cy.min(y1)),
        ];
        let mut area = self.area_above(level, boxes);
        for a in &mut area {
            *a = a.max(0.0);
        }
        // Nodes of the output box (internal indices), and the region's nodes on its edge or
        // beyond.
        let ix = (
            self.offset[0],
            self.offset[0] + (o.x.nodes() - 1) * self.stride[0],
        );
        let iy = (
            self.offset[1],
            self.offset[1] + (o.y.nodes() - 1) * self.stride[1],
        );
        let mut inside = 0usize;
        let mut edge = false;
        for (k, &d) in self.density.iter().enumerate() {
            if d < level {
                continue;
            }
            let (i, j) = (k / my, k % my);
            if i > ix.0 && i < ix.1 && j > iy.0 && j < iy.1 {
                inside += 1;
            } else {
                edge = true;
                if (ix.0..=ix.1).contains(&i) && (iy.0..=iy.1).contains(&j) {
                    inside += 1;
                }
            }
        }
        let box_area = (x1 - x0) * (y1 - y0);
        Ok(HdrRegion {
            mass: p,
            level,
            grid_mass,
            area_quadrants: area,
            cells: inside,
            box_fraction: area.iter().sum::<f64>() / box_area,
            touches_edge: edge,
        })
    }

    /// The bandwidth used.
    pub fn bandwidth(&self) -> &Bandwidth2 {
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

    /// The output grid.
    pub fn grid(&self) -> &Grid2 {
        &self.out
    }

    /// The density at the output grid's points, row-major (x slow).
    pub fn values(&self) -> Vec<f64> {
        let my = self.fine.y.nodes();
        let mut v = Vec::with_capacity(self.out.len());
        for a in 0..self.out.x.nodes() {
            let i = self.offset[0] + a * self.stride[0];
            for b in 0..self.out.y.nodes() {
                let j = self.offset[1] + b * self.stride[1];
                v.push(self.density[i * my + j]);
            }
        }
        v
    }

    /// The internal grid and the density on it.
    pub fn fine(&self) -> (&Grid2, &[f64]) {
        (&self.fine, &self.density)
    }

    /// The density at `(x, y)` by bicubic (Catmull-Rom) interpolation; zero off the grid.
    pub fn eval(&self, x: f64, y: f64) -> f64 {
        let g = &self.fine;
        if !(x >= g.x.lo() && x <= g.x.hi() && y >= g.y.lo() && y <= g.y.hi()) {
            return 0.0;
        }
        let mx = g.x.nodes();
        let my = g.y.nodes();
        let t = (x - g.x.lo()) / g.x.step();
        let i = (t as usize).min(mx - 2) as isize;
        let mut col = [0.0; 4];
        for (c, di) in col.iter_mut().zip(-1..=2isize) {
            let ii = (i + di).clamp(0, mx as isize - 1) as usize;
            *c = cubic_at(&g.y, &self.density[ii * my..(ii + 1) * my], y);
        }
        let f = t - i as f64;
        let (p0, p1, p2, p3) = (col[0], col[1], col[2], col[3]);
        let r = p1
            + 0.5
                * f
                * (p2 - p0
                    + f * (2.0 * p0 - 5.0 * p1 + 4.0 * p2 - p3 + f * (3.0 * (p1 - p2) + p3 - p0)));
        r.max(0.0)
    }

    /// Node weights for integration: the node's density times the area of its cell
    /// (`x_i -+ dx/2`, `y_j -+ dy/2`) intersected with the box and the grid.
    fn integrate(&self, x0: f64, x1: f64, y0: f64, y1: f64) -> f64 {
        let g = &self.fine;
        let my = g.y.nodes();
        let ox = overlaps(&g.x, x0, x1);
        let oy = overlaps(&g.y, y0, y1);
        ox.par_iter()
            .enumerate()
            .filter(|(_, a)| **a > 0.0)
            .map(|(i, a)| {
                let row = &self.density[i * my..(i + 1) * my];
                row.iter()
                    .zip(&oy)
                    .filter(|(_, b)| **b > 0.0)
                    .map(|(d, b)| d * b)
                    .sum::<f64>()
                    * a
            })
            .sum()
    }

    /// Probability mass in the box `[x0, x1] x [y0, y1]`.
    pub fn mass_in_box(&self, x0: f64, x1: f64, y0: f64, y1: f64) -> f64 {
        self.integrate(x0, x1, y0, y1)
    }

    /// Masses of the four quadrants about `(cx, cy)`, counter-clockwise from `x > cx, y > cy`:
    /// `[++, -+, --, +-]`.
    pub fn quadrant_masses(&self, cx: f64, cy: f64) -> [f64; 4] {
        let inf = f64::INFINITY;
        [
            self.mass_in_box(cx, inf, cy, inf),
            self.mass_in_box(-inf, cx, cy, inf),
            self.mass_in_box(-inf, cx, -inf, cy),
            self.mass_in_box(cx, inf, -inf, cy),
        ]
    }

    /// The highest-density level `lambda` such that the region `{f >= lambda}` holds
    /// probability `p`.
    pub fn hdr_level(&self, p: f64) -> Result<f64, StatsError> {
        if !(0.0..=1.0).contains(&p) {
            return Err(StatsError::InvalidProbability(p));
        }
        let g = &self.fine;
        let ax = overlaps(&g.x, f64::NEG_INFINITY, f64::INFINITY);
        let ay = overlaps(&g.y, f64::NEG_INFINITY, f64::INFINITY);
        let my = g.y.nodes();
        let mut cells: Vec<(f64, f64)> = self
            .density
            .iter()
            .enumerate()
            .map(|(k, &d)| (d, d * ax[k / my] * ay[k % my]))
            .collect();
        cells.par_sort_unstable_by(|a, b| b.0.total_cmp(&a.0));
        let mut acc = 0.0;
        for w in cells.windows(2) {
            acc += w[0].1;
            if acc >= p {
                return Ok(w[0].0);
            }
        }
        Ok(cells.last().map_or(0.0, |c| c.0))
    }

    /// The area of the highest-density region holding probability `p`, per quadrant about
    /// `(cx, cy)` (order as [`Kde2::quadrant_masses`]), and the level.
    pub fn hdr_area_by_quadrant(
        &self,
        p: f64,
        cx: f64,
        cy: f64,
    ) -> Result<([f64; 4], f64), StatsError> {
        let level = self.hdr_level(p)?;
        let inf = f64::INFINITY;
        let boxes = [
            (cx, inf, cy, inf),
            (-inf, cx, cy, inf),
            (-inf, cx, -inf, cy),
            (cx, inf, -inf, cy),
        ];
        Ok((self.area_above(level, boxes), level))
    }

    /// The area where the density is at or above `level` inside each box `(x0, x1, y0, y1)`
    /// (each node's cell clipped to the box).
    fn area_above(&self, level: f64, boxes: [(f64, f64, f64, f64); 4]) -> [f64; 4] {
        let g = &self.fine;
        let my = g.y.nodes();
        boxes.map(|(x0, x1, y0, y1)| {
            let ox = overlaps(&g.x, x0, x1);
            let oy = overlaps(&g.y, y0, y1);
            ox.iter()
                .enumerate()
                .filter(|(_, a)| **a > 0.0)
                .map(|(i, a)| {
                    self.density[i * my..(i + 1) * my]
                        .iter()
                        .zip(&oy)
                        .filter(|(d, _)| **d >= level)
                        .map(|(_, b)| b)
                        .sum::<f64>()
                        * a
                })
                .sum()
        })
    }
}

/// Length of each node's cell (`x_i -+ step/2`, clipped to the grid) inside `[a, b]`.
fn overlaps(g: &Grid1, a: f64, b: f64) -> Vec<f64> {
    let d = g.step();
    (0..g.nodes())
        .map(|i| {
            let c = g.x(i);
            let l = (c - 0.5 * d).max(g.lo()).max(a);
            let r = (c + 0.5 * d).min(g.hi()).min(b);
            (r - l).max(0.0)
        })
        .collect()
}

type Scan2 = ([(f64, f64); 2], Moments2);

/// One parallel pass: per-axis ranges, rejection of non-finite values, moments.
fn scan2(xs: &[f64], ys: &[f64], ws: Option<&[f64]>) -> Result<Scan2, StatsError> {
    const CH: usize = 1 << 16;
    let (cx, sx) = pilot_reference(xs);
    let (cy, sy) = pilot_reference(ys);
    let fold = range_of;
    let parts: Vec<_> = xs
        .par_chunks(CH)
        .zip(ys.par_chunks(CH))
        .enumerate()
        .map(|(k, (a, b))| {
            let mut m = Moments2::new([cx, cy], [sx, sy]);
            m.add_slice(a, b, ws.map(|w| &w[k * CH..k * CH + a.len()]));
            (fold(a), fold(b), m)
        })
        .collect();
    if parts.iter().any(|p| !(p.0 .2 && p.1 .2)) {
        validate_samples(xs)?;
        validate_samples(ys)?;
    }
    let mut m = Moments2::new([cx, cy], [sx, sy]);
    let mut r = [(f64::INFINITY, f64::NEG_INFINITY); 2];
    for (px, py, pm) in &parts {
        r[0] = (r[0].0.min(px.0), r[0].1.max(px.1));
        r[1] = (r[1].0.min(py.0), r[1].1.max(py.1));
        m.merge(pm)?;
    }
    Ok((r, m))
}

/// A 2-D estimate of a sample in memory: moments and per-axis bulk quantiles, `H`, the output
/// grid (`[q_lo - cut h, q_hi + cut h]` per axis, or `spec.range`, clipped to the bounds), the
/// binning grid (`cut h` wider on each unbounded side, 2 to 4 times finer), binning and
/// convolution.
pub fn kde2(
    xs: &[f64],
    ys: &[f64],
    ws: Option<&[f64]>,
    opts: &Kde2Options,
    spec: &GridSpec2,
) -> Result<Kde2, StatsError> {
    if xs.len() != ys.len() {
        return Err(StatsError::LengthMismatch {
            left: xs.len(),
            right: ys.len(),
        });
    }
    if let Some(ws) = ws {
        if ws.len() != xs.len() {
            return Err(StatsError::LengthMismatch {
                left: xs.len(),
                right: ws.len(),
            });
        }
        validate_weights(ws)?;
    }
    if opts.rule == BandwidthRule::Isj {
        return Err(StatsError::IsjIn2d);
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
    let (ranges, m) = scan2(xs, ys, ws)?;
    for (axis, (lo, hi)) in ranges.iter().enumerate() {
        if lo == hi {
            return Err(StatsError::ZeroVariance {
                axis,
                variance: 0.0,
            });
        }
        let b = opts.bounds[axis];
        if let Some(l) = b.lower.filter(|&l| *lo < l) {
            return Err(StatsError::InvalidBound {
                bound: l,
                reason: format!("a sample ({lo}) lies below it"),
            });
        }
        if let Some(u) = b.upper.filter(|&u| *hi > u) {
            return Err(StatsError::InvalidBound {
                bound: u,
                reason: format!("a sample ({hi}) lies above it"),
            });
        }
    }
    if m.sum_weights() <= 0.0 {
        return Err(StatsError::Empty);
    }
    let bw = choose2(opts.rule, opts.adjust, &m, |sigma| {
        robust_scatter(xs, ys, ws, sigma)
    })?;
    let bulk = [
        quantiles(xs, ws, &[spec.bulk.0, spec.bulk.1])?,
        quantiles(ys, ws, &[spec.bulk.0, spec.bulk.1])?,
    ];
    let c = spec.cut;
    let mut axes = [None, None];
    let mut strides = [1, 1];
    let mut offsets = [0, 0];
    for axis in 0..2 {
        let h = bw.cov[axis][axis].sqrt();
        let (mut a, mut b) = match spec.range {
            Some(r) => r[axis],
            None => (bulk[axis][0] - c * h, bulk[axis][1] + c * h),
        };
        let (mut clip_lo, mut clip_hi) = (false, false);
        if let Some(l) = opts.bounds[axis].lower.filter(|&l| a <= l) {
            a = l;
            clip_lo = true;
        }
        if let Some(u) = opts.bounds[axis].upper.filter(|&u| b >= u) {
            b = u;
            clip_hi = true;
        }
        let out = Grid1::new(a, b, spec.points)?;
        // Spacing at most h / 4 where 2 to 4 times finer than the output allows it: below that,
        // the random part of the binning error (the spread of t(1 - t)) nears 1e-4 of the peak.
        let mut k = ((4.0 * out.step() / h).ceil() as usize).clamp(2, 4);
        let margin = |k: usize, clipped: bool| -> usize {
            if clipped {
                0
            } else {
                ((c * h * k as f64 / out.step()).ceil() as usize).min(MAX_FINE_2D)
            }
        };
        let nodes = |k: usize| (spec.points - 1) * k + 1 + margin(k, clip_lo) + margin(k, clip_hi);
        // Memory: the internal grid stays within MAX_FINE_2D nodes per axis (huge outputs
        // are then refined less, or not at all, and their margin clipped).
        while k > 1 && nodes(k) > MAX_FINE_2D {
            k -= 1;
        }
        let room = MAX_FINE_2D.saturating_sub((spec.points - 1) * k + 1) / 2;
        let (e_lo, e_hi) = (margin(k, clip_lo).min(room), margin(k, clip_hi).min(room));
        let d = out.step() / k as f64;
        let fine = Grid1::new(
            a - e_lo as f64 * d,
            b + e_hi as f64 * d,
            (spec.points - 1) * k + 1 + e_lo + e_hi,
        )?;
        strides[axis] = k;
        offsets[axis] = e_lo;
        axes[axis] = Some((out, fine));
    }
    let (ox, fx) = axes[0].expect("set above");
    let (oy, fy) = axes[1].expect("set above");
    let mut acc = Accumulator2::new(Grid2::new(fx, fy));
    acc.par_bin_with_moments(xs, ys, ws, m)?;
    let bounds = [
        Bounds {
            lower: opts.bounds[0].lower.filter(|&l| l == fx.lo()),
            upper: opts.bounds[0].upper.filter(|&u| u == fx.hi()),
        },
        Bounds {
            lower: opts.bounds[1].lower.filter(|&l| l == fy.lo()),
            upper: opts.bounds[1].upper.filter(|&u| u == fy.hi()),
        },
    ];
    let mut kde = Kde2::with_bandwidth(&acc, bw, bounds)?;
    kde.out = Grid2::new(ox, oy);
    kde.stride = strides;
    kde.offset = offsets;
    Ok(kde)
}
