//! `crosswalk merge`: the shards of a grid combined into what one unsharded run writes.

use clap::Args;
use crosswalk_base::error::{Error, Result};
use crosswalk_batch::shard::ShardDir;
use crosswalk_ops::merge::{self, MergeDone};
use std::path::PathBuf;

#[derive(Args)]
#[command(after_help = "Exit status: 0 merged (or, with --check, ready to merge); 1 the shards cannot be merged \
(one unfinished, missing or from another grid); 2 bad input.

Examples:
  crosswalk merge results/grid --out-dir results/merged
  crosswalk merge --check results/grid
  crosswalk merge --check --json results/grid | jq .ready")]
pub struct MergeArgs {
    /// Shard folders, or the --out-dir folder of a sharded run (its shard-* folders).
    #[arg(required = true)]
    dirs: Vec<PathBuf>,
    /// Where the merged results go (required unless --check).
    #[arg(long, value_name = "DIR", required_unless_present = "check", alias = "out")]
    out_dir: Option<PathBuf>,
    /// Only report each shard's state (finished, unfinished, missing) and whether the
    /// set can be merged; write nothing.
    #[arg(long)]
    check: bool,
    /// With --check: the report as one JSON object (shards, ready, problem).
    #[arg(long, requires = "check")]
    json: bool,
}

pub fn exec(a: &MergeArgs) -> Result<()> {
    // A folder named that is not there is a usage error (2); shards that cannot be merged
    // are a run that did not complete (1).
    if a.check {
        return check(merge::shards(&a.dirs)?, a.json);
    }
    let out = a.out_dir.as_deref().ok_or_else(|| Error::bad_input("give --out-dir DIR"))?;
    match merge::merge(&a.dirs, out)? {
        MergeDone::Experiments { markdown, shards, episodes, out } => {
            print!("{markdown}");
            println!("merged {shards} shards ({episodes} episodes) into {}", out.display());
        }
        MergeDone::Batch { merged: m, summary, shards, results } => {
            print!("{summary}");
            println!(
                "merged {shards} shards ({} episodes, {} session files, {} cached answers) into {}",
                m.episodes,
                m.sessions,
                m.cached,
                results.display()
            );
        }
    }
    Ok(())
}

/// Each shard's state, and whether the set merges: lines, or one JSON object.
fn check(shards: Vec<ShardDir>, json: bool) -> Result<()> {
    let listed: Vec<serde_json::Value> = shards
        .iter()
        .map(|s| {
            let m = &s.manifest;
            serde_json::json!({ "shard": m.shard.label(), "kind": m.kind, "episodes": m.jobs, "finished": m.finished, "dir": s.dir.display().to_string() })
        })
        .collect();
    if !json {
        for s in &shards {
            let m = &s.manifest;
            let state = if m.finished { "finished" } else { "not finished (running, killed or failed)" };
            println!("shard {:>7}  {:<8} {:>6} episodes  {state}  {}", m.shard.label(), m.kind, m.jobs, s.dir.display());
        }
    }
    let verdict = merge::check(shards);
    if json {
        let problem = verdict.as_ref().err().map(|e| e.to_string());
        println!("{}", serde_json::json!({ "shards": listed, "ready": verdict.is_ok(), "problem": problem }));
    }
    verdict?;
    if !json {
        println!("ready to merge");
    }
    Ok(())
}
