//! `mmi worst` and `mmi fragility` (issue 15, docs/worst.md): the plant of the uncertainty box
//! with the lowest robustness score rho (falsification by search, plain Monte Carlo as the
//! yardstick), and P(fail) against the uncertainty level (plain Monte Carlo with the
//! Clopper-Pearson interval, subset simulation for rare failures) with the Theorem 1 margin.
//!
//! The search and subset simulation are generic ([`crate::stability::falsify`],
//! [`crate::stats::subset`]); this module gives them their limit-state function: one
//! simulation (plain run and pulsed twin) of the plant at a unit-cube point, reduced to rho.
use super::check::Shard;
use super::robustness::DIVERGED;
use super::runner::{Batch, RunOutput};
use super::sampling::{mix64, Sampler};
use super::uncertainty::Uncertainty;
use crate::cli::{FragilityArgs, MergeArgs, WorstArgs};
use crate::config::{ControllerKind, PlantKind};
use crate::config::{Experiment, ReferenceKind};
use crate::error::InputError;
use crate::sim::run::RunContext;
use crate::stability::falsify::{falsify, FalsifyOptions};
use crate::stats::subset::{subset_simulation, SubsetOptions};
use anyhow::Context as _;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// The run index whose sensor noise and pulse times every plant of the search (and of its
/// Monte Carlo yardstick) is simulated with: common random numbers, so that rho is a
/// deterministic function of the plant alone.
pub const SEARCH_NUISANCE: usize = 0;

/// Subset simulation stops after this many conditional levels (then `P < p0^8 = 1e-8`).
pub const SUBSET_MAX_LEVELS: usize = 8;
/// Subset simulation's conditional probability.
pub const SUBSET_P0: f64 = 0.1;
/// `auto` switches to subset simulation below this many plain Monte Carlo failures.
pub const AUTO_MIN_FAILURES: usize = 10;
/// Bisection steps of the margin between the last level without and the first with a failure.
pub const MARGIN_STEPS: usize = 3;

/// Check a list of levels: non-empty, each finite and positive, strictly increasing, and each
/// acceptable to the uncertainty ([`Uncertainty::at_level`]).
pub fn check_levels(levels: &[f64], u: &Uncertainty) -> Result<(), String> {
    if levels.is_empty() {
        return Err("at least one level is needed".into());
    }
    for (i, &l) in levels.iter().enumerate() {
        if !(l.is_finite() && l > 0.0) {
            return Err(format!("level {l}: levels must be finite and > 0"));
        }
        if i > 0 && l <= levels[i - 1] {
            return Err(format!(
                "levels must be increasing ({} then {l})",
                levels[i - 1]
            ));
        }
        u.at_level(l)?;
    }
    Ok(())
}

/// The output folder of these commands (one place, like `mmi check`'s).
pub fn prepare_out(dir: &Path) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))
}

/// A context at an uncertainty level: the shared context with its experiment's uncertainty
/// scaled (input error when the level is refused).
pub fn context_at(ctx: &RunContext, level: f64) -> anyhow::Result<RunContext> {
    let u = ctx
        .exp
        .uncertainty
        .at_level(level)
        .map_err(|why| InputError(format!("{}: {why}", ctx.exp.path.display())))?;
    let mut c = ctx.clone();
    c.exp.uncertainty = u;
    Ok(c)
}

/// rho of one simulation; a plant that cannot be built scores NaN (never a failure, never the
/// worst), a diverged one -10.
fn rho_of(r: anyhow::Result<RunOutput>) -> f64 {
    match r {
        Ok(o) => o.record.robustness,
        Err(_) => f64::NAN,
    }
}

/// The plant values at a unit-cube point, by uncertainty name.
pub fn values_at(u: &Uncertainty, x: &[f64]) -> BTreeMap<String, f64> {
    u.items
        .iter()
        .zip(x)
        .map(|(it, &xi)| (it.name.clone(), it.dist.at(xi, it.nominal)))
        .collect()
}

/// The Monte Carlo yardstick's part of `worst.json`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct McSummary {
    /// Lowest rho of the draws.
    pub score: f64,
    /// Some draw fails.
    pub fails: bool,
    /// 1-based index of the first failing draw.
    pub first_failure_at: Option<usize>,
}

/// One parameter of the worst plant.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct WorstParam {
    /// Uncertainty name (`plant.k1`, ...).
    pub name: String,
    /// Value.
    pub value: f64,
    /// Nominal value.
    pub nominal: f64,
    /// The box at the level (for unbounded distributions: [`super::uncertainty::Dist::bounds`]).
    pub range: (f64, f64),
    /// Unit-cube coordinate.
    pub unit: f64,
    /// `low` or `high` when the coordinate sits on a face of the box, else null.
    pub face: Option<&'static str>,
}

