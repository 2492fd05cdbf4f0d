//! `mmi tune`: one reproducible search of a controller's parameters (docs/tuning.md).
//!
//! - **Space**: each controller's parameters with documented ranges ([`space`]), searched in
//!   the unit cube (a log scale for the positive, scale-like ones).
//! - **Score** (the same for every controller, [`Scorer`]): per reference, harmonic tip RMS /
//!   1 mm + residual vibration / 0.2 mm + 100 x saturated fraction (harmonic), and settling /
//!   0.6 s + overshoot / 2 % + residual / 0.2 mm + 100 x saturated fraction (rectangle; a jump
//!   that never settles counts the run's length), on the nominal FE plant plus the worst of `K`
//!   draws of the experiment's uncertainty, summed over the references. A candidate that
//!   misses a ground-truth bound on the nominal plant ranks behind every one that meets them.
//!   The draws come from the seed stream [`stream::TUNE`], disjoint from the draws `mmi
//!   compare` and `mmi check` are judged on.
//! - **Search** ([`minimize`]): candidate 0 is the experiment's own set, then half the budget
//!   of Owen-scrambled Sobol points (`sobol_burley`, as the sweeps and the sensitivity use),
//!   then a batched Hooke-Jeeves pattern search around the best: the `2 d` coordinate moves
//!   (and the last successful move repeated) evaluated together in parallel, the step halved
//!   when none improves. Every batch is evaluated by rayon and reduced in index order, so the
//!   result does not depend on the thread count.
//!
//! Why not a crate: argmin's derivative-free solvers are sequential (one point at a time) and
//! unconstrained; the evaluations here are whole simulations, wanted in parallel batches, in
//! a box, with a lexicographic rank (bounds met, then score).
use super::progress::Progress;
use super::runner::{draw_at, meets_ground_truth, saturated_fraction, Draw};
use super::sampling::{run_rng, run_seed, stream};
use crate::config::{ControllerConfig, Experiment, ReferenceKind};
use crate::config::{ControllerKind, PlantKind};
use crate::controller::shaper::ShapedParams;
use crate::controller::GParams;
use crate::montecarlo::{McResult, StepContext as _};
use crate::sim::run::{Baselines, RunContext};
use rand::Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Score of a run that diverged (per run, in place of its terms).
pub const DIVERGED_SCORE: f64 = 1.0e3;
/// Score of a candidate whose controller cannot be designed (an unstable LQR, say).
pub const FAILED_SCORE: f64 = 1.0e9;

/// One searched parameter: its name (as in `tune.json`'s `best`) and range.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ParamSpec {
    /// The name.
    pub name: &'static str,
    /// Lower end of the range.
    pub lo: f64,
    /// Upper end of the range.
    pub hi: f64,
    /// Searched on a log scale (a positive, scale-like parameter).
    pub log: bool,
}

impl ParamSpec {
    const fn lin(name: &'static str, lo: f64, hi: f64) -> Self {
        Self {
            name,
            lo,
            hi,
            log: false,
        }
    }
    const fn log(name: &'static str, lo: f64, hi: f64) -> Self {
        Self {
            name,
            lo,
            hi,
            log: true,
        }
    }
    /// The value at unit coordinate `u` (0: `lo`, 1: `hi`).
    pub fn at(&self, u: f64) -> f64 {
        if self.log {
            (self.lo.ln() + u * (self.hi / self.lo).ln()).exp()
        } else {
            self.lo + u * (self.hi - self.lo)
        }
    }
    /// The unit coordinate of `v`, clamped to `[0, 1]`.
    pub fn unit(&self, v: f64) -> f64 {
        let u = if self.log {
            (v.max(f64::MIN_POSITIVE) / self.lo).ln() / (self.hi / self.lo).ln()
        } else {
            (v - self.lo) / (self.hi - self.lo)
        };
        if u.is_finite() {
            u.clamp(0.0, 1.0)
        } else {
            0.0
        }
    }
}

