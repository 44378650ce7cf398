//! Benchmarks that print figures: SUMO steps per second through the real step path, and
//! the non-LLM work of one decision (observe + features + prompt + parse + plan).

use crosswalk_base::observe::{observe, ObserveInput};
use crosswalk_base::parser::parse;
use crosswalk_base::process::unpin_current_thread;
use crosswalk_base::prompt::PromptSet;
use crosswalk_base::world::{Ego, Pedestrian, Vehicle};
use crosswalk_decision::config::Config;
use crosswalk_decision::decide::{Answered, DecisionStep};
use crosswalk_decision::episode::{drive_episode, Crossings, Drive, Episode, EpisodeError, Flow, Hook, RunContext};
use crosswalk_decision::policy::Expert;
use crosswalk_decision::session::{NullRecorder, Recorder};
use crosswalk_sim::scenario::Scenario;
use crosswalk_sim::{FreeSim, SimError, Simulator, SumoSim};
use std::cell::Cell;
use std::ops::ControlFlow;
use std::path::Path;
use std::time::Instant;

#[derive(Debug, Clone)]
pub struct StepFigure {
    pub steps: u64,
    pub seconds: f64,
    pub episodes: u64,
    pub placement: String,
}

impl StepFigure {
    pub fn per_second(&self) -> f64 {
        self.steps as f64 / self.seconds
    }
}

/// How the benchmark's steps reach SUMO.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StepPath {
    /// A sumo process, one TraCI round trip per step.
    Traci,
    /// SUMO's library in this process, direct calls.
    Libsumo,
}

/// A run of the steps benchmark.
#[derive(Debug, Clone, Copy)]
pub struct StepRun<'a> {
    /// Steps to time.
    pub steps: u64,
    /// SUMO and the client on one core (`[sumo] pin_same_core`).
    pub pin: bool,
    pub path: StepPath,
    /// Log the calls into SUMO's library in this folder (`StepPath::Libsumo` only), for a
    /// peer to replay (`LibsumoSim::trace_into`).
    pub trace: Option<&'a Path>,
}

/// Steps/s of whole episodes (ego, the scenario's pedestrians, state read every step) on
/// real SUMO — one TraCI round trip per step, or direct calls into libsumo — driven by the
/// expert. Only the steps are timed: not `load`, not the decisions (those are
/// `decision_work`).
pub fn sumo_steps(config: &Config, net_dir: &Path, prompts: &PromptSet, scenario: &Scenario, run: StepRun) -> Result<StepFigure, SimError> {
    let StepRun { steps, pin, path, trace } = run;
    let mut cfg = whole_episodes(config);
    cfg.sumo.pin_same_core = pin;
    cfg.sumo.backend =
        if path == StepPath::Traci { crosswalk_decision::config::Backend::Traci } else { crosswalk_decision::config::Backend::Libsumo };
    if !pin {
        unpin_current_thread();
    }
    let mut sim: Box<dyn Simulator> = match path {
        StepPath::Libsumo => {
            let mut sim = crosswalk_sim::LibsumoSim::launch(&cfg.sim(), net_dir)?;
            if let Some(dir) = trace {
                sim.trace_into(dir)?;
            }
            Box::new(sim)
        }
        StepPath::Traci => Box::new(SumoSim::launch(&cfg.sim(), net_dir, false)?),
    };
    let ctx = RunContext { config: &cfg, prompts, scenario, memory: None };
    let (done, secs) = (Cell::new(0u64), Cell::new(0.0));
    let mut episodes = 0;
    while done.get() < steps {
        let mut timed = Timed { inner: sim.as_mut(), steps: &done, seconds: &secs };
        let mut hook = StopAfter { steps: &done, limit: steps };
        let how = Drive { crossings: Crossings::Live, pipelined: Some(false), ..Drive::new(&mut hook) };
        drive_episode(&ctx, episodes + 1, &mut timed, &mut Expert::default(), &mut NullRecorder, how).map_err(sim_error)?;
        episodes += 1;
    }
    Ok(StepFigure { steps: done.get(), seconds: secs.get(), episodes, placement: sim.describe() })
}

