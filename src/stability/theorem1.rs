//! Theorem 1, the paper's criteria made numeric (SPEC 3a), on samples pooled over all runs:
//! per module, the `(e, e')` pairs split into stable (attraction, `e e' < 0`, quadrants II and
//! IV) and unstable (repulsion, `e e' > 0`), class-conditional KDEs, the crossover radius, the
//! spread ratios, the 95 % highest-density region's area per quadrant and the sample masses.
//! The samples stream into mergeable accumulators on grids fixed before any data arrives:
//! from the bulk of a deterministic pilot (its 0.1 % and 99.9 % quantiles widened by 5 robust
//! bandwidths, the output box the figures draw and the region is judged on; the binning grid
//! another 5 bandwidths wider). Every KDE uses the robust `auto` rule, and the 95 % region is
//! reported only when the grid resolves it ([`crate::stats::kde2::HdrRegion`]).
use crate::config::Window;
use crate::controller::Reference;
use crate::sim::{Trace, MODULES};
use crate::stats::bandwidth::robust_scale;
use crate::stats::robust::{quantiles, Q_HI, Q_LO};
use crate::stats::{
    Accumulator1, Accumulator2, Bandwidth1, Bandwidth2, Grid1, Grid2, Kde1, Kde1Options, Kde2,
    Kde2Options, StatsError,
};
use serde::{Deserialize, Serialize};

/// Nodes of the 1-D grids (odd: 0 is a node).
pub const NODES_1D: usize = 2049;
/// Nodes per axis of the 2-D grids.
pub const NODES_2D: usize = 257;

/// The cut of the pooled grids: output box = bulk quantiles widened by `CUT` bandwidths,
/// binning grid another `CUT` bandwidths wider.
pub const CUT: f64 = 5.0;

/// The grid limits of one module: binning grid `|e| <= e_max`, `|e'| <= r_max`; output box
/// (what the figures draw, where the 95 % region is judged) `|e| <= e_out`, `|e'| <= r_out`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModuleLimits {
    /// Error half-range of the binning grid.
    pub e_max: f64,
    /// Rate half-range of the binning grid.
    pub r_max: f64,
    /// Error half-range of the output box (a node of both grids; 0 read as `e_max`).
    #[serde(default)]
    pub e_out: f64,
    /// Rate half-range of the output box (0 read as `r_max`).
    #[serde(default)]
    pub r_out: f64,
}

/// Half the nodes of a 2-D axis: the output box is aligned to them.
const HALF_2D: usize = (NODES_2D - 1) / 2;

/// The half-ranges `(out, binning)` of one axis from samples: the output half-range holds
/// `[q_lo - c h, q_hi + c h]` (0.1 % and 99.9 % quantiles, `h = s n^(-1/6)` with `s` the robust
/// scale `min(sigma, IQR / 1.349)`: the widest kernel the 1-D and 2-D robust rules give for
/// `n` samples), the binning half-range is `c h` more, and the output is a node of the 2-D
/// grid. Degenerate samples (none, or no spread) fall back to 1.5 times the largest `|x|`.
pub fn robust_half_range(xs: &[f64], cut: f64) -> (f64, f64) {
    let fallback = || {
        let m = xs.iter().fold(0.0f64, |a, x| a.max(x.abs()));
        let b = (1.5 * m).max(1e-12);
        (b, b)
    };
    let Ok(q) = quantiles(xs, None, &[Q_LO, 0.25, 0.75, Q_HI]) else {
        return fallback();
    };
    let n = xs.len() as f64;
    let mean = xs.iter().sum::<f64>() / n;
    let var = xs.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1.0).max(1.0);
    let s = robust_scale(var.sqrt(), q[2] - q[1]);
    let h = s * n.powf(-1.0 / 6.0);
    if !(h.is_finite() && h > 0.0) {
        return fallback();
    }
    let a = (q[0] - cut * h).abs().max((q[3] + cut * h).abs());
    let b = a + cut * h;
    let j = ((HALF_2D as f64 * a / b).ceil() as usize).clamp(1, HALF_2D);
    (b * j as f64 / HALF_2D as f64, b)
}

