//! `mmi sweep`: a Monte Carlo check batch at every point of a parameter grid (the Cartesian
//! product of `--param NAME=START:STOP:N` ranges) or of `--sobol M` Sobol points in the
//! `NAME=START:STOP` box. A point is made by editing the experiment's TOML value at the dotted
//! path and validating it again, so every numeric field of the file is sweepable and a bad name
//! or value gets the normal validation error. Points run in order, each batch in parallel
//! inside, and the numbers do not depend on the thread count (the check batch does not).
//! Writes `sweep.csv` (one row per point, the parameter values first), `sweep.json` and the
//! figures of `crate::report::sweep_figs`.
use super::check::{finalize, run_part, CheckSpec, Shard};
use super::summary::{Counted, Metric, MetricSummary};
pub use crate::config::sweep_spec::{get_path, points, set_path, ParamSpec, SweepSpec};
use crate::config::ControllerKind;
use crate::config::Experiment;
use crate::montecarlo::{McError, McResult, StepContext as _};
use crate::sim::run::RunContext;
use crate::stats::binomial::Decision;
use serde::{Deserialize, Deserializer, Serialize};

/// The experiment as a complete TOML value (every field present, defaults included), so that a
/// path can name a field the file leaves at its default.
pub fn full_value(exp: &Experiment) -> McResult<toml::Value> {
    toml::Value::try_from(exp.to_raw()).step("serializing the experiment")
}

/// Validate an edited value as an experiment (anchored at `exp`'s path).
pub fn revalidate(value: &toml::Value, exp: &Experiment) -> McResult<Experiment> {
    let text = toml::to_string(value).step("serializing the edited experiment")?;
    Ok(Experiment::from_str(&text, &exp.path)?)
}

/// JSON has no NaN: serde_json writes a non-finite number as `null` (a metric no run had);
/// read `null` back as NaN so a part's numbers survive the round trip.
fn num_or_null<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// The numbers of one sweep point. The metric fields are read from the point's
/// [`MetricSummary`] (rule [`Counted::Finite`], as `check.json`), under `sweep.csv`'s names.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PointResult {
    /// Point index (order of the grid or of the Sobol sequence).
    pub point: usize,
    /// The parameter values, in `--param` order.
    pub values: Vec<f64>,
    /// Monte Carlo runs.
    pub runs: usize,
    /// Diverged runs.
    pub diverged: usize,
    /// The decisive Theorem 1 verdict.
    pub theorem1: bool,
    /// Share of runs passing the decisive test.
    #[serde(deserialize_with = "num_or_null")]
    pub theorem1_pass_fraction: f64,
    /// The paper's criteria on pooled samples.
    pub paper_criteria: bool,
    /// Share of runs meeting the ground truth.
    #[serde(deserialize_with = "num_or_null")]
    pub ground_truth_fraction: f64,
    /// Median tip RMS error over runs, m.
    #[serde(deserialize_with = "num_or_null")]
    pub tip_rms_median_m: f64,
    /// 95th percentile of the tip RMS error, m.
    #[serde(deserialize_with = "num_or_null")]
    pub tip_rms_p95_m: f64,
    /// Median residual vibration, m.
    #[serde(deserialize_with = "num_or_null")]
    pub residual_median_m: f64,
    /// Median settling time, s.
    #[serde(deserialize_with = "num_or_null")]
    pub settling_median_s: f64,
    /// Median overshoot fraction.
    #[serde(deserialize_with = "num_or_null")]
    pub overshoot_median: f64,
    /// Median saturated fraction of the command.
    #[serde(deserialize_with = "num_or_null")]
    pub saturated_fraction_median: f64,
    /// The point's three-way Theorem 1 decision (the rule of `mmi check`); `theorem1` is true
    /// exactly when it is `"pass"`.
    pub theorem1_decision: Decision,
    /// Two-sided Clopper-Pearson interval of the pass fraction.
    pub theorem1_pass_ci: [f64; 2],
    /// One-sided lower bound of the pass fraction.
    pub theorem1_pass_bound: f64,
    /// When undecided: the runs at which the observed fraction, if it held, would decide.
    pub runs_needed: Option<u64>,
    /// Clopper-Pearson interval of the ground-truth fraction.
    pub ground_truth_ci: [f64; 2],
}