/// The searched parameters of a controller (`exponents`: MMI's `gam`, `nu` of every `G` in
/// [0.7, 1.5] too; ignored for the other controllers). The ranges are those of docs/tuning.md.
pub fn space(kind: ControllerKind, exponents: bool) -> Vec<ParamSpec> {
    use ParamSpec as P;
    match kind {
        ControllerKind::Mmi => {
            let mut v = vec![
                P::log("prefilter.w", 10.0, 100.0),
                P::lin("prefilter.z", 0.4, 1.0),
                P::log("output_filter.w", 10.0, 40.0),
                P::lin("output_filter.z", 0.8, 2.0),
                P::log("tip_law.w", 20.0, 200.0),
                P::log("tip_law.z", 0.05, 1.0),
                P::log("base.slope", 20.0, 300.0),
                P::lin("base.proximity", 0.3, 0.95),
                P::log("force_filter.w", 200.0, 1000.0),
                P::lin("force_filter.z", 0.5, 1.2),
                P::log("actuator.slope", 5.0, 200.0),
                P::lin("actuator.proximity", 0.3, 0.95),
                P::log("derivative_tau", 1.0e-4, 2.0e-3),
            ];
            if exponents {
                const EXP: [[&str; 2]; 4] = [
                    ["prefilter.gam", "prefilter.nu"],
                    ["output_filter.gam", "output_filter.nu"],
                    ["tip_law.gam", "tip_law.nu"],
                    ["force_filter.gam", "force_filter.nu"],
                ];
                for pair in EXP {
                    for n in pair {
                        v.push(P::lin(n, 0.7, 1.5));
                    }
                }
            }
            v
        }
        ControllerKind::Pd => vec![P::log("kp", 50.0, 20000.0), P::log("kd", 5.0, 3000.0)],
        // The shaped mode: 5-40 Hz holds the closed loop's modes (cart loop ~5 Hz, beam and
        // actuator modes 20-26 Hz); above 40 Hz there is none below the beam's second mode
        // (149 Hz, beyond the 25 Hz actuator) and the shaper tends to no shaping (PD). Damping
        // up to 0.8: the closed loop's cart and actuator modes have 0.4-0.77 (docs/tuning.md).
        ControllerKind::Zv | ControllerKind::Zvd => vec![
            P::log("kp", 50.0, 20000.0),
            P::log("kd", 5.0, 3000.0),
            P::log("frequency_hz", 5.0, 40.0),
            P::lin("damping", 0.0, 0.8),
        ],
        // disturbance_tau: the estimator's gain is alpha = T / (tau + T), so tau below the
        // sample period T is a gain between 1/2 and 1 (0.05 ms: 0.95, near the raw estimate).
        ControllerKind::Lqr => vec![
            P::log("q_tip", 0.1, 1000.0),
            P::log("q_tip_rate", 1.0e-4, 10.0),
            P::log("q_deflection", 1.0e-2, 1.0e5),
            P::log("disturbance_tau", 5.0e-5, 0.05),
        ],
        ControllerKind::Mpc => vec![
            P::log("q_tip", 1.0e4, 1.0e8),
            P::log("q_tip_rate", 10.0, 1.0e5),
            // the last stage's weight stands in for the cost beyond the 250 ms horizon
            P::log("q_terminal", 1.0, 1000.0),
            P::log("r_rate", 1.0e-4, 0.1),
            P::log("disturbance_tau", 5.0e-5, 0.05),
        ],
    }
}

fn g_of<'a>(m: &'a mut crate::controller::mmi::MmiParams, name: &str) -> Option<&'a mut GParams> {
    Some(match name {
        "prefilter" => &mut m.prefilter,
        "output_filter" => &mut m.output_filter,
        "tip_law" => &mut m.tip_law,
        "force_filter" => &mut m.force_filter,
        _ => return None,
    })
}

