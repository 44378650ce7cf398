//! The live curation session as a library call, with no terminal: the in-memory
//! simulator, a scripted operator who accepts every pause, the bank on disk (sled). What
//! the screen stores must be in the bank and in the sessions; a worker that fails or
//! panics ends the session with a message, the bank keeping what was stored.

use crate::support;

use crosswalk_base::prompt::PromptSet;
use crosswalk_base::world::{Ego, Pedestrian, Road};
use crosswalk_curation::{AutoDriver, PauseRule, UiAction, Verdict};
use crosswalk_decision::config::Config;
use crosswalk_decision::session::{read_session, Record};
use crosswalk_memory::{Bank, MemoryConfig};
use crosswalk_ops::curate::{live, Front, Launch, LiveOptions};
use crosswalk_sim::scenario::Catalog;
use crosswalk_sim::{EpisodeStart, FreeSim, SimError, Simulator, StepReport};
use std::path::Path;

use support::bin::ROOT;

fn options(dir: &Path, seeds: Vec<u64>) -> LiveOptions {
    LiveOptions {
        config: Config::default(),
        prompts: PromptSet::load_layout(&Path::new(ROOT).join("prompts"), "chat").unwrap(),
        scenario: Catalog::new(Path::new(ROOT).join("scenarios")).resolve("single-crossing").unwrap(),
        seeds,
        policy: "expert".into(),
        client: None,
        bank: dir.join("bank"),
        target: None,
        pause: PauseRule::Interaction,
        sessions: dir.join("sessions"),
    }
}

fn accept() -> Front {
    Front::Scripted(AutoDriver { verdict: UiAction::Accept })
}

fn sessions(dir: &Path) -> Vec<Vec<Record>> {
    let mut files: Vec<_> = std::fs::read_dir(dir.join("sessions")).unwrap().map(|e| e.unwrap().path()).collect();
    files.sort();
    files.iter().map(|f| read_session(f).unwrap()).collect()
}

#[test]
fn a_scripted_live_session_stores_what_it_accepts() {
    let tmp = support::bin::scratch();
    let launch: Launch = Box::new(|| Ok(Box::new(FreeSim::new(0.1)) as Box<dyn Simulator>));
    let report = live(options(tmp.path(), vec![1, 2]), launch, accept()).unwrap();
    assert!(report.entries >= 4, "{report:?}");
    let bank = Bank::open(&tmp.path().join("bank"), &MemoryConfig::default()).unwrap();
    assert_eq!(bank.live_len(), report.entries, "the report counts what is on disk");
    let runs = sessions(tmp.path());
    assert_eq!(runs.len(), 2, "one session per episode");
    let mut stored = Vec::new();
    for records in &runs {
        assert!(matches!(records.first(), Some(Record::Header(_))));
        assert!(matches!(records.last(), Some(Record::Summary(s)) if s.outcome == crosswalk_base::metrics::Outcome::Finished));
        stored.extend(records.iter().filter_map(|r| match r {
            Record::Verdict(v) if v.verdict == Verdict::Accept => v.entry.clone(),
            _ => None,
        }));
    }
    // Each verdict follows the record of the decision it is about.
    for records in &runs {
        let mut last_decision = None;
        for r in records {
            match r {
                Record::Decision(d) => last_decision = Some(d.index),
                Record::Verdict(v) => assert_eq!(last_decision, Some(v.decision), "a verdict before its decision: {v:?}"),
                _ => {}
            }
        }
    }
    stored.sort();
    let mut in_bank: Vec<String> = bank.entries().unwrap().into_iter().map(|e| e.id).collect();
    in_bank.sort();
    assert_eq!(stored, in_bank, "every accepted verdict names the entry it stored");
}

/// FreeSim until its `n`th step, where it panics (a bug) or fails (SUMO gone).
struct Breaks {
    inner: FreeSim,
    at: u32,
    steps: u32,
    panic: bool,
}

