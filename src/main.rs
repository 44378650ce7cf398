//! The `crosswalk` command line: a thin shell over the library.

mod bank_cli;

use anyhow::{Context, Result};
use clap::{Args, Parser, Subcommand};
use crosswalk::batch::{run_batch, seeds, slug, BatchSpec};
use crosswalk::config::{Config, ConfigError};
use crosswalk::episode::{run_episode, RunContext};
use crosswalk::llm::{self, LlmSetupError};
use crosswalk::memory::{Bank, JsonlBank, Retriever};
use crosswalk::metrics::Outcome;
use crosswalk::policy::{self, PolicyError};
use crosswalk::prompt::{PromptError, PromptSet};
use crosswalk::report;
use crosswalk::scenario::{Catalog, Scenario, ScenarioError};
use crosswalk::session::{SessionError, SessionWriter};
use crosswalk::shard::{Manifest, Shard, MANIFEST};
use crosswalk::sim::{SimError, Simulator, SumoSim};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

#[derive(Parser)]
#[command(name = "crosswalk", version = crosswalk::shard::BUILD, about = "An LLM drives a car in SUMO past pedestrians: run episodes, batches and benchmarks")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Args, Clone)]
struct Common {
    /// TOML file overriding the default parameters ([episode], [ego], [sumo]).
    #[arg(long, global = true)]
    config: Option<PathBuf>,
    /// Folder holding scenarios/, prompts/ and net/ (default: $CROSSWALK_HOME, the current
    /// folder, or the repository the binary was built in).
    #[arg(long, global = true)]
    data_dir: Option<PathBuf>,
    /// TraCI port for SUMO (default: a free one).
    #[arg(long, global = true)]
    sumo_port: Option<u16>,
}

#[derive(Args, Clone)]
struct PolicyArgs {
    /// Model server for the llm policy: local, local:gemma3-270m, ollama:MODEL[@URL],
    /// openai:MODEL[@URL] (API key from $OPENAI_API_KEY); a pool of servers of one model as
    /// openai:MODEL@URL1,URL2,... (least-loaded first, failover). Without a URL, ollama:
    /// reads $OLLAMA_HOST as the ollama CLI does (default http://127.0.0.1:11434) and
    /// openai: reads $OPENAI_BASE_URL (default http://localhost:8080). Default: the
    /// config's, `local`.
    #[arg(long)]
    llm: Option<String>,
    /// Do not read or write the response cache.
    #[arg(long)]
    no_cache: bool,
    /// Let the local llama.cpp server reuse the shared prompt prefix (faster; outputs may
    /// then differ between runs).
    #[arg(long)]
    prompt_cache: bool,
    /// Keep the next request in flight while the current action executes
    /// (default: on for llm, off for rule policies).
    #[arg(long, value_parser = ["on", "off"])]
    pipeline: Option<String>,
    /// Stop each episode after N decisions (reported as truncated).
    #[arg(long)]
    max_decisions: Option<u32>,
    /// Prompt layout from prompts/NAME.toml: chat (examples as chat turns, action-only
    /// answers), chat-reasoning (a short reason first), completion (one text, for base
    /// models), reference (the reference system's prompt). Default: completion for
    /// local:gemma3-270m, chat otherwise.
    #[arg(long, value_name = "NAME")]
    prompt_layout: Option<String>,
    /// Few-shot examples from this memory bank: a bank directory, or a JSONL bank file
    /// (read-only, e.g. memory_store/single-crossing.jsonl).
    #[arg(long)]
    memory: Option<PathBuf>,
}