impl ModuleLimits {
    /// The limits from a module's error and rate samples ([`robust_half_range`] per axis).
    pub fn robust(es: &[f64], rs: &[f64], cut: f64) -> Self {
        let (e_out, e_max) = robust_half_range(es, cut);
        let (r_out, r_max) = robust_half_range(rs, cut);
        ModuleLimits {
            e_max,
            r_max,
            e_out,
            r_out,
        }
    }

    /// A symmetric grid with the output box equal to the binning grid.
    pub fn symmetric(e_max: f64, r_max: f64) -> Self {
        ModuleLimits {
            e_max,
            r_max,
            e_out: e_max,
            r_out: r_max,
        }
    }

    /// The output half-ranges `(e, rate)`, at most the binning ones.
    pub fn output(&self) -> (f64, f64) {
        let pick = |o: f64, m: f64| if o > 0.0 && o <= m { o } else { m };
        (pick(self.e_out, self.e_max), pick(self.r_out, self.r_max))
    }
}

/// The limits of every module, from a deterministic pilot (every shard computes the same
/// grid): [`ModuleLimits::robust`] of the pilot's windowed samples with cut `cut`.
pub fn pilot_limits(
    traces: &[&Trace],
    window: Window,
    reference: &Reference,
    settle: f64,
    t_start: f64,
    cut: f64,
) -> [ModuleLimits; 3] {
    let masks: Vec<Vec<bool>> = traces
        .iter()
        .map(|tr| window_mask(tr, window, reference, settle, t_start))
        .collect();
    std::array::from_fn(|m| {
        let (mut es, mut rs) = (Vec::new(), Vec::new());
        for (tr, mask) in traces.iter().zip(&masks) {
            for (k, s) in tr.samples.iter().enumerate() {
                if !mask[k] {
                    continue;
                }
                let (e, r) = s.module_errors()[m];
                if e.is_finite() && r.is_finite() {
                    es.push(e);
                    rs.push(r);
                }
            }
        }
        ModuleLimits::robust(&es, &rs, cut)
    })
}

/// The window membership of every sample of `tr` (the jumps computed once).
pub fn window_mask(
    tr: &Trace,
    window: Window,
    reference: &Reference,
    settle: f64,
    t_start: f64,
) -> Vec<bool> {
    let horizon = tr.samples.last().map_or(0.0, |s| s.t) + 1.0;
    let jumps = reference.jumps(horizon);
    let harmonic = matches!(reference, Reference::Harmonic { .. });
    tr.samples
        .iter()
        .map(|s| {
            let t = s.t;
            let transient = if harmonic {
                t < t_start
            } else {
                jumps.iter().any(|&(tj, _)| t >= tj && t < tj + settle)
            };
            match window {
                Window::All => true,
                Window::Steady => !transient,
                Window::Transients => transient,
            }
        })
        .collect()
}

/// Is sample `k` of `tr` in the window?
pub fn in_window(
    tr: &Trace,
    k: usize,
    window: Window,
    reference: &Reference,
    settle: f64,
    t_start: f64,
) -> bool {
    let t = tr.samples[k].t;
    let transient = match reference {
        Reference::Harmonic { .. } => t < t_start,
        _ => reference
            .jumps(t + 1e-12)
            .iter()
            .any(|&(tj, _)| t >= tj && t < tj + settle),
    };
    match window {
        Window::All => true,
        Window::Steady => !transient,
        Window::Transients => transient,
    }
}

/// The pooled accumulators of one module.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModuleAccum {
    /// Errors of stable samples.
    pub e_stable: Accumulator1,
    /// Errors of unstable samples.
    pub e_unstable: Accumulator1,
    /// Rates of stable samples.
    pub r_stable: Accumulator1,
    /// Rates of unstable samples.
    pub r_unstable: Accumulator1,
    /// All `(e, e')` pairs.
    pub joint: Accumulator2,
    /// The limits the grids were made from (the output box inside them).
    #[serde(default = "unset_limits")]
    pub limits: ModuleLimits,
}

fn unset_limits() -> ModuleLimits {
    ModuleLimits::symmetric(0.0, 0.0)
}

