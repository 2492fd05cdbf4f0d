//! `mmi compare`: every controller on the same seeded Monte Carlo set.
//!
//! Run `i` of every controller draws the same plant, initial conditions, reference, sensor
//! noise and pulses (they derive from (master seed, i) only), so the controllers differ in
//! nothing but themselves. Each run is the Monte Carlo issue's run (a plain and a pulsed
//! simulation, [`Batch::run`]); the summary per controller is the median and the 95th
//! percentile over draws of the tracking metrics, the share of draws meeting the ground truth
//! (`stable_fraction`) and the decisive Theorem 1 verdict (for controllers without MMI's
//! modules, its pulse test on the tip and cart errors: [`judged_modules`]).
//!
//! `compare.json` is a function of the run records alone, so a sharded run merged gives it
//! byte for byte. The compute time of each controller (`timing.json`) is measured apart, by
//! replaying the measurements of a nominal closed loop through a fresh controller, and kept
//! out of `compare.json`.
use super::check::{proportion, Shard};
use super::progress::Progress;
use super::runner::{judged_modules, Batch, RunRecord};
use super::summary::{Counted, Metric, MetricSummary};
use crate::config::ReferenceKind;
use crate::config::{ControllerKind, PlantKind};
use crate::controller::{Controller, Measurement, Reference, Signals};
use crate::montecarlo::{McError, McResult, StepContext as _};
use crate::sim::run::RunContext;
use crate::sim::{simulate, Trace};
use crate::stats::binomial::Decision;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The `format` of a compare part.
/// Version 2 (issue 12): the records carry the tracking-only truth and the undecided pulse
/// test, the results the intervals and decisions; parts of version 1 are refused by name.
pub const COMPARE_PART_FORMAT: &str = "mmi-compare-part-2";

/// What a comparison runs.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct CompareSpec {
    /// Plant.
    pub plant: PlantKind,
    /// Reference.
    pub reference: ReferenceKind,
    /// Runs per controller (all shards).
    pub runs: usize,
    /// The controllers, in order.
    pub controllers: Vec<ControllerKind>,
}

/// One controller's runs of a shard, in index order.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ControllerRuns {
    /// The controller.
    pub controller: ControllerKind,
    /// Its run records.
    pub records: Vec<RunRecord>,
}

/// Measured compute time of one controller (not part of the identity of results).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ControllerTiming {
    /// The controller's own compute per sample, ns (best of several replays of a nominal
    /// closed loop's measurements).
    pub step_time_ns: f64,
    /// Wall time of the controller's Monte Carlo runs in this shard, s.
    pub wall_s: f64,
}

/// A partial result: one shard of a comparison.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ComparePart {
    /// [`COMPARE_PART_FORMAT`].
    pub format: String,
    /// The experiment's name.
    pub experiment: String,
    /// The experiment's hash.
    pub hash: String,
    /// What was run.
    pub spec: CompareSpec,
    /// Which shard.
    pub shard: Shard,
    /// The runs per controller, in the spec's order.
    pub runs: Vec<ControllerRuns>,
    /// Timings by controller name.
    pub timing: BTreeMap<String, ControllerTiming>,
}

impl super::parts::ShardPart for ComparePart {
    const WHAT: &'static str = "compare";
    const BATCH: &'static str = "comparison";
    const FORMAT: &'static str = COMPARE_PART_FORMAT;
    super::parts::part_fields!();
    fn identity(&self) -> Vec<(&'static str, String)> {
        vec![("spec", format!("{:?}", self.spec))]
    }
}

