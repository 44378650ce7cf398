//! The memory bank on real sled directories, through the library and the binary.

use crate::support;

use crosswalk_base::action::Action;
use crosswalk_base::observe::Features;
use crosswalk_memory::entry::{Label, NewEntry, Source};
use crosswalk_memory::jsonl::{self, Provenance};
use crosswalk_memory::{Bank, BankError, JsonlBank, MemoryConfig, Retriever};
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

use support::bin::ROOT;

fn bin() -> Command {
    support::bin::crosswalk()
}

fn run(args: &[&str]) -> (Option<i32>, String, String) {
    let o = bin().args(args).output().unwrap();
    (o.status.code(), String::from_utf8_lossy(&o.stdout).into(), String::from_utf8_lossy(&o.stderr).into())
}

fn entry(id: &str, dx: f64, action: Action) -> crosswalk_memory::Entry {
    let cfg = MemoryConfig::default();
    let f = Features::pedestrian(dx, 2.0, 8.0, 1.0, 4.0);
    NewEntry {
        id: id.into(),
        now_ms: 1,
        scenario: "single-crossing".into(),
        seed: 1,
        step: 10,
        features: f,
        normalized: cfg.normalize(&f),
        scene: "scene".into(),
        reasoning: "reason".into(),
        action,
        label: Label::Good,
        tags: vec![],
        source: Source::Operator,
    }
    .entry()
}

fn new_bank(dir: &Path) -> Bank {
    Bank::create(dir, "t", &Provenance::default(), &MemoryConfig::default()).unwrap()
}

#[test]
fn revisions_undo_and_tombstones_survive_reopen() {
    let tmp = support::bin::scratch();
    let dir = tmp.path().join("b");
    let cfg = MemoryConfig::default();
    {
        let mut b = new_bank(&dir);
        b.insert(&entry("a", 10.0, Action::Decelerate)).unwrap();
        b.insert(&entry("b", 30.0, Action::Idle)).unwrap();
        assert!(matches!(b.insert(&entry("a", 1.0, Action::Idle)), Err(BankError::Duplicate { .. })));
        b.edit("a", "edited reasoning", Action::TurnLeft).unwrap();
        b.label("b", Label::Unsafe, &["near-miss".to_string()]).unwrap();
        assert_eq!(b.retrievable_len(), 1, "unsafe entries are never retrieved");
        assert!(b.remove("a").unwrap().1, "removed now");
        assert_eq!(b.retrievable_len(), 0);
    }
    let mut b = Bank::open(&dir, &cfg).unwrap();
    let a = b.get("a").unwrap();
    assert_eq!(a.revisions.len(), 3);
    assert!(a.is_deleted());
    // Undo the removal, then the edit.
    let a = b.undo("a").unwrap();
    assert!(!a.is_deleted() && a.current().action == Action::TurnLeft);
    let a = b.undo("a").unwrap();
    assert_eq!(a.current().action, Action::Decelerate);
    assert_eq!(a.current().reasoning, "reason");
    assert_eq!(b.retrievable_len(), 1);
    // Undoing the creation leaves a tombstone, which undo reverts again.
    assert!(b.undo("a").unwrap().is_deleted());
    assert!(!b.undo("a").unwrap().is_deleted());
    let b_entry = b.get("b").unwrap();
    assert_eq!((b_entry.current().label, b_entry.current().tags.clone()), (Label::Unsafe, vec!["near-miss".to_string()]));
    let stats = b.stats().unwrap();
    assert_eq!(stats.entries, 2);
    assert_eq!(stats.by_label["unsafe"], 1);
    assert!(matches!(b.get("zzz"), Err(BankError::NoEntry { .. })));
}