/// A simulator whose steps are counted and timed.
struct Timed<'s> {
    inner: &'s mut dyn Simulator,
    steps: &'s Cell<u64>,
    seconds: &'s Cell<f64>,
}

impl Simulator for Timed<'_> {
    fn road(&self) -> &crosswalk_base::world::Road {
        self.inner.road()
    }
    fn describe(&self) -> String {
        self.inner.describe()
    }
    fn start_episode(&mut self, start: &crosswalk_sim::EpisodeStart) -> Result<(), SimError> {
        self.inner.start_episode(start)
    }
    fn step(&mut self, ego: &Ego, pedestrians: &[Pedestrian]) -> Result<crosswalk_sim::StepReport, SimError> {
        let t = Instant::now();
        let report = self.inner.step(ego, pedestrians);
        self.seconds.set(self.seconds.get() + t.elapsed().as_secs_f64());
        self.steps.set(self.steps.get() + 1);
        report
    }
}

/// Ends the episode once `steps` has reached `limit`.
struct StopAfter<'s> {
    steps: &'s Cell<u64>,
    limit: u64,
}

impl Hook for StopAfter<'_> {
    fn stepped(&mut self, _ep: &Episode) -> ControlFlow<()> {
        if self.steps.get() >= self.limit {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    }
}

/// The simulator's failure of an episode driven by the expert (which cannot fail itself).
fn sim_error(e: EpisodeError) -> SimError {
    match e {
        EpisodeError::Sim(e) => e,
        other => SimError::Command { context: "benchmark episode".into(), message: other.to_string() },
    }
}

/// The config without its decision limit: the benchmarks' episodes run whole.
fn whole_episodes(config: &Config) -> Config {
    let mut c = config.clone();
    c.episode.max_decisions = None;
    c
}

/// The raw inputs of one decision step.
struct Sample {
    step: u32,
    time: f64,
    ego: Ego,
    lane: i32,
    peds: Vec<Pedestrian>,
    vehicles: Vec<Vehicle>,
    raw: String,
}

#[derive(Debug, Clone)]
pub struct DecisionFigure {
    pub decisions: u64,
    pub micros_per_decision: f64,
}

/// µs per decision for the work around the policy: observe (features, TTC), prompt
/// rendering, parsing the answer and planning the horizon.
pub fn decision_work(config: &Config, prompts: &PromptSet, scenario: &Scenario, rounds: u32) -> DecisionFigure {
    let mut sim = FreeSim::new(config.episode.step_length);
    let road = sim.road().clone();
    /// Keeps the raw inputs of every decision.
    struct Keep(Vec<Sample>);
    impl Hook for Keep {
        fn decided(&mut self, ep: &Episode, d: &Answered, _: &mut dyn Recorder) -> Result<Flow, EpisodeError> {
            self.0.push(Sample {
                step: ep.step,
                time: ep.time,
                ego: ep.planner.ego,
                lane: ep.ego_lane,
                peds: ep.pedestrians(),
                vehicles: ep.vehicles.clone(),
                // The answer as a model writes it, for the parser to read.
                raw: crosswalk_decision::policy::answer(&d.parsed.reasoning, d.parsed.action),
            });
            Ok(Flow::policy(d))
        }
    }
    let mut keep = Keep(Vec::new());
    let whole = whole_episodes(config);
    let ctx = RunContext { config: &whole, prompts, scenario, memory: None };
    for seed in 1..=5 {
        let how = Drive { crossings: Crossings::Live, pipelined: Some(false), ..Drive::new(&mut keep) };
        let _ = drive_episode(&ctx, seed, &mut sim, &mut Expert::default(), &mut NullRecorder, how);
    }
    let samples = keep.0;
    let ep = Episode::new(config, scenario, 1, &road);
    let decide = DecisionStep::new(config, prompts, None, &road);
    let horizon = decide.horizon();
    let mut planner = ep.planner.clone();
    let t = Instant::now();
    let mut n = 0u64;
    let mut sink = 0usize;
    for _ in 0..rounds {
        for s in &samples {
            let obs = observe(&ObserveInput {
                step: s.step,
                time: s.time,
                ego: &s.ego,
                ego_lane: s.lane,
                speed_limit: config.ego.speed_limit,
                perception_range: config.episode.perception_range,
                pedestrians: &s.peds,
                vehicles: &s.vehicles,
                parked: &ep.instance.parked,
                carriageway: Some(ep.road.kerbs()),
            });
            let prompt = decide.render(&obs, &[]).expect("renders");
            let parsed = parse(&s.raw);
            planner.ego = s.ego;
            planner.apply(parsed.action, horizon);
            for _ in 0..config.episode.decision_every {
                planner.step(config.episode.step_length);
            }
            sink += prompt.user.len();
            n += 1;
        }
    }
    let secs = t.elapsed().as_secs_f64();
    std::hint::black_box(sink);
    DecisionFigure { decisions: n, micros_per_decision: secs * 1e6 / n.max(1) as f64 }
}

