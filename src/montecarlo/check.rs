//! `mmi check`: a Monte Carlo batch judged by Theorem 1 (the decisive incremental test with
//! the saturation check, the paper's pooled criteria beside it) and Theorem 2. A batch runs as
//! one or more shards; each shard's [`Part`] carries the experiment's hash, its records and its
//! pooled accumulators, and [`finalize`] turns the merged parts into exactly what one machine
//! produces (one machine runs the single shard 0/1 through the same path).
use super::progress::Progress;
use super::runner::{Batch, RunRecord};
pub use super::runs_csv::{write_runs_csv, RUNS_CSV_COLUMNS};
pub use super::shard::Shard;
pub use super::summary::*;
use crate::config::ReferenceKind;
use crate::config::{ControllerKind, PlantKind};
use crate::montecarlo::{McError, McResult, StepContext as _};
use crate::sim::run::RunContext;
use crate::stability::theorem1::{self, ModuleCriteria, Pooled};
use crate::stats::binomial::{self, Decision};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Format tag of partial results.
/// Version 2 (issue 12): the records carry the tracking-only truth and the undecided pulse
/// test, the results the intervals and decisions; parts of version 1 are refused by name.
pub const PART_FORMAT: &str = "mmi-check-part/2";

/// What a check batch runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct CheckSpec {
    /// Plant.
    pub plant: PlantKind,
    /// Reference.
    pub reference: ReferenceKind,
    /// Controller.
    pub controller: ControllerKind,
    /// Runs in the whole batch.
    pub runs: usize,
}

/// A partial result: one shard's records and accumulators.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Part {
    /// [`PART_FORMAT`].
    pub format: String,
    /// The experiment's name.
    pub experiment: String,
    /// The experiment's hash: parts of different experiments are refused.
    pub hash: String,
    /// What was run.
    pub spec: CheckSpec,
    /// Which shard.
    pub shard: Shard,
    /// The shard's runs, in index order.
    pub records: Vec<RunRecord>,
    /// Pooled samples of the paper's criteria.
    pub pooled: Pooled,
    /// Wall time of the shard, s (not part of the identity of results).
    pub timing_s: f64,
    /// Theorem 2, computed before the runs when the part is the whole batch (it does not
    /// depend on the runs; [`finalize`] computes it when absent). Not written to part files.
    #[serde(skip)]
    pub robust: Option<crate::stability::RobustReport>,
}

impl super::parts::ShardPart for Part {
    const WHAT: &'static str = "check";
    const BATCH: &'static str = "batch";
    const FORMAT: &'static str = PART_FORMAT;
    super::parts::part_fields!();
    fn identity(&self) -> Vec<(&'static str, String)> {
        vec![("spec", format!("{:?}", self.spec))]
    }
}

/// Draws of the pilot (the first by index): enough that the bulk's quantiles cover the spread
/// between draws, not only within one.
pub const PILOT_DRAWS: usize = 16;

/// The grid of the pooled statistics, from a deterministic pilot every shard computes alike:
/// the plain runs of the nominal plant and of the first draws by index, their bulk's robust
/// quantiles and bandwidths ([`theorem1::ModuleLimits::robust`]).
pub fn pilot(ctx: &RunContext, spec: &CheckSpec) -> McResult<[theorem1::ModuleLimits; 3]> {
    let e = &ctx.exp;
    let reference = e.reference(spec.reference)?;
    let setup = ctx.setup(reference.clone(), Vec::new(), e.seed);
    let (nominal, _) = ctx.run(spec.plant, spec.controller, &e.plant, &setup)?;
    let batch = Batch::new(
        ctx,
        spec.plant,
        spec.controller,
        reference.clone(),
        spec.runs,
    );
    let extra: Vec<_> = (0..spec.runs.min(PILOT_DRAWS))
        .into_par_iter()
        .with_max_len(1)
        .map(|i| batch.plain(i))
        .collect::<McResult<_>>()?;
    let mut traces = vec![&nominal];
    traces.extend(extra.iter().filter(|t| !t.stop.diverged()));
    let ck = &e.check;
    Ok(theorem1::pilot_limits(
        &traces,
        ck.window,
        &reference,
        ck.ground_truth.settle_max_s,
        e.metrics.t_start,
        theorem1::CUT,
    ))
}

/// Run one shard of a check batch.
pub fn run_part(
    ctx: &RunContext,
    spec: &CheckSpec,
    shard: Shard,
    progress: &dyn Progress,
) -> McResult<Part> {
    let limits = pilot(ctx, spec)?;
    run_indices(
        ctx,
        spec,
        shard,
        limits,
        shard.range(spec.runs),
        shard.count == 1,
        progress,
    )
}

/// Runs per batch of `mmi check --runs auto`.
pub const AUTO_BATCH: usize = 64;