/// `worst.json`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct WorstReport {
    /// Simulation budget.
    pub budget: usize,
    /// Simulations the search spent (the yardstick's are not counted).
    pub simulations: usize,
    /// Lowest rho found.
    pub score: f64,
    /// `score <= 0`.
    pub fails: bool,
    /// The worst plant: uncertainty name -> value.
    pub params: BTreeMap<String, f64>,
    /// 1-based index of the first failing simulation of the search.
    pub first_failure_at: Option<usize>,
    /// Plain Monte Carlo of `budget` simulations with the same seed.
    pub monte_carlo: McSummary,
    /// The names of the parameters on a face of the box.
    pub at_face: Vec<String>,
    /// The parameters in detail.
    pub table: Vec<WorstParam>,
    /// The search ended on the yardstick's best plant (its last simulation, reserved for it).
    pub from_yardstick: bool,
    /// Uncertainty level.
    pub level: f64,
    /// Plant.
    pub plant: PlantKind,
    /// Reference name.
    pub reference: String,
    /// Master seed.
    pub seed: u64,
}

/// What [`worst`] searches.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WorstSpec {
    /// Simulations.
    pub budget: usize,
    /// Plant.
    pub plant: PlantKind,
    /// Reference.
    pub reference: ReferenceKind,
    /// Level.
    pub level: f64,
    /// Stop at the first failure (the margin's bisection), without the yardstick.
    pub stop_at_failure: bool,
}

/// Search the box at `spec.level` for the lowest rho; returns the report and the worst plant's
/// plain trace (Figure 8).
///
/// The budget: the search (Sobol starts, then the pattern search) gets `budget - 1`
/// simulations; the last one is reserved for the yardstick's best plant, simulated only when
/// the search's own best is not lower. All plants share the nuisance of run
/// [`SEARCH_NUISANCE`], so that plant is scored exactly as the yardstick scored it, and the
/// search's `score` is never higher than plain Monte Carlo's at the same budget, at the price of
/// at most one of the budget's simulations (then `from_yardstick` is true and
/// `first_failure_at` can only be the budget itself through it).
pub fn worst(
    ctx: &RunContext,
    spec: &WorstSpec,
    quiet: bool,
) -> anyhow::Result<(WorstReport, Option<crate::sim::Trace>)> {
    if spec.budget == 0 {
        return Err(InputError("--budget must be at least 1".into()).into());
    }
    let c = context_at(ctx, spec.level)?;
    let e = &c.exp;
    let reference = e.reference(spec.reference)?;
    let batch = Batch::new(
        &c,
        spec.plant,
        ControllerKind::Mmi,
        reference.clone(),
        spec.budget,
    );
    let dim = e.uncertainty.dim();
    let f = |x: &[f64]| rho_of(batch.run_at(x, SEARCH_NUISANCE));
    // the yardstick: the experiment's sampler, `budget` draws
    let (mc, mc_best) = if spec.stop_at_failure {
        (
            McSummary {
                score: f64::NAN,
                fails: false,
                first_failure_at: None,
            },
            None,
        )
    } else {
        if !quiet {
            eprintln!(
                "worst: Monte Carlo yardstick, {} simulations ...",
                spec.budget
            );
        }
        let sampler = Sampler::new(e.uncertainty.sampler, e.seed, spec.budget, dim);
        let pts: Vec<Vec<f64>> = (0..spec.budget).map(|i| sampler.point(i)).collect();
        let vals: Vec<f64> = pts.par_iter().map(|x| f(x)).collect();
        let first = vals.iter().position(|&v| v <= 0.0).map(|i| i + 1);
        let best = (0..vals.len())
            .filter(|&i| !vals[i].is_nan())
            .min_by(|&a, &b| vals[a].total_cmp(&vals[b]));
        let score = best.map_or(f64::NAN, |i| vals[i]);
        (
            McSummary {
                score,
                fails: score <= 0.0,
                first_failure_at: first,
            },
            best.map(|i| (pts[i].clone(), vals[i])),
        )
    };
    if !quiet {
        eprintln!("worst: search, at most {} simulations ...", spec.budget);
    }
    let own = if spec.stop_at_failure {
        spec.budget
    } else {
        spec.budget - 1
    };
    let opts = FalsifyOptions {
        budget: own,
        stop_at_failure: spec.stop_at_failure,
        seed: (mix64(e.seed ^ 0x15) & 0xffff_ffff) as u32,
        ..Default::default()
    };
    let mut r = falsify(&f, dim, &opts);
    let mut from_yardstick = false;
    if let Some((x, v)) = mc_best {
        if r.evaluations == 0 || v < r.best || r.best.is_nan() {
            // the reserved last simulation
            let v2 = f(&x);
            r.evaluations += 1;
            if v2 <= 0.0 && r.first_failure_at.is_none() {
                r.first_failure_at = Some(r.evaluations);
            }
            r.best = v2;
            r.argmin = x;
            from_yardstick = true;
            debug_assert!(v2.to_bits() == v.to_bits() || v2.is_nan());
        }
    }
    let trace = if r.argmin.is_empty() {
        None
    } else {
        batch
            .run_at(&r.argmin, SEARCH_NUISANCE)
            .ok()
            .map(|o| o.plain)
    };
    let table: Vec<WorstParam> = e
        .uncertainty
        .items
        .iter()
        .zip(&r.argmin)
        .map(|(it, &x)| WorstParam {
            name: it.name.clone(),
            value: it.dist.at(x, it.nominal),
            nominal: it.nominal,
            range: it.dist.bounds(it.nominal),
            unit: x,
            face: if x <= 0.0 {
                Some("low")
            } else if x >= 1.0 {
                Some("high")
            } else {
                None
            },
        })
        .collect();
    let report = WorstReport {
        budget: spec.budget,
        simulations: r.evaluations,
        score: r.best,
        fails: r.best <= 0.0,
        params: values_at(&e.uncertainty, &r.argmin),
        first_failure_at: r.first_failure_at,
        monte_carlo: mc,
        at_face: table
            .iter()
            .filter(|p| p.face.is_some())
            .map(|p| p.name.clone())
            .collect(),
        table,
        from_yardstick,
        level: spec.level,
        plant: spec.plant,
        reference: reference.name().to_string(),
        seed: e.seed,
    };
    Ok((report, trace))
}