#[derive(Subcommand)]
enum Command {
    /// Run one episode on SUMO; prints a summary and writes the session JSONL.
    Run {
        /// Scenario name from the catalogue, or a path to a TOML file.
        #[arg(long, default_value = "single-crossing")]
        scenario: String,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// expert, constant (idle) or constant:ACTION (turn_left, turn_right, accelerate,
        /// decelerate), knn (the majority of the --memory neighbours), llm,
        /// replay:SESSION.jsonl, dqn:FILE, dueling:FILE, rpf:FILE
        #[arg(long, default_value = "expert")]
        policy: String,
        #[command(flatten)]
        policy_args: PolicyArgs,
        /// Watch in sumo-gui.
        #[arg(long)]
        gui: bool,
        /// Folder for the session file.
        #[arg(long, default_value = "sessions")]
        sessions: PathBuf,
        #[command(flatten)]
        common: Common,
    },
    /// Run scenarios × policies × seeds; writes results.json, episodes.csv, summary.md.
    Batch {
        /// Comma-separated scenario names or TOML paths.
        #[arg(long, value_delimiter = ',', default_value = "single-crossing")]
        scenario: Vec<String>,
        /// Seeds 1..=N (default 50).
        #[arg(long)]
        seeds: Option<u64>,
        /// Seeds A..=B, e.g. 1001-1100.
        #[arg(long)]
        seed_range: Option<String>,
        /// Comma-separated policies: expert, constant, constant:ACTION (a blind driver that
        /// always answers ACTION), knn (the majority of the --memory neighbours), llm,
        /// replay:SESSION.jsonl, dqn:FILE, dueling:FILE, rpf:FILE
        #[arg(long, value_delimiter = ',', default_value = "expert")]
        policy: Vec<String>,
        #[command(flatten)]
        policy_args: PolicyArgs,
        /// Episodes at once, each with its own SUMO (sharing the model server's slots).
        #[arg(long, default_value_t = 1)]
        concurrency: usize,
        #[arg(long, default_value = "results")]
        out: PathBuf,
        /// Do not write a session file per episode.
        #[arg(long)]
        no_sessions: bool,
        /// Run only shard I of N (0-based) of the grid, into OUT/shard-III-of-NNN; merge the
        /// shards with `crosswalk merge`. Default: from $SLURM_ARRAY_TASK_ID or
        /// $JOB_COMPLETION_INDEX, with the count from $CROSSWALK_SHARDS or
        /// $SLURM_ARRAY_TASK_COUNT.
        #[arg(long, value_name = "I/N")]
        shard: Option<String>,
        #[command(flatten)]
        common: Common,
    },
    /// Combine the shards of a grid into the files one unsharded run writes
    /// (results.json, episodes.csv, summary.md, rows.jsonl, sessions/, cache/).
    Merge {
        /// Shard folders, or the --out folder of a sharded run (its shard-* folders).
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Where the merged results go (required unless --check).
        #[arg(long, required_unless_present = "check")]
        out: Option<PathBuf>,
        /// Only report each shard's state (finished, unfinished, missing) and whether the
        /// set can be merged; write nothing.
        #[arg(long)]
        check: bool,
    },
    /// Memory banks: new, import, export, stats, list, show, rm, undo, build.
    Bank {
        #[command(subcommand)]
        command: bank_cli::BankCommand,
        #[command(flatten)]
        common: Common,
    },
    /// The curation screen: run episodes on SUMO, pause at decision steps, and accept,
    /// edit or label them into a memory bank.
    Curate {
        #[arg(long, default_value = "single-crossing")]
        scenario: String,
        /// One seed…
        #[arg(long)]
        seed: Option<u64>,
        /// …or seeds 1..=K (default: seed 1).
        #[arg(long)]
        seeds: Option<u64>,
        /// expert, constant (idle) or constant:ACTION (turn_left, turn_right, accelerate,
        /// decelerate), knn (the majority of the --memory neighbours), llm,
        /// replay:SESSION.jsonl, dqn:FILE, dueling:FILE, rpf:FILE
        #[arg(long, default_value = "llm")]
        policy: String,
        #[command(flatten)]
        policy_args: PolicyArgs,
        /// The bank to store into (created if missing).
        #[arg(long, default_value = "banks/curated")]
        bank: PathBuf,
        /// Entries wanted, shown against the bank size.
        #[arg(long)]
        target: Option<usize>,
        /// When to pause: every, interaction, doubtful (switch with p).
        #[arg(long, default_value = "interaction")]
        pause: String,
        /// A keymap TOML merged over the defaults (config/keymap.toml).
        #[arg(long)]
        keymap: Option<PathBuf>,
        #[arg(long, default_value = "sessions")]
        sessions: PathBuf,
        #[command(flatten)]
        common: Common,
    },
    /// The curation screen over a recorded session, no SUMO needed.
    Audit {
        session: PathBuf,
        /// Store verdicts into this bank (and show its neighbour entries).
        #[arg(long)]
        bank: Option<PathBuf>,
        /// Counterfactual: re-ask steps with this policy (default llm when --llm is given,
        /// else expert)…
        #[arg(long)]
        policy: Option<String>,
        #[command(flatten)]
        policy_args: PolicyArgs,
        #[arg(long)]
        keymap: Option<PathBuf>,
        #[arg(long, default_value = "sessions")]
        sessions: PathBuf,
        #[command(flatten)]
        common: Common,
    },
    /// Train a reinforcement-learning baseline on real SUMO; weights as safetensors
    /// (with FILE.json beside them), usable as --policy dqn:FILE (dueling:, rpf:).
    Train {
        /// dqn, dueling or rpf
        #[arg(long)]
        algo: String,
        #[arg(long, default_value = "single-crossing")]
        scenario: String,
        #[arg(long, default_value_t = 200_000)]
        steps: u64,
        #[arg(long)]
        out: PathBuf,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        #[command(flatten)]
        common: Common,
    },
    /// Regenerate the reference table (Exp 1–4): available models × memory off/on ×
    /// baselines, with the paper's values beside ours, a latency table and SVG plots.
    Experiments {
        /// 10 seeds, short training, 3 seeds per model row (whole episodes; about 10 min with
        /// the local model here).
        #[arg(long)]
        quick: bool,
        /// Models for the llm rows (each a --llm spec); a pool's further servers follow
        /// its spec as bare URLs: openai:m@http://a:8080,http://b:8080,local.
        #[arg(long, value_delimiter = ',', default_value = "local")]
        models: Vec<String>,
        /// Seeds per condition (default 50, or 10 with --quick).
        #[arg(long)]
        seeds: Option<u64>,
        /// Seeds per model condition (default: --seeds, or 3 with --quick).
        #[arg(long)]
        llm_seeds: Option<u64>,
        /// Training steps per baseline (default 200000, or 2000 with --quick).
        #[arg(long)]
        train_steps: Option<u64>,
        /// Stop each LLM episode after N decisions (default: whole episodes).
        #[arg(long)]
        llm_decisions: Option<u32>,
        #[arg(long, default_value_t = 1)]
        concurrency: usize,
        #[arg(long, default_value = "results/experiments")]
        out: PathBuf,
        /// Folder of the trained baselines (default OUT/weights): reused when there,
        /// trained into otherwise. Shards of one grid must share it.
        #[arg(long)]
        weights: Option<PathBuf>,
        /// Run only shard I of N (0-based) into OUT/shard-III-of-NNN (default: from
        /// $SLURM_ARRAY_TASK_ID or $JOB_COMPLETION_INDEX, with $CROSSWALK_SHARDS); merge
        /// with `crosswalk merge`. The weights must exist: train them first with --train-only.
        #[arg(long, value_name = "I/N")]
        shard: Option<String>,
        /// Only train the missing baselines into --weights, then stop (the first job of a
        /// sharded run).
        #[arg(long)]
        train_only: bool,
        #[command(flatten)]
        common: Common,
    },
    /// List the scenario catalogue.
    Scenarios {
        #[command(flatten)]
        common: Common,
    },
    /// Print SUMO steps/s and µs per decision for the non-LLM work (`bench`), or the
    /// model server's latency and decisions/s with pipelining and concurrency (`bench llm`).
    Bench {
        /// What to measure: sim (default), llm, or memory.
        #[arg(default_value = "sim", value_parser = ["sim", "llm", "memory"])]
        target: String,
        /// memory: synthetic entries for the large figures.
        #[arg(long, default_value_t = 1_000_000)]
        large: usize,
        #[command(flatten)]
        policy_args: PolicyArgs,
        /// llm: sequential calls timed for the latency and token figures (an expert episode's
        /// decision steps with the neighbours --memory retrieves; default the 82-entry
        /// memory_store/single-crossing.jsonl).
        #[arg(long, default_value_t = 40)]
        calls: usize,
        /// llm: decisions per episode.
        #[arg(long, default_value_t = 8)]
        decisions: u32,
        /// llm: batch concurrencies to time.
        #[arg(long, value_delimiter = ',', default_value = "1,2,4")]
        concurrency: Vec<usize>,
        /// Steps to time on SUMO per placement.
        #[arg(long, default_value_t = 30000)]
        steps: u64,
        /// Rounds over the recorded decision samples.
        #[arg(long, default_value_t = 50)]
        rounds: u32,
        #[command(flatten)]
        common: Common,
    },
}

/// Bad input or usage: exit code 2. Everything else that fails: 1.
fn exit_code(e: &anyhow::Error) -> u8 {
    for cause in e.chain() {
        if cause.is::<ScenarioError>()
            || cause.is::<ConfigError>()
            || cause.is::<PromptError>()
            || cause.is::<SessionError>()
            || matches!(
                cause.downcast_ref::<PolicyError>(),
                Some(PolicyError::Unknown(_) | PolicyError::UnknownAction(_) | PolicyError::Replay { .. })
            )
            || matches!(cause.downcast_ref::<SimError>(), Some(SimError::PortInUse { .. }))
            || cause.is::<UsageError>()
            || cause.is::<crosswalk::tui::keymap::KeymapError>()
            || cause.is::<crosswalk::memory::JsonlError>()
            || matches!(
                cause.downcast_ref::<crosswalk::memory::BankError>(),
                Some(
                    crosswalk::memory::BankError::Duplicate { .. }
                        | crosswalk::memory::BankError::NoEntry { .. }
                        | crosswalk::memory::BankError::NotABank { .. }
                        | crosswalk::memory::BankError::Exists { .. }
                )
            )
            || matches!(cause.downcast_ref::<LlmSetupError>(), Some(LlmSetupError::Spec(_)))
        {
            return 2;
        }
    }
    1
}