/// `mmi check --runs auto`: runs `0..spec.runs` (the most, `--max-runs`) in index-ordered
/// batches of [`AUTO_BATCH`], each batch in parallel inside, and looks after each batch. The
/// rule is Bonferroni over the planned looks `L = ceil(max / batch)`: each look decides (the
/// rule of [`binomial::decide`]) at confidence `1 - alpha / L`, so the chance that any look
/// decides wrongly is at most `alpha`. Stops at the first decided look or at the most runs.
/// The draws are those of a batch of `spec.runs` (so a prefix of the same design whatever
/// the stopping point); the result does not depend on the thread count.
pub fn run_auto(
    ctx: &RunContext,
    spec: &CheckSpec,
    progress: &dyn Progress,
) -> McResult<(Vec<Part>, Sequential)> {
    let ck = &ctx.exp.check;
    let max = spec.runs;
    let looks_planned = max.div_ceil(AUTO_BATCH).max(1);
    let look_confidence = 1.0 - (1.0 - ck.confidence) / looks_planned as f64;
    let limits = pilot(ctx, spec)?;
    let mut parts = Vec::new();
    let mut looks = Vec::new();
    let (mut n, mut k) = (0usize, 0usize);
    for b in 0..looks_planned {
        let range = (b * AUTO_BATCH)..((b + 1) * AUTO_BATCH).min(max);
        let part = run_indices(ctx, spec, Shard::ALL, limits, range, b == 0, progress)?;
        n += part.records.len();
        k += part.records.iter().filter(|r| r.theorem1).count();
        parts.push(part);
        let d = binomial::decide(k as u64, n as u64, ck.pass_level, look_confidence);
        looks.push((n, k, d));
        if d != Decision::Undecided {
            break;
        }
    }
    Ok((
        parts,
        Sequential {
            rule: "bonferroni".into(),
            batch: AUTO_BATCH,
            max_runs: max,
            looks_planned,
            look_confidence,
            looks,
        },
    ))
}

/// Run the indices `range` of a check batch (pooled on the pilot's `limits`), with Theorem 2
/// first when `with_theorem2` (and the experiment asks for it).
fn run_indices(
    ctx: &RunContext,
    spec: &CheckSpec,
    shard: Shard,
    limits: [theorem1::ModuleLimits; 3],
    range: std::ops::Range<usize>,
    with_theorem2: bool,
    progress: &dyn Progress,
) -> McResult<Part> {
    let t0 = std::time::Instant::now();
    let e = &ctx.exp;
    let reference = e.reference(spec.reference)?;
    let batch = Batch::new(ctx, spec.plant, spec.controller, reference, spec.runs);
    let ck = &e.check;
    let empty = Pooled::new(limits)?;
    // the records go straight into their index slots (no per-thread vectors to merge, no
    // sort, capacity exactly the shard's); each run pools its samples into one of a few
    // accumulators taken from a stack and put back, and the merge is exact, so the result
    // does not depend on which thread pooled what
    let spare = std::sync::Mutex::new(Vec::<Pooled>::new());
    // Theorem 2 needs nothing of the runs; it runs before them, on all the threads. (Beside
    // them in a `rayon::join`, its thread steals a share of the runs while waiting inside its
    // own parallel loops, so that its serial remainder ran after the runs with the other
    // core idle: 10,000 FE runs took 60.8 s that way, 54.3 s this way. Beside the pilot, it
    // saved ~25 ms but held its buffers while the pilot's 17 traces were alive, +30 MB of
    // peak memory, after which glibc's malloc at times trimmed and re-faulted a run's traces
    // every run: 1.3 M minor page faults and 2.5 s of system time in 3,000 FE runs.)
    let robust_task = || -> McResult<Option<crate::stability::RobustReport>> {
        if with_theorem2 && ck.theorem2 {
            Ok(Some(theorem2(ctx, spec).step("Theorem 2")?))
        } else {
            Ok(None)
        }
    };
    let runs_task = || -> Vec<McResult<RunRecord>> {
        let bar = progress.bar(range.len() as u64, "runs");
        // one run per rayon task (`with_max_len(1)`; here and wherever the items are whole
        // simulations): by default a range is cut into a few long pieces, each stepped
        // through serially once started, so the last piece kept one core busy for tens of
        // runs (~0.2 s at 500 FE runs) while the other had nothing left to steal
        let records = range
            .clone()
            .into_par_iter()
            .with_max_len(1)
            .map(|i| -> McResult<RunRecord> {
                let o = batch.run(i)?;
                let taken = spare.lock().ok().and_then(|mut s| s.pop());
                let mut pool = taken.unwrap_or_else(|| empty.clone());
                let added = pool.add_trace(
                    &o.plain,
                    ck.window,
                    &o.reference,
                    ck.ground_truth.settle_max_s,
                    e.metrics.t_start,
                );
                if let Ok(mut s) = spare.lock() {
                    s.push(pool);
                }
                added?;
                bar.inc(1);
                Ok(o.record)
            })
            .collect();
        bar.finish();
        records
    };
    let robust = if with_theorem2 && ck.theorem2 {
        let spinner = progress.spinner("Theorem 2 (robust bounds)");
        let robust = robust_task();
        spinner.finish();
        robust
    } else {
        robust_task()
    };
    let robust = robust?;
    let results = runs_task();
    let records = results.into_iter().collect::<McResult<Vec<_>>>()?;
    let mut pooled = empty;
    let spare = spare
        .into_inner()
        .map_err(|_| McError::Failed("a Monte Carlo thread panicked".into()))?;
    for p in &spare {
        pooled.merge(p)?;
    }
    Ok(Part {
        format: PART_FORMAT.into(),
        experiment: e.name.clone(),
        hash: e.hash.clone(),
        spec: *spec,
        shard,
        records,
        pooled,
        timing_s: t0.elapsed().as_secs_f64(),
        robust,
    })
}