/// The parameter table of the worst plant, for the terminal.
pub fn worst_table(r: &WorstReport) -> String {
    let mut s = format!(
        "worst plant (level {}, {} plant, {} reference): rho = {:.4} ({}), {} of {} simulations; \
         first failure at {}\nplain Monte Carlo, {} draws: rho = {:.4}, first failure at {}\n",
        r.level,
        r.plant.as_str(),
        r.reference,
        r.score,
        if r.fails { "fails" } else { "passes" },
        r.simulations,
        r.budget,
        r.first_failure_at.map_or("none".into(), |i| i.to_string()),
        r.budget,
        r.monte_carlo.score,
        r.monte_carlo
            .first_failure_at
            .map_or("none".into(), |i| i.to_string()),
    );
    s += &format!(
        "{:<24} {:>14} {:>14} {:>30}  face\n",
        "parameter", "value", "nominal", "range"
    );
    for p in &r.table {
        s += &format!(
            "{:<24} {:>14.6e} {:>14.6e} {:>14.6e}..{:<14.6e}  {}\n",
            p.name,
            p.value,
            p.nominal,
            p.range.0,
            p.range.1,
            p.face.unwrap_or("")
        );
    }
    s
}

/// Write `worst.json` and Figure 8 of the worst plant (`worst_fig8.png/.svg`); the stems
/// written.
pub fn write_worst(
    dir: &Path,
    r: &WorstReport,
    trace: Option<&crate::sim::Trace>,
    u_max: f64,
    figures: bool,
) -> anyhow::Result<Vec<String>> {
    prepare_out(dir)?;
    crate::io::write_json(&dir.join("worst.json"), r)
        .with_context(|| format!("writing {}", dir.join("worst.json").display()))?;
    let mut stems = Vec::new();
    if let (true, Some(tr)) = (figures, trace) {
        let fig = crate::report::figures::Fig8Time {
            trace: tr,
            opts: crate::report::figures::Fig8Options {
                u_max,
                title: format!(
                    "worst plant ({}, {}, level {}, rho {:.3}): tracking (Figure 8)",
                    r.plant.as_str(),
                    r.reference,
                    r.level,
                    r.score
                ),
                ..Default::default()
            },
        };
        crate::report::plot::save_both(dir, "worst_fig8", (1100, 760), &fig)?;
        stems.push("worst_fig8".to_string());
    }
    Ok(stems)
}

/// `mmi worst`.
pub fn run_worst(args: &WorstArgs, quiet: bool) -> anyhow::Result<()> {
    let mut exp = Experiment::load(&args.experiment)?;
    if let Some(s) = args.seed {
        exp.seed = s;
    }
    if args.budget == 0 {
        return Err(InputError("--budget must be at least 1".into()).into());
    }
    if args.reference == ReferenceKind::File {
        return Err(
            InputError("mmi worst runs the harmonic or the rectangular reference".into()).into(),
        );
    }
    exp.uncertainty
        .at_level(args.level)
        .map_err(|why| InputError(format!("--level: {why}")))?;
    // --out checked before the runs (crate::io::out)
    let staged = crate::io::out::OutDir::prepare(&args.out, "worst")?;
    let ctx = RunContext::new(&exp, false)?;
    let spec = WorstSpec {
        budget: args.budget,
        plant: args.plant,
        reference: args.reference,
        level: args.level,
        stop_at_failure: false,
    };
    let (r, trace) = worst(&ctx, &spec, quiet)?;
    write_worst(
        staged.path(),
        &r,
        trace.as_ref(),
        exp.plant.u_max,
        !args.no_figures,
    )?;
    let out = staged.finish()?;
    print!("{}", worst_table(&r));
    if !quiet {
        eprintln!("wrote {}", out.display());
    }
    Ok(())
}

/// The method of a fragility level.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Plain Monte Carlo.
    Mc,
    /// Subset simulation.
    Subset,
    /// Plain Monte Carlo, then subset simulation below [`AUTO_MIN_FAILURES`] failures.
    Auto,
}

impl Method {
    /// The name as on the command line.
    pub fn as_str(&self) -> &'static str {
        match self {
            Method::Mc => "mc",
            Method::Subset => "subset",
            Method::Auto => "auto",
        }
    }

    /// Parse `mc`, `subset`, `auto`.
    pub fn parse(s: &str) -> Result<Self, InputError> {
        match s {
            "mc" => Ok(Method::Mc),
            "subset" => Ok(Method::Subset),
            "auto" => Ok(Method::Auto),
            o => Err(InputError(format!(
                "--method {o:?}: one of mc, subset, auto"
            ))),
        }
    }
}

