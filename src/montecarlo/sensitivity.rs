//! `mmi sensitivity`: which uncertain parameters matter. First-order and total Sobol indices of
//! chosen outputs (columns of `runs.csv`) with respect to every uncertain parameter of the
//! experiment, from the Saltelli design of [`super::sobol_indices`] run on the loop: each
//! design point is mapped through the parameters' inverse CDFs ([`super::runner::draw_at`],
//! the path of every sampler) and simulated like a run of `mmi check` (plain and pulsed).
//!
//! The output must be a function of the parameters alone, so every simulation uses the sensor
//! noise and the pulse times of run 0 (otherwise the noise would add a variance no parameter
//! explains). A diverged simulation's metrics count as missing: its base row is left out of
//! that output's estimators and counted (`excluded_rows`); the 0/1 verdict columns and the
//! drawn parameters are defined for every run and keep it. Simulations run as shards
//! (`--shard i/n`, a contiguous block of the design's points each) that [`merge`] joins into
//! exactly what one machine writes.
use super::check::Shard;
use super::progress::Progress;
use super::runner::{draw_at, Batch, RunRecord};
use super::sampling::{run_seed, stream};
use super::sobol_indices::{Design, Estimate, ParamIndices, BOOTSTRAP_RESAMPLES};
pub use crate::config::sensitivity::{check_outputs, validate_options, DEFAULT_SAMPLES};
use crate::config::{ControllerKind, PlantKind};
use crate::config::{Experiment, ReferenceKind};
use crate::montecarlo::{McError, McResult};
use crate::sim::run::RunContext;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Format tag of partial results.
pub const PART_FORMAT: &str = "mmi-sensitivity-part/1";

/// An index above this counts as "the parameter matters" on the report page.
pub const INFLUENTIAL: f64 = 0.1;

/// A `runs.csv` column read as a number.
type Getter = fn(&RunRecord) -> Option<f64>;

fn flag(b: bool) -> Option<f64> {
    Some(if b { 1.0 } else { 0.0 })
}

/// The numeric columns of `runs.csv` (but the drawn parameters, named by the experiment), as
/// `(name, value of a record, defined for a diverged run)`: booleans read as 0/1. The one
/// table every output lookup goes through: a new column of `runs.csv` is one line here.
const RUN_COLUMNS: &[(&str, Getter, bool)] = &[
    ("index", |r: &RunRecord| Some(r.index as f64), true),
    ("seed", |r: &RunRecord| Some(r.seed as f64), true),
    ("diverged_at_s", |r: &RunRecord| r.diverged_at_s, true),
    ("tip_rms_error_m", |r: &RunRecord| r.tip_rms_error_m, false),
    ("tip_max_error_m", |r: &RunRecord| r.tip_max_error_m, false),
    (
        "residual_vibration_m",
        |r: &RunRecord| r.residual_vibration_m,
        false,
    ),
    ("settling_time_s", |r: &RunRecord| r.settling_time_s, false),
    (
        "overshoot_fraction",
        |r: &RunRecord| r.overshoot_fraction,
        false,
    ),
    ("peak_command_n", |r: &RunRecord| r.peak_command_n, false),
    (
        "saturated_fraction",
        |r: &RunRecord| Some(r.saturated_fraction),
        false,
    ),
    ("chatter_hz", |r: &RunRecord| r.chatter_hz, false),
    (
        "chatter_amplitude_n",
        |r: &RunRecord| r.chatter_amplitude_n,
        false,
    ),
    (
        "decay_ratio_max_output",
        |r: &RunRecord| Some(r.decay_ratio_max[0]),
        false,
    ),
    (
        "decay_ratio_max_base",
        |r: &RunRecord| Some(r.decay_ratio_max[1]),
        false,
    ),
    (
        "decay_ratio_max_actuator",
        |r: &RunRecord| Some(r.decay_ratio_max[2]),
        false,
    ),
    (
        "decay_pass_output",
        |r: &RunRecord| flag(r.decay_pass[0]),
        true,
    ),
    (
        "decay_pass_base",
        |r: &RunRecord| flag(r.decay_pass[1]),
        true,
    ),
    (
        "decay_pass_actuator",
        |r: &RunRecord| flag(r.decay_pass[2]),
        true,
    ),
    (
        "saturation_pass",
        |r: &RunRecord| flag(r.saturation_pass),
        true,
    ),
    ("paper_pass", |r: &RunRecord| flag(r.paper_pass), true),
    ("theorem1", |r: &RunRecord| flag(r.theorem1), true),
    ("ground_truth", |r: &RunRecord| flag(r.ground_truth), true),
    // the robustness score: -10 for a diverged run, so defined for every run
    ("robustness", |r: &RunRecord| Some(r.robustness), true),
];

