//! `crosswalk curate`: the curation screen over live episodes on SUMO.

use super::common::{Common, SimEnv};
use super::model::{LimitArg, ModelArgs};
use super::seeds::SeedArgs;
use clap::Args;
use crosswalk_base::error::Result;
use crosswalk_curation::{AutoDriver, PauseRule, UiAction};
use crosswalk_ops::curate::{self, CurateOptions, Front};
use crosswalk_ops::PolicyOptions;
use crosswalk_tui::keymap::Keymap;
use crosswalk_tui::Terminal;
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
    /// decelerate), knn (the speed the --memory neighbours want), knn-majority, llm,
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
    /// No screen: a scripted operator answers every pause with this key (a: accept, t:
    /// take the expert's action, r: reject, space: step on), and the keys and minutes are
    /// printed at the end. How the shipped curated bank was made.
    #[arg(long, value_enum, value_name = "KEY")]
    operator: Option<OperatorKey>,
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

/// The one key of a scripted operator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum OperatorKey {
    /// `a`: store the proposal as it is.
    Accept,
    /// `t`: store the expert's action and drive it.
    TakeExpert,
    /// `r`: reject the proposal (nothing stored).
    Reject,
    /// space: step on.
    Skip,
}

impl OperatorKey {
    fn action(self) -> UiAction {
        match self {
            OperatorKey::Accept => UiAction::Accept,
            OperatorKey::TakeExpert => UiAction::TakeExpert,
            OperatorKey::Reject => UiAction::Reject,
            OperatorKey::Skip => UiAction::Skip,
        }
    }
    fn key(self) -> &'static str {
        match self {
            OperatorKey::Accept => "a",
            OperatorKey::TakeExpert => "t",
            OperatorKey::Reject => "r",
            OperatorKey::Skip => "space",
        }
    }
}

pub fn exec(a: &CurateArgs, common: &Common) -> Result<()> {
    let given = a.seeds.given()?;
    if a.operator.is_none() {
        super::common::need_terminal("curate")?;
    }
    let keymap = Keymap::load(a.keymap.as_deref())?;
    let started = std::time::Instant::now();
    let o = CurateOptions {
        scenario: a.scenario.clone(),
        policy: a.policy.clone(),
        seeds: given,
        policy_options: PolicyOptions { max_decisions: a.limit.max_decisions, ..a.model.options() },
        bank: a.bank.clone(),
        target: a.target,
        pause: a.pause,
        sessions: a.out_dir.clone(),
        front: match a.operator {
            Some(k) => Front::Scripted(AutoDriver { verdict: k.action() }),
            None => Front::Screen(Box::new(Terminal::new(keymap))),
        },
    };
    let report = curate::run(common.setup()?, o)?;
    println!("bank {}: {} entries ({})", report.bank_id, report.entries, report.bank.display());
    if let (Some(k), Some(keys)) = (a.operator, report.keys) {
        println!(
            "scripted operator: {keys} keys ({keys} {}) over {} episodes in {:.1} min",
            k.key(),
            report.episodes,
            started.elapsed().as_secs_f64() / 60.0
        );
    }
    Ok(())
}