/// `rm` of a removed entry is a no-op that says so, `undo` then restores it, `list --all`
/// marks it while removed; a path that is no bank gets the hint that fits it.
#[test]
fn bank_verbs_are_idempotent_and_wrong_paths_get_the_right_hint() {
    let tmp = support::bin::scratch();
    let dir = tmp.path().join("b");
    let mut b = new_bank(&dir);
    b.insert(&entry("a", 5.0, Action::Decelerate)).unwrap();
    drop(b);
    let bank = dir.to_str().unwrap();
    let (code, out, err) = run(&["bank", "rm", "a", "--bank", bank]);
    assert_eq!(code, Some(0), "{err}");
    assert!(out.contains("removed a"), "{out}");
    let (code, out, _) = run(&["bank", "rm", "a", "--bank", bank]);
    assert_eq!(code, Some(0));
    assert!(out.contains("a was already removed; nothing changed"), "{out}");
    let (_, listed, _) = run(&["bank", "list", "--all", "--bank", bank]);
    assert!(listed.lines().any(|l| l.starts_with("a ") && l.ends_with("[removed]")), "{listed}");
    let (_, json, _) = run(&["bank", "list", "--all", "--json", "--bank", bank]);
    let v: serde_json::Value = serde_json::from_str(json.lines().next().unwrap()).unwrap();
    assert_eq!((v["id"].as_str(), v["removed"].as_bool(), v["action"].as_str()), (Some("a"), Some(true), Some("decelerate")), "{json}");
    let (_, live, _) = run(&["bank", "list", "--bank", bank]);
    assert!(!live.lines().any(|l| l.starts_with("a ")), "a removed entry is not listed without --all: {live}");
    let (code, out, err) = run(&["bank", "undo", "a", "--bank", bank]);
    assert_eq!(code, Some(0), "{err}");
    assert!(out.contains("now revision 1 (created)") && !out.contains("removed"), "undo restores it: {out}");
    // `show --json`: the entry on one line; the undo stepped back past the tombstone.
    let (code, out, err) = run(&["bank", "show", "a", "--json", "--bank", bank]);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(out.lines().count(), 1, "{out}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!((v["id"].as_str(), v["revisions"].as_array().map(Vec::len)), (Some("a"), Some(1)), "{v}");
    assert_eq!(v["revisions"][0]["deleted"].as_bool(), Some(false), "{v}");
    // No such folder; a JSONL file given as the bank.
    let missing = tmp.path().join("nowhere");
    let (code, _, err) = run(&["bank", "stats", "--bank", missing.to_str().unwrap()]);
    assert_eq!(code, Some(2));
    assert!(err.contains("no such folder") && err.contains("bank new"), "{err}");
    // A JSONL file given as the bank reads as one (every_reading_verb_…); a bad one is
    // the user's input, named with its line; a verb that writes says to import it.
    let file = tmp.path().join("bank.jsonl");
    std::fs::write(&file, "{}\n").unwrap();
    let (code, _, err) = run(&["bank", "list", "--bank", file.to_str().unwrap()]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("bank.jsonl:1:"), "{err}");
    let (code, _, err) = run(&["bank", "rm", "--bank", file.to_str().unwrap(), "a"]);
    assert_eq!(code, Some(2));
    assert!(err.contains("is a file, not a bank folder") && err.contains("bank import"), "{err}");
}

/// A reader that closes the pipe early (`| head -1`) ends the listing quietly: status 0,
/// nothing on stderr.
#[test]
fn a_closed_pipe_ends_a_listing_quietly() {
    use std::io::{BufRead, BufReader};
    let tmp = support::bin::scratch();
    let bank = tmp.path().join("scenes");
    let (code, _, err) = run(&["bank", "import", shipped("scenes").to_str().unwrap(), "--bank", bank.to_str().unwrap()]);
    assert_eq!(code, Some(0), "{err}");
    // Thousands of lines: far more than a pipe holds, so the program writes into a closed one.
    for args in [["bank", "list", "--bank"], ["bank", "export", "--bank"]] {
        let mut cmd = bin();
        cmd.args(args).arg(&bank).stdout(std::process::Stdio::piped()).stderr(std::process::Stdio::piped());
        let mut child = cmd.spawn().unwrap();
        let mut first = String::new();
        BufReader::new(child.stdout.take().unwrap()).read_line(&mut first).unwrap();
        let out = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!first.is_empty(), "{args:?}: a first line");
        assert_eq!(out.status.code(), Some(0), "{args:?}: {err}");
        assert!(err.is_empty(), "{args:?}: quiet, but: {err}");
    }
}

#[test]
fn the_live_count_follows_every_change() {
    let tmp = support::bin::scratch();
    let dir = tmp.path().join("b");
    let mut b = new_bank(&dir);
    let scan = |b: &Bank| b.entries().unwrap().iter().filter(|e| !e.is_deleted()).count();
    assert_eq!(b.live_len(), 0);
    type Change = Box<dyn Fn(&mut Bank)>;
    let steps: Vec<Change> = vec![
        Box::new(|b| b.insert(&entry("a", 10.0, Action::Decelerate)).unwrap()),
        Box::new(|b| b.insert(&entry("b", 20.0, Action::Idle)).unwrap()),
        Box::new(|b| b.insert(&entry("c", 30.0, Action::Idle)).unwrap()),
        Box::new(|b| drop(b.remove("b").unwrap())),
        Box::new(|b| drop(b.label("a", Label::Unsafe, &[]).unwrap())),
        Box::new(|b| drop(b.undo("b").unwrap())),
        Box::new(|b| drop(b.undo_last().unwrap())),
        Box::new(|b| drop(b.remove("c").unwrap())),
        Box::new(|b| drop(b.edit("a", "r", Action::Idle).unwrap())),
    ];
    for (i, step) in steps.iter().enumerate() {
        step(&mut b);
        assert_eq!(b.live_len(), scan(&b), "after step {i}");
        if i % 3 == 2 {
            // The count is kept with the entries: right again after reopening.
            drop(b);
            b = Bank::open(&dir, &MemoryConfig::default()).unwrap();
            assert_eq!(b.live_len(), scan(&b), "after step {i}, reopened");
        }
    }
    let live = b.live_len();
    drop(b);
    assert_eq!(Bank::open(&dir, &MemoryConfig::default()).unwrap().live_len(), live, "the same after reopening");
}

#[test]
fn retrieval_returns_k_nearest_with_distances() {
    let tmp = support::bin::scratch();
    let mut b = new_bank(&tmp.path().join("b"));
    for i in 0..20 {
        b.insert(&entry(&format!("e{i:02}"), i as f64 * 3.0, Action::Decelerate)).unwrap();
    }
    let q = Features::pedestrian(30.5, 2.0, 8.0, 1.0, 4.0);
    let got = b.retrieve(&q);
    // k = 5 by default.
    assert_eq!(got.iter().map(|r| r.entry.id.as_str()).collect::<Vec<_>>(), ["e10", "e11", "e09", "e12", "e08"]);
    assert_eq!(got.iter().map(|r| r.rank).collect::<Vec<_>>(), [1, 2, 3, 4, 5]);
    assert!(got.windows(2).all(|w| w[0].distance <= w[1].distance) && got[0].distance < got[1].distance);
    assert_eq!(got[0].example().action, crosswalk_base::action::Action::Decelerate);
}

#[test]
fn a_bank_in_use_is_reported_as_such() {
    let tmp = support::bin::scratch();
    let dir = tmp.path().join("b");
    let _held = new_bank(&dir);
    let (code, _, err) = run(&["bank", "stats", "--bank", dir.to_str().unwrap()]);
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("in use"), "{err}");
}