/// The numeric `runs.csv` column `name` (not a drawn parameter): its getter and whether a
/// diverged run defines it.
pub fn run_column(name: &str) -> Option<(Getter, bool)> {
    RUN_COLUMNS
        .iter()
        .find(|(n, ..)| *n == name)
        .map(|&(_, g, d)| (g, d))
}

/// The default outputs: the run's robustness score, the tip RMS error, the residual
/// vibration, the saturated fraction and the peak command.
pub fn default_outputs() -> Vec<String> {
    let mut v: Vec<String> = Vec::new();
    for n in [
        if run_column("robustness").is_some() {
            "robustness"
        } else {
            "tip_rms_error_m"
        },
        "tip_rms_error_m",
        "residual_vibration_m",
        "saturated_fraction",
        "peak_command_n",
    ] {
        if !v.iter().any(|x| x == n) {
            v.push(n.to_string());
        }
    }
    v
}

/// Where an output's value comes from.
#[derive(Clone, Copy)]
enum Source {
    Column(Getter, bool),
    Param(usize),
}

/// Resolve an output name against `runs.csv`'s columns (`params`: the drawn parameters'
/// columns); the error says what the numeric columns are.
fn source(name: &str, params: &[String]) -> Result<Source, String> {
    crate::config::sensitivity::check_output(name, params)?;
    if let Some((g, d)) = run_column(name) {
        return Ok(Source::Column(g, d));
    }
    let i = params.iter().position(|p| p == name).expect("checked");
    Ok(Source::Param(i))
}

/// The value of an output in a record (NaN: missing).
fn value(src: Source, r: &RunRecord) -> f64 {
    match src {
        Source::Param(i) => r.values.get(i).copied().unwrap_or(f64::NAN),
        Source::Column(get, when_diverged) => {
            if !when_diverged && r.stop != "horizon" {
                return f64::NAN;
            }
            get(r).unwrap_or(f64::NAN)
        }
    }
}

/// What a sensitivity analysis runs.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct SensitivitySpec {
    /// Plant.
    pub plant: PlantKind,
    /// Reference.
    pub reference: ReferenceKind,
    /// Controller.
    pub controller: ControllerKind,
    /// Base samples `N`.
    pub samples: usize,
    /// Seed of the Sobol scrambling and of the bootstrap.
    pub seed: u64,
    /// The outputs, in order.
    pub outputs: Vec<String>,
}

/// The spec of a command line (flags first, then `[sensitivity]`, then the defaults), checked:
/// an input error names the flag and the reason.
pub fn resolve_spec(
    exp: &Experiment,
    samples: Option<usize>,
    plant: Option<PlantKind>,
    reference: Option<ReferenceKind>,
    outputs: &[String],
    seed: Option<u64>,
) -> Result<SensitivitySpec, McError> {
    let sec = exp.sensitivity.clone().unwrap_or_default();
    let params = param_names(exp);
    if params.is_empty() {
        return Err(McError::Input(format!(
            "{}: the experiment has no uncertain parameter ([uncertainty] is empty or all fixed): there is nothing to be sensitive to",
            exp.path.display()
        )));
    }
    let samples = samples.or(sec.samples).unwrap_or(DEFAULT_SAMPLES);
    super::sobol_indices::check_samples(samples)
        .map_err(|r| McError::Input(format!("--samples {r}")))?;
    let reference = reference
        .or(sec.reference)
        .unwrap_or(ReferenceKind::Harmonic);
    if reference == ReferenceKind::File {
        return Err(McError::Input(
            "--reference: the sensitivity runs the harmonic or the rectangular reference".into(),
        ));
    }
    let outputs = if !outputs.is_empty() {
        outputs.to_vec()
    } else if !sec.outputs.is_empty() {
        sec.outputs.clone()
    } else {
        default_outputs()
    };
    check_outputs(&outputs, &params).map_err(|r| McError::Input(format!("--outputs: {r}")))?;
    Design::new(samples, params.len(), 0).map_err(McError::Input)?;
    Ok(SensitivitySpec {
        plant: plant.or(sec.plant).unwrap_or(PlantKind::Fe),
        reference,
        controller: ControllerKind::Mmi,
        samples,
        seed: seed.or(sec.seed).unwrap_or(exp.seed),
        outputs,
    })
}

