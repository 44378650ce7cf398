//! Merging the shards of a grid (a batch's or the experiments') back into one result, or
//! checking whether they merge.

use crosswalk_base::error::{Error, Result};
use crosswalk_batch::shard::{self, ShardDir};
use std::path::{Path, PathBuf};

/// What a merge wrote.
pub enum MergeDone {
    Experiments {
        markdown: String,
        shards: usize,
        episodes: usize,
        out: PathBuf,
    },
    /// `summary` is summary.md's text.
    Batch {
        merged: shard::Merged,
        summary: String,
        shards: usize,
        results: PathBuf,
    },
}

/// The shards in these folders; a folder that is not there is a usage error.
pub fn shards(dirs: &[PathBuf]) -> Result<Vec<ShardDir>> {
    if let Some(d) = dirs.iter().find(|d| !d.is_dir()) {
        return Err(Error::bad_input(format!("{}: no such folder", d.display())));
    }
    Ok(shard::collect(dirs)?)
}

/// Whether the shards merge: Err says why not (a run that did not complete).
pub fn check(shards: Vec<ShardDir>) -> Result<Vec<ShardDir>> {
    Ok(shard::check(shards)?)
}

pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<MergeDone> {
    let shards = check(shards(dirs)?)?;
    if shards[0].manifest.kind == "experiments" {
        let markdown = crosswalk_batch::experiments::merge(&shards, out)?;
        return Ok(MergeDone::Experiments {
            markdown,
            shards: shards.len(),
            episodes: shards[0].manifest.grid_jobs,
            out: out.to_path_buf(),
        });
    }
    let merged = shard::merge_batch(&shards, out)?;
    let summary = crosswalk_batch::report::summary_markdown(&merged.conditions);
    Ok(MergeDone::Batch { merged, summary, shards: shards.len(), results: out.join("results.json") })
}