/// Column names of `sweep.csv` after the parameter columns.
pub const METRIC_COLUMNS: [&str; 20] = [
    "point",
    "runs",
    "diverged",
    "theorem1",
    "theorem1_pass_fraction",
    "paper_criteria",
    "ground_truth_fraction",
    "tip_rms_median_m",
    "tip_rms_p95_m",
    "residual_median_m",
    "settling_median_s",
    "overshoot_median",
    "saturated_fraction_median",
    "theorem1_decision",
    "theorem1_pass_ci_lo",
    "theorem1_pass_ci_hi",
    "theorem1_pass_bound",
    "runs_needed",
    "ground_truth_ci_lo",
    "ground_truth_ci_hi",
];

/// Run one point: edit, validate, check batch with Theorem 2 off.
pub fn run_point(
    base: &toml::Value,
    exp: &Experiment,
    spec: &SweepSpec,
    point: usize,
    values: &[f64],
) -> McResult<PointResult> {
    let mut v = base.clone();
    for (p, x) in spec.params.iter().zip(values) {
        set_path(&mut v, &p.path, &format!("{x:?}"))?;
    }
    let mut e = revalidate(&v, exp).with_step(|| {
        format!(
            "sweep point {point} ({})",
            spec.params
                .iter()
                .zip(values)
                .map(|(p, x)| format!("{} = {x}", p.path))
                .collect::<Vec<_>>()
                .join(", ")
        )
    })?;
    e.check.theorem2 = false;
    let runs = spec.runs.unwrap_or(e.check.runs);
    let ctx = RunContext::new(&e, false)?;
    let cs = CheckSpec {
        plant: spec.plant,
        reference: spec.reference,
        controller: ControllerKind::Mmi,
        runs,
    };
    let parts = [run_part(&ctx, &cs, Shard::ALL, &super::progress::Silent)?];
    let (r, records, _) = finalize(&ctx, &parts)?;
    let m = MetricSummary::of(&records, Counted::Finite, e.check.confidence, &[]);
    let median = |k: Metric| m.spread(k).median;
    Ok(PointResult {
        point,
        values: values.to_vec(),
        runs: r.runs,
        diverged: r.diverged,
        theorem1: r.theorem1,
        theorem1_pass_fraction: r.theorem1_pass_fraction,
        paper_criteria: r.paper_criteria,
        ground_truth_fraction: r.ground_truth_fraction,
        tip_rms_median_m: median(Metric::TipRmsError),
        tip_rms_p95_m: m.spread(Metric::TipRmsError).p95,
        residual_median_m: median(Metric::ResidualVibration),
        settling_median_s: median(Metric::SettlingTime),
        overshoot_median: median(Metric::Overshoot),
        saturated_fraction_median: median(Metric::SaturatedFraction),
        theorem1_decision: r.theorem1_decision,
        theorem1_pass_ci: r.theorem1_pass_ci,
        theorem1_pass_bound: r.theorem1_pass_bound,
        runs_needed: r.runs_needed,
        ground_truth_ci: r.ground_truth_ci,
    })
}

fn cell(x: f64) -> String {
    if x.is_finite() {
        format!("{x}")
    } else {
        String::new()
    }
}

/// `sweep.csv` text: the parameter columns, then [`METRIC_COLUMNS`]; empty cells for metrics
/// no run had (e.g. settling under a harmonic reference).
pub fn csv_text(params: &[ParamSpec], rows: &[PointResult]) -> McResult<String> {
    let mut w = csv::Writer::from_writer(Vec::new());
    let mut head: Vec<&str> = params.iter().map(|p| p.path.as_str()).collect();
    head.extend(METRIC_COLUMNS);
    w.write_record(&head)?;
    for r in rows {
        let mut row: Vec<String> = r.values.iter().map(|&x| cell(x)).collect();
        row.extend([
            r.point.to_string(),
            r.runs.to_string(),
            r.diverged.to_string(),
            r.theorem1.to_string(),
            cell(r.theorem1_pass_fraction),
            r.paper_criteria.to_string(),
            cell(r.ground_truth_fraction),
            cell(r.tip_rms_median_m),
            cell(r.tip_rms_p95_m),
            cell(r.residual_median_m),
            cell(r.settling_median_s),
            cell(r.overshoot_median),
            cell(r.saturated_fraction_median),
            r.theorem1_decision.as_str().to_string(),
            cell(r.theorem1_pass_ci[0]),
            cell(r.theorem1_pass_ci[1]),
            cell(r.theorem1_pass_bound),
            r.runs_needed.map_or(String::new(), |m| m.to_string()),
            cell(r.ground_truth_ci[0]),
            cell(r.ground_truth_ci[1]),
        ]);
        w.write_record(&row)?;
    }
    let bytes = w.into_inner().map_err(|e| McError::Failed(e.to_string()))?;
    String::from_utf8(bytes).map_err(|e| McError::Failed(e.to_string()))
}