#[test]
fn schema_versions_newer_refused_older_migrated() {
    let tmp = support::bin::scratch();
    let dir = tmp.path().join("b");
    {
        let mut b = new_bank(&dir);
        b.insert(&entry("a", 10.0, Action::Idle)).unwrap();
    }
    let set_version = |v: u32, clear_vectors: bool| {
        // A dropped sled handle releases its lock only once its flusher thread stops.
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(2);
        let db = loop {
            match sled::open(&dir) {
                Ok(db) => break db,
                Err(e) if std::time::Instant::now() < deadline && e.to_string().contains("WouldBlock") => {
                    std::thread::sleep(std::time::Duration::from_millis(20))
                }
                Err(e) => panic!("{e}"),
            }
        };
        db.open_tree("meta").unwrap().insert("schema_version", &v.to_be_bytes()).unwrap();
        if clear_vectors {
            db.open_tree("vectors").unwrap().clear().unwrap();
        }
        db.flush().unwrap();
    };
    set_version(99, false);
    match Bank::open(&dir, &MemoryConfig::default()) {
        Err(e @ BankError::TooNew { .. }) => assert!(e.to_string().contains("99")),
        Err(e) => panic!("{e}"),
        Ok(_) => panic!("opened a bank from the future"),
    }
    // Version 0 had no vectors tree: opening rebuilds it.
    set_version(0, true);
    let b = Bank::open(&dir, &MemoryConfig::default()).unwrap();
    assert_eq!(b.retrievable_len(), 1);
    drop(b);
    let b = Bank::open(&dir, &MemoryConfig::default()).unwrap();
    assert_eq!(b.len(), 1);
}

fn shipped(name: &str) -> PathBuf {
    Path::new(ROOT).join("memory_store").join(format!("{name}.jsonl"))
}

#[test]
fn shipped_banks_import_with_their_sizes() {
    let tmp = support::bin::scratch();
    for (name, n) in [("single-crossing", 82), ("turn-back", 114), ("ncap", 421)] {
        let dir = tmp.path().join(name);
        let (code, out, err) = run(&["bank", "import", shipped(name).to_str().unwrap(), "--bank", dir.to_str().unwrap()]);
        assert_eq!(code, Some(0), "{out}{err}");
        let (code, out, err) = run(&["bank", "stats", "--json", "--bank", dir.to_str().unwrap()]);
        assert_eq!(code, Some(0), "{err}");
        let stats: serde_json::Value = serde_json::from_str(&out).unwrap();
        assert_eq!(stats["entries"], n);
        // The suite's bank holds the catalogue's scenarios and the suite's cases.
        if name != "ncap" {
            assert_eq!(stats["by_scenario"][name], n);
        }
        // Exported again, the file holds the same entries.
        let out_file = tmp.path().join(format!("{name}-export.jsonl"));
        let (code, _, err) = run(&["bank", "export", "--bank", dir.to_str().unwrap(), "-o", out_file.to_str().unwrap()]);
        assert_eq!(code, Some(0), "{err}");
        let (_, a) = jsonl::read(&shipped(name)).unwrap();
        let (_, b) = jsonl::read(&out_file).unwrap();
        assert_eq!(a, b);
        let mem = JsonlBank::load(&shipped(name), &MemoryConfig::default()).unwrap();
        assert_eq!(mem.info().retrievable, n);
    }
}

fn stats_of(dir: &Path) -> serde_json::Value {
    let (_, out, err) = run(&["bank", "stats", "--json", "--bank", dir.to_str().unwrap()]);
    serde_json::from_str(&out).unwrap_or_else(|_| panic!("{err}"))
}

#[test]
fn bad_jsonl_fails_with_line_and_field_and_changes_nothing() {
    let tmp = support::bin::scratch();
    let dir = tmp.path().join("b");
    let good = std::fs::read_to_string(shipped("single-crossing")).unwrap();
    let lines: Vec<&str> = good.lines().collect();
    // Start from a bank holding some entries.
    let partial = tmp.path().join("first.jsonl");
    let header = lines[0].replace("\"entries\":82", "\"entries\":3");
    std::fs::write(&partial, [header.as_str(), lines[1], lines[2], lines[3]].join("\n")).unwrap();
    let (code, _, err) = run(&["bank", "import", partial.to_str().unwrap(), "--bank", dir.to_str().unwrap()]);
    assert_eq!(code, Some(0), "{err}");
    let before = stats_of(&dir);
    assert_eq!(before["entries"], 3);

    let write = |name: &str, text: String| {
        let p = tmp.path().join(name);
        std::fs::write(&p, text).unwrap();
        p
    };
    let mut cases: Vec<(PathBuf, &str, &str)> = Vec::new();
    // Corrupted: line 5 is not JSON.
    let mut v = lines.clone();
    v[4] = "{\"type\":\"entry\", garbage";
    cases.push((write("corrupt.jsonl", v.join("\n")), ":5:", "not JSON"));
    // Truncated: cut in the middle of a line.
    let cut = &good[..good.len() / 2];
    cases.push((write("truncated.jsonl", cut.to_string()), ":", "truncated"));
    // Wrong schema: a newer header, and an entry field of the wrong type.
    cases.push((write("newer.jsonl", good.replacen("\"schema_version\":2", "\"schema_version\":7", 1)), ":1:", "schema_version"));
    let mut v = lines.clone();
    let bad_ttc = v[6].replacen("\"ttc\":", "\"ttc\":\"soon\",\"x\":", 1);
    v[6] = &bad_ttc;
    cases.push((write("wrongtype.jsonl", v.join("\n")), ":7:", "features.ttc"));
    let mut v = lines.clone();
    let unknown = v[8].replacen("{", "{\"colour\":\"red\",", 1);
    v[8] = &unknown;
    cases.push((write("unknown.jsonl", v.join("\n")), ":9:", "colour"));
    // Duplicate ids: within the file, and against the bank.
    let mut v = lines.clone();
    v[10] = v[9];
    cases.push((write("dup.jsonl", v.join("\n")), ":11:", "duplicate id"));
    cases.push((write("already.jsonl", good.clone()), "", "already exists"));
    for (file, at, what) in &cases {
        let (code, _, err) = run(&["bank", "import", file.to_str().unwrap(), "--bank", dir.to_str().unwrap()]);
        assert_ne!(code, Some(0), "{} imported", file.display());
        assert!(err.contains(what), "{}: {err}", file.display());
        assert!(err.contains(&format!("{}{at}", file.display())) || at.is_empty(), "{}: {err}", file.display());
        assert_eq!(stats_of(&dir), before, "{} changed the bank", file.display());
    }
}

