//! `crosswalk experiments`: the reference table (Exp 1–4) regenerated — models × memory
//! off/on × baselines — with a latency table and plots; shardable like `batch`.

use super::common::{shard_arg, shard_out, Common};
use clap::Args;
use crosswalk::error::Result;
use crosswalk::experiments::ExperimentSpec;
use crosswalk::ops::experiments::{self, join_pools, Done, ExperimentsOptions};
use crosswalk::shard::Shard;
use std::path::PathBuf;
use std::time::Instant;

#[derive(Args)]
pub struct ExperimentsArgs {
    /// 10 seeds, short training, 3 seeds per model row (whole episodes; about 10 min with
    /// the local model here).
    #[arg(long)]
    quick: bool,
    /// Models for the llm rows (each a --llm spec); a pool's further servers follow
    /// its spec as bare URLs: openai:m@http://a:8080,http://b:8080,local.
    #[arg(long, value_delimiter = ',', default_value = "local")]
    models: Vec<String>,
    /// Seeds per condition (default 50, or 10 with --quick).
    #[arg(long)]
    seeds: Option<u64>,
    /// Seeds per model condition (default: --seeds, or 3 with --quick).
    #[arg(long)]
    llm_seeds: Option<u64>,
    /// Training steps per baseline (default 200000, or 2000 with --quick).
    #[arg(long)]
    train_steps: Option<u64>,
    /// Stop each LLM episode after N decisions (default: whole episodes).
    #[arg(long)]
    llm_decisions: Option<u32>,
    #[arg(long, default_value_t = 1)]
    concurrency: usize,
    #[arg(long, default_value = "results/experiments")]
    out: PathBuf,
    /// Folder of the trained baselines (default OUT/weights): reused when there,
    /// trained into otherwise. Shards of one grid must share it.
    #[arg(long)]
    weights: Option<PathBuf>,
    /// Run only shard I of N (0-based) into OUT/shard-III-of-NNN (default: from
    /// $SLURM_ARRAY_TASK_ID or $JOB_COMPLETION_INDEX, with $CROSSWALK_SHARDS); merge
    /// with `crosswalk merge`. The weights must exist: train them first with --train-only.
    #[arg(long, value_name = "I/N")]
    shard: Option<String>,
    /// Only train the missing baselines into --weights, then stop (the first job of a
    /// sharded run).
    #[arg(long)]
    train_only: bool,
}

pub fn exec(a: &ExperimentsArgs, common: &Common) -> Result<()> {
    let setup = common.setup()?;
    let shard = shard_arg(a.shard.as_deref())?;
    let spec = ExperimentSpec {
        out: shard_out(&a.out, shard),
        weights: a.weights.clone().unwrap_or_else(|| a.out.join("weights")),
        seeds: (1..=a.seeds.unwrap_or(if a.quick { 10 } else { 50 })).collect(),
        llm_seeds: (1..=a.llm_seeds.or(if a.quick { None } else { a.seeds }).unwrap_or(if a.quick { 3 } else { 50 })).collect(),
        train_steps: a.train_steps.unwrap_or(if a.quick { 2000 } else { 200_000 }),
        llm_decisions: a.llm_decisions,
        concurrency: a.concurrency.max(1),
        shard: shard.unwrap_or(Shard::WHOLE),
    };
    let started = Instant::now();
    let mut say = |m: &str| eprintln!("[{:>6.1} s] {m}", started.elapsed().as_secs_f64());
    let o = ExperimentsOptions { models: join_pools(&a.models), spec, train_only: a.train_only };
    match experiments::run(setup, o, &mut say)? {
        Done::Trained { weights } => println!("baseline weights in {}", weights.display()),
        Done::Tables { out, markdown, seconds } => println!("{markdown}written to {} in {seconds:.0} s", out.display()),
        Done::Shard { label, out, seconds } => println!(
            "shard {label} written to {} in {seconds:.0} s; merge the shards with `crosswalk merge {} --out DIR`",
            out.display(),
            a.out.display()
        ),
    }
    Ok(())
}
