//! `crosswalk curate`: the curation screen over live episodes on SUMO.

use super::common::{Common, LimitArg, ModelArgs, SeedArgs, SimEnv};
use clap::Args;
use crosswalk::curation::PauseRule;
use crosswalk::error::{Error, Result};
use crosswalk::ops::curate::{self, Front, Launch, LiveOptions};
use crosswalk::ops::PolicyOptions;
use crosswalk::tui::keymap::Keymap;
use std::path::PathBuf;

#[derive(Args)]
#[command(after_help = "Seeds: the episodes to curate, one after another [default: --seed 1; with --target, \
seeds 1, 2, … until you quit; for replay:, the session's]. Curate on seeds the evaluation never sees (it runs 1-50), e.g. --seed-range 5001-5100.

Examples:
  crosswalk curate
  crosswalk curate --scenario occluded-child --target 20 --seed-range 5001-5100 --bank banks/child
  crosswalk curate --policy knn --memory banks/child --bank banks/child --pause every")]
pub struct CurateArgs {
    /// Scenario name from the catalogue, or a path to a TOML file [default:
    /// single-crossing; for replay:, the session's].
    #[arg(long)]
    scenario: Option<String>,
    /// expert, constant (idle) or constant:ACTION (turn_left, turn_right, accelerate,
    /// decelerate), knn (the majority of the --memory neighbours), llm,
    /// replay:SESSION.jsonl, dqn:FILE, dueling:FILE, rpf:FILE
    #[arg(long, default_value = "llm")]
    policy: String,
    /// The bank to store into (created if missing).
    #[arg(long, default_value = "banks/curated")]
    bank: PathBuf,
    /// Entries wanted, shown against the bank size.
    #[arg(long)]
    target: Option<usize>,
    /// When to pause (switch with p).
    #[arg(long, value_enum, default_value_t = PauseRule::Interaction)]
    pause: PauseRule,
    /// A keymap TOML laid over the built-in keys (config/keymap.toml shows them).
    #[arg(long, value_name = "FILE")]
    keymap: Option<PathBuf>,
    /// Folder for the session files of the curated episodes.
    #[arg(long, value_name = "DIR", default_value = "sessions", alias = "sessions")]
    out_dir: PathBuf,
    #[command(flatten)]
    seeds: SeedArgs,
    #[command(flatten)]
    model: ModelArgs,
    #[command(flatten)]
    limit: LimitArg,
    #[command(flatten)]
    pub env: SimEnv,
}

pub fn exec(a: &CurateArgs, common: &Common) -> Result<()> {
    let given = a.seeds.given()?;
    super::common::need_terminal("curate")?;
    let mut setup = common.setup()?;
    let default_seeds = if a.target.is_some() { (1..=10_000).collect() } else { vec![1] };
    let default = (vec!["single-crossing".to_string()], default_seeds);
    let (scenarios, seeds) = setup.episodes(std::slice::from_ref(&a.policy), a.scenario.clone().map(|s| vec![s]), given, default)?;
    let [scenario] = &scenarios[..] else {
        return Err(Error::bad_input(format!("--policy {}: the session holds several scenarios; give --scenario", a.policy)));
    };
    let scenario = setup.catalog.resolve(scenario)?;
    let keymap = Keymap::load(a.keymap.as_deref())?;
    let options = PolicyOptions { pipeline: Some(false), max_decisions: a.limit.max_decisions, ..a.model.options() };
    let connection = setup.policies(std::slice::from_ref(&a.policy), &options)?;
    let (config, net) = (setup.config.clone(), setup.net_dir());
    let launch: Launch = Box::new(move || Ok(crosswalk::sim::launch_apart(&config, &net)?));
    let live = LiveOptions {
        prompts: setup.prompts()?,
        config: setup.config,
        scenario,
        seeds,
        policy: a.policy.clone(),
        client: connection.as_ref().map(|c| c.client.clone()),
        bank: a.bank.clone(),
        target: a.target,
        pause: a.pause,
        sessions: a.out_dir.clone(),
    };
    let report = curate::live(live, launch, Front::Terminal(keymap))?;
    println!("bank {}: {} entries ({})", report.bank_id, report.entries, report.bank.display());
    Ok(())
}