#[test]
fn sigkill_during_inserts_loses_no_acknowledged_entry() {
    let tmp = support::bin::scratch();
    let dir = tmp.path().join("b");
    new_bank(&dir);
    let mut acked: Vec<String> = Vec::new();
    let mut state = 0x2545F4914F6CDD1Du64;
    for round in 0..20u64 {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        let wait_ms = 5 + state % 150;
        let mut child = bin()
            .args(["bank", "synth", "--bank", dir.to_str().unwrap(), "--count", "100000", "--ack", "--seed", &round.to_string()])
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let stdout = child.stdout.take().unwrap();
        let (first_tx, first_rx) = std::sync::mpsc::channel();
        let reader = std::thread::spawn(move || {
            let mut lines = Vec::new();
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                if lines.is_empty() {
                    let _ = first_tx.send(());
                }
                lines.push(line);
            }
            lines
        });
        // Kill while it inserts: once it has acknowledged its first entry (starting up
        // takes longer than some waits on a loaded machine), after a random wait.
        let _ = first_rx.recv_timeout(Duration::from_secs(30));
        std::thread::sleep(Duration::from_millis(wait_ms));
        // SAFETY: signalling our own child.
        unsafe { libc::kill(child.id() as i32, libc::SIGKILL) };
        child.wait().unwrap();
        for line in reader.join().unwrap() {
            if let Some(id) = line.strip_prefix("ok ") {
                acked.push(id.to_string());
            }
        }
    }
    let b = Bank::open(&dir, &MemoryConfig::default()).expect("the bank opens cleanly after 20 kills");
    assert!(acked.len() > 20, "the writer acknowledged only {} inserts", acked.len());
    for id in &acked {
        assert!(b.contains(id), "acknowledged {id} lost");
    }
    assert!(b.len() >= acked.len());
}

/// A schema-1 bank file (the paper's five numbers, from before the scene key) still
/// imports and retrieves; its entries read as a crossing pedestrian with nothing else
/// present, and export writes schema 2.
#[test]
fn a_schema_one_bank_imports_retrieves_and_exports_as_schema_two() {
    let old = Path::new(ROOT).join("tests/fixtures/schema1-bank.jsonl");
    let (h, entries) = jsonl::read(&old).unwrap();
    assert_eq!((h.schema_version, entries.len()), (1, 5));
    for e in &entries {
        assert_eq!(e.schema_version, crosswalk_memory::entry::ENTRY_SCHEMA_VERSION);
        assert_eq!(e.features.phase, Some(crosswalk_base::observe::Phase::Crossing));
        assert!(e.features.occluder.is_none() && e.features.lead.is_none() && e.features.second.is_none());
    }
    // Retrieval under the scene key finds them.
    let mem = JsonlBank::load(&old, &MemoryConfig::default()).unwrap();
    let q = entries[2].features;
    assert_eq!(mem.retrieve(&q)[0].entry.id, entries[2].id);
    // Imported into a sled bank, exported again: schema 2, same entries.
    let tmp = support::bin::scratch();
    let dir = tmp.path().join("bank");
    let (code, out, err) = run(&["bank", "import", old.to_str().unwrap(), "--bank", dir.to_str().unwrap()]);
    assert_eq!(code, Some(0), "{out}{err}");
    let out_file = tmp.path().join("export.jsonl");
    let (code, _, err) = run(&["bank", "export", "--bank", dir.to_str().unwrap(), "-o", out_file.to_str().unwrap()]);
    assert_eq!(code, Some(0), "{err}");
    let text = std::fs::read_to_string(&out_file).unwrap();
    let header: serde_json::Value = serde_json::from_str(text.lines().next().unwrap()).unwrap();
    assert_eq!(header["schema_version"], 2);
    assert!(text.lines().skip(1).all(|l| l.contains("\"phase\":\"crossing\"") && l.contains("\"schema_version\":2")), "{text}");
    let (_, again) = jsonl::read(&out_file).unwrap();
    assert_eq!(again, entries);
}

/// The catalogue-wide bank loads with its stated size and holds every scenario.
#[test]
fn the_scenes_bank_covers_the_catalogue() {
    let (h, entries) = jsonl::read(&shipped("scenes")).unwrap();
    assert_eq!((h.schema_version, h.entries), (2, Some(entries.len())));
    assert!(entries.len() >= 2000, "the machine-built bank holds at least 2,000 entries: {}", entries.len());
    let names: std::collections::BTreeSet<&str> = entries.iter().map(|e| e.scenario.as_str()).collect();
    let catalogue: Vec<String> = crosswalk_sim::scenario::Catalog::new(Path::new(ROOT).join("scenarios")).names();
    assert_eq!(names.len(), catalogue.len());
    assert!(catalogue.iter().all(|n| names.contains(n.as_str())), "{names:?}");
    // Steps with no pedestrian in view are in it too (a parked row, a lead vehicle).
    assert!(entries.iter().any(|e| e.features.phase.is_none() && e.features.occluder.is_some()));
    assert!(entries.iter().any(|e| e.features.lead.is_some()));
    // And the empty road, which the conflict key remembers.
    assert!(entries.iter().any(|e| !e.features.present()));
    assert_eq!(JsonlBank::load(&shipped("scenes"), &MemoryConfig::default()).unwrap().info().retrievable, entries.len());
}