impl ModuleAccum {
    /// Empty accumulators on the module's grids.
    pub fn new(l: ModuleLimits) -> Result<Self, StatsError> {
        let ge = Grid1::new(-l.e_max, l.e_max, NODES_1D)?;
        let gr = Grid1::new(-l.r_max, l.r_max, NODES_1D)?;
        let g2 = Grid2::new(
            Grid1::new(-l.e_max, l.e_max, NODES_2D)?,
            Grid1::new(-l.r_max, l.r_max, NODES_2D)?,
        );
        Ok(Self {
            e_stable: Accumulator1::new(ge),
            e_unstable: Accumulator1::new(ge),
            r_stable: Accumulator1::new(gr),
            r_unstable: Accumulator1::new(gr),
            joint: Accumulator2::new(g2),
            limits: l,
        })
    }

    /// Add one pair (exactly zero products count as neither class).
    pub fn add(&mut self, e: f64, r: f64) -> Result<(), StatsError> {
        let p = e * r;
        if p < 0.0 {
            self.e_stable.add(e)?;
            self.r_stable.add(r)?;
        } else if p > 0.0 {
            self.e_unstable.add(e)?;
            self.r_unstable.add(r)?;
        }
        self.joint.add(e, r)
    }

    /// Merge another module's accumulators (exact: any order gives the same bits).
    pub fn merge(&mut self, o: &ModuleAccum) -> Result<(), StatsError> {
        self.e_stable.merge(&o.e_stable)?;
        self.e_unstable.merge(&o.e_unstable)?;
        self.r_stable.merge(&o.r_stable)?;
        self.r_unstable.merge(&o.r_unstable)?;
        self.joint.merge(&o.joint)
    }
}

/// One run's pairs of one module, split as [`ModuleAccum::add`] splits them.
struct PairBuffers {
    e: Vec<f64>,
    r: Vec<f64>,
    e_stable: Vec<f64>,
    r_stable: Vec<f64>,
    e_unstable: Vec<f64>,
    r_unstable: Vec<f64>,
}

impl PairBuffers {
    fn with_capacity(n: usize) -> Self {
        let v = || Vec::with_capacity(n);
        Self {
            e: v(),
            r: v(),
            e_stable: v(),
            r_stable: v(),
            e_unstable: v(),
            r_unstable: v(),
        }
    }
    fn push(&mut self, e: f64, r: f64) {
        let p = e * r;
        if p < 0.0 {
            self.e_stable.push(e);
            self.r_stable.push(r);
        } else if p > 0.0 {
            self.e_unstable.push(e);
            self.r_unstable.push(r);
        }
        self.e.push(e);
        self.r.push(r);
    }
}

/// The pooled accumulators of all three modules.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Pooled {
    /// Per module (output, base, actuator).
    pub modules: Vec<ModuleAccum>,
    /// The limits used.
    pub limits: [ModuleLimits; 3],
}

impl Pooled {
    /// Empty.
    pub fn new(limits: [ModuleLimits; 3]) -> Result<Self, StatsError> {
        Ok(Self {
            modules: limits
                .iter()
                .map(|&l| ModuleAccum::new(l))
                .collect::<Result<_, _>>()?,
            limits,
        })
    }

    /// Add the windowed samples of a run.
    pub fn add_trace(
        &mut self,
        tr: &Trace,
        window: Window,
        reference: &Reference,
        settle: f64,
        t_start: f64,
    ) -> Result<(), StatsError> {
        // per module, the run's pairs split by class, binned a slice at a time (the
        // accumulators' sums are exact integers: the same bits as one sample at a time)
        // the three modules' buffers filled in one pass over the samples
        let mask = window_mask(tr, window, reference, settle, t_start);
        let cap = mask.iter().filter(|&&inside| inside).count();
        let mut bufs: [PairBuffers; 3] = std::array::from_fn(|_| PairBuffers::with_capacity(cap));
        for (s, _) in tr.samples.iter().zip(&mask).filter(|(_, &inside)| inside) {
            for ((e, r), buf) in s.module_errors().into_iter().zip(bufs.iter_mut()) {
                if e.is_finite() && r.is_finite() {
                    buf.push(e, r);
                }
            }
        }
        for (acc, buf) in self.modules.iter_mut().zip(&bufs) {
            acc.e_stable.extend(&buf.e_stable)?;
            acc.r_stable.extend(&buf.r_stable)?;
            acc.e_unstable.extend(&buf.e_unstable)?;
            acc.r_unstable.extend(&buf.r_unstable)?;
            acc.joint.extend(&buf.e, &buf.r, None)?;
        }
        Ok(())
    }