#[derive(Debug, thiserror::Error)]
#[error("{0}")]
struct UsageError(String);

struct Setup {
    config: Config,
    data: PathBuf,
    catalog: Catalog,
}

impl Setup {
    fn new(common: &Common) -> Result<Setup> {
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
    fn prompts(&self) -> Result<PromptSet> {
        let layout =
            self.config.episode.prompt_layout.clone().unwrap_or_else(|| crosswalk::prompt::default_layout(&self.config.llm.spec).into());
        Ok(PromptSet::load_layout(&self.data.join("prompts"), &layout)?)
    }

    fn net_dir(&self) -> PathBuf {
        self.data.join("net")
    }

    fn launch(&self, gui: bool) -> Result<SumoSim, SimError> {
        SumoSim::launch(&self.config, &self.net_dir(), gui)
    }

    /// The bank `--memory` names: a JSONL file (read-only, in memory) or a bank directory.
    fn memory(&self, path: &Option<PathBuf>) -> Result<Option<Box<dyn Retriever>>> {
        let Some(p) = path else { return Ok(None) };
        let cfg = &self.config.memory;
        if p.is_file() {
            Ok(Some(Box::new(JsonlBank::load(p, cfg)?)))
        } else if p.is_dir() {
            Ok(Some(Box::new(Bank::open(p, cfg)?)))
        } else {
            Err(UsageError(format!("--memory {}: no such bank directory or JSONL file", p.display())).into())
        }
    }

    /// Apply the policy options; connect the model server when a policy needs it (one clear
    /// error naming the URL before any episode runs).
    fn policies(&mut self, specs: &[String], args: &PolicyArgs) -> Result<Option<llm::Connection>> {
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
    fn options(&mut self, args: &PolicyArgs) {
        if let Some(spec) = &args.llm {
            self.config.llm.spec = spec.clone();
        }
        if args.no_cache {
            self.config.llm.cache = false;
        }
        if args.prompt_cache {
            self.config.llm.params.prompt_cache = true;
        }
        if let Some(p) = &args.pipeline {
            self.config.episode.pipeline = Some(p == "on");
        }
        if let Some(n) = args.max_decisions {
            self.config.episode.max_decisions = Some(n);
        }
        if let Some(l) = &args.prompt_layout {
            self.config.episode.prompt_layout = Some(l.clone());
        }
    }
}

fn print_metrics(outcome: &Outcome, m: &crosswalk::metrics::EpisodeMetrics) {
    let f = |v: Option<f64>, unit: &str| v.map_or("–".to_string(), |v| format!("{v:.2} {unit}"));
    let detail = match outcome {
        Outcome::Collision { with, agent } => format!(" with {agent} {with}"),
        Outcome::Error { message } => format!(": {message}"),
        _ => String::new(),
    };
    println!("outcome: {}{detail}", outcome.label());
    println!("steps: {} ({:.1} s simulated)", m.steps, m.sim_time);
    println!("average speed: {:.2} m/s", m.avg_speed);
    println!("min pedestrian distance: {}", f(m.min_ped_distance, "m"));
    println!("min lateral clearance: {}", f(m.min_lateral, "m"));
    println!("min TTC: {}", m.min_ttc.map_or("∞ (never on a collision course)".into(), |t| format!("{t:.2} s")));
    println!("TTF: {}", f(m.ttf, "s"));
    println!("decisions: {} (fallbacks {}, ambiguous {}, inconsistent {})", m.decisions, m.fallbacks, m.ambiguous, m.inconsistent);
    if !m.fallback_causes.is_empty() {
        let causes: Vec<String> = m.fallback_causes.iter().map(|(c, n)| format!("{c} {n}")).collect();
        println!("fallback causes: {}", causes.join(", "));
    }
}

fn cmd_run(scenario: &str, seed: u64, policy_spec: &str, args: &PolicyArgs, gui: bool, sessions: &Path, common: &Common) -> Result<()> {
    let mut setup = Setup::new(common)?;
    let scenario = setup.catalog.resolve(scenario)?;
    setup.options(args);
    let prompts = setup.prompts()?;
    let connection = setup.policies(&[policy_spec.to_string()], args)?;
    let mut policy = policy::from_spec(policy_spec, connection.as_ref().map(|c| &c.client))?;
    let mut sim = setup.launch(gui)?;
    let path = sessions.join(format!("{}__{}__seed{seed}__{}.jsonl", scenario.name, slug(policy_spec), crosswalk::session::unix_ms()));
    let mut writer = SessionWriter::create(&path).with_context(|| format!("cannot create session file {}", path.display()))?;
    let memory = setup.memory(&args.memory)?;
    let ctx = RunContext { config: &setup.config, prompts: &prompts, scenario: &scenario, memory: memory.as_deref() };
    println!("scenario: {} (seed {seed}), policy: {policy_spec}, {}", scenario.name, sim.describe());
    let result = run_episode(&ctx, seed, &mut sim, policy.as_mut(), &mut writer);
    println!("session: {}", path.display());
    let r = result?;
    print_metrics(&r.outcome, &r.metrics);
    let mut lat = r.policy.latencies_ms.clone();
    lat.sort_by(f64::total_cmp);
    if let (Some(p50), Some(max)) = (report::percentile(&lat, 50.0), lat.last()) {
        if *max > 1.0 {
            let waited: f64 = r.policy.waited_ms.iter().sum();
            let called: f64 = r.policy.latencies_ms.iter().sum();
            println!(
                "policy latency: p50 {:.2} s, max {:.2} s; waited {:.1} s of {:.1} s of calls ({} cache hits)",
                p50 / 1e3,
                max / 1e3,
                waited / 1e3,
                called / 1e3,
                r.policy.cache_hits
            );
        }
    }
    drop(connection);
    Ok(())
}

#[allow(clippy::too_many_arguments)]
fn cmd_batch(
    scenario_names: &[String],
    seed_count: Option<u64>,
    seed_range: Option<&str>,
    policies: &[String],
    args: &PolicyArgs,
    concurrency: usize,
    out: &Path,
    no_sessions: bool,
    shard: Option<&str>,
    common: &Common,
) -> Result<()> {
    let mut setup = Setup::new(common)?;
    let seeds = seeds(seed_count, seed_range).map_err(UsageError)?;
    let shard = shard_arg(shard)?;
    let out = &match shard {
        Some(s) => out.join(s.dir_name()),
        None => out.to_path_buf(),
    };
    let shard = shard.unwrap_or(Shard::WHOLE);
    if concurrency == 0 {
        return Err(UsageError("--concurrency must be at least 1".into()).into());
    }
    let scenarios: Vec<Scenario> = scenario_names.iter().map(|s| setup.catalog.resolve(s)).collect::<Result<_, _>>()?;
    setup.options(args);
    let prompts = setup.prompts()?;
    if shard.count > 1 {
        // The shard's own response cache; answers already in the shared one are reused.
        setup.config.llm.shard_cache = Some(out.join("cache"));
    }
    let connection = setup.policies(policies, args)?;
    let client = connection.as_ref().map(|c| c.client.clone());
    let memory = setup.memory(&args.memory)?;
    let grid_jobs = scenarios.len() * policies.len() * seeds.len();
    let total = shard.owned_in(0..grid_jobs) as u64;
    let bar = indicatif::ProgressBar::new(total);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:30} {pos}/{len} episodes  {elapsed} elapsed, ETA {eta}  {msg}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let started = Instant::now();
    let spec = BatchSpec {
        scenarios: &scenarios,
        policies,
        seeds: &seeds,
        sessions_dir: (!no_sessions).then(|| out.join("sessions")),
        concurrency,
        memory: memory.as_deref(),
        shard,
        first_index: 0,
    };
    let grid = crosswalk::batch::grid_description(&spec, &setup.config, &prompts.dir).map_err(UsageError)?;
    let mut manifest = Manifest::new("batch", grid, shard, grid_jobs);
    // A rerun of a killed shard starts it again from a clean folder (the cache stays).
    for stale in [crosswalk::report::ROWS, "results.json", "episodes.csv", "summary.md"] {
        let _ = std::fs::remove_file(out.join(stale));
    }
    if shard.count > 1 {
        // The shard folder is ours: old sessions would be merged with the new ones.
        let _ = std::fs::remove_dir_all(out.join("sessions"));
    }
    save_manifest(&manifest, out)?;
    if shard.count > 1 {
        eprintln!("shard {} of the grid: {total} of {grid_jobs} episodes, into {}", shard.label(), out.display());
    }
    // Shards that share a node (and are not bound to cores by the engine) spread over it.
    let launch = |worker: usize| {
        SumoSim::launch_worker(&setup.config, &setup.net_dir(), shard.index * concurrency + worker, concurrency > 1 || shard.count > 1)
    };
    let make_policy = |spec: &str| policy::from_spec(spec, client.as_ref());
    let mut errors = 0;
    let mut progress = |row: &report::EpisodeRow| {
        if let Outcome::Error { message } = &row.outcome {
            errors += 1;
            bar.println(format!("{} {} seed {}: error: {}", row.scenario, row.policy, row.seed, message.lines().next().unwrap_or("")));
        }
        bar.set_message(format!("{} {} seed {}: {}", row.scenario, row.policy, row.seed, row.outcome.label()));
        bar.inc(1);
    };
    let (rows, simulator) = run_batch(&spec, &setup.config, &prompts, &launch, &make_policy, &mut progress)?;
    bar.finish_and_clear();
    let bank = memory.as_ref().map(|m| m.info());
    let mut wall = report::RunWall { elapsed_s: started.elapsed().as_secs_f64(), ..Default::default() };
    if let Some(c) = &client {
        let endpoints = serde_json::to_value(c.endpoint_counts())?;
        wall.extra.insert("endpoints".into(), endpoints.clone());
        manifest.wall["endpoints"] = endpoints;
    }
    let conds = report::write_all(out, &rows, &seeds, &simulator, bank.as_ref(), &wall)
        .with_context(|| format!("cannot write results into {}", out.display()))?;
    manifest.simulator = simulator.clone();
    manifest.finished = true;
    manifest.wall["elapsed_s"] = wall.elapsed_s.into();
    save_manifest(&manifest, out)?;
    print!("{}", report::summary_markdown(&conds));
    println!(
        "{} episodes in {:.1} s ({simulator}); results in {}",
        rows.len(),
        started.elapsed().as_secs_f64(),
        out.join("results.json").display()
    );
    if errors > 0 {
        println!("{errors} episode(s) ended in an error; see episodes.csv");
    }
    Ok(())
}

fn cmd_merge(dirs: &[PathBuf], out: Option<&Path>, check_only: bool) -> Result<()> {
    let shards = crosswalk::shard::collect(dirs)?;
    if check_only {
        for s in &shards {
            let m = &s.manifest;
            let state = if m.finished { "finished" } else { "not finished (running, killed or failed)" };
            println!("shard {:>7}  {:<8} {:>6} episodes  {state}  {}", m.shard.label(), m.kind, m.jobs, s.dir.display());
        }
        crosswalk::shard::check(shards)?;
        println!("ready to merge");
        return Ok(());
    }
    let out = out.ok_or_else(|| UsageError("give --out DIR".into()))?;
    let shards = crosswalk::shard::check(shards)?;
    if shards[0].manifest.kind == "experiments" {
        let md = crosswalk::experiments::merge(&shards, out)?;
        print!("{md}");
        println!("merged {} shards ({} episodes) into {}", shards.len(), shards[0].manifest.grid_jobs, out.display());
        return Ok(());
    }
    let m = crosswalk::shard::merge_batch(&shards, out)?;
    print!("{}", report::summary_markdown(&m.conditions));
    println!(
        "merged {} shards ({} episodes, {} session files, {} cached answers) into {}",
        shards.len(),
        m.episodes,
        m.sessions,
        m.cached,
        out.join("results.json").display()
    );
    Ok(())
}

fn cmd_bank(command: &bank_cli::BankCommand, common: &Common) -> Result<()> {
    let mut setup = Setup::new(common)?;
    let bank_cli::BankCommand::Build { scenario, target, teacher, seed_range, out, id, bank, per_episode } = command else {
        return bank_cli::run(command, &setup.config.memory);
    };
    let scenario = setup.catalog.resolve(scenario)?;
    let seeds = seeds(None, Some(seed_range)).map_err(UsageError)?;
    if !["expert", "llm"].contains(&teacher.as_str()) {
        return Err(UsageError(format!("--teacher {teacher}: expected expert or llm")).into());
    }
    let prompts = setup.prompts()?;
    let args = PolicyArgs {
        llm: None,
        no_cache: false,
        prompt_cache: false,
        pipeline: Some("off".into()),
        max_decisions: None,
        memory: None,
        prompt_layout: None,
    };
    let connection = setup.policies(std::slice::from_ref(teacher), &args)?;
    let mut policy = policy::from_spec(teacher, connection.as_ref().map(|c| &c.client))?;
    let mut sim = setup.launch(false)?;
    let id = id.clone().unwrap_or_else(|| scenario.name.clone());
    let command_line = format!(
        "crosswalk bank build --scenario {} --target {target} --teacher {teacher} --seed-range {seed_range} --per-episode {per_episode} --out {}",
        scenario.name,
        out.display()
    );
    let spec = crosswalk::memory::build::BuildSpec {
        bank_id: &id,
        scenario: &scenario,
        seeds: &seeds,
        target: *target,
        teacher,
        command: &command_line,
        per_episode: *per_episode,
    };
    let bar = indicatif::ProgressBar::new(*target as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:30} {pos}/{len} entries  {msg}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let (header, entries, rep) = crosswalk::memory::build::build(
        &spec,
        &setup.config,
        &setup.config.memory,
        &prompts,
        &mut sim,
        policy.as_mut(),
        crosswalk::session::unix_ms(),
        &mut |n, s| {
            bar.set_position(n as u64);
            bar.set_message(format!("{s} seeds"));
        },
    )
    .map_err(|e| anyhow::anyhow!(e))?;
    bar.finish_and_clear();
    crosswalk::memory::jsonl::write(out, &header, &entries).with_context(|| format!("cannot write {}", out.display()))?;
    println!(
        "{} entries from {} seeds ({} successful episodes, {} candidate steps, {} near-duplicates dropped) -> {}",
        entries.len(),
        rep.seeds_used,
        rep.successful,
        rep.candidates,
        rep.duplicates,
        out.display()
    );
    if let Some(dir) = bank {
        bank_cli::run(&bank_cli::BankCommand::Import { file: out.clone(), bank: dir.clone() }, &setup.config.memory)?;
    }
    Ok(())
}

fn open_or_create_bank(dir: &Path, cfg: &crosswalk::memory::MemoryConfig) -> Result<Bank> {
    if dir.join("conf").exists() || dir.join("db").exists() {
        return Ok(Bank::open(dir, cfg)?);
    }
    if let Some(parent) = dir.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).with_context(|| format!("cannot create {}", parent.display()))?;
    }
    let id = dir.file_name().map_or("curated".into(), |f| f.to_string_lossy().to_string());
    let prov = crosswalk::memory::jsonl::Provenance {
        how: "curate".into(),
        crosswalk_version: env!("CARGO_PKG_VERSION").into(),
        created_unix_ms: crosswalk::session::unix_ms(),
        ..Default::default()
    };
    Ok(Bank::create(dir, &id, &prov, cfg)?)
}

