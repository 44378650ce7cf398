//! The terminal driver of the curation screen: one `tokio::select!` over terminal keys,
//! messages from the episode worker, effect results and a spinner tick; it performs the
//! state machine's effects (bank writes and counterfactuals off the UI task) and redraws
//! when state changed. The terminal is restored on quit, error, panic and SIGTERM.

pub mod keymap;
pub mod road;
pub mod sanitize;
pub mod view;

use crate::action::Action;
use crate::curation::runner::ToWorker;
use crate::curation::{Curation, Effect, Event, Failed, Feed, Mode, Step, VerdictRecord};
use crate::decide::DecisionError;
use crate::memory::Bank;
use crate::session::{Record, Recorder, SessionWriter};
use keymap::{KeyMode, Keymap};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tokio::sync::mpsc::{unbounded_channel, UnboundedReceiver, UnboundedSender};

/// What reaches the UI task.
pub enum UiMsg {
    Key(crossterm::event::KeyEvent),
    Resize,
    App(Event),
    /// A verdict to log once its entry is stored (audit).
    Verdict(VerdictRecord),
}

/// Re-asks a recorded step (another model or bank): (raw answer, parsed action).
pub type Counterfactual = dyn Fn(&Step) -> Result<(String, Action), DecisionError> + Send + Sync;

pub struct Driver {
    pub keymap: Keymap,
    pub worker: Option<std::sync::mpsc::Sender<ToWorker>>,
    pub bank: Option<Arc<Mutex<Bank>>>,
    pub counterfactual: Option<Arc<Counterfactual>>,
    /// Where audit verdicts go.
    pub audit_log: Option<SessionWriter>,
    /// The audit queue's reviewed episodes (`audit --results`).
    pub reviewed: Option<crate::review::Reviewed>,
}

struct TerminalGuard;

impl Drop for TerminalGuard {
    fn drop(&mut self) {
        ratatui::restore();
    }
}

impl Driver {
    /// Send a verdict to the worker's session, or write it to the audit log. A write that
    /// fails comes back as a notice for the status line.
    fn record(&mut self, v: VerdictRecord, tx: &UnboundedSender<UiMsg>) {
        if let Some(w) = &self.worker {
            let _ = w.send(ToWorker::Record(v));
        } else if let Some(log) = &mut self.audit_log {
            if let Err(e) = log.record(&Record::Verdict(Box::new(v))) {
                let _ = tx.send(UiMsg::App(Event::Notice(format!("the verdict was NOT written to {}: {e}", log.path.display()))));
            }
        }
    }

    /// Perform effects; returns false to quit.
    fn perform(&mut self, effects: Vec<Effect>, tx: &UnboundedSender<UiMsg>, app: &Curation) -> bool {
        for fx in effects {
            match fx {
                Effect::Quit => return false,
                Effect::Resume { action, verdict } => {
                    if let Some(w) = &self.worker {
                        let _ = w.send(ToWorker::Resume { action, verdict });
                    }
                }
                Effect::Record(v) => self.record(v, tx),
                Effect::Store { draft, verdict } => {
                    let Some(bank) = self.bank.clone() else { continue };
                    let tx = tx.clone();
                    let worker = self.worker.clone();
                    tokio::task::spawn_blocking(move || {
                        let mut guard = match bank.lock() {
                            Ok(g) => g,
                            Err(p) => p.into_inner(),
                        };
                        let result = guard.store_draft(*draft).map_err(|x| Failed(x.to_string()));
                        let entries = guard.live_len();
                        drop(guard);
                        if let Ok(id) = &result {
                            let v = VerdictRecord { entry: Some(id.clone()), ..verdict };
                            match worker {
                                Some(w) => {
                                    let _ = w.send(ToWorker::Record(v));
                                }
                                None => {
                                    let _ = tx.send(UiMsg::Verdict(v));
                                }
                            }
                        }
                        let _ = tx.send(UiMsg::App(Event::Stored { result, entries }));
                    });
                }
                Effect::Reviewed { session } => {
                    if let Some(r) = &mut self.reviewed {
                        if let Err(e) = r.mark(&session) {
                            let _ = tx.send(UiMsg::App(Event::Notice(format!("the queue's progress was not saved: {e}"))));
                        }
                    }
                }
                Effect::UndoLast => {
                    let Some(bank) = self.bank.clone() else { continue };
                    let tx = tx.clone();
                    tokio::task::spawn_blocking(move || {
                        let mut guard = match bank.lock() {
                            Ok(g) => g,
                            Err(p) => p.into_inner(),
                        };
                        let result = guard.undo_last().map(|e| e.map(|e| e.id)).map_err(|x| Failed(x.to_string()));
                        let entries = guard.live_len();
                        let _ = tx.send(UiMsg::App(Event::Undone { result, entries }));
                    });
                }
                Effect::AskCounterfactual { step } => {
                    let (Some(cf), Feed::Recorded { steps, .. }) = (self.counterfactual.clone(), &app.feed) else { continue };
                    let Some(s) = steps.get(step).cloned() else { continue };
                    let tx = tx.clone();
                    tokio::task::spawn_blocking(move || {
                        let result = cf(&s).map_err(|e| Failed(e.to_string()));
                        let _ = tx.send(UiMsg::App(Event::Counterfactual { step, result }));
                    });
                }
            }
        }
        true
    }

