//! `mmi check`: the Monte Carlo check of an experiment (or one shard of it), written as
//! `check.json`, `runs.csv`, `timing.json` and the figures.
use super::progress::Terminal;
use crate::cli::{CheckArgs, RunsArg};
use crate::commands::InputError;
use crate::config::ControllerKind;
use crate::config::Experiment;
use crate::io::out::{OutDir, SharedDir};
use crate::montecarlo::check::{finalize, run_part, table, write_runs_csv, CheckSpec, Part, Shard};
use crate::sim::run::RunContext;

/// `mmi check`.
pub fn run_check(args: &CheckArgs, quiet: bool) -> anyhow::Result<()> {
    let exp = Experiment::load(&args.experiment)?;
    let auto = args.runs == Some(RunsArg::Auto);
    if auto && args.output.shard.is_some() {
        return Err(InputError(
            "--runs auto cannot be combined with --shard: its batches run until the verdict is decided, which depends on every earlier run; give a run count (--runs N) to shard".into(),
        )
        .into());
    }
    if !auto && args.max_runs.is_some() {
        return Err(InputError("--max-runs goes with --runs auto".into()).into());
    }
    let runs = match args.runs {
        Some(RunsArg::Count(n)) => n,
        Some(RunsArg::Auto) => args.max_runs.unwrap_or(2000),
        None => exp.check.runs,
    };
    if runs == 0 {
        return Err(InputError(
            if auto {
                "--max-runs must be at least 1"
            } else {
                "--runs must be at least 1"
            }
            .into(),
        )
        .into());
    }
    if args.target.reference == crate::config::ReferenceKind::File {
        return Err(
            InputError("mmi check runs the harmonic or the rectangular reference".into()).into(),
        );
    }
    let shard = match &args.output.shard {
        Some(s) => Shard::parse(s).map_err(InputError)?,
        None => Shard::ALL,
    };
    // --out checked before the runs (crate::io::out): a shard adds its part to a shared
    // folder, a whole check replaces a folder of its own
    let part_name = format!("part-{}-of-{}.json", shard.index, shard.count);
    let (shared, staged) = if args.output.shard.is_some() {
        (
            Some(SharedDir::open(&args.output.out, "check", &[&part_name])?),
            None,
        )
    } else {
        (None, Some(OutDir::prepare(&args.output.out, "check")?))
    };
    let ctx = RunContext::new(&exp, false)?;
    let spec = CheckSpec {
        plant: args.target.plant,
        reference: args.target.reference,
        controller: ControllerKind::Mmi,
        runs,
    };
    if auto {
        let (parts, seq) =
            crate::montecarlo::check::run_auto(&ctx, &spec, &Terminal::unless(quiet))?;
        let staged = staged.expect("prepared when not sharded");
        return write_outputs(
            &ctx,
            &parts,
            Some(seq),
            staged,
            args.output.no_figures,
            quiet,
        );
    }
    let part = run_part(&ctx, &spec, shard, &Terminal::unless(quiet))?;
    if let Some(shared) = shared {
        let path = shared.write_json(&part_name, &part)?;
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
    let staged = staged.expect("prepared when not sharded");
    write_outputs(&ctx, &[part], None, staged, args.output.no_figures, quiet)
}

/// Write `check.json`, `runs.csv`, `timing.json` and the figures into `staged`, then swap it
/// into place.
pub(crate) fn write_outputs(
    ctx: &RunContext,
    parts: &[Part],
    sequential: Option<crate::montecarlo::check::Sequential>,
    staged: OutDir,
    no_figures: bool,
    quiet: bool,
) -> anyhow::Result<()> {
    let (mut result, records, crits) = finalize(ctx, parts)?;
    if let Some(seq) = sequential {
        crate::montecarlo::check::apply_sequential(&mut result, seq);
    }
    let out = staged.path();
    // the tables are written while the figures are drawn (each serial inside; the errors
    // reported tables first, as when they ran one after the other)
    let tables = || -> anyhow::Result<()> {
        crate::io::write_json(&out.join("check.json"), &result)?;
        write_runs_csv(&out.join("runs.csv"), ctx, &records)?;
        let timing = serde_json::json!({
            "shards": parts.iter().map(|p| serde_json::json!({"shard": p.shard, "timing_s": p.timing_s, "runs": p.records.len()})).collect::<Vec<_>>(),
            "total_s": parts.iter().map(|p| p.timing_s).sum::<f64>(),
        });
        crate::io::write_json(&out.join("timing.json"), &timing)?;
        Ok(())
    };
    let figures = || -> anyhow::Result<()> {
        if !no_figures {
            crate::report::check_figures(out, &crits)?;
            // where the failing draws lie in the box (written only when some runs fail)
            crate::report::sensitivity_figs::failures_figure(
                out,
                &ctx.exp,
                &records,
                &format!(
                    "{} plant, {} reference, {} runs",
                    result.plant, result.reference, result.runs
                ),
            )?;
        }
        Ok(())
    };
    let (tables, figures) = rayon::join(tables, figures);
    tables?;
    figures?;
    let out = staged.finish()?;
    print!("{}", table(&result));
    if !quiet {
        eprintln!("wrote {}", out.display());
    }
    Ok(())
}
