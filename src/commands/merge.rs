//! `mmi merge`: the shard parts of check, sweep, compare, sensitivity and fragility runs
//! joined into the one-machine result (a dispatch on the part's kind).
use super::check::write_outputs;
use crate::cli::MergeArgs;
use crate::commands::InputError;
use crate::config::Experiment;
use crate::io::out::OutDir;
use crate::montecarlo::check::Part;
use crate::montecarlo::parts::*;
use crate::sim::run::RunContext;
use std::path::Path;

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
        PartKind::Sweep => super::sweep::merge(&texts, &args.out, args.no_figures, quiet),
        PartKind::Compare => super::compare::merge(args, &texts, quiet),
        PartKind::Sensitivity => super::sensitivity::merge(args, &texts, quiet),
        PartKind::Fragility => super::fragility::merge(args, &texts, quiet),
    }
}

/// The merge of `mmi check` parts.
fn merge_check(args: &MergeArgs, texts: &[(String, String)], quiet: bool) -> anyhow::Result<()> {
    let parts: Vec<Part> = read_parts(texts)?.into_iter().map(|(_, p)| p).collect();
    let exp = experiment_of(&args.parts[0], &parts[0])?;
    let staged = OutDir::prepare(&args.out, "merge")?;
    let ctx = RunContext::new(&exp, false)?;
    write_outputs(&ctx, &parts, None, staged, args.no_figures, quiet)
}

/// The experiment the parts were run on (read again from its file, found by
/// [`find_experiment`] through the part's hash): `first` is the first part's path.
pub(crate) fn experiment_of<P: ShardPart>(first: &Path, part: &P) -> anyhow::Result<Experiment> {
    let path = find_experiment(first, part.experiment(), part.hash())?;
    Ok(Experiment::load(&path)?)
}
