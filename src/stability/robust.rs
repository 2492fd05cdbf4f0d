//! The Theorem 2 analysis (SPEC section 4): the uncertainty box, the typed errors, the result
//! types that `mmi check` writes into `check.json` (`robust`), and the drivers that evaluate
//! both levels over the box: `[inf alpha, sup alpha]`, `sup |beta|`, the ultimate bound
//! `r_ult = sup |beta| / (1 - sup |alpha|)`, the verdict `-1 < inf alpha <= sup alpha < 1`, the
//! empirical residual beside it, the robustness margin and the worst-case parameters.
use super::level_a::{self, ActuatorState, BaseState, Design};
use super::level_b::{self, LevelBOptions, RunB, Snapshot};
use super::search::{self, Margin, SearchOptions, SearchResult};
use crate::controller::mmi::{MmiController, MmiParams};
use crate::plant::rigid::RigidPlant;
use crate::plant::PhysicalParams;
use crate::sim::{SimSetup, Trace};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Errors of the robust-stability analysis, with the numbers that caused them.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum RobustError {
    /// A parameter name that [`PhysicalParams`] does not have.
    #[error("unknown physical parameter `{name}`")]
    UnknownParameter {
        /// The name given.
        name: String,
    },
    /// A box bound that is not finite or not ordered `lo <= nominal <= hi`.
    #[error("bad bound for `{name}`: lo = {lo}, hi = {hi} (need finite lo <= nominal <= hi)")]
    BadBound {
        /// Parameter or coordinate.
        name: String,
        /// Lower bound.
        lo: f64,
        /// Upper bound.
        hi: f64,
    },
    /// Vectors whose lengths must agree.
    #[error("{what}: expected length {expected}, got {got}")]
    LengthMismatch {
        /// What was compared.
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// Length given.
        got: usize,
    },
    /// A scaling factor that is negative or not finite.
    #[error("bad box scaling factor {factor} (need finite and >= 0)")]
    BadFactor {
        /// The factor given.
        factor: f64,
    },
    /// Every objective evaluation returned NaN or infinity.
    #[error("no finite objective value in {evaluations} evaluations")]
    NoFiniteValue {
        /// Evaluations made.
        evaluations: usize,
    },
    /// A trace too short for the one-step maps.
    #[error("trace has {len} samples, need at least {need}")]
    TraceTooShort {
        /// Samples in the trace.
        len: usize,
        /// Samples needed.
        need: usize,
    },
    /// No state to evaluate.
    #[error("empty envelope: no {what} to evaluate (check t_from and the run length)")]
    EmptyEnvelope {
        /// What was empty.
        what: &'static str,
    },
    /// Level B replays the loop and needs noise-free true-state sensors.
    #[error("level B needs noise-free, unquantized sensors with the true tip deflection")]
    UnsupportedSensors,
    /// An analysis option out of its range.
    #[error("option `{name}` = {value}: {reason}")]
    BadOption {
        /// Option name.
        name: &'static str,
        /// Value given.
        value: f64,
        /// The rule it breaks.
        reason: &'static str,
    },
    /// The experiment could not give the reference asked for.
    #[error("experiment: {reason}")]
    Experiment {
        /// Why.
        reason: String,
    },
    /// The replayed loop left the recorded trace.
    #[error(
        "replay differs from the trace at t = {t} s: x' recorded {recorded}, replayed {replayed}"
    )]
    ReplayMismatch {
        /// Time, s.
        t: f64,
        /// Recorded cart velocity, m/s.
        recorded: f64,
        /// Replayed cart velocity, m/s.
        replayed: f64,
    },
}

/// The uncertainty box `P`: per uncertain physical parameter its nominal value and bounds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ParamBox {
    /// Parameter names (as in [`PhysicalParams::NAMES`]).
    pub names: Vec<String>,
    /// Nominal values (the controller's).
    pub nominal: Vec<f64>,
    /// Lower bounds.
    pub lo: Vec<f64>,
    /// Upper bounds.
    pub hi: Vec<f64>,
}

impl ParamBox {
    /// A box from explicit bounds, validated.
    pub fn new(
        names: Vec<String>,
        nominal: Vec<f64>,
        lo: Vec<f64>,
        hi: Vec<f64>,
    ) -> Result<Self, RobustError> {
        let b = Self {
            names,
            nominal,
            lo,
            hi,
        };
        b.validate()?;
        Ok(b)
    }

    /// `nominal * (1 +- percent / 100)` for every `(name, percent)`, nominal from `base`.
    pub fn from_percent(base: &PhysicalParams, spec: &[(&str, f64)]) -> Result<Self, RobustError> {
        let mut names = Vec::new();
        let (mut nominal, mut lo, mut hi) = (Vec::new(), Vec::new(), Vec::new());
        for &(name, pct) in spec {
            let v = base
                .get(name)
                .ok_or_else(|| RobustError::UnknownParameter {
                    name: name.to_string(),
                })?;
            let w = (v * pct / 100.0).abs();
            names.push(name.to_string());
            nominal.push(v);
            lo.push(v - w);
            hi.push(v + w);
        }
        Self::new(names, nominal, lo, hi)
    }

    /// The same percentage on every name.
    pub fn uniform_percent(
        base: &PhysicalParams,
        names: &[&str],
        pct: f64,
    ) -> Result<Self, RobustError> {
        let spec: Vec<(&str, f64)> = names.iter().map(|&n| (n, pct)).collect();
        Self::from_percent(base, &spec)
    }