    /// Merge.
    pub fn merge(&mut self, o: &Pooled) -> Result<(), StatsError> {
        for (a, b) in self.modules.iter_mut().zip(&o.modules) {
            a.merge(b)?;
        }
        Ok(())
    }
}

/// A 1-D bandwidth as reported in check.json.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Kde1Entry {
    /// The rule asked for (`auto`).
    pub rule: String,
    /// The rule that chose the bandwidth (`isj`, or `robust-silverman` on a fallback).
    pub rule_used: String,
    /// Kernel standard deviation.
    pub h: f64,
}

impl From<&Bandwidth1> for Kde1Entry {
    fn from(b: &Bandwidth1) -> Self {
        Kde1Entry {
            rule: b.rule.to_string(),
            rule_used: b.rule_used.to_string(),
            h: b.h,
        }
    }
}

/// A 2-D bandwidth as reported in check.json.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Kde2Entry {
    /// The rule asked for (`auto`).
    pub rule: String,
    /// The rule that chose the bandwidth matrix (`robust-silverman`).
    pub rule_used: String,
    /// Kernel covariance matrix.
    #[serde(rename = "H")]
    pub h: [[f64; 2]; 2],
}

impl From<&Bandwidth2> for Kde2Entry {
    fn from(b: &Bandwidth2) -> Self {
        Kde2Entry {
            rule: b.rule.to_string(),
            rule_used: b.rule_used.to_string(),
            h: b.cov,
        }
    }
}

/// The KDEs of one module as check.json reports them: bandwidths and rules, the output box,
/// and what lies outside it.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct KdeReport {
    /// e of stable samples (`null` when too few).
    pub e_stable: Option<Kde1Entry>,
    /// e of unstable samples.
    pub e_unstable: Option<Kde1Entry>,
    /// e' of stable samples.
    pub rate_stable: Option<Kde1Entry>,
    /// e' of unstable samples.
    pub rate_unstable: Option<Kde1Entry>,
    /// The joint `(e, e')` KDE of Figure 9.
    pub joint: Option<Kde2Entry>,
    /// Output range of e (Figures 3 and 9 draw it; the region is judged on it).
    pub range_e: [f64; 2],
    /// Output range of e'.
    pub range_rate: [f64; 2],
    /// Joint samples outside the drawn box (beyond the binning grid, or between it and the
    /// box; the latter from the binned weights, rounded).
    pub outside_drawn: u64,
}

/// The paper's criteria for one module.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModuleCriteria {
    /// Samples (stable, unstable).
    pub samples: [u64; 2],
    /// Crossover radius: the smallest r with `f_s(e) >= f_u(e)` for all `|e| >= r` up to the
    /// 99.5 % quantile of `|e|`.
    pub r_cross: f64,
    /// `q90(|e| stable) / q90(|e| unstable)`.
    pub spread_ratio_e: f64,
    /// `q90(|e'| stable) / q90(|e'| unstable)`.
    pub spread_ratio_rate: f64,
    /// The same ratio far (`|e| >= r_cross`) over near (`|e| < r_cross`), from the joint grid.
    pub spread_ratio_rate_far_near: f64,
    /// Area of the 95 % highest-density region in quadrants II + IV (NaN, `null` in JSON,
    /// when the region is not resolved).
    pub area_stable: f64,
    /// Its area in quadrants I + III (NaN when not resolved).
    pub area_unstable: f64,
    /// Area per quadrant, order I, II, III, IV; `None` (`null`) when the region is not
    /// resolved.
    pub area_quadrants: Option<[f64; 4]>,
    /// Sample mass per quadrant, order I, II, III, IV.
    pub quadrant_mass: [f64; 4],
    /// The 95 % region is resolved by the grid (boundary inside the box, 64 nodes to 90 % of
    /// the box).
    pub hdr_resolved: bool,
    /// Why not, when not resolved.
    pub hdr_reason: Option<String>,
    /// Grid nodes in the region (inside the output box).
    pub hdr_cells: usize,
    /// The region's share of the output box.
    pub hdr_box_fraction: f64,
    /// Property 1: `spread_ratio_e > 1`.
    pub property1: bool,
    /// Property 2: `spread_ratio_rate > 1`.
    pub property2: bool,
    /// `area_stable > area_unstable` (false when the region is not resolved).
    pub area_test: bool,
    /// All three.
    pub pass: bool,
    /// Samples outside the grids (clipped from the statistics).
    pub outside: u64,
    /// Their share of the module's samples.
    pub outside_fraction: f64,
    /// The KDEs' bandwidths, rules and ranges.
    pub kde: KdeReport,
    /// The 1-D KDEs for Figure 3: grid and densities of `e` (stable, unstable) and `e'`.
    #[serde(skip)]
    pub fig3: Option<Fig3Data>,
    /// The 2-D KDE for Figure 9.
    #[serde(skip)]
    pub fig9: Option<Fig9Data>,
}

