//! `mmi merge`: the shard parts of check, sweep, compare, sensitivity and fragility runs
//! joined into the one-machine result (a dispatch on the part's kind).
use super::check::write_outputs;
use crate::cli::MergeArgs;
use crate::config::Experiment;
use crate::error::InputError;
use crate::io::out::OutDir;
use crate::montecarlo::check::{validate_parts, Part};
use crate::montecarlo::parts::*;
use crate::sim::run::RunContext;

/// `mmi merge`: the parts (files, or the parts inside folders: [`expand_parts`]); read every
/// part, tell its kind from its `format` tag, refuse a mix of kinds (naming a part of each),
/// then hand the parts to the kind's merge.
pub fn run_merge(args: &MergeArgs, quiet: bool) -> anyhow::Result<()> {
    let args = &MergeArgs {
        parts: expand_parts(&args.parts)?,
        out: args.out.clone(),
        no_figures: args.no_figures,
    };
    let mut texts = Vec::new();
    let mut kinds = Vec::new();
    for p in &args.parts {
        let name = p.display().to_string();
        let text = std::fs::read_to_string(p)
            .map_err(|e| InputError(format!("{name}: cannot read: {e}")))?;
        kinds.push(part_kind(&name, &text)?);
        texts.push((name, text));
    }
    let kind = kinds[0];
    if let Some(k) = kinds.iter().position(|&k| k != kind) {
        return Err(InputError(format!(
            "cannot merge parts of different commands: {} is a part of `{}`, {} of `{}`",
            texts[0].0,
            kind.command(),
            texts[k].0,
            kinds[k].command()
        ))
        .into());
    }
    match kind {
        PartKind::Check => merge_check(args, &texts, quiet),
        PartKind::Sweep => {
            crate::montecarlo::sweep::merge(&texts, &args.out, args.no_figures, quiet)
        }
        PartKind::Compare => crate::montecarlo::compare::merge(args, &texts, quiet),
        PartKind::Sensitivity => crate::montecarlo::sensitivity::merge(args, &texts, quiet),
        PartKind::Fragility => crate::montecarlo::worst::merge(args, &texts, quiet),
    }
}

/// The merge of `mmi check` parts.
fn merge_check(args: &MergeArgs, texts: &[(String, String)], quiet: bool) -> anyhow::Result<()> {
    let mut parts = Vec::new();
    for (name, text) in texts {
        let part: Part = serde_json::from_str(text)
            .map_err(|e| InputError(format!("{name}: not a check part: {e}")))?;
        if part.shard.index >= part.shard.count {
            return Err(InputError(format!(
                "{name}: shard {}/{} is not a shard (need 0 <= i < n)",
                part.shard.index, part.shard.count
            ))
            .into());
        }
        parts.push((name.clone(), part));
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
    let staged = OutDir::prepare(&args.out, "merge")?;
    let ctx = RunContext::new(&exp, false)?;
    write_outputs(&ctx, &parts, None, staged, args.no_figures, quiet)
}
