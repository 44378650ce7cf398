//! `crosswalk audit`: the curation screen over a recorded session, no SUMO needed; with
//! --policy, --llm or --memory it re-asks steps (a counterfactual) through the decision step.

use super::common::{open_or_create_bank, Common, PolicyArgs, Setup};
use clap::Args;
use crosswalk::curation::{audit, Curation, Step};
use crosswalk::decide::{DecisionError, DecisionStep};
use crosswalk::error::{Context, Error, Result};
use crosswalk::memory::{JsonlBank, Retriever};
use crosswalk::policy;
use crosswalk::session::SessionWriter;
use crosswalk::tui::keymap::Keymap;
use crosswalk::tui::Counterfactual;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

#[derive(Args)]
pub struct AuditArgs {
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
}

pub fn exec(a: &AuditArgs) -> Result<()> {
    let mut setup = Setup::new(&a.common)?;
    let args = &a.policy_args;
    let records = crosswalk::session::read_session(&a.session)?;
    setup.options(args);
    let prompts = setup.prompts()?;
    let keymap = Keymap::load(a.keymap.as_deref())?;
    let bank = match &a.bank {
        Some(d) => Some(open_or_create_bank(d, &setup.config.memory)?),
        None => None,
    };
    let (road, steps) = audit::steps(&records, &prompts, bank.as_ref());
    if steps.is_empty() {
        return Err(Error::bad_input(format!("{}: no decision steps to audit", a.session.display())));
    }
    // Counterfactual: another model (--llm) and/or another bank (--memory).
    let cf_policy = a.policy.clone().or_else(|| args.llm.as_ref().map(|_| "llm".to_string()));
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
    let counterfactual: Option<Arc<Counterfactual>> = if other.is_some() {
        let memory: Option<Arc<dyn Retriever + Send>> = match &args.memory {
            Some(p) if p.is_file() => Some(Arc::new(JsonlBank::load(p, &setup.config.memory)?)),
            Some(p) => return Err(Error::bad_input(format!("--memory {} for a counterfactual must be a JSONL bank file", p.display()))),
            None => None,
        };
        let spec = cf_policy.clone().unwrap_or_else(|| "expert".into());
        let client = connection.as_ref().map(|c| c.client.clone());
        let prompts = Arc::new(setup.prompts()?);
        let config = setup.config.clone();
        let road = road.clone();
        Some(Arc::new(move |s: &Step| -> Result<_, DecisionError> {
            let mut policy = policy::from_spec(&spec, client.as_ref())?;
            let memory = memory.as_deref().map(|m| m as &dyn Retriever);
            let answered = DecisionStep::new(&config, &prompts, memory, &road).ask(policy.as_mut(), 0, s.obs.clone(), vec![])?.wait();
            Ok((answered.proposal.raw, answered.parsed.action))
        }))
    } else {
        None
    };
    let entries = bank.as_ref().map_or(0, |b| b.live_len());
    let bank_name = bank.as_ref().map(|b| b.bank_id.clone());
    let app = Curation::recorded(road, steps, bank_name, entries, other);
    let stem = a.session.file_stem().map_or("session".into(), |s| s.to_string_lossy().to_string());
    let log_path = a.sessions.join(format!("audit__{stem}__{}.jsonl", crosswalk::record::unix_ms()));
    let audit_log = SessionWriter::create(&log_path).with_context(|| format!("cannot create {}", log_path.display()))?;
    let (tx, rx) = crosswalk::tui::channel();
    let bank = bank.map(|b| Arc::new(Mutex::new(b)));
    let driver = crosswalk::tui::Driver { keymap, worker: None, bank, counterfactual, audit_log: Some(audit_log) };
    driver.run_blocking(app, tx, rx)?;
    println!("verdicts logged to {}", log_path.display());
    Ok(())
}