/// Figures of a model server in the loop.
#[derive(Debug, Clone)]
pub struct LlmFigures {
    pub latency_p50_s: f64,
    pub latency_p95_s: f64,
    pub calls: usize,
    /// Mean prompt tokens per decision the server evaluated anew, and those its prompt
    /// cache reused.
    pub new_tokens: f64,
    pub reused_tokens: f64,
    /// Mean completion tokens per decision.
    pub completion_tokens: f64,
    /// (label, decisions, seconds)
    pub rates: Vec<(String, u64, f64)>,
}

/// What the model-server benchmark runs on.
pub struct LlmBench<'a> {
    pub config: &'a Config,
    pub net_dir: &'a Path,
    pub prompts: &'a PromptSet,
    pub scenario: &'a Scenario,
    pub memory: Option<&'a dyn crosswalk_memory::Retriever>,
    /// Sequential calls timed for the latency and token figures.
    pub calls: usize,
    /// Decisions per episode for the rates.
    pub decisions: u32,
}

impl LlmFigures {
    /// The latency and token figures, in one line.
    pub fn latency_line(&self, prompt_cache: &str) -> String {
        format!(
            "decision latency: p50 {:.2} s, p95 {:.2} s over {} sequential calls (prompt cache {prompt_cache}); prompt tokens per decision: {:.0} new, {:.0} reused; {:.1} completion tokens",
            self.latency_p50_s, self.latency_p95_s, self.calls, self.new_tokens, self.reused_tokens, self.completion_tokens
        )
    }

    /// One line per rate, against `base` decisions/s (the sequential loop's).
    pub fn rate_lines(&self, suffix: &str, base: f64) -> Vec<String> {
        self.rates
            .iter()
            .map(|(label, d, s)| {
                let rate = *d as f64 / s;
                format!("{label}{suffix}: {rate:.3} decisions/s ({d} decisions in {s:.1} s, {:.2}x the sequential loop)", rate / base)
            })
            .collect()
    }

    /// The sequential loop's decisions/s.
    pub fn base_rate(&self) -> f64 {
        self.rates.first().map(|(_, d, s)| *d as f64 / s).unwrap_or(f64::NAN)
    }
}

/// Real prompts from expert episodes (seed 1, 2, ...), in decision order: `b.calls` of them.
fn expert_prompts(b: &LlmBench) -> crosswalk_base::error::Result<Vec<crosswalk_base::prompt::Prompt>> {
    /// Keeps the prompts until it has `calls` of them.
    struct Prompts(Vec<crosswalk_base::prompt::Prompt>, usize);
    impl Hook for Prompts {
        fn decided(&mut self, _: &Episode, d: &Answered, _: &mut dyn Recorder) -> Result<Flow, EpisodeError> {
            if self.0.len() >= self.1 {
                return Ok(Flow::Stop);
            }
            self.0.push(d.prompt.clone());
            Ok(Flow::policy(d))
        }
    }
    let mut kept = Prompts(Vec::new(), b.calls);
    let whole = whole_episodes(b.config);
    let ctx = RunContext { config: &whole, prompts: b.prompts, scenario: b.scenario, memory: b.memory };
    for seed in 1..=100 {
        let how = Drive { crossings: Crossings::Live, pipelined: Some(false), ..Drive::new(&mut kept) };
        drive_episode(&ctx, seed, &mut FreeSim::new(b.config.episode.step_length), &mut Expert::default(), &mut NullRecorder, how)?;
        if kept.0.len() >= b.calls {
            break;
        }
    }
    Ok(kept.0)
}

