//! `mmi sweep`: a Monte Carlo check batch at every point of a parameter grid (the Cartesian
//! product of `--param NAME=START:STOP:N` ranges) or of `--sobol M` Sobol points in the
//! `NAME=START:STOP` box. A point is made by editing the experiment's TOML value at the dotted
//! path and validating it again, so every numeric field of the file is sweepable and a bad name
//! or value gets the normal validation error. Points run in order, each batch in parallel
//! inside, and the numbers do not depend on the thread count (the check batch does not).
//! Writes `sweep.csv` (one row per point, the parameter values first), `sweep.json` and the
//! figures of [`crate::report::sweep_figs`].
use super::check::{finalize, run_part, spread, CheckSpec, Shard};
use crate::cli::SweepArgs;
use crate::config::ControllerKind;
use crate::config::{Experiment, ReferenceKind};
use crate::error::InputError;
use crate::sim::run::RunContext;
use crate::stats::binomial::Decision;
use anyhow::Context as _;
use serde::{Deserialize, Deserializer, Serialize};

/// One `--param` range.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ParamSpec {
    /// Dotted path into the experiment file (`controller.mmi.base.proximity`).
    pub path: String,
    /// First value (may exceed `stop`: a descending range).
    pub start: f64,
    /// Last value.
    pub stop: f64,
    /// Points of the range (`None` for a Sobol range `NAME=START:STOP`).
    pub n: Option<usize>,
}

impl ParamSpec {
    /// Parse `NAME=START:STOP:N` (grid) or, with `sobol`, `NAME=START:STOP`.
    pub fn parse(s: &str, sobol: bool) -> Result<Self, InputError> {
        let form = if sobol {
            "NAME=START:STOP"
        } else {
            "NAME=START:STOP:N"
        };
        let bad = |why: String| InputError(format!("--param {s:?}: {why} (expected {form})"));
        let (name, range) = s.split_once('=').ok_or_else(|| bad("no `=`".into()))?;
        let name = name.trim();
        if name.is_empty() || name.split('.').any(|p| p.trim().is_empty()) {
            return Err(bad("empty name or empty path segment".into()));
        }
        let parts: Vec<&str> = range.split(':').map(str::trim).collect();
        let want = if sobol { 2 } else { 3 };
        if parts.len() != want {
            return Err(bad(format!(
                "{} field(s) after `=`, {want} wanted",
                parts.len()
            )));
        }
        let num = |what: &str, t: &str| -> Result<f64, InputError> {
            match t.parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(v),
                _ => Err(bad(format!("{what} {t:?} is not a finite number"))),
            }
        };
        let start = num("START", parts[0])?;
        let stop = num("STOP", parts[1])?;
        let n = if sobol {
            None
        } else {
            let n: usize = parts[2]
                .parse()
                .map_err(|_| bad(format!("N {:?} is not a whole number", parts[2])))?;
            if n < 1 {
                return Err(bad("N must be at least 1".into()));
            }
            if n == 1 && start != stop {
                return Err(bad("N = 1 needs START = STOP".into()));
            }
            Some(n)
        };
        Ok(Self {
            path: name.to_string(),
            start,
            stop,
            n,
        })
    }

    /// The values of a grid range: `n` evenly spaced from `start` to `stop` (both included).
    pub fn values(&self) -> Vec<f64> {
        let n = self.n.unwrap_or(1);
        if n == 1 {
            return vec![self.start];
        }
        (0..n)
            .map(|i| {
                if i == n - 1 {
                    self.stop
                } else {
                    self.start + (self.stop - self.start) * i as f64 / (n - 1) as f64
                }
            })
            .collect()
    }
}

/// The points of a sweep: the Cartesian product of the grid ranges (the last parameter varies
/// fastest), or `m` Sobol points scaled into the ranges (seeded from `seed`).
pub fn points(specs: &[ParamSpec], sobol: Option<usize>, seed: u64) -> Vec<Vec<f64>> {
    if let Some(m) = sobol {
        let seed = (seed ^ (seed >> 32)) as u32;
        return (0..m)
            .map(|i| {
                specs
                    .iter()
                    .enumerate()
                    .map(|(j, p)| {
                        let u = sobol_burley::sample(i as u32, j as u32, seed) as f64;
                        p.start + (p.stop - p.start) * u
                    })
                    .collect()
            })
            .collect();
    }
    let mut out: Vec<Vec<f64>> = vec![Vec::new()];
    for p in specs {
        let vals = p.values();
        out = out
            .into_iter()
            .flat_map(|pre| {
                vals.iter().map(move |&v| {
                    let mut q = pre.clone();
                    q.push(v);
                    q
                })
            })
            .collect();
    }
    out
}