/// One controller's summary in `compare.json`. The metric fields, `quantile_ci` and
/// `missing` are read from the controller's [`MetricSummary`] (rule [`Counted::NotNan`]),
/// under `compare.json`'s names: `<metric>` the median, `<metric>_p95` the 95th percentile.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ControllerSummary {
    /// Median over draws of the harmonic tip RMS error, m (null for a reference without one).
    pub tip_rms_error_m: Option<f64>,
    /// Its 95th percentile, m.
    pub tip_rms_error_m_p95: Option<f64>,
    /// Median residual vibration, m.
    pub residual_vibration_m: Option<f64>,
    /// Its 95th percentile, m.
    pub residual_vibration_m_p95: Option<f64>,
    /// Median worst settling time of the jumps, s (null without jumps or when none settles).
    pub settling_time_s: Option<f64>,
    /// Its 95th percentile, s.
    pub settling_time_s_p95: Option<f64>,
    /// Median worst overshoot, fraction of the jump.
    pub overshoot_fraction: Option<f64>,
    /// Its 95th percentile.
    pub overshoot_fraction_p95: Option<f64>,
    /// Median saturated fraction of the samples after the start-up.
    pub saturated_fraction: Option<f64>,
    /// Its 95th percentile.
    pub saturated_fraction_p95: Option<f64>,
    /// Share of the draws meeting the ground truth (tracks within the bounds, no sustained
    /// saturation, no divergence).
    pub stable_fraction: f64,
    /// Clopper-Pearson interval of `stable_fraction` (the ground-truth fraction).
    pub ground_truth_ci: [f64; 2],
    /// The ground truth's three-way decision against `pass_level`.
    pub ground_truth_decision: Decision,
    /// The decisive Theorem 1 verdict: true exactly when `theorem1_decision` is `"pass"`.
    pub theorem1: bool,
    /// The share of draws passing the decisive test.
    pub theorem1_pass_fraction: f64,
    /// Draws passing the decisive test.
    pub theorem1_passing: usize,
    /// Two-sided Clopper-Pearson interval of the pass fraction.
    pub theorem1_pass_ci: [f64; 2],
    /// One-sided lower bound of the pass fraction.
    pub theorem1_pass_bound: f64,
    /// One-sided upper bound of the pass fraction.
    pub theorem1_pass_upper_bound: f64,
    /// `"pass"`, `"fail"` or `"undecided"` (the rule of `mmi check`).
    pub theorem1_decision: Decision,
    /// When undecided: the draws at which the observed fraction, if it held, would decide.
    pub runs_needed: Option<u64>,
    /// Distribution-free intervals (order statistics) of each metric's median and 95th
    /// percentile: `{metric: {median_ci: [lo, hi], p95_ci: [lo, hi]}}`, an end null when too
    /// few draws have the metric.
    pub quantile_ci: BTreeMap<String, QuantileCi>,
    /// The modules the decisive test judges (`output` = tip error, `base` = cart error,
    /// `actuator`).
    pub judged_modules: Vec<String>,
    /// Draws whose run diverged.
    pub diverged: usize,
    /// Draws a metric was missing from (settling never reached, say), per metric.
    pub missing: BTreeMap<String, usize>,
}

/// The intervals of one metric's median and 95th percentile.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct QuantileCi {
    /// Interval of the median.
    pub median_ci: [Option<f64>; 2],
    /// Interval of the 95th percentile.
    pub p95_ci: [Option<f64>; 2],
}

/// `compare.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CompareResult {
    /// Experiment name.
    pub experiment: String,
    /// Experiment hash.
    pub hash: String,
    /// Master seed.
    pub seed: u64,
    /// Plant.
    pub plant: String,
    /// Reference name.
    pub reference: String,
    /// Runs per controller.
    pub runs: usize,
    /// The level the decisive verdict's pass share must reach.
    pub pass_level: f64,
    /// Confidence of the intervals and decisions (`[check] confidence`).
    pub confidence: f64,
    /// The summaries by controller name.
    pub controllers: BTreeMap<String, ControllerSummary>,
}

/// The `q`-quantile (0..=1) of `v`: the project's one definition,
/// [`crate::stats::quantile::quantile`] (linear interpolation, numpy's default). `None` if
/// empty.
pub fn quantile(v: &[f64], q: f64) -> Option<f64> {
    crate::stats::quantile::quantile(v, q)
}

/// Summarize one controller's records.
/// The harmonic tip RMS error is summarized for references without jumps only (on a rectangle
/// it measures the jumps, not the controller); `has_jumps` says which.
pub fn summarize_controller(
    controller: ControllerKind,
    records: &[RunRecord],
    pass_level: f64,
    confidence: f64,
    has_jumps: bool,
) -> ControllerSummary {
    let left_out: &[Metric] = if has_jumps {
        &[Metric::TipRmsError]
    } else {
        &[]
    };
    let m = MetricSummary::of(records, Counted::NotNan, confidence, left_out);
    let stat = |k: Metric| {
        let sp = m.spread(k);
        (sp.median_opt(), sp.p95_opt())
    };
    let tip = stat(Metric::TipRmsError);
    let res = stat(Metric::ResidualVibration);
    let set = stat(Metric::SettlingTime);
    let ovs = stat(Metric::Overshoot);
    let sat = stat(Metric::SaturatedFraction);
    let missing = Metric::COMPARED
        .iter()
        .map(|&k| (k.key().to_string(), m.get(k).missing))
        .collect();
    let cis = Metric::COMPARED
        .iter()
        .map(|&k| {
            let sp = m.spread(k);
            (
                k.key().to_string(),
                QuantileCi {
                    median_ci: sp.median_ci,
                    p95_ci: sp.p95_ci,
                },
            )
        })
        .collect();
    let n = records.len().max(1) as f64;
    let passing = records.iter().filter(|r| r.theorem1).count();
    let pass = passing as f64 / n;
    let t1 = proportion(passing as u64, records.len() as u64, pass_level, confidence);
    let truth = records.iter().filter(|r| r.ground_truth).count();
    let gt = proportion(truth as u64, records.len() as u64, pass_level, confidence);
    let names = ["output", "base", "actuator"];
    ControllerSummary {
        tip_rms_error_m: tip.0,
        tip_rms_error_m_p95: tip.1,
        residual_vibration_m: res.0,
        residual_vibration_m_p95: res.1,
        settling_time_s: set.0,
        settling_time_s_p95: set.1,
        overshoot_fraction: ovs.0,
        overshoot_fraction_p95: ovs.1,
        saturated_fraction: sat.0,
        saturated_fraction_p95: sat.1,
        stable_fraction: truth as f64 / n,
        ground_truth_ci: gt.ci,
        ground_truth_decision: gt.decision,
        theorem1: t1.decision == Decision::Pass,
        theorem1_pass_fraction: pass,
        theorem1_passing: passing,
        theorem1_pass_ci: t1.ci,
        theorem1_pass_bound: t1.lower,
        theorem1_pass_upper_bound: t1.upper,
        theorem1_decision: t1.decision,
        runs_needed: t1.runs_needed,
        quantile_ci: cis,
        judged_modules: judged_modules(controller)
            .iter()
            .zip(names)
            .filter(|(j, _)| **j)
            .map(|(_, n)| n.to_string())
            .collect(),
        diverged: records.iter().filter(|r| r.stop != "horizon").count(),
        missing,
    }
}