    /// Check names, lengths and `lo <= nominal <= hi`, all finite.
    pub fn validate(&self) -> Result<(), RobustError> {
        let n = self.names.len();
        for (what, len) in [
            ("box nominal", self.nominal.len()),
            ("box lo", self.lo.len()),
            ("box hi", self.hi.len()),
        ] {
            if len != n {
                return Err(RobustError::LengthMismatch {
                    what,
                    expected: n,
                    got: len,
                });
            }
        }
        let probe = PhysicalParams::NAMES;
        for i in 0..n {
            if !probe.contains(&self.names[i].as_str()) {
                return Err(RobustError::UnknownParameter {
                    name: self.names[i].clone(),
                });
            }
            let (l, v, h) = (self.lo[i], self.nominal[i], self.hi[i]);
            if !(l.is_finite() && v.is_finite() && h.is_finite() && l <= v && v <= h) {
                return Err(RobustError::BadBound {
                    name: self.names[i].clone(),
                    lo: l,
                    hi: h,
                });
            }
        }
        Ok(())
    }

    /// Dimension.
    pub fn dim(&self) -> usize {
        self.names.len()
    }

    /// The box scaled about its nominal point by `factor` (0: the point, 1: the box itself).
    pub fn scaled(&self, factor: f64) -> Result<Self, RobustError> {
        if !(factor.is_finite() && factor >= 0.0) {
            return Err(RobustError::BadFactor { factor });
        }
        let lo = (0..self.dim())
            .map(|i| self.nominal[i] - factor * (self.nominal[i] - self.lo[i]))
            .collect();
        let hi = (0..self.dim())
            .map(|i| self.nominal[i] + factor * (self.hi[i] - self.nominal[i]))
            .collect();
        Ok(Self {
            lo,
            hi,
            ..self.clone()
        })
    }

    /// The largest scaling that keeps every bound on the nominal value's side of zero (a mass
    /// or stiffness scaled through zero is no longer a plant).
    pub fn sign_preserving_limit(&self) -> f64 {
        let mut lim = f64::INFINITY;
        for i in 0..self.dim() {
            let v = self.nominal[i];
            let w = if v > 0.0 {
                v - self.lo[i]
            } else {
                self.hi[i] - v
            };
            if v != 0.0 && w > 0.0 {
                lim = lim.min(v.abs() / w);
            }
        }
        lim
    }

    /// `base` with the box's parameters set to `x`.
    pub fn apply(&self, base: &PhysicalParams, x: &[f64]) -> PhysicalParams {
        let mut p = base.clone();
        for (name, &v) in self.names.iter().zip(x) {
            if let Some(slot) = p.get_mut(name) {
                *slot = v;
            }
        }
        p
    }

    /// The named parameter point `x` (worst cases).
    pub fn point(&self, x: &[f64]) -> BTreeMap<String, f64> {
        self.names.iter().cloned().zip(x.iter().copied()).collect()
    }

    /// Is `p` inside the box (every named parameter within its bounds)?
    pub fn contains(&self, p: &PhysicalParams) -> bool {
        (0..self.dim()).all(|i| {
            p.get(&self.names[i])
                .is_some_and(|v| v >= self.lo[i] && v <= self.hi[i])
        })
    }
}

/// A sliding module.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Module {
    /// The base sliding mode (P8-P13).
    Base,
    /// The actuator sliding mode (P16-P17).
    Actuator,
}

/// Theorem 2's numbers for one sliding module at one level.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModuleBound {
    /// `inf alpha` over P x Z.
    pub alpha_inf: f64,
    /// `sup alpha` over P x Z.
    pub alpha_sup: f64,
    /// `sup |beta|` over P x Z (Z: the visited nominal states).
    pub beta_sup: f64,
    /// Ultimate bound `sup |beta| / (1 - sup |alpha|)`; `None` when `sup |alpha| >= 1`.
    pub bound: Option<f64>,
    /// Empirical Monte Carlo maximum of `|s(k+1) - alpha s(k)|` over the draws whose states
    /// stayed in the envelope (level A: the per-coordinate box of Z widened by
    /// [`RobustOptions::envelope_slack`]; level B: every draw), the number `beta_sup` and
    /// `beta_sup_box` must dominate.
    pub empirical_max: Option<f64>,
    /// The same over every draw (chattering and saturated ones included).
    pub empirical_max_all: Option<f64>,
    /// Draws counted in [`Self::empirical_max`].
    pub draws_in_envelope: usize,
    /// `-1 < inf alpha <= sup alpha < 1`.
    pub pass: bool,
    /// `sup |beta|` over P x (the per-coordinate box of Z), when computed.
    pub beta_sup_box: Option<f64>,
    /// Ultimate bound with [`Self::beta_sup_box`].
    pub bound_box: Option<f64>,
    /// `sup |s|` over the visited nominal states (the envelope's extent along `s`).
    pub s_envelope: f64,
    /// Does the `r_ult` ball lie inside the envelope (`bound <= sup |s|` visited)?
    pub ball_inside: Option<bool>,
    /// Parameters where `|alpha|` comes closest to 1 (the binding side).
    pub worst_case: BTreeMap<String, f64>,
    /// `alpha` there.
    pub worst_alpha: f64,
    /// Random-sampling alone for `sup alpha`, `inf alpha` (the search is never below it).
    pub sampling_alpha: (f64, f64),
}

/// Both sliding modules at one level.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModuleBounds {
    /// Base sliding mode.
    pub base: ModuleBound,
    /// Actuator sliding mode.
    pub actuator: ModuleBound,
}

/// Robustness margins: the largest box scaling for which each module's verdict still holds.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModuleMargins {
    /// Base.
    pub base: Margin,
    /// Actuator.
    pub actuator: Margin,
}

/// Margins at both levels (level B only when asked: each step is a full box search).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Margins {
    /// Level A.
    pub level_a: ModuleMargins,
    /// Level B over the nominal states.
    pub level_b: Option<ModuleMargins>,
}

/// The overall worst case: the level and module whose `|alpha|` comes closest to 1.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WorstCase {
    /// `"level_a"` or `"level_b"`.
    pub level: String,
    /// Module.
    pub module: Module,
    /// `alpha` there.
    pub alpha: f64,
    /// The parameters.
    pub params: BTreeMap<String, f64>,
}

