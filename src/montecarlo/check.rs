//! `mmi check`: a Monte Carlo batch judged by Theorem 1 (the decisive incremental test with
//! the saturation check, the paper's pooled criteria beside it) and Theorem 2. A batch runs as
//! one or more shards; each shard's [`Part`] carries the experiment's hash, its records and its
//! pooled accumulators, and [`finalize`] turns the merged parts into exactly what one machine
//! produces (one machine runs the single shard 0/1 through the same path).
use super::runner::{Batch, RunRecord};
use crate::cli::{ControllerKind, PlantKind};
use crate::config::ReferenceKind;
use crate::sim::run::RunContext;
use crate::stability::theorem1::{self, ModuleCriteria, Pooled};
use anyhow::Context as _;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Format tag of partial results.
pub const PART_FORMAT: &str = "mmi-check-part/1";

/// A shard `i` of `n` (numbered from 0, like Slurm's array indices).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// Index, from 0.
    pub index: usize,
    /// Count.
    pub count: usize,
}

impl Shard {
    /// The whole batch.
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    /// Parse `i/n`.
    pub fn parse(s: &str) -> Result<Self, String> {
        let (a, b) = s
            .split_once('/')
            .ok_or_else(|| format!("--shard {s:?}: expected i/n, e.g. 0/4"))?;
        let index: usize = a
            .trim()
            .parse()
            .map_err(|_| format!("--shard {s:?}: {a:?} is not an index"))?;
        let count: usize = b
            .trim()
            .parse()
            .map_err(|_| format!("--shard {s:?}: {b:?} is not a count"))?;
        if count == 0 || index >= count {
            return Err(format!(
                "--shard {s:?}: need 0 <= i < n (shards are numbered from 0)"
            ));
        }
        Ok(Self { index, count })
    }

    /// The run indices of this shard: a contiguous block.
    pub fn range(&self, runs: usize) -> std::ops::Range<usize> {
        (self.index * runs / self.count)..((self.index + 1) * runs / self.count)
    }
}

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

/// Draws of the pilot (the first by index): enough that the bulk's quantiles cover the spread
/// between draws, not only within one.
pub const PILOT_DRAWS: usize = 16;

