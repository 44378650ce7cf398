//! The decision step, written once: retrieve the neighbours of an observation, render the
//! prompt, ask the policy, parse its answer, and make the session record. Episodes (run,
//! batch, bank build), the curation worker, the audit counterfactual and the benchmarks
//! all decide through it; none renders a prompt itself.
//!
//! Asking and waiting are two calls ([`DecisionStep::ask`], [`Asked::wait`]) so that a
//! pipelined episode can keep one request in flight while the previous action executes.

use crate::config::Config;
use crate::planner::Targets;
use crate::policy::{DecisionInput, Pending, Policy, PolicyError, Proposal};
use crate::session::{Decision, DecisionWall};
use crosswalk_base::observe::Observation;
use crosswalk_base::parser::{parse, ParseStatus, Parsed};
use crosswalk_base::prompt::{Example, ExampleSpeed, Prompt, PromptError, PromptSet};
use crosswalk_base::record::unix_ms;
use crosswalk_base::world::{Pedestrian, Road};
use crosswalk_memory::{Retrieved, Retriever};
use std::time::Instant;

#[derive(Debug, thiserror::Error)]
pub enum DecisionError {
    #[error(transparent)]
    Policy(#[from] PolicyError),
    #[error(transparent)]
    Prompt(#[from] PromptError),
}

impl crosswalk_base::error::Classify for DecisionError {
    fn kind(&self) -> crosswalk_base::error::Kind {
        match self {
            DecisionError::Policy(e) => e.kind(),
            DecisionError::Prompt(e) => e.kind(),
        }
    }
}

/// What every decision of a run shares: the prompts, the memory, the road and the horizon.
pub struct DecisionStep<'a> {
    prompts: &'a PromptSet,
    memory: Option<&'a dyn Retriever>,
    road: &'a Road,
    instruction: &'a str,
    horizon: f64,
    speed_step: f64,
    prompt_examples: usize,
}

impl<'a> DecisionStep<'a> {
    pub fn new(config: &'a Config, prompts: &'a PromptSet, memory: Option<&'a dyn Retriever>, road: &'a Road) -> DecisionStep<'a> {
        let horizon = config.episode.horizon();
        DecisionStep {
            prompts,
            memory,
            road,
            instruction: &config.episode.instruction,
            horizon,
            speed_step: config.ego.a_max * horizon,
            prompt_examples: config.memory.prompt_examples,
        }
    }

    /// How long a decision's action is held, s.
    pub fn horizon(&self) -> f64 {
        self.horizon
    }

    /// The prompt of an observation with these examples.
    pub fn render(&self, obs: &Observation, examples: &[Example]) -> Result<Prompt, PromptError> {
        self.prompts.render(obs, self.road.road_lane_range(), self.instruction, self.horizon, examples)
    }

    /// Retrieve (where the key has something to remember), render and send the
    /// request; the answer may come later.
    pub fn ask(&self, policy: &mut dyn Policy, index: u32, obs: Observation, unseen: Vec<Pedestrian>) -> Result<Asked, DecisionError> {
        let retrieved = self.memory.map(|m| m.retrieve_at(&obs)).unwrap_or_default();
        let examples: Vec<Example> = retrieved.iter().map(|r| r.example()).collect();
        // The policy sees every neighbour (knn votes over them); the prompt the nearest few.
        let shown = &examples[..examples.len().min(self.prompt_examples)];
        let prompt = match self.prompts.layout.example_speed {
            ExampleSpeed::Query => self.render(&obs, &at_query(shown, &obs.features_or_road(), self.speed_step))?,
            ExampleSpeed::Own => self.render(&obs, shown)?,
        };
        let t = Instant::now();
        let pending = policy.request(&DecisionInput {
            index,
            obs: &obs,
            prompt: &prompt,
            examples: &examples,
            road: self.road,
            horizon: self.horizon,
            speed_step: self.speed_step,
        })?;
        let request_ms = t.elapsed().as_secs_f64() * 1e3;
        Ok(Asked { index, obs, unseen, retrieved, prompt, request_ms, pending })
    }
}