/// The uncertain parameters' names (the `runs.csv` columns), in design order.
pub fn param_names(exp: &Experiment) -> Vec<String> {
    exp.uncertainty
        .items
        .iter()
        .map(|i| i.name.clone())
        .collect()
}

/// The design of a spec.
pub fn design(exp: &Experiment, spec: &SensitivitySpec) -> Result<Design, McError> {
    Design::new(spec.samples, exp.uncertainty.dim(), spec.seed).map_err(McError::Input)
}

/// A partial result: one shard's simulations.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Part {
    /// [`PART_FORMAT`].
    pub format: String,
    /// The experiment's name.
    pub experiment: String,
    /// The experiment's hash: parts of different experiments are refused.
    pub hash: String,
    /// What was run.
    pub spec: SensitivitySpec,
    /// Which shard.
    pub shard: Shard,
    /// The shard's simulations, in index order (`index` = design point).
    pub records: Vec<RunRecord>,
    /// Wall time of the shard, s (not part of the identity of results).
    pub timing_s: f64,
}

impl super::parts::ShardPart for Part {
    const WHAT: &'static str = "sensitivity";
    const BATCH: &'static str = "analysis";
    const FORMAT: &'static str = PART_FORMAT;
    super::parts::part_fields!();
    fn identity(&self) -> Vec<(&'static str, String)> {
        vec![("spec", format!("{:?}", self.spec))]
    }
}

/// Run one shard of the design's simulations (rayon, collected in index order).
pub fn run_part(
    ctx: &RunContext,
    spec: &SensitivitySpec,
    shard: Shard,
    progress: &dyn Progress,
) -> McResult<Part> {
    let t0 = std::time::Instant::now();
    let e = &ctx.exp;
    let design = design(e, spec)?;
    let reference = e.reference(spec.reference)?;
    let batch = Batch::new(
        ctx,
        spec.plant,
        spec.controller,
        reference,
        design.simulations(),
    );
    let range = shard.range(design.simulations());
    // the noise and the pulses of run 0 in every simulation: the output is a function of the
    // parameters alone
    let noise = run_seed(e.seed, stream::NOISE, 0);
    let bar = progress.bar(range.len() as u64, "simulations");
    let records = range
        .into_par_iter()
        .with_max_len(1)
        .map(|k| -> McResult<RunRecord> {
            let mut d = draw_at(e, &design.point(k), &batch.reference, k);
            d.seed = noise;
            let o = batch.run_draw(d, 0)?;
            bar.inc(1);
            Ok(o.record)
        })
        .collect::<McResult<Vec<_>>>();
    bar.finish();
    Ok(Part {
        format: PART_FORMAT.into(),
        experiment: e.name.clone(),
        hash: e.hash.clone(),
        spec: spec.clone(),
        shard,
        records: records?,
        timing_s: t0.elapsed().as_secs_f64(),
    })
}

/// One output's entry of `sensitivity.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct OutputResult {
    /// Variance over the `A` and `B` points of the rows used (0: constant, indices null).
    pub variance: f64,
    /// Mean over the same points.
    pub mean: Option<f64>,
    /// Base rows used by the estimators.
    pub rows: usize,
    /// Base rows left out: a missing value (a diverged simulation) at one of their points.
    pub excluded_rows: usize,
    /// Why indices are null, if they are (or a remark on the intervals).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub note: Option<String>,
    /// Per parameter (by name): `S1`, `S1_ci`, `ST`, `ST_ci`.
    pub indices: BTreeMap<String, ParamIndices>,
}

