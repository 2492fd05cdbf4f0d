//! A shard `i/n` of a batch: the run (or point, or simulation) range it covers and its
//! `--shard i/n` syntax.
use serde::{Deserialize, Serialize};

/// A shard `i` of `n` (numbered from 0, like Slurm's array indices).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// Index, from 0.
    pub index: usize,
    /// Count.
    pub count: usize,
}

impl Shard {
    /// The whole batch.
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    /// Parse `i/n`.
    pub fn parse(s: &str) -> Result<Self, String> {
        let (a, b) = s
            .split_once('/')
            .ok_or_else(|| format!("--shard {s:?}: expected i/n, e.g. 0/4"))?;
        let index: usize = a
            .trim()
            .parse()
            .map_err(|_| format!("--shard {s:?}: {a:?} is not an index"))?;
        let count: usize = b
            .trim()
            .parse()
            .map_err(|_| format!("--shard {s:?}: {b:?} is not a count"))?;
        if count == 0 || index >= count {
            return Err(format!(
                "--shard {s:?}: need 0 <= i < n (shards are numbered from 0)"
            ));
        }
        Ok(Self { index, count })
    }

    /// The run indices of this shard: a contiguous block.
    pub fn range(&self, runs: usize) -> std::ops::Range<usize> {
        (self.index * runs / self.count)..((self.index + 1) * runs / self.count)
    }
}
