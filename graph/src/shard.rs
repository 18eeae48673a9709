//! Splitting an experiment's trials into shards, so that a cluster runs them as separate
//! jobs: shard `I/N` runs the trials at positions `I, I+N, I+2N, ...` of the expanded trial
//! list (after `cases`, `sweep` and `repeats`).
//!
//! Round robin rather than contiguous blocks: trials that cost alike (the same case, the
//! same sweep value) sit next to each other in the list, and dealing them out keeps every
//! shard's work alike. Shards are 0-based, as Slurm's `SLURM_ARRAY_TASK_ID` and Kubernetes'
//! `JOB_COMPLETION_INDEX` are.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

/// One shard of `count`: `index` in `0..count`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum ShardError {
    #[error("shard `{0}`: expected I/N with whole numbers, e.g. `0/4` (the first of four shards)")]
    Syntax(String),
    #[error("shard `{text}`: the number of shards must be at least 1, found {count}")]
    NoShards { text: String, count: usize },
    #[error("shard `{text}`: the index counts from 0 and must be below the number of shards {count}, found {index}")]
    IndexOutOfRange { text: String, index: usize, count: usize },
}

impl Shard {
    /// Every trial in one shard: an unsharded run.
    pub const WHOLE: Shard = Shard { index: 0, count: 1 };

    /// Whether the trial at `position` of the expanded list belongs to this shard.
    pub fn owns(&self, position: usize) -> bool {
        position % self.count == self.index
    }

    /// The shard that runs the trial at `position`.
    pub fn of(position: usize, count: usize) -> usize {
        position % count
    }

    pub fn is_whole(&self) -> bool {
        self.count == 1
    }

    /// The directory a shard's runs go to: `shard-I-of-N` (as `deploy/run-shard.sh` names it).
    pub fn dir_name(&self) -> String {
        format!("shard-{}-of-{}", self.index, self.count)
    }
}

impl FromStr for Shard {
    type Err = ShardError;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        let syntax = || ShardError::Syntax(text.to_string());
        let (i, n) = text.trim().split_once('/').ok_or_else(syntax)?;
        let index: usize = i.trim().parse().map_err(|_| syntax())?;
        let count: usize = n.trim().parse().map_err(|_| syntax())?;
        if count == 0 {
            return Err(ShardError::NoShards { text: text.to_string(), count });
        }
        if index >= count {
            return Err(ShardError::IndexOutOfRange { text: text.to_string(), index, count });
        }
        Ok(Shard { index, count })
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_together_own_every_position_exactly_once() {
        for count in 1..=7 {
            let shards: Vec<Shard> = (0..count).map(|index| Shard { index, count }).collect();
            for position in 0..50 {
                let owners: Vec<usize> = shards.iter().filter(|s| s.owns(position)).map(|s| s.index).collect();
                assert_eq!(owners, [Shard::of(position, count)], "position {position} of {count} shards");
            }
            // Dealt out evenly: shard sizes differ by at most one.
            let sizes: Vec<usize> = shards.iter().map(|s| (0..50).filter(|&p| s.owns(p)).count()).collect();
            assert!(sizes.iter().max().unwrap_or(&0) - sizes.iter().min().unwrap_or(&0) <= 1, "{sizes:?}");
        }
    }

    #[test]
    fn parses_i_of_n_and_names_what_is_wrong() {
        assert_eq!("2/5".parse(), Ok(Shard { index: 2, count: 5 }));
        assert_eq!(" 0 / 1 ".parse(), Ok(Shard::WHOLE));
        assert_eq!("3".parse::<Shard>(), Err(ShardError::Syntax("3".into())));
        assert_eq!("a/4".parse::<Shard>(), Err(ShardError::Syntax("a/4".into())));
        assert_eq!("-1/4".parse::<Shard>(), Err(ShardError::Syntax("-1/4".into())));
        assert_eq!("0/0".parse::<Shard>(), Err(ShardError::NoShards { text: "0/0".into(), count: 0 }));
        let e = "4/4".parse::<Shard>().expect_err("out of range");
        assert_eq!(e, ShardError::IndexOutOfRange { text: "4/4".into(), index: 4, count: 4 });
        assert!(e.to_string().contains("counts from 0"), "{e}");
        assert_eq!(Shard { index: 2, count: 5 }.to_string(), "2/5");
    }
}