impl OutputResult {
    fn of(e: Estimate, params: &[String]) -> Self {
        Self {
            variance: e.variance,
            mean: e.mean,
            rows: e.rows,
            excluded_rows: e.excluded_rows,
            note: e.note,
            indices: params.iter().cloned().zip(e.params).collect(),
        }
    }

    /// No parameter has indices (zero variance, or every row excluded).
    pub fn params_missing(&self) -> bool {
        self.indices
            .values()
            .all(|p| p.S1.is_none() && p.ST.is_none())
    }

    /// The parameters whose total index exceeds `level`, largest first.
    pub fn influential(&self, level: f64) -> Vec<(String, f64)> {
        let mut v: Vec<(String, f64)> = self
            .indices
            .iter()
            .filter_map(|(n, p)| p.ST.filter(|&s| s > level).map(|s| (n.clone(), s)))
            .collect();
        v.sort_by(|a, b| b.1.total_cmp(&a.1));
        v
    }
}

/// `sensitivity.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SensitivityResult {
    /// Experiment name.
    pub experiment: String,
    /// Experiment hash.
    pub hash: String,
    /// Plant.
    pub plant: String,
    /// Reference.
    pub reference: String,
    /// Controller.
    pub controller: String,
    /// Seed of the design and the bootstrap.
    pub seed: u64,
    /// Base samples `N`.
    pub samples: usize,
    /// Simulations `N (d + 2)`.
    pub simulations: usize,
    /// The uncertain parameters, in design order.
    pub params: Vec<String>,
    /// The outputs, in the order asked.
    pub output_order: Vec<String>,
    /// Simulations that diverged.
    pub diverged: usize,
    /// Simulations failing the decisive Theorem 1 verdict or the ground truth.
    pub failures: usize,
    /// How the numbers were made.
    pub method: serde_json::Value,
    /// Per output.
    pub outputs: BTreeMap<String, OutputResult>,
}

/// Is a run a failure (the decisive Theorem 1 verdict or the ground truth fails)?
pub fn failing(r: &RunRecord) -> bool {
    !r.theorem1 || !r.ground_truth
}

/// Join parts (any shard split, in shard order) and estimate.
pub fn finalize(exp: &Experiment, parts: &[Part]) -> McResult<(SensitivityResult, Vec<RunRecord>)> {
    let spec = &parts[0].spec;
    let design = design(exp, spec)?;
    let mut records: Vec<RunRecord> = Vec::with_capacity(design.simulations());
    for p in parts {
        records.extend(p.records.iter().cloned());
    }
    records.sort_by_key(|r| r.index);
    if records.len() != design.simulations()
        || records.iter().enumerate().any(|(k, r)| r.index != k)
    {
        return Err(McError::Input(format!(
            "the parts hold {} simulations, not the design's {} points once each",
            records.len(),
            design.simulations()
        )));
    }
    let params = param_names(exp);
    let mut outputs = BTreeMap::new();
    for name in &spec.outputs {
        let src = source(name, &params).map_err(McError::Input)?;
        let y: Vec<f64> = records.iter().map(|r| value(src, r)).collect();
        let est = super::sobol_indices::estimate(&y, &design, spec.seed);
        outputs.insert(name.clone(), OutputResult::of(est, &params));
    }
    let result = SensitivityResult {
        experiment: exp.name.clone(),
        hash: exp.hash.clone(),
        plant: spec.plant.as_str().into(),
        reference: exp.reference(spec.reference)?.name().to_string(),
        controller: spec.controller.as_str().into(),
        seed: spec.seed,
        samples: spec.samples,
        simulations: design.simulations(),
        params,
        output_order: spec.outputs.clone(),
        diverged: records.iter().filter(|r| r.stop != "horizon").count(),
        failures: records.iter().filter(|r| failing(r)).count(),
        method: serde_json::json!({
            "design": "Saltelli: N base rows of an Owen-scrambled Sobol sequence (sobol_burley) in 2 d dimensions, matrices A, B and AB_i (A with column i from B); simulation j (d + 2) + m is row j of A (m = 0), B (m = 1), AB_i (m = 2 + i)",
            "first_order": "Saltelli et al. (2010): S1_i = mean(f(B) (f(AB_i) - f(A))) / V, outputs centred on the mean of A and B",
            "total": "Jansen (1999): ST_i = mean((f(A) - f(AB_i))^2) / (2 V)",
            "variance": "V over the 2 N values of A and B",
            "intervals": format!("95 % percentile bootstrap: {BOOTSTRAP_RESAMPLES} resamples of the base rows with replacement, resample r seeded from (seed, r)"),
            "missing": "a base row with a missing value (a diverged simulation's metrics) at any of its d + 2 points is left out of that output's estimators (excluded_rows)",
            "noise": "every simulation uses the sensor noise and pulse times of run 0, so the output is a function of the parameters",
        }),
        outputs,
    };
    Ok((result, records))
}