/// A controller wrapper that records the measurements it is fed (for the timing replay).
struct Recorder {
    inner: Box<dyn Controller>,
    log: Vec<Measurement>,
}

impl Controller for Recorder {
    fn name(&self) -> &'static str {
        self.inner.name()
    }
    fn reset(&mut self) {
        self.inner.reset();
        self.log.clear();
    }
    fn step(&mut self, k: usize, meas: &Measurement, reference: &Reference) -> f64 {
        self.log.push(*meas);
        self.inner.step(k, meas, reference)
    }
    fn signals(&self) -> Signals {
        self.inner.signals()
    }
}

/// The nominal closed loop of a controller (for the figures) and its compute per sample:
/// the measurements of the loop are replayed through a fresh controller `reps` times (the
/// controller sees exactly the inputs of the closed loop, without the plant's cost) and the
/// best time per sample is kept.
pub fn nominal_and_step_time(
    ctx: &RunContext,
    plant: PlantKind,
    controller: ControllerKind,
    reference: &Reference,
    reps: usize,
) -> McResult<(Trace, f64)> {
    let e = &ctx.exp;
    let setup = ctx.setup(reference.clone(), Vec::new(), e.seed);
    let mut p = ctx.plant(plant, &e.plant)?;
    let mut rec = Recorder {
        inner: ctx.controller(controller),
        log: Vec::with_capacity(setup.n_samples + 1),
    };
    let trace = simulate(p.as_mut(), &mut rec, &setup);
    let log = rec.log;
    let mut best = f64::INFINITY;
    for _ in 0..reps.max(1) {
        let mut c = ctx.controller(controller);
        let t0 = std::time::Instant::now();
        let mut acc = 0.0;
        for (k, m) in log.iter().enumerate() {
            acc += c.step(k, m, &setup.reference);
        }
        let dt = t0.elapsed().as_secs_f64();
        std::hint::black_box(acc);
        best = best.min(dt * 1e9 / log.len().max(1) as f64);
    }
    Ok((trace, best))
}

/// Run one shard of a comparison.
pub fn run_compare_part(
    ctx: &RunContext,
    spec: &CompareSpec,
    shard: Shard,
    progress: &dyn Progress,
) -> McResult<ComparePart> {
    let e = &ctx.exp;
    let reference = e.reference(spec.reference)?;
    let range = shard.range(spec.runs);
    let bar = progress.bar((range.len() * spec.controllers.len()) as u64, "runs");
    let mut runs = Vec::new();
    let mut timing = BTreeMap::new();
    for &kind in &spec.controllers {
        let t0 = std::time::Instant::now();
        let batch = Batch::new(ctx, spec.plant, kind, reference.clone(), spec.runs);
        let records: Vec<RunRecord> = range
            .clone()
            .into_par_iter()
            .with_max_len(1)
            .map(|i| {
                let r = batch.run(i).map(|o| o.record);
                bar.inc(1);
                r
            })
            .collect::<McResult<_>>()
            .with_step(|| format!("running {}", kind.as_str()))?;
        let wall_s = t0.elapsed().as_secs_f64();
        let (_, step_time_ns) = nominal_and_step_time(ctx, spec.plant, kind, &reference, 5)?;
        timing.insert(
            kind.as_str().to_string(),
            ControllerTiming {
                step_time_ns,
                wall_s,
            },
        );
        runs.push(ControllerRuns {
            controller: kind,
            records,
        });
    }
    bar.finish();
    Ok(ComparePart {
        format: COMPARE_PART_FORMAT.into(),
        experiment: e.name.clone(),
        hash: e.hash.clone(),
        spec: spec.clone(),
        shard,
        runs,
        timing,
    })
}