/// The decisions the model made: one episode (seed 1) with `concurrency` 0, else a batch
/// of 4 episodes at that concurrency.
fn llm_decisions(
    b: &LlmBench,
    client: &std::sync::Arc<crosswalk_llm::LlmClient>,
    concurrency: usize,
) -> crosswalk_base::error::Result<u64> {
    use crate::batch::{run_batch, BatchSpec};
    use crosswalk_decision::episode::run_episode;
    use crosswalk_decision::policy::LlmPolicy;
    if concurrency == 0 {
        let ctx = RunContext { config: b.config, prompts: b.prompts, scenario: b.scenario, memory: b.memory };
        let mut sim = SumoSim::launch(&b.config.sim(), b.net_dir, false)?;
        let r = run_episode(&ctx, 1, &mut sim, &mut LlmPolicy::new(client.clone()), &mut NullRecorder)?;
        return Ok(r.metrics.decisions as u64);
    }
    let seeds: Vec<u64> = (1..=4).collect();
    let scenarios = [b.scenario.clone()];
    let policies = ["llm".to_string()];
    let spec = BatchSpec {
        scenarios: &scenarios,
        policies: &policies,
        seeds: &seeds,
        sessions_dir: None,
        concurrency,
        memory: b.memory,
        shard: crate::shard::Shard::WHOLE,
        first_index: 0,
        processes: None,
    };
    let launch = |w: usize| crosswalk_sim::launch_worker(&b.config.sim(), b.net_dir, w, true);
    let make = |_: &str| Ok(Box::new(LlmPolicy::new(client.clone())) as Box<dyn crosswalk_decision::policy::Policy>);
    let (rows, _) = run_batch(&spec, b.config, b.prompts, &launch, &make, &mut |_| {})?;
    Ok(rows.iter().filter_map(|r| r.metrics.as_ref()).map(|m| m.decisions as u64).sum())
}

/// Latency of sequential calls on real prompts (an expert episode's decision steps, with
/// the neighbours `memory` retrieves), then decisions/s of an episode with pipelining off
/// and on, and of batches at the given concurrencies (pipelined).
pub fn llm_figures(
    b: &LlmBench,
    client: &std::sync::Arc<crosswalk_llm::LlmClient>,
    concurrencies: &[usize],
    progress: &mut dyn FnMut(&str),
) -> crosswalk_base::error::Result<LlmFigures> {
    let LlmBench { config, net_dir, prompts, scenario, memory, decisions, .. } = *b;
    let reqs = expert_prompts(b)?;
    let mut lat = Vec::new();
    let (mut new_tokens, mut reused_tokens, mut completion_tokens) = (0.0, 0.0, 0.0);
    for (i, r) in reqs.iter().enumerate() {
        progress(&format!("latency: call {}/{}", i + 1, reqs.len()));
        let c = client.runtime().block_on(client.complete(r));
        lat.push(c.latency.as_secs_f64());
        let resp = crosswalk_base::error::Context::with_context(c.result, || format!("call {}", i + 1))?;
        let reused = resp.cached_tokens.unwrap_or(0) as f64;
        new_tokens += resp.prompt_tokens.unwrap_or(0) as f64 - reused;
        reused_tokens += reused;
        completion_tokens += resp.completion_tokens.unwrap_or(0) as f64;
    }
    let per_call = |total: f64| total / reqs.len().max(1) as f64;
    lat.sort_by(f64::total_cmp);
    let pct = |p| crosswalk_base::stats::percentile(&lat, p).unwrap_or(f64::NAN);
    let mut cfg = config.clone();
    cfg.episode.max_decisions = Some(decisions);
    let mut rates = Vec::new();
    // (label, pipelined, concurrency; 0 = one episode)
    let mut runs: Vec<(String, bool, usize)> = vec![("episode, sequential".into(), false, 0), ("episode, pipelined".into(), true, 0)];
    for &n in concurrencies {
        runs.push((format!("batch of 4 episodes, concurrency {n}, pipelined"), true, n));
    }
    // `--decisions 0`: the latency and token figures only.
    if decisions == 0 {
        runs.clear();
    }
    for (label, pipeline, n) in runs {
        progress(&label);
        let mut c = cfg.clone();
        c.episode.pipeline = Some(pipeline);
        let t = Instant::now();
        let at = LlmBench { config: &c, net_dir, prompts, scenario, memory, calls: 0, decisions };
        let done = llm_decisions(&at, client, n)?;
        rates.push((label, done, t.elapsed().as_secs_f64()));
    }
    Ok(LlmFigures {
        latency_p50_s: pct(50.0),
        latency_p95_s: pct(95.0),
        calls: lat.len(),
        new_tokens: per_call(new_tokens),
        reused_tokens: per_call(reused_tokens),
        completion_tokens: per_call(completion_tokens),
        rates,
    })
}

