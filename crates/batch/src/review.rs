//! What a batch's results say needs a look: the queue of episodes to audit — those that
//! collided, nearly missed, timed out, fell back or were unsure of an answer, worst first,
//! each with its critical step — and how often each bank entry was retrieved in good and in bad episodes. Both
//! read the results folder as `batch` wrote it (rows and sessions); nothing new is logged.

use crate::report::{read_rows, EpisodeRow};
use crosswalk_base::metrics::Outcome;
use crosswalk_decision::session::{read_session_until_torn, Record, SessionError};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum ReviewError {
    #[error("{dir}: not a batch's results folder ({message}); give the --out-dir folder of `crosswalk batch`")]
    NotResults { dir: String, message: String },
    #[error("{dir}: the batch ran with --no-sessions, so there is nothing to review or count")]
    NoSessions { dir: String },
    #[error(transparent)]
    Session(#[from] SessionError),
    #[error("cannot write {path}: {source}")]
    Write { path: String, source: std::io::Error },
}

impl crosswalk_base::error::Classify for ReviewError {
    fn kind(&self) -> crosswalk_base::error::Kind {
        match self {
            ReviewError::Write { .. } => crosswalk_base::error::Kind::Failure,
            _ => crosswalk_base::error::Kind::BadInput,
        }
    }
}

/// Why an episode needs a look; the order is the queue's, worst first.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Reason {
    Collision,
    NearMiss,
    Timeout,
    Fallbacks,
    /// The model was unsure of an answer (its confidence below `llm.unsure_below`).
    Unsure,
}

impl Reason {
    pub fn name(self) -> &'static str {
        match self {
            Reason::Collision => "collision",
            Reason::NearMiss => "near miss",
            Reason::Timeout => "timeout",
            Reason::Fallbacks => "fallbacks",
            Reason::Unsure => "unsure answers",
        }
    }
}

/// The least confidence of a row's decisions, where its model gave any.
fn least_confidence(row: &EpisodeRow) -> Option<f64> {
    row.stats.confidences.iter().copied().min_by(f64::total_cmp)
}

/// Why a row needs a look, if it does; a decision below `unsure_below` confidence makes a
/// clean episode one to look at too.
pub fn reason(row: &EpisodeRow, unsure_below: f64) -> Option<Reason> {
    let m = row.metrics.as_ref();
    match &row.outcome {
        Outcome::Collision { .. } => Some(Reason::Collision),
        _ if m.is_some_and(|m| m.near_miss) => Some(Reason::NearMiss),
        Outcome::Timeout | Outcome::TooSlow => Some(Reason::Timeout),
        _ if m.is_some_and(|m| m.fallbacks > 0) => Some(Reason::Fallbacks),
        _ if least_confidence(row).is_some_and(|c| c < unsure_below) => Some(Reason::Unsure),
        _ => None,
    }
}

/// A failed or near-miss episode: what the accounting counts against an entry.
pub fn failed(row: &EpisodeRow) -> bool {
    !row.metrics.as_ref().is_some_and(|m| m.success && !m.near_miss)
}

/// An episode in the queue.
#[derive(Debug, Clone, PartialEq)]
pub struct Queued {
    pub row: EpisodeRow,
    pub reason: Reason,
    /// Its session, relative to the results folder.
    pub session: String,
}

impl Queued {
    /// "collision with pedestrian ped0 · single-crossing knn seed 7".
    pub fn why(&self) -> String {
        let r = &self.row;
        let what = match &r.outcome {
            Outcome::Collision { with, agent } => format!("collision with {agent} {with}"),
            _ => self.reason.name().to_string(),
        };
        let ttc = r.metrics.as_ref().and_then(|m| m.min_ttc).map(|t| format!(", min TTC {t:.1} s")).unwrap_or_default();
        format!("{what}{ttc} · {} {} seed {}", r.scenario, r.policy, r.seed)
    }
}

/// The rows of a results folder.
pub fn rows(dir: &Path) -> Result<Vec<EpisodeRow>, ReviewError> {
    read_rows(dir).map_err(|e| ReviewError::NotResults { dir: dir.display().to_string(), message: e.0 })
}

