//! Opening an audit: the curation screen over a recorded session, or over a batch's
//! queue of episodes that need a look, with the bank to store into, the log the verdicts
//! go to, and a counterfactual (another policy, model or bank re-asked at a step).

use super::setup::{curated_bank, PolicyOptions, Setup};
use crosswalk_base::error::{Error, Result};
use crosswalk_base::prompt::PromptSet;
use crosswalk_base::world::Road;
use crosswalk_batch::review::{self, Reviewed};
use crosswalk_curation::effects::{AuditLog, Counterfactual, Effector, QueueProgress};
use crosswalk_curation::{audit, Curation, Queue, Screen, Step};
use crosswalk_decision::config::Config;
use crosswalk_decision::decide::{DecisionError, DecisionStep};
use crosswalk_decision::policy;
use crosswalk_llm::{Connection, LlmClient};
use crosswalk_memory::{Bank, JsonlBank, Retriever};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

/// What is audited.
#[derive(Debug, Clone, PartialEq)]
pub enum AuditSource {
    /// One recorded session (JSONL).
    Session(PathBuf),
    /// A batch's results folder: its episodes that collided, nearly missed, timed out or
    /// fell back, worst first (progress kept in DIR/audit-queue.json).
    Results(PathBuf),
}

/// Re-ask steps with this policy, retrieving from this JSONL bank.
pub struct WhatIf {
    pub policy: String,
    pub memory: Option<PathBuf>,
}

pub struct AuditOptions {
    pub source: AuditSource,
    /// Store verdicts into this bank (and show its neighbour entries).
    pub bank: Option<PathBuf>,
    pub what_if: Option<WhatIf>,
    /// The model server and prompt layout (the what-if's).
    pub policy: PolicyOptions,
    /// Where the audit log of verdicts is written.
    pub sessions: PathBuf,
}

/// An audit ready for its front: the screen's state, where its effects go, and the log
/// (made at the first verdict).
pub struct Audit {
    pub app: Curation,
    pub effector: Effector,
    pub log: PathBuf,
    /// The what-if's model server, kept while the audit is open.
    pub connection: Option<Connection>,
}

/// What an audit on the screen left: the log, and whether a verdict went into it.
pub struct AuditDone {
    pub log: PathBuf,
    pub logged: bool,
}

/// Open the audit and run it on the operator's screen until the operator quits.
pub fn screen(setup: Setup, o: AuditOptions, screen: Box<dyn Screen>) -> Result<AuditDone> {
    let Audit { app, effector, log, connection } = open(setup, o)?;
    let effector = screen.run(app, effector)?;
    drop(connection);
    Ok(AuditDone { logged: effector.audit_log.is_some_and(|l| l.written()), log })
}

/// Read what is audited, then open the bank and the log, and connect the what-if's model
/// server (after the session is read: a bad session is told before any server starts).
pub fn open(mut setup: Setup, o: AuditOptions) -> Result<Audit> {
    setup.options(&o.policy);
    let prompts = Arc::new(setup.prompts()?);
    let bank = o.bank.as_deref().map(|d| curated_bank(d, &setup.config.memory)).transpose()?;
    let source = Source::read(&o.source, &prompts, bank.as_ref(), setup.config.llm.unsure_below)?;
    let other = o
        .what_if
        .as_ref()
        .map(|w| format!("{}{}", w.policy, w.memory.as_ref().map(|m| format!(" + memory {}", m.display())).unwrap_or_default()));
    let connection = match &o.what_if {
        Some(w) => setup.policies(std::slice::from_ref(&w.policy), &o.policy)?,
        None => None,
    };
    let client = connection.as_ref().map(|c| c.client.clone());
    let counterfactual = o.what_if.map(|w| counterfactual(w, client, &setup.config, prompts.clone(), &source.road)).transpose()?;
    let (entries, bank_name) = (bank.as_ref().map_or(0, |b| b.live_len()), bank.as_ref().map(|b| b.bank_id.clone()));
    let (mut app, reviewed) = match source.queue {
        Some((queue, reviewed)) => (
            Curation::queued(source.road, source.steps, queue, bank_name, entries, other),
            Some(Box::new(Progress(reviewed)) as Box<dyn QueueProgress>),
        ),
        None => (Curation::recorded(source.road, source.steps, bank_name, entries, other), None),
    };
    app.unsure_below = setup.config.llm.unsure_below;
    if let Some(m) = source.notice {
        app.message = m;
    }
    let log = o.sessions.join(format!("audit__{}__{}.jsonl", source.stem, crosswalk_base::record::unix_ms()));
    let bank = bank.map(|b| Arc::new(Mutex::new(b)));
    let effector = Effector { bank, counterfactual, audit_log: Some(AuditLog::new(log.clone())), reviewed, ..Effector::default() };
    Ok(Audit { app, effector, log, connection })
}