/// The per-coordinate box of the visited states of one module.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CoordBox {
    /// Coordinate names.
    pub names: Vec<String>,
    /// Lower ends.
    pub lo: Vec<f64>,
    /// Upper ends.
    pub hi: Vec<f64>,
}

/// The envelope `Z`: what states the bounds hold over.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Envelope {
    /// Level-A states (visited nominal samples) per module.
    pub level_a_states: usize,
    /// Level-B snapshots of the nominal run for `alpha_B` (`beta_B` uses every
    /// `stride_b_beta`-th sample).
    pub level_b_states: usize,
    /// From this time on, s.
    pub t_from: f64,
    /// Per-coordinate box of the base's level-A states.
    pub base_box: CoordBox,
    /// Per-coordinate box of the actuator's level-A states.
    pub actuator_box: CoordBox,
    /// Draws whose level-A states stayed in the (widened) per-coordinate boxes (base, actuator).
    pub draws_in_box: (usize, usize),
    /// Per draw, in order: did it stay in the base's and the actuator's envelope?
    pub draw_in_envelope: Vec<(bool, bool)>,
    /// Per-coordinate box of the plant states `[x, x', y, y', F, F']` of the level-B snapshots
    /// (the controller's internal state is part of each snapshot too, not boxed).
    pub level_b_state_box: Option<CoordBox>,
}

/// Level B per run: its own states.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LevelBRuns {
    /// One entry per draw, in order; `None` for a draw that ended (diverged) before any
    /// instant could be evaluated.
    pub runs: Vec<Option<RunB>>,
    /// Draws whose base `max alpha_B < 1`.
    pub base_pass: usize,
    /// Draws whose actuator `max alpha_B < 1`.
    pub actuator_pass: usize,
}

/// The whole Theorem 2 result (`robust` in `check.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RobustReport {
    /// Level A, the paper's: each module alone.
    pub level_a: ModuleBounds,
    /// Level B: the closed loop over P at the nominal states.
    pub level_b: ModuleBounds,
    /// Level B on each draw's own states (empty without draws).
    pub level_b_runs: LevelBRuns,
    /// Robustness margins.
    pub margin: Margins,
    /// The overall worst case.
    pub worst_case: WorstCase,
    /// The envelope.
    pub envelope: Envelope,
    /// Both levels pass over P at the nominal states.
    pub pass: bool,
}

/// Options of the analysis.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RobustOptions {
    /// Search options of every sup and inf.
    pub search: SearchOptions,
    /// Lighter search options for level B (each evaluation is a closed-loop step per state).
    pub search_b: SearchOptions,
    /// States from this time on, s (after the start-up transient).
    pub t_from: f64,
    /// Level-A states: every this many samples.
    pub stride_a: usize,
    /// Level-B nominal snapshots for `alpha_B`: every this many samples.
    pub stride_b: usize,
    /// Level-B nominal snapshots for `beta_B`: every this many samples (denser: `beta_B` peaks
    /// in the few samples after a reference jump, which a sparse set misses).
    pub stride_b_beta: usize,
    /// Level B per run: every this many samples.
    pub stride_run_b: usize,
    /// Finite-difference options of level B.
    pub level_b: LevelBOptions,
    /// Largest box scaling tried by the margin bisection (clipped to the sign-preserving one).
    pub margin_max: f64,
    /// Relative tolerance of the margin.
    pub margin_tol: f64,
    /// Also bound `beta` over the per-coordinate box of Z (a joint search, costlier).
    pub box_envelope: bool,
    /// Also bisect the level-B margins.
    pub level_b_margin: bool,
    /// A draw stays in the level-A envelope when each of its state coordinates lies in the
    /// nominal per-coordinate box widened by this fraction of the box width on each side (a
    /// strict box rejects every draw: some coordinate always moves a little).
    pub envelope_slack: f64,
}

impl Default for RobustOptions {
    fn default() -> Self {
        Self {
            search: SearchOptions::default(),
            search_b: SearchOptions {
                starts: 6,
                evals_per_start: 120,
                max_vertex_dim: 8,
                samples: 256,
                ..SearchOptions::default()
            },
            t_from: 0.5,
            stride_a: 10,
            stride_b: 100,
            stride_b_beta: 20,
            stride_run_b: 20,
            level_b: LevelBOptions::default(),
            margin_max: 8.0,
            margin_tol: 1e-3,
            box_envelope: true,
            level_b_margin: false,
            envelope_slack: 0.25,
        }
    }
}

impl RobustOptions {
    /// Check the numeric options (finite-difference steps positive, tolerances and the margin
    /// cap positive, slack non-negative).
    pub fn validate(&self) -> Result<(), RobustError> {
        let pos = [
            ("level_b.eps_velocity", self.level_b.eps_velocity),
            ("level_b.eps_force_rate", self.level_b.eps_force_rate),
            ("margin_max", self.margin_max),
            ("margin_tol", self.margin_tol),
            ("search.step_tol", self.search.step_tol),
            ("search_b.step_tol", self.search_b.step_tol),
        ];
        for (name, value) in pos {
            if !(value.is_finite() && value > 0.0) {
                return Err(RobustError::BadOption {
                    name,
                    value,
                    reason: "must be finite and > 0",
                });
            }
        }
        if !(self.envelope_slack.is_finite() && self.envelope_slack >= 0.0) {
            return Err(RobustError::BadOption {
                name: "envelope_slack",
                value: self.envelope_slack,
                reason: "must be finite and >= 0",
            });
        }
        if !self.t_from.is_finite() {
            return Err(RobustError::BadOption {
                name: "t_from",
                value: self.t_from,
                reason: "must be finite",
            });
        }
        if self.level_b.substeps == 0 {
            return Err(RobustError::BadOption {
                name: "level_b.substeps",
                value: 0.0,
                reason: "must be >= 1",
            });
        }
        Ok(())
    }
}

