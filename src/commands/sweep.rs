//! `mmi sweep`: a Monte Carlo check batch at every point of a grid or of Sobol points (or the
//! points of one shard), written as `sweep.csv`, `sweep.json`, `timing.json` and the figures;
//! the command line's sweep flags turned into a [`SweepSpec`]; and the merge of sweep parts.
use crate::cli::SweepArgs;
use crate::commands::InputError;
use crate::config::{Experiment, ReferenceKind};
use crate::io::out::OutDir;
use crate::montecarlo::check::Shard;
use crate::montecarlo::sweep::*;
use anyhow::Context as _;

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
    if args.target.reference == ReferenceKind::File {
        return Err(InputError(
            "mmi sweep runs the harmonic or the rectangular reference".into(),
        ));
    }
    let params = args
        .params
        .iter()
        .map(|s| ParamSpec::parse(s, args.sobol.is_some()).map_err(|e| InputError(e.to_string())))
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
        plant: args.target.plant,
        reference: args.target.reference,
    };
    Ok((spec, pts))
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
    let shard = match &args.output.shard {
        Some(s) => Shard::parse(s).map_err(InputError)?,
        None => Shard::ALL,
    };
    // --out checked before the points run (crate::io::out): a shard adds its part to a
    // shared folder, a whole sweep replaces a folder of its own
    let stem = format!("sweep-part-{}-of-{}", shard.index, shard.count);
    let (csv_name, json_name) = (format!("{stem}.csv"), format!("{stem}.json"));
    let (shared, staged) = if args.output.shard.is_some() {
        let d =
            crate::io::out::SharedDir::open(&args.output.out, "sweep", &[&csv_name, &json_name])?;
        (Some(d), None)
    } else {
        (
            None,
            Some(crate::io::out::OutDir::prepare(&args.output.out, "sweep")?),
        )
    };
    let range = shard.range(pts.len());
    let t0 = std::time::Instant::now();
    let bar = super::progress::progress_bar(range.len() as u64, "points", !quiet);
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
    write_outputs(&result, &timing, staged, args.output.no_figures, quiet)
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

/// `mmi merge` of sweep parts (`(file name, text)` pairs, every one tagged [`PART_FORMAT`]):
/// refuses parts of another experiment or sweep and a missing or duplicated shard, naming
/// them; writes exactly what the one-machine sweep writes.
pub fn merge(
    texts: &[(String, String)],
    out: &std::path::Path,
    no_figures: bool,
    quiet: bool,
) -> anyhow::Result<()> {
    let (merged, timing) = merge_parts(texts)?;
    let staged = OutDir::prepare(out, "merge")?;
    write_outputs(&merged, &timing, staged, no_figures, quiet)
}