/// The experiment as a complete TOML value (every field present, defaults included), so that a
/// path can name a field the file leaves at its default.
pub fn full_value(exp: &Experiment) -> anyhow::Result<toml::Value> {
    toml::Value::try_from(exp.to_raw()).context("serializing the experiment")
}

fn keys_of(t: &toml::Table) -> String {
    t.keys().cloned().collect::<Vec<_>>().join(", ")
}

/// Set the field at dotted `path` of `root` from the text `value`, read according to the
/// field's present type (float, integer, boolean or string). Errors name the path and, for an
/// unknown name, the names that exist at that level.
pub fn set_path(root: &mut toml::Value, path: &str, value: &str) -> Result<(), InputError> {
    let segs: Vec<&str> = path.split('.').collect();
    let mut cur = root;
    for (i, seg) in segs.iter().enumerate() {
        let done = segs[..i].join(".");
        let here = if done.is_empty() {
            "the experiment".to_string()
        } else {
            format!("`{done}`")
        };
        let table = match cur {
            toml::Value::Table(t) => t,
            _ => {
                return Err(InputError(format!(
                    "{path}: {here} is not a table, it has no field `{seg}`"
                )))
            }
        };
        if !table.contains_key(*seg) {
            return Err(InputError(format!(
                "{path}: unknown field `{seg}` in {here} (fields: {})",
                keys_of(table)
            )));
        }
        cur = table.get_mut(*seg).expect("checked");
    }
    let bad = |kind: &str| {
        InputError(format!(
            "{path}: {value:?} is not a valid {kind} for this field"
        ))
    };
    let new = match cur {
        toml::Value::Float(_) => {
            toml::Value::Float(value.trim().parse::<f64>().map_err(|_| bad("number"))?)
        }
        toml::Value::Integer(_) => {
            let v: f64 = value.trim().parse().map_err(|_| bad("whole number"))?;
            if v.fract() != 0.0 || v.abs() > 9.0e15 {
                return Err(bad("whole number"));
            }
            toml::Value::Integer(v as i64)
        }
        toml::Value::Boolean(_) => {
            toml::Value::Boolean(value.trim().parse::<bool>().map_err(|_| bad("boolean"))?)
        }
        toml::Value::String(_) => toml::Value::String(value.to_string()),
        _ => {
            return Err(InputError(format!(
                "{path}: is a table or an array, not a single value"
            )))
        }
    };
    *cur = new;
    Ok(())
}

/// The value at dotted `path`, if there is one.
pub fn get_path<'a>(root: &'a toml::Value, path: &str) -> Option<&'a toml::Value> {
    path.split('.')
        .try_fold(root, |v, seg| v.as_table()?.get(seg))
}

/// Validate an edited value as an experiment (anchored at `exp`'s path).
pub fn revalidate(value: &toml::Value, exp: &Experiment) -> anyhow::Result<Experiment> {
    let text = toml::to_string(value).context("serializing the edited experiment")?;
    Ok(Experiment::from_str(&text, &exp.path)?)
}

/// JSON has no NaN: serde_json writes a non-finite number as `null` (a metric no run had);
/// read `null` back as NaN so a part's numbers survive the round trip.
fn num_or_null<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// The numbers of one sweep point.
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

/// What a sweep runs at every point.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SweepSpec {
    /// The ranges.
    pub params: Vec<ParamSpec>,
    /// Sobol points instead of the grid.
    pub sobol: Option<usize>,
    /// Runs per point (`None`: the experiment's `check.runs`).
    pub runs: Option<usize>,
    /// Plant.
    pub plant: crate::config::PlantKind,
    /// Reference.
    pub reference: ReferenceKind,
}