/// Per-module entries of `check.json`.
#[derive(Clone, Debug, Serialize)]
pub struct ModuleReport {
    /// The paper's criteria on pooled samples.
    #[serde(flatten)]
    pub criteria: ModuleCriteria,
    /// Largest finite decay ratio over runs (0 without any).
    pub decay_ratio_max: f64,
    /// Runs whose transient window of this module was cut by a divergence (their ratio is
    /// infinite: not decayed).
    pub decay_cut_runs: usize,
    /// Share of runs whose transients of this module all decayed.
    pub decay_pass_fraction: f64,
    /// `decay_pass_fraction` reaches the pass level.
    pub decay_pass: bool,
    /// Clopper-Pearson interval of `decay_pass_fraction`.
    pub decay_pass_ci: [f64; 2],
    /// The three-way decision of the module's pulse test against the pass level.
    pub decay_decision: Decision,
    /// Runs whose pulse test of this module is undecided (a pulse without response).
    pub decay_undecided_runs: usize,
}

/// Theorem 2's level B on the own states of one draw that fails the decisive verdict.
#[derive(Clone, Debug, Serialize)]
pub struct FailingDrawB {
    /// Run index.
    pub index: usize,
    /// Run seed.
    pub seed: u64,
    /// Why the decisive verdict fails: `diverged`, `decay <module>`, `saturation`.
    pub reasons: Vec<String>,
    /// The run met the ground truth all the same.
    pub ground_truth: bool,
    /// Level B on the draw's own states (the rigid design plant with the draw's parameters,
    /// initial conditions and reference; `None`: the replay ended before any instant).
    pub level_b: Option<crate::stability::level_b::RunB>,
    /// Level B's verdict on those states: `-1 < alpha_B < 1` at every instant, both modules
    /// (`None` with no instant).
    pub level_b_pass: Option<bool>,
}

/// Level B on every draw that fails the decisive verdict: does Theorem 2 see the failures the
/// Monte Carlo runs see?
#[derive(Clone, Debug, Serialize)]
pub struct LevelBFailing {
    /// Draws failing the decisive verdict.
    pub failing: usize,
    /// Of them, those level B fails (some `alpha_B` outside `(-1, 1)`).
    pub level_b_fails: usize,
    /// Of them, those level B passes.
    pub level_b_passes: usize,
    /// Seconds spent (not written: `check.json` does not depend on the machine).
    #[serde(skip)]
    pub seconds: f64,
    /// Each failing draw, by index.
    pub draws: Vec<FailingDrawB>,
}