/// A table of the result for the terminal: per output, the parameters by total index.
pub fn table(r: &SensitivityResult) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{} / {} / {}: {} base samples, {} parameters, {} simulations ({} diverged, {} failing)",
        r.plant,
        r.controller,
        r.reference,
        r.samples,
        r.params.len(),
        r.simulations,
        r.diverged,
        r.failures
    );
    let ci = |c: Option<[f64; 2]>| c.map_or("".into(), |[a, b]| format!("[{a:.3}, {b:.3}]"));
    let v = |x: Option<f64>| x.map_or("-".into(), |x| format!("{x:.3}"));
    for name in &r.output_order {
        let Some(o) = r.outputs.get(name) else {
            continue;
        };
        let _ = writeln!(
            s,
            "{name}: variance {:.3e}, {} rows used, {} excluded{}",
            o.variance,
            o.rows,
            o.excluded_rows,
            o.note.as_ref().map_or(String::new(), |n| format!(" ({n})"))
        );
        let mut rows: Vec<(&String, &ParamIndices)> = o.indices.iter().collect();
        rows.sort_by(|a, b| {
            b.1.ST
                .unwrap_or(f64::NEG_INFINITY)
                .total_cmp(&a.1.ST.unwrap_or(f64::NEG_INFINITY))
        });
        for (p, x) in rows {
            let _ = writeln!(
                s,
                "  {p:<22} S1 {:>7} {:<18} ST {:>7} {}",
                v(x.S1),
                ci(x.S1_ci),
                v(x.ST),
                ci(x.ST_ci)
            );
        }
    }
    s
}

/// The part file shard `i` of `n` writes.
pub fn part_file(i: usize, n: usize) -> String {
    format!("sensitivity-part-{i}-of-{n}.json")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_getters_name_exactly_the_columns_config_accepts() {
        let names: Vec<&str> = RUN_COLUMNS.iter().map(|c| c.0).collect();
        let columns: Vec<&str> = crate::config::sensitivity::output_columns().collect();
        assert_eq!(names, columns);
    }

    #[test]
    fn every_numeric_runs_csv_column_is_an_output() {
        // the header write_runs_csv writes, without the experiment's parameter columns
        let header = ["index", "seed"]
            .into_iter()
            .chain(super::super::check::RUNS_CSV_COLUMNS.iter().copied())
            .filter(|h| *h != "stop");
        for h in header {
            assert!(run_column(h).is_some(), "{h}");
        }
        assert!(run_column("stop").is_none());
        let p = vec!["plant.k1".to_string()];
        assert!(check_outputs(&["plant.k1".into()], &p).is_ok());
        assert!(check_outputs(&["nope".into()], &p).is_err());
        assert!(check_outputs(&["theorem1".into(), "theorem1".into()], &p).is_err());
        for o in default_outputs() {
            assert!(run_column(&o).is_some(), "{o}");
        }
        // the robustness score leads the defaults now that runs.csv has it
        assert_eq!(default_outputs()[0], "robustness");
        assert_eq!(default_outputs().len(), 5);
    }
}