#[derive(Debug, Clone)]
pub struct MemoryFigures {
    pub small_entries: usize,
    pub small_query_us: f64,
    pub large_entries: usize,
    pub large_index_build_s: f64,
    pub large_query_us: f64,
    pub insert_p50_us: f64,
    pub insert_p95_us: f64,
    pub large_bank_write_s: f64,
    pub large_bank_open_s: f64,
    pub large_bank_bytes: u64,
    /// The first live count of the large bank (a scan), seconds.
    pub large_live_first_s: f64,
    /// One durable store and the live count after it, µs.
    pub large_store_and_count_us: f64,
    /// The live count after reopening (read back, no scan), µs.
    pub large_live_reopened_us: f64,
}

fn query_us(index: &crosswalk_memory::Index, k: usize, queries: &[crosswalk_base::observe::Features]) -> f64 {
    let t = Instant::now();
    let mut sink = 0usize;
    for q in queries {
        sink += index.query(q, k).len();
    }
    std::hint::black_box(sink);
    t.elapsed().as_secs_f64() * 1e6 / queries.len() as f64
}

fn dir_bytes(p: &Path) -> u64 {
    std::fs::read_dir(p)
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| match e.metadata() {
            Ok(m) if m.is_dir() => dir_bytes(&e.path()),
            Ok(m) => m.len(),
            Err(_) => 0,
        })
        .sum()
}

/// 300 durable inserts into a new bank in `dir`: each one's time, µs, sorted.
fn insert_latencies_us(cfg: &crosswalk_memory::MemoryConfig, dir: &Path) -> crosswalk_base::error::Result<Vec<f64>> {
    use crosswalk_memory::{synthetic, Bank};
    let _ = std::fs::remove_dir_all(dir);
    let mut bank = Bank::create(dir, "bench", &Default::default(), cfg)?;
    let mut lat = Vec::new();
    for i in 0..300 {
        let e = synthetic(i, 7, cfg);
        let t = Instant::now();
        bank.insert(&e)?;
        lat.push(t.elapsed().as_secs_f64() * 1e6);
    }
    lat.sort_by(f64::total_cmp);
    Ok(lat)
}

/// Write `large` synthetic entries into a new bank in `dir` (batches of 10,000, one flush
/// at the end) and close it: seconds.
fn write_large_bank(cfg: &crosswalk_memory::MemoryConfig, dir: &Path, large: usize) -> crosswalk_base::error::Result<f64> {
    use crosswalk_memory::{synthetic, Bank};
    let _ = std::fs::remove_dir_all(dir);
    let t = Instant::now();
    let mut bank = Bank::create(dir, "bench-large", &Default::default(), cfg)?;
    let mut chunk = Vec::with_capacity(10_000);
    for i in 0..large as u64 {
        chunk.push(synthetic(i, 1, cfg));
        if chunk.len() == 10_000 {
            bank.insert_unsynced_batch(&chunk)?;
            chunk.clear();
        }
    }
    bank.insert_unsynced_batch(&chunk)?;
    bank.flush()?;
    drop(bank);
    Ok(t.elapsed().as_secs_f64())
}

