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
    pub cause: Cause,
    pub message: String,
}

/// Why a decision fell back, in records and counts (ordered by name, as counts are listed).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Cause {
    /// The model server did not answer in time.
    Timeout,
    /// It could not be reached.
    Connection,
    /// It answered with an HTTP error.
    HttpStatus,
    /// Its answer was larger than allowed.
    TooLarge,
    /// Its answer was not what the API says.
    InvalidResponse,
    /// The request ended without an answer (a bug, or the program stopping).
    Internal,
    /// A replay reached a step the recorded run did not apply.
    Unrecorded,
    /// An answer came, but no action could be read from it.
    NoAction,
    /// Memory gave no neighbour to decide from (`knn` over an empty bank).
    NoNeighbour,
    /// A cause this crosswalk does not know (a record from a newer one).
    #[serde(other)]
    Other,
}

impl Cause {
    pub fn name(self) -> &'static str {
        match self {
            Cause::Timeout => "timeout",
            Cause::Connection => "connection",
            Cause::HttpStatus => "http_status",
            Cause::TooLarge => "too_large",
            Cause::InvalidResponse => "invalid_response",
            Cause::Internal => "internal",
            Cause::Unrecorded => "unrecorded",
            Cause::NoAction => "no_action",
            Cause::NoNeighbour => "no_neighbour",
            Cause::Other => "other",
        }
    }
}

impl Ord for Cause {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.name().cmp(other.name())
    }
}

impl PartialOrd for Cause {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

impl std::fmt::Display for Cause {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// One retrieved memory entry (filled by the memory bank).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Neighbour {
    pub id: String,
    pub distance: f64,
    pub rank: u32,
    /// Retrieved as its mirror image (left and right swapped; `memory.mirror`).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub mirrored: bool,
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

#[cfg(test)]
mod tests {
    use super::{Cause, Failure};

    /// Causes are written as the words records always had; one this crosswalk does not
    /// know reads as `other` instead of failing the whole session.
    #[test]
    fn causes_read_and_write_as_words() {
        let f = Failure { cause: Cause::HttpStatus, message: "503".into() };
        assert_eq!(serde_json::to_string(&f).unwrap(), r#"{"cause":"http_status","message":"503"}"#);
        let counts: std::collections::BTreeMap<Cause, u32> = [(Cause::Timeout, 2), (Cause::NoAction, 1)].into();
        assert_eq!(serde_json::to_string(&counts).unwrap(), r#"{"no_action":1,"timeout":2}"#, "by name");
        let newer: Failure = serde_json::from_str(r#"{"cause":"rate_limited","message":"m"}"#).unwrap();
        assert_eq!(newer.cause, Cause::Other);
        assert_eq!(Cause::TooLarge.to_string(), "too_large");
    }
}
