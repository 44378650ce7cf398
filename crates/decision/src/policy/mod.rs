//! Policies: whatever turns a decision step (observation and prompt) into an answer. A
//! model answers in text, which the parser reads; a rule, a network or a replay gives its
//! action itself ([`Proposal::decided`]).

pub mod dqn;
pub mod ego_only;
pub mod expert;
pub mod knn;
pub mod llm;
pub mod replay;

use crosswalk_base::observe::Observation;
use crosswalk_base::prompt::Prompt;
use crosswalk_base::world::Road;
use std::path::Path;

pub use crosswalk_base::record::{Failure, PolicyInfo};
pub use ego_only::{Constant, Hold, Plan, RandomActions};
pub use expert::{Expert, Used};
pub use knn::Knn;
pub use llm::LlmPolicy;
pub use replay::Replay;

pub struct DecisionInput<'a> {
    pub index: u32,
    pub obs: &'a Observation,
    pub prompt: &'a Prompt,
    /// The retrieved neighbours as examples, nearest first.
    pub examples: &'a [crosswalk_base::prompt::Example],
    pub road: &'a Road,
    pub horizon: f64,
    /// What one accelerate or decelerate changes the target speed by (a_max × horizon), m/s.
    pub speed_step: f64,
}

#[derive(Debug, Clone, PartialEq, Default)]
pub struct Proposal {
    /// The answer as it came: a model's text, a rule's reasoning.
    pub raw: String,
    /// The action of a policy that gives it itself, with its reasoning; None: parse `raw`.
    pub decided: Option<crosswalk_base::parser::Parsed>,
    pub failure: Option<Failure>,
    pub prompt_tokens: Option<u32>,
    pub completion_tokens: Option<u32>,
    /// Prompt tokens the server's prompt cache reused.
    pub cached_tokens: Option<u32>,
    /// Answered from the response cache.
    pub cached: bool,
    /// Wall time of the call itself (a model request), ms.
    pub latency_ms: Option<f64>,
    /// The generated tokens' log-probabilities, where the model server gave them.
    pub logprobs: Option<Vec<crosswalk_llm::confidence::TokenLogprob>>,
    /// The confidence as a policy knows it already (a replay, as recorded); else it is
    /// read from `logprobs`.
    pub confidence: Option<crosswalk_llm::confidence::Confidence>,
    /// Served again from an earlier pass over the same episode (no new call).
    pub served_again: bool,
}

impl Proposal {
    /// Whether getting this answer asked a model server: a request was timed, and the
    /// answer came neither from the response cache nor from an earlier pass.
    pub fn called(&self) -> bool {
        self.latency_ms.is_some() && !self.cached && !self.served_again
    }
    /// A rule's answer: this action, for this reason.
    pub fn decided(action: crosswalk_base::action::Action, reasoning: &str) -> Proposal {
        Proposal { raw: reasoning.to_string(), decided: Some(crosswalk_base::parser::decided(action, reasoning)), ..Proposal::default() }
    }
    pub fn failed(cause: crosswalk_base::record::Cause, message: impl Into<String>) -> Proposal {
        Proposal { failure: Some(Failure { cause, message: message.into() }), ..Proposal::default() }
    }
}

/// An answer that is ready, or one still being computed (by a model server).
pub enum Pending {
    Ready(Proposal),
    InFlight(tokio::sync::oneshot::Receiver<Proposal>),
}