/// The episodes that need a look, worst first: collisions, then near misses, timeouts,
/// fallbacks and unsure answers; within a reason the lowest minimum TTC, then the nearest
/// approach (unsure answers: the least confidence first).
pub fn queue(rows: &[EpisodeRow], unsure_below: f64) -> Vec<Queued> {
    let mut q: Vec<Queued> = rows
        .iter()
        .filter_map(|r| Some(Queued { reason: reason(r, unsure_below)?, session: r.session.clone()?, row: r.clone() }))
        .collect();
    let key = |q: &Queued| {
        let m = q.row.metrics.as_ref();
        let first = match q.reason {
            Reason::Unsure => least_confidence(&q.row),
            _ => m.and_then(|m| m.min_ttc),
        };
        (q.reason, first.unwrap_or(f64::INFINITY), m.and_then(|m| m.min_ped_distance).unwrap_or(f64::INFINITY))
    };
    q.sort_by(|a, b| {
        let (ka, kb) = (key(a), key(b));
        ka.0.cmp(&kb.0).then(ka.1.total_cmp(&kb.1)).then(ka.2.total_cmp(&kb.2)).then(a.row.index.cmp(&b.row.index))
    });
    q
}

/// The decision to open an episode at, as an index among its decisions: the last one
/// before a collision; otherwise the one with the lowest TTC (the first of equals); the
/// first fallback when no step had a TTC; else the last decision.
pub fn critical_decision(records: &[Record]) -> Option<usize> {
    let decisions: Vec<_> = records.iter().filter_map(|r| if let Record::Decision(d) = r { Some(d) } else { None }).collect();
    let last = decisions.len().checked_sub(1)?;
    let collided = records.iter().any(|r| matches!(r, Record::Summary(s) if matches!(s.outcome, Outcome::Collision { .. })));
    if collided {
        return Some(last);
    }
    let ttc = decisions
        .iter()
        .enumerate()
        .filter_map(|(i, d)| Some((i, d.obs.features?.ttc)))
        .filter(|(_, t)| t.is_finite())
        .min_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
    if let Some((i, _)) = ttc {
        return Some(i);
    }
    decisions.iter().position(|d| d.fallback_cause.is_some()).or(Some(last))
}

/// Which queue episodes the operator has reviewed, kept beside the results
/// (`audit-queue.json`) so that the queue survives a restart.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Reviewed {
    pub reviewed: BTreeSet<String>,
    #[serde(skip)]
    path: PathBuf,
}

pub const REVIEWED: &str = "audit-queue.json";

impl Reviewed {
    /// What an earlier audit of `dir` reviewed (nothing the first time).
    pub fn load(dir: &Path) -> Result<Reviewed, ReviewError> {
        let path = dir.join(REVIEWED);
        let mut r = match std::fs::read_to_string(&path) {
            Ok(text) => serde_json::from_str::<Reviewed>(&text).map_err(|e| ReviewError::NotResults {
                dir: dir.display().to_string(),
                message: format!("{}: {e} (delete it to start the queue again)", path.display()),
            })?,
            Err(_) => Reviewed::default(),
        };
        r.path = path;
        Ok(r)
    }

    pub fn contains(&self, session: &str) -> bool {
        self.reviewed.contains(session)
    }

    /// Record one more reviewed episode, durably (written whole, then renamed over).
    pub fn mark(&mut self, session: &str) -> Result<(), ReviewError> {
        self.reviewed.insert(session.to_string());
        let err = |source| ReviewError::Write { path: self.path.display().to_string(), source };
        let tmp = self.path.with_extension("json.tmp");
        let text = serde_json::to_string_pretty(self).map_err(|e| err(std::io::Error::other(e)))? + "\n";
        std::fs::write(&tmp, text).map_err(err)?;
        std::fs::rename(&tmp, &self.path).map_err(err)
    }
}

/// The records of a session of the results in `dir` (a torn last line is read as the end).
pub fn session_records(dir: &Path, session: &str) -> Result<Vec<Record>, ReviewError> {
    Ok(read_session_until_torn(&dir.join(session))?.records)
}

/// How one bank entry was retrieved over a batch.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct EntryUse {
    pub id: String,
    /// Decisions it was among the neighbours of.
    pub retrieved: u64,
    /// Episodes it was retrieved in, and how many of them failed or nearly missed.
    pub episodes: u64,
    pub failed_episodes: u64,
    /// Retrieved mostly in failures: in at least two failed episodes, and in more
    /// failed episodes than good ones.
    pub flagged: bool,
}