/// The whole check result (`check.json`).
#[derive(Clone, Debug, Serialize)]
pub struct CheckResult {
    /// Experiment name.
    pub experiment: String,
    /// Experiment hash.
    pub hash: String,
    /// Master seed.
    pub seed: u64,
    /// Reference.
    pub reference: String,
    /// Plant.
    pub plant: String,
    /// Controller.
    pub controller: String,
    /// Number of runs.
    pub runs: usize,
    /// Runs that diverged.
    pub diverged: usize,
    /// The diverged runs: index and seed.
    pub diverged_runs: Vec<(usize, u64)>,
    /// The decisive Theorem 1 verdict: true exactly when `theorem1_decision` is `"pass"`.
    pub theorem1: bool,
    /// Share of runs passing the decisive test (3b with 3c).
    pub theorem1_pass_fraction: f64,
    /// The level.
    pub pass_level: f64,
    /// Confidence of every interval and decision (`[check] confidence`; with `--runs auto`
    /// the Theorem 1 bounds are taken at the per-look confidence of `sequential`).
    pub confidence: f64,
    /// Runs passing the decisive test (a diverged run and an undecided test do not pass).
    pub theorem1_passing: usize,
    /// Two-sided Clopper-Pearson interval of the pass fraction.
    pub theorem1_pass_ci: [f64; 2],
    /// One-sided lower Clopper-Pearson bound of the pass fraction.
    pub theorem1_pass_bound: f64,
    /// One-sided upper Clopper-Pearson bound of the pass fraction.
    pub theorem1_pass_upper_bound: f64,
    /// `"pass"` when `theorem1_pass_bound >= pass_level`, `"fail"` when
    /// `theorem1_pass_upper_bound < pass_level`, `"undecided"` otherwise.
    pub theorem1_decision: Decision,
    /// When undecided: the smallest run count at which the observed fraction, if it held,
    /// would decide (null when decided or when the fraction equals the level).
    pub runs_needed: Option<u64>,
    /// Share of runs failing the decisive test.
    pub failure_probability: f64,
    /// Its Clopper-Pearson interval.
    pub failure_probability_ci: [f64; 2],
    /// The sequential rule of `--runs auto` (null for a fixed run count).
    pub sequential: Option<Sequential>,
    /// The paper's criteria on pooled samples, every module.
    pub paper_criteria: bool,
    /// A plain sentence on whether the paper's criteria were decisive here.
    pub paper_criteria_note: String,
    /// Theorem 2 (robust bounds) verdict, when computed.
    pub theorem2: Option<bool>,
    /// Share of runs meeting the ground truth.
    pub ground_truth_fraction: f64,
    /// Its Clopper-Pearson interval.
    pub ground_truth_ci: [f64; 2],
    /// Share of runs meeting the tracking-only truth (no saturation term).
    pub tracking_truth_fraction: f64,
    /// Its Clopper-Pearson interval.
    pub tracking_truth_ci: [f64; 2],
    /// Runs whose pulse test was undecided in a judged module (a pulse without response).
    pub undecided_runs: usize,
    /// The first of them (up to 20): run index and reason.
    pub undecided_examples: Vec<(usize, String)>,
    /// Confusion tables per criterion against the ground truth (keys as before) and against
    /// the tracking-only truth (`<criterion>_vs_tracking`), each naming its truth and the
    /// terms the pair shares.
    pub confusion: std::collections::BTreeMap<String, Confusion>,
    /// The headline agreement sentence: only pairs that share no term.
    pub agreement_note: String,
    /// Per module.
    pub modules: std::collections::BTreeMap<String, ModuleReport>,
    /// Saturation and chatter over runs (SPEC 3c).
    pub saturation: serde_json::Value,
    /// Tracking metrics over runs.
    pub tracking: serde_json::Value,
    /// Theorem 2 report.
    pub robust: Option<serde_json::Value>,
    /// Theorem 2's level B on every draw failing the decisive verdict (with Theorem 2 only).
    pub level_b_failing_draws: Option<LevelBFailing>,
    /// The settings used (echo).
    pub settings: serde_json::Value,
}

/// The sequential rule of `mmi check --runs auto`: index-ordered batches, a look after each,
/// Bonferroni over the planned looks (each look's decision at `1 - alpha / looks_planned`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Sequential {
    /// `"bonferroni"`.
    pub rule: String,
    /// Runs per batch.
    pub batch: usize,
    /// The most runs (`--max-runs`).
    pub max_runs: usize,
    /// Looks planned: `ceil(max_runs / batch)`.
    pub looks_planned: usize,
    /// The confidence of each look: `1 - (1 - confidence) / looks_planned`.
    pub look_confidence: f64,
    /// The looks taken: runs so far, passing so far, decision at that look.
    pub looks: Vec<(usize, usize, Decision)>,
}

/// Set the Theorem 1 bounds and decision of `r` at the sequential rule's per-look confidence
/// (the decision of the last look) and record the rule.
pub fn apply_sequential(r: &mut CheckResult, seq: Sequential) {
    let n = r.runs as u64;
    let k = r.theorem1_passing as u64;
    let p = proportion(k, n, r.pass_level, seq.look_confidence);
    r.theorem1_pass_ci = p.ci;
    r.theorem1_pass_bound = p.lower;
    r.theorem1_pass_upper_bound = p.upper;
    r.theorem1_decision = p.decision;
    r.theorem1 = p.decision == Decision::Pass;
    r.runs_needed = p.runs_needed;
    r.sequential = Some(seq);
}

