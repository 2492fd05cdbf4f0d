//! `mmi compare`: every controller on the same seeded Monte Carlo set (or one shard of it),
//! written as `compare.json`, `timing.json`, `runs-NAME.csv` and the figures; and the merge of
//! its shard parts.
use super::progress::Terminal;
use crate::cli::{CompareArgs, MergeArgs};
use crate::commands::InputError;
use crate::config::{ControllerKind, ReferenceKind};
use crate::montecarlo::check::{write_runs_csv, Shard};
use crate::montecarlo::compare::*;
use crate::montecarlo::parts::read_parts;
use crate::sim::run::RunContext;
use anyhow::Context as _;
use std::path::Path;

/// Write `compare.json`, `timing.json`, `runs-NAME.csv` and (unless `no_figures`) the figures
/// into `out`; returns the result and the figure stems written.
pub fn write_outputs(
    ctx: &RunContext,
    parts: &[ComparePart],
    out: &Path,
    no_figures: bool,
) -> anyhow::Result<(CompareResult, Vec<String>)> {
    let result = summarize(ctx, parts)?;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    crate::io::write_json(&out.join("compare.json"), &result)
        .with_context(|| format!("writing {}", out.join("compare.json").display()))?;
    crate::io::write_json(&out.join("timing.json"), &merged_timing(parts))
        .with_context(|| format!("writing {}", out.join("timing.json").display()))?;
    for (kind, recs) in records_by_controller(parts) {
        write_runs_csv(&out.join(format!("runs-{}.csv", kind.as_str())), ctx, &recs)?;
    }
    let mut stems = Vec::new();
    if !no_figures {
        let spec = &parts[0].spec;
        let reference = ctx.exp.reference(spec.reference)?;
        let mut traces = Vec::new();
        for &kind in &spec.controllers {
            let setup = ctx.setup(reference.clone(), Vec::new(), ctx.exp.seed);
            let (trace, _) = ctx.run(spec.plant, kind, &ctx.exp.plant, &setup)?;
            traces.push((kind, trace));
        }
        stems = crate::report::compare_figs::compare_figures(
            out,
            &result,
            &spec.controllers,
            &traces,
            &records_by_controller(parts),
            ctx.exp.plant.u_max,
        )?;
    }
    Ok((result, stems))
}

/// `mmi compare`.
pub fn run_compare(args: &CompareArgs, quiet: bool) -> anyhow::Result<()> {
    let exp = crate::config::Experiment::load(&args.experiment)?;
    let runs = args.runs.unwrap_or(exp.check.runs);
    if runs == 0 {
        return Err(InputError("--runs must be at least 1".into()).into());
    }
    if args.target.reference == ReferenceKind::File {
        return Err(InputError(
            "mmi compare runs the harmonic or the rectangular reference".into(),
        )
        .into());
    }
    let controllers = if args.controllers.is_empty() {
        ControllerKind::ALL.to_vec()
    } else {
        let mut c = args.controllers.clone();
        c.dedup();
        c
    };
    let shard = match &args.output.shard {
        Some(s) => Shard::parse(s).map_err(InputError)?,
        None => Shard::ALL,
    };
    // --out checked before the runs (crate::io::out): a shard adds its part to a shared
    // folder, a whole comparison replaces a folder of its own
    let part_name = format!("compare-part-{}-of-{}.json", shard.index, shard.count);
    let (shared, staged) = if args.output.shard.is_some() {
        let d = crate::io::out::SharedDir::open(&args.output.out, "compare", &[&part_name])?;
        (Some(d), None)
    } else {
        (
            None,
            Some(crate::io::out::OutDir::prepare(
                &args.output.out,
                "compare",
            )?),
        )
    };
    let ctx = RunContext::new(&exp, false)?;
    let spec = CompareSpec {
        plant: args.target.plant,
        reference: args.target.reference,
        runs,
        controllers,
    };
    let part = run_compare_part(&ctx, &spec, shard, &Terminal::unless(quiet))?;
    if let Some(shared) = shared {
        let path = shared.write_json(&part_name, &part)?;
        if !quiet {
            eprintln!("wrote {}", path.display());
        }
        return Ok(());
    }
    let staged = staged.expect("prepared when not sharded");
    let (result, _) = write_outputs(
        &ctx,
        std::slice::from_ref(&part),
        staged.path(),
        args.output.no_figures,
    )?;
    let out = staged.finish()?;
    print!("{}", table(&result, &spec.controllers));
    if !quiet {
        eprintln!("wrote {}", out.join("compare.json").display());
    }
    Ok(())
}

/// `mmi merge` of compare parts (`compare-part-i-of-n.json`, their texts read by the caller).
pub fn merge(args: &MergeArgs, texts: &[(String, String)], quiet: bool) -> anyhow::Result<()> {
    let parts: Vec<ComparePart> = read_parts(texts)?.into_iter().map(|(_, p)| p).collect();
    let exp = super::merge::experiment_of(&args.parts[0], &parts[0])?;
    let staged = crate::io::out::OutDir::prepare(&args.out, "merge")?;
    let ctx = RunContext::new(&exp, false)?;
    let (result, _) = write_outputs(&ctx, &parts, staged.path(), args.no_figures)?;
    let out = staged.finish()?;
    print!("{}", table(&result, &parts[0].spec.controllers));
    if !quiet {
        eprintln!("wrote {}", out.join("compare.json").display());
    }
    Ok(())
}
