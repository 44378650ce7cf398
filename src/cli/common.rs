//! What the subcommands share: the global and policy arguments, the set-up they make from
//! them (config, data folder, catalogue, prompts, memory, model server), the progress-bar
//! style and a shard's output folder.

use clap::{Args, ValueEnum};
use crosswalk::config::Config;
use crosswalk::error::{Context, Error, Result};
use crosswalk::llm;
use crosswalk::memory::{Bank, JsonlBank, Retriever};
use crosswalk::policy;
use crosswalk::prompt::PromptSet;
use crosswalk::scenario::Catalog;
use crosswalk::shard::{Manifest, Shard, MANIFEST};
use crosswalk::sim::{SimError, SumoSim};
use std::path::{Path, PathBuf};

#[derive(Args, Clone)]
pub struct Common {
    /// TOML file overriding the default parameters ([episode], [ego], [sumo]).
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

/// The config, data folder and scenario catalogue a command runs with.
pub struct Setup {
    pub config: Config,
    pub data: PathBuf,
    pub catalog: Catalog,
}

impl Setup {
    pub fn new(common: &Common) -> Result<Setup> {
        let mut config = match &common.config {
            Some(p) => Config::load(p)?,
            None => Config::default(),
        };
        if let Some(port) = common.sumo_port {
            config.sumo.port = port;
        }
        let data = common.data_dir.clone().unwrap_or_else(crosswalk::assets::data_dir);
        let catalog = Catalog::new(data.join("scenarios"));
        Ok(Setup { config, data, catalog })
    }

    /// The prompt layout the config names, or the default for the model.
    pub fn prompts(&self) -> Result<PromptSet> {
        self.prompts_for(&self.config)
    }

    /// The prompt layout `config` names, or the default for its model.
    pub fn prompts_for(&self, config: &Config) -> Result<PromptSet> {
        let layout = config.episode.prompt_layout.clone().unwrap_or_else(|| crosswalk::prompt::default_layout(&config.llm.spec).into());
        Ok(PromptSet::load_layout(&self.data.join("prompts"), &layout)?)
    }

    pub fn net_dir(&self) -> PathBuf {
        self.data.join("net")
    }

    pub fn launch(&self, gui: bool) -> Result<SumoSim, SimError> {
        SumoSim::launch(&self.config, &self.net_dir(), gui)
    }

    /// The bank `--memory` names: a JSONL file (read-only, in memory) or a bank directory.
    pub fn memory(&self, path: &Option<PathBuf>) -> Result<Option<Box<dyn Retriever>>> {
        let Some(p) = path else { return Ok(None) };
        let cfg = &self.config.memory;
        if p.is_file() {
            Ok(Some(Box::new(JsonlBank::load(p, cfg)?)))
        } else if p.is_dir() {
            Ok(Some(Box::new(Bank::open_read(p, cfg)?)))
        } else {
            Err(Error::bad_input(format!("--memory {}: no such bank directory or JSONL file", p.display())))
        }
    }

    /// Apply the policy options; connect the model server when a policy needs it (one clear
    /// error naming the URL before any episode runs).
    pub fn policies(&mut self, specs: &[String], args: &PolicyArgs) -> Result<Option<llm::Connection>> {
        self.options(args);
        let connection = if specs.iter().any(|s| s == "llm") {
            eprintln!("connecting to the model server ({})…", self.config.llm.spec);
            Some(llm::connect(&self.config.llm, &self.data)?)
        } else {
            None
        };
        for p in specs {
            policy::from_spec(p, connection.as_ref().map(|c| &c.client))?;
        }
        Ok(connection)
    }

    /// Apply the policy options to the config (before the prompts load: `--prompt-layout`
    /// and `--llm` choose the layout).
    pub fn options(&mut self, args: &PolicyArgs) {
        if let Some(spec) = &args.llm {
            self.config.llm.spec = spec.clone();
        }
        if args.no_cache {
            self.config.llm.cache = false;
        }
        if args.prompt_cache {
            self.config.llm.params.prompt_cache = true;
        }
        if let Some(p) = args.pipeline {
            self.config.episode.pipeline = Some(p == Switch::On);
        }
        if let Some(n) = args.max_decisions {
            self.config.episode.max_decisions = Some(n);
        }
        if let Some(l) = &args.prompt_layout {
            self.config.episode.prompt_layout = Some(l.clone());
        }
    }
}

/// A progress bar of `len` in the program's one style: the bar, then `what` (a template
/// tail such as "{pos}/{len} episodes  {msg}").
pub fn progress_bar(len: u64, what: &str) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(len);
    bar.set_style(
        indicatif::ProgressStyle::with_template(&format!("{{bar:30}} {what}")).unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar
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

/// Start a run in `out`: files a killed earlier run left there (`stale`, and the folders
/// in `stale_dirs`) go, so nothing old is merged with the new; the response cache stays.
/// Then the manifest, unfinished, says what runs there.
pub fn start_run(out: &Path, manifest: &Manifest, stale: &[&str], stale_dirs: &[&str]) -> Result<()> {
    for f in stale {
        let _ = std::fs::remove_file(out.join(f));
    }
    for d in stale_dirs {
        let _ = std::fs::remove_dir_all(out.join(d));
    }
    save_manifest(manifest, out)
}

/// Write a shard's manifest into its folder.
pub fn save_manifest(m: &Manifest, out: &Path) -> Result<()> {
    m.write(out).with_context(|| format!("cannot write {}", out.join(MANIFEST).display()))
}

/// A flag that is on or off.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Switch {
    On,
    Off,
}

/// Open the bank in `dir`, or create an empty one there (curation stores into it).
pub fn open_or_create_bank(dir: &Path, cfg: &crosswalk::memory::MemoryConfig) -> Result<Bank> {
    let id = dir.file_name().map_or("curated".into(), |f| f.to_string_lossy().to_string());
    let prov = crosswalk::memory::jsonl::Provenance {
        how: "curate".into(),
        crosswalk_version: env!("CARGO_PKG_VERSION").into(),
        created_unix_ms: crosswalk::record::unix_ms(),
        ..Default::default()
    };
    Ok(Bank::open_or_create(dir, &id, &prov, cfg)?)
}