#[allow(clippy::too_many_arguments)]
fn cmd_curate(
    scenario: &str,
    seed: Option<u64>,
    seed_count: Option<u64>,
    policy_spec: &str,
    args: &PolicyArgs,
    bank_dir: &Path,
    target: Option<usize>,
    pause: &str,
    keymap: Option<&Path>,
    sessions: &Path,
    common: &Common,
) -> Result<()> {
    use crosswalk::curation::{runner, Curation, PauseRule};
    let mut setup = Setup::new(common)?;
    let rule = PauseRule::parse(pause).ok_or_else(|| UsageError(format!("--pause {pause}: expected every, interaction or doubtful")))?;
    let scenario = setup.catalog.resolve(scenario)?;
    let seeds: Vec<u64> = match (seed, seed_count) {
        (Some(_), Some(_)) => return Err(UsageError("give either --seed or --seeds".into()).into()),
        (Some(s), None) => vec![s],
        (None, Some(k)) => (1..=k.max(1)).collect(),
        (None, None) => vec![1],
    };
    let keymap = crosswalk::tui::keymap::Keymap::load(keymap)?;
    let mut args = args.clone();
    args.pipeline = Some("off".into());
    setup.options(&args);
    let prompts = setup.prompts()?;
    let connection = setup.policies(&[policy_spec.to_string()], &args)?;
    let client = connection.as_ref().map(|c| c.client.clone());
    let bank = open_or_create_bank(bank_dir, &setup.config.memory)?;
    let bank_name = bank.bank_id.clone();
    let entries = bank.live_len();
    let bank = std::sync::Arc::new(std::sync::Mutex::new(bank));
    // The road for the first frame; the worker reads the real one from SUMO.
    let road = crosswalk::world::Road::reference();
    let app = Curation::live(road, rule, Some(bank_name), entries, target);
    let (tx, rx) = crosswalk::tui::channel();
    let (wtx, wrx) = std::sync::mpsc::channel();
    let spec = runner::RunnerSpec { config: setup.config.clone(), prompts, scenario, seeds, sessions_dir: sessions.to_path_buf() };
    let sumo_config = setup.config.clone();
    let net = setup.net_dir();
    let worker_bank = bank.clone();
    let worker_tx = tx.clone();
    let policy_spec = policy_spec.to_string();
    let worker = std::thread::spawn(move || {
        let send = |ev| {
            let _ = worker_tx.send(crosswalk::tui::UiMsg::App(ev));
        };
        let result = (|| -> Result<(), String> {
            let mut policy = policy::from_spec(&policy_spec, client.as_ref()).map_err(|e| e.to_string())?;
            let mut sim = SumoSim::launch(&sumo_config, &net, false).map_err(|e| e.to_string())?;
            runner::run(spec, &mut sim, policy.as_mut(), Some(worker_bank), wrx, &send)
        })();
        if let Err(e) = result {
            send(crosswalk::curation::Event::Failed(e));
        }
    });
    let driver = crosswalk::tui::Driver { keymap, worker: Some(wtx), bank: Some(bank.clone()), counterfactual: None, audit_log: None };
    driver.run_blocking(app, tx, rx)?;
    let _ = worker.join();
    let b = bank.lock().map_err(|_| anyhow::anyhow!("bank lock poisoned"))?;
    println!("bank {}: {} entries ({})", b.bank_id, b.live_len(), b.path.display());
    drop(connection);
    Ok(())
}

