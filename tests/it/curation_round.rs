//! A measured curation round, end to end on real SUMO: a batch with a bank, `audit
//! --results` over its failures with a scripted operator who takes the expert's action
//! where the policy disagreed, the entries stored into the bank (sled), and the same
//! batch again. The failures must fall, on the reviewed seeds and on seeds the operator
//! never saw. The counts, actions and keystrokes are printed (`--nocapture`) for the record.

use crate::support;

use crosswalk_batch::review::{self, Reviewed};
use crosswalk_curation::effects::{Back, Reply};
use crosswalk_curation::{Curation, Event, Feed, UiAction};
use crosswalk_memory::{Bank, MemoryConfig};
use crosswalk_ops::audit::{self, Audit, AuditOptions, AuditSource};
use crosswalk_ops::{PolicyOptions, Setup, SetupOptions};
use std::path::Path;
use std::sync::Arc;

use support::bin::ROOT;
const SEEDS: &str = "20";

fn crosswalk(dir: &Path, args: &[&str]) -> String {
    let out = support::bin::crosswalk().current_dir(dir).args(args).output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(out.status.success(), "crosswalk {args:?}\n{stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    stdout
}

fn batch(dir: &Path, scenario: &str, out: &str) -> Vec<review::Queued> {
    batch_on(dir, scenario, out, &["--seeds", SEEDS])
}

fn batch_on(dir: &Path, scenario: &str, out: &str, seeds: &[&str]) -> Vec<review::Queued> {
    let mut args = vec!["batch", "--scenario", scenario, "--policy", "knn", "--memory", "bank", "--out-dir", out];
    args.extend(seeds);
    crosswalk(dir, &args);
    review::queue(&review::rows(&dir.join(out)).unwrap(), crosswalk_llm::LlmConfig::default().unsure_below)
}

/// What a round changed: the episodes to review (failures and near misses) on the
/// reviewed seeds and on held-out ones, before and after.
struct Round {
    before: Vec<review::Queued>,
    after: Vec<review::Queued>,
    held_out_before: Vec<review::Queued>,
    held_out_after: Vec<review::Queued>,
}

/// An operator's pass over a batch's queue: only the steps where the policy and the expert
/// disagree are shown (the filter), and in each queued episode, from its critical step
/// along `walk` (back to its first such step; then, for a whole episode, forward to its
/// last), the expert's action is taken on every one with something to remember; then the
/// next episode (]). Returns the entries stored.
fn audit_pass(dir: &Path, out: &str, walk: &[UiAction], keys: &mut std::collections::BTreeMap<String, usize>) -> usize {
    let setup = Setup::new(&SetupOptions { data_dir: Some(ROOT.into()), ..SetupOptions::default() }).unwrap();
    let results = dir.join(out);
    let source = AuditSource::Results(results.clone());
    let policy = PolicyOptions { prompt_layout: Some("chat".into()), ..PolicyOptions::default() };
    let o = AuditOptions { source, bank: Some(dir.join("bank")), what_if: None, policy, sessions: dir.join("audits") };
    // The audit as `crosswalk audit --results` opens it, its effects performed by the same
    // effector as on the screen (stores durable before `Stored` comes back).
    let Audit { mut app, mut effector, .. } = audit::open(setup, o).unwrap();
    let episodes = app.queue().unwrap().items.len();
    let (tx, rx) = std::sync::mpsc::channel();
    let back: Back = Arc::new(move |r| {
        let _ = tx.send(r);
    });
    let mut stored = 0usize;
    let mut press = |app: &mut Curation, a: UiAction| {
        *keys.entry(format!("{a:?}")).or_default() += 1;
        let mut fx = app.handle(Event::Action(a));
        while !fx.is_empty() {
            assert!(effector.perform(std::mem::take(&mut fx), app, &back, &|job| job()));
            while let Ok(reply) = rx.try_recv() {
                match reply {
                    Reply::Event(ev) => {
                        stored += matches!(ev, Event::Stored { result: Ok(_), .. }) as usize;
                        fx.extend(app.handle(ev));
                    }
                    Reply::Verdict(v) => effector.record(v, &back),
                }
            }
        }
    };
    for _ in 0..5 {
        press(&mut app, UiAction::Filter);
    }
    let cursor = |app: &Curation| match &app.feed {
        Feed::Recorded { cursor, steps, .. } => (*cursor, steps[*cursor].clone()),
        Feed::Live => unreachable!(),
    };
    for _ in 0..episodes {
        let mut seen = std::collections::BTreeSet::new();
        for direction in walk {
            loop {
                let (at, s) = cursor(&app);
                if seen.insert(at) && s.disagrees() && s.decision.obs.memory_features(crosswalk_base::observe::Key::default()).is_some() {
                    press(&mut app, UiAction::TakeExpert);
                }
                press(&mut app, *direction);
                if cursor(&app).0 == at {
                    break;
                }
            }
        }
        press(&mut app, UiAction::NextEpisode);
    }
    let q = app.queue().unwrap();
    assert_eq!(q.reviewed(), episodes, "{}", q.progress());
    // The queue's progress survives a restart.
    assert_eq!(Reviewed::load(&results).unwrap().reviewed.len(), episodes);
    stored
}

/// Up to `rounds` audit passes over the reviewed seeds (each over the batch the previous
/// one left), stopping when a pass stores nothing or nothing is left to review.
fn round(scenario: &str, rounds: usize, held_out: &str, walk: &[UiAction]) -> Round {
    // Seeds the operator never saw.
    let held = ["--seed-range", held_out];
    let tmp = support::bin::scratch();
    let dir = tmp.path();
    // The starting bank: 82 of the expert's own steps on single-crossing (no corrections,
    // no pedestrian who turns back, no parked car).
    crosswalk(dir, &["bank", "build", "--scenario", "single-crossing", "--target", "82", "--seed-range", "1001-1400", "-o", "start.jsonl"]);
    crosswalk(dir, &["bank", "import", "start.jsonl", "--bank", "bank"]);
    let before = batch(dir, scenario, "round1");
    let held_out_before = batch_on(dir, scenario, "held1", &held);
    assert!(!before.is_empty(), "the starting bank fails somewhere, or there is nothing to curate");

    let mut keys = std::collections::BTreeMap::<String, usize>::new();
    let (mut stored, mut queued, mut passes) = (0usize, before.clone(), 0usize);
    let mut out = "round1".to_string();
    while passes < rounds && !queued.is_empty() {
        let n = audit_pass(dir, &out, walk, &mut keys);
        stored += n;
        passes += 1;
        out = format!("round{}", passes + 1);
        queued = batch(dir, scenario, &out);
        println!("pass {passes} on {scenario}: {n} entries stored; then {} episodes to review", queued.len());
        if n == 0 {
            break;
        }
    }
    assert!(stored > 0, "the operator stored nothing");
    let after = queued;
    let entries = Bank::open(&dir.join("bank"), &MemoryConfig::default()).unwrap().live_len();
    let held_out_after = batch_on(dir, scenario, "held2", &held);
    let by_reason = |q: &[review::Queued]| {
        let mut m = std::collections::BTreeMap::new();
        for e in q {
            *m.entry(e.reason.name()).or_insert(0) += 1;
        }
        m
    };
    // What the policy did, not only its score: its actions over each round's episodes.
    let actions = |out: &str| {
        let mut m = std::collections::BTreeMap::<String, usize>::new();
        for f in std::fs::read_dir(dir.join(out).join("sessions")).unwrap().flatten() {
            for r in crosswalk_decision::session::read_session(&f.path()).unwrap() {
                if let crosswalk_decision::session::Record::Decision(d) = r {
                    *m.entry(d.parsed.action.name().to_string()).or_default() += 1;
                }
            }
        }
        m
    };
    println!("actions before: {:?}; after: {:?}", actions("round1"), actions(&out));
    println!(
        "held-out seeds {held_out} (never reviewed): {} to review before ({:?}), {} after ({:?})",
        held_out_before.len(),
        by_reason(&held_out_before),
        held_out_after.len(),
        by_reason(&held_out_after)
    );
    println!(
        "curation on {scenario}, knn, seeds 1-{SEEDS}, {passes} audit passes: {} episodes to review before ({:?}), {} after ({:?}); {stored} entries stored ({entries} in the bank) with {} keystrokes {keys:?}",
        before.len(),
        by_reason(&before),
        after.len(),
        by_reason(&after),
        keys.values().sum::<usize>()
    );
    Round { before, after, held_out_before, held_out_after }
}

/// A measurement (minutes, needs SUMO); scripts/test runs it: ignored by a plain `cargo test`, run with
/// `cargo test -- --ignored measure::` or `scripts/test`.
mod measure {
    use super::*;

    #[test]
    #[ignore = "a measurement (minutes, needs SUMO); scripts/test runs it"]
    fn a_curation_round_from_a_batchs_failures_lowers_them() {
        let r = round("turn-back", 1, "21-60", &[UiAction::Back]);
        assert!(r.after.len() < r.before.len(), "failures {} before the round, {} after", r.before.len(), r.after.len());
        assert!(
            r.held_out_after.len() < r.held_out_before.len(),
            "on seeds the operator never saw: {} before, {} after",
            r.held_out_before.len(),
            r.held_out_after.len()
        );
    }

    /// Occluded-child from the single-crossing bank, which has never seen a parked car: the
    /// operator audits seeds 1-20 until they pass (a round stores the expert's slowing beside
    /// the parked row; the next, where the driver then stands still, its moving off again), and
    /// the failures on seeds 21-40, never reviewed, fall to at most 2 of 20.
    #[test]
    #[ignore = "a measurement (minutes, needs SUMO); scripts/test runs it"]
    fn curating_occluded_child_from_the_single_crossing_bank_teaches_the_parked_row() {
        let r = round("occluded-child", 3, "21-40", &[UiAction::Back, UiAction::Forward]);
        let failed = |q: &[review::Queued]| q.iter().filter(|e| e.reason != review::Reason::NearMiss).count();
        assert!(failed(&r.before) > 2, "the starting bank should fail on occluded-child: {}", failed(&r.before));
        assert!(failed(&r.held_out_after) <= 2, "held-out failures after curation: {} of 20", failed(&r.held_out_after));
    }
}
