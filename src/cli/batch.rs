//! `crosswalk batch`: scenarios × policies × seeds, with results.json, episodes.csv and
//! summary.md (one shard of the grid with --shard).

use super::common::{shard_arg, shard_out, Common, PolicyArgs};
use super::progress::Episodes;
use clap::Args;
use crosswalk::batch::seeds;
use crosswalk::error::{Error, Result};
use crosswalk::ops::batch::{self, BatchEvent, BatchOptions};
use crosswalk::shard::Shard;
use std::path::PathBuf;

#[derive(Args)]
pub struct BatchArgs {
    /// Comma-separated scenario names or TOML paths.
    #[arg(long, value_delimiter = ',', default_value = "single-crossing")]
    scenario: Vec<String>,
    /// Seeds 1..=N (default 50).
    #[arg(long)]
    seeds: Option<u64>,
    /// Seeds A..=B, e.g. 1001-1100.
    #[arg(long)]
    seed_range: Option<String>,
    /// Comma-separated policies: expert; ego-only drivers (constant, constant:ACTION,
    /// plan:PREFIX/CYCLE with actions as digits 0-4, hold:SPEED, random:SEED); knn (the
    /// majority of the --memory neighbours), llm, replay:SESSION.jsonl, dqn:FILE,
    /// dueling:FILE, rpf:FILE
    #[arg(long, value_delimiter = ',', default_value = "expert")]
    policy: Vec<String>,
    #[command(flatten)]
    policy_args: PolicyArgs,
    /// Episodes at once, each with its own SUMO (sharing the model server's slots).
    #[arg(long, default_value_t = 1)]
    concurrency: usize,
    /// The results folder. A batch owns what it writes there: run again into it, it first
    /// removes its old results.json, episodes.csv, summary.md, rows.jsonl and sessions/
    /// (the response cache in cache/ stays).
    #[arg(long, default_value = "results")]
    out: PathBuf,
    /// Do not write a session file per episode.
    #[arg(long)]
    no_sessions: bool,
    /// Run only shard I of N (0-based) of the grid, into OUT/shard-III-of-NNN; merge the
    /// shards with `crosswalk merge`. Default: from $SLURM_ARRAY_TASK_ID or
    /// $JOB_COMPLETION_INDEX, with the count from $CROSSWALK_SHARDS or
    /// $SLURM_ARRAY_TASK_COUNT.
    #[arg(long, value_name = "I/N")]
    shard: Option<String>,
    /// No progress lines (errors and results still show).
    #[arg(long, short)]
    quiet: bool,
    /// Exit 0 even when episodes ended in an error (a simulator or policy failure). By
    /// default the batch then exits 1, once its results are written; errored episodes
    /// count as not successful in every rate, and the summary's `errors` column says how
    /// many.
    #[arg(long)]
    allow_errors: bool,
}

pub fn exec(a: &BatchArgs, common: &Common) -> Result<()> {
    let setup = common.setup()?;
    let shard = shard_arg(a.shard.as_deref())?;
    let o = BatchOptions {
        scenarios: a.scenario.clone(),
        policies: a.policy.clone(),
        seeds: seeds(a.seeds, a.seed_range.as_deref())?,
        policy: a.policy_args.options(),
        memory: a.policy_args.memory.clone(),
        concurrency: a.concurrency,
        out: shard_out(&a.out, shard),
        sessions: !a.no_sessions,
        shard: shard.unwrap_or(Shard::WHOLE),
    };
    let template = "{pos}/{len} episodes  {elapsed} elapsed, ETA {eta}  {msg}";
    let mut progress = Episodes::new("batch", batch::shard_episodes(&o) as u64, template, a.quiet);
    let done = batch::run(setup, &o, &mut |e| match e {
        BatchEvent::Shard { label, episodes, grid } => {
            progress.note(format!("shard {label} of the grid: {episodes} of {grid} episodes, into {}", o.out.display()))
        }
        BatchEvent::Row(row) => progress.row(row, format!("{} {} seed {}: {}", row.scenario, row.policy, row.seed, row.outcome.label())),
    });
    progress.finish();
    report(done?, a.allow_errors)
}

/// The results on stdout; what the run was on stderr; errored episodes fail the command
/// unless they are allowed.
fn report(done: crosswalk::ops::batch::BatchDone, allow_errors: bool) -> Result<()> {
    print!("{}", done.summary);
    eprintln!("{} episodes in {:.1} s ({}); results in {}", done.episodes, done.seconds, done.simulator, done.results.display());
    if done.errors > 0 && !allow_errors {
        return Err(Error::failure(format!(
            "{} episode(s) ended in an error (counted as not successful); see episodes.csv, or give --allow-errors to exit 0",
            done.errors
        )));
    }
    if done.errors > 0 {
        eprintln!("{} episode(s) ended in an error; see episodes.csv", done.errors);
    }
    Ok(())
}
