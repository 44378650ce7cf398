//! The model's decisions: latency per decision, with the prompt cache and without,
//! in the episode loop and in a batch.

use super::steps::whole_episodes;
use crosswalk_base::prompt::PromptSet;
use crosswalk_decision::config::Config;
use crosswalk_decision::decide::Answered;
use crosswalk_decision::episode::{drive_episode, Crossings, Drive, Episode, EpisodeError, Flow, Hook, RunContext};
use crosswalk_decision::policy::Expert;
use crosswalk_decision::session::{NullRecorder, Recorder};
use crosswalk_sim::scenario::Scenario;
use crosswalk_sim::{FreeSim, SumoSim};
use std::path::Path;
use std::time::Instant;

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
