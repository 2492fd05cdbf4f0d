//! `mmi check` and `mmi merge` (of check, sweep, ... parts: a dispatch on the part's kind).
use super::check::{
    finalize, run_part, table, validate_parts, write_runs_csv, CheckSpec, Part, Shard,
};
use crate::cli::{CheckArgs, MergeArgs, RunsArg};
use crate::config::ControllerKind;
use crate::config::Experiment;
use crate::error::InputError;
use crate::io::out::{OutDir, SharedDir};
use crate::sim::run::RunContext;
use std::path::Path;

/// `mmi check`.
pub fn run_check(args: &CheckArgs, quiet: bool) -> anyhow::Result<()> {
    let exp = Experiment::load(&args.experiment)?;
    let auto = args.runs == Some(RunsArg::Auto);
    if auto && args.shard.is_some() {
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
    if args.reference == crate::config::ReferenceKind::File {
        return Err(
            InputError("mmi check runs the harmonic or the rectangular reference".into()).into(),
        );
    }
    let shard = match &args.shard {
        Some(s) => Shard::parse(s).map_err(InputError)?,
        None => Shard::ALL,
    };
    // --out checked before the runs (crate::io::out): a shard adds its part to a shared
    // folder, a whole check replaces a folder of its own
    let part_name = format!("part-{}-of-{}.json", shard.index, shard.count);
    let (shared, staged) = if args.shard.is_some() {
        (
            Some(SharedDir::open(&args.out, "check", &[&part_name])?),
            None,
        )
    } else {
        (None, Some(OutDir::prepare(&args.out, "check")?))
    };
    let ctx = RunContext::new(&exp, false)?;
    let spec = CheckSpec {
        plant: args.plant,
        reference: args.reference,
        controller: ControllerKind::Mmi,
        runs,
    };
    if auto {
        let (parts, seq) = super::check::run_auto(&ctx, &spec, !quiet)?;
        let staged = staged.expect("prepared when not sharded");
        return write_outputs(&ctx, &parts, Some(seq), staged, args.no_figures, quiet);
    }
    let part = run_part(&ctx, &spec, shard, !quiet)?;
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
    write_outputs(&ctx, &[part], None, staged, args.no_figures, quiet)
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
    /// `mmi sensitivity --shard` (`sensitivity-part-i-of-n.json`).
    Sensitivity,
    /// `mmi fragility --shard` (`fragility-part-i-of-n.json`).
    Fragility,
}

impl PartKind {
    /// Every kind.
    pub const ALL: [PartKind; 5] = [
        PartKind::Check,
        PartKind::Sweep,
        PartKind::Compare,
        PartKind::Sensitivity,
        PartKind::Fragility,
    ];

    /// The `format` tag of this kind's parts.
    pub fn format(self) -> &'static str {
        match self {
            PartKind::Check => super::check::PART_FORMAT,
            PartKind::Sweep => super::sweep::PART_FORMAT,
            PartKind::Compare => super::compare::COMPARE_PART_FORMAT,
            PartKind::Sensitivity => super::sensitivity::PART_FORMAT,
            PartKind::Fragility => super::worst::PART_FORMAT,
        }
    }

    /// The command that writes this kind.
    pub fn command(self) -> &'static str {
        match self {
            PartKind::Check => "mmi check",
            PartKind::Sweep => "mmi sweep",
            PartKind::Compare => "mmi compare",
            PartKind::Sensitivity => "mmi sensitivity",
            PartKind::Fragility => "mmi fragility",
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

/// Is `name` the file name of a part (`part-i-of-n.json`, `sweep-part-i-of-n.json`,
/// `compare-part-i-of-n.json`, `sensitivity-part-i-of-n.json`, `fragility-part-i-of-n.json`)?
pub fn is_part_name(name: &str) -> bool {
    let Some(rest) = name
        .strip_prefix("part-")
        .or_else(|| name.strip_prefix("sweep-part-"))
        .or_else(|| name.strip_prefix("compare-part-"))
        .or_else(|| name.strip_prefix("sensitivity-part-"))
        .or_else(|| name.strip_prefix("fragility-part-"))
    else {
        return false;
    };
    let Some(rest) = rest.strip_suffix(".json") else {
        return false;
    };
    let digits = |s: &str| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit());
    rest.split_once("-of-")
        .is_some_and(|(i, n)| digits(i) && digits(n))
}

/// The part files of `mmi merge`'s arguments: a file as given, a folder (what `--shard` runs
/// wrote into) as the parts in it (by [`is_part_name`], sorted by name; anything else in the
/// folder is ignored). A folder without parts is refused, naming it.
pub fn expand_parts(args: &[std::path::PathBuf]) -> Result<Vec<std::path::PathBuf>, InputError> {
    let mut out = Vec::new();
    for p in args {
        if !p.is_dir() {
            out.push(p.clone());
            continue;
        }
        let entries = std::fs::read_dir(p)
            .map_err(|e| InputError(format!("{}: cannot read the folder: {e}", p.display())))?;
        let mut found: Vec<std::path::PathBuf> = entries
            .filter_map(|e| e.ok())
            .filter(|e| e.file_type().is_ok_and(|t| t.is_file()))
            .filter(|e| is_part_name(&e.file_name().to_string_lossy()))
            .map(|e| e.path())
            .collect();
        if found.is_empty() {
            return Err(InputError(format!(
                "{}: a folder without parts (part-i-of-n.json, sweep-part-i-of-n.json, \
                 compare-part-i-of-n.json, sensitivity-part-i-of-n.json or \
                 fragility-part-i-of-n.json, written by --shard i/n)",
                p.display()
            )));
        }
        found.sort();
        out.extend(found);
    }
    Ok(out)
}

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
        PartKind::Fragility => super::worst::merge(args, &texts, quiet),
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

/// Write `check.json`, `runs.csv`, `timing.json` and the figures into `staged`, then swap it
/// into place.
fn write_outputs(
    ctx: &RunContext,
    parts: &[Part],
    sequential: Option<super::check::Sequential>,
    staged: OutDir,
    no_figures: bool,
    quiet: bool,
) -> anyhow::Result<()> {
    let (mut result, records, crits) = finalize(ctx, parts)?;
    if let Some(seq) = sequential {
        super::check::apply_sequential(&mut result, seq);
    }
    let out = staged.path();
    crate::io::write_json(&out.join("check.json"), &result)?;
    write_runs_csv(&out.join("runs.csv"), ctx, &records)?;
    let timing = serde_json::json!({
        "shards": parts.iter().map(|p| serde_json::json!({"shard": p.shard, "timing_s": p.timing_s, "runs": p.records.len()})).collect::<Vec<_>>(),
        "total_s": parts.iter().map(|p| p.timing_s).sum::<f64>(),
    });
    crate::io::write_json(&out.join("timing.json"), &timing)?;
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
    let out = staged.finish()?;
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
