//! `mmi fragility`: P(fail) against the uncertainty level and the Theorem 1 margin (see
//! [`crate::montecarlo::fragility`]), written as `fragility.json` and the curve
//! `fragility.png/.svg`, or with `--shard i/n` as one shard's part; and the merge of the parts.
use super::worst::prepare_out;
use crate::cli::{FragilityArgs, MergeArgs};
use crate::commands::InputError;
use crate::config::Experiment;
use crate::montecarlo::check::Shard;
use crate::montecarlo::fragility::{
    assemble, fragility_table, merge_parts, part_file, resolve_spec, run_part, FragilityReport,
};
use crate::sim::run::RunContext;
use anyhow::Context as _;
use std::path::Path;

/// Write `fragility.json` and the curve (`fragility.png/.svg`); the stems written.
pub fn write_fragility(
    dir: &Path,
    r: &FragilityReport,
    figures: bool,
) -> anyhow::Result<Vec<String>> {
    prepare_out(dir)?;
    crate::io::write_json(&dir.join("fragility.json"), r)
        .with_context(|| format!("writing {}", dir.join("fragility.json").display()))?;
    let mut stems = Vec::new();
    if figures {
        let fig = crate::report::fragility_figs::FragilityCurve {
            levels: r.levels.iter().map(|l| l.level).collect(),
            p: r.levels
                .iter()
                .map(|l| l.p_fail.unwrap_or(f64::NAN))
                .collect(),
            ci: r.levels.iter().map(|l| l.p_fail_ci).collect(),
            upper_bound: r.levels.iter().map(|l| l.upper_bound).collect(),
            title: format!(
                "P(fail) against the uncertainty level ({} plant, {} reference)",
                r.plant.as_str(),
                r.reference
            ),
        };
        crate::report::plot::save_both(dir, "fragility", (1100, 700), &fig)?;
        stems.push("fragility".to_string());
    }
    Ok(stems)
}

/// `mmi fragility`: the whole computation, or with `--shard i/n` one shard's part
/// (`DIR/fragility-part-i-of-n.json`) for `mmi merge`.
pub fn run_fragility(args: &FragilityArgs, quiet: bool) -> anyhow::Result<()> {
    let mut exp = Experiment::load(&args.experiment)?;
    if let Some(s) = args.seed {
        exp.seed = s;
    }
    let spec = resolve_spec(
        &exp,
        &args.levels,
        args.runs,
        &args.method,
        args.margin_budget,
        args.target.plant,
        args.target.reference,
    )?;
    let shard = match &args.shard {
        Some(s) => Shard::parse(s).map_err(InputError)?,
        None => Shard::ALL,
    };
    // --out checked before the runs (crate::io::out): a shard adds its part to a shared
    // folder, a whole run replaces a folder of its own
    let part_name = part_file(shard.index, shard.count);
    let (shared, staged) = if args.shard.is_some() {
        let d = crate::io::out::SharedDir::open(&args.out, "fragility", &[&part_name])?;
        (Some(d), None)
    } else {
        (
            None,
            Some(crate::io::out::OutDir::prepare(&args.out, "fragility")?),
        )
    };
    let ctx = RunContext::new(&exp, false)?;
    let part = run_part(&ctx, &spec, shard, quiet)?;
    if let Some(d) = shared {
        let path = d.write_json(&part_name, &part)?;
        if !quiet {
            eprintln!(
                "wrote {} ({} Monte Carlo runs, {} whole units, {:.1} s)",
                path.display(),
                part.mc.iter().map(|b| b.end - b.start).sum::<usize>(),
                part.levels.len() + usize::from(part.margin.is_some()),
                part.timing_s
            );
        }
        return Ok(());
    }
    let r = assemble(&[part])?;
    let staged = staged.expect("prepared when not sharded");
    write_fragility(staged.path(), &r, !args.no_figures)?;
    let out = staged.finish()?;
    print!("{}", fragility_table(&r));
    if !quiet {
        eprintln!("wrote {}", out.display());
    }
    Ok(())
}

/// `mmi merge` of `mmi fragility --shard` parts (checked by
/// [`crate::montecarlo::fragility::merge_parts`]): `fragility.json` and the curve written
/// exactly as one machine writes them.
pub fn merge(args: &MergeArgs, texts: &[(String, String)], quiet: bool) -> anyhow::Result<()> {
    let r = merge_parts(texts)?;
    let staged = crate::io::out::OutDir::prepare(&args.out, "merge")?;
    write_fragility(staged.path(), &r, !args.no_figures)?;
    let out = staged.finish()?;
    print!("{}", fragility_table(&r));
    if !quiet {
        eprintln!("wrote {}", out.display());
    }
    Ok(())
}
