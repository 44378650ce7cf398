//! A retrieved neighbour, as stored and as seen (its mirror image), and what the decision
//! loop retrieves from.

use crate::entry::Entry;
use crosswalk_base::action::Action;
use crosswalk_base::observe::{Features, Key};
use crosswalk_base::prompt::Example;
use serde::{Deserialize, Serialize};

/// One retrieved entry.
#[derive(Debug, Clone, PartialEq)]
pub struct Retrieved {
    /// The entry as stored (a mirrored neighbour's entry is not mirrored: read it through
    /// `features` and `action`).
    pub entry: Entry,
    pub distance: f64,
    pub rank: u32,
    /// Retrieved as its mirror image (`MemoryConfig::mirror`).
    pub mirrored: bool,
}

impl Retrieved {
    /// The session record of this neighbour.
    pub fn neighbour(&self) -> crosswalk_base::record::Neighbour {
        crosswalk_base::record::Neighbour { id: self.entry.id.clone(), distance: self.distance, rank: self.rank, mirrored: self.mirrored }
    }

    /// Its scene as retrieved: the mirror image when `mirrored`.
    pub fn features(&self) -> Features {
        as_retrieved(&self.entry.features, self.entry.current().action, self.mirrored).0
    }

    /// Its action as retrieved: a turn the other way when `mirrored`.
    pub fn action(&self) -> Action {
        as_retrieved(&self.entry.features, self.entry.current().action, self.mirrored).1
    }

    /// As a prompt's example: a mirrored one says so and swaps left and right in its words.
    pub fn example(&self) -> Example {
        let r = self.entry.current();
        let (scene, reasoning) = if self.mirrored {
            (
                format!("(The mirror image of a stored scene: left and right swapped.)\n{}", mirror_words(&self.entry.scene)),
                mirror_words(&r.reasoning),
            )
        } else {
            (self.entry.scene.clone(), r.reasoning.clone())
        };
        Example { scene, reasoning, action: self.action(), features: Some(self.features()), distance: Some(self.distance) }
    }
}

/// A stored scene and action as a neighbour retrieved them: the mirror image and a turn the
/// other way when `mirrored` (a scene with no mirror image of its own is its own).
pub fn as_retrieved(f: &Features, action: Action, mirrored: bool) -> (Features, Action) {
    if mirrored {
        (f.mirrored().unwrap_or(*f), action.mirrored())
    } else {
        (*f, action)
    }
}

/// Text with "left" and "right" swapped (as words, and in "leftmost"), for a mirrored
/// example.
pub fn mirror_words(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut rest = text;
    while !rest.is_empty() {
        let at_word = out.chars().last().is_none_or(|c| !c.is_alphanumeric());
        let ends = |tail: &str| tail.starts_with("most") || tail.chars().next().is_none_or(|c| !c.is_alphanumeric());
        let swap = [("left", "right"), ("right", "left"), ("Left", "Right"), ("Right", "Left")]
            .into_iter()
            .find(|(from, _)| at_word && rest.starts_with(from) && ends(&rest[from.len()..]));
        match swap {
            Some((from, to)) => {
                out.push_str(to);
                rest = &rest[from.len()..];
            }
            None => {
                let c = rest.chars().next().expect("not empty");
                out.push(c);
                rest = &rest[c.len_utf8()..];
            }
        }
    }
    out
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
    /// The key it retrieves with.
    fn key(&self) -> Key;

    /// The neighbours of a decision step: the k nearest when the step has something to
    /// remember under the key, none otherwise (`Observation::memory_features`).
    fn retrieve_at(&self, obs: &crosswalk_base::observe::Observation) -> Vec<Retrieved> {
        obs.memory_features(self.key()).map(|f| self.retrieve(&f)).unwrap_or_default()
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
    fn key(&self) -> Key {
        match self.lock() {
            Ok(b) => b.key(),
            Err(p) => p.into_inner().key(),
        }
    }
}
