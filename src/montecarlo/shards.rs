//! The set of shards a merge is given: every shard of one split exactly once.
use super::check::Shard;
use crate::cli::InputError;

/// Check that `parts` (a name for the messages, and the shard) are every shard of one split
/// exactly once, and return their positions in shard order. Names the offending parts: a
/// shard of another split, a shard given twice, the missing shards.
pub fn order<'a>(parts: impl IntoIterator<Item = (&'a str, Shard)>) -> anyhow::Result<Vec<usize>> {
    let parts: Vec<(&str, Shard)> = parts.into_iter().collect();
    let Some(&(name0, s0)) = parts.first() else {
        return Err(InputError("no parts given".into()).into());
    };
    let n = s0.count;
    let mut seen: Vec<Option<(usize, &str)>> = vec![None; n];
    for (pos, &(name, s)) in parts.iter().enumerate() {
        if s.count != n || s.index >= n {
            return Err(InputError(format!(
                "{name}: shard {}/{} does not belong to the split into {n} of {name0}",
                s.index, s.count
            ))
            .into());
        }
        if let Some((_, prev)) = seen[s.index] {
            return Err(InputError(format!(
                "shard {}/{n} given twice: {prev} and {name}",
                s.index
            ))
            .into());
        }
        seen[s.index] = Some((pos, name));
    }
    let missing: Vec<String> = seen
        .iter()
        .enumerate()
        .filter(|(_, s)| s.is_none())
        .map(|(i, _)| format!("{i}/{n}"))
        .collect();
    if !missing.is_empty() {
        return Err(InputError(format!("missing shard(s) {}", missing.join(", "))).into());
    }
    Ok(seen.into_iter().flatten().map(|(pos, _)| pos).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn s(index: usize, count: usize) -> Shard {
        Shard { index, count }
    }

    #[test]
    fn orders_and_refuses() {
        let ok = order([("a", s(2, 3)), ("b", s(0, 3)), ("c", s(1, 3))]).unwrap();
        assert_eq!(ok, vec![1, 2, 0]);
        let e = order([("a", s(0, 3)), ("b", s(2, 3))])
            .unwrap_err()
            .to_string();
        assert!(e.contains("missing shard(s) 1/3"), "{e}");
        let e = order([("a", s(0, 2)), ("b", s(0, 2))])
            .unwrap_err()
            .to_string();
        assert!(e.contains("given twice: a and b"), "{e}");
        let e = order([("a", s(0, 2)), ("b", s(1, 3))])
            .unwrap_err()
            .to_string();
        assert!(e.contains("b: shard 1/3"), "{e}");
    }
}