    /// Run the screen until quit. `rx` carries messages from the worker (if any); `tx`
    /// is its sending side, also used for keys and effect results.
    pub async fn run(mut self, mut app: Curation, tx: UnboundedSender<UiMsg>, mut rx: UnboundedReceiver<UiMsg>) -> std::io::Result<()> {
        let mut terminal = ratatui::init();
        let _guard = TerminalGuard;
        // Keys are read on their own thread; the UI task never blocks on the terminal.
        let keys_tx = tx.clone();
        std::thread::spawn(move || loop {
            match crossterm::event::read() {
                Ok(crossterm::event::Event::Key(k)) if k.kind == crossterm::event::KeyEventKind::Press => {
                    if keys_tx.send(UiMsg::Key(k)).is_err() {
                        return;
                    }
                }
                Ok(crossterm::event::Event::Resize(..)) => {
                    if keys_tx.send(UiMsg::Resize).is_err() {
                        return;
                    }
                }
                Ok(_) => {}
                Err(_) => return,
            }
        });
        let mut sigterm = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate())?;
        let mut tick = tokio::time::interval(Duration::from_millis(120));
        let mut dirty = true;
        loop {
            if dirty {
                terminal.draw(|f| view::draw(f, &app, &self.keymap))?;
                dirty = false;
            }
            let effects = tokio::select! {
                msg = rx.recv() => match msg {
                    None => break,
                    Some(UiMsg::Resize) => { dirty = true; vec![] }
                    Some(UiMsg::Verdict(v)) => { self.record(v, &tx); vec![] }
                    Some(UiMsg::App(ev)) => { dirty = true; app.handle(ev) }
                    Some(UiMsg::Key(k)) => {
                        dirty = true;
                        let mode = match app.mode {
                            Mode::Editing(_) => KeyMode::Editing,
                            Mode::Labelling(_) => KeyMode::Labelling,
                            _ => KeyMode::Reviewing,
                        };
                        match self.keymap.action(mode, &k) {
                            Some(a) => app.handle(Event::Action(a)),
                            None if mode != KeyMode::Reviewing => edit_of(&k).map_or_else(Vec::new, |e| app.handle(Event::EditorInput(e))),
                            None => vec![],
                        }
                    }
                },
                _ = tick.tick() => {
                    if app.thinking || app.storing > 0 {
                        dirty = true;
                        app.handle(Event::Tick)
                    } else {
                        vec![]
                    }
                }
                _ = sigterm.recv() => break,
            };
            if !self.perform(effects, &tx, &app) {
                break;
            }
        }
        if let Some(w) = &self.worker {
            let _ = w.send(ToWorker::Stop);
        }
        Ok(())
    }
}

impl Driver {
    /// Run the screen on its own current-thread runtime until quit.
    pub fn run_blocking(self, app: Curation, tx: UnboundedSender<UiMsg>, rx: UnboundedReceiver<UiMsg>) -> std::io::Result<()> {
        let rt = tokio::runtime::Builder::new_current_thread().enable_all().build()?;
        let result = rt.block_on(self.run(app, tx, rx));
        rt.shutdown_background();
        result
    }
}

/// A channel pair for the UI task.
pub fn channel() -> (UnboundedSender<UiMsg>, UnboundedReceiver<UiMsg>) {
    unbounded_channel()
}

/// The edit a key makes in a text field (None: a key that edits nothing).
fn edit_of(k: &crossterm::event::KeyEvent) -> Option<crate::curation::text::Edit> {
    use crate::curation::text::Edit;
    use crossterm::event::{KeyCode, KeyModifiers};
    if k.modifiers.intersects(KeyModifiers::CONTROL | KeyModifiers::ALT) {
        return None;
    }
    Some(match k.code {
        KeyCode::Char(c) => Edit::Char(c),
        KeyCode::Enter => Edit::Newline,
        KeyCode::Backspace => Edit::Backspace,
        KeyCode::Delete => Edit::Delete,
        KeyCode::Left => Edit::Left,
        KeyCode::Right => Edit::Right,
        KeyCode::Up => Edit::Up,
        KeyCode::Down => Edit::Down,
        KeyCode::Home => Edit::Home,
        KeyCode::End => Edit::End,
        _ => return None,
    })
}