/// Merge parts and judge. The records come back in index order: borrowed from a single part
/// that holds them so (no copy of the table), else merged into a new table.
pub fn finalize<'a>(
    ctx: &RunContext,
    parts: &'a [Part],
) -> McResult<(
    CheckResult,
    std::borrow::Cow<'a, [RunRecord]>,
    Vec<ModuleCriteria>,
)> {
    let e = &ctx.exp;
    let spec = parts[0].spec;
    let mut pooled = parts[0].pooled.clone();
    for p in &parts[1..] {
        pooled.merge(&p.pooled).step("merging pooled statistics")?;
    }
    let records: std::borrow::Cow<'a, [RunRecord]> = match parts {
        [p] if p.records.is_sorted_by_key(|r| r.index) => std::borrow::Cow::Borrowed(&p.records),
        _ => {
            let mut v: Vec<RunRecord> =
                Vec::with_capacity(parts.iter().map(|p| p.records.len()).sum());
            for p in parts {
                v.extend(p.records.iter().cloned());
            }
            v.sort_by_key(|r| r.index);
            std::borrow::Cow::Owned(v)
        }
    };
    let n = records.len();
    let ck = &e.check;
    let frac = |f: &dyn Fn(&RunRecord) -> bool| {
        records.iter().filter(|r| f(r)).count() as f64 / n.max(1) as f64
    };
    let conf = ck.confidence;
    let count = |f: &dyn Fn(&RunRecord) -> bool| records.iter().filter(|r| f(r)).count() as u64;
    let t1 = proportion(count(&|r| r.theorem1), n as u64, ck.pass_level, conf);
    let theorem1_pass_fraction = frac(&|r| r.theorem1);
    // The three modules' criteria (KDEs, quantile bisections), the metric summary over runs
    // (sorts) and level B on the failing draws read only the pooled statistics and the
    // records: computed side by side, each as it was alone (the same bits), the errors
    // reported in the order they were computed in before.
    let ((module_criteria, metrics), level_b_failing_draws) = rayon::join(
        || {
            rayon::join(
                || {
                    (0..theorem1::names().len())
                        .into_par_iter()
                        .map(|m| theorem1::criteria(&pooled.modules[m], 0.95))
                        .collect::<Vec<_>>()
                },
                || MetricSummary::of(&records, Counted::Finite, conf, &[]),
            )
        },
        || ck.theorem2.then(|| level_b_failing(ctx, &spec, &records)),
    );
    let mut modules = std::collections::BTreeMap::new();
    let mut crits = Vec::new();
    for ((m, name), c) in theorem1::names().iter().enumerate().zip(module_criteria) {
        let c = c.with_step(|| format!("the paper's criteria for the {name} module"))?;
        let decay_pass_fraction = frac(&|r| r.decay_pass[m]);
        let dp = proportion(count(&|r| r.decay_pass[m]), n as u64, ck.pass_level, conf);
        modules.insert(
            name.to_string(),
            ModuleReport {
                criteria: c.clone(),
                decay_ratio_max: records
                    .iter()
                    .map(|r| r.decay_ratio_max[m])
                    .filter(|v| v.is_finite())
                    .fold(0.0, f64::max),
                decay_cut_runs: records
                    .iter()
                    .filter(|r| !r.decay_ratio_max[m].is_finite())
                    .count(),
                decay_pass_fraction,
                decay_pass: decay_pass_fraction >= ck.pass_level,
                decay_pass_ci: dp.ci,
                decay_decision: dp.decision,
                decay_undecided_runs: records.iter().filter(|r| r.decay_undecided[m]).count(),
            },
        );
        crits.push(c);
    }
    let paper_criteria = crits.iter().all(|c| c.pass);
    let theorem1 = t1.decision == Decision::Pass;
    let mut confusion_map = std::collections::BTreeMap::new();
    type Crit = fn(&RunRecord) -> bool;
    let criteria: [(&str, Crit); 4] = [
        ("paper_criteria", |r| r.paper_pass),
        ("decay", |r| r.decay_pass.iter().all(|&p| p)),
        ("saturation", |r| r.saturation_pass),
        ("theorem1", |r| r.theorem1),
    ];
    for (name, f) in criteria {
        confusion_map.insert(
            name.to_string(),
            confusion(&records, name, "ground_truth", conf, f),
        );
        confusion_map.insert(
            format!("{name}_vs_tracking"),
            confusion(&records, name, "tracking_truth", conf, f),
        );
    }
    let conf_paper = confusion_map["paper_criteria"].clone();
    let conf_t1_track = confusion_map["theorem1_vs_tracking"].clone();
    let pct_ci = |c: &Confusion| {
        format!(
            "{:.1} % ({:.0} % CI {:.1}-{:.1} %)",
            100.0 * c.agreement,
            100.0 * conf,
            100.0 * c.agreement_ci[0],
            100.0 * c.agreement_ci[1]
        )
    };
    // the headline uses only pairs that share no term
    let independent: Vec<String> = confusion_map
        .values()
        .filter(|c| c.shared_terms.is_empty() && c.criterion != "saturation")
        .map(|c| {
            format!(
                "{} against the {} {}",
                c.criterion,
                c.truth.replace('_', " "),
                pct_ci(c)
            )
        })
        .collect();
    let agreement_note = format!(
        "Agreement per run, only pairs that share no term: {}. (The decisive verdict against the ground truth, {}, shares the saturation term and is partly true by construction.)",
        independent.join("; "),
        pct_ci(&confusion_map["theorem1"])
    );
    let paper_criteria_note = format!(
        "The paper's criteria on pooled samples {} (every module: {}); per run they agree with the ground truth in {:.0} % of runs, the decisive incremental test with the saturation check agrees with the tracking-only truth (no shared term) in {:.0} %. {}",
        if paper_criteria { "pass" } else { "fail" },
        crits
            .iter()
            .zip(theorem1::names())
            .map(|(c, n)| {
                let areas = if c.area_stable.is_finite() && c.area_unstable.is_finite() {
                    format!("areas II+IV / I+III {:.3e} / {:.3e}", c.area_stable, c.area_unstable)
                } else {
                    // an unresolved region has no areas: say why instead of printing NaN
                    format!("areas not resolved ({})", c.hdr_reason.as_deref().unwrap_or("no region"))
                };
                format!("{n} S_e {:.2}, S_de {:.2}, {areas}", c.spread_ratio_e, c.spread_ratio_rate)
            })
            .collect::<Vec<_>>()
            .join("; "),
        100.0 * conf_paper.agreement,
        100.0 * conf_t1_track.agreement,
        if paper_criteria == theorem1 {
            "Here the paper's verdict and the decisive verdict coincide, but over a periodic steady state the time average of e e' is zero, so the pooled statistics carry no sign by themselves (SPEC 3a): the decisive verdict is the incremental test."
        } else {
            "Here the paper's criteria disagree with the decisive verdict: they were not decisive."
        }
    );
    let diverged_runs: Vec<(usize, u64)> = records
        .iter()
        .filter(|r| r.stop != "horizon")
        .map(|r| (r.index, r.seed))
        .collect();
    let mut saturation = serde_json::to_value(metrics.select(&Metric::SATURATION))?;
    saturation["sustained_runs"] = records.iter().filter(|r| !r.saturation_pass).count().into();
    saturation["threshold"] = ck.saturation_max.into();
    let tracking = serde_json::to_value(metrics.select(&Metric::TRACKING))?;
    let robust = if !ck.theorem2 {
        None
    } else if let Some(r) = parts.iter().find_map(|p| p.robust.as_ref()) {
        Some(r.clone())
    } else {
        Some(theorem2(ctx, &spec).step("Theorem 2")?)
    };
    let level_b_failing_draws = level_b_failing_draws
        .map(|l| l.step("Theorem 2, level B on the failing draws"))
        .transpose()?;
    let result = CheckResult {
        experiment: e.name.clone(),
        hash: e.hash.clone(),
        seed: e.seed,
        reference: e.reference(spec.reference)?.name().to_string(),
        plant: spec.plant.as_str().into(),
        controller: spec.controller.as_str().into(),
        runs: n,
        diverged: diverged_runs.len(),
        diverged_runs,
        theorem1,
        theorem1_pass_fraction,
        pass_level: ck.pass_level,
        confidence: conf,
        theorem1_passing: t1.k as usize,
        theorem1_pass_ci: t1.ci,
        theorem1_pass_bound: t1.lower,
        theorem1_pass_upper_bound: t1.upper,
        theorem1_decision: t1.decision,
        runs_needed: t1.runs_needed,
        failure_probability: (n as u64 - t1.k) as f64 / n.max(1) as f64,
        failure_probability_ci: {
            let (lo, hi) = binomial::clopper_pearson(n as u64 - t1.k, n as u64, conf);
            [lo, hi]
        },
        sequential: None,
        paper_criteria,
        paper_criteria_note,
        theorem2: robust.as_ref().map(|r| r.pass),
        ground_truth_fraction: frac(&|r| r.ground_truth),
        ground_truth_ci: proportion(count(&|r| r.ground_truth), n as u64, ck.pass_level, conf).ci,
        tracking_truth_fraction: frac(&|r| r.tracking_truth),
        tracking_truth_ci: proportion(count(&|r| r.tracking_truth), n as u64, ck.pass_level, conf)
            .ci,
        undecided_runs: records
            .iter()
            .filter(|r| r.undecided_reason.is_some())
            .count(),
        undecided_examples: records
            .iter()
            .filter_map(|r| r.undecided_reason.clone().map(|s| (r.index, s)))
            .take(20)
            .collect(),
        confusion: confusion_map,
        agreement_note,
        modules,
        saturation,
        tracking,
        robust: robust.as_ref().map(serde_json::to_value).transpose()?,
        level_b_failing_draws,
        settings: serde_json::json!({
            "check": ck,
            "uncertainty": e.uncertainty,
            "limits": pooled.limits,
            "modes": if spec.plant == PlantKind::Fe { Some(ctx.modes) } else { None },
        }),
    };
    Ok((result, records, crits))
}

