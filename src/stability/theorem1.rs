//! Theorem 1, the paper's criteria made numeric (SPEC 3a), on samples pooled over all runs:
//! per module, the `(e, e')` pairs split into stable (attraction, `e e' < 0`, quadrants II and
//! IV) and unstable (repulsion, `e e' > 0`), class-conditional KDEs, the crossover radius, the
//! spread ratios, the 95 % highest-density region's area per quadrant and the sample masses.
//! The samples stream into mergeable accumulators on grids fixed before any data arrives.
use crate::config::Window;
use crate::controller::Reference;
use crate::sim::{Trace, MODULES};
use crate::stats::{
    Accumulator1, Accumulator2, Grid1, Grid2, Kde1, Kde1Options, Kde2, Kde2Options, StatsError,
};
use serde::{Deserialize, Serialize};

/// Nodes of the 1-D grids (odd: 0 is a node).
pub const NODES_1D: usize = 2049;
/// Nodes per axis of the 2-D grids.
pub const NODES_2D: usize = 257;

/// The grid limits of one module: `|e| <= e_max`, `|e'| <= r_max`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModuleLimits {
    /// Error half-range.
    pub e_max: f64,
    /// Rate half-range.
    pub r_max: f64,
}

/// The limits of every module, from a deterministic pilot (the largest values seen, times a
/// margin, so that every shard computes the same grid).
pub fn pilot_limits(
    traces: &[&Trace],
    window: Window,
    reference: &Reference,
    settle: f64,
    t_start: f64,
    margin: f64,
) -> [ModuleLimits; 3] {
    std::array::from_fn(|m| {
        let (mut e_max, mut r_max) = (0.0f64, 0.0f64);
        for tr in traces {
            let mask = window_mask(tr, window, reference, settle, t_start);
            for (k, s) in tr.samples.iter().enumerate() {
                if !mask[k] {
                    continue;
                }
                let (e, r) = s.module_errors()[m];
                if e.is_finite() && r.is_finite() {
                    e_max = e_max.max(e.abs());
                    r_max = r_max.max(r.abs());
                }
            }
        }
        ModuleLimits {
            e_max: (e_max * margin).max(1e-12),
            r_max: (r_max * margin).max(1e-12),
        }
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
    fn clear(&mut self) {
        for v in [
            &mut self.e,
            &mut self.r,
            &mut self.e_stable,
            &mut self.r_stable,
            &mut self.e_unstable,
            &mut self.r_unstable,
        ] {
            v.clear();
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
        let mask = window_mask(tr, window, reference, settle, t_start);
        let cap = mask.iter().filter(|&&inside| inside).count();
        let mut buf = PairBuffers::with_capacity(cap);
        for (m, acc) in self.modules.iter_mut().enumerate() {
            buf.clear();
            for (s, _) in tr.samples.iter().zip(&mask).filter(|(_, &inside)| inside) {
                let (e, r) = s.module_errors()[m];
                if e.is_finite() && r.is_finite() {
                    buf.push(e, r);
                }
            }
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
    /// Area of the 95 % highest-density region in quadrants II + IV.
    pub area_stable: f64,
    /// Its area in quadrants I + III.
    pub area_unstable: f64,
    /// Area per quadrant, order I, II, III, IV.
    pub area_quadrants: [f64; 4],
    /// Sample mass per quadrant, order I, II, III, IV.
    pub quadrant_mass: [f64; 4],
    /// Property 1: `spread_ratio_e > 1`.
    pub property1: bool,
    /// Property 2: `spread_ratio_rate > 1`.
    pub property2: bool,
    /// `area_stable > area_unstable`.
    pub area_test: bool,
    /// All three.
    pub pass: bool,
    /// Samples outside the grids (clipped from the statistics).
    pub outside: u64,
    /// The 1-D KDEs for Figure 3: grid and densities of `e` (stable, unstable) and `e'`.
    #[serde(skip)]
    pub fig3: Option<Fig3Data>,
    /// The 2-D KDE for Figure 9.
    #[serde(skip)]
    pub fig9: Option<Fig9Data>,
}

/// Figure 3 data of one module.
#[derive(Clone, Debug, PartialEq)]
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
}

/// Figure 9 data of one module.
#[derive(Clone, Debug, PartialEq)]
pub struct Fig9Data {
    /// x grid (e).
    pub x: Vec<f64>,
    /// y grid (rate).
    pub y: Vec<f64>,
    /// Density, row-major `[ix][iy]`.
    pub z: Vec<f64>,
    /// The 95 % HDR level.
    pub level: f64,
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

fn hist_from(acc: &Accumulator1, bins: usize) -> (Vec<f64>, Vec<f64>) {
    // re-bin the accumulator's cells into coarser bins (stride) for the histogram bars
    let g = acc.grid();
    let masses = acc.masses();
    let stride = (g.nodes() / bins).max(1);
    let total: f64 = masses.iter().sum();
    let width = g.step() * stride as f64;
    let mut centres = Vec::new();
    let mut dens = Vec::new();
    for chunk_start in (0..masses.len()).step_by(stride) {
        let end = (chunk_start + stride).min(masses.len());
        let m: f64 = masses[chunk_start..end].iter().sum();
        centres.push(g.x(chunk_start) + 0.5 * width);
        dens.push(if total > 0.0 { m / total / width } else { 0.0 });
    }
    (centres, dens)
}

/// Evaluate the paper's criteria on pooled accumulators.
pub fn criteria(acc: &ModuleAccum, hdr_mass: f64) -> Result<ModuleCriteria, StatsError> {
    let opts1 = Kde1Options::default();
    let ns = acc.e_stable.n();
    let nu = acc.e_unstable.n();
    let q = |a: &Accumulator1| a.abs_quantile(0.9, 0.0).unwrap_or(f64::NAN);
    let spread_ratio_e = ratio(q(&acc.e_stable), q(&acc.e_unstable));
    let spread_ratio_rate = ratio(q(&acc.r_stable), q(&acc.r_unstable));

    // class-conditional KDEs of e on the common grid
    let ks = Kde1::from_accumulator(&acc.e_stable, &opts1);
    let ku = Kde1::from_accumulator(&acc.e_unstable, &opts1);
    let g = *acc.e_stable.grid();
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
        fig3_e = Some((g.points(), [fs, fu]));
    }
    let kr_s = Kde1::from_accumulator(&acc.r_stable, &opts1);
    let kr_u = Kde1::from_accumulator(&acc.r_unstable, &opts1);
    let gr = *acc.r_stable.grid();
    let fig3_r = match (&kr_s, &kr_u) {
        (Ok(a), Ok(b)) => Some((gr.points(), [a.values(), b.values()])),
        _ => None,
    };

    // far/near rate spread from the joint grid's raw cells
    let j = &acc.joint;
    let g2 = j.grid();
    let masses = j.masses();
    let (nx, ny) = (g2.x.nodes(), g2.y.nodes());
    let mut classes: [[Vec<(f64, f64)>; 2]; 2] = Default::default(); // [far/near][stable/unstable] of (|rate|, mass)
    let mut quadrant_mass = [0.0f64; 4];
    for ix in 0..nx {
        let e = g2.x.x(ix);
        for iy in 0..ny {
            let m = masses[ix * ny + iy];
            if m <= 0.0 {
                continue;
            }
            let r = g2.y.x(iy);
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

    // 95 % highest-density region of the joint KDE
    let k2 = Kde2::from_accumulator(j, &Kde2Options::default());
    let (area_quadrants, fig9) = match &k2 {
        Ok(k) => {
            let (a, level) = k.hdr_area_by_quadrant(hdr_mass, 0.0, 0.0)?;
            let gg = k.grid();
            (
                a,
                Some(Fig9Data {
                    x: gg.x.points(),
                    y: gg.y.points(),
                    z: k.values(),
                    level,
                }),
            )
        }
        Err(_) => ([f64::NAN; 4], None),
    };
    let area_stable = area_quadrants[1] + area_quadrants[3];
    let area_unstable = area_quadrants[0] + area_quadrants[2];
    let property1 = spread_ratio_e > 1.0;
    let property2 = spread_ratio_rate > 1.0;
    let area_test = area_stable > area_unstable;
    let fig3 = match (fig3_e, fig3_r) {
        (Some((e, f_e)), Some((r, f_r))) => {
            let (e_bins, hs) = hist_from(&acc.e_stable, 60);
            let (_, hu) = hist_from(&acc.e_unstable, 60);
            let (r_bins, hrs) = hist_from(&acc.r_stable, 60);
            let (_, hru) = hist_from(&acc.r_unstable, 60);
            Some(Fig3Data {
                e,
                f_e,
                h_e: [hs, hu],
                e_bins,
                r,
                f_r,
                h_r: [hrs, hru],
                r_bins,
            })
        }
        _ => None,
    };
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
        property1,
        property2,
        area_test,
        pass: property1 && property2 && area_test,
        outside: acc.joint.outside_n(),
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
    std::array::from_fn(|m| {
        let (mut es, mut eu, mut rs, mut ru) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for (s, _) in tr.samples.iter().zip(&mask).filter(|(_, &inside)| inside) {
            let (e, r) = s.module_errors()[m];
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
        let q90 = |v: &mut Vec<f64>| -> f64 {
            if v.is_empty() {
                return f64::NAN;
            }
            let k = ((v.len() as f64 * 0.9) as usize).min(v.len() - 1);
            *v.select_nth_unstable_by(k, f64::total_cmp).1
        };
        let se = ratio(q90(&mut es), q90(&mut eu));
        let sr = ratio(q90(&mut rs), q90(&mut ru));
        let mass_test = es.len() > eu.len();
        se > 1.0 && sr > 1.0 && mass_test
    })
}

/// Module names for reports.
pub fn names() -> [&'static str; 3] {
    MODULES
}
