//! `mmi check` and `mmi merge` (of check, sweep, ... parts: a dispatch on the part's kind).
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

/// The kinds of partial result `mmi merge` combines, told apart by the `format` field every
/// part carries. A new kind is a variant here, its tag in [`PartKind::format`] and one arm in
/// [`run_merge`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PartKind {
    /// `mmi check --shard` (`part-i-of-n.json`).
    Check,
    /// `mmi sweep --shard` (`sweep-part-i-of-n.json`).
    Sweep,
    /// `mmi compare --shard` (`compare-part-i-of-n.json`).
    Compare,
}

impl PartKind {
    /// Every kind.
    pub const ALL: [PartKind; 3] = [PartKind::Check, PartKind::Sweep, PartKind::Compare];

    /// The `format` tag of this kind's parts.
    pub fn format(self) -> &'static str {
        match self {
            PartKind::Check => super::check::PART_FORMAT,
            PartKind::Sweep => super::sweep::PART_FORMAT,
            PartKind::Compare => super::compare::COMPARE_PART_FORMAT,
        }
    }

    /// The command that writes this kind.
    pub fn command(self) -> &'static str {
        match self {
            PartKind::Check => "mmi check",
            PartKind::Sweep => "mmi sweep",
            PartKind::Compare => "mmi compare",
        }
    }

    /// The kind of a `format` tag.
    pub fn of(format: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.format() == format)
    }
}

/// The kind of one part's JSON text (`name` for the messages).
pub fn part_kind(name: &str, text: &str) -> Result<PartKind, InputError> {
    #[derive(serde::Deserialize)]
    struct Tag {
        format: Option<String>,
    }
    let known = || {
        PartKind::ALL
            .iter()
            .map(|k| format!("{:?} ({})", k.format(), k.command()))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let tag: Tag = serde_json::from_str(text)
        .map_err(|e| InputError(format!("{name}: not a partial result: {e}")))?;
    let Some(f) = tag.format else {
        return Err(InputError(format!(
            "{name}: not a partial result (no `format` field; parts are written by --shard i/n)"
        )));
    };
    PartKind::of(&f).ok_or_else(|| {
        InputError(format!(
            "{name}: unknown part format {f:?} (known: {})",
            known()
        ))
    })
}

/// The order (by shard index) of parts that must form exactly one split `0/n .. n-1/n`:
/// refuses a part of another split, a duplicated and a missing shard, naming them. For any
/// kind of part.
pub fn shard_order(parts: &[(String, Shard)]) -> Result<Vec<usize>, InputError> {
    let Some((name0, s0)) = parts.first() else {
        return Err(InputError("no parts given".into()));
    };
    let n = s0.count;
    let mut seen: Vec<Option<usize>> = vec![None; n];
    for (k, (name, s)) in parts.iter().enumerate() {
        if s.count != n || s.index >= n {
            return Err(InputError(format!(
                "{name}: shard {}/{} does not belong to the split into {n} of {name0}",
                s.index, s.count
            )));
        }
        if let Some(prev) = seen[s.index] {
            return Err(InputError(format!(
                "shard {}/{n} given twice: {} and {name}",
                s.index, parts[prev].0
            )));
        }
        seen[s.index] = Some(k);
    }
    let missing: Vec<String> = seen
        .iter()
        .enumerate()
        .filter(|(_, s)| s.is_none())
        .map(|(i, _)| format!("{i}/{n}"))
        .collect();
    if !missing.is_empty() {
        return Err(InputError(format!(
            "missing shard(s) {}",
            missing.join(", ")
        )));
    }
    Ok(seen.into_iter().map(|k| k.expect("checked")).collect())
}

/// `mmi merge`: read every part, tell its kind from its `format` tag, refuse a mix of kinds
/// (naming a part of each), then hand the parts to the kind's merge.
pub fn run_merge(args: &MergeArgs, quiet: bool) -> anyhow::Result<()> {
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

#[cfg(test)]
mod tests {
    //! The merge's shard bookkeeping: complete, duplicated, missing and foreign shards.
    use super::*;

    fn parts(s: &[(usize, usize)]) -> Vec<(String, Shard)> {
        s.iter()
            .map(|&(index, count)| (format!("part-{index}-of-{count}"), Shard { index, count }))
            .collect()
    }

    #[test]
    fn a_complete_split_in_any_order() {
        assert_eq!(
            shard_order(&parts(&[(2, 3), (0, 3), (1, 3)])).unwrap(),
            vec![1, 2, 0]
        );
        assert_eq!(shard_order(&parts(&[(0, 1)])).unwrap(), vec![0]);
    }

    #[test]
    fn a_duplicated_shard_is_refused_by_name() {
        let e = shard_order(&parts(&[(0, 2), (1, 2), (1, 2)])).unwrap_err();
        assert!(
            e.0.contains("given twice") && e.0.contains("part-1-of-2"),
            "{}",
            e.0
        );
    }

    #[test]
    fn a_missing_shard_is_named() {
        let e = shard_order(&parts(&[(0, 3), (2, 3)])).unwrap_err();
        assert!(e.0.contains("missing shard(s) 1/3"), "{}", e.0);
    }

    #[test]
    fn a_foreign_split_is_refused() {
        let e = shard_order(&parts(&[(0, 2), (1, 3)])).unwrap_err();
        assert!(e.0.contains("part-1-of-3"), "{}", e.0);
        assert!(
            shard_order(&parts(&[(0, 2), (2, 2)])).is_err(),
            "index beyond the count"
        );
        assert!(shard_order(&[]).is_err());
    }
}