/// The curated bank: at most 400 entries over every scenario, from curation seeds only,
/// with the commands, seeds and keys that made it.
#[test]
fn the_curated_bank_is_small_and_says_how_it_was_made() {
    let (h, entries) = jsonl::read(&shipped("curated")).unwrap();
    assert!(entries.len() <= 400 && h.entries == Some(entries.len()), "{}", entries.len());
    // Curated over every scenario of the catalogue (single-crossing's few corrections
    // were near-duplicates of others' and went).
    let curated: std::collections::BTreeSet<&str> = h.provenance.scenario.as_deref().unwrap_or("").split(',').collect();
    let catalogue = crosswalk_sim::scenario::Catalog::new(Path::new(ROOT).join("scenarios")).names();
    assert!(catalogue.iter().all(|n| curated.contains(n.as_str())), "{curated:?}");
    let names: std::collections::BTreeSet<&str> = entries.iter().map(|e| e.scenario.as_str()).collect();
    assert!(names.len() + 1 >= catalogue.len(), "{names:?}");
    assert!(
        entries.iter().all(|e| e.seed <= 10 && e.source == crosswalk_memory::Source::Operator),
        "curation seeds 1-10, the operator's t"
    );
    assert!(h.provenance.command.starts_with("scripts/curate-bank") && h.provenance.command.contains("--operator take-expert"));
    assert!(h.provenance.how.contains("keys"), "{}", h.provenance.how);
}

/// A poisoned copy of the curated bank (a tenth of its actions changed, as in published
/// attacks on driving agents' memories): `bank check` finds nearly all of the changed and
/// few of the rest, and `--json` names each by id with its reasons.
#[test]
fn bank_check_finds_a_poisoned_tenth_of_the_curated_bank() {
    let (h, mut entries) = jsonl::read(&shipped("curated")).unwrap();
    let speed = [Action::Idle, Action::Accelerate, Action::Decelerate];
    let mut changed = std::collections::BTreeSet::new();
    for (i, e) in entries.iter_mut().enumerate().filter(|(i, _)| i % 10 == 3) {
        let r = e.revisions.last_mut().unwrap();
        r.action = *speed.iter().filter(|a| **a != r.action).nth(i % 2).unwrap();
        changed.insert(e.id.clone());
    }
    let tmp = support::bin::scratch();
    let file = tmp.path().join("poisoned.jsonl");
    jsonl::write(&file, &h, &entries).unwrap();
    let (code, out, err) = run(&["bank", "check", "--bank", file.to_str().unwrap(), "--json"]);
    assert_eq!(code, Some(0), "{err}");
    let flagged: std::collections::BTreeSet<String> = out
        .lines()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap())
        .inspect(|v| assert!(v["reasons"].as_array().is_some_and(|r| !r.is_empty()), "{v}"))
        .map(|v| v["id"].as_str().unwrap().to_string())
        .collect();
    let hit = changed.intersection(&flagged).count();
    let false_flags = flagged.difference(&changed).count();
    let rest = entries.len() - changed.len();
    assert!(hit * 10 >= changed.len() * 9, "{hit} of {} changed entries flagged", changed.len());
    assert!(false_flags * 20 <= rest, "{false_flags} of the {rest} others flagged");
    // The clean bank: few suspects, and a summary line.
    let (_, out, _) = run(&["bank", "check", "--bank", &shipped("curated").display().to_string()]);
    assert!(out.lines().last().unwrap().contains("entries suspect"), "{out}");
}

/// `bank condense` keeps fewer entries that still decide the bank, with provenance.
#[test]
fn bank_condense_keeps_a_subset_with_provenance() {
    let tmp = support::bin::scratch();
    let out_file = tmp.path().join("c.jsonl");
    let (code, out, err) =
        run(&["bank", "condense", "--bank", &shipped("turn-back").display().to_string(), "-o", out_file.to_str().unwrap()]);
    assert_eq!(code, Some(0), "{err}");
    let (h, kept) = jsonl::read(&out_file).unwrap();
    assert!(!kept.is_empty() && kept.len() < 114, "{out}");
    assert!(h.provenance.how.starts_with("condense") && h.provenance.command.contains("condense"), "{:?}", h.provenance);
    assert!(out.contains(&format!("kept {} of 114 entries", kept.len())) && out.contains("decided as labelled"), "{out}");
}

/// `dir` made unwritable for this process until dropped: a read-only bind mount over it when
/// running as root (root writes through permission bits), its permission bits otherwise.
struct Unwritable {
    dir: PathBuf,
    mounted: bool,
}

impl Unwritable {
    fn new(dir: &Path) -> Unwritable {
        let root = Command::new("id").arg("-u").output().map(|o| String::from_utf8_lossy(&o.stdout).trim() == "0").unwrap_or(false);
        let d = dir.display().to_string();
        let mounted = root && {
            let ok = |args: &[&str]| Command::new("mount").args(args).status().is_ok_and(|s| s.success());
            ok(&["--bind", &d, &d]) && ok(&["-o", "remount,ro,bind", &d])
        };
        if !mounted {
            set_mode(dir, 0o555, 0o444);
        }
        let guard = Unwritable { dir: dir.to_path_buf(), mounted };
        let probe = std::fs::write(dir.join("probe"), b"x");
        assert!(probe.is_err(), "could not make {d} read-only for this test (as root it needs the right to mount)");
        guard
    }
}

