//! `mmi fragility` (issue 15, docs/worst.md): P(fail) against the uncertainty level (plain
//! Monte Carlo with the Clopper-Pearson interval, subset simulation for rare failures), the
//! Theorem 1 margin (bisection of [`super::worst::worst`]'s search over the level), and the shard
//! parts of `mmi fragility --shard` with their merge.
//!
//! Subset simulation is generic ([`crate::stats::subset`]); this module gives it its limit-state
//! function. The command (flags, figure, output folder) is [`crate::commands::fragility`].
use super::check::Shard;
use super::robustness::subset_score;
use super::robustness::DIVERGED;
use super::runner::Batch;
use super::sampling::mix64;
use super::uncertainty::Uncertainty;
use super::worst::{context_at, worst, WorstSpec, SEARCH_NUISANCE};
use crate::config::uncertainty::check_levels;
use crate::config::{ControllerKind, Experiment, PlantKind, ReferenceKind};
use crate::montecarlo::{McError, McResult};
use crate::sim::run::RunContext;
use crate::stats::subset::{subset_simulation, SubsetOptions, SubsetStatus};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Subset simulation stops after this many conditional levels (then an estimate from the last
/// level's failures, the bound `P < p0^8 = 1e-8`, or undecided: [`SubsetStatus`]).
pub const SUBSET_MAX_LEVELS: usize = 8;
/// Subset simulation's conditional probability.
pub const SUBSET_P0: f64 = 0.1;
/// `auto` switches to subset simulation below this many plain Monte Carlo failures.
pub const AUTO_MIN_FAILURES: usize = 10;
/// Bisection steps of the margin between the last level without and the first with a failure.
pub const MARGIN_STEPS: usize = 3;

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
    pub fn parse(s: &str) -> Result<Self, McError> {
        match s {
            "mc" => Ok(Method::Mc),
            "subset" => Ok(Method::Subset),
            "auto" => Ok(Method::Auto),
            o => Err(McError::Input(format!(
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
    /// The estimate (subset with `upper_bound`: the bound; null when `undecided`).
    pub p_fail: Option<f64>,
    /// Its 95 % interval (undecided: the Clopper-Pearson interval of subset simulation's level
    /// 0, which is plain sampling).
    pub p_fail_ci: (f64, f64),
    /// Subset simulation reached no threshold at 0 and saw no failure, its chains making
    /// progress: `P < p_fail`.
    pub upper_bound: bool,
    /// `estimate`, `bound` or `undecided` (subset simulation whose chains stalled).
    pub status: String,
    /// Why a level is undecided (null otherwise).
    pub note: Option<String>,
    /// Subset simulation's coefficient of variation (null for Monte Carlo).
    pub cov: Option<f64>,
    /// Plain Monte Carlo's failures and runs when `auto` switched to subset simulation.
    pub monte_carlo: Option<(usize, usize)>,
    /// Subset simulation's thresholds of its score ([`super::robustness::subset_score`]), one
    /// per subset level (the last 0 when it reached the failure domain; null for Monte Carlo).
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
) -> McResult<Vec<usize>> {
    let reference = c.exp.reference(spec.reference)?;
    let batch = Batch::new(c, spec.plant, ControllerKind::Mmi, reference, spec.runs);
    let fails: Vec<bool> = range
        .clone()
        .into_par_iter()
        .with_max_len(1)
        .map(|i| batch.run(i).map(|o| o.record.robustness <= 0.0))
        .collect::<McResult<_>>()?;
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
) -> McResult<crate::stats::subset::SubsetResult> {
    let reference = c.exp.reference(spec.reference)?;
    let batch = Batch::new(c, spec.plant, ControllerKind::Mmi, reference, spec.runs);
    let phi =
        statrs::distribution::Normal::new(0.0, 1.0).map_err(|e| McError::Failed(e.to_string()))?;
    let e = &c.exp;
    let d = e.uncertainty.dim();
    let judged = super::runner::judged_modules(ControllerKind::Mmi);
    let g = |z: &[f64]| -> f64 {
        use statrs::distribution::ContinuousCDF;
        let u: Vec<f64> = z.iter().map(|&zi| phi.cdf(zi)).collect();
        let pulses = super::incremental::pulse_schedule_at(&e.check, e.sim.duration, &u[d..]);
        let draw = super::runner::draw_at(e, &u[..d], &batch.reference, SEARCH_NUISANCE);
        let v = match batch.run_draw_pulses(draw, &pulses) {
            Ok(o) => subset_score(&o.record, &e.check, judged),
            Err(_) => f64::NAN,
        };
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
    pub fn check(&self, u: &Uncertainty) -> Result<(), McError> {
        check_levels(&self.levels, u).map_err(|w| McError::Input(format!("--levels: {w}")))?;
        if self.runs == 0 {
            return Err(McError::Input("--runs must be at least 1".into()));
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

impl super::parts::ShardPart for Part {
    const WHAT: &'static str = "fragility";
    const BATCH: &'static str = "fragility run";
    const FORMAT: &'static str = PART_FORMAT;
    super::parts::part_fields!();
    fn identity(&self) -> Vec<(&'static str, String)> {
        vec![
            ("seed", self.seed.to_string()),
            ("reference", self.reference.clone()),
            ("spec", format!("{:?}", self.spec)),
        ]
    }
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
) -> McResult<FragilityLevel> {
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
    let (status, note) = match &s.status {
        SubsetStatus::Estimate => ("estimate", None),
        SubsetStatus::Bound => ("bound", None),
        SubsetStatus::Undecided(why) => (
            "undecided",
            Some(format!(
                "subset simulation stalled after {SUBSET_MAX_LEVELS} levels: {why}; the interval \
                 is plain sampling's ({} failures in its first {} samples)",
                s.level0_failures, spec.runs
            )),
        ),
    };
    Ok(FragilityLevel {
        level,
        method: "subset".into(),
        runs: s.evaluations + spent_mc,
        failures: s.failures,
        p_fail: s.p.is_finite().then_some(s.p),
        p_fail_ci: s.ci,
        upper_bound: s.upper_bound,
        status: status.into(),
        note,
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
        p_fail: Some(k as f64 / n as f64),
        p_fail_ci: crate::stats::binomial::clopper_pearson(k as u64, n as u64, 0.95),
        upper_bound: false,
        status: "estimate".into(),
        note: None,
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
) -> McResult<Part> {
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
pub fn assemble(parts: &[Part]) -> Result<FragilityReport, McError> {
    let p0 = parts
        .first()
        .ok_or_else(|| McError::Input("no parts given".into()))?;
    let spec = &p0.spec;
    let mut levels = Vec::with_capacity(spec.levels.len());
    for (li, &level) in spec.levels.iter().enumerate() {
        if spec.method == Method::Mc {
            // the blocks in shard order tile 0..runs
            let mut next = 0;
            let mut k = 0;
            for b in parts.iter().flat_map(|p| &p.mc).filter(|b| b.level == li) {
                if b.start != next || b.end < b.start || b.end > spec.runs {
                    return Err(McError::Input(format!(
                        "level {level}: the parts' runs {}..{} do not continue at run {next}",
                        b.start, b.end
                    )));
                }
                next = b.end;
                k += b.failing.len();
            }
            if next != spec.runs {
                return Err(McError::Input(format!(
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
                    return Err(McError::Input(format!(
                        "level {level}: in none of the parts"
                    )));
                }
                (Some(_), Some(_)) => {
                    return Err(McError::Input(format!(
                        "level {level}: in more than one part"
                    )));
                }
            }
        }
    }
    let margins: Vec<&Margin> = parts.iter().filter_map(|p| p.margin.as_ref()).collect();
    let margin = match (spec.margin_budget > 0, margins.len()) {
        (false, 0) => None,
        (true, 1) => Some(margins[0].clone()),
        (_, n) => {
            return Err(McError::Input(format!(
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
pub fn fragility(ctx: &RunContext, spec: &FragilitySpec, quiet: bool) -> McResult<FragilityReport> {
    let part = run_part(ctx, spec, Shard::ALL, quiet)?;
    assemble(&[part])
}

/// The merge of `mmi fragility --shard` parts (file name, text): same experiment (hash), seed
/// and spec, every shard of one split once; the report exactly as one machine computes it.
pub fn merge_parts(texts: &[(String, String)]) -> Result<FragilityReport, McError> {
    let parts: Vec<Part> = super::parts::read_parts(texts)?
        .into_iter()
        .map(|(_, p)| p)
        .collect();
    assemble(&parts)
}

/// The margin: the search (stopping at its first failure) at each level in turn until one
/// fails, then [`MARGIN_STEPS`] bisection steps between the last level without a failure (or 0,
/// the nominal plant) and the first with one.
pub fn margin(ctx: &RunContext, spec: &FragilitySpec, quiet: bool) -> McResult<Margin> {
    let mut tried = Vec::new();
    let found = |level: f64, tried: &mut Vec<(f64, bool)>| -> McResult<bool> {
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
        let p = match l.p_fail {
            Some(p) => format!("{}{:>10.3e}", if l.upper_bound { "<" } else { " " }, p),
            None => format!("{:>11}", "undecided"),
        };
        s += &format!(
            "{:>8} {:>7} {:>8} {:>9} {p}  [{:.3e}, {:.3e}]\n",
            l.level, l.method, l.runs, l.failures, l.p_fail_ci.0, l.p_fail_ci.1
        );
        if let Some(n) = &l.note {
            s += &format!("{:>8}   level {}: {n}\n", "", l.level);
        }
    }
    if let Some(m) = &r.margin {
        s += &format!("margin: {}\n", m.text);
    }
    s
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
) -> Result<FragilitySpec, McError> {
    let method = Method::parse(method)?;
    if reference == ReferenceKind::File {
        return Err(McError::Input(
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