/// The values of `names` in a controller configuration (`nominal` gives the ZV/ZVD shaped
/// mode when `[controller.shaper]` leaves it to the model).
pub fn read(
    cfg: &ControllerConfig,
    kind: ControllerKind,
    names: &[&str],
    nominal: &crate::plant::PhysicalParams,
) -> Vec<f64> {
    let mut c = cfg.clone();
    names
        .iter()
        .map(|&n| match kind {
            ControllerKind::Mmi => {
                let m = &mut c.mmi;
                match n {
                    "base.slope" => m.base.slope,
                    "base.proximity" => m.base.proximity,
                    "actuator.slope" => m.actuator.slope,
                    "actuator.proximity" => m.actuator.proximity,
                    "derivative_tau" => m.derivative_tau,
                    _ => {
                        let (g, what) = n.split_once('.').unwrap_or((n, ""));
                        let g = *g_of(m, g).expect("a G of the space");
                        let w = g.lam.sqrt();
                        match what {
                            "w" => w,
                            "z" => g.mu / (2.0 * w),
                            "gam" => g.gam,
                            _ => g.nu,
                        }
                    }
                }
            }
            ControllerKind::Pd => match n {
                "kp" => c.pd.kp,
                _ => c.pd.kd,
            },
            ControllerKind::Zv | ControllerKind::Zvd => {
                let own = shaped_of(&c, kind, nominal);
                match n {
                    "kp" => own.kp,
                    "kd" => own.kd,
                    "frequency_hz" => own.frequency_hz,
                    _ => own.damping,
                }
            }
            ControllerKind::Lqr => match n {
                "q_tip" => c.lqr.q_tip,
                "q_tip_rate" => c.lqr.q_tip_rate,
                "q_deflection" => c.lqr.q_deflection,
                _ => c.lqr.disturbance_tau,
            },
            ControllerKind::Mpc => match n {
                "q_tip" => c.mpc.q_tip,
                "q_tip_rate" => c.mpc.q_tip_rate,
                "q_terminal" => c.mpc.q_terminal,
                "r_rate" => c.mpc.r_rate,
                _ => c.mpc.disturbance_tau,
            },
        })
        .collect()
}

/// ZV's or ZVD's own settings: `[controller.zv]` / `[controller.zvd]`, else the shared
/// `[controller.pd]` and `[controller.shaper]`.
fn shaped_of(
    c: &ControllerConfig,
    kind: ControllerKind,
    nominal: &crate::plant::PhysicalParams,
) -> ShapedParams {
    let own = if kind == ControllerKind::Zv {
        c.zv
    } else {
        c.zvd
    };
    own.unwrap_or_else(|| {
        let (omega, zeta) = c.shaper.mode(nominal);
        ShapedParams {
            kp: c.pd.kp,
            kd: c.pd.kd,
            frequency_hz: omega / (2.0 * std::f64::consts::PI),
            damping: zeta,
        }
    })
}

/// Set `names` to `values` in a controller configuration (MMI's `G` as `w`, `z`: `lam = w^2`,
/// `mu = 2 z w`, the exponents and `h` kept unless named; `derivative_tau` sets both
/// derivative constants; ZV/ZVD write their own section).
pub fn write(
    cfg: &mut ControllerConfig,
    kind: ControllerKind,
    names: &[&str],
    values: &[f64],
    nominal: &crate::plant::PhysicalParams,
) {
    let mut shaped = match kind {
        ControllerKind::Zv | ControllerKind::Zvd => Some(shaped_of(cfg, kind, nominal)),
        _ => None,
    };
    // MMI: collect w and z per G first (lam needs w, mu needs both)
    let mut wz: BTreeMap<&str, (Option<f64>, Option<f64>)> = BTreeMap::new();
    for (&n, &v) in names.iter().zip(values) {
        match kind {
            ControllerKind::Mmi => {
                let m = &mut cfg.mmi;
                match n {
                    "base.slope" => m.base.slope = v,
                    "base.proximity" => m.base.proximity = v,
                    "actuator.slope" => m.actuator.slope = v,
                    "actuator.proximity" => m.actuator.proximity = v,
                    "derivative_tau" => {
                        m.derivative_tau = v;
                        m.second_derivative_tau = v;
                    }
                    _ => {
                        let (g, what) = n.split_once('.').unwrap_or((n, ""));
                        match what {
                            "w" => wz.entry(g).or_default().0 = Some(v),
                            "z" => wz.entry(g).or_default().1 = Some(v),
                            "gam" => g_of(m, g).expect("a G of the space").gam = v,
                            _ => g_of(m, g).expect("a G of the space").nu = v,
                        }
                    }
                }
            }
            ControllerKind::Pd => match n {
                "kp" => cfg.pd.kp = v,
                _ => cfg.pd.kd = v,
            },
            ControllerKind::Zv | ControllerKind::Zvd => {
                let s = shaped.as_mut().expect("set above");
                match n {
                    "kp" => s.kp = v,
                    "kd" => s.kd = v,
                    "frequency_hz" => s.frequency_hz = v,
                    _ => s.damping = v,
                }
            }
            ControllerKind::Lqr => match n {
                "q_tip" => cfg.lqr.q_tip = v,
                "q_tip_rate" => cfg.lqr.q_tip_rate = v,
                "q_deflection" => cfg.lqr.q_deflection = v,
                _ => cfg.lqr.disturbance_tau = v,
            },
            ControllerKind::Mpc => match n {
                "q_tip" => cfg.mpc.q_tip = v,
                "q_tip_rate" => cfg.mpc.q_tip_rate = v,
                "q_terminal" => cfg.mpc.q_terminal = v,
                "r_rate" => cfg.mpc.r_rate = v,
                _ => cfg.mpc.disturbance_tau = v,
            },
        }
    }
    for (g, (w, z)) in wz {
        let gp = g_of(&mut cfg.mmi, g).expect("a G of the space");
        let w0 = gp.lam.sqrt();
        let z0 = gp.mu / (2.0 * w0);
        let (w, z) = (w.unwrap_or(w0), z.unwrap_or(z0));
        gp.lam = w * w;
        gp.mu = 2.0 * z * w;
    }
    match kind {
        ControllerKind::Zv => cfg.zv = shaped,
        ControllerKind::Zvd => cfg.zvd = shaped,
        _ => {}
    }
}