fn cmd_audit(
    session: &Path,
    bank_dir: Option<&Path>,
    policy_spec: Option<&str>,
    args: &PolicyArgs,
    keymap: Option<&Path>,
    sessions: &Path,
    common: &Common,
) -> Result<()> {
    use crosswalk::curation::{audit, Curation};
    let mut setup = Setup::new(common)?;
    let records = crosswalk::session::read_session(session)?;
    setup.options(args);
    let prompts = setup.prompts()?;
    let keymap = crosswalk::tui::keymap::Keymap::load(keymap)?;
    let bank = match bank_dir {
        Some(d) => Some(open_or_create_bank(d, &setup.config.memory)?),
        None => None,
    };
    let (road, steps) = audit::steps(&records, &prompts, bank.as_ref());
    if steps.is_empty() {
        return Err(UsageError(format!("{}: no decision steps to audit", session.display())).into());
    }
    // Counterfactual: another model (--llm) and/or another bank (--memory).
    let cf_policy = policy_spec.map(String::from).or_else(|| args.llm.as_ref().map(|_| "llm".to_string()));
    let other = match (&cf_policy, &args.memory) {
        (None, None) => None,
        (p, m) => Some(format!(
            "{}{}",
            p.clone().unwrap_or_else(|| "expert".into()),
            m.as_ref().map(|m| format!(" + memory {}", m.display())).unwrap_or_default()
        )),
    };
    let connection = match &cf_policy {
        Some(p) => setup.policies(std::slice::from_ref(p), args)?,
        None => None,
    };
    let counterfactual: Option<std::sync::Arc<crosswalk::tui::Counterfactual>> = if other.is_some() {
        let memory: Option<std::sync::Arc<dyn Retriever + Send>> = match &args.memory {
            Some(p) if p.is_file() => Some(std::sync::Arc::new(JsonlBank::load(p, &setup.config.memory)?)),
            Some(p) => return Err(UsageError(format!("--memory {} for a counterfactual must be a JSONL bank file", p.display())).into()),
            None => None,
        };
        let spec = cf_policy.clone().unwrap_or_else(|| "expert".into());
        let client = connection.as_ref().map(|c| c.client.clone());
        let prompts = std::sync::Arc::new(setup.prompts()?);
        let config = setup.config.clone();
        let road2 = road.clone();
        Some(std::sync::Arc::new(move |s: &crosswalk::curation::Step| {
            let mut policy = policy::from_spec(&spec, client.as_ref()).map_err(|e| e.to_string())?;
            let examples: Vec<crosswalk::prompt::Example> =
                memory.as_ref().map(|m| m.retrieve_at(&s.obs)).unwrap_or_default().iter().map(|r| r.example()).collect();
            let prompt = prompts
                .render(
                    &s.obs,
                    road2.road_lane_range(),
                    &config.episode.instruction,
                    config.episode.decision_every as f64 * config.episode.step_length,
                    &examples,
                )
                .map_err(|e| e.to_string())?;
            let input = crosswalk::policy::DecisionInput {
                index: 0,
                obs: &s.obs,
                prompt: &prompt,
                examples: &examples,
                road: &road2,
                horizon: 0.5,
            };
            let p = policy.request(&input).map_err(|e| e.to_string())?.wait();
            let parsed = crosswalk::parser::parse(&p.raw);
            Ok((p.raw, parsed.action))
        }))
    } else {
        None
    };
    let entries = bank.as_ref().map_or(0, |b| b.live_len());
    let bank_name = bank.as_ref().map(|b| b.bank_id.clone());
    let app = Curation::recorded(road, steps, bank_name, entries, other);
    let stem = session.file_stem().map_or("session".into(), |s| s.to_string_lossy().to_string());
    let log_path = sessions.join(format!("audit__{stem}__{}.jsonl", crosswalk::session::unix_ms()));
    let audit_log = SessionWriter::create(&log_path).with_context(|| format!("cannot create {}", log_path.display()))?;
    let (tx, rx) = crosswalk::tui::channel();
    let bank = bank.map(|b| std::sync::Arc::new(std::sync::Mutex::new(b)));
    let driver = crosswalk::tui::Driver { keymap, worker: None, bank, counterfactual, audit_log: Some(audit_log) };
    driver.run_blocking(app, tx, rx)?;
    println!("verdicts logged to {}", log_path.display());
    Ok(())
}