/// Run one point: edit, validate, check batch with Theorem 2 off.
pub fn run_point(
    base: &toml::Value,
    exp: &Experiment,
    spec: &SweepSpec,
    point: usize,
    values: &[f64],
) -> anyhow::Result<PointResult> {
    let mut v = base.clone();
    for (p, x) in spec.params.iter().zip(values) {
        set_path(&mut v, &p.path, &format!("{x:?}"))?;
    }
    let mut e = revalidate(&v, exp).with_context(|| {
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
    let parts = [run_part(&ctx, &cs, Shard::ALL, false)?];
    let (r, records, _) = finalize(&ctx, &parts)?;
    let tip = spread(records.iter().filter_map(|r| r.tip_rms_error_m));
    Ok(PointResult {
        point,
        values: values.to_vec(),
        runs: r.runs,
        diverged: r.diverged,
        theorem1: r.theorem1,
        theorem1_pass_fraction: r.theorem1_pass_fraction,
        paper_criteria: r.paper_criteria,
        ground_truth_fraction: r.ground_truth_fraction,
        tip_rms_median_m: tip.median,
        tip_rms_p95_m: tip.p95,
        residual_median_m: spread(records.iter().filter_map(|r| r.residual_vibration_m)).median,
        settling_median_s: spread(records.iter().filter_map(|r| r.settling_time_s)).median,
        overshoot_median: spread(records.iter().filter_map(|r| r.overshoot_fraction)).median,
        saturated_fraction_median: spread(records.iter().map(|r| r.saturated_fraction)).median,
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
pub fn csv_text(params: &[ParamSpec], rows: &[PointResult]) -> anyhow::Result<String> {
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
    Ok(String::from_utf8(w.into_inner()?)?)
}

/// Parse the command line's sweep flags into a spec and the point list.
pub fn spec_from_args(
    args: &SweepArgs,
    seed: u64,
) -> Result<(SweepSpec, Vec<Vec<f64>>), InputError> {
    if args.params.is_empty() {
        return Err(InputError("at least one --param is needed".into()));
    }
    if let Some(0) = args.sobol {
        return Err(InputError("--sobol must be at least 1".into()));
    }
    if let Some(0) = args.runs {
        return Err(InputError("--runs must be at least 1".into()));
    }
    if args.reference == ReferenceKind::File {
        return Err(InputError(
            "mmi sweep runs the harmonic or the rectangular reference".into(),
        ));
    }
    let params = args
        .params
        .iter()
        .map(|s| ParamSpec::parse(s, args.sobol.is_some()))
        .collect::<Result<Vec<_>, _>>()?;
    for (i, p) in params.iter().enumerate() {
        if params[..i].iter().any(|q| q.path == p.path) {
            return Err(InputError(format!("--param {} given twice", p.path)));
        }
    }
    let pts = points(&params, args.sobol, seed);
    let spec = SweepSpec {
        params,
        sobol: args.sobol,
        runs: args.runs,
        plant: args.plant,
        reference: args.reference,
    };
    Ok((spec, pts))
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

/// A sweep ready to run: the experiment with its overrides, the TOML every point edits, the
/// spec and the points. Everything the command line can get wrong is found here, before the
/// first batch (and by `mmi slurm` before anything is submitted).
pub struct Prepared {
    /// The experiment with the `--set` overrides.
    pub exp: Experiment,
    /// Its complete TOML value.
    pub base: toml::Value,
    /// The spec.
    pub spec: SweepSpec,
    /// The points.
    pub points: Vec<Vec<f64>>,
}

/// Load, apply `--set`, parse the ranges and check that every point can be made.
pub fn prepare(args: &SweepArgs) -> anyhow::Result<Prepared> {
    let exp0 = Experiment::load(&args.experiment)?;
    let mut base = full_value(&exp0)?;
    for s in &args.set {
        let (k, v) = s
            .split_once('=')
            .ok_or_else(|| InputError(format!("--set {s:?}: expected NAME=VALUE")))?;
        set_path(&mut base, k.trim(), v.trim())?;
    }
    let exp = revalidate(&base, &exp0).context("the experiment with the --set overrides")?;
    let (spec, pts) = spec_from_args(args, exp.seed)?;
    // every path must name a number and take every value of the sweep before the first batch
    // runs (an integer field rejects 7.5 here, not after hours of batches)
    for p in &spec.params {
        match get_path(&base, &p.path) {
            Some(toml::Value::Float(_)) | Some(toml::Value::Integer(_)) => {}
            Some(_) => {
                return Err(InputError(format!(
                    "--param {}: not a numeric field (use --set for other values)",
                    p.path
                ))
                .into())
            }
            None => {}
        }
    }
    for pt in &pts {
        let mut v = base.clone();
        for (p, x) in spec.params.iter().zip(pt) {
            set_path(&mut v, &p.path, &format!("{x:?}"))?;
        }
    }
    Ok(Prepared {
        exp,
        base,
        spec,
        points: pts,
    })
}

/// `mmi sweep`.
pub fn run_sweep(args: &SweepArgs, quiet: bool) -> anyhow::Result<()> {
    let Prepared {
        exp,
        base,
        spec,
        points: pts,
    } = prepare(args)?;
    let shard = match &args.shard {
        Some(s) => Shard::parse(s).map_err(InputError)?,
        None => Shard::ALL,
    };
    // --out checked before the points run (crate::io::out): a shard adds its part to a
    // shared folder, a whole sweep replaces a folder of its own
    let stem = format!("sweep-part-{}-of-{}", shard.index, shard.count);
    let (csv_name, json_name) = (format!("{stem}.csv"), format!("{stem}.json"));
    let (shared, staged) = if args.shard.is_some() {
        let d = crate::io::out::SharedDir::open(&args.out, "sweep", &[&csv_name, &json_name])?;
        (Some(d), None)
    } else {
        (
            None,
            Some(crate::io::out::OutDir::prepare(&args.out, "sweep")?),
        )
    };
    let range = shard.range(pts.len());
    let t0 = std::time::Instant::now();
    let bar = crate::cli::progress_bar(range.len() as u64, "points", !quiet);
    let mut rows = Vec::new();
    for i in range.clone() {
        rows.push(run_point(&base, &exp, &spec, i, &pts[i])?);
        bar.inc(1);
    }
    bar.finish_and_clear();
    let timing_s = t0.elapsed().as_secs_f64();
    let result = SweepResult {
        experiment: exp.name.clone(),
        hash: exp.hash.clone(),
        seed: exp.seed,
        plant: spec.plant.as_str().to_string(),
        reference: format!("{:?}", spec.reference).to_lowercase(),
        mode: if spec.sobol.is_some() {
            "sobol"
        } else {
            "grid"
        }
        .to_string(),
        params: spec.params.clone(),
        set: args.set.clone(),
        points: pts.len(),
        shard,
        theorem2: false,
        results: rows,
    };
    if let Some(shared) = shared {
        let csv = csv_text(&result.params, &result.results)?;
        shared.write_str(&csv_name, &csv)?;
        let part = SweepPart {
            format: PART_FORMAT.into(),
            runs: spec.runs,
            timing_s,
            sweep: result,
        };
        let path = shared.write_json(&json_name, &part)?;
        print!("{}", table(&part.sweep.params, &part.sweep.results));
        if !quiet {
            eprintln!(
                "wrote {} ({} points, {timing_s:.1} s)",
                path.display(),
                part.sweep.results.len()
            );
        }
        return Ok(());
    }
    let timing = [(shard, timing_s, result.results.len())];
    let staged = staged.expect("prepared when not sharded");
    write_outputs(&result, &timing, staged, args.no_figures, quiet)
}

/// Write `sweep.csv`, `sweep.json`, `timing.json` (per shard: wall time and points; not part
/// of the identity of results) and the figures into `staged`, swap it into place; print the
/// table.
pub fn write_outputs(
    result: &SweepResult,
    timing: &[(Shard, f64, usize)],
    staged: crate::io::out::OutDir,
    no_figures: bool,
    quiet: bool,
) -> anyhow::Result<()> {
    let out = staged.path();
    let csv = csv_text(&result.params, &result.results)?;
    let csv_path = out.join("sweep.csv");
    crate::io::write_atomic_str(&csv_path, &csv)
        .with_context(|| format!("writing {}", csv_path.display()))?;
    crate::io::write_json(&out.join("sweep.json"), result)?;
    let t = serde_json::json!({
        "shards": timing.iter().map(|(s, t, n)| serde_json::json!({"shard": s, "timing_s": t, "points": n})).collect::<Vec<_>>(),
        "total_s": timing.iter().map(|(_, t, _)| t).sum::<f64>(),
    });
    crate::io::write_json(&out.join("timing.json"), &t)?;
    if !no_figures {
        let names: Vec<String> = result.params.iter().map(|p| p.path.clone()).collect();
        let grid = result.mode == "grid";
        let stems = crate::report::sweep_figs::sweep_figures(out, &names, &result.results, grid)?;
        if stems.is_empty() && !quiet {
            eprintln!("no figures: they are drawn for one or two parameters");
        }
    }
    let out = staged.finish()?;
    print!("{}", table(&result.params, &result.results));
    if !quiet {
        eprintln!("wrote {}", out.display());
    }
    Ok(())
}

/// What must agree between two parts of one sweep: `None`, or the first field that differs.
fn differs(a: &SweepPart, b: &SweepPart) -> Option<String> {
    let (x, y) = (&a.sweep, &b.sweep);
    let show = |v: &dyn std::fmt::Debug| format!("{v:?}");
    let fields: [(&str, String, String); 9] = [
        ("seed", show(&x.seed), show(&y.seed)),
        ("plant", show(&x.plant), show(&y.plant)),
        ("reference", show(&x.reference), show(&y.reference)),
        ("mode", show(&x.mode), show(&y.mode)),
        ("params", show(&x.params), show(&y.params)),
        ("set", show(&x.set), show(&y.set)),
        ("points", show(&x.points), show(&y.points)),
        ("runs", show(&a.runs), show(&b.runs)),
        ("theorem2", show(&x.theorem2), show(&y.theorem2)),
    ];
    fields
        .into_iter()
        .find(|(_, p, q)| p != q)
        .map(|(f, p, q)| format!("{f} {q} vs {p}"))
}

/// `mmi merge` of sweep parts (`(file name, text)` pairs, every one tagged [`PART_FORMAT`]):
/// refuses parts of another experiment or sweep and a missing or duplicated shard, naming
/// them; writes exactly what the one-machine sweep writes.
pub fn merge(
    texts: &[(String, String)],
    out: &std::path::Path,
    no_figures: bool,
    quiet: bool,
) -> anyhow::Result<()> {
    let mut parts: Vec<(String, SweepPart)> = Vec::new();
    for (name, text) in texts {
        let p: SweepPart = serde_json::from_str(text)
            .map_err(|e| InputError(format!("{name}: not a sweep part: {e}")))?;
        parts.push((name.clone(), p));
    }
    let Some((name0, p0)) = parts.first() else {
        return Err(InputError("no parts given".into()).into());
    };
    for (name, p) in &parts {
        if p.sweep.hash != p0.sweep.hash {
            return Err(InputError(format!(
                "{name}: from a different experiment (hash {} of {:?}) than {name0} (hash {} of {:?})",
                short(&p.sweep.hash), p.sweep.experiment, short(&p0.sweep.hash), p0.sweep.experiment
            ))
            .into());
        }
        if let Some(d) = differs(p0, p) {
            return Err(InputError(format!("{name}: a different sweep than {name0} ({d})")).into());
        }
    }
    let shards: Vec<(String, Shard)> = parts
        .iter()
        .map(|(n, p)| (n.clone(), p.sweep.shard))
        .collect();
    let order = super::parts::shard_order(&shards)?;
    let mut results = Vec::with_capacity(p0.sweep.points);
    let mut timing = Vec::new();
    for &k in &order {
        let (name, p) = &parts[k];
        let want = p.sweep.shard.range(p.sweep.points);
        let got: Vec<usize> = p.sweep.results.iter().map(|r| r.point).collect();
        if got != want.clone().collect::<Vec<_>>() {
            return Err(InputError(format!(
                "{name}: holds points {got:?}, but shard {}/{} covers {want:?}",
                p.sweep.shard.index, p.sweep.shard.count
            ))
            .into());
        }
        results.extend(p.sweep.results.iter().cloned());
        timing.push((p.sweep.shard, p.timing_s, p.sweep.results.len()));
    }
    let merged = SweepResult {
        shard: Shard::ALL,
        results,
        ..p0.sweep.clone()
    };
    let staged = crate::io::out::OutDir::prepare(out, "merge")?;
    write_outputs(&merged, &timing, staged, no_figures, quiet)
}

fn short(h: &str) -> &str {
    &h[..12.min(h.len())]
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
        let e = set_path(&mut v, "t.z", "1").unwrap_err().0;
        assert!(e.contains("unknown field `z`") && e.contains("y"), "{e}");
        assert!(set_path(&mut v, "x.y", "1").is_err());
        assert!(set_path(&mut v, "t", "1").is_err());
    }
}