/// One level of `fragility.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FragilityLevel {
    /// Uncertainty level.
    pub level: f64,
    /// `mc` or `subset` (the method that gave `p_fail`).
    pub method: String,
    /// Simulations spent on the level (for `auto`, plain Monte Carlo's included).
    pub runs: usize,
    /// Failing simulations (subset: among the last subset level's samples).
    pub failures: usize,
    /// The estimate (subset with `upper_bound`: the bound).
    pub p_fail: f64,
    /// Its 95 % interval.
    pub p_fail_ci: (f64, f64),
    /// Subset simulation reached no threshold at 0: `P < p_fail`.
    pub upper_bound: bool,
    /// Subset simulation's coefficient of variation (null for Monte Carlo).
    pub cov: Option<f64>,
    /// Plain Monte Carlo's failures and runs when `auto` switched to subset simulation.
    pub monte_carlo: Option<(usize, usize)>,
    /// Subset simulation's thresholds of rho, one per subset level (the last 0 when it reached
    /// the failure domain; null for Monte Carlo).
    pub thresholds: Option<Vec<f64>>,
}

/// The margin of `fragility.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Margin {
    /// The largest level at which the search found no failing plant (null: one at every level
    /// tried).
    pub level: Option<f64>,
    /// The search's budget at each level tried.
    pub budget: usize,
    /// The smallest level at which it found one (null: none at any level).
    pub found_at: Option<f64>,
    /// Every level tried and whether a failing plant was found, in order.
    pub tried: Vec<(f64, bool)>,
    /// The sentence.
    pub text: String,
}

/// `fragility.json`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FragilityReport {
    /// The levels, in the order given.
    pub levels: Vec<FragilityLevel>,
    /// The Theorem 1 margin (null when not computed).
    pub margin: Option<Margin>,
    /// Plant.
    pub plant: PlantKind,
    /// Reference name.
    pub reference: String,
    /// Master seed.
    pub seed: u64,
}

/// What [`fragility`] computes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FragilitySpec {
    /// Levels (checked by [`check_levels`]).
    pub levels: Vec<f64>,
    /// Simulations per level (per subset level).
    pub runs: usize,
    /// Method.
    pub method: Method,
    /// Plant.
    pub plant: PlantKind,
    /// Reference.
    pub reference: ReferenceKind,
    /// Budget of each search of the margin (0: no margin).
    pub margin_budget: usize,
}

/// Plain Monte Carlo at a level over the run indices `range` (of `spec.runs`): the failing run
/// indices, ascending (the runs of `mmi check` at level 1, each with its own nuisance).
fn mc_level(
    c: &RunContext,
    spec: &FragilitySpec,
    range: std::ops::Range<usize>,
) -> anyhow::Result<Vec<usize>> {
    let reference = c.exp.reference(spec.reference)?;
    let batch = Batch::new(c, spec.plant, ControllerKind::Mmi, reference, spec.runs);
    let fails: Vec<bool> = range
        .clone()
        .into_par_iter()
        .map(|i| batch.run(i).map(|o| o.record.robustness <= 0.0))
        .collect::<anyhow::Result<_>>()?;
    Ok(range
        .zip(fails)
        .filter(|(_, f)| *f)
        .map(|(i, _)| i)
        .collect())
}

/// Subset simulation at a level. Its standard normal space holds the plant and the pulses:
/// `z` has the `d` uncertainty coordinates, the plant at `u = Phi(z)`, and then
/// `2 * check.pulse_count` more, pulse `j`'s sign and time offset at
/// `Phi(z[d + 2 j])`, `Phi(z[d + 2 j + 1])` ([`super::incremental::pulse_schedule_at`]): the
/// limit state is a deterministic function of `z` that the Markov chains can follow, and its
/// failure probability is plain Monte Carlo's (plant and pulse times random). The sensor noise
/// (none in paper.toml) is run [`SEARCH_NUISANCE`]'s. (A first version held run 0's pulse times
/// fixed: it estimated P(fail) given those pulses, 0 below level ~0.8 on paper.toml where
/// plain sampling's pulses do fail; a second drew the pulses from a hash of `z`, and its chains
/// stalled: docs/worst.md.)
fn subset_level(
    c: &RunContext,
    spec: &FragilitySpec,
    seed: u64,
) -> anyhow::Result<crate::stats::subset::SubsetResult> {
    let reference = c.exp.reference(spec.reference)?;
    let batch = Batch::new(c, spec.plant, ControllerKind::Mmi, reference, spec.runs);
    let phi = statrs::distribution::Normal::new(0.0, 1.0)?;
    let e = &c.exp;
    let d = e.uncertainty.dim();
    let g = |z: &[f64]| -> f64 {
        use statrs::distribution::ContinuousCDF;
        let u: Vec<f64> = z.iter().map(|&zi| phi.cdf(zi)).collect();
        let pulses = super::incremental::pulse_schedule_at(&e.check, e.sim.duration, &u[d..]);
        let draw = super::runner::draw_at(e, &u[..d], &batch.reference, SEARCH_NUISANCE);
        let v = rho_of(batch.run_draw_pulses(draw, &pulses));
        if v.is_nan() {
            DIVERGED
        } else {
            v
        }
    };
    Ok(subset_simulation(
        &g,
        d + 2 * e.check.pulse_count,
        &SubsetOptions {
            n: spec.runs,
            p0: SUBSET_P0,
            max_levels: SUBSET_MAX_LEVELS,
            seed,
            confidence: 0.95,
        },
    ))
}

