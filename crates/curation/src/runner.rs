//! The live side of curation: a worker thread that owns SUMO and the policy, runs the
//! episodes, stops at every decision step to hand the step to the screen, and applies the
//! action the screen sends back. It writes the session (decisions and verdicts).

use super::{Event, Origin, Step, Trails, VerdictRecord};
use crosswalk_base::action::Action;
use crosswalk_base::error::{Classify, Kind};
use crosswalk_base::metrics::Outcome;
use crosswalk_base::prompt::PromptSet;
use crosswalk_base::record::unix_ms;
use crosswalk_decision::config::Config;
use crosswalk_decision::decide::Answered;
use crosswalk_decision::episode::{drive_episode, Crossings, Drive, Episode, EpisodeError, Flow, Hook, RunContext};
use crosswalk_decision::policy::Policy;
use crosswalk_decision::session::{self, Record, Recorder, SessionWriter};
use crosswalk_memory::{Bank, Retriever};
use crosswalk_sim::scenario::Scenario;
use crosswalk_sim::Simulator;
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::sync::mpsc::Receiver;
use std::sync::{Arc, Mutex};

/// Why the curation worker stopped.
#[derive(Debug, thiserror::Error)]
pub enum RunnerError {
    #[error("cannot write {path}: {source}")]
    Write { path: PathBuf, source: std::io::Error },
    #[error("seed {seed}: {source}")]
    Episode { seed: u64, source: EpisodeError },
}