/// `sup |beta| / (1 - sup |alpha|)` when the contraction holds.
pub fn ultimate_bound(alpha_inf: f64, alpha_sup: f64, beta_sup: f64) -> Option<f64> {
    let a = alpha_inf.abs().max(alpha_sup.abs());
    (a < 1.0).then(|| beta_sup / (1.0 - a))
}

/// The verdict `-1 < inf alpha <= sup alpha < 1`.
pub fn verdict(alpha_inf: f64, alpha_sup: f64) -> bool {
    -1.0 < alpha_inf && alpha_inf <= alpha_sup && alpha_sup < 1.0
}

/// `[inf, sup]` of `f` over the box, with both search results.
pub fn alpha_range<F: Fn(&[f64]) -> f64 + Sync>(
    f: &F,
    pbox: &ParamBox,
    opts: &SearchOptions,
) -> Result<(SearchResult, SearchResult), RobustError> {
    let inf = search::minimize(f, &pbox.lo, &pbox.hi, opts)?;
    let sup = search::maximize(f, &pbox.lo, &pbox.hi, opts)?;
    Ok((inf, sup))
}

/// Level-A `alpha` of a module at box point `x`, extreme over the states (`max` or `min`).
fn alpha_a(
    module: Module,
    pbox: &ParamBox,
    p0: &PhysicalParams,
    d: &Design,
    base: &[BaseState],
    x: &[f64],
    take_max: bool,
) -> f64 {
    let p = pbox.apply(p0, x);
    let pick = |a: f64, b: f64| if take_max { a.max(b) } else { a.min(b) };
    let init = if take_max {
        f64::NEG_INFINITY
    } else {
        f64::INFINITY
    };
    match module {
        Module::Base => base
            .iter()
            .map(|z| level_a::base_alpha(&p, p0, d, z))
            .fold(init, pick),
        Module::Actuator => level_a::actuator_alpha(&p, p0, d),
    }
}

/// Level-A margin of a module: bisection on the box scaling.
pub fn level_a_margin(
    module: Module,
    pbox: &ParamBox,
    p0: &PhysicalParams,
    d: &Design,
    base: &[BaseState],
    opts: &RobustOptions,
) -> Result<Margin, RobustError> {
    let cap = opts.margin_max.min(0.999 * pbox.sign_preserving_limit());
    search::bisect_margin(
        |factor| {
            let b = pbox.scaled(factor)?;
            let inf = search::minimize(
                &|x: &[f64]| alpha_a(module, &b, p0, d, base, x, false),
                &b.lo,
                &b.hi,
                &opts.search,
            )?;
            let sup = search::maximize(
                &|x: &[f64]| alpha_a(module, &b, p0, d, base, x, true),
                &b.lo,
                &b.hi,
                &opts.search,
            )?;
            Ok(verdict(inf.value, sup.value))
        },
        cap,
        opts.margin_tol,
    )
}

fn coord_box<const N: usize>(names: [&str; N], pts: &[[f64; N]]) -> CoordBox {
    let mut lo = vec![f64::INFINITY; N];
    let mut hi = vec![f64::NEG_INFINITY; N];
    for p in pts {
        for i in 0..N {
            lo[i] = lo[i].min(p[i]);
            hi[i] = hi[i].max(p[i]);
        }
    }
    CoordBox {
        names: names.iter().map(|s| s.to_string()).collect(),
        lo,
        hi,
    }
}

fn in_box(b: &CoordBox, a: &[f64], slack: f64) -> bool {
    a.iter().enumerate().all(|(i, &v)| {
        let w = slack * (b.hi[i] - b.lo[i]) + 1e-12 * (b.lo[i].abs() + b.hi[i].abs());
        v >= b.lo[i] - w && v <= b.hi[i] + w
    })
}

/// The binding side of `[inf, sup]`: the search result whose `|alpha|` is nearest 1.
fn binding<'a>(inf: &'a SearchResult, sup: &'a SearchResult) -> &'a SearchResult {
    if 1.0 + inf.value < 1.0 - sup.value {
        inf
    } else {
        sup
    }
}

/// A nominal run and the Monte Carlo draws the analysis reads.
pub struct Runs<'a> {
    /// Nominal parameters (the controller's model).
    pub p0: &'a PhysicalParams,
    /// The MMI parameter set.
    pub mmi: &'a MmiParams,
    /// The loop's setup (reference, sample period, sensors).
    pub setup: &'a SimSetup,
    /// The plant's initial conditions.
    pub initial: crate::plant::InitialConditions,
    /// The nominal run's trace.
    pub nominal: &'a Trace,
    /// Draws: their true parameters and traces (same setup).
    pub draws: &'a [(PhysicalParams, Trace)],
    /// The traces come from the rigid plant (level B per run then checks its replay against
    /// them); false for another plant (FE), whose draws level B replays on the rigid plant.
    pub rigid_traces: bool,
}

