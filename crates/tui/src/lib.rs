//! The terminal driver of the curation screen: one `tokio::select!` over terminal keys,
//! messages from the episode worker, effect results and a spinner tick; it performs the
//! state machine's effects (bank writes and counterfactuals off the UI task) and redraws
//! when state changed. The terminal is restored on quit, error, panic and SIGTERM.

pub mod keymap;
pub mod road;
pub mod sanitize;
pub mod view;

use crosswalk_curation::effects::{Back, Effector, Reply};
use crosswalk_curation::{Curation, Event, Mode, Screen, VerdictRecord};
use keymap::{KeyMode, Keymap};
use std::sync::Arc;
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

pub use crosswalk_curation::effects::Counterfactual;

/// The terminal side of a curation session: keys and drawing here, effects performed by
/// the session's [`Effector`].
pub struct Driver {
    pub keymap: Keymap,
    pub effector: Effector,
}

struct TerminalGuard;

impl Drop for TerminalGuard {
    fn drop(&mut self) {
        ratatui::restore();
    }
}

impl Driver {
    /// Run the screen until quit. `rx` carries messages from the worker (if any); `tx`
    /// is its sending side, also used for keys and effect results.
    /// Returns the effector, for what its effects left (an audit's log).
    pub async fn run(
        mut self,
        mut app: Curation,
        tx: UnboundedSender<UiMsg>,
        mut rx: UnboundedReceiver<UiMsg>,
    ) -> std::io::Result<Effector> {
        let back = back(tx.clone());
        let spawn = |job: Box<dyn FnOnce() + Send>| {
            tokio::task::spawn_blocking(job);
        };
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
                    Some(UiMsg::Verdict(v)) => { self.effector.record(v, &back); vec![] }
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
            if !self.effector.perform(effects, &app, &back, &spawn) {
                break;
            }
        }
        self.effector.stop();
        Ok(self.effector)
    }
}

impl Driver {
    /// Run the screen on its own current-thread runtime until quit.
    pub fn run_blocking(self, app: Curation, tx: UnboundedSender<UiMsg>, rx: UnboundedReceiver<UiMsg>) -> std::io::Result<Effector> {
        let rt = tokio::runtime::Builder::new_current_thread().enable_all().build()?;
        let result = rt.block_on(self.run(app, tx, rx));
        rt.shutdown_background();
        result
    }
}

/// Replies (from effects and from the episode worker) into the UI task's queue.
pub fn back(tx: UnboundedSender<UiMsg>) -> Back {
    Arc::new(move |r| {
        let _ = tx.send(match r {
            Reply::Event(e) => UiMsg::App(e),
            Reply::Verdict(v) => UiMsg::Verdict(v),
        });
    })
}

/// The curation screen in this terminal, as the workflows take it.
pub struct Terminal {
    keymap: Keymap,
    tx: UnboundedSender<UiMsg>,
    rx: UnboundedReceiver<UiMsg>,
}

impl Terminal {
    /// A screen with these keys; the terminal is taken over only when it runs.
    pub fn new(keymap: Keymap) -> Terminal {
        let (tx, rx) = channel();
        Terminal { keymap, tx, rx }
    }
}

impl Screen for Terminal {
    fn back(&self) -> Back {
        back(self.tx.clone())
    }
    fn run(self: Box<Self>, app: Curation, effector: Effector) -> std::io::Result<Effector> {
        let Terminal { keymap, tx, rx } = *self;
        Driver { keymap, effector }.run_blocking(app, tx, rx)
    }
}

/// A channel pair for the UI task.
pub fn channel() -> (UnboundedSender<UiMsg>, UnboundedReceiver<UiMsg>) {
    unbounded_channel()
}

/// The edit a key makes in a text field (None: a key that edits nothing).
fn edit_of(k: &crossterm::event::KeyEvent) -> Option<crosswalk_curation::text::Edit> {
    use crossterm::event::{KeyCode, KeyModifiers};
    use crosswalk_curation::text::Edit;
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
