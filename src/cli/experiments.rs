//! `crosswalk experiments`: the reference table (Exp 1–4) regenerated — models × memory
//! off/on × baselines — with a latency table and plots; shardable like `batch`.

use super::common::{Common, SimEnv};
use super::seeds::{shard_arg, shard_out, SeedArgs};
use clap::Args;
use crosswalk_base::error::Result;
use crosswalk_batch::experiments::ExperimentSpec;
use crosswalk_batch::shard::Shard;
use crosswalk_ops::experiments::{self, join_pools, Done, ExperimentsOptions};
use std::path::PathBuf;
use std::time::Instant;

#[derive(Args)]
#[command(after_help = "Seeds: every condition runs the same seeds [default: --seeds 50, or 10 with --quick]; \
the model rows run the first --llm-seeds of them.

Examples:
  crosswalk experiments --quick
  crosswalk experiments --models local,local:gemma3-270m --seeds 50 -j 2
  crosswalk experiments --train-only --out-dir results/exp && crosswalk experiments --shard 0/4 --out-dir results/exp")]
pub struct ExperimentsArgs {
    /// 10 seeds, short training, 1 seed per model row (whole episodes; about 8 min with
    /// the local model here).
    #[arg(long)]
    quick: bool,
    /// Models for the llm rows (each a --llm spec); a pool's further servers follow
    /// its spec as bare URLs: openai:m@http://a:8080,http://b:8080,local.
    #[arg(long, value_delimiter = ',', default_value = "local")]
    models: Vec<String>,
    /// Seeds per model condition: the first N of the seeds [default: all of them, or 1
    /// with --quick].
    #[arg(long, value_name = "N")]
    llm_seeds: Option<u64>,
    /// Training steps per baseline [default: 200000, or 2000 with --quick].
    #[arg(long, value_name = "N")]
    train_steps: Option<u64>,
    /// Stop each LLM episode after N decisions [default: whole episodes].
    #[arg(long, value_name = "N")]
    llm_decisions: Option<u32>,
    /// Episodes at once, each with its own SUMO.
    #[arg(long, short = 'j', value_name = "N", default_value_t = 1, alias = "jobs")]
    concurrency: usize,
    /// The results folder.
    #[arg(long, value_name = "DIR", default_value = "results/experiments", alias = "out")]
    out_dir: PathBuf,
    /// Folder of the trained baselines: reused when there, trained into otherwise.
    /// Shards of one grid must share it [default: DIR/weights].
    #[arg(long, value_name = "DIR")]
    weights: Option<PathBuf>,
    /// No progress lines (errors and results still show).
    #[arg(long, short)]
    quiet: bool,
    /// Run only shard I of N (0-based) into DIR/shard-III-of-NNN; merge with `crosswalk
    /// merge`. The weights must exist: train them first with --train-only [default: from
    /// $SLURM_ARRAY_TASK_ID or $JOB_COMPLETION_INDEX, with $CROSSWALK_SHARDS; else the
    /// whole grid].
    #[arg(long, value_name = "I/N")]
    shard: Option<String>,
    /// Only train the missing baselines into --weights, then stop (the first job of a
    /// sharded run).
    #[arg(long)]
    train_only: bool,
    #[command(flatten)]
    seeds: SeedArgs,
    #[command(flatten)]
    pub env: SimEnv,
}

pub fn exec(a: &ExperimentsArgs, common: &Common) -> Result<()> {
    let setup = common.setup()?;
    let shard = shard_arg(a.shard.as_deref())?;
    let seeds = a.seeds.or(|| (1..=if a.quick { 10 } else { 50 }).collect())?;
    let llm_seeds = a.llm_seeds.map_or(if a.quick { 1 } else { seeds.len() }, |n| n as usize);
    let spec = ExperimentSpec {
        out: shard_out(&a.out_dir, shard),
        weights: a.weights.clone().unwrap_or_else(|| a.out_dir.join("weights")),
        llm_seeds: seeds.iter().copied().take(llm_seeds).collect(),
        seeds,
        train_steps: a.train_steps.unwrap_or(if a.quick { 2000 } else { 200_000 }),
        llm_decisions: a.llm_decisions,
        concurrency: a.concurrency.max(1),
        shard: shard.unwrap_or(Shard::WHOLE),
    };
    let started = Instant::now();
    let quiet = a.quiet;
    let mut say = |m: &str| {
        if !quiet {
            eprintln!("[{:>6.1} s] {m}", started.elapsed().as_secs_f64())
        }
    };
    let o = ExperimentsOptions { models: join_pools(&a.models), spec, train_only: a.train_only };
    match experiments::run(setup, o, &mut say)? {
        Done::Trained { weights } => println!("baseline weights in {}", weights.display()),
        Done::Tables { out, markdown, seconds } => println!("{markdown}written to {} in {seconds:.0} s", out.display()),
        Done::Shard { label, out, seconds } => println!(
            "shard {label} written to {} in {seconds:.0} s; merge the shards with `crosswalk merge {} --out-dir DIR`",
            out.display(),
            a.out_dir.display()
        ),
    }
    Ok(())
}