/// The records of every controller, parts concatenated in shard order.
pub fn records_by_controller(parts: &[ComparePart]) -> Vec<(ControllerKind, Vec<RunRecord>)> {
    let Some(p0) = parts.first() else {
        return Vec::new();
    };
    p0.spec
        .controllers
        .iter()
        .enumerate()
        .map(|(j, &kind)| {
            let recs = parts
                .iter()
                .filter_map(|p| p.runs.get(j))
                .flat_map(|r| r.records.iter().cloned())
                .collect();
            (kind, recs)
        })
        .collect()
}

/// `compare.json` of a complete set of parts.
pub fn summarize(ctx: &RunContext, parts: &[ComparePart]) -> McResult<CompareResult> {
    let e = &ctx.exp;
    let p0 = parts
        .first()
        .ok_or_else(|| McError::Input("no parts given".into()))?;
    let reference = e.reference(p0.spec.reference)?;
    let has_jumps = !reference.jumps(e.sim.duration).is_empty();
    let controllers = records_by_controller(parts)
        .into_iter()
        .map(|(kind, recs)| {
            (
                kind.as_str().to_string(),
                summarize_controller(
                    kind,
                    &recs,
                    e.check.pass_level,
                    e.check.confidence,
                    has_jumps,
                ),
            )
        })
        .collect();
    Ok(CompareResult {
        experiment: e.name.clone(),
        hash: e.hash.clone(),
        seed: e.seed,
        plant: p0.spec.plant.as_str().to_string(),
        reference: reference.name().to_string(),
        runs: p0.spec.runs,
        pass_level: e.check.pass_level,
        confidence: e.check.confidence,
        controllers,
    })
}

/// `timing.json`: per controller the median over shards of the step time and the summed wall
/// time of its runs.
pub fn merged_timing(parts: &[ComparePart]) -> serde_json::Value {
    let mut out = serde_json::Map::new();
    if let Some(p0) = parts.first() {
        for kind in &p0.spec.controllers {
            let name = kind.as_str();
            let ts: Vec<ControllerTiming> = parts
                .iter()
                .filter_map(|p| p.timing.get(name).copied())
                .collect();
            let steps: Vec<f64> = ts.iter().map(|t| t.step_time_ns).collect();
            out.insert(
                name.to_string(),
                serde_json::json!({
                    "step_time_ns": quantile(&steps, 0.5),
                    "wall_s": ts.iter().map(|t| t.wall_s).sum::<f64>(),
                }),
            );
        }
    }
    serde_json::json!({ "controllers": out, "shards": parts.len() })
}

/// The comparison as a text table.
pub fn table(r: &CompareResult, order: &[ControllerKind]) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{} plant, {} reference, {} runs per controller (seed {}), medians [95th percentiles]:",
        r.plant, r.reference, r.runs, r.seed
    );
    let _ = writeln!(
        s,
        "{:<5} {:>17} {:>17} {:>15} {:>15} {:>15} {:>8} {:>16}",
        "",
        "tip RMS mm",
        "residual mm",
        "settling s",
        "overshoot %",
        "saturated %",
        "stable",
        "Theorem 1"
    );
    let f = |m: Option<f64>, p: Option<f64>, scale: f64, prec: usize| match (m, p) {
        (Some(m), Some(p)) => format!("{:.prec$} [{:.prec$}]", m * scale, p * scale),
        _ => "n/a".to_string(),
    };
    for kind in order {
        let Some(c) = r.controllers.get(kind.as_str()) else {
            continue;
        };
        let _ = writeln!(
            s,
            "{:<5} {:>17} {:>17} {:>15} {:>15} {:>15} {:>7.1}% {:>9} {:>5.1}%",
            kind.as_str(),
            f(c.tip_rms_error_m, c.tip_rms_error_m_p95, 1e3, 3),
            f(c.residual_vibration_m, c.residual_vibration_m_p95, 1e3, 3),
            f(c.settling_time_s, c.settling_time_s_p95, 1.0, 3),
            f(c.overshoot_fraction, c.overshoot_fraction_p95, 100.0, 2),
            f(c.saturated_fraction, c.saturated_fraction_p95, 100.0, 2),
            100.0 * c.stable_fraction,
            c.theorem1_decision.upper(),
            100.0 * c.theorem1_pass_fraction,
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantile_is_the_projects_linear_rule() {
        // numpy.quantile([1, 2, 3, 4], 0.95) = 3.85
        assert!((quantile(&[4.0, 1.0, 3.0, 2.0], 0.95).unwrap() - 3.85).abs() < 1e-12);
    }
}
