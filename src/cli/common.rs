//! What the subcommands share: the global and policy arguments and the set-up and policy
//! options they map to (`ops::setup`), the terminal check and a shard's output folder.

use clap::{Args, ValueEnum};
use crosswalk::error::Result;
use crosswalk::ops::{PolicyOptions, Setup, SetupOptions};
use crosswalk::shard::Shard;
use std::path::{Path, PathBuf};

#[derive(Args, Clone)]
pub struct Common {
    /// TOML file overriding the default parameters ([episode], [ego], [sumo], [llm], [memory]).
    #[arg(long, global = true)]
    pub config: Option<PathBuf>,
    /// Folder holding scenarios/, prompts/ and net/ (default: $CROSSWALK_HOME, the current
    /// folder, or the repository the binary was built in).
    #[arg(long, global = true)]
    pub data_dir: Option<PathBuf>,
    /// TraCI port for SUMO (default: a free one).
    #[arg(long, global = true)]
    pub sumo_port: Option<u16>,
}

#[derive(Args, Clone, Default)]
pub struct PolicyArgs {
    /// Model server for the llm policy: local, local:gemma3-270m, ollama:MODEL[@URL],
    /// openai:MODEL[@URL] (API key from $OPENAI_API_KEY); a pool of servers of one model as
    /// openai:MODEL@URL1,URL2,... (least-loaded first, failover). Without a URL, ollama:
    /// reads $OLLAMA_HOST as the ollama CLI does (default http://127.0.0.1:11434) and
    /// openai: reads $OPENAI_BASE_URL (default http://localhost:8080). Default: the
    /// config's, `local`.
    #[arg(long)]
    pub llm: Option<String>,
    /// Do not read or write the response cache.
    #[arg(long)]
    pub no_cache: bool,
    /// Let the local llama.cpp server reuse the shared prompt prefix (faster; outputs may
    /// then differ between runs).
    #[arg(long)]
    pub prompt_cache: bool,
    /// Keep the next request in flight while the current action executes
    /// (default: on for llm, off for rule policies).
    #[arg(long, value_enum)]
    pub pipeline: Option<Switch>,
    /// Stop each episode after N decisions (reported as truncated).
    #[arg(long)]
    pub max_decisions: Option<u32>,
    /// Prompt layout from prompts/NAME.toml: chat (examples as chat turns, action-only
    /// answers), chat-reasoning (a short reason first), completion (one text, for base
    /// models), reference (the reference system's prompt). Default: completion for
    /// local:gemma3-270m, chat otherwise.
    #[arg(long, value_name = "NAME")]
    pub prompt_layout: Option<String>,
    /// Few-shot examples from this memory bank: a bank directory, or a JSONL bank file
    /// (read-only, e.g. memory_store/single-crossing.jsonl).
    #[arg(long)]
    pub memory: Option<PathBuf>,
}

impl Common {
    /// The set-up a command runs with.
    pub fn setup(&self) -> Result<Setup> {
        Setup::new(&SetupOptions { config: self.config.clone(), data_dir: self.data_dir.clone(), sumo_port: self.sumo_port })
    }
}

impl PolicyArgs {
    pub fn options(&self) -> PolicyOptions {
        PolicyOptions {
            llm: self.llm.clone(),
            no_cache: self.no_cache,
            prompt_cache: self.prompt_cache,
            pipeline: self.pipeline.map(|p| p == Switch::On),
            max_decisions: self.max_decisions,
            prompt_layout: self.prompt_layout.clone(),
            memory: self.memory.clone(),
        }
    }
}

/// The screens read keys and draw: without a terminal on stdin and stdout they refuse,
/// before anything is started or written.
pub fn need_terminal(command: &str) -> Result<()> {
    use std::io::IsTerminal;
    if std::io::stdin().is_terminal() && std::io::stdout().is_terminal() {
        return Ok(());
    }
    Err(crosswalk::error::Error::bad_input(format!(
        "crosswalk {command} is a screen and needs a terminal (stdin and stdout are not one); run it in a terminal (or in tmux)"
    )))
}

/// The shard from --shard, or from the cluster engine's environment.
pub fn shard_arg(shard: Option<&str>) -> Result<Option<Shard>> {
    Ok(match shard {
        Some(s) => Some(Shard::parse(s)?),
        None => Shard::from_env(&|k| std::env::var(k).ok())?,
    })
}

/// Where a (possibly sharded) run writes: OUT, or OUT/shard-III-of-NNN.
pub fn shard_out(out: &Path, shard: Option<Shard>) -> PathBuf {
    shard.map_or_else(|| out.to_path_buf(), |s| out.join(s.dir_name()))
}

/// A flag that is on or off.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Switch {
    On,
    Off,
}