/// Format tag of `mmi fragility --shard` parts.
pub const PART_FORMAT: &str = "mmi-fragility-part/1";

/// The part file shard `i` of `n` writes (`fragility-part-i-of-n.json`).
pub fn part_file(i: usize, n: usize) -> String {
    format!("fragility-part-{i}-of-{n}.json")
}

/// A piece of a fragility computation that one task runs whole: a level whose method is
/// sequential (subset simulation, or `auto`, which may switch to it), or the margin's bisection.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WholeUnit {
    /// The level of this index in [`FragilitySpec::levels`].
    Level(usize),
    /// The margin.
    Margin,
}

impl FragilitySpec {
    /// Plain Monte Carlo simulations the shards split by index ranges: every run of every level
    /// when the method is `mc` (levels in order, `runs` each), else none.
    pub fn mc_simulations(&self) -> usize {
        if self.method == Method::Mc {
            self.levels.len() * self.runs
        } else {
            0
        }
    }

    /// The units run whole, in order: the `subset` / `auto` levels, then the margin. Unit `k`
    /// goes to shard `k mod n`.
    pub fn whole_units(&self) -> Vec<WholeUnit> {
        let mut u = Vec::new();
        if self.method != Method::Mc {
            u.extend((0..self.levels.len()).map(WholeUnit::Level));
        }
        if self.margin_budget > 0 {
            u.push(WholeUnit::Margin);
        }
        u
    }

    /// The most shards that each get some work: [`Self::mc_simulations`] plus the whole units.
    pub fn max_shards(&self) -> usize {
        self.mc_simulations() + self.whole_units().len()
    }

    /// Check the spec against an uncertainty (levels, runs): an input error naming the flag.
    pub fn check(&self, u: &Uncertainty) -> Result<(), InputError> {
        check_levels(&self.levels, u).map_err(|w| InputError(format!("--levels: {w}")))?;
        if self.runs == 0 {
            return Err(InputError("--runs must be at least 1".into()));
        }
        Ok(())
    }
}

/// One shard's plain Monte Carlo runs of one level.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct McBlock {
    /// Index of the level in [`FragilitySpec::levels`].
    pub level: usize,
    /// First run index.
    pub start: usize,
    /// One past the last run index.
    pub end: usize,
    /// The failing run indices, ascending.
    pub failing: Vec<usize>,
}

/// A partial result of `mmi fragility --shard i/n`: its share of the plain Monte Carlo runs (a
/// contiguous block of all levels' runs, levels in order) and the whole units (levels of
/// `subset` / `auto`, the margin) that fall to it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Part {
    /// [`PART_FORMAT`].
    pub format: String,
    /// The experiment's name.
    pub experiment: String,
    /// The experiment's hash: parts of different experiments are refused.
    pub hash: String,
    /// The master seed (the experiment's, or `--seed`).
    pub seed: u64,
    /// What is computed.
    pub spec: FragilitySpec,
    /// The reference's name (for the report).
    pub reference: String,
    /// Which shard.
    pub shard: Shard,
    /// Its plain Monte Carlo runs, by level.
    pub mc: Vec<McBlock>,
    /// Its whole levels: (index in `spec.levels`, result).
    pub levels: Vec<(usize, FragilityLevel)>,
    /// The margin, when it fell to this shard.
    pub margin: Option<Margin>,
    /// Wall time of the shard, s (not part of the identity of results).
    pub timing_s: f64,
}

/// The seed of a level's subset simulation.
fn level_seed(master: u64, level: f64) -> u64 {
    mix64(master ^ level.to_bits())
}

/// One level run whole (`subset`, or `auto`: plain Monte Carlo, then subset simulation when it
/// saw fewer than [`AUTO_MIN_FAILURES`] failures).
fn whole_level(
    ctx: &RunContext,
    spec: &FragilitySpec,
    level: f64,
    quiet: bool,
) -> anyhow::Result<FragilityLevel> {
    let c = context_at(ctx, level)?;
    let mut mc = None;
    if spec.method == Method::Auto {
        if !quiet {
            eprintln!(
                "fragility: level {level}, Monte Carlo, {} runs ...",
                spec.runs
            );
        }
        let k = mc_level(&c, spec, 0..spec.runs)?.len();
        if k >= AUTO_MIN_FAILURES {
            return Ok(mc_entry(level, spec.runs, k));
        }
        mc = Some(k);
    }
    if !quiet {
        eprintln!(
            "fragility: level {level}, subset simulation, {} samples per level ...",
            spec.runs
        );
    }
    let s = subset_level(&c, spec, level_seed(c.exp.seed, level))?;
    let spent_mc = mc.map_or(0, |_| spec.runs);
    Ok(FragilityLevel {
        level,
        method: "subset".into(),
        runs: s.evaluations + spent_mc,
        failures: s.failures,
        p_fail: s.p,
        p_fail_ci: s.ci,
        upper_bound: s.upper_bound,
        cov: s.cov.is_finite().then_some(s.cov),
        monte_carlo: mc.map(|k| (k, spec.runs)),
        thresholds: Some(s.levels.iter().map(|l| l.threshold).collect()),
    })
}