/// The grid of the pooled statistics, from a deterministic pilot every shard computes alike:
/// the plain runs of the nominal plant and of the first draws by index, their bulk's robust
/// quantiles and bandwidths ([`theorem1::ModuleLimits::robust`]).
pub fn pilot(ctx: &RunContext, spec: &CheckSpec) -> anyhow::Result<[theorem1::ModuleLimits; 3]> {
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
        .map(|i| batch.run(i).map(|o| o.plain))
        .collect::<anyhow::Result<_>>()?;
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
    progress: bool,
) -> anyhow::Result<Part> {
    let t0 = std::time::Instant::now();
    let e = &ctx.exp;
    let limits = pilot(ctx, spec)?;
    let reference = e.reference(spec.reference)?;
    let batch = Batch::new(ctx, spec.plant, spec.controller, reference, spec.runs);
    let range = shard.range(spec.runs);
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
    // core idle: 10,000 FE runs took 60.8 s that way, 54.3 s this way.)
    let robust_task = || -> anyhow::Result<Option<crate::stability::RobustReport>> {
        if shard.count == 1 && ck.theorem2 {
            Ok(Some(theorem2(ctx, spec).context("Theorem 2")?))
        } else {
            Ok(None)
        }
    };
    let runs_task = || -> Vec<anyhow::Result<RunRecord>> {
        let bar = crate::cli::progress_bar(range.len() as u64, "runs", progress);
        let records = range
            .clone()
            .into_par_iter()
            .map(|i| -> anyhow::Result<RunRecord> {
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
        bar.finish_and_clear();
        records
    };
    let spinner = crate::cli::progress_spinner(
        "Theorem 2 (robust bounds)",
        progress && shard.count == 1 && ck.theorem2,
    );
    let robust = robust_task();
    spinner.finish_and_clear();
    let robust = robust?;
    let results = runs_task();
    let records = results.into_iter().collect::<anyhow::Result<Vec<_>>>()?;
    let mut pooled = empty;
    let spare = spare
        .into_inner()
        .map_err(|_| anyhow::anyhow!("a Monte Carlo thread panicked"))?;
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

/// Check that parts form one complete batch: same format, experiment hash and spec, shards
/// 0..n-1 each exactly once. Returns them in shard order.
pub fn validate_parts(parts: Vec<(String, Part)>) -> anyhow::Result<Vec<Part>> {
    use crate::cli::InputError;
    if parts.is_empty() {
        return Err(InputError("no parts given".into()).into());
    }
    let (name0, p0) = (&parts[0].0.clone(), parts[0].1.clone());
    for (name, p) in &parts {
        if p.format != PART_FORMAT {
            return Err(InputError(format!(
                "{name}: not a check part (format {:?}, expected {PART_FORMAT:?})",
                p.format
            ))
            .into());
        }
        if p.hash != p0.hash {
            return Err(InputError(format!(
                "{name}: from a different experiment (hash {} of {:?}) than {name0} (hash {} of {:?})",
                &p.hash[..12.min(p.hash.len())], p.experiment, &p0.hash[..12.min(p0.hash.len())], p0.experiment
            ))
            .into());
        }
        if p.spec != p0.spec {
            return Err(InputError(format!(
                "{name}: a different batch ({:?}) than {name0} ({:?})",
                p.spec, p0.spec
            ))
            .into());
        }
        if p.shard.count != p0.shard.count {
            return Err(InputError(format!(
                "{name}: shard {}/{} does not belong to a split into {}",
                p.shard.index, p.shard.count, p0.shard.count
            ))
            .into());
        }
    }
    let shards: Vec<(String, Shard)> = parts.iter().map(|(n, p)| (n.clone(), p.shard)).collect();
    let order = super::cmd::shard_order(&shards)?;
    let mut parts: Vec<Option<Part>> = parts.into_iter().map(|(_, p)| Some(p)).collect();
    Ok(order.into_iter().filter_map(|i| parts[i].take()).collect())
}

/// Counts of a criterion's verdicts against the ground truth.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Confusion {
    /// Criterion passes, ground truth passes.
    pub pass_pass: usize,
    /// Criterion passes, ground truth fails.
    pub pass_fail: usize,
    /// Criterion fails, ground truth passes.
    pub fail_pass: usize,
    /// Criterion fails, ground truth fails.
    pub fail_fail: usize,
    /// Share of runs where the criterion agrees with the ground truth.
    pub agreement: f64,
}

fn confusion(records: &[RunRecord], f: impl Fn(&RunRecord) -> bool) -> Confusion {
    let mut c = Confusion::default();
    for r in records {
        match (f(r), r.ground_truth) {
            (true, true) => c.pass_pass += 1,
            (true, false) => c.pass_fail += 1,
            (false, true) => c.fail_pass += 1,
            (false, false) => c.fail_fail += 1,
        }
    }
    let n = records.len().max(1) as f64;
    c.agreement = (c.pass_pass + c.fail_fail) as f64 / n;
    c
}

/// Distribution summary of a per-run quantity.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Spread {
    /// Minimum.
    pub min: f64,
    /// Median.
    pub median: f64,
    /// 95th percentile.
    pub p95: f64,
    /// Maximum.
    pub max: f64,
    /// Values counted (finite).
    pub n: usize,
}

/// Summary of finite values (nearest-rank percentiles).
pub fn spread(values: impl IntoIterator<Item = f64>) -> Spread {
    let mut v: Vec<f64> = values.into_iter().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return Spread {
            min: f64::NAN,
            median: f64::NAN,
            p95: f64::NAN,
            max: f64::NAN,
            n: 0,
        };
    }
    v.sort_by(f64::total_cmp);
    let at = |p: f64| v[((p * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1];
    Spread {
        min: v[0],
        median: at(0.5),
        p95: at(0.95),
        max: v[v.len() - 1],
        n: v.len(),
    }
}

/// Per-module entries of `check.json`.
#[derive(Clone, Debug, Serialize)]
pub struct ModuleReport {
    /// The paper's criteria on pooled samples.
    #[serde(flatten)]
    pub criteria: ModuleCriteria,
    /// Largest decay ratio over runs.
    pub decay_ratio_max: f64,
    /// Share of runs whose transients of this module all decayed.
    pub decay_pass_fraction: f64,
    /// `decay_pass_fraction` reaches the pass level.
    pub decay_pass: bool,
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
    /// The decisive Theorem 1 verdict: the share of passing runs reaches `pass_level`.
    pub theorem1: bool,
    /// Share of runs passing the decisive test (3b with 3c).
    pub theorem1_pass_fraction: f64,
    /// The level.
    pub pass_level: f64,
    /// The paper's criteria on pooled samples, every module.
    pub paper_criteria: bool,
    /// A plain sentence on whether the paper's criteria were decisive here.
    pub paper_criteria_note: String,
    /// Theorem 2 (robust bounds) verdict, when computed.
    pub theorem2: Option<bool>,
    /// Share of runs meeting the ground truth.
    pub ground_truth_fraction: f64,
    /// Confusion tables per criterion against the ground truth.
    pub confusion: std::collections::BTreeMap<String, Confusion>,
    /// Per module.
    pub modules: std::collections::BTreeMap<String, ModuleReport>,
    /// Saturation and chatter over runs (SPEC 3c).
    pub saturation: serde_json::Value,
    /// Tracking metrics over runs.
    pub tracking: serde_json::Value,
    /// Theorem 2 report.
    pub robust: Option<serde_json::Value>,
    /// The settings used (echo).
    pub settings: serde_json::Value,
}

/// Merge parts and judge. The records come back in index order: borrowed from a single part
/// that holds them so (no copy of the table), else merged into a new table.
pub fn finalize<'a>(
    ctx: &RunContext,
    parts: &'a [Part],
) -> anyhow::Result<(
    CheckResult,
    std::borrow::Cow<'a, [RunRecord]>,
    Vec<ModuleCriteria>,
)> {
    let e = &ctx.exp;
    let spec = parts[0].spec;
    let mut pooled = parts[0].pooled.clone();
    for p in &parts[1..] {
        pooled
            .merge(&p.pooled)
            .context("merging pooled statistics")?;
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
    let theorem1_pass_fraction = frac(&|r| r.theorem1);
    let mut modules = std::collections::BTreeMap::new();
    let mut crits = Vec::new();
    for (m, name) in theorem1::names().iter().enumerate() {
        let c = theorem1::criteria(&pooled.modules[m], 0.95)
            .with_context(|| format!("the paper's criteria for the {name} module"))?;
        let decay_pass_fraction = frac(&|r| r.decay_pass[m]);
        modules.insert(
            name.to_string(),
            ModuleReport {
                criteria: c.clone(),
                decay_ratio_max: records
                    .iter()
                    .map(|r| r.decay_ratio_max[m])
                    .fold(0.0, f64::max),
                decay_pass_fraction,
                decay_pass: decay_pass_fraction >= ck.pass_level,
            },
        );
        crits.push(c);
    }
    let paper_criteria = crits.iter().all(|c| c.pass);
    let theorem1 = theorem1_pass_fraction >= ck.pass_level;
    let conf_paper = confusion(&records, |r| r.paper_pass);
    let conf_t1 = confusion(&records, |r| r.theorem1);
    let paper_criteria_note = format!(
        "The paper's criteria on pooled samples {} (every module: {}); per run they agree with the ground truth in {:.0} % of runs, the decisive incremental test with the saturation check in {:.0} %. {}",
        if paper_criteria { "pass" } else { "fail" },
        crits
            .iter()
            .zip(theorem1::names())
            .map(|(c, n)| format!("{n} S_e {:.2}, S_de {:.2}, areas II+IV / I+III {:.3e} / {:.3e}", c.spread_ratio_e, c.spread_ratio_rate, c.area_stable, c.area_unstable))
            .collect::<Vec<_>>()
            .join("; "),
        100.0 * conf_paper.agreement,
        100.0 * conf_t1.agreement,
        if paper_criteria == theorem1 {
            "Here the paper's verdict and the decisive verdict coincide, but over a periodic steady state the time average of e e' is zero, so the pooled statistics carry no sign by themselves (SPEC 3a): the decisive verdict is the incremental test."
        } else {
            "Here the paper's criteria disagree with the decisive verdict: they were not decisive."
        }
    );
    let mut confusion_map = std::collections::BTreeMap::new();
    confusion_map.insert("paper_criteria".into(), conf_paper);
    confusion_map.insert(
        "decay".into(),
        confusion(&records, |r| r.decay_pass.iter().all(|&p| p)),
    );
    confusion_map.insert(
        "saturation".into(),
        confusion(&records, |r| r.saturation_pass),
    );
    confusion_map.insert("theorem1".into(), conf_t1);
    let diverged_runs: Vec<(usize, u64)> = records
        .iter()
        .filter(|r| r.stop != "horizon")
        .map(|r| (r.index, r.seed))
        .collect();
    let saturation = serde_json::json!({
        "saturated_fraction": spread(records.iter().map(|r| r.saturated_fraction)),
        "chatter_hz": spread(records.iter().filter_map(|r| r.chatter_hz)),
        "chatter_amplitude_n": spread(records.iter().filter_map(|r| r.chatter_amplitude_n)),
        "sustained_runs": records.iter().filter(|r| !r.saturation_pass).count(),
        "threshold": ck.saturation_max,
    });
    let tracking = serde_json::json!({
        "tip_rms_error_m": spread(records.iter().filter_map(|r| r.tip_rms_error_m)),
        "residual_vibration_m": spread(records.iter().filter_map(|r| r.residual_vibration_m)),
        "settling_time_s": spread(records.iter().filter_map(|r| r.settling_time_s)),
        "overshoot_fraction": spread(records.iter().filter_map(|r| r.overshoot_fraction)),
        "peak_command_n": spread(records.iter().filter_map(|r| r.peak_command_n)),
    });
    let robust = if !ck.theorem2 {
        None
    } else if let [Part {
        robust: Some(r), ..
    }] = parts
    {
        Some(r.clone())
    } else {
        Some(theorem2(ctx, &spec).context("Theorem 2")?)
    };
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
        paper_criteria,
        paper_criteria_note,
        theorem2: robust.as_ref().map(|r| r.pass),
        ground_truth_fraction: frac(&|r| r.ground_truth),
        confusion: confusion_map,
        modules,
        saturation,
        tracking,
        robust: robust.as_ref().map(serde_json::to_value).transpose()?,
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
pub fn param_box(e: &crate::config::Experiment) -> anyhow::Result<crate::stability::ParamBox> {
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
pub fn theorem2(
    ctx: &RunContext,
    spec: &CheckSpec,
) -> anyhow::Result<crate::stability::RobustReport> {
    let e = &ctx.exp;
    let pbox = param_box(e)?;
    let reference = e.reference(spec.reference)?;
    let batch = Batch::new(ctx, spec.plant, spec.controller, reference, spec.runs);
    let draws: Vec<_> = (0..spec.runs.min(e.check.robust_draws))
        .map(|i| super::runner::draw(e, &batch.sampler, &batch.reference, i).params)
        .collect();
    let opts = crate::stability::robust::RobustOptions::default();
    Ok(crate::stability::robust::analyze_rigid(
        e,
        spec.reference,
        &pbox,
        &draws,
        &opts,
    )?)
}

/// Write `runs.csv`, row by row through a buffered file beside it, renamed into place at the
/// end (the table is never held in memory whole).
pub fn write_runs_csv(path: &Path, ctx: &RunContext, records: &[RunRecord]) -> anyhow::Result<()> {
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty());
    if let Some(d) = dir {
        std::fs::create_dir_all(d).with_context(|| format!("creating {}", d.display()))?;
    }
    let mut tmp_name = path.file_name().unwrap_or_default().to_os_string();
    tmp_name.push(".tmp");
    let tmp = path.with_file_name(tmp_name);
    let file =
        std::fs::File::create(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
    let mut w = csv::Writer::from_writer(std::io::BufWriter::new(file));
    let mut head: Vec<String> = vec!["index".into(), "seed".into()];
    head.extend(ctx.exp.uncertainty.items.iter().map(|i| i.name.clone()));
    for h in [
        "stop",
        "diverged_at_s",
        "tip_rms_error_m",
        "tip_max_error_m",
        "residual_vibration_m",
        "settling_time_s",
        "overshoot_fraction",
        "peak_command_n",
        "saturated_fraction",
        "chatter_hz",
        "chatter_amplitude_n",
        "decay_ratio_max_output",
        "decay_ratio_max_base",
        "decay_ratio_max_actuator",
        "decay_pass_output",
        "decay_pass_base",
        "decay_pass_actuator",
        "saturation_pass",
        "paper_pass",
        "theorem1",
        "ground_truth",
    ] {
        head.push(h.into());
    }
    w.write_record(&head)?;
    let o = |v: Option<f64>| v.map_or(String::new(), |x| x.to_string());
    for r in records {
        let mut row: Vec<String> = vec![r.index.to_string(), r.seed.to_string()];
        row.extend(r.values.iter().map(|v| v.to_string()));
        row.extend([
            r.stop.clone(),
            o(r.diverged_at_s),
            o(r.tip_rms_error_m),
            o(r.tip_max_error_m),
            o(r.residual_vibration_m),
            o(r.settling_time_s),
            o(r.overshoot_fraction),
            o(r.peak_command_n),
            r.saturated_fraction.to_string(),
            o(r.chatter_hz),
            o(r.chatter_amplitude_n),
            r.decay_ratio_max[0].to_string(),
            r.decay_ratio_max[1].to_string(),
            r.decay_ratio_max[2].to_string(),
            r.decay_pass[0].to_string(),
            r.decay_pass[1].to_string(),
            r.decay_pass[2].to_string(),
            r.saturation_pass.to_string(),
            r.paper_pass.to_string(),
            r.theorem1.to_string(),
            r.ground_truth.to_string(),
        ]);
        w.write_record(&row)?;
    }
    let buf = w
        .into_inner()
        .map_err(|e| anyhow::anyhow!("{}: {e}", tmp.display()))?;
    let file = buf
        .into_inner()
        .map_err(|e| anyhow::anyhow!("{}: {e}", tmp.display()))?;
    file.sync_all()
        .with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("writing {}", path.display()))?;
    Ok(())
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
        "Theorem 1 (decisive: incremental test + no sustained saturation): {} ({:.1} % of runs pass, level {:.0} %)",
        if r.theorem1 { "PASS" } else { "FAIL" },
        100.0 * r.theorem1_pass_fraction,
        100.0 * r.pass_level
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
        "ground truth met by {:.1} % of runs",
        100.0 * r.ground_truth_fraction
    );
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
        "confusion vs ground truth (pass/pass, pass/fail, fail/pass, fail/fail):"
    );
    for (k, c) in &r.confusion {
        let _ = writeln!(
            s,
            "  {:<15} {:>5} {:>5} {:>5} {:>5}  agreement {:.1} %",
            k,
            c.pass_pass,
            c.pass_fail,
            c.fail_pass,
            c.fail_fail,
            100.0 * c.agreement
        );
    }
    s
}