/// Figure 3 data of one module.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Fig3Data {
    /// Error grid.
    pub e: Vec<f64>,
    /// Density of e, stable / unstable.
    pub f_e: [Vec<f64>; 2],
    /// Histogram densities of e (stable, unstable) on `e_bins` centres.
    pub h_e: [Vec<f64>; 2],
    /// Histogram bin centres for e.
    pub e_bins: Vec<f64>,
    /// Rate grid.
    pub r: Vec<f64>,
    /// Density of the rate, stable / unstable.
    pub f_r: [Vec<f64>; 2],
    /// Histogram densities of the rate.
    pub h_r: [Vec<f64>; 2],
    /// Histogram bin centres for the rate.
    pub r_bins: Vec<f64>,
    /// Samples of e and of e' (both classes) outside the drawn ranges.
    pub outside: [u64; 2],
}

/// Figure 9 data of one module.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Fig9Data {
    /// x grid (e).
    pub x: Vec<f64>,
    /// y grid (rate).
    pub y: Vec<f64>,
    /// Density, row-major `[ix][iy]`.
    pub z: Vec<f64>,
    /// The 95 % HDR level.
    pub level: f64,
    /// Why the region is not resolved (`None` when it is).
    pub unresolved: Option<String>,
    /// Samples outside the drawn box.
    pub outside: u64,
}

fn ratio(a: f64, b: f64) -> f64 {
    if b > 0.0 {
        a / b
    } else if a > 0.0 {
        f64::INFINITY
    } else {
        f64::NAN
    }
}

/// Histogram bars of the accumulator's cells inside `[-half, half]` (coarser bins, a stride
/// of cells).
fn hist_from(acc: &Accumulator1, bins: usize, half: f64) -> (Vec<f64>, Vec<f64>) {
    let g = acc.grid();
    let masses = acc.masses();
    let d = g.step();
    let i0 = ((-half - g.lo()) / d).round().max(0.0) as usize;
    let i1 = (((half - g.lo()) / d).round() as usize).min(masses.len() - 1);
    let span = i1.saturating_sub(i0) + 1;
    let stride = (span / bins).max(1);
    let total: f64 = masses.iter().sum();
    let width = d * stride as f64;
    let mut centres = Vec::new();
    let mut dens = Vec::new();
    for start in (i0..=i1).step_by(stride) {
        let end = (start + stride).min(i1 + 1);
        let m: f64 = masses[start..end].iter().sum();
        centres.push(g.x(start) + 0.5 * width);
        dens.push(if total > 0.0 { m / total / width } else { 0.0 });
    }
    (centres, dens)
}

/// Samples of `acc` outside `[-half, half]`: those beyond the grid, plus the binned weight
/// between the grid's edge and the range (rounded to a count).
fn outside_range(acc: &Accumulator1, half: f64) -> u64 {
    let inside = acc.mass_between(-half, half);
    let binned = acc.masses().iter().sum::<f64>();
    acc.outside_n() + ((binned - inside).max(0.0) * acc.n() as f64).round() as u64
}