/// The uncertainty box of Theorem 2: the supports of the experiment's physical-parameter
/// distributions (unbounded ones at +/- 3 sd).
pub fn param_box(e: &crate::config::Experiment) -> McResult<crate::stability::ParamBox> {
    let (mut names, mut nominal, mut lo, mut hi) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for it in &e.uncertainty.items {
        if let Some(n) = it.name.strip_prefix("plant.") {
            let (a, b) = it.dist.bounds(it.nominal);
            names.push(n.to_string());
            nominal.push(it.nominal);
            lo.push(a);
            hi.push(b);
        }
    }
    Ok(crate::stability::ParamBox::new(names, nominal, lo, hi)?)
}

/// Theorem 2 at both levels, on the rigid design model (level B replays the first
/// `check.robust_draws` draws on it).
pub fn theorem2(ctx: &RunContext, spec: &CheckSpec) -> McResult<crate::stability::RobustReport> {
    let e = &ctx.exp;
    let pbox = param_box(e)?;
    let reference = e.reference(spec.reference)?;
    let batch = Batch::new(ctx, spec.plant, spec.controller, reference, spec.runs);
    let draws: Vec<_> = (0..spec.runs.min(e.check.robust_draws))
        .map(|i| super::runner::draw(e, &batch.sampler, &batch.reference, i).params)
        .collect();
    let opts = crate::stability::robust::RobustOptions {
        level_b_margin: e.check.level_b_margin,
        ..Default::default()
    };
    Ok(crate::stability::robust::analyze_rigid(
        e,
        spec.reference,
        &pbox,
        &draws,
        &opts,
    )?)
}