/// A plain Monte Carlo level: `k` failures in `n` runs, Clopper-Pearson.
fn mc_entry(level: f64, n: usize, k: usize) -> FragilityLevel {
    FragilityLevel {
        level,
        method: "mc".into(),
        runs: n,
        failures: k,
        p_fail: k as f64 / n as f64,
        p_fail_ci: crate::stats::binomial::clopper_pearson(k as u64, n as u64, 0.95),
        upper_bound: false,
        cov: None,
        monte_carlo: None,
        thresholds: None,
    }
}

/// Run one shard of a fragility computation ([`Shard::ALL`]: all of it): the plain Monte Carlo
/// runs in its block of [`FragilitySpec::mc_simulations`] (in parallel, collected in index
/// order) and the [`FragilitySpec::whole_units`] `k` with `k mod n = i`.
pub fn run_part(
    ctx: &RunContext,
    spec: &FragilitySpec,
    shard: Shard,
    quiet: bool,
) -> anyhow::Result<Part> {
    spec.check(&ctx.exp.uncertainty)?;
    let t0 = std::time::Instant::now();
    let range = shard.range(spec.mc_simulations());
    let mut mc = Vec::new();
    if spec.method == Method::Mc {
        for (li, &level) in spec.levels.iter().enumerate() {
            let lo = li * spec.runs;
            let (a, b) = (range.start.max(lo), range.end.min(lo + spec.runs));
            if a >= b {
                continue;
            }
            if !quiet {
                eprintln!(
                    "fragility: level {level}, Monte Carlo, runs {}..{} of {} ...",
                    a - lo,
                    b - lo,
                    spec.runs
                );
            }
            let c = context_at(ctx, level)?;
            mc.push(McBlock {
                level: li,
                start: a - lo,
                end: b - lo,
                failing: mc_level(&c, spec, (a - lo)..(b - lo))?,
            });
        }
    }
    let mut levels = Vec::new();
    let mut margin_r = None;
    for (k, unit) in spec.whole_units().into_iter().enumerate() {
        if k % shard.count != shard.index {
            continue;
        }
        match unit {
            WholeUnit::Level(li) => {
                levels.push((li, whole_level(ctx, spec, spec.levels[li], quiet)?));
            }
            WholeUnit::Margin => margin_r = Some(margin(ctx, spec, quiet)?),
        }
    }
    Ok(Part {
        format: PART_FORMAT.into(),
        experiment: ctx.exp.name.clone(),
        hash: ctx.exp.hash.clone(),
        seed: ctx.exp.seed,
        spec: spec.clone(),
        reference: ctx.exp.reference(spec.reference)?.name().to_string(),
        shard,
        mc,
        levels,
        margin: margin_r,
        timing_s: t0.elapsed().as_secs_f64(),
    })
}

/// Join the parts of one split (in shard order, checked by the caller) into the report: each
/// plain Monte Carlo level's runs covered exactly once by the blocks, each whole unit present
/// exactly once.
pub fn assemble(parts: &[Part]) -> Result<FragilityReport, InputError> {
    let p0 = parts
        .first()
        .ok_or_else(|| InputError("no parts given".into()))?;
    let spec = &p0.spec;
    let mut levels = Vec::with_capacity(spec.levels.len());
    for (li, &level) in spec.levels.iter().enumerate() {
        if spec.method == Method::Mc {
            // the blocks in shard order tile 0..runs
            let mut next = 0;
            let mut k = 0;
            for b in parts.iter().flat_map(|p| &p.mc).filter(|b| b.level == li) {
                if b.start != next || b.end < b.start || b.end > spec.runs {
                    return Err(InputError(format!(
                        "level {level}: the parts' runs {}..{} do not continue at run {next}",
                        b.start, b.end
                    )));
                }
                next = b.end;
                k += b.failing.len();
            }
            if next != spec.runs {
                return Err(InputError(format!(
                    "level {level}: the parts hold runs 0..{next}, not all {} runs",
                    spec.runs
                )));
            }
            levels.push(mc_entry(level, spec.runs, k));
        } else {
            let mut found = parts
                .iter()
                .flat_map(|p| &p.levels)
                .filter(|(i, _)| *i == li)
                .map(|(_, l)| l);
            match (found.next(), found.next()) {
                (Some(l), None) => levels.push(l.clone()),
                (None, _) => {
                    return Err(InputError(format!("level {level}: in none of the parts")));
                }
                (Some(_), Some(_)) => {
                    return Err(InputError(format!("level {level}: in more than one part")));
                }
            }
        }
    }
    let margins: Vec<&Margin> = parts.iter().filter_map(|p| p.margin.as_ref()).collect();
    let margin = match (spec.margin_budget > 0, margins.len()) {
        (false, 0) => None,
        (true, 1) => Some(margins[0].clone()),
        (_, n) => {
            return Err(InputError(format!(
                "the parts hold {n} margins, not {}",
                usize::from(spec.margin_budget > 0)
            )));
        }
    };
    Ok(FragilityReport {
        levels,
        margin,
        plant: spec.plant,
        reference: p0.reference.clone(),
        seed: p0.seed,
    })
}

