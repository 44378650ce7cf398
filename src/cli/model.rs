//! The model and policy arguments of the commands that ask a policy, and the policy
//! options they map to (`ops::setup::PolicyOptions`).

use clap::{Args, ValueEnum};
use crosswalk_ops::PolicyOptions;
use std::path::PathBuf;

/// The model server options: for the llm policy, a teacher or a counterfactual.
#[derive(Args, Clone, Default)]
#[command(next_help_heading = "Model")]
pub struct ServerArgs {
    /// Model server for the llm policy: local, local:gemma3-270m, ollama:MODEL[@URL],
    /// openai:MODEL[@URL] (API key from $OPENAI_API_KEY); a pool of servers of one model as
    /// openai:MODEL@URL1,URL2,... (least-loaded first, failover). Without a URL, ollama:
    /// reads $OLLAMA_HOST as the ollama CLI does (http://127.0.0.1:11434 without it) and
    /// openai: reads $OPENAI_BASE_URL (http://localhost:8080 without it). [default: the
    /// config's `[llm] spec`, local]
    #[arg(long, value_name = "SPEC")]
    pub llm: Option<String>,
    /// Do not read or write the response cache.
    #[arg(long)]
    pub no_cache: bool,
    /// Let a llama.cpp server reuse the prompt prefix it still holds (`cache_prompt`; about
    /// 13x faster a decision here) [default: on; config: llm.params.prompt_cache]
    #[arg(long, overrides_with = "no_prompt_cache")]
    pub prompt_cache: bool,
    /// Have the server evaluate every prompt whole, for records that repeat exactly from
    /// run to run (with the prefix reused, a logit's last digits can differ, and rarely an
    /// answer)
    #[arg(long, overrides_with = "prompt_cache")]
    pub no_prompt_cache: bool,
    /// Prompt layout from prompts/NAME.toml: chat (examples as chat turns, action-only
    /// answers), chat-reasoning (a short reason first), completion (one text, for base
    /// models), reference (the reference system's prompt). [default: completion for
    /// local:gemma3-270m, chat otherwise]
    #[arg(long, value_name = "NAME")]
    pub prompt_layout: Option<String>,
}

/// The model options of every command that asks a policy (`run`, `batch`, `curate`,
/// `audit`, `bench llm`): the server and the bank the examples come from.
#[derive(Args, Clone, Default)]
pub struct ModelArgs {
    #[command(flatten)]
    pub server: ServerArgs,
    /// Few-shot examples from this memory bank: a bank folder, or a JSONL bank file
    /// (read-only, e.g. memory_store/single-crossing.jsonl). knn needs one.
    #[arg(long, value_name = "BANK", help_heading = "Model")]
    pub memory: Option<PathBuf>,
}

/// `--max-decisions N`, for the commands that drive episodes.
#[derive(Args, Clone, Default)]
#[command(next_help_heading = "Model")]
pub struct LimitArg {
    /// Stop each episode after N decisions (reported as truncated).
    #[arg(long, value_name = "N")]
    pub max_decisions: Option<u32>,
}

/// `--pipeline on|off`.
#[derive(Args, Clone, Default)]
#[command(next_help_heading = "Model")]
pub struct PipelineArg {
    /// Keep the next request in flight while the current action executes, asked from the
    /// scene foreseen for when its answer lands (and asked again where the scene came
    /// otherwise) [default: on for llm, off for rule policies; a replay runs as it was
    /// recorded].
    #[arg(long, value_enum)]
    pub pipeline: Option<Switch>,
}

/// The policy options of `run` and `batch`: the model, the limit and pipelining.
#[derive(Args, Clone, Default)]
pub struct PolicyArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    #[command(flatten)]
    pub limit: LimitArg,
    #[command(flatten)]
    pub pipeline: PipelineArg,
}

impl ServerArgs {
    pub fn options(&self) -> PolicyOptions {
        PolicyOptions {
            llm: self.llm.clone(),
            no_cache: self.no_cache,
            prompt_cache: match (self.prompt_cache, self.no_prompt_cache) {
                (true, _) => Some(true),
                (_, true) => Some(false),
                _ => None,
            },
            prompt_layout: self.prompt_layout.clone(),
            ..PolicyOptions::default()
        }
    }
}

impl ModelArgs {
    pub fn options(&self) -> PolicyOptions {
        PolicyOptions { memory: self.memory.clone(), ..self.server.options() }
    }
}

impl PipelineArg {
    pub fn on(&self) -> Option<bool> {
        self.pipeline.map(|p| p == Switch::On)
    }
}

impl PolicyArgs {
    pub fn options(&self) -> PolicyOptions {
        PolicyOptions { pipeline: self.pipeline.on(), max_decisions: self.limit.max_decisions, ..self.model.options() }
    }
}

/// A flag that is on or off.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Switch {
    On,
    Off,
}
