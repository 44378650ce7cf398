//! Headless batches: scenarios × policies × seeds. Each worker reuses one simulator
//! between its episodes; an episode whose simulator dies is reported as an error and the
//! worker goes on with a fresh simulator. With `concurrency` > 1, workers run episodes at
//! once (each with its own SUMO) and results come back in grid order regardless. Building a
//! bank from a teacher's episodes (`build`) sits here too: it runs episodes like a batch.

pub mod build;
pub mod worker;

use crate::report::EpisodeRow;
use crosswalk_base::error::{BadInput, Classify, Kind};
use crosswalk_base::metrics::{Outcome, PolicyStats};
use crosswalk_base::prompt::PromptSet;
use crosswalk_decision::config::Config;
use crosswalk_decision::episode::{run_episode, EpisodeError, RunContext};
use crosswalk_decision::policy::{Policy, PolicyError};
use crosswalk_decision::session::{self, NullRecorder, Recorder, SessionWriter};
use crosswalk_sim::scenario::Scenario;
use crosswalk_sim::{SimError, Simulator};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc;

pub struct BatchSpec<'a> {
    pub scenarios: &'a [Scenario],
    pub policies: &'a [String],
    pub seeds: &'a [u64],
    /// Sessions go here (the results folder's `sessions/`), one file per episode; None
    /// records nothing.
    pub sessions_dir: Option<PathBuf>,
    /// Episodes run at once.
    pub concurrency: usize,
    /// Few-shot examples for every episode come from here.
    pub memory: Option<&'a dyn crosswalk_memory::Retriever>,
    /// The part of the grid to run.
    pub shard: crate::shard::Shard,
    /// The grid index of this batch's first job (when it is part of a larger grid).
    pub first_index: usize,
    /// Run the episodes in worker processes (the libsumo backend); None runs them here,
    /// each worker with the simulator `launch` gives it.
    pub processes: Option<worker::Processes>,
}

#[derive(Debug, thiserror::Error)]
pub enum BatchError {
    #[error(transparent)]
    Sim(#[from] SimError),
    #[error(transparent)]
    Policy(#[from] PolicyError),
    #[error("{0}")]
    Fatal(String),
    /// What stopped an episode worker's job, as it said it.
    #[error("{message}")]
    Worker { message: String, bad_input: bool },
}

impl Classify for BatchError {
    fn kind(&self) -> Kind {
        match self {
            BatchError::Sim(e) => e.kind(),
            BatchError::Policy(e) => e.kind(),
            BatchError::Fatal(_) => Kind::Failure,
            BatchError::Worker { bad_input: true, .. } => Kind::BadInput,
            BatchError::Worker { .. } => Kind::Failure,
        }
    }
}

/// Makes a simulator for worker `i` (again after one died).
pub type Launch<'a> = dyn Fn(usize) -> Result<Box<dyn Simulator>, SimError> + Sync + 'a;
/// Makes a policy from its spec.
pub type MakePolicy<'a> = dyn Fn(&str) -> Result<Box<dyn Policy>, PolicyError> + Sync + 'a;

struct Job<'a> {
    /// Position in the whole grid.
    index: usize,
    scenario: &'a Scenario,
    policy: &'a str,
    seed: u64,
}

/// Run the grid; `progress` is told about each finished episode (in finishing order).
/// Returns the rows in grid order and the simulator's version.
pub fn run_batch(
    spec: &BatchSpec,
    config: &Config,
    prompts: &PromptSet,
    launch: &Launch,
    make_policy: &MakePolicy,
    progress: &mut dyn FnMut(&EpisodeRow),
) -> Result<(Vec<EpisodeRow>, String), BatchError> {
    let mut jobs = Vec::new();
    for scenario in spec.scenarios {
        for policy in spec.policies {
            for &seed in spec.seeds {
                jobs.push(Job { index: spec.first_index + jobs.len(), scenario, policy, seed });
            }
        }
    }
    jobs.retain(|j| spec.shard.owns(j.index));
    let next = AtomicUsize::new(0);
    let stop = AtomicBool::new(false);
    let (tx, rx) = mpsc::channel::<Result<(usize, EpisodeRow, String), BatchError>>();
    let workers = spec.concurrency.clamp(1, jobs.len().max(1));
    let mut rows: Vec<Option<EpisodeRow>> = (0..jobs.len()).map(|_| None).collect();
    let mut describe = String::new();
    let mut fatal = None;
    let shared = Shared { config, prompts, spec, launch, make_policy };
    std::thread::scope(|scope| {
        for w in 0..workers {
            let tx = tx.clone();
            let (jobs, next, stop) = (&jobs, &next, &stop);
            scope.spawn(move || {
                let mut me = Worker { index: w, sim: None, policies: Vec::new(), remote: None };
                loop {
                    if stop.load(Ordering::Relaxed) {
                        return;
                    }
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(job) = jobs.get(i) else { return };
                    let r = match &spec.processes {
                        Some(p) if worker::Processes::runs(job.policy) => run_in_worker(job, shared, p, &mut me),
                        _ => run_job(job, shared, &mut me),
                    };
                    let failed = r.is_err();
                    let _ = tx.send(r.map(|(row, d)| (i, row, d)));
                    if failed {
                        stop.store(true, Ordering::Relaxed);
                        return;
                    }
                }
            });
        }
        drop(tx);
        for msg in rx {
            match msg {
                Ok((i, row, d)) => {
                    if describe.is_empty() {
                        describe = d;
                    }
                    progress(&row);
                    rows[i] = Some(row);
                }
                Err(e) => {
                    fatal.get_or_insert(e);
                }
            }
        }
    });
    if let Some(e) = fatal {
        return Err(e);
    }
    Ok((rows.into_iter().flatten().collect(), describe))
}

/// What every job of the grid shares.
#[derive(Clone, Copy)]
struct Shared<'a> {
    config: &'a Config,
    prompts: &'a PromptSet,
    spec: &'a BatchSpec<'a>,
    launch: &'a Launch<'a>,
    make_policy: &'a MakePolicy<'a>,
}