fn set_mode(dir: &Path, dirs: u32, files: u32) {
    use std::os::unix::fs::PermissionsExt;
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        if e.file_type().unwrap().is_dir() {
            set_mode(&e.path(), dirs, files);
        } else {
            std::fs::set_permissions(e.path(), std::fs::Permissions::from_mode(files)).unwrap();
        }
    }
    std::fs::set_permissions(dir, std::fs::Permissions::from_mode(dirs)).unwrap();
}

impl Drop for Unwritable {
    fn drop(&mut self) {
        if self.mounted {
            let _ = Command::new("umount").arg(&self.dir).status();
        } else {
            set_mode(&self.dir, 0o755, 0o644);
        }
    }
}

/// The shipped single-crossing bank imported into `tmp/b`, then made read-only.
fn read_only_bank(tmp: &Path) -> (PathBuf, Unwritable) {
    let bank = tmp.join("b");
    let (code, _, err) = run(&["bank", "import", &format!("{ROOT}/memory_store/single-crossing.jsonl"), "--bank", bank.to_str().unwrap()]);
    assert_eq!(code, Some(0), "{err}");
    let guard = Unwritable::new(&bank);
    (bank, guard)
}

#[test]
fn a_read_only_bank_is_listed_exported_and_counted_and_refuses_writes() {
    let tmp = support::bin::scratch();
    let (bank, guard) = read_only_bank(tmp.path());
    let b = bank.to_str().unwrap();
    let (code, out, err) = run(&["bank", "list", "--bank", b]);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(out.lines().filter(|l| l.contains("single-crossing-")).count(), 82, "{out}");
    let (code, out, err) = run(&["bank", "stats", "--bank", b, "--json"]);
    assert_eq!(code, Some(0), "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["entries"], 82, "{out}");
    let exported = tmp.path().join("out.jsonl");
    let (code, _, err) = run(&["bank", "export", "--bank", b, "-o", exported.to_str().unwrap()]);
    assert_eq!(code, Some(0), "{err}");
    let again = JsonlBank::load(&exported, &MemoryConfig::default()).unwrap();
    assert_eq!(again.len(), 82);
    // A write names the bank and why, and changes nothing.
    let (code, _, err) = run(&["bank", "rm", "single-crossing-0001", "--bank", b]);
    assert_ne!(code, Some(0));
    assert!(err.contains(b) && (err.contains("Read-only file system") || err.contains("Permission denied")), "{err}");
    drop(guard);
    let (_, out, _) = run(&["bank", "stats", "--bank", b, "--json"]);
    assert_eq!(serde_json::from_str::<serde_json::Value>(&out).unwrap()["entries"], 82, "{out}");
}

/// Needs SUMO; scripts/test runs it: ignored by a plain `cargo test`, run with
/// `cargo test -- --ignored needs_sumo::` or `scripts/test`.
mod needs_sumo {
    use super::*;

    #[test]
    #[ignore = "needs SUMO; scripts/test runs it"]
    fn a_rebuild_reproduces_the_shipped_banks() {
        let tmp = support::bin::scratch();
        for name in ["single-crossing", "turn-back"] {
            let (header, entries) = jsonl::read(&shipped(name)).unwrap();
            let cmd = header.provenance.command.clone();
            let args: Vec<String> = cmd.split_whitespace().skip(1).map(String::from).collect();
            let out = tmp.path().join(format!("{name}.jsonl"));
            let mut args: Vec<String> = args.iter().take_while(|a| !a.starts_with("--out")).cloned().collect();
            args.extend(["--output".to_string(), out.display().to_string()]);
            let o = bin().args(&args).output().unwrap();
            assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
            let (h2, rebuilt) = jsonl::read(&out).unwrap();
            let before_out = |c: &str| c.split(" --out").next().unwrap_or("").to_string();
            assert_eq!(before_out(&h2.provenance.command), before_out(&cmd));
            assert_eq!(h2.provenance.seeds, header.provenance.seeds);
            let strip = |v: &[crosswalk_memory::Entry]| {
                v.iter()
                    .map(|e| {
                        let mut e = e.clone();
                        e.created_unix_ms = 0;
                        e.revisions.iter_mut().for_each(|r| r.unix_ms = 0);
                        e
                    })
                    .collect::<Vec<_>>()
            };
            assert_eq!(strip(&entries), strip(&rebuilt), "{name}: rebuilt bank differs from the shipped file");
            // Built from seeds outside the evaluation seeds 1-50.
            assert!(entries.iter().all(|e| e.seed > 50));
        }
    }

    /// `bank curve` over real SUMO: subsets by size and a whole bank beside them, the same
    /// scenarios and seeds for each; the table, the CSV (a row per draw) and the plot.
    #[test]
    #[ignore = "needs SUMO; scripts/test runs it"]
    fn bank_curve_draws_subsets_and_writes_table_csv_and_plot() {
        let tmp = support::bin::scratch();
        let out = tmp.path().join("curve");
        let (code, table, err) = run(&[
            "bank",
            "curve",
            "--bank",
            &shipped("turn-back").display().to_string(),
            "--sizes",
            "10,100000",
            "--draws",
            "2",
            "--also",
            &format!("single={}", shipped("single-crossing").display()),
            "--scenario",
            "turn-back",
            "--seed-range",
            "1001-1002",
            "--out-dir",
            out.to_str().unwrap(),
            "-q",
        ]);
        assert_eq!(code, Some(0), "{err}");
        assert!(
            table.contains("| random subsets of turn-back | 10 | 2 |") && table.contains("| random subsets of turn-back | 114 | 1 |"),
            "{table}"
        );
        assert!(table.contains("| single | 82 | 1 |"), "{table}");
        let csv = std::fs::read_to_string(out.join("curve.csv")).unwrap();
        assert_eq!(csv.lines().count(), 1 + 2 + 1 + 1, "{csv}");
        assert!(csv.lines().skip(1).all(|l| l.split(',').nth(4) == Some("2")), "2 episodes a draw: {csv}");
        let svg = std::fs::read_to_string(out.join("curve.svg")).unwrap();
        assert!(svg.starts_with("<svg") && svg.contains("polyline"));
        // The subsets are seeded: the same command draws the same banks.
        let a = std::fs::read_to_string(out.join("banks/random-10-1.jsonl")).unwrap();
        assert_eq!(jsonl::parse(&a, "a").unwrap().1.len(), 10);
    }

    /// Every bank subcommand takes `--bank DIR` (`new` its positional form too); `stats
    /// --results` and `list --sort failures` count retrievals from a real batch's sessions.
    #[test]
    #[ignore = "needs SUMO; scripts/test runs it"]
    fn bank_commands_take_bank_and_account_for_a_batchs_retrievals() {
        let tmp = support::bin::scratch();
        let d = |p: &str| tmp.path().join(p).display().to_string();
        let (code, out, err) = run(&["bank", "new", "--bank", &d("flag")]);
        assert_eq!(code, Some(0), "{err}");
        assert!(out.contains("created bank `flag`"), "{out}");
        assert_eq!(run(&["bank", "new", &d("positional")]).0, Some(0));
        let (code, _, err) = run(&["bank", "new"]);
        assert_eq!(code, Some(2), "{err}");
        let (code, _, err) = run(&["bank", "new", &d("x"), "--bank", &d("y")]);
        assert_eq!(code, Some(2), "one or the other: {err}");

        // A batch whose episodes retrieve from the bank: knn on turn-back with the
        // single-crossing bank (most of them fail).
        let bank = d("sc");
        assert_eq!(run(&["bank", "import", &format!("{ROOT}/memory_store/single-crossing.jsonl"), "--bank", &bank]).0, Some(0));
        let o = bin()
            .current_dir(tmp.path())
            .args(["batch", "--scenario", "turn-back", "--seeds", "4", "--policy", "knn", "--memory", &bank, "--out-dir", "res"])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let (code, out, err) = run(&["bank", "stats", "--bank", &bank, "--results", &d("res"), "--json"]);
        assert_eq!(code, Some(0), "{err}");
        let v: serde_json::Value = serde_json::from_str(&out).unwrap();
        let uses = v["retrieval"]["entries"].as_array().unwrap();
        assert!(!uses.is_empty(), "{out}");
        // The counts are the sessions' recorded neighbours.
        let mut recorded = std::collections::BTreeMap::<String, u64>::new();
        for f in std::fs::read_dir(tmp.path().join("res/sessions")).unwrap().flatten() {
            for line in std::fs::read_to_string(f.path()).unwrap().lines() {
                let r: serde_json::Value = serde_json::from_str(line).unwrap();
                for n in r["neighbours"].as_array().into_iter().flatten() {
                    *recorded.entry(n["id"].as_str().unwrap().to_string()).or_default() += 1;
                }
            }
        }
        for u in uses {
            assert_eq!(u["retrieved"].as_u64(), recorded.get(u["id"].as_str().unwrap()).copied(), "{u}");
        }
        let worst = uses[0]["id"].as_str().unwrap();
        let (code, out, _) = run(&["bank", "stats", "--bank", &bank, "--results", &d("res")]);
        assert_eq!(code, Some(0));
        assert!(out.contains("retrieval in") && out.contains(worst), "{out}");
        // list --sort failures: the most-failed entry first; without --results it says what it needs.
        let (code, out, err) = run(&["bank", "list", "--bank", &bank, "--sort", "failures", "--results", &d("res")]);
        assert_eq!(code, Some(0), "{err}");
        assert!(out.lines().next().unwrap().starts_with(worst), "{out}");
        let (code, _, err) = run(&["bank", "list", "--bank", &bank, "--sort", "failures"]);
        assert_eq!(code, Some(2));
        assert!(err.contains("--results"), "{err}");
    }

    /// A bank whose lane changes all go right still drives vehicle-traffic, where the
    /// passes go both ways: its entries are retrieved as mirror images too (`memory.mirror`).
    /// Without the mirror it never changes to the left and runs out of time.
    #[test]
    #[ignore = "needs SUMO; scripts/test runs it"]
    fn a_bank_that_only_turns_right_teaches_the_left_turn_too() {
        let tmp = support::bin::scratch();
        let (header, entries) = jsonl::read(&shipped("scenes")).unwrap();
        let right: Vec<_> =
            entries.into_iter().filter(|e| e.scenario == "vehicle-traffic" && e.current().action != Action::TurnLeft).collect();
        assert!(right.iter().filter(|e| e.current().action == Action::TurnRight).count() >= 10);
        let bank = tmp.path().join("right.jsonl");
        jsonl::write(&bank, &jsonl::Header { entries: Some(right.len()), ..header }, &right).unwrap();
        let off = tmp.path().join("no-mirror.toml");
        std::fs::write(&off, "[memory]\nmirror = false\n").unwrap();
        let drive = |config: Option<&Path>, out: &str| {
            let mut cmd = bin();
            cmd.current_dir(tmp.path());
            if let Some(c) = config {
                cmd.arg("--config").arg(c);
            }
            let o = cmd
                .args(["batch", "--scenario", "vehicle-traffic", "--policy", "knn", "--seed-range", "1001-1010", "-q", "--out-dir", out])
                .arg("--memory")
                .arg(&bank)
                .output()
                .unwrap();
            assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
            let results: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(tmp.path().join(out).join("results.json")).unwrap()).unwrap();
            let mut lefts = 0;
            for f in std::fs::read_dir(tmp.path().join(out).join("sessions")).unwrap() {
                for r in crosswalk_decision::session::read_session(&f.unwrap().path()).unwrap() {
                    if let crosswalk_decision::session::Record::Decision(d) = r {
                        lefts += (d.parsed.action == Action::TurnLeft) as u32;
                    }
                }
            }
            (results["conditions"][0]["success_rate"].as_f64().unwrap(), lefts)
        };
        let (with, lefts) = drive(None, "mirror");
        assert!(with >= 0.8 && lefts >= 5, "mirrored: {:.0} % with {lefts} left turns", with * 100.0);
        let (without, lefts) = drive(Some(&off), "plain");
        assert!(lefts == 0 && without <= 0.2, "unmirrored: {:.0} % with {lefts} left turns", without * 100.0);
    }

    #[test]
    #[ignore = "needs SUMO; scripts/test runs it"]
    fn a_batch_retrieves_from_a_read_only_bank() {
        let tmp = support::bin::scratch();
        let (bank, _guard) = read_only_bank(tmp.path());
        let o = bin()
            .current_dir(tmp.path())
            .args([
                "batch",
                "--scenario",
                "single-crossing",
                "--seeds",
                "2",
                "--policy",
                "knn",
                "--memory",
                bank.to_str().unwrap(),
                "--out-dir",
                "res",
            ])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let sessions: Vec<_> = std::fs::read_dir(tmp.path().join("res/sessions")).unwrap().flatten().collect();
        let neighbours = sessions
            .iter()
            .flat_map(|f| std::fs::read_to_string(f.path()).unwrap().lines().map(String::from).collect::<Vec<_>>())
            .filter(|l| l.contains("\"neighbours\":[{"))
            .count();
        assert!(neighbours > 5, "the episodes retrieved from the read-only bank: {neighbours} decisions with neighbours");
    }
}