/// Evaluate the paper's criteria on pooled accumulators.
pub fn criteria(acc: &ModuleAccum, hdr_mass: f64) -> Result<ModuleCriteria, StatsError> {
    let opts1 = Kde1Options::default();
    let ns = acc.e_stable.n();
    let nu = acc.e_unstable.n();
    let q = |a: &Accumulator1| a.abs_quantile(0.9, 0.0).unwrap_or(f64::NAN);
    let spread_ratio_e = ratio(q(&acc.e_stable), q(&acc.e_unstable));
    let spread_ratio_rate = ratio(q(&acc.r_stable), q(&acc.r_unstable));
    let (e_out, r_out) = if acc.limits.e_max > 0.0 {
        acc.limits.output()
    } else {
        (acc.e_stable.grid().hi(), acc.r_stable.grid().hi())
    };
    // The output grids: the nodes of the accumulators' grids inside the box.
    let crop1 = |g: &Grid1, half: f64| -> Result<Grid1, StatsError> {
        let j = ((half / g.step()).round() as usize).clamp(1, (g.nodes() - 1) / 2);
        let mid = (g.nodes() - 1) / 2;
        Grid1::new(g.x(mid - j), g.x(mid + j), 2 * j + 1)
    };
    let mut kde = KdeReport {
        range_e: [-e_out, e_out],
        range_rate: [-r_out, r_out],
        ..Default::default()
    };

    // class-conditional KDEs of e on the common grid
    let ks = Kde1::from_accumulator(&acc.e_stable, &opts1);
    let ku = Kde1::from_accumulator(&acc.e_unstable, &opts1);
    kde.e_stable = ks.as_ref().ok().map(|k| k.bandwidth().into());
    kde.e_unstable = ku.as_ref().ok().map(|k| k.bandwidth().into());
    let g = *acc.e_stable.grid();
    let ge_out = crop1(&g, e_out)?;
    let (mut r_cross, mut fig3_e) = (f64::NAN, None);
    if let (Ok(ks), Ok(ku)) = (&ks, &ku) {
        let (fs, fu) = (ks.values(), ku.values());
        // the 99.5 % quantile of |e| over both classes
        let mut all = acc.e_stable.clone();
        all.merge(&acc.e_unstable)?;
        let q995 = all.abs_quantile(0.995, 0.0).unwrap_or(g.hi());
        // walk |e| from the top down; the last violation sets r_cross
        r_cross = 0.0;
        for i in 0..g.nodes() {
            let x = g.x(i);
            if x.abs() <= q995 && fs[i] < fu[i] {
                r_cross = r_cross.max(x.abs() + g.step());
            }
        }
        r_cross = r_cross.min(q995);
        let (mut cs, mut cu) = (ks.clone(), ku.clone());
        cs.set_output(ge_out)?;
        cu.set_output(ge_out)?;
        fig3_e = Some((ge_out.points(), [cs.values(), cu.values()]));
    }
    let kr_s = Kde1::from_accumulator(&acc.r_stable, &opts1);
    let kr_u = Kde1::from_accumulator(&acc.r_unstable, &opts1);
    kde.rate_stable = kr_s.as_ref().ok().map(|k| k.bandwidth().into());
    kde.rate_unstable = kr_u.as_ref().ok().map(|k| k.bandwidth().into());
    let gr_out = crop1(acc.r_stable.grid(), r_out)?;
    let fig3_r = match (&kr_s, &kr_u) {
        (Ok(a), Ok(b)) => {
            let (mut a, mut b) = (a.clone(), b.clone());
            a.set_output(gr_out)?;
            b.set_output(gr_out)?;
            Some((gr_out.points(), [a.values(), b.values()]))
        }
        _ => None,
    };

    // far/near rate spread from the joint grid's raw cells
    let j = &acc.joint;
    let g2 = j.grid();
    let masses = j.masses();
    let (nx, ny) = (g2.x.nodes(), g2.y.nodes());
    let mut classes: [[Vec<(f64, f64)>; 2]; 2] = Default::default(); // [far/near][stable/unstable] of (|rate|, mass)
    let mut quadrant_mass = [0.0f64; 4];
    let mut drawn = 0.0;
    for ix in 0..nx {
        let e = g2.x.x(ix);
        for iy in 0..ny {
            let m = masses[ix * ny + iy];
            if m <= 0.0 {
                continue;
            }
            let r = g2.y.x(iy);
            if e.abs() <= e_out * (1.0 + 1e-12) && r.abs() <= r_out * (1.0 + 1e-12) {
                drawn += m;
            }
            let qd = match (e >= 0.0, r >= 0.0) {
                (true, true) => 0,
                (false, true) => 1,
                (false, false) => 2,
                (true, false) => 3,
            };
            if e != 0.0 && r != 0.0 {
                quadrant_mass[qd] += m;
                let far = usize::from(e.abs() < r_cross);
                let cls = usize::from(e * r > 0.0);
                classes[far][cls].push((r.abs(), m));
            }
        }
    }
    let binned: f64 = masses.iter().sum();
    kde.outside_drawn = j.outside_n() + ((binned - drawn).max(0.0) * j.n() as f64).round() as u64;
    let tot: f64 = quadrant_mass.iter().sum();
    if tot > 0.0 {
        for v in &mut quadrant_mass {
            *v /= tot;
        }
    }
    let wq90 = |v: &mut Vec<(f64, f64)>| -> f64 {
        v.sort_by(|a, b| a.0.total_cmp(&b.0));
        let total: f64 = v.iter().map(|p| p.1).sum();
        let mut acc = 0.0;
        for &(x, m) in v.iter() {
            acc += m;
            if acc >= 0.9 * total {
                return x;
            }
        }
        f64::NAN
    };
    let [[mut fs, mut fu], [mut ns_, mut nu_]] = classes;
    let far = ratio(wq90(&mut fs), wq90(&mut fu));
    let near = ratio(wq90(&mut ns_), wq90(&mut nu_));
    let spread_ratio_rate_far_near = ratio(far, near);

    // 95 % highest-density region of the joint KDE, judged on the output box
    let k2 = Kde2::from_accumulator(j, &Kde2Options::default());
    let (region, fig9) = match k2 {
        Ok(mut k) => {
            kde.joint = Some(k.bandwidth().into());
            let ox = crop1(&g2.x, e_out)?;
            let oy = crop1(&g2.y, r_out)?;
            k.set_output(Grid2::new(ox, oy))?;
            let region = k.hdr_region(hdr_mass, 0.0, 0.0)?;
            (
                Some(region),
                Some(Fig9Data {
                    x: ox.points(),
                    y: oy.points(),
                    z: k.values(),
                    level: region.level,
                    unresolved: region.unresolved_reason(),
                    outside: kde.outside_drawn,
                }),
            )
        }
        Err(_) => (None, None),
    };
    let hdr_reason = match &region {
        Some(r) => r.unresolved_reason(),
        None => Some("no joint KDE (too few samples or no spread)".into()),
    };
    let hdr_resolved = hdr_reason.is_none();
    let area_quadrants = region.filter(|_| hdr_resolved).map(|r| r.area_quadrants);
    let (area_stable, area_unstable) = match area_quadrants {
        Some(a) => (a[1] + a[3], a[0] + a[2]),
        None => (f64::NAN, f64::NAN),
    };
    let property1 = spread_ratio_e > 1.0;
    let property2 = spread_ratio_rate > 1.0;
    let area_test = hdr_resolved && area_stable > area_unstable;
    let fig3 = match (fig3_e, fig3_r) {
        (Some((e, f_e)), Some((r, f_r))) => {
            let (e_bins, hs) = hist_from(&acc.e_stable, 60, e_out);
            let (_, hu) = hist_from(&acc.e_unstable, 60, e_out);
            let (r_bins, hrs) = hist_from(&acc.r_stable, 60, r_out);
            let (_, hru) = hist_from(&acc.r_unstable, 60, r_out);
            let out_e = outside_range(&acc.e_stable, e_out) + outside_range(&acc.e_unstable, e_out);
            let out_r = outside_range(&acc.r_stable, r_out) + outside_range(&acc.r_unstable, r_out);
            Some(Fig3Data {
                e,
                f_e,
                h_e: [hs, hu],
                e_bins,
                r,
                f_r,
                h_r: [hrs, hru],
                r_bins,
                outside: [out_e, out_r],
            })
        }
        _ => None,
    };
    let n_joint = j.n().max(1) as f64;
    Ok(ModuleCriteria {
        samples: [ns, nu],
        r_cross,
        spread_ratio_e,
        spread_ratio_rate,
        spread_ratio_rate_far_near,
        area_stable,
        area_unstable,
        area_quadrants,
        quadrant_mass,
        hdr_resolved,
        hdr_reason,
        hdr_cells: region.map_or(0, |r| r.cells),
        hdr_box_fraction: region.map_or(f64::NAN, |r| r.box_fraction),
        property1,
        property2,
        area_test,
        pass: property1 && property2 && area_test,
        outside: j.outside_n(),
        outside_fraction: j.outside_n() as f64 / n_joint,
        kde,
        fig3,
        fig9,
    })
}