/// The result of one evaluation: does the candidate meet every ground-truth bound on the
/// nominal plant, and its score (lower is better).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Eval {
    /// Every ground-truth bound met on the nominal plant (every reference).
    pub meets_bounds: bool,
    /// The score.
    pub score: f64,
}

impl Eval {
    /// Is `self` strictly better than `other`: bounds met first, then the lower score (a NaN
    /// score loses every comparison).
    pub fn better(&self, other: &Eval) -> bool {
        let s = |e: &Eval| {
            if e.score.is_nan() {
                f64::INFINITY
            } else {
                e.score
            }
        };
        match (self.meets_bounds, other.meets_bounds) {
            (true, false) => true,
            (false, true) => false,
            _ => s(self) < s(other),
        }
    }
}

/// Options of [`minimize`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SearchOptions {
    /// Total evaluations (candidate 0 included).
    pub budget: usize,
    /// Seed of the Sobol scrambling.
    pub seed: u32,
    /// Initial step of the pattern search, fraction of the box.
    pub step: f64,
    /// The pattern search stops when its step is below this fraction of the box.
    pub min_step: f64,
}

impl SearchOptions {
    /// The defaults for `budget` evaluations.
    pub fn new(budget: usize, seed: u32) -> Self {
        Self {
            budget,
            seed,
            step: 0.1,
            min_step: 1.0e-4,
        }
    }
}