/// Level A for both modules over the box (with the states of the nominal run as `Z`).
pub fn level_a(
    pbox: &ParamBox,
    runs: &Runs,
    opts: &RobustOptions,
) -> Result<(ModuleBounds, ModuleMargins, Envelope), RobustError> {
    let p0 = runs.p0;
    let t_s = runs.setup.sample_period;
    let db = Design::base(runs.mmi, t_s);
    let da = Design::actuator(runs.mmi, t_s);
    let zb = level_a::base_states(runs.nominal, runs.mmi, p0, opts.t_from, opts.stride_a)?;
    let za = level_a::actuator_states(runs.nominal, runs.mmi, p0, opts.t_from, opts.stride_a)?;
    if zb.is_empty() || za.is_empty() {
        return Err(RobustError::EmptyEnvelope {
            what: "level-A states",
        });
    }
    let bb: Vec<[f64; BaseState::N]> = zb.iter().map(|z| z.to_array()).collect();
    let ba: Vec<[f64; ActuatorState::N]> = za.iter().map(|z| z.to_array()).collect();
    let base_box = coord_box(BaseState::NAMES, &bb);
    let actuator_box = coord_box(ActuatorState::NAMES, &ba);

    // draws: residuals on their own states, and whether those stayed in the envelope box
    // (in envelope, all) per module
    let mut emp = [(None::<f64>, None::<f64>); 2];
    let mut in_env = (0usize, 0usize);
    let mut flags = Vec::with_capacity(runs.draws.len());
    for (p, tr) in runs.draws {
        // a draw that diverged before it had states is counted outside the envelope, never
        // aborts the analysis
        let (Ok(sb), Ok(sa)) = (
            level_a::base_states(tr, runs.mmi, p, opts.t_from, opts.stride_a),
            level_a::actuator_states(tr, runs.mmi, p, opts.t_from, opts.stride_a),
        ) else {
            flags.push((false, false));
            continue;
        };
        let rb = sb
            .iter()
            .map(|z| (z.s_next_residual(p, p0, &db)).abs())
            .fold(0.0, f64::max);
        let ra = sa
            .iter()
            .map(|z| (z.s_next_residual(p, p0, &da)).abs())
            .fold(0.0, f64::max);
        let slack = opts.envelope_slack;
        let ib = sb.iter().all(|z| in_box(&base_box, &z.to_array(), slack));
        let ia = sa
            .iter()
            .all(|z| in_box(&actuator_box, &z.to_array(), slack));
        let upd = |e: &mut (Option<f64>, Option<f64>), r: f64, inside: bool| {
            e.1 = Some(e.1.unwrap_or(0.0).max(r));
            if inside {
                e.0 = Some(e.0.unwrap_or(0.0).max(r));
            }
        };
        upd(&mut emp[0], rb, ib);
        upd(&mut emp[1], ra, ia);
        flags.push((ib, ia));
        in_env.0 += usize::from(ib);
        in_env.1 += usize::from(ia);
    }

    let mut out = Vec::new();
    for module in [Module::Base, Module::Actuator] {
        let d = if module == Module::Base { db } else { da };
        let (inf, sup) = (
            search::minimize(
                &|x: &[f64]| alpha_a(module, pbox, p0, &d, &zb, x, false),
                &pbox.lo,
                &pbox.hi,
                &opts.search,
            )?,
            search::maximize(
                &|x: &[f64]| alpha_a(module, pbox, p0, &d, &zb, x, true),
                &pbox.lo,
                &pbox.hi,
                &opts.search,
            )?,
        );
        let beta_at = |p: &PhysicalParams| -> f64 {
            match module {
                Module::Base => zb
                    .iter()
                    .map(|z| level_a::base_beta(p, p0, &d, z).abs())
                    .fold(0.0, f64::max),
                Module::Actuator => za
                    .iter()
                    .map(|z| level_a::actuator_beta(p, p0, &d, z).abs())
                    .fold(0.0, f64::max),
            }
        };
        let beta = search::maximize(
            &|x: &[f64]| beta_at(&pbox.apply(p0, x)),
            &pbox.lo,
            &pbox.hi,
            &opts.search,
        )?;
        let beta_box = if opts.box_envelope {
            let cb = if module == Module::Base {
                &base_box
            } else {
                &actuator_box
            };
            let np = pbox.dim();
            let lo: Vec<f64> = pbox.lo.iter().chain(&cb.lo).copied().collect();
            let hi: Vec<f64> = pbox.hi.iter().chain(&cb.hi).copied().collect();
            let f = |x: &[f64]| -> f64 {
                let p = pbox.apply(p0, &x[..np]);
                match module {
                    Module::Base => {
                        level_a::base_beta(&p, p0, &d, &BaseState::from_array(&x[np..])).abs()
                    }
                    Module::Actuator => {
                        level_a::actuator_beta(&p, p0, &d, &ActuatorState::from_array(&x[np..]))
                            .abs()
                    }
                }
            };
            // never below the visited states: they lie in the box
            Some(
                search::maximize(&f, &lo, &hi, &opts.search)?
                    .value
                    .max(beta.value),
            )
        } else {
            None
        };
        let s_env = match module {
            Module::Base => zb.iter().map(|z| z.s.abs()).fold(0.0, f64::max),
            Module::Actuator => za.iter().map(|z| z.s.abs()).fold(0.0, f64::max),
        };
        let bound = ultimate_bound(inf.value, sup.value, beta.value);
        let w = binding(&inf, &sup);
        out.push(ModuleBound {
            alpha_inf: inf.value,
            alpha_sup: sup.value,
            beta_sup: beta.value,
            bound,
            empirical_max: emp[usize::from(module == Module::Actuator)].0,
            empirical_max_all: emp[usize::from(module == Module::Actuator)].1,
            draws_in_envelope: if module == Module::Base {
                in_env.0
            } else {
                in_env.1
            },
            pass: verdict(inf.value, sup.value),
            beta_sup_box: beta_box,
            bound_box: beta_box.and_then(|b| ultimate_bound(inf.value, sup.value, b)),
            s_envelope: s_env,
            ball_inside: bound.map(|r| r <= s_env),
            worst_case: pbox.point(&w.argmax),
            worst_alpha: w.value,
            sampling_alpha: (inf.sampling_value, sup.sampling_value),
        });
    }
    let actuator = out
        .pop()
        .ok_or(RobustError::EmptyEnvelope { what: "modules" })?;
    let base = out
        .pop()
        .ok_or(RobustError::EmptyEnvelope { what: "modules" })?;
    let margins = ModuleMargins {
        base: level_a_margin(Module::Base, pbox, p0, &db, &zb, opts)?,
        actuator: level_a_margin(Module::Actuator, pbox, p0, &da, &zb, opts)?,
    };
    let env = Envelope {
        level_a_states: zb.len(),
        level_b_states: 0,
        t_from: opts.t_from,
        base_box,
        actuator_box,
        draws_in_box: in_env,
        draw_in_envelope: flags,
        level_b_state_box: None,
    };
    Ok((ModuleBounds { base, actuator }, margins, env))
}

