//! `crosswalk audit`: the curation screen over a recorded session, no SUMO needed; with
//! --policy, --llm or --memory it re-asks steps (a counterfactual) through the decision step.

use super::common::{Common, FilesEnv};
use super::model::ModelArgs;
use clap::Args;
use crosswalk_base::error::{Error, Result};
use crosswalk_ops::audit::{self, AuditOptions, AuditSource, WhatIf};
use crosswalk_tui::keymap::Keymap;
use crosswalk_tui::Terminal;
use std::path::PathBuf;

#[derive(Args)]
#[command(after_help = "Examples:
  crosswalk audit sessions/single-crossing__llm__seed1__1766000000000.jsonl --bank banks/curated
  crosswalk audit --results results --bank banks/curated
  crosswalk audit --results results --policy llm --llm local --memory banks/curated")]
pub struct AuditArgs {
    /// A recorded session (JSONL)…
    #[arg(required_unless_present = "results", conflicts_with = "results")]
    session: Option<PathBuf>,
    /// …or a batch's results folder: its episodes that collided, nearly missed, timed out
    /// or fell back, worst first, each opened at its critical step (] next episode; the
    /// progress is kept in DIR/audit-queue.json).
    #[arg(long, value_name = "DIR")]
    results: Option<PathBuf>,
    /// Store verdicts into this bank (and show its neighbour entries).
    #[arg(long)]
    bank: Option<PathBuf>,
    /// Counterfactual: re-ask steps with this policy; --llm or --memory alone also ask
    /// again [default: llm when --llm is given, else expert].
    #[arg(long, value_name = "SPEC")]
    policy: Option<String>,
    /// A keymap TOML laid over the built-in keys (config/keymap.toml shows them).
    #[arg(long, value_name = "FILE")]
    keymap: Option<PathBuf>,
    /// Folder for the audit log (audit__….jsonl, made at the first verdict).
    #[arg(long, value_name = "DIR", default_value = "sessions", alias = "sessions")]
    out_dir: PathBuf,
    #[command(flatten)]
    model: ModelArgs,
    #[command(flatten)]
    pub env: FilesEnv,
}

pub fn exec(a: &AuditArgs, common: &Common) -> Result<()> {
    super::common::need_terminal("audit")?;
    let setup = common.setup()?;
    let options = a.model.options();
    let keymap = Keymap::load(a.keymap.as_deref())?;
    let source = match (&a.session, &a.results) {
        (_, Some(dir)) => AuditSource::Results(dir.clone()),
        (Some(path), None) => AuditSource::Session(path.clone()),
        (None, None) => return Err(Error::bad_input("give a session file or --results DIR")),
    };
    // Counterfactual: another policy or model (--policy, --llm) and/or another bank (--memory).
    let policy = a.policy.clone().or_else(|| options.llm.as_ref().map(|_| "llm".to_string()));
    let memory = a.model.memory.clone();
    let what_if = (policy.is_some() || memory.is_some()).then(|| WhatIf { policy: policy.unwrap_or_else(|| "expert".into()), memory });
    let o = AuditOptions { source, bank: a.bank.clone(), what_if, policy: options, sessions: a.out_dir.clone() };
    let done = audit::screen(setup, o, Box::new(Terminal::new(keymap)))?;
    match done.logged {
        true => println!("verdicts logged to {}", done.log.display()),
        false => println!("no verdicts; nothing logged"),
    }
    Ok(())
}