/// Minimize `f` over the unit cube `[0, 1]^d`: candidate 0 at `x0`, then `budget / 2 - 1`
/// Sobol points, then the batched pattern search around the best until the budget is spent
/// or the step is below `min_step`. `f(i, x)` is called with the evaluation's index; every
/// batch is evaluated in parallel and reduced in index order. Returns every evaluation in
/// order (the best is the first with the best rank).
pub fn minimize<F>(d: usize, x0: Vec<f64>, opts: &SearchOptions, f: F) -> Vec<(Vec<f64>, Eval)>
where
    F: Fn(usize, &[f64]) -> Eval + Sync,
{
    let budget = opts.budget.max(1);
    let mut history: Vec<(Vec<f64>, Eval)> = Vec::with_capacity(budget);
    let run_batch = |start: usize, pts: Vec<Vec<f64>>| -> Vec<(Vec<f64>, Eval)> {
        pts.into_par_iter()
            .with_max_len(1)
            .enumerate()
            .map(|(j, x)| {
                let e = f(start + j, &x);
                (x, e)
            })
            .collect()
    };
    // candidate 0 and the exploration
    let explore = (budget / 2).max(1);
    let mut batch = vec![x0];
    for i in 1..explore {
        batch.push(
            (0..d)
                .map(|j| sobol_burley::sample(i as u32 - 1, j as u32, opts.seed) as f64)
                .collect(),
        );
    }
    history.extend(run_batch(0, batch));
    let b = best_index(&history);
    let mut x: Vec<f64> = history[b].0.iter().map(|v| v.clamp(0.0, 1.0)).collect();
    let mut fx = history[b].1;
    let mut h = opts.step;
    let mut last_move: Option<Vec<f64>> = None;
    while history.len() < budget && h >= opts.min_step && d > 0 {
        let mut polls: Vec<Vec<f64>> = Vec::new();
        let push = |p: Vec<f64>, polls: &mut Vec<Vec<f64>>| {
            if p != x && !polls.contains(&p) {
                polls.push(p);
            }
        };
        if let Some(m) = &last_move {
            let p = x
                .iter()
                .zip(m)
                .map(|(a, b)| (a + b).clamp(0.0, 1.0))
                .collect();
            push(p, &mut polls);
        }
        for i in 0..d {
            for s in [1.0, -1.0] {
                let mut p = x.clone();
                p[i] = (x[i] + s * h).clamp(0.0, 1.0);
                push(p, &mut polls);
            }
        }
        polls.truncate(budget - history.len());
        if polls.is_empty() {
            h *= 0.5;
            last_move = None;
            continue;
        }
        let start = history.len();
        let res = run_batch(start, polls);
        let mut bi: Option<usize> = None;
        for (i, (_, e)) in res.iter().enumerate() {
            if e.better(bi.map_or(&fx, |b| &res[b].1)) {
                bi = Some(i);
            }
        }
        match bi {
            Some(i) => {
                let nx = res[i].0.clone();
                last_move = Some(nx.iter().zip(&x).map(|(a, b)| a - b).collect());
                x = nx;
                fx = res[i].1;
            }
            None => {
                h *= 0.5;
                last_move = None;
            }
        }
        history.extend(res);
    }
    history
}

/// The index of the best evaluation (the first of the best rank).
pub fn best_index(history: &[(Vec<f64>, Eval)]) -> usize {
    let mut b = 0;
    for (i, (_, e)) in history.iter().enumerate() {
        if e.better(&history[b].1) {
            b = i;
        }
    }
    b
}

/// The score of the runs of one reference: harmonic (no jumps) or with jumps.
pub fn run_score(m: &crate::sim::metrics::Metrics, has_jumps: bool, duration: f64) -> f64 {
    if m.stop != "horizon" {
        return DIVERGED_SCORE;
    }
    let resid = m.residual_vibration_m.unwrap_or(1.0) / 2.0e-4;
    let sat = 100.0 * m.saturated_fraction.unwrap_or(1.0);
    if has_jumps {
        m.settling_time_s.unwrap_or(duration) / 0.6
            + m.overshoot_fraction.unwrap_or(1.0) / 0.02
            + resid
            + sat
    } else {
        m.tip_rms_error_m.unwrap_or(1.0) / 1.0e-3 + resid + sat
    }
}

/// What every candidate is scored on: the references, the nominal plant and the draws.
pub struct Scorer {
    /// The context of the experiment (its controller section replaced per candidate).
    pub ctx: RunContext,
    /// The controller tuned.
    pub kind: ControllerKind,
    /// The references (with their draws: the reference itself may be uncertain).
    pub cases: Vec<(crate::controller::Reference, Vec<Draw>)>,
}

impl Scorer {
    /// The scorer of `kind` on the FE plant of `exp` with `draws` draws per reference from the
    /// tuning stream of `seed`.
    pub fn new(
        exp: &Experiment,
        kind: ControllerKind,
        references: &[ReferenceKind],
        draws: usize,
        seed: u64,
    ) -> McResult<Self> {
        let ctx = RunContext::new(exp, false)?;
        let dim = exp.uncertainty.dim();
        let mut cases = Vec::new();
        for &r in references {
            let base = exp.reference(r)?;
            let ds = (0..draws)
                .map(|k| {
                    let mut rng = run_rng(seed, stream::TUNE, k as u64);
                    let u: Vec<f64> = (0..dim).map(|_| rng.random::<f64>()).collect();
                    let mut d = draw_at(exp, &u, &base, k);
                    d.seed = run_seed(seed, stream::TUNE_NOISE, k as u64);
                    d
                })
                .collect();
            cases.push((base, ds));
        }
        Ok(Self { ctx, kind, cases })
    }