/// The what-if as the screen asks it: the step's observation through the decision step.
fn counterfactual(
    w: WhatIf,
    client: Option<Arc<LlmClient>>,
    config: &Config,
    prompts: Arc<PromptSet>,
    road: &Road,
) -> Result<Arc<Counterfactual>> {
    let memory: Option<Arc<dyn Retriever + Send>> = match &w.memory {
        Some(p) if p.is_file() => Some(Arc::new(JsonlBank::load(p, &config.memory)?)),
        Some(p) => return Err(Error::bad_input(format!("--memory {} for a counterfactual must be a JSONL bank file", p.display()))),
        None => None,
    };
    policy::from_spec(&w.policy, client.as_ref())?;
    let (config, road) = (config.clone(), road.clone());
    Ok(Arc::new(move |s: &Step| -> Result<_, DecisionError> {
        let mut policy = policy::from_spec(&w.policy, client.as_ref())?;
        let memory = memory.as_deref().map(|m| m as &dyn Retriever);
        let answered = DecisionStep::new(&config, &prompts, memory, &road).ask(policy.as_mut(), 0, s.decision.obs.clone(), vec![])?.wait();
        Ok((answered.proposal.raw, answered.parsed.action))
    }))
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
    fn read(source: &AuditSource, prompts: &PromptSet, bank: Option<&Bank>, unsure_below: f64) -> Result<Source> {
        match source {
            AuditSource::Results(dir) => Source::queue(dir, prompts, bank, unsure_below),
            AuditSource::Session(path) => Source::session(path, prompts, bank),
        }
    }

    fn queue(dir: &Path, prompts: &PromptSet, bank: Option<&Bank>, unsure_below: f64) -> Result<Source> {
        let rows = review::rows(dir)?;
        let queued = review::queue(&rows, unsure_below);
        if queued.is_empty() {
            return Err(Error::bad_input(format!(
                "{}: nothing to review: none of its {} episodes collided, nearly missed, timed out, fell back or had an unsure answer{}",
                dir.display(),
                rows.len(),
                if rows.iter().all(|r| r.session.is_none()) { " (or it ran with --no-sessions)" } else { "" }
            )));
        }
        let reviewed = Reviewed::load(dir)?;
        let (road, steps, queue) = queue_steps(dir, &queued, &reviewed, prompts, bank)?;
        let stem = dir.file_name().map_or("results".into(), |s| s.to_string_lossy().to_string());
        Ok(Source { road, steps, queue: Some((queue, reviewed)), stem, notice: None })
    }

    fn session(path: &Path, prompts: &PromptSet, bank: Option<&Bank>) -> Result<Source> {
        let read = crosswalk_decision::session::read_session_until_torn(path)?;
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

/// The steps of a batch's audit queue (`audit --results DIR`): every queued episode's
/// decision steps, one after the other, and where each episode's are, opens and stands.
fn queue_steps(
    dir: &std::path::Path,
    queued: &[review::Queued],
    reviewed: &review::Reviewed,
    prompts: &PromptSet,
    bank: Option<&Bank>,
) -> Result<(Road, Vec<Step>, Queue), review::ReviewError> {
    let mut road = Road::reference();
    let mut all = Vec::new();
    let mut queue = Queue::default();
    for q in queued {
        let records = review::session_records(dir, &q.session)?;
        let (r, steps) = audit::steps(&records, prompts, bank);
        if steps.is_empty() {
            continue;
        }
        road = r;
        let critical = review::critical_decision(&records).unwrap_or(0).min(steps.len() - 1);
        queue.items.push(crosswalk_curation::QueueItem {
            session: q.session.clone(),
            why: q.why(),
            first: all.len(),
            len: steps.len(),
            critical: all.len() + critical,
            reviewed: reviewed.contains(&q.session),
        });
        all.extend(steps);
    }
    Ok((road, all, queue))
}

/// The audit queue's progress, kept in the batch's results folder.
struct Progress(Reviewed);

impl QueueProgress for Progress {
    fn mark(&mut self, session: &str) -> std::result::Result<(), String> {
        self.0.mark(session).map_err(|e| e.to_string())
    }
}
