//! What the screen is fed and how it walks it: live episodes or recorded steps, the pause
//! rule, the audit filters and the audit queue.

use super::Step;
use crosswalk_base::action::Action;
use crosswalk_base::metrics::Outcome;
use crosswalk_base::parser::ParseStatus;
use serde::{Deserialize, Serialize};

/// When the curation screen pauses; also the values of `curate --pause` (the variants' docs
/// are its help).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum PauseRule {
    /// Every decision step.
    Every,
    /// Only at steps with something in view: a pedestrian, a sight-blocking vehicle or a
    /// lead vehicle ahead (the paper key: a pedestrian crossing ahead).
    Interaction,
    /// Only when the proposal is doubtful: parse fallback, inconsistent, the expert
    /// disagrees, or TTC below the threshold.
    Doubtful,
    /// Only where the driver goes wrong: its action is not the expert's, or it had no
    /// action of its own (a fallback). Each pause is a correction to teach (DAgger).
    Disagrees,
    /// Only where the model was unsure of its answer: its confidence in the action below
    /// `llm.unsure_below` (0.6). Answers without a confidence (rule policies, servers
    /// that give no log-probabilities) never pause.
    Unsure,
}

impl PauseRule {
    pub fn next(self) -> PauseRule {
        match self {
            PauseRule::Every => PauseRule::Interaction,
            PauseRule::Interaction => PauseRule::Doubtful,
            PauseRule::Doubtful => PauseRule::Disagrees,
            PauseRule::Disagrees => PauseRule::Unsure,
            PauseRule::Unsure => PauseRule::Every,
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            PauseRule::Every => "every step",
            PauseRule::Interaction => "interaction",
            PauseRule::Doubtful => "doubtful",
            PauseRule::Disagrees => "disagrees",
            PauseRule::Unsure => "unsure",
        }
    }
}

/// Filters over recorded steps (audit).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Filter {
    All,
    Fallbacks,
    Inconsistent,
    LowTtc,
    Collisions,
    Disagreements,
    /// The model's confidence below `llm.unsure_below`.
    Unsure,
}

impl Filter {
    pub fn next(self) -> Filter {
        match self {
            Filter::All => Filter::Fallbacks,
            Filter::Fallbacks => Filter::Inconsistent,
            Filter::Inconsistent => Filter::LowTtc,
            Filter::LowTtc => Filter::Collisions,
            Filter::Collisions => Filter::Disagreements,
            Filter::Disagreements => Filter::Unsure,
            Filter::Unsure => Filter::All,
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            Filter::All => "all",
            Filter::Fallbacks => "fallbacks",
            Filter::Inconsistent => "inconsistent",
            Filter::LowTtc => "low TTC",
            Filter::Collisions => "collisions",
            Filter::Disagreements => "disagreements",
            Filter::Unsure => "unsure",
        }
    }
    pub(super) fn keeps(self, s: &Step, ttc_threshold: f64, unsure_below: f64) -> bool {
        match self {
            Filter::All => true,
            Filter::Fallbacks => s.decision.parsed.status == ParseStatus::Fallback,
            Filter::Inconsistent => s.decision.parsed.inconsistent,
            Filter::LowTtc => s.ttc().is_some_and(|t| t < ttc_threshold),
            Filter::Collisions => matches!(s.outcome, Some(Outcome::Collision { .. })),
            Filter::Disagreements => s.disagrees(),
            Filter::Unsure => s.unsure(unsure_below),
        }
    }
}

/// A counterfactual answer at a recorded step: (step, raw answer and action, or error).
pub type CounterfactualAnswer = (usize, Result<(String, Action), super::Failed>);

/// Live episodes or a recorded session.
pub enum Feed {
    Live,
    Recorded {
        steps: Vec<Step>,
        cursor: usize,
        filter: Filter,
        counterfactual: Option<CounterfactualAnswer>,
        other: Option<String>,
        /// The episodes of a batch that need a look (`audit --results`), worst first.
        queue: Option<Queue>,
    },
}

/// One episode of the audit queue: its steps in the feed, where to open it, and whether
/// the operator has reviewed it.
#[derive(Debug, Clone, PartialEq)]
pub struct QueueItem {
    /// The session file, relative to the results folder (`sessions/…jsonl`).
    pub session: String,
    /// Why it is in the queue ("collision with pedestrian ped0", "near miss", …).
    pub why: String,
    /// Its steps: `first..first + len` in the feed.
    pub first: usize,
    pub len: usize,
    /// The step to open it at (the collision's last decision, or the minimum TTC).
    pub critical: usize,
    pub reviewed: bool,
}

impl QueueItem {
    /// Its steps' indices in the feed.
    pub fn steps(&self) -> std::ops::Range<usize> {
        self.first..self.first + self.len
    }
}

/// The audit queue: episodes in order, worst first.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Queue {
    pub items: Vec<QueueItem>,
}

impl Queue {
    pub fn reviewed(&self) -> usize {
        self.items.iter().filter(|i| i.reviewed).count()
    }

    /// The item whose steps hold feed index `at`.
    pub fn item_at(&self, at: usize) -> Option<usize> {
        self.items.iter().position(|i| i.steps().contains(&at))
    }

    /// "7 of 23 reviewed".
    pub fn progress(&self) -> String {
        format!("{} of {} reviewed", self.reviewed(), self.items.len())
    }
}