/// The fragility curve and the margin: [`run_part`] of [`Shard::ALL`], [`assemble`]d (the same
/// code as a sharded run and its merge).
pub fn fragility(
    ctx: &RunContext,
    spec: &FragilitySpec,
    quiet: bool,
) -> anyhow::Result<FragilityReport> {
    let part = run_part(ctx, spec, Shard::ALL, quiet)?;
    Ok(assemble(&[part])?)
}

/// `mmi merge` of `mmi fragility --shard` parts: same experiment (hash), seed and spec, every
/// shard of one split once; `fragility.json` and the curve written exactly as one machine writes
/// them.
pub fn merge(args: &MergeArgs, texts: &[(String, String)], quiet: bool) -> anyhow::Result<()> {
    let mut parts: Vec<(String, Part)> = Vec::new();
    for (name, text) in texts {
        let p: Part = serde_json::from_str(text)
            .map_err(|e| InputError(format!("{name}: not a fragility part: {e}")))?;
        if p.shard.index >= p.shard.count {
            return Err(InputError(format!(
                "{name}: shard {}/{} is not a shard (need 0 <= i < n)",
                p.shard.index, p.shard.count
            ))
            .into());
        }
        if let Some((n0, p0)) = parts.first() {
            if p.hash != p0.hash {
                return Err(InputError(format!(
                    "{name}: from a different experiment ({:?}, hash {}) than {n0} ({:?}, hash {})",
                    p.experiment,
                    &p.hash[..12.min(p.hash.len())],
                    p0.experiment,
                    &p0.hash[..12.min(p0.hash.len())]
                ))
                .into());
            }
            if p.spec != p0.spec || p.seed != p0.seed || p.reference != p0.reference {
                return Err(InputError(format!(
                    "{name}: a different fragility run (seed {}, {:?}) than {n0} (seed {}, {:?})",
                    p.seed, p.spec, p0.seed, p0.spec
                ))
                .into());
            }
        }
        parts.push((name.clone(), p));
    }
    let shards: Vec<(String, Shard)> = parts.iter().map(|(n, p)| (n.clone(), p.shard)).collect();
    let order = super::parts::shard_order(&shards)?;
    let mut slots: Vec<Option<Part>> = parts.into_iter().map(|(_, p)| Some(p)).collect();
    let parts: Vec<Part> = order.into_iter().filter_map(|i| slots[i].take()).collect();
    let r = assemble(&parts)?;
    let staged = crate::io::out::OutDir::prepare(&args.out, "merge")?;
    write_fragility(staged.path(), &r, !args.no_figures)?;
    let out = staged.finish()?;
    print!("{}", fragility_table(&r));
    if !quiet {
        eprintln!("wrote {}", out.display());
    }
    Ok(())
}

/// The margin: the search (stopping at its first failure) at each level in turn until one
/// fails, then [`MARGIN_STEPS`] bisection steps between the last level without a failure (or 0,
/// the nominal plant) and the first with one.
pub fn margin(ctx: &RunContext, spec: &FragilitySpec, quiet: bool) -> anyhow::Result<Margin> {
    let mut tried = Vec::new();
    let found = |level: f64, tried: &mut Vec<(f64, bool)>| -> anyhow::Result<bool> {
        if !quiet {
            eprintln!(
                "margin: search at level {level}, budget {} ...",
                spec.margin_budget
            );
        }
        let (r, _) = worst(
            ctx,
            &WorstSpec {
                budget: spec.margin_budget,
                plant: spec.plant,
                reference: spec.reference,
                level,
                stop_at_failure: true,
            },
            true,
        )?;
        tried.push((level, r.fails));
        Ok(r.fails)
    };
    let (mut lo, mut hi): (Option<f64>, Option<f64>) = (None, None);
    for &l in &spec.levels {
        if found(l, &mut tried)? {
            hi = Some(l);
            break;
        }
        lo = Some(l);
    }
    if let Some(mut h) = hi {
        for _ in 0..MARGIN_STEPS {
            let mid = 0.5 * (lo.unwrap_or(0.0) + h);
            if found(mid, &mut tried)? {
                h = mid;
                hi = Some(mid);
            } else {
                lo = Some(mid);
            }
        }
    }
    let b = spec.margin_budget;
    let text = match (lo, hi) {
        (Some(x), Some(y)) => {
            format!("no failure found up to level {x} with budget {b}; one found at level {y}")
        }
        (Some(x), None) => format!("no failure found up to level {x} with budget {b}"),
        (None, Some(y)) => {
            format!("a failing plant found at every level tried with budget {b}, down to level {y}")
        }
        (None, None) => "no level tried".into(),
    };
    Ok(Margin {
        level: lo,
        budget: b,
        found_at: hi,
        tried,
        text,
    })
}