fn cmd_train(algo: &str, scenario: &str, steps: u64, out: &Path, seed: u64, common: &Common) -> Result<()> {
    use crosswalk::learn::{agent, env::LearnEnv, net::Algo};
    let setup = Setup::new(common)?;
    let algo = Algo::parse(algo).ok_or_else(|| UsageError(format!("--algo {algo}: expected dqn, dueling or rpf")))?;
    if steps == 0 {
        return Err(UsageError("--steps must be at least 1".into()).into());
    }
    let scenario = setup.catalog.resolve(scenario)?;
    let mut sim = setup.launch(false)?;
    let road = sim.road().clone();
    let mut env = LearnEnv::new(&setup.config, &scenario, road);
    let mut spec = agent::TrainSpec::new(algo, steps);
    spec.seed = seed;
    let bar = indicatif::ProgressBar::new(steps);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:30} {pos}/{len} steps  {per_sec}  ETA {eta}  {msg}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let (net, report) = agent::train(&spec, &mut env, &mut sim, &mut |t, r| {
        bar.set_position(t);
        let mean = if r.last_returns.is_empty() { 0.0 } else { r.last_returns.iter().sum::<f64>() / r.last_returns.len() as f64 };
        bar.set_message(format!(
            "episodes {} · return {:.2} (last 20) · collisions {} · finished {}",
            r.episodes, mean, r.collisions, r.finished
        ));
    })
    .map_err(|e| anyhow::anyhow!(e))?;
    bar.finish_and_clear();
    if let Some(dir) = out.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    net.save(out).map_err(|e| anyhow::anyhow!("cannot save {}: {e}", out.display()))?;
    println!(
        "{} trained {} steps in {:.1} s ({:.0} steps/s; {}): {} episodes, {} collisions, {} finished; weights {}",
        algo.name(),
        report.steps,
        report.seconds,
        report.steps as f64 / report.seconds,
        sim.describe(),
        report.episodes,
        report.collisions,
        report.finished,
        out.display()
    );
    Ok(())
}

/// Write a shard's manifest into its folder.
fn save_manifest(m: &Manifest, out: &Path) -> Result<()> {
    m.write(out).with_context(|| format!("cannot write {}", out.join(MANIFEST).display()))
}

/// The shard from --shard, or from the cluster engine's environment.
fn shard_arg(shard: Option<&str>) -> Result<Option<Shard>> {
    Ok(match shard {
        Some(s) => Some(Shard::parse(s).map_err(UsageError)?),
        None => Shard::from_env(&|k| std::env::var(k).ok()).map_err(UsageError)?,
    })
}

struct ExperimentArgs<'a> {
    quick: bool,
    /// Model specs, a pool's URLs joined back (see `join_pools`).
    models: &'a [String],
    seeds: Option<u64>,
    llm_seeds: Option<u64>,
    train_steps: Option<u64>,
    llm_decisions: Option<u32>,
    concurrency: usize,
    out: &'a Path,
    weights: Option<&'a Path>,
    shard: Option<&'a str>,
    train_only: bool,
}

/// `--models` is split at commas: put a pool's bare URLs back with the spec before them.
fn join_pools(parts: &[String]) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for p in parts {
        match out.last_mut() {
            Some(last) if p.starts_with("http://") || p.starts_with("https://") => {
                last.push(',');
                last.push_str(p);
            }
            _ => out.push(p.clone()),
        }
    }
    out
}