impl Classify for RunnerError {
    fn kind(&self) -> Kind {
        match self {
            RunnerError::Episode { source, .. } => source.kind(),
            RunnerError::Write { .. } => Kind::Failure,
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

/// A session of an episode that has ended: a verdict may still come for one of its steps
/// (an undo after the episode ended), so it stays open.
struct Finished {
    seed: u64,
    writer: SessionWriter,
    path: PathBuf,
}

/// The curation side of a driven episode: each decision goes to the screen, and the action
/// the screen sends back is applied, with its verdict recorded after the decision.
struct Curating<'w> {
    spec: &'w RunnerSpec,
    seed: u64,
    origin: Origin,
    rx: &'w Receiver<ToWorker>,
    to_ui: &'w dyn Fn(Event),
    finished: &'w mut Vec<Finished>,
    ego_trail: Vec<(f64, f64)>,
    ped_trails: Vec<Vec<(f64, f64)>>,
    /// The operator stopped the session.
    stopped: bool,
    /// A verdict for another session could not be written.
    failed: Option<RunnerError>,
}

impl Hook for Curating<'_> {
    fn asking(&mut self, _ep: &Episode) {
        (self.to_ui)(Event::Thinking);
    }

    fn decided(&mut self, ep: &Episode, d: &Answered, recorder: &mut dyn Recorder) -> Result<Flow, EpisodeError> {
        let trails = Trails { ego: self.ego_trail.clone(), pedestrians: self.ped_trails.clone() };
        let neighbours = d.retrieved.clone();
        let scene = Step::scene(&self.spec.prompts, &d.obs, &ep.road)?;
        let step = Step::new(self.origin.clone(), d.record(ep.step, ep.planner.targets), neighbours, trails, scene, &ep.road);
        (self.to_ui)(Event::Step(Box::new(step)));
        let mut held = Vec::new();
        loop {
            match self.rx.recv() {
                Ok(ToWorker::Resume { action, verdict }) => {
                    // The decision is recorded first, then its verdicts.
                    let mut then: Vec<Record> = verdict.map(|v| Record::Verdict(Box::new(v))).into_iter().collect();
                    then.append(&mut held);
                    return Ok(Flow::Apply { action, then });
                }
                // A verdict on this decision (its entry stored before the screen resumed):
                // after the decision's record.
                Ok(ToWorker::Record(v)) if v.seed == self.seed && v.decision == d.index => held.push(Record::Verdict(Box::new(v))),
                Ok(ToWorker::Record(v)) if v.seed == self.seed || !self.finished.iter().any(|f| f.seed == v.seed) => {
                    recorder.record(&Record::Verdict(Box::new(v)))?
                }
                Ok(ToWorker::Record(v)) => {
                    if let Err(e) = route(v, self.finished) {
                        self.failed = Some(e);
                        return Ok(Flow::Stop);
                    }
                }
                Ok(ToWorker::Stop) | Err(_) => {
                    // The decision is not recorded; what was said about it still is.
                    for r in &held {
                        recorder.record(r)?;
                    }
                    self.stopped = true;
                    return Ok(Flow::Stop);
                }
            }
        }
    }

    fn stepped(&mut self, ep: &Episode) -> ControlFlow<()> {
        self.ego_trail.push((ep.planner.ego.x, ep.planner.ego.y));
        if self.ego_trail.len() > TRAIL {
            self.ego_trail.remove(0);
        }
        self.ped_trails.resize(ep.actors.len(), Vec::new());
        for (t, a) in self.ped_trails.iter_mut().zip(&ep.actors) {
            t.push((a.state.x, a.state.y));
            if t.len() > TRAIL {
                t.remove(0);
            }
        }
        ControlFlow::Continue(())
    }
}

/// Run the episodes; `to_ui` carries steps and news to the screen. Returns when all
/// episodes are done, on Stop, or on an error (which the caller tells the screen). The pedestrians'
/// crossings start live ([`Crossings::Live`]): the operator's actions cannot be asked
/// beforehand; decisions are not pipelined, since each waits for the operator.
pub fn run(
    spec: RunnerSpec,
    sim: &mut dyn Simulator,
    policy: &mut dyn Policy,
    memory: Option<Arc<Mutex<Bank>>>,
    rx: Receiver<ToWorker>,
    to_ui: &dyn Fn(Event),
) -> Result<(), RunnerError> {
    let info = policy.info();
    let ctx = RunContext {
        config: &spec.config,
        prompts: &spec.prompts,
        scenario: &spec.scenario,
        memory: memory.as_deref().map(|m| m as &dyn Retriever),
    };
    let mut finished: Vec<Finished> = Vec::new();
    for &seed in &spec.seeds {
        let path = spec.sessions_dir.join(session::file_name(&spec.scenario.name, "curate", seed, Some(unix_ms())));
        let mut writer = SessionWriter::create(&path).map_err(write_error(&path))?;
        let mut hook = Curating {
            spec: &spec,
            seed,
            origin: Origin { scenario: spec.scenario.name.clone(), seed, policy: info.name.clone(), model: info.model.clone() },
            rx: &rx,
            to_ui,
            finished: &mut finished,
            ego_trail: Vec::new(),
            ped_trails: Vec::new(),
            stopped: false,
            failed: None,
        };
        let how = Drive { crossings: Crossings::Live, pipelined: Some(false), ..Drive::new(&mut hook) };
        let result = drive_episode(&ctx, seed, sim, policy, &mut writer, how);
        let (stopped, failed) = (hook.stopped, hook.failed.take());
        finished.push(Finished { seed, writer, path: path.clone() });
        if let Some(e) = failed {
            return Err(e);
        }
        let r = match result {
            Ok(r) => r,
            Err(EpisodeError::Record(source)) => return Err(RunnerError::Write { path, source }),
            Err(source) => {
                let outcome = Outcome::Error { message: source.to_string() };
                to_ui(Event::EpisodeDone { scenario: spec.scenario.name.clone(), seed, outcome, near_miss: false });
                return Err(RunnerError::Episode { seed, source });
            }
        };
        if stopped {
            return Ok(());
        }
        to_ui(Event::EpisodeDone { scenario: spec.scenario.name.clone(), seed, outcome: r.outcome, near_miss: r.metrics.near_miss });
    }
    to_ui(Event::AllDone);
    // Keep recording verdicts (an undo after the last episode) until told to stop.
    loop {
        match rx.recv() {
            Ok(ToWorker::Record(v)) => route(v, &mut finished)?,
            Ok(ToWorker::Resume { verdict: Some(v), .. }) => route(v, &mut finished)?,
            Ok(ToWorker::Resume { verdict: None, .. }) => {}
            Ok(ToWorker::Stop) | Err(_) => return Ok(()),
        }
    }
}

/// Write a verdict into the session of the ended episode it is about (the latest with its
/// seed), failing that the latest session.
fn route(v: VerdictRecord, finished: &mut [Finished]) -> Result<(), RunnerError> {
    let seed = v.seed;
    let at = finished.iter().rposition(|f| f.seed == seed).or(finished.len().checked_sub(1));
    match at.map(|i| &mut finished[i]) {
        Some(f) => f.writer.record(&Record::Verdict(Box::new(v))).map_err(write_error(&f.path)),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crosswalk_base::record::Verdict;
    use crosswalk_decision::policy::Expert;
    use crosswalk_sim::scenario::Catalog;
    use crosswalk_sim::FreeSim;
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
        let root = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."));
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
                    let v = verdict(s.seed, s.index(), Verdict::Accept);
                    // During seed 2, an undo about seed 1 arrives.
                    if s.seed == 2 && s.index() == 0 {
                        to_worker.send(ToWorker::Record(verdict(1, 2, Verdict::Undo))).unwrap();
                    }
                    to_worker.send(ToWorker::Resume { action: s.decision.parsed.action, verdict: Some(v) }).unwrap();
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
            crosswalk_decision::session::read_session(p)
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
