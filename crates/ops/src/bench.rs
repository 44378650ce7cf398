//! The benchmarks: the model server (latency and token rates, with the prompt cache each
//! way), the memory bank (queries, durable inserts, a large bank), and the simulator (the
//! decision's own work, SUMO steps over TraCI and libsumo).

use super::setup::{PolicyOptions, Setup};
use crosswalk_base::error::{Error, Result};
use crosswalk_batch::bench::{self, DecisionFigure, LlmBench, LlmFigures, MemoryFigures, StepFigure, StepPath, StepRun};
use crosswalk_llm::{LlmClient, LlmParams};
use std::path::{Path, PathBuf};
use std::sync::Arc;

pub struct LlmBenchOptions {
    /// The server, the bank (default: the 82-entry single-crossing bank) and the prompt
    /// layout; the response cache is always off (every call is timed).
    pub model: PolicyOptions,
    pub calls: usize,
    pub decisions: u32,
    /// The concurrencies measured.
    pub concurrency: Vec<usize>,
}

/// What `bench llm` tells, in order.
pub enum LlmBenchEvent<'e> {
    /// The server and the bank the prompts come from.
    Server { url: &'e str, spec: &'e str, layout: &'e str, memory: &'e Path, entries: usize },
    /// A measurement under way (`label` says which).
    Progress { label: &'e str, message: &'e str },
    /// A measurement's figures, with the server's prompt cache on or off.
    Figures { prompt_cache: bool, figures: &'e LlmFigures },
}

/// Measure the model server: its figures with the prompt cache as configured, then, on a
/// llama.cpp server, the other way (at concurrency 2).
pub fn llm(mut setup: Setup, o: &LlmBenchOptions, tell: &mut dyn FnMut(LlmBenchEvent)) -> Result<()> {
    let options = PolicyOptions { no_cache: true, ..o.model.clone() };
    setup.options(&options);
    let prompts = setup.prompts()?;
    let memory_path = options.memory.clone().unwrap_or_else(|| setup.data.join("memory_store/single-crossing.jsonl"));
    let memory = setup.memory(&Some(memory_path.clone()))?;
    let connection = setup.policies(&["llm".to_string()], &options)?.ok_or_else(|| Error::failure("no model server"))?;
    let scenario = setup.catalog.resolve("single-crossing")?;
    let client = &connection.client;
    let entries = memory.as_ref().map_or(0, |m| m.info().entries);
    tell(LlmBenchEvent::Server {
        url: &client.endpoint.url,
        spec: &setup.config.llm.spec,
        layout: &prompts.layout_name,
        memory: &memory_path,
        entries,
    });
    let (net_dir, memory) = (setup.net_dir(), memory.as_deref());
    let (calls, decisions) = (o.calls, o.decisions);
    let run = LlmBench { config: &setup.config, net_dir: &net_dir, prompts: &prompts, scenario: &scenario, memory, calls, decisions };
    let f = bench::llm_figures(&run, client, &o.concurrency, &mut |m| tell(LlmBenchEvent::Progress { label: "", message: m }))?;
    tell(LlmBenchEvent::Figures { prompt_cache: client.params.prompt_cache, figures: &f });
    if client.endpoint.llama_cpp {
        // The same server with the prompt cache the other way: llama.cpp reusing the
        // prompt prefix it still holds, or evaluating every prompt whole.
        let other = !client.params.prompt_cache;
        let label = if other { " (prompt cache)" } else { " (no prompt cache)" };
        let params = LlmParams { prompt_cache: other, ..client.params.clone() };
        let client = Arc::new(LlmClient::new(client.endpoint.clone(), params, None)?);
        let g = bench::llm_figures(&run, &client, &[2], &mut |m| tell(LlmBenchEvent::Progress { label, message: m }))?;
        tell(LlmBenchEvent::Figures { prompt_cache: other, figures: &g });
    }
    Ok(())
}

/// What `bench memory` measured: on the small shipped bank and on a large synthetic one.
pub struct MemoryBench {
    pub figures: MemoryFigures,
    pub small: PathBuf,
    pub k: usize,
}

pub fn memory(setup: Setup, large: usize, progress: &mut dyn FnMut(&str)) -> Result<MemoryBench> {
    let small = setup.data.join("memory_store/turn-back.jsonl");
    let work = tempfile::Builder::new().prefix("crosswalk-bench-").tempdir()?;
    let cfg = &setup.config.memory;
    let figures = bench::memory_figures(cfg, &small, large, work.path(), progress)?;
    Ok(MemoryBench { figures, small, k: cfg.k })
}

/// What `bench sim` tells, in order.
pub enum SimBenchEvent<'e> {
    /// The decision's own work, without a simulator.
    Decision(&'e DecisionFigure),
    /// SUMO steps one way (`pin`: SUMO and the client on one core); `figure` is Err with
    /// why that way cannot run here.
    Steps { path: StepPath, pin: bool, figure: std::result::Result<&'e StepFigure, &'e crosswalk_sim::shim::ShimError> },
    /// The traced libsumo run, in its own run after the figures.
    Trace { figure: &'e StepFigure, dir: &'e Path },
}

pub fn sim(setup: Setup, steps: u64, rounds: u32, trace: Option<&Path>, tell: &mut dyn FnMut(SimBenchEvent)) -> Result<()> {
    let missing = crosswalk_sim::libsumo::missing();
    if let (Some(_), Some(why)) = (trace, &missing) {
        return Err(Error::bad_input(format!("--trace logs the libsumo run, which this crosswalk cannot run: {why}")));
    }
    let three = setup.catalog.resolve("three-pedestrians")?;
    let prompts = setup.prompts()?;
    tell(SimBenchEvent::Decision(&bench::decision_work(&setup.config, &prompts, &three, rounds)));
    let net = setup.net_dir();
    let steps_run = |run: StepRun| bench::sumo_steps(&setup.config, &net, &prompts, &three, run);
    for (pin, path) in [(false, StepPath::Traci), (true, StepPath::Traci), (true, StepPath::Libsumo)] {
        if let (StepPath::Libsumo, Some(why)) = (path, &missing) {
            tell(SimBenchEvent::Steps { path, pin, figure: Err(why) });
            continue;
        }
        let f = steps_run(StepRun { steps, pin, path, trace: None })?;
        tell(SimBenchEvent::Steps { path, pin, figure: Ok(&f) });
    }
    if let Some(dir) = trace {
        // Its own run, so that the logging costs no figure above anything; the same
        // episodes (the expert, the same seeds and steps).
        let f = steps_run(StepRun { steps, pin: true, path: StepPath::Libsumo, trace: Some(dir) })?;
        tell(SimBenchEvent::Trace { figure: &f, dir });
    }
    Ok(())
}