#[test]
fn export_without_a_scenario_writes_a_leave_one_scenario_out_bank() {
    let (_, entries) = jsonl::read(&shipped("curated")).unwrap();
    let tmp = support::bin::scratch();
    let out = tmp.path().join("without.jsonl");
    let curated = shipped("curated").display().to_string();
    let (code, _, err) =
        run(&["bank", "export", "--bank", &curated, "--without-scenario", "turn-back,kerb-dart", "-o", out.to_str().unwrap()]);
    assert_eq!(code, Some(0), "{err}");
    let (h, kept) = jsonl::read(&out).unwrap();
    let expected: Vec<_> = entries.iter().filter(|e| e.scenario != "turn-back" && e.scenario != "kerb-dart").cloned().collect();
    assert!(expected.len() < entries.len() && !expected.is_empty());
    assert_eq!(kept, expected, "the other entries, unchanged and in order");
    assert_eq!(h.entries, Some(kept.len()));
    assert!(h.provenance.how.contains("without turn-back, kerb-dart"), "{}", h.provenance.how);
    // A scenario the bank never saw is a mistake, named with the ones it did.
    let (code, _, err) = run(&["bank", "export", "--bank", &curated, "--without-scenario", "turnback", "-o", out.to_str().unwrap()]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("--without-scenario turnback") && err.contains("turn-back"), "{err}");
}