/// Level B on the own states of every run of `records` that fails the decisive verdict.
pub fn level_b_failing(
    ctx: &RunContext,
    spec: &CheckSpec,
    records: &[RunRecord],
) -> McResult<LevelBFailing> {
    let t0 = std::time::Instant::now();
    let e = &ctx.exp;
    let reference = e.reference(spec.reference)?;
    let batch = Batch::new(ctx, spec.plant, spec.controller, reference, spec.runs);
    let failing: Vec<&RunRecord> = records.iter().filter(|r| !r.theorem1).collect();
    let draws: Vec<crate::stability::robust::DrawB> = failing
        .iter()
        .map(|r| {
            let d = super::runner::draw(e, &batch.sampler, &batch.reference, r.index);
            crate::stability::robust::DrawB {
                params: d.params,
                initial: d.initial,
                reference: d.reference,
            }
        })
        .collect();
    let opts = crate::stability::robust::RobustOptions::default();
    let runs = crate::stability::robust::level_b_on_draws(e, &draws, &opts)?;
    let judged = super::runner::judged_modules(spec.controller);
    let mut out = Vec::with_capacity(failing.len());
    for (r, b) in failing.iter().zip(runs) {
        let mut reasons = Vec::new();
        if r.stop != "horizon" {
            reasons.push("diverged".to_string());
        }
        for (m, name) in theorem1::names().iter().enumerate() {
            if judged[m] && !r.decay_pass[m] {
                reasons.push(format!("decay {name}"));
            }
        }
        if !r.saturation_pass {
            reasons.push("saturation".to_string());
        }
        if reasons.is_empty() {
            // the plain run reached the horizon but the pulsed one diverged
            reasons.push("diverged (pulsed run)".to_string());
        }
        let level_b_pass = b.map(|b| {
            crate::stability::robust::verdict(b.alpha_x.0, b.alpha_x.1)
                && crate::stability::robust::verdict(b.alpha_f.0, b.alpha_f.1)
        });
        out.push(FailingDrawB {
            index: r.index,
            seed: r.seed,
            reasons,
            ground_truth: r.ground_truth,
            level_b: b,
            level_b_pass,
        });
    }
    Ok(LevelBFailing {
        failing: out.len(),
        level_b_fails: out.iter().filter(|d| d.level_b_pass == Some(false)).count(),
        level_b_passes: out.iter().filter(|d| d.level_b_pass == Some(true)).count(),
        seconds: t0.elapsed().as_secs_f64(),
        draws: out,
    })
}

