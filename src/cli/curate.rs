//! `crosswalk curate`: the curation screen over live episodes on SUMO.

use super::common::{Common, PolicyArgs};
use clap::Args;
use crosswalk::curation::PauseRule;
use crosswalk::error::{Error, Result};
use crosswalk::ops::curate::{self, Front, Launch, LiveOptions};
use crosswalk::ops::PolicyOptions;
use crosswalk::sim::{Simulator, SumoSim};
use crosswalk::tui::keymap::Keymap;
use std::path::PathBuf;

#[derive(Args)]
pub struct CurateArgs {
    #[arg(long, default_value = "single-crossing")]
    scenario: String,
    /// One seed…
    #[arg(long)]
    seed: Option<u64>,
    /// …or seeds 1..=K (default: seed 1; with --target, seeds 1, 2, … until you quit)…
    #[arg(long)]
    seeds: Option<u64>,
    /// …or seeds A..=B, e.g. 5001-5100: seeds the evaluation (1-50) never sees.
    #[arg(long, value_name = "A-B")]
    seed_range: Option<String>,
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
    /// When to pause (switch with p).
    #[arg(long, value_enum, default_value_t = PauseRule::Interaction)]
    pause: PauseRule,
    /// A keymap TOML merged over the defaults (config/keymap.toml).
    #[arg(long)]
    keymap: Option<PathBuf>,
    #[arg(long, default_value = "sessions")]
    sessions: PathBuf,
}

pub fn exec(a: &CurateArgs, common: &Common) -> Result<()> {
    let seeds: Vec<u64> = match (a.seed, a.seeds, &a.seed_range) {
        (Some(s), None, None) => vec![s],
        (Some(_), _, _) => return Err(Error::bad_input("give one of --seed, --seeds and --seed-range")),
        (None, None, None) if a.target.is_some() => (1..=10_000).collect(),
        (None, None, None) => vec![1],
        (None, count, range) => crosswalk::batch::seeds(count, range.as_deref())?,
    };
    super::common::need_terminal("curate")?;
    let mut setup = common.setup()?;
    let scenario = setup.catalog.resolve(&a.scenario)?;
    let keymap = Keymap::load(a.keymap.as_deref())?;
    let options = PolicyOptions { pipeline: Some(false), ..a.policy_args.options() };
    let connection = setup.policies(std::slice::from_ref(&a.policy), &options)?;
    let (config, net) = (setup.config.clone(), setup.net_dir());
    let launch: Launch = Box::new(move || Ok(Box::new(SumoSim::launch(&config, &net, false)?) as Box<dyn Simulator>));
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
        sessions: a.sessions.clone(),
    };
    let report = curate::live(live, launch, Front::Terminal(keymap))?;
    println!("bank {}: {} entries ({})", report.bank_id, report.entries, report.bank.display());
    Ok(())
}