/// Format tag of a sweep's partial result (`sweep-part-i-of-n.json`).
/// Version 2 (issue 12): the records carry the tracking-only truth and the undecided pulse
/// test, the results the intervals and decisions; parts of version 1 are refused by name.
pub const PART_FORMAT: &str = "mmi-sweep-part/2";

/// `sweep.json`: what the sweep ran and its results. A one-machine sweep and the merge of its
/// shards write it through the same [`write_outputs`], so the two are byte-identical.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SweepResult {
    /// The experiment's name.
    pub experiment: String,
    /// The experiment's hash (with the `--set` overrides applied).
    pub hash: String,
    /// Master seed.
    pub seed: u64,
    /// Plant (`rigid`, `fe`).
    pub plant: String,
    /// Reference (`harmonic`, `rectangular`).
    pub reference: String,
    /// `grid` or `sobol`.
    pub mode: String,
    /// The ranges.
    pub params: Vec<ParamSpec>,
    /// The `--set` overrides, as given.
    pub set: Vec<String>,
    /// Points of the whole sweep.
    pub points: usize,
    /// The shard these results cover (`0/1` for the whole sweep).
    pub shard: Shard,
    /// Theorem 2 at the points (always off in a sweep).
    pub theorem2: bool,
    /// One entry per point of the shard, in point order.
    pub results: Vec<PointResult>,
}

/// A sweep shard's partial result: what `mmi merge` reads.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SweepPart {
    /// [`PART_FORMAT`].
    pub format: String,
    /// `--runs` as given (`None`: each point's `check.runs`): parts of different batch sizes
    /// are refused.
    pub runs: Option<usize>,
    /// Wall time of the shard, s (not part of the identity of results).
    pub timing_s: f64,
    /// The shard's results.
    pub sweep: SweepResult,
}

impl super::parts::ShardPart for SweepPart {
    const WHAT: &'static str = "sweep";
    const BATCH: &'static str = "sweep";
    const FORMAT: &'static str = PART_FORMAT;
    fn format(&self) -> &str {
        &self.format
    }
    fn experiment(&self) -> &str {
        &self.sweep.experiment
    }
    fn hash(&self) -> &str {
        &self.sweep.hash
    }
    fn shard(&self) -> Shard {
        self.sweep.shard
    }
    fn identity(&self) -> Vec<(&'static str, String)> {
        let x = &self.sweep;
        let show = |v: &dyn std::fmt::Debug| format!("{v:?}");
        vec![
            ("seed", show(&x.seed)),
            ("plant", show(&x.plant)),
            ("reference", show(&x.reference)),
            ("mode", show(&x.mode)),
            ("params", show(&x.params)),
            ("set", show(&x.set)),
            ("points", show(&x.points)),
            ("runs", show(&self.runs)),
            ("theorem2", show(&x.theorem2)),
        ]
    }
}

/// One shard's wall time, s, and points (for `timing.json`; not part of the results).
pub type ShardTiming = (Shard, f64, usize);

/// The merge of sweep parts (`(file name, text)` pairs, every one tagged [`PART_FORMAT`]):
/// refuses parts of another experiment or sweep and a missing or duplicated shard, naming
/// them; returns the merged result (exactly the one-machine sweep's) and the shards' timing.
pub fn merge_parts(texts: &[(String, String)]) -> Result<(SweepResult, Vec<ShardTiming>), McError> {
    let parts: Vec<(String, SweepPart)> = super::parts::read_parts(texts)?;
    let Some((_, p0)) = parts.first() else {
        return Err(McError::Input("no parts given".into()));
    };
    let mut results = Vec::with_capacity(p0.sweep.points);
    let mut timing = Vec::new();
    for (name, p) in &parts {
        let want = p.sweep.shard.range(p.sweep.points);
        let got: Vec<usize> = p.sweep.results.iter().map(|r| r.point).collect();
        if got != want.clone().collect::<Vec<_>>() {
            return Err(McError::Input(format!(
                "{name}: holds points {got:?}, but shard {}/{} covers {want:?}",
                p.sweep.shard.index, p.sweep.shard.count
            )));
        }
        results.extend(p.sweep.results.iter().cloned());
        timing.push((p.sweep.shard, p.timing_s, p.sweep.results.len()));
    }
    let merged = SweepResult {
        shard: Shard::ALL,
        results,
        ..p0.sweep.clone()
    };
    Ok((merged, timing))
}

