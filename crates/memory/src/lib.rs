//! Memory: past good decisions as weighted, normalised feature vectors, retrieved by kNN
//! and rendered as few-shot examples; the vote of the nearest labels, and the audit of a
//! bank's entries against each other.
//!
//! Layers, top to bottom; a module uses only modules on the lines below its own
//! (tests/it/layers.rs checks it):
//!
//! - audit, bank — what a bank's entries say against each other; the durable sled store the curation screen writes into
//! - jsonl — the exchange format (and a read-only in-memory bank)
//! - index, retrieved — the kiddo k-d trees; a retrieved neighbour and what retrieves them
//! - features — the normalisation and weighting of the key (`observe::key`), and `[memory]`
//! - entry, vote — a stored decision and its revisions; the vote of the nearest labels

pub mod audit;
pub mod bank;
pub mod entry;
pub mod features;
pub mod index;
pub mod jsonl;
pub mod retrieved;
pub mod vote;

pub use bank::{Bank, BankError, BankStats};
use crosswalk_base::action::Action;
use crosswalk_base::observe::Features;
pub use entry::{Entry, Label, Revision, Source};
pub use features::MemoryConfig;
pub use index::Index;
pub use jsonl::{JsonlBank, JsonlError};

pub use retrieved::{as_retrieved, mirror_words, BankInfo, Retrieved, Retriever};

/// The bank at `path` to retrieve from: a JSONL file (read-only, in memory) or a bank
/// directory (opened to read: a read-only mount, a full disk or another process holding
/// it still serves, from a private copy).
pub fn open_retriever(path: &std::path::Path, cfg: &MemoryConfig) -> crosswalk_base::error::Result<Box<dyn Retriever>> {
    if path.is_file() {
        Ok(Box::new(JsonlBank::load(path, cfg)?))
    } else if path.is_dir() {
        Ok(Box::new(Bank::open_read(path, cfg)?))
    } else {
        Err(crosswalk_base::error::Error::bad_input(format!("--memory {}: no such bank directory or JSONL file", path.display())))
    }
}

/// As [`open_retriever`], for a batch's worker process: a bank directory is read from a
/// private copy (the batch's own process holds it).
pub fn open_retriever_copy(path: &std::path::Path, cfg: &MemoryConfig) -> crosswalk_base::error::Result<Box<dyn Retriever>> {
    if path.is_dir() {
        Ok(Box::new(Bank::open_copy(path, cfg, "a batch worker's copy".into())?))
    } else {
        open_retriever(path, cfg)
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
    let mut f = Features::pedestrian(rnd() * 70.0 - 10.0, rnd() * 16.0 - 8.0, rnd() * 15.0, rnd() * 4.0 - 2.0, rnd() * 10.0);
    f.phase = crosswalk_base::observe::Phase::from_code((rnd() * 7.0).floor());
    if rnd() < 0.5 {
        f.occluder = Some(crosswalk_base::observe::Occluder { ahead: rnd() * 50.0 - 10.0, gap: rnd() * 4.0 });
    }
    if rnd() < 0.5 {
        let room = |a: f64, b: f64| crosswalk_base::observe::key::LaneGap {
            ahead: a * crosswalk_base::observe::key::LANE_GAP_CAP,
            behind: b * crosswalk_base::observe::key::LANE_GAP_CAP,
        };
        f.lead = Some(crosswalk_base::observe::Lead {
            gap: rnd() * 60.0,
            closing: rnd() * 15.0 - 5.0,
            left: room(rnd(), rnd()),
            right: room(rnd(), rnd()),
            heading: rnd() * 0.4 - 0.2,
        });
    }
    f.others = (rnd() * 4.0) as u32;
    let action = Action::ALL[(rnd() * 5.0) as usize % 5];
    entry::NewEntry {
        id: format!("syn-{seed}-{i:08}"),
        now_ms: 0,
        scenario: "synthetic".into(),
        seed,
        step: i as u32,
        features: f,
        normalized: cfg.normalize(&f),
        scene: "synthetic scene".into(),
        reasoning: "synthetic reasoning".into(),
        action,
        label: Label::Good,
        tags: vec![],
        source: Source::Auto { policy: "synthetic".into(), model: None },
    }
    .entry()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crosswalk_base::observe::key::{LaneGap, Lead};

    #[test]
    fn a_mirrored_neighbour_reads_and_shows_as_its_mirror_image() {
        let cfg = MemoryConfig::default();
        let mut e = synthetic(1, 1, &cfg);
        e.features = Features {
            lead: Some(Lead {
                left: LaneGap { ahead: 0.0, behind: 0.0 },
                right: LaneGap { ahead: 30.0, behind: 40.0 },
                ..Lead::new(8.0, 0.7)
            }),
            ..Features::nothing(3.5)
        };
        e.scene = "Ego in lane 3 (leftmost road lane). The right lane is clear.".into();
        e.revisions.last_mut().unwrap().action = Action::TurnRight;
        e.revisions.last_mut().unwrap().reasoning = "The right lane is clear, so I change to it; rightly.".into();
        let r = Retrieved { entry: e.clone(), distance: 0.1, rank: 1, mirrored: true };
        assert_eq!(r.action(), Action::TurnLeft);
        assert_eq!(r.features().lead.unwrap().left.ahead, 30.0);
        let ex = r.example();
        assert_eq!((ex.action, ex.features), (Action::TurnLeft, Some(r.features())));
        assert_eq!(
            ex.scene,
            "(The mirror image of a stored scene: left and right swapped.)\nEgo in lane 3 (rightmost road lane). The left lane is clear."
        );
        assert_eq!(ex.reasoning, "The left lane is clear, so I change to it; rightly.", "only whole words and word starts swap");
        assert!(r.neighbour().mirrored);
        // The stored entry is untouched, and an unmirrored neighbour reads as stored.
        assert_eq!(r.entry, e);
        let plain = Retrieved { mirrored: false, ..r };
        assert_eq!((plain.action(), plain.example().scene), (Action::TurnRight, e.scene.clone()));
        let rec = serde_json::to_string(&plain.neighbour()).unwrap();
        assert!(!rec.contains("mirrored"), "unmirrored records stay as they were: {rec}");
    }
}