impl Simulator for Breaks {
    fn road(&self) -> &Road {
        self.inner.road()
    }
    fn describe(&self) -> String {
        "breaks".into()
    }
    fn start_episode(&mut self, start: &EpisodeStart) -> Result<(), SimError> {
        self.inner.start_episode(start)
    }
    fn step(&mut self, ego: &Ego, pedestrians: &[Pedestrian]) -> Result<StepReport, SimError> {
        self.steps += 1;
        match (self.steps >= self.at, self.panic) {
            (true, true) => panic!("step {} went wrong", self.steps),
            (true, false) => Err(SimError::Command { context: format!("step {}", self.steps), message: "SUMO went away".into() }),
            (false, _) => self.inner.step(ego, pedestrians),
        }
    }
}

#[test]
fn a_scripted_verdict_that_never_resumes_is_an_error_not_a_hang() {
    let tmp = support::bin::scratch();
    let launch: Launch = Box::new(|| Ok(Box::new(FreeSim::new(0.1)) as Box<dyn Simulator>));
    let e = live(options(tmp.path(), vec![1]), launch, Front::Scripted(AutoDriver { verdict: UiAction::Edit })).unwrap_err();
    assert!(e.to_string().contains("Edit leaves the step paused"), "{e}");
}

#[test]
fn a_worker_that_fails_or_panics_ends_the_session_with_a_message_and_the_bank_keeps_its_entries() {
    for panic in [false, true] {
        let tmp = support::bin::scratch();
        let launch: Launch =
            Box::new(move || Ok(Box::new(Breaks { inner: FreeSim::new(0.1), at: 500, steps: 0, panic }) as Box<dyn Simulator>));
        let e = live(options(tmp.path(), vec![1, 2, 3]), launch, accept()).unwrap_err().to_string();
        let expected = if panic { "the curation worker stopped on a bug: step 500 went wrong" } else { "SUMO went away" };
        assert!(e.contains(expected), "{e}");
        let bank = Bank::open(&tmp.path().join("bank"), &MemoryConfig::default()).unwrap();
        assert!(bank.live_len() > 0, "what was stored before the end stays stored");
    }
    // A simulator that cannot start is an error too, before anything is stored.
    let tmp = support::bin::scratch();
    let launch: Launch = Box::new(|| Err(crosswalk_base::error::Error::failure("sumo: not found")));
    let e = live(options(tmp.path(), vec![1]), launch, accept()).unwrap_err().to_string();
    assert!(e.contains("sumo: not found"), "{e}");
}

/// An audit's log is made at its first verdict: opening an audit and leaving it writes
/// nothing.
#[test]
fn an_audit_log_is_made_at_the_first_verdict() {
    use crosswalk_decision::episode::{run_episode, RunContext};
    use crosswalk_decision::session::SessionWriter;
    use crosswalk_ops::audit::{self, Audit, AuditOptions, AuditSource};
    use crosswalk_ops::{Setup, SetupOptions};
    let tmp = support::bin::scratch();
    let o = options(tmp.path(), vec![]);
    let session = tmp.path().join("run.jsonl");
    let ctx = RunContext { config: &o.config, prompts: &o.prompts, scenario: &o.scenario, memory: None };
    run_episode(
        &ctx,
        1,
        &mut FreeSim::new(0.1),
        &mut crosswalk_decision::policy::Expert::default(),
        &mut SessionWriter::create(&session).unwrap(),
    )
    .unwrap();
    let setup = Setup::new(&SetupOptions { data_dir: Some(ROOT.into()), ..SetupOptions::default() }).unwrap();
    let logs = tmp.path().join("audits");
    let opts = AuditOptions {
        source: AuditSource::Session(session),
        bank: None,
        what_if: None,
        policy: Default::default(),
        sessions: logs.clone(),
    };
    let Audit { mut app, mut effector, log, .. } = audit::open(setup, opts).unwrap();
    assert!(!logs.exists(), "nothing written on opening");
    let back: crosswalk_curation::effects::Back = std::sync::Arc::new(|_| {});
    let fx = app.handle(crosswalk_curation::Event::Action(UiAction::Reject));
    assert!(effector.perform(fx, &app, &back, &|job| job()));
    let records = read_session(&log).unwrap();
    assert!(matches!(&records[..], [Record::Verdict(v)] if v.verdict == Verdict::Reject), "{records:?}");
}