impl BaseState {
    /// `s(k+1) - alpha(p, z) s(k)` with `s(k+1)` from the level-A map (equal to the recorded
    /// one on the draw's own states).
    pub fn s_next_residual(&self, p: &PhysicalParams, p0: &PhysicalParams, d: &Design) -> f64 {
        level_a::base_beta(p, p0, d, self)
    }
}

impl ActuatorState {
    /// `s(k+1) - alpha(p) s(k)` (see [`BaseState::s_next_residual`]).
    pub fn s_next_residual(&self, p: &PhysicalParams, p0: &PhysicalParams, d: &Design) -> f64 {
        level_a::actuator_beta(p, p0, d, self)
    }
}

/// Level-B extreme of a module over the snapshots at box point `x`.
fn alpha_b_extreme(
    module: Module,
    p: &PhysicalParams,
    snaps: &[Snapshot],
    setup: &SimSetup,
    lb: &LevelBOptions,
    take_max: bool,
) -> f64 {
    let mut v = if take_max {
        f64::NEG_INFINITY
    } else {
        f64::INFINITY
    };
    // only the module's perturbed steps (level_b::Part): the same value as alpha_b's field
    let part = if module == Module::Base {
        level_b::Part::AlphaX
    } else {
        level_b::Part::AlphaF
    };
    for s in snaps {
        let a = level_b::alpha_b_part_with_params(
            p,
            s,
            &setup.reference,
            setup.sample_period,
            lb,
            part,
        );
        v = if take_max { v.max(a) } else { v.min(a) };
    }
    v
}

fn beta_b_max(
    module: Module,
    p: &PhysicalParams,
    snaps: &[Snapshot],
    setup: &SimSetup,
    lb: &LevelBOptions,
) -> f64 {
    let part = if module == Module::Base {
        level_b::Part::BetaX
    } else {
        level_b::Part::BetaF
    };
    snaps
        .iter()
        .map(|s| {
            level_b::alpha_b_part_with_params(p, s, &setup.reference, setup.sample_period, lb, part)
        })
        .fold(0.0, f64::max)
}

/// Level B for both modules: over the box at the nominal run's snapshots, and per draw.
///
/// `in_envelope` (per draw: base, actuator), when given, restricts
/// [`ModuleBound::empirical_max`] to the draws that stayed in the envelope (level A's).
pub fn level_b(
    pbox: &ParamBox,
    runs: &Runs,
    opts: &RobustOptions,
    in_envelope: Option<&[(bool, bool)]>,
) -> Result<
    (
        ModuleBounds,
        LevelBRuns,
        Option<ModuleMargins>,
        CoordBox,
        usize,
    ),
    RobustError,