/// A worker thread's own: its number, its simulator (launched at its first job) and the
/// policies it has made, or the worker process that runs its jobs.
struct Worker {
    index: usize,
    sim: Option<Box<dyn Simulator>>,
    policies: Vec<(String, Box<dyn Policy>)>,
    remote: Option<worker::EpisodeWorker>,
}

/// The session file of a job: the batch owns its folder, so the name is not stamped.
fn session_name(job: &Job) -> String {
    session::file_name(&job.scenario.name, job.policy, job.seed, None)
}

/// Run a job in this worker's process (started at its first job, and again after one died).
fn run_in_worker(job: &Job, shared: Shared, p: &worker::Processes, me: &mut Worker) -> Result<(EpisodeRow, String), BatchError> {
    if me.remote.is_none() {
        me.remote = Some(worker::EpisodeWorker::launch(&shared, p, me.index)?);
    }
    let remote = me.remote.as_mut().expect("started above");
    match remote.run(job, shared.spec.sessions_dir.as_deref())? {
        worker::Sent::Row(row, version) => Ok((row, version)),
        worker::Sent::Died(row) => {
            me.remote = None;
            Ok((row, String::new()))
        }
    }
}

fn run_job(job: &Job, shared: Shared, me: &mut Worker) -> Result<(EpisodeRow, String), BatchError> {
    let Shared { config, prompts, spec, launch, make_policy } = shared;
    let (worker, sim, policies) = (me.index, &mut me.sim, &mut me.policies);
    if sim.is_none() {
        *sim = Some(launch(worker)?);
    }
    let sim_ref = sim.as_mut().expect("launched above");
    let describe = sim_ref.version();
    let slot = match policies.iter().position(|(s, _)| s == job.policy) {
        Some(i) => i,
        None => {
            policies.push((job.policy.to_string(), make_policy(job.policy)?));
            policies.len() - 1
        }
    };
    let policy = policies[slot].1.as_mut();
    let session_name = session_name(job);
    let session = spec.sessions_dir.as_ref().map(|d| d.join(&session_name));
    let mut writer: Box<dyn Recorder> = match &session {
        Some(p) => Box::new(SessionWriter::create(p).map_err(|e| BatchError::Fatal(format!("cannot create {}: {e}", p.display())))?),
        None => Box::new(NullRecorder),
    };
    let ctx = RunContext { config, prompts, scenario: job.scenario, memory: spec.memory };
    let (outcome, metrics, stats) = match run_episode(&ctx, job.seed, sim_ref.as_mut(), policy, writer.as_mut()) {
        Ok(r) => (r.outcome, Some(r.metrics), r.policy),
        Err(EpisodeError::Sim(e)) => {
            // The simulator may be dead or out of step: start a fresh one.
            *sim = None;
            (Outcome::Error { message: e.to_string() }, None, PolicyStats::default())
        }
        Err(EpisodeError::Policy(e)) => (Outcome::Error { message: e.to_string() }, None, PolicyStats::default()),
        Err(EpisodeError::Prompt(e)) => return Err(BatchError::Fatal(e.to_string())),
        // Not the policy's outcome, and every episode after it would meet the same: the
        // batch stops, saying so (the sessions of the episodes that finished are kept).
        Err(e @ EpisodeError::ServerGone { .. }) => {
            return Err(BatchError::Fatal(format!("seed {}: {e}; the batch stops (no rate mixes a lost server with driving)", job.seed)))
        }
        Err(EpisodeError::Record(e)) => return Err(BatchError::Fatal(format!("cannot write the session: {e}"))),
    };
    let row = EpisodeRow {
        index: job.index,
        scenario: job.scenario.name.clone(),
        policy: job.policy.to_string(),
        seed: job.seed,
        outcome,
        metrics,
        stats,
        session: session.map(|_| format!("sessions/{session_name}")),
    };
    Ok((row, describe))
}