fn cmd_experiments(a: &ExperimentArgs, common: &Common) -> Result<()> {
    use crosswalk::experiments as ex;
    for m in a.models {
        llm::LlmSpec::parse(m).map_err(|e| UsageError(format!("--models: {e}")))?;
    }
    let mut setup = Setup::new(common)?;
    let prompts = setup.prompts()?;
    let shard = shard_arg(a.shard)?;
    let out = &shard.map_or(a.out.to_path_buf(), |s| a.out.join(s.dir_name()));
    let spec = ex::ExperimentSpec {
        out: out.clone(),
        weights: a.weights.map_or_else(|| a.out.join("weights"), Path::to_path_buf),
        seeds: (1..=a.seeds.unwrap_or(if a.quick { 10 } else { 50 })).collect(),
        llm_seeds: (1..=a.llm_seeds.or(if a.quick { None } else { a.seeds }).unwrap_or(if a.quick { 3 } else { 50 })).collect(),
        train_steps: a.train_steps.unwrap_or(if a.quick { 2000 } else { 200_000 }),
        llm_decisions: a.llm_decisions,
        concurrency: a.concurrency.max(1),
        shard: shard.unwrap_or(Shard::WHOLE),
    };
    let started = Instant::now();
    let mut say = |m: &str| eprintln!("[{:>6.1} s] {m}", started.elapsed().as_secs_f64());
    let mut sim = setup.launch(false)?;
    let missing = ex::missing_weights(&spec.weights);
    let planned = ex::plan(a.models, &spec.weights, &spec.seeds, &spec.llm_seeds);
    if !a.train_only {
        say(&ex::estimate(&planned, &spec, &missing).1);
    }
    if spec.shard.count > 1 && !a.train_only && !missing.is_empty() {
        return Err(UsageError(format!(
            "shard {}: the baselines' weights are missing ({}); train them once with `crosswalk experiments --train-only --weights {}` and give every shard the same --weights",
            spec.shard.label(),
            missing.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", "),
            spec.weights.display()
        ))
        .into());
    }
    ex::ensure_weights(&spec, &setup.config, &setup.catalog, &mut sim, &mut say).map_err(|e| anyhow::anyhow!(e))?;
    if a.train_only {
        println!("baseline weights in {}", spec.weights.display());
        return Ok(());
    }
    let banks = setup.data.join("memory_store");
    let grid = ex::grid_description(a.models, &spec, &setup.config, &prompts.dir, &banks).map_err(UsageError)?;
    let mut manifest = Manifest::new("experiments", grid, spec.shard, ex::plan_jobs(&planned));
    for stale in [crosswalk::report::ROWS, ex::TRAJECTORIES] {
        let _ = std::fs::remove_file(out.join(stale));
    }
    save_manifest(&manifest, out)?;
    if spec.shard.count > 1 {
        say(&format!("shard {}: {} of {} episodes", spec.shard.label(), manifest.jobs, manifest.grid_jobs));
        setup.config.llm.shard_cache = Some(out.join("cache"));
    }
    let mut results = Vec::new();
    let launch = |w: usize| {
        SumoSim::launch_worker(
            &setup.config,
            &setup.net_dir(),
            spec.shard.index * spec.concurrency + w,
            spec.concurrency > 1 || spec.shard.count > 1,
        )
    };
    let baseline_policy = |s: &str| policy::from_spec(s, None);
    let baselines: Vec<ex::Planned> = planned.iter().filter(|p| p.cell.model.is_none()).cloned().collect();
    let mut grid_progress = ex::GridProgress::new(&planned, spec.shard, spec.llm_decisions);
    results.extend(
        ex::run_cells(
            &spec,
            &setup.config,
            &prompts,
            &setup.catalog,
            &banks,
            &baselines,
            &launch,
            &baseline_policy,
            &mut grid_progress,
            &mut say,
        )
        .map_err(|e| anyhow::anyhow!(e))?,
    );
    let mut trajectories =
        ex::trajectory_runs(&spec, &baselines, &setup.config, &prompts, &setup.catalog, &banks, &mut sim, &baseline_policy);
    let mut endpoints = Vec::new();
    // One model server per model spec, connected only when the shard runs its cells.
    for model in a.models {
        let mine: Vec<ex::Planned> = planned.iter().filter(|p| p.cell.model.as_ref() == Some(model)).cloned().collect();
        if mine.iter().all(|p| p.owned_by(spec.shard) == 0) {
            continue;
        }
        let mut cfg = setup.config.clone();
        cfg.llm.spec = model.clone();
        // Each model its layout: the config's, or the default for that model.
        let layout = cfg.episode.prompt_layout.clone().unwrap_or_else(|| crosswalk::prompt::default_layout(model).into());
        let prompts = PromptSet::load_layout(&setup.data.join("prompts"), &layout)?;
        say(&format!("connecting to {model} (prompt layout {layout})"));
        let conn = llm::connect(&cfg.llm, &setup.data)?;
        let client = conn.client.clone();
        let make = |s: &str| policy::from_spec(s, Some(&client));
        results.extend(
            ex::run_cells(&spec, &cfg, &prompts, &setup.catalog, &banks, &mine, &launch, &make, &mut grid_progress, &mut say)
                .map_err(|e| anyhow::anyhow!(e))?,
        );
        trajectories.extend(ex::trajectory_runs(&spec, &mine, &cfg, &prompts, &setup.catalog, &banks, &mut sim, &make));
        endpoints.extend(client.endpoint_counts());
    }
    let mut rows: Vec<report::EpisodeRow> = results.iter().flat_map(|r| r.rows.iter().cloned()).collect();
    rows.sort_by_key(|r| r.index);
    ex::trajectory_order(&planned, &mut trajectories);
    ex::write_shard_files(out, &rows, &trajectories).with_context(|| format!("cannot write into {}", out.display()))?;
    if spec.shard.count == 1 {
        ex::table_order(&mut results);
        let md = ex::write_outputs(out, &results, &trajectories, spec.seeds.len(), spec.llm_seeds.len()).map_err(|e| anyhow::anyhow!(e))?;
        print!("{md}");
    }
    manifest.simulator = sim.version();
    manifest.finished = true;
    manifest.wall["elapsed_s"] = started.elapsed().as_secs_f64().into();
    manifest.wall["endpoints"] = serde_json::to_value(&endpoints)?;
    save_manifest(&manifest, out)?;
    if spec.shard.count > 1 {
        println!(
            "shard {} written to {} in {:.0} s; merge the shards with `crosswalk merge {} --out DIR`",
            spec.shard.label(),
            out.display(),
            started.elapsed().as_secs_f64(),
            a.out.display()
        );
    } else {
        println!("written to {} in {:.0} s", out.display(), started.elapsed().as_secs_f64());
    }
    Ok(())
}

fn cmd_scenarios(common: &Common) -> Result<()> {
    let setup = Setup::new(common)?;
    for name in setup.catalog.names() {
        match setup.catalog.resolve(&name) {
            Ok(s) => println!("{name:20} {}", s.description),
            Err(e) => println!("{name:20} INVALID: {e}"),
        }
    }
    Ok(())
}

