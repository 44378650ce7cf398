//! A memory entry: one past decision step, its features, scene text, reasoning and action,
//! its label, who proposed it, and every revision it went through.

use crosswalk_base::action::Action;
use crosswalk_base::observe::Features;
use serde::{Deserialize, Serialize};

/// 2: the scene key (`observe::key`). Version-1 entries hold the paper's five numbers of a
/// crossing pedestrian (the only steps stored then): read, they are a crossing pedestrian's
/// key with nothing else present.
pub const ENTRY_SCHEMA_VERSION: u32 = 2;

pub use crosswalk_base::record::Label;

/// Who proposed the decision.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Source {
    Operator,
    /// Proposed by a policy (and model) and kept without an operator's edit.
    Auto {
        policy: String,
        model: Option<String>,
    },
}

/// One state of an entry. The last revision is the current one.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Revision {
    pub rev: u32,
    pub unix_ms: u64,
    pub reasoning: String,
    pub action: Action,
    pub label: Label,
    #[serde(default)]
    pub tags: Vec<String>,
    /// A removal is a tombstone revision; undo reverts it.
    #[serde(default)]
    pub deleted: bool,
    /// What made this revision: created, edited, labelled, removed, undo of insert.
    pub change: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Entry {
    pub id: String,
    pub schema_version: u32,
    pub created_unix_ms: u64,
    pub scenario: String,
    pub seed: u64,
    pub step: u32,
    pub features: Features,
    /// Normalised with the key and ranges in force when the entry was made (the index
    /// recomputes from `features` with the current ones).
    pub normalized: Vec<f64>,
    /// The scene as the prompt described it.
    pub scene: String,
    pub source: Source,
    pub revisions: Vec<Revision>,
}

impl Entry {
    /// An entry from its JSON, an older schema brought up to this one.
    pub fn from_json(bytes: &[u8]) -> Result<Entry, serde_json::Error> {
        serde_json::from_slice::<Entry>(bytes).map(Entry::upgraded)
    }

    /// This entry in the current schema: a version-1 entry was stored while its pedestrian
    /// crossed, so its phase is `crossing` (its other objects are absent).
    pub fn upgraded(mut self) -> Entry {
        if self.schema_version < 2 {
            self.features.phase = self.features.phase.or(Some(crosswalk_base::observe::Phase::Crossing));
            self.schema_version = ENTRY_SCHEMA_VERSION;
        }
        self
    }

    pub fn current(&self) -> &Revision {
        self.revisions.last().expect("an entry has at least one revision")
    }

    pub fn is_deleted(&self) -> bool {
        self.current().deleted
    }

    /// Field-level checks beyond the types; the message names the field.
    pub fn check(&self) -> Result<(), (String, String)> {
        let bad = |field: &str, msg: String| Err((field.to_string(), msg));
        if self.id.trim().is_empty() || self.id.len() > 128 || self.id.chars().any(|c| c.is_control()) {
            return bad("id", format!("`{}` is not a usable id (1–128 printable characters)", self.id));
        }
        if self.schema_version > ENTRY_SCHEMA_VERSION {
            return bad(
                "schema_version",
                format!("{} is newer than this crosswalk supports ({ENTRY_SCHEMA_VERSION})", self.schema_version),
            );
        }
        if self.revisions.is_empty() {
            return bad("revisions", "needs at least one revision".into());
        }
        for (i, r) in self.revisions.iter().enumerate() {
            if r.rev as usize != i + 1 {
                return bad(&format!("revisions[{i}].rev"), format!("is {}, expected {}", r.rev, i + 1));
            }
        }
        if !self.features.is_finite() {
            return bad("features", "must be finite numbers".into());
        }
        // 21 and 25: the conflict key before it held the adjacent lanes' room, and before
        // it held the ego's heading.
        if ![5, crosswalk_base::observe::key::FEATURE_NAMES.len(), 21, 25, crosswalk_base::observe::key::CONFLICT_NAMES.len()]
            .contains(&self.normalized.len())
        {
            return bad("normalized", format!("has {} values; a key has 5 (paper), 15 (scene) or 26 (conflict; 21 or 25 in banks written before it held the adjacent lanes or the heading)", self.normalized.len()));
        }
        if self.normalized.iter().any(|v| !(0.0..=1.0).contains(v)) {
            return bad("normalized", "values must lie in [0, 1]".into());
        }
        if self.features.ttc < 0.0 || self.features.v_ego < 0.0 {
            return bad("features", "ttc and v_ego cannot be negative".into());
        }
        Ok(())
    }
}

/// A new entry, named field by field; [`NewEntry::entry`] makes it with its first
/// revision.
#[derive(Debug, Clone)]
pub struct NewEntry {
    pub id: String,
    pub now_ms: u64,
    /// Where the step was: the scenario, the seed and the decision step.
    pub scenario: String,
    pub seed: u64,
    pub step: u32,
    /// Its key, raw and normalised, and its scene text.
    pub features: Features,
    pub normalized: Vec<f64>,
    pub scene: String,
    /// The first revision: what the driver did there and why, and the label.
    pub reasoning: String,
    pub action: Action,
    pub label: Label,
    pub tags: Vec<String>,
    pub source: Source,
}

impl NewEntry {
    pub fn entry(self) -> Entry {
        let NewEntry { id, now_ms, scenario, seed, step, features, normalized, scene, reasoning, action, label, tags, source } = self;
        Entry {
            id,
            schema_version: ENTRY_SCHEMA_VERSION,
            created_unix_ms: now_ms,
            scenario,
            seed,
            step,
            features,
            normalized,
            scene,
            source,
            revisions: vec![Revision { rev: 1, unix_ms: now_ms, reasoning, action, label, tags, deleted: false, change: "created".into() }],
        }
    }
}