/// A table of the result for the terminal.
pub fn table(r: &CheckResult) -> String {
    let mut s = String::new();
    use std::fmt::Write;
    let _ = writeln!(
        s,
        "{} / {} / {}: {} runs ({} diverged), seed {}",
        r.plant, r.controller, r.reference, r.runs, r.diverged, r.seed
    );
    let _ = writeln!(
        s,
        "Theorem 1 (decisive: incremental test + no sustained saturation): {}",
        theorem1_sentence(r)
    );
    let _ = writeln!(
        s,
        "paper's criteria (pooled): {}",
        if r.paper_criteria { "pass" } else { "fail" }
    );
    if let Some(t2) = r.theorem2 {
        let _ = writeln!(
            s,
            "Theorem 2 (robust bounds): {}",
            if t2 { "PASS" } else { "FAIL" }
        );
    }
    let _ = writeln!(
        s,
        "ground truth met by {:.1} % of runs ({:.0} % CI {:.1}-{:.1} %); tracking-only truth by {:.1} %",
        100.0 * r.ground_truth_fraction,
        100.0 * r.confidence,
        100.0 * r.ground_truth_ci[0],
        100.0 * r.ground_truth_ci[1],
        100.0 * r.tracking_truth_fraction
    );
    if r.undecided_runs > 0 {
        let _ = writeln!(
            s,
            "{} run(s) with an undecided pulse test (a pulse without response), counted as not passing",
            r.undecided_runs
        );
    }
    let _ = writeln!(
        s,
        "{:<9} {:>9} {:>8} {:>8} {:>9} {:>9} {:>5} {:>10} {:>7}",
        "module", "r_cross", "S_e", "S_de", "area_s", "area_u", "paper", "decay_max", "decay%"
    );
    for (name, m) in &r.modules {
        let c = &m.criteria;
        let _ = writeln!(
            s,
            "{:<9} {:>9.3e} {:>8.3} {:>8.3} {:>9.3e} {:>9.3e} {:>5} {:>10.3e} {:>7.1}",
            name,
            c.r_cross,
            c.spread_ratio_e,
            c.spread_ratio_rate,
            c.area_stable,
            c.area_unstable,
            if c.pass { "pass" } else { "fail" },
            m.decay_ratio_max,
            100.0 * m.decay_pass_fraction
        );
    }
    let _ = writeln!(
        s,
        "confusion vs truth (pass/pass, pass/fail, fail/pass, fail/fail):"
    );
    for (k, c) in &r.confusion {
        let _ = writeln!(
            s,
            "  {:<28} {:>5} {:>5} {:>5} {:>5}  agreement {:.1} % [{:.1}, {:.1}]  shared: {}",
            k,
            c.pass_pass,
            c.pass_fail,
            c.fail_pass,
            c.fail_fail,
            100.0 * c.agreement,
            100.0 * c.agreement_ci[0],
            100.0 * c.agreement_ci[1],
            if c.shared_terms.is_empty() {
                "none".to_string()
            } else {
                c.shared_terms.join(", ")
            }
        );
    }
    let _ = writeln!(s, "{}", r.agreement_note);
    s
}

/// The Theorem 1 verdict with its interval, e.g. `PASS (199 of 200 runs pass, 99.5 %, 95 %
/// CI 97.2-100.0 %; one-sided lower bound 97.7 % >= level 95 %)`; used by the text table and
/// the report page.
pub fn theorem1_sentence(r: &CheckResult) -> String {
    // with --runs auto the Theorem 1 bounds are at the per-look confidence
    let c = 100.0
        * r.sequential
            .as_ref()
            .map_or(r.confidence, |q| q.look_confidence);
    let why = match r.theorem1_decision {
        Decision::Pass => format!(
            "one-sided lower bound {:.1} % >= level {:.0} %",
            100.0 * r.theorem1_pass_bound,
            100.0 * r.pass_level
        ),
        Decision::Fail => format!(
            "one-sided upper bound {:.1} % < level {:.0} %",
            100.0 * r.theorem1_pass_upper_bound,
            100.0 * r.pass_level
        ),
        Decision::Undecided => format!(
            "the level {:.0} % lies between the one-sided bounds {:.1} % and {:.1} %; {}",
            100.0 * r.pass_level,
            100.0 * r.theorem1_pass_bound,
            100.0 * r.theorem1_pass_upper_bound,
            match r.runs_needed {
                Some(m) => format!("about {m} runs would decide if the fraction held"),
                None => "the fraction equals the level: more runs alone will not decide".into(),
            }
        ),
    };
    let seq = r.sequential.as_ref().map_or(String::new(), |q| {
        format!(
            "; --runs auto: {} look(s) of {} planned, each at {:.4} confidence (Bonferroni)",
            q.looks.len(),
            q.looks_planned,
            q.look_confidence
        )
    });
    let c = crate::stats::binomial::percent(c);
    format!(
        "{} ({} of {} runs pass, {:.1} %, {c} % CI {:.1}-{:.1} %; {why}{seq})",
        r.theorem1_decision.upper(),
        r.theorem1_passing,
        r.runs,
        100.0 * r.theorem1_pass_fraction,
        100.0 * r.theorem1_pass_ci[0],
        100.0 * r.theorem1_pass_ci[1],
    )
}