/// The per-run version of the paper's criteria (for the confusion table): spread ratios from
/// the run's own sample quantiles and the quadrant-mass test in place of the HDR areas (a KDE
/// per run and module would cost more than the run).
pub fn run_criteria(
    tr: &Trace,
    window: Window,
    reference: &Reference,
    settle: f64,
    t_start: f64,
) -> [bool; 3] {
    let mask = window_mask(tr, window, reference, settle, t_start);
    let inside = mask.iter().filter(|&&m| m).count();
    // per module the |e| and |e'| of the stable (e e' < 0) and unstable (e e' > 0) samples,
    // all three modules in one pass, each vector allocated once
    let mut split: [[Vec<f64>; 4]; 3] =
        std::array::from_fn(|_| std::array::from_fn(|_| Vec::with_capacity(inside)));
    for (s, _) in tr.samples.iter().zip(&mask).filter(|(_, &inside)| inside) {
        for ((e, r), [es, eu, rs, ru]) in s.module_errors().into_iter().zip(split.iter_mut()) {
            if !(e.is_finite() && r.is_finite()) {
                continue;
            }
            if e * r < 0.0 {
                es.push(e.abs());
                rs.push(r.abs());
            } else if e * r > 0.0 {
                eu.push(e.abs());
                ru.push(r.abs());
            }
        }
    }
    split.map(|[mut es, mut eu, mut rs, mut ru]| {
        let se = ratio(q90_of_magnitudes(&mut es), q90_of_magnitudes(&mut eu));
        let sr = ratio(q90_of_magnitudes(&mut rs), q90_of_magnitudes(&mut ru));
        let mass_test = es.len() > eu.len();
        se > 1.0 && sr > 1.0 && mass_test
    })
}