    /// Score a controller configuration.
    pub fn score(&self, cfg: &ControllerConfig) -> Eval {
        let failed = Eval {
            meets_bounds: false,
            score: FAILED_SCORE,
        };
        let mut ctx = self.ctx.clone();
        ctx.exp.controller = cfg.clone();
        match Baselines::design(&ctx.exp) {
            Ok(b) => ctx.baselines = b,
            Err(_) => return failed,
        }
        let e = &ctx.exp;
        let mut total = 0.0;
        let mut meets = true;
        for (reference, draws) in &self.cases {
            let has_jumps = !reference.jumps(e.sim.duration).is_empty();
            let one = |params: &crate::plant::PhysicalParams,
                       initial: &crate::plant::InitialConditions,
                       r: &crate::controller::Reference,
                       seed: u64|
             -> McResult<(f64, bool)> {
                let setup = ctx.setup(r.clone(), Vec::new(), seed);
                let mut p = ctx.plant(PlantKind::Fe, params)?;
                p.reset(initial);
                let mut c = ctx.controller(self.kind);
                let trace = crate::sim::simulate(p.as_mut(), c.as_mut(), &setup);
                let m = crate::sim::metrics::compute(
                    &trace,
                    r,
                    &e.metrics,
                    ctx.first_mode_hz,
                    e.plant.u_max,
                );
                let sat = saturated_fraction(&trace, e.plant.u_max, e.check.startup);
                let gt = !trace.stop.diverged()
                    && meets_ground_truth(
                        &m,
                        sat,
                        &e.check.ground_truth,
                        e.check.saturation_max,
                        has_jumps,
                    );
                Ok((run_score(&m, has_jumps, e.sim.duration), gt))
            };
            let Ok((nominal, gt)) = one(&e.plant, &e.sim.initial, reference, e.seed) else {
                return failed;
            };
            meets &= gt;
            let mut worst: f64 = 0.0;
            for d in draws {
                let Ok((s, _)) = one(&d.params, &d.initial, &d.reference, d.seed) else {
                    return failed;
                };
                worst = worst.max(s);
            }
            total += nominal + worst;
        }
        Eval {
            meets_bounds: meets,
            score: total,
        }
    }
}

/// One entry of `tune.json`'s `history`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct HistoryEntry {
    /// The parameter values (name -> value).
    pub params: BTreeMap<String, f64>,
    /// Every ground-truth bound met on the nominal plant.
    pub meets_bounds: bool,
    /// The score.
    pub score: f64,
}

/// `tune.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TuneResult {
    /// The controller tuned.
    pub controller: String,
    /// The evaluation budget.
    pub budget: usize,
    /// Draws per reference in the score.
    pub draws: usize,
    /// Evaluations made (at most the budget: the pattern search may converge first).
    pub evaluations: usize,
    /// The best score.
    pub best_score: f64,
    /// The best parameters (name -> value).
    pub best: BTreeMap<String, f64>,
    /// Every evaluation in order.
    pub history: Vec<HistoryEntry>,
}

/// What `mmi tune` runs.
#[derive(Clone, Debug)]
pub struct TuneSpec {
    /// The controller.
    pub controller: ControllerKind,
    /// Evaluations.
    pub budget: usize,
    /// Draws per reference.
    pub draws: usize,
    /// The references scored.
    pub references: Vec<ReferenceKind>,
    /// MMI's exponents searched too.
    pub exponents: bool,
    /// Seed of the draws and the Sobol points.
    pub seed: u64,
}

