//! `crosswalk merge`: the shards of a grid combined into what one unsharded run writes.

use super::common::Common;
use clap::Args;
use crosswalk::error::{Error, Result};
use crosswalk::report;
use std::path::PathBuf;

#[derive(Args)]
pub struct MergeArgs {
    /// Shard folders, or the --out folder of a sharded run (its shard-* folders).
    #[arg(required = true)]
    dirs: Vec<PathBuf>,
    /// Where the merged results go (required unless --check).
    #[arg(long, required_unless_present = "check")]
    out: Option<PathBuf>,
    /// Only report each shard's state (finished, unfinished, missing) and whether the
    /// set can be merged; write nothing.
    #[arg(long)]
    check: bool,
}

pub fn exec(a: &MergeArgs, _: &Common) -> Result<()> {
    // A folder named that is not there is a usage error (2); shards that cannot be merged
    // are a run that did not complete (1).
    if let Some(d) = a.dirs.iter().find(|d| !d.is_dir()) {
        return Err(Error::bad_input(format!("{}: no such folder", d.display())));
    }
    let shards = crosswalk::shard::collect(&a.dirs)?;
    if a.check {
        for s in &shards {
            let m = &s.manifest;
            let state = if m.finished { "finished" } else { "not finished (running, killed or failed)" };
            println!("shard {:>7}  {:<8} {:>6} episodes  {state}  {}", m.shard.label(), m.kind, m.jobs, s.dir.display());
        }
        crosswalk::shard::check(shards)?;
        println!("ready to merge");
        return Ok(());
    }
    let out = a.out.as_deref().ok_or_else(|| Error::bad_input("give --out DIR"))?;
    let shards = crosswalk::shard::check(shards)?;
    if shards[0].manifest.kind == "experiments" {
        let md = crosswalk::experiments::merge(&shards, out)?;
        print!("{md}");
        println!("merged {} shards ({} episodes) into {}", shards.len(), shards[0].manifest.grid_jobs, out.display());
        return Ok(());
    }
    let m = crosswalk::shard::merge_batch(&shards, out)?;
    print!("{}", report::summary_markdown(&m.conditions));
    println!(
        "merged {} shards ({} episodes, {} session files, {} cached answers) into {}",
        shards.len(),
        m.episodes,
        m.sessions,
        m.cached,
        out.join("results.json").display()
    );
    Ok(())
}