/// The 90 % order statistic of magnitudes (finite, non-negative, `+0.0` for zero; NaN for
/// none): the element at rank `floor(0.9 n)` in `f64::total_cmp`'s order. For such values the
/// bit patterns as integers are in the same order, and equal values have equal bits, so the
/// selection compares integers (cheaper than `total_cmp`'s transform) and finds the same value.
fn q90_of_magnitudes(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let k = ((v.len() as f64 * 0.9) as usize).min(v.len() - 1);
    *v.select_nth_unstable_by_key(k, |x| x.to_bits()).1
}

/// Module names for reports.
pub fn names() -> [&'static str; 3] {
    MODULES
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The integer-keyed selection finds `total_cmp`'s order statistic of magnitudes (with
    /// zeros and ties), of one to a few thousand values.
    #[test]
    fn the_q90_of_magnitudes_is_total_cmps() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand::rngs::StdRng::seed_from_u64(37);
        assert!(q90_of_magnitudes(&mut []).is_nan());
        for n in [1usize, 2, 9, 10, 11, 100, 3001] {
            let mut v: Vec<f64> = (0..n)
                .map(|i| match i % 7 {
                    0 => 0.0,
                    1 => 0.5,
                    _ => (rng.random_range(-1.0..1.0) * 10f64.powi(rng.random_range(-8..3))).abs(),
                })
                .collect();
            let mut sorted = v.clone();
            sorted.sort_by(f64::total_cmp);
            let k = ((n as f64 * 0.9) as usize).min(n - 1);
            assert_eq!(
                q90_of_magnitudes(&mut v).to_bits(),
                sorted[k].to_bits(),
                "n {n}"
            );
        }
    }
}