/// Run a tuning; returns `tune.json` and the best controller configuration.
pub fn tune(
    exp: &Experiment,
    spec: &TuneSpec,
    progress: &dyn Progress,
) -> McResult<(TuneResult, ControllerConfig)> {
    let kind = spec.controller;
    let space = space(kind, spec.exponents && kind == ControllerKind::Mmi);
    let names: Vec<&str> = space.iter().map(|p| p.name).collect();
    let scorer = Scorer::new(exp, kind, &spec.references, spec.draws, spec.seed)
        .step("setting up the tuning")?;
    let v0 = read(&exp.controller, kind, &names, &exp.plant);
    let x0: Vec<f64> = space.iter().zip(&v0).map(|(p, &v)| p.unit(v)).collect();
    let values_at = |i: usize, x: &[f64]| -> Vec<f64> {
        if i == 0 {
            v0.clone()
        } else {
            space.iter().zip(x).map(|(p, &u)| p.at(u)).collect()
        }
    };
    let cfg_at = |i: usize, x: &[f64]| -> ControllerConfig {
        let mut c = exp.controller.clone();
        if i > 0 {
            write(&mut c, kind, &names, &values_at(i, x), &exp.plant);
        }
        c
    };
    let bar = progress.bar(spec.budget as u64, "evaluations");
    let seed = (spec.seed ^ (spec.seed >> 32)) as u32;
    let hist = minimize(
        space.len(),
        x0,
        &SearchOptions::new(spec.budget, seed),
        |i, x| {
            let e = scorer.score(&cfg_at(i, x));
            bar.inc(1);
            e
        },
    );
    bar.finish();
    let b = best_index(&hist);
    let named = |i: usize, x: &[f64]| -> BTreeMap<String, f64> {
        names
            .iter()
            .zip(values_at(i, x))
            .map(|(n, v)| (n.to_string(), v))
            .collect()
    };
    let history: Vec<HistoryEntry> = hist
        .iter()
        .enumerate()
        .map(|(i, (x, e))| HistoryEntry {
            params: named(i, x),
            meets_bounds: e.meets_bounds,
            score: e.score,
        })
        .collect();
    let result = TuneResult {
        controller: kind.as_str().to_string(),
        budget: spec.budget,
        draws: spec.draws,
        evaluations: hist.len(),
        best_score: hist[b].1.score,
        best: named(b, &hist[b].0),
        history,
    };
    Ok((result, cfg_at(b, &hist[b].0)))
}

