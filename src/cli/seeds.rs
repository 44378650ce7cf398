//! Which episodes a command runs and where a shard of them writes: `--seed`, `--seeds`,
//! `--seed-range`, and `--shard`.

use clap::Args;
use crosswalk_base::error::Result;
use crosswalk_batch::shard::Shard;
use std::path::{Path, PathBuf};

/// `--seed N`, `--seeds N` or `--seed-range A-B`: the same three on every command that
/// runs episodes. Each command says its default in its own help.
#[derive(Args, Clone, Default)]
#[command(next_help_heading = "Seeds")]
pub struct SeedArgs {
    /// One seed.
    #[arg(long, value_name = "N", conflicts_with_all = ["seeds", "seed_range"])]
    pub seed: Option<u64>,
    /// Seeds 1..=N.
    #[arg(long, value_name = "N", conflicts_with = "seed_range")]
    pub seeds: Option<u64>,
    /// Seeds A..=B, e.g. 1001-1100.
    #[arg(long, value_name = "A-B")]
    pub seed_range: Option<String>,
}

impl SeedArgs {
    /// The seeds given, or None.
    pub fn given(&self) -> Result<Option<Vec<u64>>> {
        Ok(crosswalk_ops::setup::seeds(self.seed, self.seeds, self.seed_range.as_deref())?)
    }

    /// The seeds given, or `default`.
    pub fn or(&self, default: impl FnOnce() -> Vec<u64>) -> Result<Vec<u64>> {
        Ok(self.given()?.unwrap_or_else(default))
    }
}

/// The shard from --shard, or from the cluster engine's environment.
pub fn shard_arg(shard: Option<&str>) -> Result<Option<Shard>> {
    Ok(match shard {
        Some(s) => Some(Shard::parse(s)?),
        None => Shard::from_env(&|k| std::env::var(k).ok())?,
    })
}

/// Where a (possibly sharded) run writes: OUT, or OUT/shard-III-of-NNN.
pub fn shard_out(out: &Path, shard: Option<Shard>) -> PathBuf {
    shard.map_or_else(|| out.to_path_buf(), |s| out.join(s.dir_name()))
}
