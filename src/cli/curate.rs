//! `crosswalk curate`: the curation screen over live episodes on SUMO.

use super::common::{open_or_create_bank, Common, PolicyArgs, Setup, Switch};
use clap::Args;
use crosswalk::curation::{runner, Curation, Event, PauseRule};
use crosswalk::error::{Error, Result};
use crosswalk::policy;
use crosswalk::sim::SumoSim;
use crosswalk::tui::keymap::Keymap;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

#[derive(Args)]
pub struct CurateArgs {
    #[arg(long, default_value = "single-crossing")]
    scenario: String,
    /// One seed…
    #[arg(long)]
    seed: Option<u64>,
    /// …or seeds 1..=K (default: seed 1; with --target, seeds 1, 2, … until you quit).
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
    /// When to pause (switch with p).
    #[arg(long, value_enum, default_value_t = PauseRule::Interaction)]
    pause: PauseRule,
    /// A keymap TOML merged over the defaults (config/keymap.toml).
    #[arg(long)]
    keymap: Option<PathBuf>,
    #[arg(long, default_value = "sessions")]
    sessions: PathBuf,
    #[command(flatten)]
    common: Common,
}

pub fn exec(a: &CurateArgs) -> Result<()> {
    let mut setup = Setup::new(&a.common)?;
    let rule = a.pause;
    let scenario = setup.catalog.resolve(&a.scenario)?;
    let seeds: Vec<u64> = match (a.seed, a.seeds) {
        (Some(_), Some(_)) => return Err(Error::bad_input("give either --seed or --seeds")),
        (Some(s), None) => vec![s],
        (None, Some(k)) => (1..=k.max(1)).collect(),
        (None, None) if a.target.is_some() => (1..=10_000).collect(),
        (None, None) => vec![1],
    };
    let keymap = Keymap::load(a.keymap.as_deref())?;
    let args = PolicyArgs { pipeline: Some(Switch::Off), ..a.policy_args.clone() };
    setup.options(&args);
    let prompts = setup.prompts()?;
    let connection = setup.policies(std::slice::from_ref(&a.policy), &args)?;
    let client = connection.as_ref().map(|c| c.client.clone());
    let bank = open_or_create_bank(&a.bank, &setup.config.memory)?;
    let bank_name = bank.bank_id.clone();
    let entries = bank.live_len();
    let bank = Arc::new(Mutex::new(bank));
    // The road for the first frame; the worker reads the real one from SUMO.
    let road = crosswalk::world::Road::reference();
    let app = Curation::live(road, rule, Some(bank_name), entries, a.target);
    let (tx, rx) = crosswalk::tui::channel();
    let (wtx, wrx) = std::sync::mpsc::channel();
    let spec = runner::RunnerSpec { config: setup.config.clone(), prompts, scenario, seeds, sessions_dir: a.sessions.clone() };
    let sumo_config = setup.config.clone();
    let net = setup.net_dir();
    let worker_bank = bank.clone();
    let worker_tx = tx.clone();
    let policy_spec = a.policy.clone();
    let worker = std::thread::spawn(move || {
        let send = |ev| {
            let _ = worker_tx.send(crosswalk::tui::UiMsg::App(ev));
        };
        // A panic is a bug: it stops the worker (and its SUMO) with a message, never silently;
        // every entry stored before it is already on disk.
        let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| -> Result<()> {
            let mut policy = policy::from_spec(&policy_spec, client.as_ref())?;
            let mut sim = SumoSim::launch(&sumo_config, &net, false)?;
            Ok(runner::run(spec, &mut sim, policy.as_mut(), Some(worker_bank), wrx, &send)?)
        }));
        match result {
            Ok(Ok(())) => None,
            Ok(Err(e)) => {
                send(Event::Failed(e.to_string()));
                None
            }
            Err(panic) => {
                let what = panic.downcast_ref::<&str>().map(|s| s.to_string()).or_else(|| panic.downcast_ref::<String>().cloned());
                let message = format!("the curation worker stopped on a bug: {}", what.unwrap_or_else(|| "a panic".into()));
                send(Event::Failed(message.clone()));
                Some(message)
            }
        }
    });
    let driver = crosswalk::tui::Driver {
        keymap,
        worker: Some(wtx),
        bank: Some(bank.clone()),
        counterfactual: None,
        audit_log: None,
        reviewed: None,
    };
    driver.run_blocking(app, tx, rx)?;
    let bug = worker.join().unwrap_or_else(|_| Some("the curation worker stopped on a bug".into()));
    // The bank's entries are on disk whatever the worker did; a lock a panic poisoned still
    // reads.
    let b = bank.lock().unwrap_or_else(|p| p.into_inner());
    println!("bank {}: {} entries ({})", b.bank_id, b.live_len(), b.path.display());
    drop(connection);
    match bug {
        Some(message) => Err(Error::failure(message)),
        None => Ok(()),
    }
}
