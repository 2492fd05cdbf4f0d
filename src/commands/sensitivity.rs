//! `mmi sensitivity`: first-order and total Sobol indices of chosen outputs (or one shard of
//! the simulations), written as `sensitivity.json`, `runs.csv`, `timing.json` and the figures;
//! and the merge of its shard parts.
use super::progress::Terminal;
use crate::cli::{MergeArgs, SensitivityArgs};
use crate::commands::InputError;
use crate::config::Experiment;
use crate::montecarlo::check::{write_runs_csv, Shard};
use crate::montecarlo::parts::read_parts;
use crate::montecarlo::sensitivity::*;
use crate::sim::run::RunContext;
use anyhow::Context as _;
use std::path::Path;

/// What [`write_outputs`] wrote: the result and the figure stems.
pub struct Written {
    /// `sensitivity.json`'s content.
    pub result: SensitivityResult,
    /// Figure stems written (`sensitivity`, `failures`).
    pub stems: Vec<String>,
}

/// Estimate and write `out/`: `sensitivity.json`, `runs.csv` (every simulation), `timing.json`
/// and, unless `no_figures`, `sensitivity.png/.svg` and (when some simulations fail)
/// `failures.png/.svg`. The one place that writes the output folder.
pub fn write_outputs(
    ctx: &RunContext,
    parts: &[Part],
    out: &Path,
    no_figures: bool,
) -> anyhow::Result<Written> {
    let (result, records) = finalize(&ctx.exp, parts)?;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    crate::io::write_json(&out.join("sensitivity.json"), &result)
        .with_context(|| format!("writing {}", out.display()))?;
    write_runs_csv(&out.join("runs.csv"), ctx, &records)?;
    let timing = serde_json::json!({
        "shards": parts.iter().map(|p| serde_json::json!({"shard": p.shard, "timing_s": p.timing_s, "simulations": p.records.len()})).collect::<Vec<_>>(),
        "total_s": parts.iter().map(|p| p.timing_s).sum::<f64>(),
    });
    crate::io::write_json(&out.join("timing.json"), &timing)?;
    let mut stems = Vec::new();
    if !no_figures {
        crate::report::sensitivity_figs::sensitivity_figure(out, &result)?;
        stems.push("sensitivity".to_string());
        if crate::report::sensitivity_figs::failures_figure(
            out,
            &ctx.exp,
            &records,
            &format!(
                "{} plant, {} reference, {} simulations of the Saltelli design",
                result.plant, result.reference, result.simulations
            ),
        )?
        .is_some()
        {
            stems.push("failures".to_string());
        }
    }
    Ok(Written { result, stems })
}

/// `mmi sensitivity`.
pub fn run_sensitivity(args: &SensitivityArgs, quiet: bool) -> anyhow::Result<()> {
    let exp = Experiment::load(&args.experiment)?;
    let spec = resolve_spec(
        &exp,
        args.samples,
        args.plant,
        args.reference,
        &args.outputs,
        args.seed,
    )?;
    let shard = match &args.shard {
        Some(s) => Shard::parse(s).map_err(InputError)?,
        None => Shard::ALL,
    };
    let design = design(&exp, &spec)?;
    if shard.count > design.simulations() {
        return Err(InputError(format!(
            "--shard {}/{}: more shards than the design's {} simulations",
            shard.index,
            shard.count,
            design.simulations()
        ))
        .into());
    }
    // --out checked before the runs (crate::io::out): a shard adds its part to a shared
    // folder, a whole analysis replaces a folder of its own
    let part_name = part_file(shard.index, shard.count);
    let (shared, staged) = if args.shard.is_some() {
        let d = crate::io::out::SharedDir::open(&args.out, "sensitivity", &[&part_name])?;
        (Some(d), None)
    } else {
        (
            None,
            Some(crate::io::out::OutDir::prepare(&args.out, "sensitivity")?),
        )
    };
    let ctx = RunContext::new(&exp, false)?;
    if !quiet {
        eprintln!(
            "sensitivity: {} base samples x ({} parameters + 2) = {} simulations on the {} plant ...",
            spec.samples,
            design.d,
            design.simulations(),
            spec.plant.as_str()
        );
    }
    let part = run_part(&ctx, &spec, shard, &Terminal::unless(quiet))?;
    if let Some(d) = shared {
        let path = d.write_json(&part_name, &part)?;
        if !quiet {
            eprintln!(
                "wrote {} ({} simulations, {:.1} s)",
                path.display(),
                part.records.len(),
                part.timing_s
            );
        }
        return Ok(());
    }
    let staged = staged.expect("prepared when not sharded");
    let w = write_outputs(&ctx, &[part], staged.path(), args.no_figures)?;
    let out = staged.finish()?;
    print!("{}", table(&w.result));
    if !quiet {
        eprintln!("wrote {}", out.display());
    }
    Ok(())
}

/// `mmi merge` of `mmi sensitivity --shard` parts: same experiment (hash) and spec, every
/// shard of one split once; written exactly as one machine writes it.
pub fn merge(args: &MergeArgs, texts: &[(String, String)], quiet: bool) -> anyhow::Result<()> {
    let parts: Vec<Part> = read_parts(texts)?.into_iter().map(|(_, p)| p).collect();
    let exp = super::merge::experiment_of(&args.parts[0], &parts[0])?;
    let staged = crate::io::out::OutDir::prepare(&args.out, "merge")?;
    let ctx = RunContext::new(&exp, false)?;
    let w = write_outputs(&ctx, &parts, staged.path(), args.no_figures)?;
    let out = staged.finish()?;
    print!("{}", table(&w.result));
    if !quiet {
        eprintln!("wrote {}", out.display());
    }
    Ok(())
}
