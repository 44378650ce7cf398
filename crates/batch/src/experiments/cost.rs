//! What a grid will cost before it runs: each episode's expected seconds on this machine,
//! and the estimate the command prints.

use super::*;
use crosswalk_decision::config::Config;
use crosswalk_learn::net::Algo;
use std::path::PathBuf;

/// The config a cell runs with: LLM episodes stop after `llm_decisions`.
pub(super) fn cell_config(config: &Config, spec_llm_decisions: Option<u32>, cell: &Cell) -> Config {
    let mut cfg = config.clone();
    if cell.policy == "llm" {
        cfg.episode.max_decisions = spec_llm_decisions;
    }
    cfg
}

/// Expected cost of one episode, seconds, on this 2-core machine with the local SmolLM2 and
/// the default layout (about 0.9 s a call, `crosswalk bench llm`, and 1.2–1.7 calls a
/// decision with the passes that time the crossings): with memory a model drives the whole
/// way (47–117 s an episode measured on 2026-12-21, 74 s on average: 51–80 s on
/// single-crossing, 71–117 s on turn-back); without, it meets the pedestrian within ~10
/// decisions (7–10 s). A rule or network episode on SUMO takes a few ms.
pub const LLM_MEMORY_EPISODE_S: f64 = 75.0;
pub const LLM_EPISODE_S: f64 = 8.0;
pub const RULE_EPISODE_S: f64 = 0.02;
/// Training rate measured here, steps/s (RPF trains ten networks).
fn train_steps_per_s(algo: Algo) -> f64 {
    match algo {
        Algo::Dqn | Algo::Dueling => 850.0,
        Algo::Rpf => 147.0,
    }
}

pub(super) fn episode_cost(cell: &Cell, llm_decisions: Option<u32>) -> f64 {
    let whole = match (cell.policy.as_str(), cell.memory) {
        ("llm", Some(_)) => LLM_MEMORY_EPISODE_S,
        ("llm", None) => LLM_EPISODE_S,
        _ => return RULE_EPISODE_S,
    };
    // About 0.7 s a decision.
    llm_decisions.map_or(whole, |d| whole.min(0.7 * d as f64))
}

/// What the shard's part of the grid is expected to cost before it starts, seconds, and
/// the sentence that says how that figure was made.
pub fn estimate(planned: &[Planned], spec: &ExperimentSpec, missing: &[PathBuf]) -> (f64, String) {
    let (mut llm, mut other, mut llm_s) = (0usize, 0usize, 0.0);
    for p in planned {
        let n = p.owned_by(spec.shard);
        if p.cell.policy == "llm" {
            llm += n;
            llm_s += n as f64 * episode_cost(&p.cell, spec.llm_decisions);
        } else {
            other += n;
        }
    }
    let episodes = (llm_s + other as f64 * RULE_EPISODE_S) / spec.concurrency.max(1) as f64;
    let training: f64 = BASELINES
        .iter()
        .filter(|(a, s)| missing.contains(&weights_path(&spec.weights, *a, s)))
        .map(|(a, _)| spec.train_steps as f64 / train_steps_per_s(*a))
        .sum();
    let total = episodes + training;
    let text = format!(
        "expected wall time ≈ {}: {llm} model episodes ({} at ~{LLM_MEMORY_EPISODE_S:.0} s with memory, ~{LLM_EPISODE_S:.0} s without, on the local model here), {other} rule and network episodes{}; answers already in the response cache cost nothing",
        human_secs(total),
        human_secs(llm_s),
        if training > 0.0 { format!(", {} of baseline training", human_secs(training)) } else { String::new() }
    );
    (total, text)
}

/// 42 s, 3.5 min, 1.2 h.
pub fn human_secs(s: f64) -> String {
    if s < 90.0 {
        format!("{s:.0} s")
    } else if s < 5400.0 {
        format!("{:.1} min", s / 60.0)
    } else {
        format!("{:.1} h", s / 3600.0)
    }
}
