//! The curation screen's effects, performed: bank writes, verdicts to the worker's session
//! or the audit log, the audit queue's progress, counterfactuals. UI-free: the terminal
//! driver (`tui`) and the headless session (`ops::curate`) both perform effects here, and
//! get the results back as [`Reply`]s.

use super::runner::ToWorker;
use super::{Curation, Effect, Event, Failed, Feed, Step, VerdictRecord};
use crosswalk_base::action::Action;
use crosswalk_decision::decide::DecisionError;
use crosswalk_decision::session::{Record, Recorder, SessionWriter};
use crosswalk_memory::Bank;
use std::sync::{Arc, Mutex};

/// Re-asks a recorded step (another model or bank): (raw answer, parsed action).
pub type Counterfactual = dyn Fn(&Step) -> Result<(String, Action), DecisionError> + Send + Sync;

/// What comes back from an effect.
pub enum Reply {
    /// For the state machine.
    Event(Event),
    /// A verdict to log, now that its entry is stored (audit).
    Verdict(VerdictRecord),
}

/// Where replies go (the screen's queue).
pub type Back = Arc<dyn Fn(Reply) + Send + Sync>;

/// Runs blocking work (a bank write, a counterfactual): on a blocking thread under the
/// terminal driver, at once in a headless session.
pub type Spawn<'s> = &'s dyn Fn(Box<dyn FnOnce() + Send>);

/// Where a curation session's effects go. Each part is optional: a live session has a
/// worker, an audit a log; either may have a bank.
#[derive(Default)]
pub struct Effector {
    pub worker: Option<std::sync::mpsc::Sender<ToWorker>>,
    pub bank: Option<Arc<Mutex<Bank>>>,
    pub counterfactual: Option<Arc<Counterfactual>>,
    /// Where audit verdicts go.
    pub audit_log: Option<AuditLog>,
    /// The audit queue's reviewed episodes (`audit --results`).
    pub reviewed: Option<Box<dyn QueueProgress>>,
}

/// Where an audit queue's progress is kept (the batch's results folder holds it), so the
/// queue survives a restart.
pub trait QueueProgress: Send {
    /// Remember `session` as reviewed, durably; Err says why it could not.
    fn mark(&mut self, session: &str) -> Result<(), String>;
}

/// An audit's log of verdicts: the file is made at the first verdict, so an audit that
/// decided nothing leaves nothing behind.
pub struct AuditLog {
    pub path: std::path::PathBuf,
    writer: Option<SessionWriter>,
}

impl AuditLog {
    pub fn new(path: std::path::PathBuf) -> AuditLog {
        AuditLog { path, writer: None }
    }

    /// Whether a verdict has been written.
    pub fn written(&self) -> bool {
        self.writer.is_some()
    }

    fn record(&mut self, r: &Record) -> std::io::Result<()> {
        let w = match &mut self.writer {
            Some(w) => w,
            None => self.writer.insert(SessionWriter::create(&self.path)?),
        };
        w.record(r)
    }
}

/// The bank's lock; a lock a panic poisoned still serves (every entry is on disk).
fn lock(bank: &Mutex<Bank>) -> std::sync::MutexGuard<'_, Bank> {
    bank.lock().unwrap_or_else(|p| p.into_inner())
}

impl Effector {
    /// Send a verdict to the worker's session, or write it to the audit log. A write that
    /// fails comes back as a notice for the status line.
    pub fn record(&mut self, v: VerdictRecord, back: &Back) {
        if let Some(w) = &self.worker {
            let _ = w.send(ToWorker::Record(v));
        } else if let Some(log) = &mut self.audit_log {
            if let Err(e) = log.record(&Record::Verdict(Box::new(v))) {
                back(Reply::Event(Event::Notice(format!("the verdict was NOT written to {}: {e}", log.path.display()))));
            }
        }
    }

    /// Perform effects; returns false to quit.
    pub fn perform(&mut self, effects: Vec<Effect>, app: &Curation, back: &Back, spawn: Spawn) -> bool {
        for fx in effects {
            match fx {
                Effect::Quit => return false,
                Effect::Resume { action, verdict } => {
                    if let Some(w) = &self.worker {
                        let _ = w.send(ToWorker::Resume { action, verdict });
                    }
                }
                Effect::Record(v) => self.record(v, back),
                Effect::Store { draft, verdict } => {
                    let Some(bank) = self.bank.clone() else { continue };
                    let (back, worker) = (back.clone(), self.worker.clone());
                    spawn(Box::new(move || {
                        let mut guard = lock(&bank);
                        let result = guard.store_draft(*draft).map_err(|x| Failed(x.to_string()));
                        let entries = guard.live_len();
                        drop(guard);
                        if let Ok(id) = &result {
                            let v = VerdictRecord { entry: Some(id.clone()), ..verdict };
                            match worker {
                                Some(w) => {
                                    let _ = w.send(ToWorker::Record(v));
                                }
                                None => back(Reply::Verdict(v)),
                            }
                        }
                        back(Reply::Event(Event::Stored { result, entries }));
                    }));
                }
                Effect::Reviewed { session } => {
                    if let Some(r) = &mut self.reviewed {
                        if let Err(e) = r.mark(&session) {
                            back(Reply::Event(Event::Notice(format!("the queue's progress was not saved: {e}"))));
                        }
                    }
                }
                Effect::UndoLast => {
                    let Some(bank) = self.bank.clone() else { continue };
                    let back = back.clone();
                    spawn(Box::new(move || {
                        let mut guard = lock(&bank);
                        let result = guard.undo_last().map(|e| e.map(|e| e.id)).map_err(|x| Failed(x.to_string()));
                        let entries = guard.live_len();
                        drop(guard);
                        back(Reply::Event(Event::Undone { result, entries }));
                    }));
                }
                Effect::AskCounterfactual { step } => {
                    let (Some(cf), Feed::Recorded { steps, .. }) = (self.counterfactual.clone(), &app.feed) else { continue };
                    let Some(s) = steps.get(step).cloned() else { continue };
                    let back = back.clone();
                    spawn(Box::new(move || {
                        let result = cf(&s).map_err(|e| Failed(e.to_string()));
                        back(Reply::Event(Event::Counterfactual { step, result }));
                    }));
                }
            }
        }
        true
    }

    /// Tell the worker to stop (the session ends).
    pub fn stop(&self) {
        if let Some(w) = &self.worker {
            let _ = w.send(ToWorker::Stop);
        }
    }
}
