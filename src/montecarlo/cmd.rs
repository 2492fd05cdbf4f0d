//! `mmi check` and `mmi merge`.
use super::check::{
    finalize, run_part, table, validate_parts, write_runs_csv, CheckSpec, Part, Shard,
};
use crate::cli::{CheckArgs, ControllerKind, InputError, MergeArgs};
use crate::config::Experiment;
use crate::sim::run::RunContext;
use anyhow::Context as _;
use std::path::Path;

/// `mmi check`.
pub fn run_check(args: &CheckArgs, quiet: bool) -> anyhow::Result<()> {
    let exp = Experiment::load(&args.experiment)?;
    let runs = args.runs.unwrap_or(exp.check.runs);
    if runs == 0 {
        return Err(InputError("--runs must be at least 1".into()).into());
    }
    if args.reference == crate::config::ReferenceKind::File {
        return Err(
            InputError("mmi check runs the harmonic or the rectangular reference".into()).into(),
        );
    }
    let shard = match &args.shard {
        Some(s) => Shard::parse(s).map_err(InputError)?,
        None => Shard::ALL,
    };
    let ctx = RunContext::new(&exp, false)?;
    let spec = CheckSpec {
        plant: args.plant,
        reference: args.reference,
        controller: ControllerKind::Mmi,
        runs,
    };
    let part = run_part(&ctx, &spec, shard, !quiet)?;
    if args.shard.is_some() {
        let path = args
            .out
            .join(format!("part-{}-of-{}.json", shard.index, shard.count));
        crate::io::write_json(&path, &part)
            .with_context(|| format!("writing {}", path.display()))?;
        if !quiet {
            eprintln!(
                "wrote {} ({} runs, {:.1} s)",
                path.display(),
                part.records.len(),
                part.timing_s
            );
        }
        return Ok(());
    }
    write_outputs(&ctx, &[part], &args.out, args.no_figures, quiet)
}

/// `mmi merge`.
pub fn run_merge(args: &MergeArgs, quiet: bool) -> anyhow::Result<()> {
    if let Some(first) = args.parts.first() {
        let fmt = std::fs::read_to_string(first)
            .ok()
            .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
            .and_then(|v| v.get("format").and_then(|f| f.as_str()).map(str::to_string));
        if fmt.as_deref() == Some(super::compare::COMPARE_PART_FORMAT) {
            return super::compare::run_merge_compare(
                &args.parts,
                &args.out,
                args.no_figures,
                quiet,
            );
        }
    }
    let mut parts = Vec::new();
    for p in &args.parts {
        let text = std::fs::read_to_string(p)
            .map_err(|e| InputError(format!("{}: cannot read: {e}", p.display())))?;
        let part: Part = serde_json::from_str(&text)
            .map_err(|e| InputError(format!("{}: not a partial result: {e}", p.display())))?;
        parts.push((p.display().to_string(), part));
    }
    let parts = validate_parts(parts)?;
    // the experiment is re-read from the echo every part carries through its hash: the merge
    // needs the file the parts came from, found beside the first part or given by its path
    let exp_path = find_experiment(&args.parts[0], &parts[0].experiment, &parts[0].hash)?;
    let exp = Experiment::load(&exp_path)?;
    if exp.hash != parts[0].hash {
        return Err(InputError(format!(
            "{}: the experiment file has changed since the parts were run (hash {} vs {})",
            exp_path.display(),
            &exp.hash[..12],
            &parts[0].hash[..12]
        ))
        .into());
    }
    let ctx = RunContext::new(&exp, false)?;
    write_outputs(&ctx, &parts, &args.out, args.no_figures, quiet)
}

/// The experiment file a part came from: `experiment.toml` beside it, or
/// `experiments/NAME.toml`, whichever has the part's hash.
pub fn find_experiment(
    part_path: &Path,
    experiment: &str,
    hash: &str,
) -> anyhow::Result<std::path::PathBuf> {
    let dir = part_path.parent().unwrap_or(Path::new("."));
    let candidates = [
        dir.join("experiment.toml"),
        Path::new("experiments").join(format!("{experiment}.toml")),
    ];
    for c in &candidates {
        if let Ok(e) = Experiment::load(c) {
            if e.hash == hash {
                return Ok(c.clone());
            }
        }
    }
    Err(InputError(format!(
        "cannot find the experiment of {} (hash {}): put it as experiment.toml beside the parts or as experiments/{}.toml",
        part_path.display(),
        &hash[..12.min(hash.len())],
        experiment
    ))
    .into())
}

fn write_outputs(
    ctx: &RunContext,
    parts: &[Part],
    out: &Path,
    no_figures: bool,
    quiet: bool,
) -> anyhow::Result<()> {
    let (result, records, crits) = finalize(ctx, parts)?;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    crate::io::write_json(&out.join("check.json"), &result)?;
    write_runs_csv(&out.join("runs.csv"), ctx, &records)?;
    let timing = serde_json::json!({
        "shards": parts.iter().map(|p| serde_json::json!({"shard": p.shard, "timing_s": p.timing_s, "runs": p.records.len()})).collect::<Vec<_>>(),
        "total_s": parts.iter().map(|p| p.timing_s).sum::<f64>(),
    });
    crate::io::write_json(&out.join("timing.json"), &timing)?;
    if !no_figures {
        crate::report::check_figures(out, &crits)?;
    }
    print!("{}", table(&result));
    if !quiet {
        eprintln!("wrote {}", out.display());
    }
    Ok(())
}
