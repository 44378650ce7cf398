//! The live side of curation: a worker thread that owns SUMO and the policy, runs the
//! episodes, stops at every decision step to hand the step to the screen, and applies the
//! action the screen sends back. It writes the session (decisions and verdicts).

use super::{Event, Step, VerdictRecord};
use crate::action::Action;
use crate::config::Config;
use crate::decide::{DecisionError, DecisionStep};
use crate::episode::{header, Episode, RunContext};
use crate::error::{Classify, Kind};
use crate::memory::{Bank, Retriever};
use crate::metrics::Outcome;
use crate::policy::{Expert, Policy, PolicyError};
use crate::prompt::{PromptError, PromptSet};
use crate::record::unix_ms;
use crate::scenario::Scenario;
use crate::session::{Record, Recorder, SessionWriter, Summary, SummaryWall};
use crate::sim::{SimError, Simulator};
use std::path::{Path, PathBuf};
use std::sync::mpsc::Receiver;
use std::sync::{Arc, Mutex};
use std::time::Instant;

/// Why the curation worker stopped.
#[derive(Debug, thiserror::Error)]
pub enum RunnerError {
    #[error("cannot write {path}: {source}")]
    Write { path: PathBuf, source: std::io::Error },
    #[error(transparent)]
    Decision(#[from] DecisionError),
    #[error(transparent)]
    Policy(#[from] PolicyError),
    #[error(transparent)]
    Prompt(#[from] PromptError),
    #[error(transparent)]
    Sim(#[from] SimError),
    #[error("seed {seed}: {message}")]
    Episode { seed: u64, message: String },
}

impl Classify for RunnerError {
    fn kind(&self) -> Kind {
        match self {
            RunnerError::Decision(e) => e.kind(),
            RunnerError::Policy(e) => e.kind(),
            RunnerError::Prompt(e) => e.kind(),
            RunnerError::Sim(e) => e.kind(),
            RunnerError::Write { .. } | RunnerError::Episode { .. } => Kind::Failure,
        }
    }
}

fn write_error(path: &Path) -> impl FnOnce(std::io::Error) -> RunnerError + '_ {
    move |source| RunnerError::Write { path: path.to_path_buf(), source }
}

pub enum ToWorker {
    Resume { action: Action, verdict: Option<VerdictRecord> },
    Record(VerdictRecord),
    Stop,
}

pub struct RunnerSpec {
    pub config: Config,
    pub prompts: PromptSet,
    pub scenario: Scenario,
    pub seeds: Vec<u64>,
    pub sessions_dir: PathBuf,
}

const TRAIL: usize = 40;

/// Run the episodes; `to_ui` carries steps and news to the screen. Returns when all
/// episodes are done, on Stop, or on an error (also sent as a message).
pub fn run(
    spec: RunnerSpec,
    sim: &mut dyn Simulator,
    policy: &mut dyn Policy,
    memory: Option<Arc<Mutex<Bank>>>,
    rx: Receiver<ToWorker>,
    to_ui: &dyn Fn(Event),
) -> Result<(), RunnerError> {
    let road = sim.road().clone();
    let lanes = road.road_lane_range();
    let expert = Expert::default();
    let decide = DecisionStep::new(&spec.config, &spec.prompts, memory.as_deref().map(|m| m as &dyn Retriever), &road);
    // Sessions of finished episodes stay open: a verdict may still come for one of their
    // steps (an undo after the episode ended).
    let mut finished: Vec<(u64, SessionWriter, PathBuf)> = Vec::new();
    for &seed in &spec.seeds {
        let ctx = RunContext { config: &spec.config, prompts: &spec.prompts, scenario: &spec.scenario, memory: None };
        let mut ep = Episode::new(&spec.config, &spec.scenario, seed, &road);
        let path = spec.sessions_dir.join(format!("curate__{}__seed{seed}__{}.jsonl", spec.scenario.name, unix_ms()));
        let mut writer = SessionWriter::create(&path).map_err(write_error(&path))?;
        let rec = |w: &mut SessionWriter, r: Record| w.record(&r).map_err(write_error(&path));
        policy.begin_episode(&spec.scenario.name, seed)?;
        rec(&mut writer, Record::Header(Box::new(header(&ctx, &ep, policy, false, sim))))?;
        ep.start(sim)?;
        let started = Instant::now();
        let mut ego_trail: Vec<(f64, f64)> = Vec::new();
        let mut ped_trails: Vec<Vec<(f64, f64)>> = vec![Vec::new(); ep.actors.len()];
        let outcome = loop {
            if ep.decision_due() {
                to_ui(Event::Thinking);
                let index = ep.decisions;
                let d = decide.ask(policy, index, ep.observe(), ep.unseen())?.wait();
                let info = policy.info();
                let (expert_action, expert_reasoning) = expert.choose(&d.obs, &road);
                let step = Step {
                    scenario: spec.scenario.name.clone(),
                    seed,
                    index,
                    obs: d.obs.clone(),
                    prompt: d.prompt.clone(),
                    scene: spec.prompts.scene(&d.obs, lanes)?.trim().to_string(),
                    neighbours: d.retrieved.clone(),
                    raw: d.proposal.raw.clone(),
                    parsed: d.parsed.clone(),
                    failure: d.proposal.failure.as_ref().map(|f| format!("{}: {}", f.cause, f.message)),
                    latency_ms: d.latency_ms(),
                    policy: info.name,
                    model: info.model,
                    expert: expert_action,
                    expert_reasoning,
                    ego_trail: ego_trail.clone(),
                    ped_trails: ped_trails.clone(),
                    unseen: d.unseen.clone(),
                    outcome: None,
                };
                to_ui(Event::Step(Box::new(step)));
                let applied = loop {
                    match rx.recv() {
                        Ok(ToWorker::Resume { action, verdict }) => {
                            rec(&mut writer, Record::Decision(Box::new(d.record(ep.step, ep.planner.targets))))?;
                            if let Some(v) = verdict {
                                rec(&mut writer, Record::Verdict(Box::new(v)))?;
                            }
                            break action;
                        }
                        Ok(ToWorker::Record(v)) => route(v, Some((seed, &mut writer, &path)), &mut finished)?,
                        Ok(ToWorker::Stop) | Err(_) => {
                            let summary = Summary {
                                outcome: Outcome::Truncated,
                                metrics: ep.metrics(&Outcome::Truncated),
                                wall: SummaryWall { elapsed_ms: 0.0, policy: Default::default() },
                            };
                            let _ = rec(&mut writer, Record::Summary(Box::new(summary)));
                            return Ok(());
                        }
                    }
                };
                let mut p = d.parsed;
                p.action = applied;
                ep.apply(&p, d.fallback_cause.as_deref());
            }
            match ep.advance(sim) {
                Ok(Some(o)) => break o,
                Ok(None) => {}
                Err(e) => break Outcome::Error { message: e.to_string() },
            }
            ego_trail.push((ep.planner.ego.x, ep.planner.ego.y));
            if ego_trail.len() > TRAIL {
                ego_trail.remove(0);
            }
            for (t, a) in ped_trails.iter_mut().zip(&ep.actors) {
                t.push((a.state.x, a.state.y));
                if t.len() > TRAIL {
                    t.remove(0);
                }
            }
        };
        let metrics = ep.metrics(&outcome);
        let near_miss = metrics.near_miss;
        let summary = Summary {
            outcome: outcome.clone(),
            metrics,
            wall: SummaryWall { elapsed_ms: started.elapsed().as_secs_f64() * 1e3, policy: Default::default() },
        };
        rec(&mut writer, Record::Summary(Box::new(summary)))?;
        finished.push((seed, writer, path.clone()));
        let failed = matches!(outcome, Outcome::Error { .. });
        to_ui(Event::EpisodeDone { scenario: spec.scenario.name.clone(), seed, outcome: outcome.clone(), near_miss });
        if failed {
            return Err(RunnerError::Episode { seed, message: outcome_message(&outcome) });
        }
    }
    to_ui(Event::AllDone);
    // Keep recording verdicts (an undo after the last episode) until told to stop.
    loop {
        match rx.recv() {
            Ok(ToWorker::Record(v)) => route(v, None, &mut finished)?,
            Ok(ToWorker::Resume { verdict: Some(v), .. }) => route(v, None, &mut finished)?,
            Ok(ToWorker::Resume { verdict: None, .. }) => {}
            Ok(ToWorker::Stop) | Err(_) => return Ok(()),
        }
    }
}

/// Write a verdict into the session of the episode it is about: the running one, or the
/// latest finished one with its seed; failing both, the running one.
fn route(
    v: VerdictRecord,
    current: Option<(u64, &mut SessionWriter, &PathBuf)>,
    finished: &mut [(u64, SessionWriter, PathBuf)],
) -> Result<(), RunnerError> {
    let (writer, path) = match current {
        Some((seed, w, p)) if seed == v.seed => (w, p),
        current => match finished.iter_mut().rev().find(|(s, _, _)| *s == v.seed) {
            Some((_, w, p)) => (w, &*p),
            None => match current {
                Some((_, w, p)) => (w, p),
                None => match finished.last_mut() {
                    Some((_, w, p)) => (w, &*p),
                    None => return Ok(()),
                },
            },
        },
    };
    writer.record(&Record::Verdict(Box::new(v))).map_err(write_error(path))
}

fn outcome_message(o: &Outcome) -> String {
    match o {
        Outcome::Error { message } => message.clone(),
        other => other.label().to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::Verdict;
    use crate::scenario::Catalog;
    use crate::sim::FreeSim;
    use std::path::Path;
    use std::sync::mpsc;

    fn verdict(seed: u64, decision: u32, verdict: Verdict) -> VerdictRecord {
        VerdictRecord {
            scenario: "single-crossing".into(),
            seed,
            decision,
            step: decision * 5,
            verdict,
            action: None,
            label: None,
            entry: None,
        }
    }

    /// Verdicts land in the session of the episode they are about, also after it ended
    /// and after the last episode.
    #[test]
    fn late_verdicts_go_to_their_own_session() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR"));
        let dir = tempfile::tempdir().unwrap();
        let spec = RunnerSpec {
            config: Config::default(),
            prompts: PromptSet::load(&root.join("prompts")).unwrap(),
            scenario: Catalog::new(root.join("scenarios")).resolve("single-crossing").unwrap(),
            seeds: vec![1, 2],
            sessions_dir: dir.path().to_path_buf(),
        };
        let (to_worker, rx) = mpsc::channel();
        let (ui_tx, ui_rx) = mpsc::channel::<Event>();
        let worker = std::thread::spawn(move || {
            let send = move |e: Event| {
                let _ = ui_tx.send(e);
            };
            run(spec, &mut FreeSim::new(0.1), &mut Expert::default(), None, rx, &send)
        });
        let mut decisions = 0;
        for ev in ui_rx.iter() {
            match ev {
                Event::Step(s) => {
                    decisions += 1;
                    let v = verdict(s.seed, s.index, Verdict::Accept);
                    // During seed 2, an undo about seed 1 arrives.
                    if s.seed == 2 && s.index == 0 {
                        to_worker.send(ToWorker::Record(verdict(1, 2, Verdict::Undo))).unwrap();
                    }
                    to_worker.send(ToWorker::Resume { action: s.parsed.action, verdict: Some(v) }).unwrap();
                }
                Event::AllDone => break,
                Event::Failed(e) => panic!("{e}"),
                _ => {}
            }
        }
        assert!(decisions > 6, "two whole episodes: {decisions} decisions");
        // After the last episode: an undo about seed 2, then stop.
        to_worker.send(ToWorker::Record(verdict(2, 1, Verdict::Undo))).unwrap();
        to_worker.send(ToWorker::Stop).unwrap();
        worker.join().unwrap().unwrap();
        let mut files: Vec<PathBuf> = std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().path()).collect();
        files.sort_by_key(|p| p.to_string_lossy().contains("seed2"));
        let verdicts = |p: &Path| -> Vec<(u64, Verdict)> {
            crate::session::read_session(p)
                .unwrap()
                .into_iter()
                .filter_map(|r| if let Record::Verdict(v) = r { Some((v.seed, v.verdict)) } else { None })
                .collect()
        };
        let (one, two) = (verdicts(&files[0]), verdicts(&files[1]));
        assert_eq!(one.iter().filter(|(s, v)| *s == 1 && *v == Verdict::Undo).count(), 1, "{one:?}");
        assert!(one.iter().all(|(s, _)| *s == 1), "{one:?}");
        assert_eq!(two.last().map(|(s, v)| (*s, *v)), Some((2, Verdict::Undo)), "{two:?}");
        assert!(two.iter().all(|(s, _)| *s == 2), "{two:?}");
    }
}
