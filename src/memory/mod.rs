//! Memory: past good decisions as weighted, normalised feature vectors, retrieved by kNN
//! and rendered as few-shot examples. `bank` is the durable sled store the curation screen
//! writes into; `jsonl` the exchange format (and a read-only in-memory bank); `index` the
//! kiddo k-d trees; `features` the normalisation and weighting of design §5.

pub mod bank;
pub mod entry;
pub mod features;
pub mod index;
pub mod jsonl;

pub use bank::{Bank, BankError};
pub use entry::{Entry, Label, Revision, Source};
pub use features::MemoryConfig;
pub use index::Index;
pub use jsonl::{JsonlBank, JsonlError};

use crate::action::Action;
use crate::observe::Features;
use crate::prompt::Example;
use serde::{Deserialize, Serialize};

/// One retrieved entry.
#[derive(Debug, Clone, PartialEq)]
pub struct Retrieved {
    pub entry: Entry,
    pub distance: f64,
    pub rank: u32,
}

impl Retrieved {
    /// The session record of this neighbour.
    pub fn neighbour(&self) -> crate::record::Neighbour {
        crate::record::Neighbour { id: self.entry.id.clone(), distance: self.distance, rank: self.rank }
    }

    pub fn example(&self) -> Example {
        let r = self.entry.current();
        Example { scene: self.entry.scene.clone(), reasoning: r.reasoning.clone(), action: r.action, features: Some(self.entry.features) }
    }
}

/// What a results file says about the bank a condition used.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BankInfo {
    pub id: String,
    pub entries: usize,
    pub retrievable: usize,
    pub content_hash: String,
    pub source: String,
}

/// Anything the decision loop can retrieve neighbours from.
pub trait Retriever: Sync {
    /// The k nearest retrievable entries to `features`, nearest first.
    fn retrieve(&self, features: &Features) -> Vec<Retrieved>;
    fn info(&self) -> BankInfo;

    /// The neighbours of a decision step: the k nearest while a pedestrian interaction is
    /// under way, none otherwise (`Observation::memory_features`).
    fn retrieve_at(&self, obs: &crate::observe::Observation) -> Vec<Retrieved> {
        obs.memory_features().map(|f| self.retrieve(f)).unwrap_or_default()
    }
}

/// A bank shared with the curation screen: locked only while it retrieves.
impl<R: Retriever + Send> Retriever for std::sync::Mutex<R> {
    fn retrieve(&self, features: &Features) -> Vec<Retrieved> {
        self.lock().map(|b| b.retrieve(features)).unwrap_or_default()
    }
    fn info(&self) -> BankInfo {
        match self.lock() {
            Ok(b) => b.info(),
            Err(p) => p.into_inner().info(),
        }
    }
}

/// A synthetic entry with features spread over the normalised ranges.
pub fn synthetic(i: u64, seed: u64, cfg: &MemoryConfig) -> Entry {
    let mut x = seed.wrapping_mul(0x9E3779B97F4A7C15) ^ i.wrapping_mul(0xBF58476D1CE4E5B9);
    let mut rnd = || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        (x >> 11) as f64 / (1u64 << 53) as f64
    };
    let f = Features { dx: rnd() * 70.0 - 10.0, dy: rnd() * 16.0 - 8.0, v_ego: rnd() * 15.0, v_ped: rnd() * 4.0 - 2.0, ttc: rnd() * 10.0 };
    let action = Action::ALL[(rnd() * 5.0) as usize % 5];
    entry::new_entry(
        format!("syn-{seed}-{i:08}"),
        0,
        "synthetic",
        seed,
        i as u32,
        f,
        cfg.normalize(&f),
        "synthetic scene".into(),
        "synthetic reasoning".into(),
        action,
        Label::Good,
        vec![],
        Source::Auto { policy: "synthetic".into(), model: None },
    )
}
