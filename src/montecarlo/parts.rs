//! The shard-part protocol every sharded command shares: the part kinds and their `format`
//! tags, the part file names, the shard-order check (exactly one split `0/n .. n-1/n`, no
//! duplicate, none missing), the expansion of folders into their parts, and the experiment a
//! part came from.
use crate::config::Experiment;
use crate::montecarlo::check::Shard;
use crate::montecarlo::{McError, McResult};
use std::path::Path;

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
            PartKind::Fragility => super::fragility::PART_FORMAT,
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
pub fn part_kind(name: &str, text: &str) -> Result<PartKind, McError> {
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
        .map_err(|e| McError::Input(format!("{name}: not a partial result: {e}")))?;
    let Some(f) = tag.format else {
        return Err(McError::Input(format!(
            "{name}: not a partial result (no `format` field; parts are written by --shard i/n)"
        )));
    };
    PartKind::of(&f).ok_or_else(|| {
        McError::Input(format!(
            "{name}: unknown part format {f:?} (known: {})",
            known()
        ))
    })
}

/// A shard's partial result as `mmi merge` reads it: the one protocol of every sharded command
/// (check, compare, sweep, sensitivity, fragility). [`read_parts`] is its one validator.
pub trait ShardPart: serde::de::DeserializeOwned {
    /// What the part is of, in messages: "not a {WHAT} part".
    const WHAT: &'static str;
    /// What one complete set of parts makes, in messages: "a different {BATCH} than ...".
    const BATCH: &'static str;
    /// The `format` tag this version writes and reads.
    const FORMAT: &'static str;
    /// The part's `format` field.
    fn format(&self) -> &str;
    /// The experiment's name.
    fn experiment(&self) -> &str;
    /// The experiment's hash: parts of different experiments are refused.
    fn hash(&self) -> &str;
    /// Which shard of which split.
    fn shard(&self) -> Shard;
    /// What else must agree between the parts of one batch, as `(field, value shown)`.
    fn identity(&self) -> Vec<(&'static str, String)>;
}

/// The accessors of [`ShardPart`] for a part that holds `format`, `experiment`, `hash` and
/// `shard` as fields of its own (every kind but the sweep's, which nests them in its result).
macro_rules! part_fields {
    () => {
        fn format(&self) -> &str {
            &self.format
        }
        fn experiment(&self) -> &str {
            &self.experiment
        }
        fn hash(&self) -> &str {
            &self.hash
        }
        fn shard(&self) -> $crate::montecarlo::shard::Shard {
            self.shard
        }
    };
}
pub(crate) use part_fields;

/// Read the parts of one batch (`(file name, JSON text)` pairs): each must parse as `P` and
/// carry `P::FORMAT`, all must come from one experiment (hash) and one batch
/// ([`ShardPart::identity`]), and together make exactly one split `0/n .. n-1/n`
/// ([`shard_order`]). Every refusal names the file. Returns the parts in shard order.
pub fn read_parts<P: ShardPart>(texts: &[(String, String)]) -> Result<Vec<(String, P)>, McError> {
    let mut parts: Vec<(String, P)> = Vec::with_capacity(texts.len());
    for (name, text) in texts {
        let p: P = serde_json::from_str(text)
            .map_err(|e| McError::Input(format!("{name}: not a {} part: {e}", P::WHAT)))?;
        if p.format() != P::FORMAT {
            return Err(McError::Input(format!(
                "{name}: not a {} part (format {:?}, expected {:?})",
                P::WHAT,
                p.format(),
                P::FORMAT
            )));
        }
        if let Some((name0, p0)) = parts.first() {
            if p.hash() != p0.hash() {
                return Err(McError::Input(format!(
                    "{name}: from a different experiment (hash {} of {:?}) than {name0} (hash {} of {:?})",
                    short(p.hash()),
                    p.experiment(),
                    short(p0.hash()),
                    p0.experiment()
                )));
            }
            let (a, b) = (p0.identity(), p.identity());
            if let Some(((field, x), (_, y))) = a.iter().zip(&b).find(|(x, y)| x != y) {
                return Err(McError::Input(format!(
                    "{name}: a different {} than {name0} ({field} {y} vs {x})",
                    P::BATCH
                )));
            }
        }
        parts.push((name.clone(), p));
    }
    let shards: Vec<(String, Shard)> = parts.iter().map(|(n, p)| (n.clone(), p.shard())).collect();
    let order = shard_order(&shards)?;
    let mut slots: Vec<Option<(String, P)>> = parts.into_iter().map(Some).collect();
    Ok(order.into_iter().filter_map(|i| slots[i].take()).collect())
}

fn short(h: &str) -> &str {
    &h[..12.min(h.len())]
}

/// The order (by shard index) of parts that must form exactly one split `0/n .. n-1/n`:
/// refuses a part of another split, a duplicated and a missing shard, naming them. For any
/// kind of part.
pub fn shard_order(parts: &[(String, Shard)]) -> Result<Vec<usize>, McError> {
    let Some((name0, s0)) = parts.first() else {
        return Err(McError::Input("no parts given".into()));
    };
    let n = s0.count;
    let mut seen: Vec<Option<usize>> = vec![None; n];
    for (k, (name, s)) in parts.iter().enumerate() {
        if s.count != n || s.index >= n {
            return Err(McError::Input(format!(
                "{name}: shard {}/{} does not belong to the split into {n} of {name0}",
                s.index, s.count
            )));
        }
        if let Some(prev) = seen[s.index] {
            return Err(McError::Input(format!(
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
        return Err(McError::Input(format!(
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
pub fn expand_parts(args: &[std::path::PathBuf]) -> Result<Vec<std::path::PathBuf>, McError> {
    let mut out = Vec::new();
    for p in args {
        if !p.is_dir() {
            out.push(p.clone());
            continue;
        }
        let entries = std::fs::read_dir(p)
            .map_err(|e| McError::Input(format!("{}: cannot read the folder: {e}", p.display())))?;
        let mut found: Vec<std::path::PathBuf> = entries
            .filter_map(|e| e.ok())
            .filter(|e| e.file_type().is_ok_and(|t| t.is_file()))
            .filter(|e| is_part_name(&e.file_name().to_string_lossy()))
            .map(|e| e.path())
            .collect();
        if found.is_empty() {
            return Err(McError::Input(format!(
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

/// The experiment file a part came from: `experiment.toml` beside it, or
/// `experiments/NAME.toml`, whichever has the part's hash.
pub fn find_experiment(
    part_path: &Path,
    experiment: &str,
    hash: &str,
) -> McResult<std::path::PathBuf> {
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
    Err(McError::Input(format!(
        "cannot find the experiment of {} (hash {}): put it as experiment.toml beside the parts or as experiments/{}.toml",
        part_path.display(),
        &hash[..12.min(hash.len())],
        experiment
    )))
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
            e.to_string().contains("given twice") && e.to_string().contains("part-1-of-2"),
            "{}",
            e.to_string()
        );
    }

    #[test]
    fn a_missing_shard_is_named() {
        let e = shard_order(&parts(&[(0, 3), (2, 3)])).unwrap_err();
        assert!(
            e.to_string().contains("missing shard(s) 1/3"),
            "{}",
            e.to_string()
        );
    }

    #[test]
    fn a_foreign_split_is_refused() {
        let e = shard_order(&parts(&[(0, 2), (1, 3)])).unwrap_err();
        assert!(e.to_string().contains("part-1-of-3"), "{}", e.to_string());
        assert!(
            shard_order(&parts(&[(0, 2), (2, 2)])).is_err(),
            "index beyond the count"
        );
        assert!(shard_order(&[]).is_err());
    }
}