> {
    let p0 = runs.p0;
    let t_s = runs.setup.sample_period;
    let lb = opts.level_b;
    let mut plant0 = RigidPlant::new(p0.clone(), t_s, lb.substeps);
    crate::plant::Plant::reset(&mut plant0, &runs.initial);
    let ctrl = MmiController::new(runs.mmi.clone(), p0, t_s);
    let snaps = level_b::nominal_snapshots(&plant0, &ctrl, runs.setup, opts.t_from, opts.stride_b)?;
    let snaps_beta = if opts.stride_b_beta == opts.stride_b {
        snaps.clone()
    } else {
        level_b::nominal_snapshots(&plant0, &ctrl, runs.setup, opts.t_from, opts.stride_b_beta)?
    };
    if snaps.is_empty() || snaps_beta.is_empty() {
        return Err(RobustError::EmptyEnvelope {
            what: "level-B snapshots",
        });
    }
    // per run, on its own states
    let per_run: Vec<Result<RunB, RobustError>> = runs
        .draws
        .par_iter()
        .map(|(p, tr)| {
            let mut pl = RigidPlant::new(p.clone(), t_s, lb.substeps);
            crate::plant::Plant::reset(&mut pl, &runs.initial);
            level_b::run_alpha_b(
                &pl,
                &ctrl,
                runs.setup,
                runs.rigid_traces.then_some(tr),
                opts.t_from,
                opts.stride_run_b,
                &lb,
            )
        })
        .collect();
    let mut runs_b = Vec::with_capacity(per_run.len());
    for r in per_run {
        runs_b.push(match r {
            Ok(v) => Some(v),
            Err(RobustError::EmptyEnvelope { .. }) => None,
            Err(e) => return Err(e),
        });
    }
    let inside = |i: usize, m: Module| {
        in_envelope.is_none_or(|f| {
            f.get(i)
                .is_some_and(|&(b, a)| if m == Module::Base { b } else { a })
        })
    };
    let emp = |m: Module, only_inside: bool| {
        runs_b
            .iter()
            .enumerate()
            .filter(|(i, _)| !only_inside || inside(*i, m))
            .filter_map(|(_, r)| r.as_ref())
            .map(|r| {
                if m == Module::Base {
                    r.resid_x_max
                } else {
                    r.resid_f_max
                }
            })
            .reduce(f64::max)
    };

    let bound_for = |module: Module,
                     b: &ParamBox|
     -> Result<(SearchResult, SearchResult), RobustError> {
        let inf = search::minimize(
            &|x: &[f64]| alpha_b_extreme(module, &b.apply(p0, x), &snaps, runs.setup, &lb, false),
            &b.lo,
            &b.hi,
            &opts.search_b,
        )?;
        let sup = search::maximize(
            &|x: &[f64]| alpha_b_extreme(module, &b.apply(p0, x), &snaps, runs.setup, &lb, true),
            &b.lo,
            &b.hi,
            &opts.search_b,
        )?;
        Ok((inf, sup))
    };
    let mut out = Vec::new();
    for module in [Module::Base, Module::Actuator] {
        let (inf, sup) = bound_for(module, pbox)?;
        let beta = search::maximize(
            &|x: &[f64]| beta_b_max(module, &pbox.apply(p0, x), &snaps_beta, runs.setup, &lb),
            &pbox.lo,
            &pbox.hi,
            &opts.search_b,
        )?;
        let s_env = snaps_beta
            .iter()
            .map(|s| {
                let part = if module == Module::Base {
                    level_b::Part::SxNow
                } else {
                    level_b::Part::SfNow
                };
                level_b::alpha_b_part_with_params(p0, s, &runs.setup.reference, t_s, &lb, part)
            })
            .fold(0.0, f64::max);
        let bound = ultimate_bound(inf.value, sup.value, beta.value);
        let w = binding(&inf, &sup);
        out.push(ModuleBound {
            alpha_inf: inf.value,
            alpha_sup: sup.value,
            beta_sup: beta.value,
            bound,
            empirical_max: emp(module, true),
            empirical_max_all: emp(module, false),
            draws_in_envelope: (0..runs.draws.len()).filter(|&i| inside(i, module)).count(),
            pass: verdict(inf.value, sup.value),
            beta_sup_box: None,
            bound_box: None,
            s_envelope: s_env,
            ball_inside: bound.map(|r| r <= s_env),
            worst_case: pbox.point(&w.argmax),
            worst_alpha: w.value,
            sampling_alpha: (inf.sampling_value, sup.sampling_value),
        });
    }
    let actuator = out
        .pop()
        .ok_or(RobustError::EmptyEnvelope { what: "modules" })?;
    let base = out
        .pop()
        .ok_or(RobustError::EmptyEnvelope { what: "modules" })?;
    let margins = if opts.level_b_margin {
        let cap = opts.margin_max.min(0.999 * pbox.sign_preserving_limit());
        let mut m = Vec::new();
        for module in [Module::Base, Module::Actuator] {
            m.push(search::bisect_margin(
                |f| {
                    let (i, s) = bound_for(module, &pbox.scaled(f)?)?;
                    Ok(verdict(i.value, s.value))
                },
                cap,
                opts.margin_tol.max(1e-2),
            )?);
        }
        Some(ModuleMargins {
            base: m[0],
            actuator: m[1],
        })
    } else {
        None
    };
    let lbr = LevelBRuns {
        base_pass: runs_b
            .iter()
            .flatten()
            .filter(|r| r.alpha_x.1 < 1.0)
            .count(),
        actuator_pass: runs_b
            .iter()
            .flatten()
            .filter(|r| r.alpha_f.1 < 1.0)
            .count(),
        runs: runs_b,
    };
    let states: Vec<[f64; 6]> = snaps.iter().map(|s| s.state).collect();
    let sbox = coord_box(["x", "xd", "y", "yd", "f", "fd"], &states);
    Ok((
        ModuleBounds { base, actuator },
        lbr,
        margins,
        sbox,
        snaps.len(),
    ))
}

/// The whole Theorem 2 analysis of a nominal run and its draws over the box `pbox`.
pub fn analyze(
    pbox: &ParamBox,
    runs: &Runs,
    opts: &RobustOptions,
) -> Result<RobustReport, RobustError> {
    pbox.validate()?;
    opts.validate()?;
    let (a, ma, mut env) = level_a(pbox, runs, opts)?;
    let (b, runs_b, mb, sbox, nb) = level_b(pbox, runs, opts, Some(&env.draw_in_envelope))?;
    env.level_b_states = nb;
    env.level_b_state_box = Some(sbox);
    let mut worst: Option<WorstCase> = None;
    for (level, mb_) in [("level_a", &a), ("level_b", &b)] {
        for (module, m) in [(Module::Base, &mb_.base), (Module::Actuator, &mb_.actuator)] {
            let closeness = m.worst_alpha.abs();
            if worst.as_ref().is_none_or(|w| closeness > w.alpha.abs()) {
                worst = Some(WorstCase {
                    level: level.to_string(),
                    module,
                    alpha: m.worst_alpha,
                    params: m.worst_case.clone(),
                });
            }
        }
    }
    let pass = a.base.pass && a.actuator.pass && b.base.pass && b.actuator.pass;
    Ok(RobustReport {
        level_a: a,
        level_b: b,
        level_b_runs: runs_b,
        margin: Margins {
            level_a: ma,
            level_b: mb,
        },
        worst_case: worst.ok_or(RobustError::EmptyEnvelope { what: "modules" })?,
        envelope: env,
        pass,
    })
}

/// One draw for [`level_b_on_draws`]: its parameters, initial conditions and reference.
#[derive(Clone, Debug)]
pub struct DrawB {
    /// The plant's actual parameters.
    pub params: PhysicalParams,
    /// Initial conditions.
    pub initial: crate::plant::InitialConditions,
    /// Its reference.
    pub reference: crate::controller::Reference,
}

