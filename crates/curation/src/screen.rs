//! The operator's screen as the session's workflow sees it: something that shows the
//! state machine and performs its effects until the operator quits. The terminal screen
//! (crates/tui) is handed in by the binary, so the workflows (crates/ops) need no terminal
//! crate.

use crate::effects::{Back, Effector};
use crate::Curation;

pub trait Screen: Send {
    /// Where the episode worker and the effects send their replies; asked before the
    /// screen runs (the worker starts with it).
    fn back(&self) -> Back;
    /// Show `app` until the operator quits, performing its effects with `effector`;
    /// returns the effector, for what its effects left (an audit's log).
    fn run(self: Box<Self>, app: Curation, effector: Effector) -> std::io::Result<Effector>;
}
