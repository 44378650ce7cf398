//! `bank build`: a bank made reproducibly from a teacher's own successful decisions on the
//! real simulator. Keeps the decision steps of episodes that finished without a collision
//! or a near miss in which a pedestrian interaction is under way, drops near-duplicate
//! vectors, stops at the target.

use crate::config::Config;
use crate::episode::{run_episode, EpisodeError, RunContext};
use crate::error::{Classify, Kind};
use crate::memory::entry::{new_entry, Entry, Label, Source};
use crate::memory::jsonl::{Header, Provenance, BANK_SCHEMA_VERSION};
use crate::metrics::Outcome;
use crate::policy::Policy;
use crate::prompt::{PromptError, PromptSet};
use crate::scenario::Scenario;
use crate::session::{MemoryRecorder, Record};
use crate::sim::Simulator;

pub struct BuildSpec<'a> {
    pub bank_id: &'a str,
    pub scenario: &'a Scenario,
    pub seeds: &'a [u64],
    pub target: usize,
    pub teacher: &'a str,
    pub command: &'a str,
    /// At most this many entries from one episode, so the bank covers many situations.
    pub per_episode: usize,
    /// The entries' creation time.
    pub now_ms: u64,
}

#[derive(Debug, thiserror::Error)]
pub enum BuildError {
    #[error("seed {seed}: {source}")]
    Episode { seed: u64, source: EpisodeError },
    #[error(transparent)]
    Prompt(#[from] PromptError),
    #[error("only {kept} entries from {seeds} seeds ({successful} successful episodes); give a wider --seed-range")]
    TooFew { kept: usize, seeds: usize, successful: usize },
}

impl Classify for BuildError {
    fn kind(&self) -> Kind {
        match self {
            BuildError::Episode { source, .. } => source.kind(),
            BuildError::Prompt(e) => e.kind(),
            BuildError::TooFew { .. } => Kind::BadInput,
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct BuildReport {
    pub episodes: usize,
    pub successful: usize,
    pub candidates: usize,
    pub duplicates: usize,
    pub seeds_used: usize,
}

pub fn build(
    spec: &BuildSpec,
    config: &Config,
    prompts: &PromptSet,
    sim: &mut dyn Simulator,
    teacher: &mut dyn Policy,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<(Header, Vec<Entry>, BuildReport), BuildError> {
    let (memory, now_ms) = (&config.memory, spec.now_ms);
    let ctx = RunContext { config, prompts, scenario: spec.scenario, memory: None };
    let lanes = sim.road().road_lane_range();
    let mut kept: Vec<Entry> = Vec::new();
    let mut report = BuildReport { episodes: 0, successful: 0, candidates: 0, duplicates: 0, seeds_used: 0 };
    for &seed in spec.seeds {
        if kept.len() >= spec.target {
            break;
        }
        report.seeds_used += 1;
        let mut rec = MemoryRecorder::default();
        let r = run_episode(&ctx, seed, sim, teacher, &mut rec).map_err(|source| BuildError::Episode { seed, source })?;
        report.episodes += 1;
        if r.outcome != Outcome::Finished || r.metrics.near_miss {
            continue;
        }
        report.successful += 1;
        let mut from_this = 0;
        for rec in &rec.records {
            if from_this >= spec.per_episode {
                break;
            }
            let Record::Decision(d) = rec else { continue };
            let (Some(features), true) = (d.features, crate::observe::interaction_under_way(&d.pedestrians, &d.ego)) else { continue };
            if d.fallback_cause.is_some() {
                continue;
            }
            report.candidates += 1;
            let n = memory.normalize(&features);
            let conflict = memory.near_conflict(&features);
            if kept.iter().any(|e| memory.distance(&n, &memory.normalize(&e.features), conflict) < memory.dedup_distance) {
                report.duplicates += 1;
                continue;
            }
            let scene = prompts.scene(&d.observation(config.ego.speed_limit), lanes)?.trim().to_string();
            let id = format!("{}-{:04}", spec.bank_id, kept.len() + 1);
            from_this += 1;
            kept.push(new_entry(
                id,
                now_ms,
                &spec.scenario.name,
                seed,
                d.step,
                features,
                n,
                scene,
                d.reasoning.clone(),
                d.action,
                Label::Good,
                vec![],
                Source::Auto { policy: spec.teacher.to_string(), model: teacher.info().model },
            ));
            if kept.len() >= spec.target {
                break;
            }
        }
        progress(kept.len(), report.seeds_used);
    }
    if kept.len() < spec.target {
        return Err(BuildError::TooFew { kept: kept.len(), seeds: report.seeds_used, successful: report.successful });
    }
    let first = spec.seeds.first().copied().unwrap_or(0);
    let last = spec.seeds.get(report.seeds_used.saturating_sub(1)).copied().unwrap_or(first);
    let header = Header {
        schema_version: BANK_SCHEMA_VERSION,
        bank_id: spec.bank_id.to_string(),
        provenance: Provenance {
            how: "build".into(),
            command: spec.command.to_string(),
            teacher: Some(spec.teacher.to_string()),
            scenario: Some(spec.scenario.name.clone()),
            scenario_sha256: std::fs::read(&spec.scenario.source).ok().map(|b| crate::shard::sha256_hex(&b)),
            seeds: Some(format!("{first}-{last}")),
            crosswalk_version: env!("CARGO_PKG_VERSION").into(),
            created_unix_ms: now_ms,
        },
        entries: Some(kept.len()),
    };
    Ok((header, kept, report))
}