/// Level B on each draw's own states: the closed loop of the experiment replayed on the rigid
/// design plant with the draw's parameters, initial conditions and reference (noise-free, as
/// the rest of Theorem 2), `alpha_B` at every `opts.stride_run_b`-th sample from `opts.t_from`
/// on ([`level_b::run_alpha_b`]). In draw order; `None` for a draw whose replay ended before
/// any instant could be evaluated. The draws run in parallel.
pub fn level_b_on_draws(
    exp: &crate::config::Experiment,
    draws: &[DrawB],
    opts: &RobustOptions,
) -> Result<Vec<Option<RunB>>, RobustError> {
    opts.validate()?;
    let t_s = exp.sim.sample_period;
    let substeps = exp.sim.rigid_substeps.unwrap_or(exp.sim.substeps);
    let lb = LevelBOptions {
        substeps,
        ..opts.level_b
    };
    let ctrl = MmiController::new(exp.controller.mmi.clone(), &exp.plant, t_s);
    let results: Vec<Result<RunB, RobustError>> = draws
        .par_iter()
        .map(|d| {
            let setup = SimSetup {
                sample_period: t_s,
                n_samples: exp.n_samples(),
                reference: d.reference.clone(),
                sensors: exp.sensors,
                gauge_coeffs: None,
                stations: vec![],
                pulses: vec![],
                divergence_bound: exp.sim.divergence_bound_m,
                noise_seed: exp.seed,
            };
            let mut pl = RigidPlant::new(d.params.clone(), t_s, substeps);
            crate::plant::Plant::reset(&mut pl, &d.initial);
            level_b::run_alpha_b(
                &pl,
                &ctrl,
                &setup,
                None,
                opts.t_from,
                opts.stride_run_b,
                &lb,
            )
        })
        .collect();
    results
        .into_iter()
        .map(|r| match r {
            Ok(v) => Ok(Some(v)),
            Err(RobustError::EmptyEnvelope { .. }) => Ok(None),
            Err(e) => Err(e),
        })
        .collect()
}

/// Theorem 2 of an experiment on the rigid design plant: the nominal run and one run per
/// parameter draw are simulated here (in parallel, results in draw order), then [`analyze`].
/// The plant's substeps are the experiment's for the rigid plant (`sim.rigid_substeps`, else
/// `sim.substeps`), as in the Monte Carlo runs on the rigid plant.
pub fn analyze_rigid(
    exp: &crate::config::Experiment,
    kind: crate::config::ReferenceKind,
    pbox: &ParamBox,
    draws: &[PhysicalParams],
    opts: &RobustOptions,
) -> Result<RobustReport, RobustError> {
    let t_s = exp.sim.sample_period;
    let substeps = exp.sim.rigid_substeps.unwrap_or(exp.sim.substeps);
    let reference = exp.reference(kind).map_err(|e| RobustError::Experiment {
        reason: e.to_string(),
    })?;
    let setup = SimSetup {
        sample_period: t_s,
        n_samples: exp.n_samples(),
        reference,
        sensors: exp.sensors,
        gauge_coeffs: None,
        stations: vec![],
        pulses: vec![],
        divergence_bound: exp.sim.divergence_bound_m,
        noise_seed: exp.seed,
    };
    let run = |p: &PhysicalParams| -> Trace {
        let mut plant = RigidPlant::new(p.clone(), t_s, substeps);
        crate::plant::Plant::reset(&mut plant, &exp.sim.initial);
        let mut c = MmiController::new(exp.controller.mmi.clone(), &exp.plant, t_s);
        crate::sim::simulate(&mut plant, &mut c, &setup)
    };
    let nominal = run(&exp.plant);
    let traced: Vec<(PhysicalParams, Trace)> =
        draws.par_iter().map(|p| (p.clone(), run(p))).collect();
    let opts = RobustOptions {
        level_b: LevelBOptions {
            substeps,
            ..opts.level_b
        },
        ..opts.clone()
    };
    let runs = Runs {
        p0: &exp.plant,
        mmi: &exp.controller.mmi,
        setup: &setup,
        initial: exp.sim.initial,
        nominal: &nominal,
        draws: &traced,
        rigid_traces: true,
    };
    analyze(pbox, &runs, &opts)
}

#[cfg(test)]
mod tests {
    //! Theorem 2's verdict and ultimate bound just on either side of their limits.
    use super::*;

    #[test]
    fn verdict_is_the_open_unit_interval() {
        assert!(verdict(-0.5, 0.5));
        assert!(verdict(0.2, 0.2));
        assert!(verdict(-1.0 + 1e-12, 1.0 - 1e-12));
        assert!(!verdict(0.0, 1.0), "sup alpha = 1 fails");
        assert!(!verdict(0.0, 1.0 + 1e-12));
        assert!(!verdict(0.0, 1.5), "sup alpha 1.5 fails");
        assert!(!verdict(-1.0, 0.0), "inf alpha = -1 fails");
        assert!(!verdict(-1.0 - 1e-12, 0.0));
        assert!(!verdict(0.5, 0.4), "inf above sup is not a range");
        assert!(!verdict(f64::NAN, 0.5) && !verdict(0.0, f64::NAN));
    }

    #[test]
    fn ultimate_bound_only_under_contraction() {
        assert_eq!(ultimate_bound(0.0, 0.5, 2.0), Some(4.0));
        assert_eq!(ultimate_bound(-0.75, 0.5, 1.0), Some(4.0), "|inf| binds");
        assert!((ultimate_bound(0.1, 0.9, 1.0).unwrap() - 10.0).abs() < 1e-9);
        assert_eq!(ultimate_bound(0.0, 1.0, 1.0), None);
        assert_eq!(ultimate_bound(-1.0, 0.0, 1.0), None);
        assert_eq!(ultimate_bound(0.0, 1.2, 1.0), None);
    }

    #[test]
    fn box_scaling_about_nominal() {
        let b = ParamBox::new(
            vec!["cart_mass".into(), "k1".into()],
            vec![1.0, 3.0],
            vec![0.9, 2.0],
            vec![1.2, 3.5],
        )
        .unwrap();
        let s = b.scaled(2.0).unwrap();
        assert!((s.lo[0] - 0.8).abs() < 1e-12 && (s.hi[0] - 1.4).abs() < 1e-12);
        assert!((s.lo[1] - 1.0).abs() < 1e-12 && (s.hi[1] - 4.0).abs() < 1e-12);
        let z = b.scaled(0.0).unwrap();
        assert_eq!(z.lo, b.nominal);
        assert!(b.scaled(-1.0).is_err() && b.scaled(f64::NAN).is_err());
        // k1 reaches zero at scaling 3 (3 - 3 * 1), cart_mass at 10
        assert!((b.sign_preserving_limit() - 3.0).abs() < 1e-12);
    }
}