/// Retrieval accounting over a results folder, from the neighbours its sessions
/// recorded: one line per entry retrieved at least once, most failed episodes first.
pub fn retrieval(dir: &Path) -> Result<Vec<EntryUse>, ReviewError> {
    let rows = rows(dir)?;
    if rows.iter().all(|r| r.session.is_none()) && !rows.is_empty() {
        return Err(ReviewError::NoSessions { dir: dir.display().to_string() });
    }
    let mut uses: BTreeMap<String, EntryUse> = BTreeMap::new();
    for row in &rows {
        let Some(session) = &row.session else { continue };
        let records = session_records(dir, session)?;
        let mut in_episode: BTreeSet<&str> = BTreeSet::new();
        for r in &records {
            let Record::Decision(d) = r else { continue };
            for n in &d.neighbours {
                let u = uses.entry(n.id.clone()).or_insert_with(|| EntryUse { id: n.id.clone(), ..EntryUse::default() });
                u.retrieved += 1;
                in_episode.insert(&n.id);
            }
        }
        for id in in_episode {
            if let Some(u) = uses.get_mut(id) {
                u.episodes += 1;
                u.failed_episodes += failed(row) as u64;
            }
        }
    }
    let mut out: Vec<EntryUse> = uses.into_values().collect();
    for u in &mut out {
        u.flagged = u.failed_episodes >= 2 && u.failed_episodes * 2 > u.episodes;
    }
    out.sort_by(|a, b| b.failed_episodes.cmp(&a.failed_episodes).then(b.retrieved.cmp(&a.retrieved)).then(a.id.cmp(&b.id)));
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crosswalk_base::metrics::PolicyStats;
    use crosswalk_base::prompt::PromptSet;
    use crosswalk_decision::config::Config;
    use crosswalk_decision::episode::{run_episode, RunContext};
    use crosswalk_decision::policy::{Constant, Expert, Policy};
    use crosswalk_decision::session::{Recorder, SessionWriter};
    use crosswalk_memory::{JsonlBank, MemoryConfig, Retriever};
    use crosswalk_sim::scenario::Scenario;
    use crosswalk_sim::FreeSim;

    const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");

    /// Real episodes in memory (FreeSim), written as a batch writes them into `dir`.
    fn episodes(dir: &Path, runs: &mut [(&str, &mut dyn Policy, u64)], memory: Option<&dyn Retriever>) -> Vec<EpisodeRow> {
        let config = Config::default();
        let prompts = PromptSet::load_layout(&Path::new(ROOT).join("prompts"), "chat").unwrap();
        let scenario = Scenario::load(&Path::new(ROOT).join("scenarios/single-crossing.toml")).unwrap();
        let ctx = RunContext { config: &config, prompts: &prompts, scenario: &scenario, memory };
        std::fs::create_dir_all(dir.join("sessions")).unwrap();
        let mut rows = Vec::new();
        for (index, (name, policy, seed)) in runs.iter_mut().enumerate() {
            let session = format!("sessions/{name}__seed{seed}.jsonl");
            let mut w = SessionWriter::create(&dir.join(&session)).unwrap();
            let r = run_episode(&ctx, *seed, &mut FreeSim::new(0.1), &mut **policy, &mut w as &mut dyn Recorder).unwrap();
            rows.push(EpisodeRow {
                index,
                scenario: scenario.name.clone(),
                policy: name.to_string(),
                seed: *seed,
                outcome: r.outcome,
                metrics: Some(r.metrics),
                stats: PolicyStats::default(),
                session: Some(session),
            });
        }
        crate::report::write_jsonl(&dir.join(crate::report::ROWS), &rows).unwrap();
        rows
    }

    #[test]
    fn the_queue_is_worst_first_and_leaves_clean_episodes_out() {
        let tmp = tempfile::tempdir().unwrap();
        let mut rows = episodes(
            tmp.path(),
            &mut [("expert", &mut Expert::default(), 1), ("blind", &mut Constant(crosswalk_base::action::Action::Accelerate), 2)],
            None,
        );
        assert!(reason(&rows[0], 0.6).is_none(), "{:?}", rows[0].outcome);
        assert_eq!(reason(&rows[1], 0.6), Some(Reason::Collision));
        // The same clean row as a near miss, a timeout, with fallbacks, and without a session.
        let clean = rows[0].clone();
        let mut near = clean.clone();
        near.metrics.as_mut().unwrap().near_miss = true;
        let mut timeout = clean.clone();
        timeout.outcome = Outcome::Timeout;
        let mut fallbacks = clean.clone();
        fallbacks.metrics.as_mut().unwrap().fallbacks = 2;
        let mut unrecorded = rows[1].clone();
        unrecorded.session = None;
        // Clean but unsure: the least sure first; sure enough, not queued.
        let (mut unsure, mut unsurer, mut sure) = (clean.clone(), clean.clone(), clean.clone());
        unsure.stats.confidences = vec![0.9, 0.55];
        unsurer.stats.confidences = vec![0.4, 0.95];
        unsurer.index = 99;
        sure.stats.confidences = vec![0.9, 0.65];
        rows = vec![unsure, fallbacks, clean, sure, timeout, near, rows[1].clone(), unrecorded, unsurer];
        let queued = queue(&rows, 0.6);
        let q: Vec<Reason> = queued.iter().map(|q| q.reason).collect();
        assert_eq!(q, [Reason::Collision, Reason::NearMiss, Reason::Timeout, Reason::Fallbacks, Reason::Unsure, Reason::Unsure]);
        assert_eq!(queued[4].row.index, 99, "the least sure first");
        assert!(queued[0].why().starts_with("collision with pedestrian"), "{}", queued[0].why());
        assert_eq!(queue(&rows, 0.3).len(), 4, "a lower threshold queues none of them");
    }

    #[test]
    fn a_collision_opens_at_its_last_decision_and_a_clean_run_at_its_lowest_ttc() {
        let tmp = tempfile::tempdir().unwrap();
        let rows = episodes(
            tmp.path(),
            &mut [("blind", &mut Constant(crosswalk_base::action::Action::Accelerate), 2), ("expert", &mut Expert::default(), 1)],
            None,
        );
        let decisions = |r: &[Record]| -> Vec<Option<f64>> {
            r.iter().filter_map(|r| if let Record::Decision(d) = r { Some(d.obs.features.map(|f| f.ttc)) } else { None }).collect()
        };
        let blind = read_session_until_torn(&tmp.path().join(rows[0].session.as_ref().unwrap())).unwrap().records;
        assert_eq!(critical_decision(&blind), Some(decisions(&blind).len() - 1));
        let expert = read_session_until_torn(&tmp.path().join(rows[1].session.as_ref().unwrap())).unwrap().records;
        let ttcs = decisions(&expert);
        let lowest = ttcs.iter().flatten().copied().fold(f64::INFINITY, f64::min);
        let at = critical_decision(&expert).unwrap();
        assert_eq!(ttcs[at], Some(lowest), "opens at the lowest TTC ({lowest})");
    }

    #[test]
    fn reviewed_episodes_survive_a_restart_and_a_broken_file_is_named() {
        let tmp = tempfile::tempdir().unwrap();
        let mut r = Reviewed::load(tmp.path()).unwrap();
        assert!(!r.contains("sessions/a.jsonl"));
        r.mark("sessions/a.jsonl").unwrap();
        let again = Reviewed::load(tmp.path()).unwrap();
        assert!(again.contains("sessions/a.jsonl") && again.reviewed.len() == 1);
        std::fs::write(tmp.path().join(REVIEWED), "{ not json").unwrap();
        let e = Reviewed::load(tmp.path()).unwrap_err().to_string();
        assert!(e.contains(REVIEWED) && e.contains("delete it"), "{e}");
    }

    #[test]
    fn retrieval_counts_each_entry_in_good_and_failed_episodes_from_the_recorded_neighbours() {
        let tmp = tempfile::tempdir().unwrap();
        let bank = JsonlBank::load(&Path::new(ROOT).join("memory_store/single-crossing.jsonl"), &MemoryConfig::default()).unwrap();
        let blind = crosswalk_base::action::Action::Accelerate;
        // Blind drivers collide and an expert finishes, all with the bank's neighbours in
        // their prompts.
        let (mut b2, mut b3, mut b4, mut b5) = (Constant(blind), Constant(blind), Constant(blind), Constant(blind));
        let rows = episodes(
            tmp.path(),
            &mut [
                ("blind", &mut b2, 2),
                ("blind", &mut b3, 3),
                ("blind", &mut b4, 4),
                ("blind", &mut b5, 5),
                ("expert", &mut Expert::default(), 1),
            ],
            Some(&bank),
        );
        assert_eq!(rows.iter().filter(|r| failed(r)).count(), 4);
        let uses = retrieval(tmp.path()).unwrap();
        assert!(!uses.is_empty());
        let recorded: u64 = rows
            .iter()
            .flat_map(|r| read_session_until_torn(&tmp.path().join(r.session.as_ref().unwrap())).unwrap().records)
            .map(|r| if let Record::Decision(d) = r { d.neighbours.len() as u64 } else { 0 })
            .sum();
        assert_eq!(uses.iter().map(|u| u.retrieved).sum::<u64>(), recorded, "every recorded neighbour counted once");
        for u in &uses {
            assert!(u.failed_episodes <= u.episodes && u.episodes <= 5, "{u:?}");
            assert_eq!(u.flagged, u.failed_episodes >= 2 && u.failed_episodes * 2 > u.episodes, "{u:?}");
        }
        assert!(uses.iter().any(|u| u.flagged), "entries the crashes retrieved are flagged: {uses:?}");
        assert!(uses.windows(2).all(|w| w[0].failed_episodes >= w[1].failed_episodes), "most failures first");
        let e = retrieval(&tmp.path().join("nowhere")).unwrap_err().to_string();
        assert!(e.contains("not a batch's results folder"), "{e}");
    }
}
