//! What the subcommands share: the set-up, model, policy and seed arguments and the set-up and policy
//! options they map to (`ops::setup`), the terminal check and a shard's output folder.

use clap::{Args, ValueEnum};
use crosswalk_base::error::Result;
use crosswalk_ops::{PolicyOptions, Setup, SetupOptions};
use crosswalk_runs::shard::Shard;
use std::path::{Path, PathBuf};

/// `--config FILE`: the parameters a command reads.
#[derive(Args, Clone, Default)]
#[command(next_help_heading = "Set-up")]
pub struct ConfigArg {
    /// TOML file over the built-in parameters ([episode], [ego], [sumo], [llm],
    /// [memory]; `crosswalk config show` prints them all with where each came from).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
}

/// `--data-dir DIR`: where scenarios, prompts and the road come from.
#[derive(Args, Clone, Default)]
#[command(next_help_heading = "Set-up")]
pub struct DataArg {
    /// Folder holding scenarios/, prompts/ and net/ [default: $CROSSWALK_HOME, the current
    /// folder, or the repository the binary was built in].
    #[arg(long, value_name = "DIR")]
    pub data_dir: Option<PathBuf>,
}

/// `--sumo-port PORT`: for the commands that launch SUMO.
#[derive(Args, Clone, Default)]
#[command(next_help_heading = "Set-up")]
pub struct SumoArg {
    /// TraCI port for SUMO [default: a free one].
    #[arg(long, value_name = "PORT")]
    pub sumo_port: Option<u16>,
    /// Which SUMO runs the episodes: libsumo (SUMO's library, no socket; in worker
    /// processes for batches), traci (a sumo process over a socket) or auto (libsumo where
    /// its shim is found and no --sumo-port is given, else traci; the shim is looked for at
    /// $CROSSWALK_LIBSUMO, beside the binary, then in the build); --gui always runs
    /// sumo-gui over TraCI [default: the config's `[sumo] backend`, auto].
    #[arg(long, value_enum, value_name = "BACKEND")]
    pub sim: Option<crosswalk_edges::config::Backend>,
}

/// The set-up options of a command that reads a data folder but runs no SUMO.
#[derive(Args, Clone, Default)]
pub struct FilesEnv {
    #[command(flatten)]
    pub config: ConfigArg,
    #[command(flatten)]
    pub data: DataArg,
}

/// The set-up options of a command that runs SUMO; also the options before a subcommand
/// (`crosswalk --data-dir X scenarios`).
#[derive(Args, Clone, Default)]
pub struct SimEnv {
    #[command(flatten)]
    pub files: FilesEnv,
    #[command(flatten)]
    pub sumo: SumoArg,
}

/// The set-up a command runs with: the options before the subcommand, overridden by the
/// ones after it. A command offers only the set-up options it uses.
#[derive(Clone, Default)]
pub struct Common {
    pub config: Option<PathBuf>,
    pub data_dir: Option<PathBuf>,
    pub sumo_port: Option<u16>,
    pub sim: Option<crosswalk_edges::config::Backend>,
}

/// Set-up options given after a subcommand, laid over those given before it.
pub trait Env {
    fn over(&self, c: &mut Common);
}

impl Env for ConfigArg {
    fn over(&self, c: &mut Common) {
        c.config = self.config.clone().or(c.config.take());
    }
}

impl Env for DataArg {
    fn over(&self, c: &mut Common) {
        c.data_dir = self.data_dir.clone().or(c.data_dir.take());
    }
}

impl Env for SumoArg {
    fn over(&self, c: &mut Common) {
        c.sumo_port = self.sumo_port.or(c.sumo_port);
        c.sim = self.sim.or(c.sim);
    }
}

impl Env for FilesEnv {
    fn over(&self, c: &mut Common) {
        self.config.over(c);
        self.data.over(c);
    }
}

impl Env for SimEnv {
    fn over(&self, c: &mut Common) {
        self.files.over(c);
        self.sumo.over(c);
    }
}

/// A command that uses no set-up option.
impl Env for () {
    fn over(&self, _: &mut Common) {}
}

impl SimEnv {
    /// The options before the subcommand, with `after` laid over them.
    pub fn with(&self, after: &dyn Env) -> Common {
        let mut c = Common::default();
        self.over(&mut c);
        after.over(&mut c);
        c
    }
}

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

/// `--seed N`, `--seeds N` or `--seed-range A-B`: the same three on every command that
/// runs episodes. Each command says its default in its own help.
#[derive(Args, Clone, Default)]
#[command(next_help_heading = "Seeds")]
pub struct SeedArgs {
    /// One seed.
    #[arg(long, value_name = "N", conflicts_with_all = ["seeds", "seed_range"])]
    pub seed: Option<u64>,
    /// Seeds 1..=N.
    #[arg(long, value_name = "N", conflicts_with = "seed_range")]
    pub seeds: Option<u64>,
    /// Seeds A..=B, e.g. 1001-1100.
    #[arg(long, value_name = "A-B")]
    pub seed_range: Option<String>,
}

impl SeedArgs {
    /// The seeds given, or None.
    pub fn given(&self) -> Result<Option<Vec<u64>>> {
        Ok(crosswalk_ops::setup::seeds(self.seed, self.seeds, self.seed_range.as_deref())?)
    }

    /// The seeds given, or `default`.
    pub fn or(&self, default: impl FnOnce() -> Vec<u64>) -> Result<Vec<u64>> {
        Ok(self.given()?.unwrap_or_else(default))
    }
}

impl Common {
    /// The set-up a command runs with.
    pub fn setup(&self) -> Result<Setup> {
        Setup::new(&SetupOptions { config: self.config.clone(), data_dir: self.data_dir.clone(), sumo_port: self.sumo_port, sim: self.sim })
    }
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

/// The screens read keys and draw: without a terminal on stdin and stdout they refuse,
/// before anything is started or written.
pub fn need_terminal(command: &str) -> Result<()> {
    use std::io::IsTerminal;
    if std::io::stdin().is_terminal() && std::io::stdout().is_terminal() {
        return Ok(());
    }
    Err(crosswalk_base::error::Error::bad_input(format!(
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