/// The config as far as results depend on it: without SUMO's binary and port, and with
/// the LLM reduced to its model and sampling parameters (`llm_spec`: the model in use,
/// if any; its servers' addresses may differ from shard to shard).
pub fn config_description(config: &Config, llm_spec: Option<&str>) -> Result<serde_json::Value, BadInput> {
    use serde_json::json;
    let mut cfg = serde_json::to_value(config).map_err(|e| BadInput(e.to_string()))?;
    if let Some(obj) = cfg.as_object_mut() {
        obj.remove("sumo");
        obj.remove("llm");
        if let Some(spec) = llm_spec {
            let model = match crosswalk_llm::LlmSpec::parse(spec)? {
                crosswalk_llm::LlmSpec::Local { model } => json!({ "local": model }),
                crosswalk_llm::LlmSpec::Remote { kind, model, .. } | crosswalk_llm::LlmSpec::Pool { kind, model, .. } => {
                    json!({ "kind": kind, "model": model })
                }
            };
            obj.insert("llm".into(), json!({ "model": model, "params": config.llm.params }));
        }
    }
    Ok(cfg)
}

/// Everything a batch's results depend on, by part, for the shard manifest: shards of
/// one grid must agree on all of it. The model server's address, SUMO's port, the cache
/// folder and the concurrency are left out: they may differ from shard to shard without
/// changing a result.
pub fn grid_description(
    spec: &BatchSpec,
    config: &Config,
    prompts_dir: &Path,
) -> Result<std::collections::BTreeMap<String, serde_json::Value>, BadInput> {
    use serde_json::json;
    let mut g = std::collections::BTreeMap::new();
    let uses_llm = spec.policies.iter().any(|p| p == "llm");
    g.insert("config".into(), config_description(config, uses_llm.then_some(config.llm.spec.as_str()))?);
    g.insert("scenarios".into(), serde_json::to_value(spec.scenarios).map_err(|e| BadInput(e.to_string()))?);
    let mut policies = Vec::new();
    for p in spec.policies {
        let file = crosswalk_decision::policy::spec_file(p);
        let hash = match file {
            Some(f) => {
                Some(crate::shard::sha256_hex(&std::fs::read(f).map_err(|e| BadInput(format!("policy `{p}`: cannot read {f}: {e}")))?))
            }
            None => None,
        };
        policies.push(json!({ "spec": p, "file_sha256": hash }));
    }
    g.insert("policies".into(), json!(policies));
    g.insert("seeds".into(), json!(spec.seeds));
    g.insert("memory".into(), json!(spec.memory.map(|m| m.info())));
    g.insert(
        "prompts".into(),
        json!(crate::shard::hash_dir(prompts_dir).map_err(|e| BadInput(format!("cannot read {}: {e}", prompts_dir.display())))?),
    );
    g.insert("sessions".into(), json!(spec.sessions_dir.is_some()));
    Ok(g)
}