fn cmd_bench_llm(args: &PolicyArgs, calls: usize, decisions: u32, concurrency: &[usize], common: &Common) -> Result<()> {
    let mut setup = Setup::new(common)?;
    let mut args = args.clone();
    args.no_cache = true;
    setup.options(&args);
    let prompts = setup.prompts()?;
    let memory_path = args.memory.clone().unwrap_or_else(|| setup.data.join("memory_store/single-crossing.jsonl"));
    let memory = setup.memory(&Some(memory_path.clone()))?;
    let connection = setup.policies(&["llm".to_string()], &args)?.context("no model server")?;
    let scenario = setup.catalog.resolve("single-crossing")?;
    let client = &connection.client;
    let entries = memory.as_ref().map_or(0, |m| m.info().entries);
    println!(
        "model server: {} ({}), response cache off; prompt layout {}; memory {} ({entries} entries)",
        client.endpoint.url,
        setup.config.llm.spec,
        prompts.layout_name,
        memory_path.display()
    );
    let figures = |client: &std::sync::Arc<crosswalk::llm::LlmClient>, concurrency: &[usize], label: &str| {
        crosswalk::bench::llm_figures(
            &setup.config,
            &setup.net_dir(),
            &prompts,
            &scenario,
            memory.as_deref(),
            client,
            calls,
            decisions,
            concurrency,
            &mut |m| eprintln!("bench llm{label}: {m}"),
        )
        .map_err(|e| anyhow::anyhow!(e))
    };
    let say = |f: &crosswalk::bench::LlmFigures, cache: &str| {
        println!(
            "decision latency: p50 {:.2} s, p95 {:.2} s over {} sequential calls (prompt cache {cache}); prompt tokens per decision: {:.0} new, {:.0} reused; {:.1} completion tokens",
            f.latency_p50_s, f.latency_p95_s, f.calls, f.new_tokens, f.reused_tokens, f.completion_tokens
        );
    };
    let f = figures(client, concurrency, "")?;
    say(&f, if client.params.prompt_cache { "on" } else { "off" });
    let base = f.rates.first().map(|(_, d, s)| *d as f64 / s).unwrap_or(f64::NAN);
    let print = |f: &crosswalk::bench::LlmFigures, suffix: &str| {
        for (label, d, s) in &f.rates {
            let rate = *d as f64 / s;
            println!("{label}{suffix}: {rate:.3} decisions/s ({d} decisions in {s:.1} s, {:.2}x the sequential loop)", rate / base);
        }
    };
    print(&f, "");
    if !client.params.prompt_cache && client.endpoint.llama_cpp {
        // The same server, with llama.cpp reusing the prompt prefix it still holds.
        let params = crosswalk::llm::LlmParams { prompt_cache: true, ..client.params.clone() };
        let cached = std::sync::Arc::new(crosswalk::llm::LlmClient::new(client.endpoint.clone(), params, None)?);
        let g = figures(&cached, &[2], " (prompt cache)")?;
        say(&g, "on");
        print(&g, ", prompt cache on");
    }
    Ok(())
}

fn cmd_bench_memory(large: usize, common: &Common) -> Result<()> {
    let setup = Setup::new(common)?;
    let small = setup.data.join("memory_store/turn-back.jsonl");
    let work = tempfile::Builder::new().prefix("crosswalk-bench-").tempdir()?;
    let cfg = &setup.config.memory;
    let f = crosswalk::bench::memory_figures(cfg, &small, large, work.path(), &mut |m| eprintln!("bench memory: {m}"))
        .map_err(|e| anyhow::anyhow!(e))?;
    println!("kNN query, k = {}: {:.2} µs at {} entries ({})", cfg.k, f.small_query_us, f.small_entries, small.display());
    println!(
        "kNN query, k = {}: {:.2} µs at {} synthetic entries (index built in {:.2} s)",
        cfg.k, f.large_query_us, f.large_entries, f.large_index_build_s
    );
    println!("durable insert (sled flush + fsync): p50 {:.0} µs, p95 {:.0} µs", f.insert_p50_us, f.insert_p95_us);
    println!(
        "bank of {} entries: written in {:.1} s, {:.2} GB on disk, opened (index rebuilt) in {:.2} s",
        f.large_entries,
        f.large_bank_write_s,
        f.large_bank_bytes as f64 / 1e9,
        f.large_bank_open_s
    );
    println!(
        "live count of that bank: {:.2} s the first time (a scan), then {:.0} µs for a durable store and the count after it, {:.1} µs after reopening",
        f.large_live_first_s, f.large_store_and_count_us, f.large_live_reopened_us
    );
    Ok(())
}

fn cmd_bench(steps: u64, rounds: u32, common: &Common) -> Result<()> {
    let setup = Setup::new(common)?;
    let three = setup.catalog.resolve("three-pedestrians")?;
    let prompts = setup.prompts()?;
    let d = crosswalk::bench::decision_work(&setup.config, &prompts, &three, rounds);
    println!(
        "decision (observe + features + prompt + parse + plan): {:.1} µs per decision over {} decisions",
        d.micros_per_decision, d.decisions
    );
    for pin in [false, true] {
        let f = crosswalk::bench::sumo_steps(&setup.config, &setup.net_dir(), &three, steps, pin)?;
        println!(
            "sumo: {:.0} steps/s (ego + 3 pedestrians, one round trip per step, state read every step; {} steps over {} episodes; {})",
            f.per_second(),
            f.steps,
            f.episodes,
            f.placement
        );
    }
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Run { scenario, seed, policy, policy_args, gui, sessions, common } => {
            cmd_run(scenario, *seed, policy, policy_args, *gui, sessions, common)
        }
        Command::Batch { scenario, seeds, seed_range, policy, policy_args, concurrency, out, no_sessions, shard, common } => cmd_batch(
            scenario,
            *seeds,
            seed_range.as_deref(),
            policy,
            policy_args,
            *concurrency,
            out,
            *no_sessions,
            shard.as_deref(),
            common,
        ),
        Command::Merge { dirs, out, check } => cmd_merge(dirs, out.as_deref(), *check),
        Command::Scenarios { common } => cmd_scenarios(common),
        Command::Experiments {
            quick,
            models,
            seeds,
            llm_seeds,
            train_steps,
            llm_decisions,
            concurrency,
            out,
            weights,
            shard,
            train_only,
            common,
        } => {
            let models = join_pools(models);
            let a = ExperimentArgs {
                quick: *quick,
                models: &models,
                seeds: *seeds,
                llm_seeds: *llm_seeds,
                train_steps: *train_steps,
                llm_decisions: *llm_decisions,
                concurrency: *concurrency,
                out,
                weights: weights.as_deref(),
                shard: shard.as_deref(),
                train_only: *train_only,
            };
            cmd_experiments(&a, common)
        }
        Command::Train { algo, scenario, steps, out, seed, common } => cmd_train(algo, scenario, *steps, out, *seed, common),
        Command::Curate { scenario, seed, seeds, policy, policy_args, bank, target, pause, keymap, sessions, common } => {
            cmd_curate(scenario, *seed, *seeds, policy, policy_args, bank, *target, pause, keymap.as_deref(), sessions, common)
        }
        Command::Audit { session, bank, policy, policy_args, keymap, sessions, common } => {
            cmd_audit(session, bank.as_deref(), policy.as_deref(), policy_args, keymap.as_deref(), sessions, common)
        }
        Command::Bank { command, common } => cmd_bank(command, common),
        Command::Bench { target, large, policy_args, calls, decisions, concurrency, steps, rounds, common } => match target.as_str() {
            "llm" => cmd_bench_llm(policy_args, *calls, *decisions, concurrency, common),
            "memory" => cmd_bench_memory(*large, common),
            _ => cmd_bench(*steps, *rounds, common),
        },
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(exit_code(&e))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::join_pools;

    #[test]
    fn pools_in_models_keep_their_urls() {
        let parts: Vec<String> =
            ["openai:m@http://a:1", "http://b:2", "local", "ollama:g@http://c:3", "https://d:4"].map(String::from).into();
        assert_eq!(join_pools(&parts), ["openai:m@http://a:1,http://b:2", "local", "ollama:g@http://c:3,https://d:4"]);
    }
}
