//! The ground floor of the records: the types that sessions, the memory bank and curation
//! all write or read (a policy's name, a failed call, a retrieved neighbour, an operator's
//! verdict, an entry's label). They import nothing above `action`.

use crate::action::Action;
use serde::{Deserialize, Serialize};

/// What a policy is, for session records and reports.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PolicyInfo {
    /// The spec it was made from ("expert", "replay:FILE", ...).
    pub name: String,
    pub backend: String,
    pub model: Option<String>,
    pub parameters: serde_json::Value,
}

/// Why a policy produced no usable answer (the parser then falls back).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Failure {
    /// timeout, connection, http_status, too_large, invalid_response, ...
    pub cause: String,
    pub message: String,
}

/// One retrieved memory entry (filled by the memory bank).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Neighbour {
    pub id: String,
    pub distance: f64,
    pub rank: u32,
}

/// An entry's label.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, PartialOrd, Ord)]
#[serde(rename_all = "snake_case")]
pub enum Label {
    Good,
    Unsafe,
    Ambiguous,
}

impl Label {
    pub fn name(self) -> &'static str {
        match self {
            Label::Good => "good",
            Label::Unsafe => "unsafe",
            Label::Ambiguous => "ambiguous",
        }
    }
}

/// What the operator said about a decision step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// Stored as it was answered.
    Accept,
    /// Changed (reasoning, action), then stored.
    Edit,
    /// Labelled good, unsafe or ambiguous, then stored.
    Label,
    /// The expert's action and reasoning stored instead.
    Expert,
    /// Recorded, nothing stored.
    Reject,
    /// No verdict: stepped on.
    Skip,
    /// The last verdict undone.
    Undo,
}

impl Verdict {
    pub fn name(self) -> &'static str {
        match self {
            Verdict::Accept => "accept",
            Verdict::Edit => "edit",
            Verdict::Label => "label",
            Verdict::Expert => "expert",
            Verdict::Reject => "reject",
            Verdict::Skip => "skip",
            Verdict::Undo => "undo",
        }
    }
}

/// A verdict, as written to the session.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VerdictRecord {
    pub scenario: String,
    pub seed: u64,
    pub decision: u32,
    pub step: u32,
    pub verdict: Verdict,
    pub action: Option<Action>,
    pub label: Option<Label>,
    pub entry: Option<String>,
}

/// Milliseconds since the Unix epoch (wall time, kept under `wall` in records).
pub fn unix_ms() -> u64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_millis() as u64)
}