/// The fragility table for the terminal.
pub fn fragility_table(r: &FragilityReport) -> String {
    let mut s = format!(
        "fragility ({} plant, {} reference)\n{:>8} {:>7} {:>8} {:>9} {:>11}  95 % interval\n",
        r.plant.as_str(),
        r.reference,
        "level",
        "method",
        "runs",
        "failures",
        "P(fail)"
    );
    for l in &r.levels {
        s += &format!(
            "{:>8} {:>7} {:>8} {:>9} {}{:>10.3e}  [{:.3e}, {:.3e}]\n",
            l.level,
            l.method,
            l.runs,
            l.failures,
            if l.upper_bound { "<" } else { " " },
            l.p_fail,
            l.p_fail_ci.0,
            l.p_fail_ci.1
        );
    }
    if let Some(m) = &r.margin {
        s += &format!("margin: {}\n", m.text);
    }
    s
}

/// Write `fragility.json` and the curve (`fragility.png/.svg`); the stems written.
pub fn write_fragility(
    dir: &Path,
    r: &FragilityReport,
    figures: bool,
) -> anyhow::Result<Vec<String>> {
    prepare_out(dir)?;
    crate::io::write_json(&dir.join("fragility.json"), r)
        .with_context(|| format!("writing {}", dir.join("fragility.json").display()))?;
    let mut stems = Vec::new();
    if figures {
        let fig = crate::report::fragility_figs::FragilityCurve {
            levels: r.levels.iter().map(|l| l.level).collect(),
            p: r.levels.iter().map(|l| l.p_fail).collect(),
            ci: r.levels.iter().map(|l| l.p_fail_ci).collect(),
            upper_bound: r.levels.iter().map(|l| l.upper_bound).collect(),
            title: format!(
                "P(fail) against the uncertainty level ({} plant, {} reference)",
                r.plant.as_str(),
                r.reference
            ),
        };
        crate::report::plot::save_both(dir, "fragility", (1100, 700), &fig)?;
        stems.push("fragility".to_string());
    }
    Ok(stems)
}

/// The spec of `mmi fragility`'s flags (and of `mmi slurm --command fragility`'s), checked
/// against the experiment: every input error now, before any simulation.
#[allow(clippy::too_many_arguments)]
pub fn resolve_spec(
    exp: &Experiment,
    levels: &[f64],
    runs: Option<usize>,
    method: &str,
    margin_budget: usize,
    plant: PlantKind,
    reference: ReferenceKind,
) -> Result<FragilitySpec, InputError> {
    let method = Method::parse(method)?;
    if reference == ReferenceKind::File {
        return Err(InputError(
            "mmi fragility runs the harmonic or the rectangular reference".into(),
        ));
    }
    let spec = FragilitySpec {
        levels: levels.to_vec(),
        runs: runs.unwrap_or(exp.check.runs),
        method,
        plant,
        reference,
        margin_budget,
    };
    spec.check(&exp.uncertainty)?;
    Ok(spec)
}

/// `mmi fragility`: the whole computation, or with `--shard i/n` one shard's part
/// (`DIR/fragility-part-i-of-n.json`) for `mmi merge`.
pub fn run_fragility(args: &FragilityArgs, quiet: bool) -> anyhow::Result<()> {
    let mut exp = Experiment::load(&args.experiment)?;
    if let Some(s) = args.seed {
        exp.seed = s;
    }
    let spec = resolve_spec(
        &exp,
        &args.levels,
        args.runs,
        &args.method,
        args.margin_budget,
        args.plant,
        args.reference,
    )?;
    let shard = match &args.shard {
        Some(s) => Shard::parse(s).map_err(InputError)?,
        None => Shard::ALL,
    };
    // --out checked before the runs (crate::io::out): a shard adds its part to a shared
    // folder, a whole run replaces a folder of its own
    let part_name = part_file(shard.index, shard.count);
    let (shared, staged) = if args.shard.is_some() {
        let d = crate::io::out::SharedDir::open(&args.out, "fragility", &[&part_name])?;
        (Some(d), None)
    } else {
        (
            None,
            Some(crate::io::out::OutDir::prepare(&args.out, "fragility")?),
        )
    };
    let ctx = RunContext::new(&exp, false)?;
    let part = run_part(&ctx, &spec, shard, quiet)?;
    if let Some(d) = shared {
        let path = d.write_json(&part_name, &part)?;
        if !quiet {
            eprintln!(
                "wrote {} ({} Monte Carlo runs, {} whole units, {:.1} s)",
                path.display(),
                part.mc.iter().map(|b| b.end - b.start).sum::<usize>(),
                part.levels.len() + usize::from(part.margin.is_some()),
                part.timing_s
            );
        }
        return Ok(());
    }
    let r = assemble(&[part])?;
    let staged = staged.expect("prepared when not sharded");
    write_fragility(staged.path(), &r, !args.no_figures)?;
    let out = staged.finish()?;
    print!("{}", fragility_table(&r));
    if !quiet {
        eprintln!("wrote {}", out.display());
    }
    Ok(())
}
