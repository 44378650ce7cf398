//! `crosswalk bench`: SUMO steps/s and µs per decision (`sim`), the model server's
//! latency, tokens and decisions/s (`llm`), the memory bank's query and insert figures
//! (`memory`).

use super::common::{Common, SimEnv};
use super::model::ModelArgs;
use clap::Args;
use crosswalk_base::error::Result;
use crosswalk_ops::bench::{LlmBenchEvent, LlmBenchOptions, MemoryBench};

/// What `bench` measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Target {
    /// SUMO steps/s and µs per decision for the non-LLM work.
    Sim,
    /// The model server's latency and decisions/s with pipelining and concurrency.
    Llm,
    /// Memory-bank insert, query and size figures.
    Memory,
}

#[derive(Args)]
pub struct BenchArgs {
    /// What to measure.
    #[arg(value_enum, default_value_t = Target::Sim)]
    target: Target,
    /// memory: synthetic entries for the large figures.
    #[arg(long, default_value_t = 1_000_000)]
    large: usize,
    /// llm: sequential calls timed for the latency and token figures (an expert episode's
    /// decision steps with the neighbours --memory retrieves; without --memory, from the
    /// 82-entry memory_store/single-crossing.jsonl).
    #[arg(long, default_value_t = 40)]
    calls: usize,
    /// llm: decisions per episode.
    #[arg(long, default_value_t = 8)]
    decisions: u32,
    /// llm: batch concurrencies to time.
    #[arg(long, value_delimiter = ',', default_value = "1,2,4")]
    concurrency: Vec<usize>,
    /// Steps to time on SUMO per placement.
    #[arg(long, default_value_t = 30000)]
    steps: u64,
    /// sim: run the libsumo episodes once more, logging their calls into SUMO in this
    /// folder (the network, each episode's routes, calls.tsv), for scripts/bench-peers to
    /// replay with Python's libsumo and traci.
    #[arg(long, value_name = "DIR")]
    trace: Option<std::path::PathBuf>,
    /// Rounds over the recorded decision samples.
    #[arg(long, default_value_t = 50)]
    rounds: u32,
    #[command(flatten)]
    model: ModelArgs,
    #[command(flatten)]
    pub env: SimEnv,
}

pub fn exec(a: &BenchArgs, common: &Common) -> Result<()> {
    match a.target {
        Target::Llm => llm(a, common),
        Target::Memory => memory(a, common),
        Target::Sim => super::bench_sim::exec(a.steps, a.rounds, a.trace.as_deref(), common),
    }
}

fn llm(a: &BenchArgs, common: &Common) -> Result<()> {
    let o = LlmBenchOptions { model: a.model.options(), calls: a.calls, decisions: a.decisions, concurrency: a.concurrency.clone() };
    let mut paced = super::progress::Paced::default();
    let mut base = None;
    crosswalk_ops::bench::llm(common.setup()?, &o, &mut |e| match e {
        LlmBenchEvent::Server { url, spec, layout, memory, entries } => {
            println!(
                "model server: {url} ({spec}), response cache off; prompt layout {layout}; memory {} ({entries} entries)",
                memory.display()
            )
        }
        LlmBenchEvent::Progress { label, message } if paced.due(message) => eprintln!("bench llm{label}: {message}"),
        LlmBenchEvent::Progress { .. } => {}
        LlmBenchEvent::Figures { prompt_cache, figures: f } => {
            let word = if prompt_cache { "on" } else { "off" };
            println!("{}", f.latency_line(word));
            // The first figures are the base the others' rates are against.
            let suffix = if base.is_some() { format!(", prompt cache {word}") } else { String::new() };
            let base = *base.get_or_insert_with(|| f.base_rate());
            f.rate_lines(&suffix, base).iter().for_each(|l| println!("{l}"));
        }
    })
}

fn memory(a: &BenchArgs, common: &Common) -> Result<()> {
    let MemoryBench { figures: f, small, k } =
        crosswalk_ops::bench::memory(common.setup()?, a.large, &mut |m| eprintln!("bench memory: {m}"))?;
    println!("kNN query, k = {k}: {:.2} µs at {} entries ({})", f.small_query_us, f.small_entries, small.display());
    println!(
        "kNN query, k = {k}: {:.2} µs at {} synthetic entries (index built in {:.2} s)",
        f.large_query_us, f.large_entries, f.large_index_build_s
    );
    println!("durable insert (sled flush + fsync): p50 {:.0} µs, p95 {:.0} µs", f.insert_p50_us, f.insert_p95_us);
    println!(
        "bank of {} entries: written in {:.1} s, {:.2} GB on disk, opened (index rebuilt) in {:.2} s",
        f.large_entries,
        f.large_bank_write_s,
        f.large_bank_bytes as f64 / 1e9,
        f.large_bank_open_s
    );
    println!(
        "live count of that bank: {:.2} s the first time (a scan), then {:.0} µs for a durable store and the count after it, {:.1} µs after reopening",
        f.large_live_first_s, f.large_store_and_count_us, f.large_live_reopened_us
    );
    Ok(())
}
