//! `crosswalk audit`: the curation screen over a recorded session, no SUMO needed; with
//! --policy, --llm or --memory it re-asks steps (a counterfactual) through the decision step.

use super::common::{open_or_create_bank, Common, PolicyArgs, Setup};
use clap::Args;
use crosswalk::curation::{audit, Curation, Queue, Step};
use crosswalk::decide::{DecisionError, DecisionStep};
use crosswalk::error::{Context, Error, Result};
use crosswalk::memory::{Bank, JsonlBank, Retriever};
use crosswalk::policy;
use crosswalk::prompt::PromptSet;
use crosswalk::review::{self, Reviewed};
use crosswalk::session::SessionWriter;
use crosswalk::tui::keymap::Keymap;
use crosswalk::tui::Counterfactual;
use crosswalk::world::Road;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

#[derive(Args)]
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
    setup.options(args);
    let prompts = setup.prompts()?;
    let keymap = Keymap::load(a.keymap.as_deref())?;
    let bank = match &a.bank {
        Some(d) => Some(open_or_create_bank(d, &setup.config.memory)?),
        None => None,
    };
    let source = Source::read(a, &prompts, bank.as_ref())?;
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
        let road = source.road.clone();
        Some(Arc::new(move |s: &Step| -> Result<_, DecisionError> {
            let mut policy = policy::from_spec(&spec, client.as_ref())?;
            let memory = memory.as_deref().map(|m| m as &dyn Retriever);
            let answered =
                DecisionStep::new(&config, &prompts, memory, &road).ask(policy.as_mut(), 0, s.decision.obs.clone(), vec![])?.wait();
            Ok((answered.proposal.raw, answered.parsed.action))
        }))
    } else {
        None
    };
    let entries = bank.as_ref().map_or(0, |b| b.live_len());
    let bank_name = bank.as_ref().map(|b| b.bank_id.clone());
    let stem = source.stem.clone();
    let (mut app, reviewed) = match source.queue {
        Some((queue, reviewed)) => (Curation::queued(source.road, source.steps, queue, bank_name, entries, other), Some(reviewed)),
        None => (Curation::recorded(source.road, source.steps, bank_name, entries, other), None),
    };
    if let Some(m) = source.notice {
        app.message = m;
    }
    let log_path = a.sessions.join(format!("audit__{stem}__{}.jsonl", crosswalk::record::unix_ms()));
    let audit_log = SessionWriter::create(&log_path).with_context(|| format!("cannot create {}", log_path.display()))?;
    let (tx, rx) = crosswalk::tui::channel();
    let bank = bank.map(|b| Arc::new(Mutex::new(b)));
    let driver = crosswalk::tui::Driver { keymap, worker: None, bank, counterfactual, audit_log: Some(audit_log), reviewed };
    driver.run_blocking(app, tx, rx)?;
    println!("verdicts logged to {}", log_path.display());
    Ok(())
}

/// What the screen audits: one session's steps, or a batch's queue.
struct Source {
    road: Road,
    steps: Vec<Step>,
    queue: Option<(Queue, Reviewed)>,
    /// For the audit log's name.
    stem: String,
    /// Said on the status line first (a torn session's end).
    notice: Option<String>,
}

impl Source {
    fn read(a: &AuditArgs, prompts: &PromptSet, bank: Option<&Bank>) -> Result<Source> {
        if let Some(dir) = &a.results {
            let rows = review::rows(dir)?;
            let queued = review::queue(&rows);
            if queued.is_empty() {
                return Err(Error::bad_input(format!(
                    "{}: nothing to review: none of its {} episodes collided, nearly missed, timed out or fell back{}",
                    dir.display(),
                    rows.len(),
                    if rows.iter().all(|r| r.session.is_none()) { " (or it ran with --no-sessions)" } else { "" }
                )));
            }
            let reviewed = Reviewed::load(dir)?;
            let (road, steps, queue) = audit::queue_steps(dir, &queued, &reviewed, prompts, bank)?;
            let stem = dir.file_name().map_or("results".into(), |s| s.to_string_lossy().to_string());
            return Ok(Source { road, steps, queue: Some((queue, reviewed)), stem, notice: None });
        }
        let path = a.session.as_ref().ok_or_else(|| Error::bad_input("give a session file or --results DIR"))?;
        let read = crosswalk::session::read_session_until_torn(path)?;
        let (road, steps) = audit::steps(&read.records, prompts, bank);
        if steps.is_empty() {
            return Err(Error::bad_input(format!("{}: no decision steps to audit", path.display())));
        }
        let notice = read.torn_line.map(|line| {
            format!(
                "{}: line {line} is torn (the run stopped mid-write): the session ends there; {} whole records, {} decision steps",
                path.display(),
                read.records.len(),
                steps.len()
            )
        });
        let stem = path.file_stem().map_or("session".into(), |s| s.to_string_lossy().to_string());
        Ok(Source { road, steps, queue: None, stem, notice })
    }
}