/// The examples as `ExampleSpeed::Query` shows them: each at the ego's speed in `here`,
/// with the action its label says at that speed in this scene (`vote::label_at_query`).
fn at_query(examples: &[Example], here: &crosswalk_base::observe::Features, step: f64) -> Vec<Example> {
    examples
        .iter()
        .map(|e| match e.features {
            Some(f) => {
                let action = crosswalk_memory::vote::label_at_query(&f, e.action, here, step);
                // A reasoning written for another action would contradict the answer.
                let reasoning = if action == e.action { e.reasoning.clone() } else { String::new() };
                Example { action, reasoning, features: Some(f.at_speed(here.v_ego)), ..e.clone() }
            }
            None => e.clone(),
        })
        .collect()
}

/// A decision asked, its answer pending.
pub struct Asked {
    pub index: u32,
    pub obs: Observation,
    /// Pedestrians in range the driver could not see (recorded, never prompted).
    pub unseen: Vec<Pedestrian>,
    /// The neighbours the prompt's examples came from, nearest first.
    pub retrieved: Vec<Retrieved>,
    pub prompt: Prompt,
    /// Time spent in the policy's request call (a synchronous policy decides there).
    request_ms: f64,
    pending: Pending,
}

impl Asked {
    /// Block until the answer is there, and parse it.
    pub fn wait(self) -> Answered {
        let t = Instant::now();
        let mut proposal = self.pending.wait();
        let waited_ms = t.elapsed().as_secs_f64() * 1e3;
        proposal.latency_ms = Some(proposal.latency_ms.unwrap_or(self.request_ms + waited_ms));
        let parsed = proposal.decided.clone().unwrap_or_else(|| parse(&proposal.raw));
        let fallback_cause = fallback_cause(&parsed, &proposal);
        // As the policy knows it (a replay), else read from the answer's log-probabilities.
        let confidence = proposal.confidence.clone().or_else(|| match (&proposal.logprobs, parsed.status) {
            (Some(tokens), ParseStatus::Ok) => crosswalk_llm::confidence::confidence(tokens, parsed.action),
            _ => None,
        });
        Answered {
            confidence,
            index: self.index,
            obs: self.obs,
            unseen: self.unseen,
            retrieved: self.retrieved,
            prompt: self.prompt,
            proposal,
            parsed,
            fallback_cause,
            waited_ms,
        }
    }
}

/// A decision answered and parsed.
pub struct Answered {
    pub index: u32,
    pub obs: Observation,
    pub unseen: Vec<Pedestrian>,
    pub retrieved: Vec<Retrieved>,
    pub prompt: Prompt,
    pub proposal: Proposal,
    pub parsed: Parsed,
    /// Why the decision fell back, when it did.
    pub fallback_cause: Option<crosswalk_base::record::Cause>,
    /// Time spent waiting for the answer, ms.
    pub waited_ms: f64,
    /// How sure the model was of the action, where its server gave log-probabilities.
    pub confidence: Option<crosswalk_llm::confidence::Confidence>,
}

impl Answered {
    /// Wall time of the call, ms.
    pub fn latency_ms(&self) -> f64 {
        self.proposal.latency_ms.unwrap_or(self.waited_ms)
    }

    /// The session record, applied at `applied_step` with the planner's targets then.
    pub fn record(&self, applied_step: u32, targets: Targets) -> Decision {
        let (obs, proposal, parsed) = (&self.obs, &self.proposal, &self.parsed);
        Decision {
            index: self.index,
            applied_step,
            targets,
            obs: obs.clone(),
            unseen: self.unseen.clone(),
            neighbours: self.retrieved.iter().map(|r| r.neighbour()).collect(),
            prompt: self.prompt.clone(),
            raw_output: proposal.raw.clone(),
            failure: proposal.failure.clone(),
            prompt_tokens: proposal.prompt_tokens,
            completion_tokens: proposal.completion_tokens,
            parsed: parsed.clone(),
            fallback_cause: self.fallback_cause,
            confidence: self.confidence.clone(),
            wall: DecisionWall {
                latency_ms: self.latency_ms(),
                waited_ms: self.waited_ms,
                cached: proposal.cached,
                prompt_cached_tokens: proposal.cached_tokens,
                unix_ms: unix_ms(),
            },
        }
    }
}

/// Why a decision fell back: the policy's own failure, or no action in its answer.
pub fn fallback_cause(parsed: &Parsed, proposal: &Proposal) -> Option<crosswalk_base::record::Cause> {
    (parsed.status == ParseStatus::Fallback).then(|| proposal.failure.as_ref().map_or(crosswalk_base::record::Cause::NoAction, |f| f.cause))
}
