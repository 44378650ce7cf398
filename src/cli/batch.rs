//! `crosswalk batch`: scenarios × policies × seeds, with results.json, episodes.csv and
//! summary.md (one shard of the grid with --shard).

use super::common::{Common, SimEnv};
use super::model::PolicyArgs;
use super::progress::Progress;
use super::seeds::{shard_arg, shard_out, SeedArgs};
use clap::Args;
use crosswalk_base::error::{Error, Result};
use crosswalk_batch::shard::Shard;
use crosswalk_ops::batch::{self, BatchEvent, BatchOptions};
use std::path::PathBuf;

#[derive(Args)]
#[command(after_help = "Seeds: every condition runs the same seeds [default: --seeds 50; for replay:, the sessions'].

Exit status: 0 when every episode ran (collisions and timeouts are results); 1 when an \
episode ended in an error (unless --allow-errors) or the model server was lost; 2 for bad input.

Examples:
  crosswalk batch --scenario single-crossing,turn-back --seeds 20 --policy expert,knn --memory memory_store/scenes.jsonl -j 2
  crosswalk batch --policy llm --llm local --seed-range 1001-1050 --out-dir results/llm
  nohup crosswalk batch --seeds 50 --policy expert > batch.md 2> batch.log &")]
pub struct BatchArgs {
    /// Comma-separated scenario names or TOML paths [default: single-crossing; for
    /// replay:, the sessions'].
    #[arg(long, value_delimiter = ',')]
    scenario: Vec<String>,
    /// Comma-separated policies: expert; ego-only drivers (constant, constant:ACTION,
    /// plan:PREFIX/CYCLE with actions as digits 0-4, hold:SPEED, random:SEED); knn (the
    /// speed the --memory neighbours want), knn-majority (their majority action), llm, replay:SESSION.jsonl, dqn:FILE,
    /// dueling:FILE, rpf:FILE
    #[arg(long, value_delimiter = ',', default_value = "expert")]
    policy: Vec<String>,
    /// Episodes at once, each with its own SUMO (sharing the model server's slots).
    #[arg(long, short = 'j', value_name = "N", default_value_t = 1, alias = "jobs")]
    concurrency: usize,
    /// The results folder. A batch owns what it writes there: run again into it, it first
    /// removes its old results.json, episodes.csv, summary.md, rows.jsonl and sessions/
    /// (the response cache in cache/ stays).
    #[arg(long, value_name = "DIR", default_value = "results", alias = "out")]
    out_dir: PathBuf,
    /// Do not write a session file per episode.
    #[arg(long)]
    no_sessions: bool,
    /// Run only shard I of N (0-based) of the grid, into DIR/shard-III-of-NNN; merge the
    /// shards with `crosswalk merge` [default: from $SLURM_ARRAY_TASK_ID or
    /// $JOB_COMPLETION_INDEX, with the count from $CROSSWALK_SHARDS or
    /// $SLURM_ARRAY_TASK_COUNT; else the whole grid].
    #[arg(long, value_name = "I/N")]
    shard: Option<String>,
    /// No progress lines (errors and results still show).
    #[arg(long, short)]
    quiet: bool,
    /// Exit 0 even when episodes ended in an error (a simulator or policy failure).
    /// Without it the batch then exits 1, once its results are written; errored episodes
    /// count as not successful in every rate, and the summary's `errors` column says how
    /// many.
    #[arg(long)]
    allow_errors: bool,
    #[command(flatten)]
    seeds: SeedArgs,
    #[command(flatten)]
    policy_args: PolicyArgs,
    #[command(flatten)]
    pub env: SimEnv,
}

pub fn exec(a: &BatchArgs, common: &Common) -> Result<()> {
    let setup = common.setup()?;
    let shard = shard_arg(a.shard.as_deref())?;
    let given = (!a.scenario.is_empty()).then(|| a.scenario.clone());
    let default = (vec!["single-crossing".to_string()], (1..=50).collect());
    let (scenarios, seeds) = setup.episodes(&a.policy, given, a.seeds.given()?, default)?;
    let o = BatchOptions {
        scenarios,
        policies: a.policy.clone(),
        seeds,
        policy: a.policy_args.options(),
        memory: a.policy_args.model.memory.clone(),
        concurrency: a.concurrency,
        out: shard_out(&a.out_dir, shard),
        sessions: !a.no_sessions,
        shard: shard.unwrap_or(Shard::WHOLE),
    };
    let template = "{pos}/{len} episodes  {elapsed} elapsed, ETA {eta}  {msg}";
    let mut progress = Progress::new("batch", "episodes", batch::shard_episodes(&o) as u64, template, a.quiet);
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
fn report(done: crosswalk_ops::batch::BatchDone, allow_errors: bool) -> Result<()> {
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
