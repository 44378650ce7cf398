//! What goes into the curation state machine (events, the operator's actions) and what
//! comes out of it (effects for its driver to perform).

use super::{text, Step};
use crosswalk_base::action::Action;
use crosswalk_base::metrics::Outcome;
use crosswalk_base::record::VerdictRecord;
use crosswalk_memory::entry::Entry;
use serde::{Deserialize, Serialize};

/// What the operator can ask for; keys map to these per mode (see tui::keymap).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum UiAction {
    Accept,
    Edit,
    Label,
    Reject,
    Skip,
    Undo,
    Continue,
    Help,
    Quit,
    PauseRule,
    ScrollUp,
    ScrollDown,
    NextNeighbour,
    OpenNeighbour,
    Forward,
    Back,
    Filter,
    Counterfactual,
    /// Store the expert's action (and its reasoning) instead of the policy's.
    TakeExpert,
    /// Show or fold the prompt's static rules.
    ToggleRules,
    /// Audit queue: this episode is done, open the next one at its critical step.
    NextEpisode,
    Confirm,
    Cancel,
    NextField,
    ActionNext,
    ActionPrev,
    LabelGood,
    LabelUnsafe,
    LabelAmbiguous,
}

/// What the driver is asked to do.
#[derive(Debug, Clone, PartialEq)]
pub enum Effect {
    /// Apply this action and run on to the next decision step, recording the verdict.
    Resume {
        action: Action,
        verdict: Option<VerdictRecord>,
    },
    /// Store a new entry (the driver assigns its id) and report `Stored`.
    Store {
        draft: Box<Entry>,
        verdict: VerdictRecord,
    },
    /// An audit-queue episode was reviewed: remember it (the queue survives a restart).
    Reviewed {
        session: String,
    },
    /// Revert the last bank change and report `Undone`.
    UndoLast,
    /// Write a verdict record without resuming (audit, undo).
    Record(VerdictRecord),
    /// Ask the other model or bank at this recorded step; report `Counterfactual`.
    AskCounterfactual {
        step: usize,
    },
    Quit,
}

/// Something the screen asked for (a store, an undo, a counterfactual) that failed, as
/// the error told it.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct Failed(pub String);

#[derive(Debug, Clone)]
pub enum Event {
    /// The policy is thinking about the next step (live).
    Thinking,
    Step(Box<Step>),
    EpisodeDone {
        scenario: String,
        seed: u64,
        outcome: Outcome,
        near_miss: bool,
    },
    AllDone,
    /// The worker stopped on an error (SUMO lost, policy failed).
    Failed(String),
    /// Something to tell the operator on the status line.
    Notice(String),
    Action(UiAction),
    /// A key the keymap did not bind, while a text is being edited.
    EditorInput(text::Edit),
    /// A store finished: the entry is durable (or the error).
    Stored {
        result: Result<String, Failed>,
        entries: usize,
    },
    Undone {
        result: Result<Option<String>, Failed>,
        entries: usize,
    },
    Counterfactual {
        step: usize,
        result: Result<(String, Action), Failed>,
    },
    Tick,
}