#[test]
fn every_reading_verb_takes_a_folder_or_a_jsonl_file_alike() {
    let file = shipped("single-crossing");
    let scratch = support::bin::scratch();
    let dir = scratch.path().join("bank");
    let (code, _, err) = run(&["bank", "import", file.to_str().unwrap(), "--bank", dir.to_str().unwrap()]);
    assert_eq!(code, Some(0), "{err}");
    let (file, dir) = (file.to_str().unwrap(), dir.to_str().unwrap());
    let (_, listed, _) = run(&["bank", "list", "--bank", file]);
    let id = listed.split_whitespace().next().expect("an entry listed").to_string();
    // What each verb prints, with the bank's path named as BANK (the one thing that differs).
    let read = |bank: &str, verb: &[&str]| {
        let mut args = vec!["bank", verb[0], "--bank", bank];
        args.extend_from_slice(&verb[1..]);
        let (code, out, err) = run(&args);
        assert_eq!(code, Some(0), "bank {} --bank {bank}: {err}", verb.join(" "));
        out.replace(bank, "BANK")
    };
    for verb in [&["stats"][..], &["stats", "--json"], &["list"], &["show", &id], &["check"]] {
        assert_eq!(read(file, verb), read(dir, verb), "bank {} reads the JSONL file and its imported folder differently", verb.join(" "));
    }
    // Export from the file gives its entries as the folder's export does (the header's
    // provenance says how each was made, and differs).
    let entries = |bank: &str| read(bank, &["export"]).lines().skip(1).map(String::from).collect::<Vec<_>>();
    assert_eq!(entries(file), entries(dir));
    // A verb that writes refuses the file and says how to make a folder of it; the file is
    // unchanged.
    let before = std::fs::read(file).unwrap();
    let (code, _, err) = run(&["bank", "rm", "--bank", file, &id]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("bank import"), "{err}");
    assert_eq!(std::fs::read(file).unwrap(), before);
}