/// kNN query time (k from the config) on a real bank and on `large` synthetic entries,
/// durable insert latency, and write and open time of a `large`-entry sled bank.
pub fn memory_figures(
    cfg: &crosswalk_memory::MemoryConfig,
    small: &Path,
    large: usize,
    work: &Path,
    progress: &mut dyn FnMut(&str),
) -> crosswalk_base::error::Result<MemoryFigures> {
    use crosswalk_memory::{jsonl, synthetic, Bank, Index};
    let queries: Vec<crosswalk_base::observe::Features> = (0..20_000).map(|i| synthetic(i, 99, cfg).features).collect();
    let (_, entries) = jsonl::read(small)?;
    let mut index = Index::new(cfg);
    for e in &entries {
        index.insert(&e.id, &e.features);
    }
    let small_query_us = query_us(&index, cfg.k, &queries);
    progress("building the large index");
    let t = Instant::now();
    let mut big = Index::new(cfg);
    for i in 0..large as u64 {
        big.insert(&format!("s{i}"), &synthetic(i, 1, cfg).features);
    }
    let large_index_build_s = t.elapsed().as_secs_f64();
    let large_query_us = query_us(&big, cfg.k, &queries[..5000]);
    drop(big);
    progress("timing durable inserts");
    let small_dir = work.join("insert-bank");
    let lat = insert_latencies_us(cfg, &small_dir)?;
    progress(&format!("writing a {large}-entry bank"));
    let big_dir = work.join("large-bank");
    let large_bank_write_s = write_large_bank(cfg, &big_dir, large)?;
    progress("opening it");
    let t = Instant::now();
    let mut bank = Bank::open(&big_dir, cfg)?;
    let large_bank_open_s = t.elapsed().as_secs_f64();
    let n = bank.len();
    // The curation screen's status count: one scan on first use, then kept by the writes.
    let t = Instant::now();
    let live = bank.live_len();
    let large_live_first_s = t.elapsed().as_secs_f64();
    let t = Instant::now();
    bank.insert(&synthetic(large as u64 + 1, 1, cfg))?;
    if bank.live_len() != live + 1 {
        return Err(crosswalk_base::error::Error::failure(format!(
            "the live count went from {live} to {} after one store",
            bank.live_len()
        )));
    }
    let large_store_and_count_us = t.elapsed().as_secs_f64() * 1e6;
    drop(bank);
    let bank = Bank::open(&big_dir, cfg)?;
    let t = Instant::now();
    if bank.live_len() != live + 1 {
        return Err(crosswalk_base::error::Error::failure(format!("the live count read back as {}, not {}", bank.live_len(), live + 1)));
    }
    let large_live_reopened_us = t.elapsed().as_secs_f64() * 1e6;
    drop(bank);
    let large_bank_bytes = dir_bytes(&big_dir);
    let _ = std::fs::remove_dir_all(&big_dir);
    let _ = std::fs::remove_dir_all(&small_dir);
    if n != large {
        return Err(crosswalk_base::error::Error::failure(format!("the large bank reopened with {n} entries, not {large}")));
    }
    Ok(MemoryFigures {
        small_entries: entries.len(),
        small_query_us,
        large_entries: large,
        large_index_build_s,
        large_query_us,
        insert_p50_us: crosswalk_base::stats::percentile(&lat, 50.0).unwrap_or(f64::NAN),
        insert_p95_us: crosswalk_base::stats::percentile(&lat, 95.0).unwrap_or(f64::NAN),
        large_bank_write_s,
        large_bank_open_s,
        large_bank_bytes,
        large_live_first_s,
        large_store_and_count_us,
        large_live_reopened_us,
    })
}