/// `best.toml`: the `[controller.NAME]` section of the best set, to paste into an experiment.
/// (ZV and ZVD: their own section, from `[controller.pd]` and `[controller.shaper]` on the
/// `nominal` model when the experiment has none.)
pub fn best_toml(
    kind: ControllerKind,
    cfg: &ControllerConfig,
    r: &TuneResult,
    nominal: &crate::plant::PhysicalParams,
) -> String {
    let section = match kind {
        ControllerKind::Mmi => toml::Value::try_from(&cfg.mmi),
        ControllerKind::Pd => toml::Value::try_from(cfg.pd),
        ControllerKind::Zv | ControllerKind::Zvd => {
            toml::Value::try_from(shaped_of(cfg, kind, nominal))
        }
        ControllerKind::Lqr => toml::Value::try_from(cfg.lqr),
        ControllerKind::Mpc => toml::Value::try_from(cfg.mpc),
    }
    .expect("controller parameters serialize");
    let mut inner = toml::Table::new();
    inner.insert(kind.as_str().to_string(), section);
    let mut outer = toml::Table::new();
    outer.insert("controller".into(), toml::Value::Table(inner));
    format!(
        "# mmi tune --controller {}: best_score {} after {} evaluations ({} draws)\n{}",
        kind.as_str(),
        r.best_score,
        r.evaluations,
        r.draws,
        toml::to_string(&outer).expect("a table serializes")
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ok(score: f64) -> Eval {
        Eval {
            meets_bounds: true,
            score,
        }
    }

    fn run(d: usize, budget: usize, x0: Vec<f64>, f: impl Fn(&[f64]) -> f64 + Sync) -> Vec<f64> {
        let h = minimize(d, x0, &SearchOptions::new(budget, 7), |_, x| ok(f(x)));
        assert!(h.len() <= budget);
        h[best_index(&h)].0.clone()
    }

    #[test]
    fn finds_the_minimum_of_a_shifted_quadratic() {
        // minimum at c, inside the box, anisotropic scales; tolerance 1e-3 per coordinate
        let c = [0.31, 0.77, 0.52, 0.13];
        let f = |x: &[f64]| {
            x.iter()
                .zip(c)
                .enumerate()
                .map(|(i, (a, b))| (i + 1) as f64 * (a - b).powi(2))
                .sum()
        };
        let x = run(4, 600, vec![0.9; 4], f);
        for (a, b) in x.iter().zip(c) {
            assert!((a - b).abs() < 1e-3, "{x:?} vs {c:?}");
        }
    }

    #[test]
    fn follows_the_rosenbrock_valley() {
        // Rosenbrock on [-2, 2]^2 mapped to the unit square, minimum at (1, 1): u = 0.75
        let f = |u: &[f64]| {
            let (x, y) = (4.0 * u[0] - 2.0, 4.0 * u[1] - 2.0);
            (1.0 - x).powi(2) + 100.0 * (y - x * x).powi(2)
        };
        let x = run(2, 3000, vec![0.1, 0.9], f);
        let (a, b) = (4.0 * x[0] - 2.0, 4.0 * x[1] - 2.0);
        assert!(
            (a - 1.0).abs() < 0.02 && (b - 1.0).abs() < 0.04,
            "({a}, {b})"
        );
    }

    #[test]
    fn finds_an_optimum_on_a_face_of_the_box() {
        // the unconstrained minimum at x0 = -0.3 lies outside: the box's optimum is on the
        // face x0 = 0, at (0, 0.4, 0.6)
        let f = |x: &[f64]| (x[0] + 0.3).powi(2) + (x[1] - 0.4).powi(2) + (x[2] - 0.6).powi(2);
        let x = run(3, 400, vec![0.5; 3], f);
        assert_eq!(x[0], 0.0, "{x:?}");
        assert!(
            (x[1] - 0.4).abs() < 1e-3 && (x[2] - 0.6).abs() < 1e-3,
            "{x:?}"
        );
    }

    #[test]
    fn the_best_is_never_worse_than_candidate_0() {
        // candidate 0 at the optimum: nothing beats it, and the best is candidate 0
        let f = |x: &[f64]| (x[0] - 0.5).powi(2) + (x[1] - 0.5).powi(2);
        let h = minimize(2, vec![0.5, 0.5], &SearchOptions::new(50, 3), |_, x| {
            ok(f(x))
        });
        assert_eq!(best_index(&h), 0);
        assert!(h.iter().all(|(_, e)| e.score >= h[0].1.score));
    }

    #[test]
    fn a_candidate_missing_a_bound_ranks_behind() {
        let a = Eval {
            meets_bounds: false,
            score: 0.1,
        };
        assert!(ok(100.0).better(&a));
        assert!(!a.better(&ok(100.0)));
        assert!(ok(1.0).better(&ok(2.0)));
        assert!(!ok(f64::NAN).better(&ok(2.0)));
    }

    #[test]
    fn the_search_is_independent_of_the_thread_count() {
        let f = |x: &[f64]| (x[0] - 0.2).powi(2) + (x[1] * 3.0).sin() + x[2];
        let go = |threads| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| {
                    minimize(3, vec![0.5; 3], &SearchOptions::new(120, 11), |_, x| {
                        ok(f(x))
                    })
                })
        };
        assert_eq!(go(1), go(2));
    }

    #[test]
    fn parameter_maps_round_trip() {
        for kind in ControllerKind::ALL {
            for p in space(kind, true) {
                assert!(p.lo < p.hi && (!p.log || p.lo > 0.0), "{}", p.name);
                for u in [0.0, 0.3, 1.0] {
                    assert!((p.unit(p.at(u)) - u).abs() < 1e-12, "{}", p.name);
                }
            }
        }
    }

    #[test]
    fn read_and_write_agree_for_every_controller() {
        let exp =
            Experiment::load(std::path::Path::new("experiments/paper.toml")).expect("paper.toml");
        for kind in ControllerKind::ALL {
            let sp = space(kind, true);
            let names: Vec<&str> = sp.iter().map(|p| p.name).collect();
            let v: Vec<f64> = sp.iter().map(|p| p.at(0.37)).collect();
            let mut c = exp.controller.clone();
            write(&mut c, kind, &names, &v, &exp.plant);
            let back = read(&c, kind, &names, &exp.plant);
            for ((n, a), b) in names.iter().zip(&v).zip(&back) {
                assert!(
                    (a - b).abs() <= 1e-12 * a.abs(),
                    "{}: {n} {a} {b}",
                    kind.as_str()
                );
            }
        }
    }
}