impl Pending {
    /// Block until the answer is there (call from outside the async runtime).
    pub fn wait(self) -> Proposal {
        match self {
            Pending::Ready(p) => p,
            Pending::InFlight(rx) => rx
                .blocking_recv()
                .unwrap_or_else(|_| Proposal::failed(crosswalk_base::record::Cause::Internal, "the request ended without an answer")),
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum PolicyError {
    #[error(
        "unknown policy `{0}`; known: expert, constant, constant:ACTION, plan:PREFIX/CYCLE, hold:SPEED, random:SEED, knn, knn-majority, llm, replay:SESSION.jsonl, dqn:FILE, dueling:FILE, rpf:FILE"
    )]
    Unknown(String),
    #[error("ego-only driver `{spec}`: {message}")]
    BadEgoOnly { spec: String, message: String },
    #[error("unknown action `{0}` in constant:ACTION; use one of idle, turn_left, turn_right, accelerate, decelerate (or 0-4)")]
    UnknownAction(String),
    #[error("policy `llm` needs a model server (--llm)")]
    NoLlm,
    #[error("weights {path}: {message}")]
    Weights { path: String, message: String },
    #[error("weights {path}: no such file; train them with `crosswalk train`")]
    NoWeights { path: String },
    #[error("replay {path}: {message}")]
    Replay { path: String, message: String },
}

/// An unknown spec or action, or a replay file that does not fit: bad input. No model
/// server, or weights that cannot be used: a failure.
impl crosswalk_base::error::Classify for PolicyError {
    fn kind(&self) -> crosswalk_base::error::Kind {
        use crosswalk_base::error::Kind;
        match self {
            PolicyError::Unknown(_)
            | PolicyError::UnknownAction(_)
            | PolicyError::BadEgoOnly { .. }
            | PolicyError::Replay { .. }
            | PolicyError::NoWeights { .. } => Kind::BadInput,
            PolicyError::NoLlm | PolicyError::Weights { .. } => Kind::Failure,
        }
    }
}

pub trait Policy {
    fn info(&self) -> PolicyInfo;
    fn begin_episode(&mut self, _scenario: &str, _seed: u64) -> Result<(), PolicyError> {
        Ok(())
    }
    /// Ask for the decision at this step; the answer may come later.
    fn request(&mut self, input: &DecisionInput) -> Result<Pending, PolicyError>;
    /// Whether, by default, the next request should go out while the current action
    /// executes (its answer applied at the next cycle), as in the reference system: a
    /// model's, and a replay of a pipelined run. Rules answer at once and gain nothing.
    fn pipelined(&self) -> bool {
        false
    }
    /// The crossing starts the episode about to run was recorded with (a replay), so that
    /// they need not be worked out again.
    fn recorded_schedule(&self) -> Option<Vec<Option<crosswalk_sim::scenario::Scheduled>>> {
        None
    }
}

/// The answer format of the prompt, as a model would write it.
pub fn answer(reasoning: &str, action: crosswalk_base::action::Action) -> String {
    serde_json::json!({ "reasoning": reasoning, "action": action.name() }).to_string()
}

/// The file a policy spec reads (a replayed session, network weights), if any.
pub fn spec_file(spec: &str) -> Option<&str> {
    (!ego_only::is_ego_only(spec)).then(|| spec.split_once(':').map(|(_, f)| f)).flatten()
}

/// A policy from its spec: `expert`, an ego-only driver (`constant`, `constant:ACTION`,
/// `plan:PREFIX/CYCLE`, `hold:V`, `random:SEED`; see `ego_only`), `knn` (the speed its
/// neighbours want), `knn-majority` (their majority action), `llm` (with the connected model), `replay:SESSION.jsonl`, `dqn:FILE`,
/// `dueling:FILE`, `rpf:FILE`.
pub fn from_spec(spec: &str, llm: Option<&std::sync::Arc<crosswalk_llm::LlmClient>>) -> Result<Box<dyn Policy>, PolicyError> {
    if let Some(driver) = ego_only::parse(spec) {
        return driver;
    }
    match spec {
        "expert" => Ok(Box::new(Expert::default())),
        "knn" => Ok(Box::new(Knn::default())),
        "knn-majority" => Ok(Box::new(Knn::majority())),
        "llm" => Ok(Box::new(LlmPolicy::new(llm.ok_or(PolicyError::NoLlm)?.clone()))),
        s if s.starts_with("replay:") => Ok(Box::new(Replay::load(Path::new(&s["replay:".len()..]))?)),
        s if s.contains(':') && crosswalk_learn::net::Algo::parse(s.split(':').next().unwrap_or("")).is_some() => {
            let (algo, file) = s.split_once(':').unwrap_or_default();
            let algo = crosswalk_learn::net::Algo::parse(algo).ok_or_else(|| PolicyError::Unknown(s.into()))?;
            Ok(Box::new(dqn::DqnPolicy::load(algo, Path::new(file))?))
        }
        other => Err(PolicyError::Unknown(other.into())),
    }
}
