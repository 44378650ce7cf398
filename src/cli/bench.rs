//! `crosswalk bench`: SUMO steps/s and µs per decision (`sim`), the model server's
//! latency, tokens and decisions/s (`llm`), the memory bank's query and insert figures
//! (`memory`).

use super::common::{Common, ModelArgs, SimEnv};
use clap::Args;
use crosswalk_base::error::{Error, Result};
use crosswalk_edges::llm::{LlmClient, LlmParams};
use crosswalk_runs::bench::{llm_figures, LlmBench};
use std::sync::Arc;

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
        Target::Sim => sim(a, common),
    }
}

fn llm(a: &BenchArgs, common: &Common) -> Result<()> {
    let (calls, decisions, concurrency) = (a.calls, a.decisions, &a.concurrency);
    let mut setup = common.setup()?;
    let mut args = a.model.clone();
    args.server.no_cache = true;
    setup.options(&args.options());
    let prompts = setup.prompts()?;
    let memory_path = args.memory.clone().unwrap_or_else(|| setup.data.join("memory_store/single-crossing.jsonl"));
    let memory = setup.memory(&Some(memory_path.clone()))?;
    let connection = setup.policies(&["llm".to_string()], &args.options())?.ok_or_else(|| Error::failure("no model server"))?;
    let scenario = setup.catalog.resolve("single-crossing")?;
    let client = &connection.client;
    let entries = memory.as_ref().map_or(0, |m| m.info().entries);
    println!(
        "model server: {} ({}), response cache off; prompt layout {}; memory {} ({entries} entries)",
        client.endpoint.url,
        setup.config.llm.spec,
        prompts.layout_name,
        memory_path.display()
    );
    let (net_dir, memory) = (setup.net_dir(), memory.as_deref());
    let bench = LlmBench { config: &setup.config, net_dir: &net_dir, prompts: &prompts, scenario: &scenario, memory, calls, decisions };
    let figures = |client: &Arc<LlmClient>, concurrency: &[usize], label: &str| {
        let mut paced = super::progress::Paced::default();
        llm_figures(&bench, client, concurrency, &mut |m| {
            if paced.due(m) {
                eprintln!("bench llm{label}: {m}")
            }
        })
    };
    let f = figures(client, concurrency, "")?;
    println!("{}", f.latency_line(if client.params.prompt_cache { "on" } else { "off" }));
    let base = f.base_rate();
    f.rate_lines("", base).iter().for_each(|l| println!("{l}"));
    if client.endpoint.llama_cpp {
        // The same server with the prompt cache the other way: llama.cpp reusing the
        // prompt prefix it still holds, or evaluating every prompt whole.
        let other = !client.params.prompt_cache;
        let (word, label) = if other { ("on", " (prompt cache)") } else { ("off", " (no prompt cache)") };
        let params = LlmParams { prompt_cache: other, ..client.params.clone() };
        let g = figures(&Arc::new(LlmClient::new(client.endpoint.clone(), params, None)?), &[2], label)?;
        println!("{}", g.latency_line(word));
        g.rate_lines(&format!(", prompt cache {word}"), base).iter().for_each(|l| println!("{l}"));
    }
    Ok(())
}

fn memory(a: &BenchArgs, common: &Common) -> Result<()> {
    let large = a.large;
    let setup = common.setup()?;
    let small = setup.data.join("memory_store/turn-back.jsonl");
    let work = tempfile::Builder::new().prefix("crosswalk-bench-").tempdir()?;
    let cfg = &setup.config.memory;
    let f = crosswalk_runs::bench::memory_figures(cfg, &small, large, work.path(), &mut |m| eprintln!("bench memory: {m}"))?;
    println!("kNN query, k = {}: {:.2} µs at {} entries ({})", cfg.k, f.small_query_us, f.small_entries, small.display());
    println!(
        "kNN query, k = {}: {:.2} µs at {} synthetic entries (index built in {:.2} s)",
        cfg.k, f.large_query_us, f.large_entries, f.large_index_build_s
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

fn sim(a: &BenchArgs, common: &Common) -> Result<()> {
    let (steps, rounds) = (a.steps, a.rounds);
    if let (Some(_), Some(why)) = (&a.trace, crosswalk_edges::sim::libsumo::missing()) {
        return Err(Error::bad_input(format!("--trace logs the libsumo run, which this crosswalk cannot run: {why}")));
    }
    let setup = common.setup()?;
    let three = setup.catalog.resolve("three-pedestrians")?;
    let prompts = setup.prompts()?;
    let d = crosswalk_runs::bench::decision_work(&setup.config, &prompts, &three, rounds);
    println!(
        "decision (observe + features + prompt + parse + plan): {:.1} µs per decision over {} decisions",
        d.micros_per_decision, d.decisions
    );
    use crosswalk_runs::bench::{StepPath, StepRun};
    let mut traci_pinned = None;
    for (pin, path) in [(false, StepPath::Traci), (true, StepPath::Traci), (true, StepPath::Libsumo)] {
        let (name, how) = match path {
            StepPath::Traci => ("traci", "one round trip per step"),
            StepPath::Libsumo => ("libsumo", "direct calls, in process"),
        };
        if path != StepPath::Traci {
            if let Some(why) = crosswalk_edges::sim::libsumo::missing() {
                println!("sumo ({name}): not available: {why}");
                continue;
            }
        }
        let f = crosswalk_runs::bench::sumo_steps(
            &setup.config,
            &setup.net_dir(),
            &prompts,
            &three,
            StepRun { steps, pin, path, trace: None },
        )?;
        let ratio = match (path, traci_pinned) {
            (StepPath::Traci, _) => String::new(),
            (_, Some(t)) => format!("; {:.2}x TraCI pinned", f.per_second() / t),
            _ => String::new(),
        };
        if path == StepPath::Traci && pin {
            traci_pinned = Some(f.per_second());
        }
        println!(
            "sumo ({name}): {:.0} steps/s (ego + 3 pedestrians, {how}, state read every step; {} steps over {} episodes; {}{ratio})",
            f.per_second(),
            f.steps,
            f.episodes,
            f.placement
        );
    }
    if let Some(dir) = &a.trace {
        // Its own run, so that the logging costs no figure above anything; the same
        // episodes (the expert, the same seeds and steps).
        let f = crosswalk_runs::bench::sumo_steps(
            &setup.config,
            &setup.net_dir(),
            &prompts,
            &three,
            StepRun { steps, pin: true, path: StepPath::Libsumo, trace: Some(dir) },
        )?;
        println!(
            "trace of the libsumo run ({} steps over {} episodes) in {}: replay it with scripts/bench-peers {}",
            f.steps,
            f.episodes,
            dir.display(),
            dir.display()
        );
    }
    Ok(())
}