/// The printed summary: one line per point.
pub fn table(params: &[ParamSpec], rows: &[PointResult]) -> String {
    let mut s = String::new();
    // each parameter column as wide as its full dotted path
    let widths: Vec<usize> = params.iter().map(|p| p.path.len().max(10)).collect();
    for (p, w) in params.iter().zip(&widths) {
        s.push_str(&format!("{:>w$} ", p.path, w = *w));
    }
    s.push_str("        T1  pass%  [interval]    paper  truth%  tip_rms_med  sat_med  div\n");
    for r in rows {
        for (x, w) in r.values.iter().zip(&widths) {
            s.push_str(&format!("{x:>w$.6} ", w = *w));
        }
        s.push_str(&format!(
            " {:>9} {:>6.1} [{:>5.1},{:>5.1}] {:>6} {:>7.1} {:>12.4e} {:>8.4} {:>4}\n",
            r.theorem1_decision.as_str(),
            100.0 * r.theorem1_pass_fraction,
            100.0 * r.theorem1_pass_ci[0],
            100.0 * r.theorem1_pass_ci[1],
            if r.paper_criteria { "pass" } else { "fail" },
            100.0 * r.ground_truth_fraction,
            r.tip_rms_median_m,
            r.saturated_fraction_median,
            r.diverged
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_a_grid_range_and_rejects_bad_ones() {
        let p = ParamSpec::parse("controller.mmi.base.proximity=0.3:0.9:7", false).unwrap();
        assert_eq!(p.path, "controller.mmi.base.proximity");
        assert_eq!(p.values().len(), 7);
        assert_eq!(p.values()[0], 0.3);
        assert_eq!(p.values()[6], 0.9);
        let d = ParamSpec::parse("a.b=2:1:3", false).unwrap();
        assert_eq!(d.values(), vec![2.0, 1.5, 1.0]);
        for bad in [
            "a.b",
            "=1:2:3",
            "a..b=1:2:3",
            "a=x:2:3",
            "a=1:2",
            "a=1:2:0",
            "a=1:2:-1",
            "a=1:2:2.5",
            "a=1:inf:3",
            "a=1:2:1",
        ] {
            assert!(ParamSpec::parse(bad, false).is_err(), "{bad}");
        }
        assert!(ParamSpec::parse("a=1:2", true).is_ok());
        assert!(ParamSpec::parse("a=1:2:3", true).is_err());
    }

    #[test]
    fn grid_is_the_cartesian_product_last_fastest() {
        let a = ParamSpec::parse("a=0:1:2", false).unwrap();
        let b = ParamSpec::parse("b=10:30:3", false).unwrap();
        let p = points(&[a, b], None, 0);
        assert_eq!(p.len(), 6);
        assert_eq!(p[0], vec![0.0, 10.0]);
        assert_eq!(p[1], vec![0.0, 20.0]);
        assert_eq!(p[5], vec![1.0, 30.0]);
    }

    #[test]
    fn sobol_points_stay_in_their_ranges() {
        let a = ParamSpec::parse("a=1:2", true).unwrap();
        let b = ParamSpec::parse("b=5:3", true).unwrap();
        let p = points(&[a, b], Some(16), 7);
        assert_eq!(p.len(), 16);
        for q in &p {
            assert!((1.0..=2.0).contains(&q[0]));
            assert!((3.0..=5.0).contains(&q[1]));
        }
        assert_eq!(p, points(&p_specs(), Some(16), 7));
    }

    fn p_specs() -> Vec<ParamSpec> {
        vec![
            ParamSpec::parse("a=1:2", true).unwrap(),
            ParamSpec::parse("b=5:3", true).unwrap(),
        ]
    }

    #[test]
    fn set_path_keeps_the_field_type_and_names_unknown_fields() {
        let mut v: toml::Value = toml::from_str("x = 1.0\nn = 3\n[t]\ny = 2.0\nb = true").unwrap();
        set_path(&mut v, "t.y", "5").unwrap();
        assert_eq!(v["t"]["y"].as_float(), Some(5.0));
        set_path(&mut v, "n", "4").unwrap();
        assert_eq!(v["n"].as_integer(), Some(4));
        assert!(set_path(&mut v, "n", "4.5").is_err());
        assert!(set_path(&mut v, "t.b", "1.0").is_err());
        let e = set_path(&mut v, "t.z", "1").unwrap_err().to_string();
        assert!(e.contains("unknown field `z`") && e.contains("y"), "{e}");
        assert!(set_path(&mut v, "x.y", "1").is_err());
        assert!(set_path(&mut v, "t", "1").is_err());
    }
}
