//! Whole episodes in worker processes, for the libsumo backend: SUMO's library holds one
//! simulation per process, so each batch worker gets a child process — the crosswalk
//! binary run as `crosswalk __episode-worker` — that holds one in-process SUMO and runs
//! the jobs it is sent with the same code a batch runs them with here ([`run_job`]):
//! policy, episode, session file, row. Only a job and its row cross the pipe, so the
//! steps run at in-process speed. A crash inside SUMO ends that worker only: its episode
//! is reported as errored, and the next job gets a fresh worker.
//!
//! Policies that call the model server stay in the batch process (their steps go to a
//! SUMO worker one by one, `sim::WorkerSim`): the server's client, response cache and
//! endpoint counts are the batch's.

use super::{run_job, BatchError, BatchSpec, Job, Shared, Worker};
use crate::report::EpisodeRow;
use crosswalk_base::metrics::{Outcome, PolicyStats};
use crosswalk_base::prompt::PromptSet;
use crosswalk_decision::config::{Backend, Config};
use crosswalk_sim::pipe::{self, Pipe};
use crosswalk_sim::scenario::Scenario;
use crosswalk_sim::{LibsumoSim, Simulator};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// The first argument that makes the crosswalk binary an episode worker.
pub const EPISODE_WORKER_ARG: &str = "__episode-worker";

/// How a batch runs its episodes in worker processes (the libsumo backend).
#[derive(Debug, Clone)]
pub struct Processes {
    /// The network folder (`net/`), or a SUMO network file.
    pub net_dir: PathBuf,
    /// The ego's edge in a network of many.
    pub ego_edge: Option<String>,
    /// Route files of vehicles beside the ego (`SimConfig::route_files`).
    pub route_files: Vec<PathBuf>,
    /// The bank behind the batch's `memory`, for each worker to open.
    pub memory: Option<PathBuf>,
    /// The number of this batch's first worker among all that share the node (shards),
    /// for spreading them over the cores.
    pub first_worker: usize,
    /// Pin the workers round-robin over the cores this process may use.
    pub spread: bool,
}

impl Processes {
    /// Whether `policy`'s episodes run in a worker process (all but the model's).
    pub fn runs(policy: &str) -> bool {
        policy != "llm"
    }
}

#[derive(Serialize)]
enum RequestOut<'a> {
    Hello {
        config: &'a Config,
        prompts_dir: &'a Path,
        layout: &'a str,
        net_dir: &'a Path,
        ego_edge: Option<&'a str>,
        route_files: &'a [PathBuf],
        memory: Option<&'a Path>,
        sessions_dir: Option<&'a Path>,
        /// The core SUMO runs on (the config's own stays as it is: sessions record it).
        pin: Option<usize>,
    },
    Job {
        index: usize,
        scenario: &'a Scenario,
        policy: &'a str,
        seed: u64,
    },
}

#[derive(Deserialize)]
enum Request {
    Hello {
        config: Box<Config>,
        prompts_dir: PathBuf,
        layout: String,
        net_dir: PathBuf,
        #[serde(default)]
        ego_edge: Option<String>,
        #[serde(default)]
        route_files: Vec<PathBuf>,
        memory: Option<PathBuf>,
        sessions_dir: Option<PathBuf>,
        pin: Option<usize>,
    },
    Job {
        index: usize,
        scenario: Box<Scenario>,
        policy: String,
        seed: u64,
    },
}

#[derive(Serialize, Deserialize)]
enum Reply {
    Ready {
        version: String,
    },
    Row {
        row: Box<EpisodeRow>,
        version: String,
    },
    /// What stops the batch, as [`BatchError`] would say it; `bad_input` keeps its kind.
    Failed {
        message: String,
        bad_input: bool,
    },
}

fn failed(e: &BatchError) -> Reply {
    use crosswalk_base::error::Classify;
    Reply::Failed { message: e.to_string(), bad_input: e.kind() == crosswalk_base::error::Kind::BadInput }
}

/// What a worker holds after its hello.
struct Served {
    config: Config,
    /// The config SUMO is launched with (pinned).
    sim_config: crosswalk_decision::config::SimConfig,
    prompts: PromptSet,
    net_dir: PathBuf,
    memory: Option<Box<dyn crosswalk_memory::Retriever>>,
    sessions_dir: Option<PathBuf>,
    worker: Worker,
}

/// The worker's side: a hello, then jobs, until stdin closes. Returns the exit code.
pub fn serve() -> i32 {
    let mut served: Option<Served> = None;
    pipe::serve("crosswalk episode worker", |req: Result<Request, serde_json::Error>| match req {
        Ok(req) => handle(&mut served, req),
        Err(e) => Reply::Failed { message: format!("episode worker: unreadable request: {e}"), bad_input: false },
    })
}

fn handle(served: &mut Option<Served>, req: Request) -> Reply {
    match req {
        Request::Hello { mut config, prompts_dir, layout, net_dir, ego_edge, route_files, memory, sessions_dir, pin } => {
            config.sumo.backend = Backend::Libsumo;
            let mut sim_config = config.sim();
            sim_config.sumo.pin_core = pin;
            sim_config.ego_edge = ego_edge;
            sim_config.route_files = route_files;
            let prompts = match PromptSet::load_layout(&prompts_dir, &layout) {
                Ok(p) => p,
                Err(e) => return Reply::Failed { message: e.to_string(), bad_input: true },
            };
            let memory = match memory.as_deref().map(|m| crosswalk_memory::open_retriever_copy(m, &config.memory)).transpose() {
                Ok(m) => m,
                Err(e) => return Reply::Failed { message: e.to_string(), bad_input: true },
            };
            let sim = match LibsumoSim::launch(&sim_config, &net_dir) {
                Ok(s) => s,
                Err(e) => return failed(&BatchError::Sim(e)),
            };
            let version = sim.version();
            let worker = Worker { index: 0, sim: Some(Box::new(sim)), policies: Vec::new(), remote: None };
            *served = Some(Served { config: *config, sim_config, prompts, net_dir, memory, sessions_dir, worker });
            Reply::Ready { version }
        }
        Request::Job { index, scenario, policy, seed } => {
            let Some(s) = served.as_mut() else {
                return Reply::Failed { message: "episode worker: a job before the hello".into(), bad_input: false };
            };
            let spec = BatchSpec {
                scenarios: &[],
                policies: &[],
                seeds: &[],
                sessions_dir: s.sessions_dir.clone(),
                concurrency: 1,
                memory: s.memory.as_deref(),
                shard: crate::shard::Shard::WHOLE,
                first_index: 0,
                processes: None,
            };
            let (config, sim_config, net_dir) = (&s.config, &s.sim_config, &s.net_dir);
            let launch = |_: usize| LibsumoSim::launch(sim_config, net_dir).map(|s| Box::new(s) as Box<dyn Simulator>);
            let make_policy = |p: &str| crosswalk_decision::policy::from_spec(p, None);
            let shared = Shared { config, prompts: &s.prompts, spec: &spec, launch: &launch, make_policy: &make_policy };
            let job = Job { index, scenario: &scenario, policy: &policy, seed };
            match run_job(&job, shared, &mut s.worker) {
                Ok((row, version)) => Reply::Row { row: Box::new(row), version },
                Err(e) => failed(&e),
            }
        }
    }
}

/// The batch's side: one worker process and its pipes.
pub struct EpisodeWorker {
    pipe: Pipe,
    /// How long a job may take before its SUMO is taken as hung.
    job_patience: Duration,
}

/// A job may take this many `[sumo] io_timeout`s (5 minutes by default) before the worker is
/// taken as hung, killed, and its episode reported as an error; an episode of a rule
/// policy takes well under a second.
const JOB_PATIENCE: u32 = 30;

/// How a job sent to a worker ended.
pub enum Sent {
    Row(EpisodeRow, String),
    /// The worker died (or broke the protocol) during the job: the row says so, and the
    /// worker is not to be used again.
    Died(EpisodeRow),
}

impl EpisodeWorker {
    /// Start worker `worker` of the batch and set it up (SUMO launched, bank opened).
    pub(super) fn launch(shared: &Shared, p: &Processes, worker: usize) -> Result<EpisodeWorker, BatchError> {
        let config = shared.config;
        let sumo = &config.sumo;
        let pin = if p.spread && sumo.pin_core.is_none() {
            let cores = crosswalk_base::process::allowed_cores();
            (!cores.is_empty()).then(|| cores[(p.first_worker + worker) % cores.len()])
        } else {
            sumo.pin_core
        }
        .filter(|_| sumo.pin_same_core);
        let pipe = Pipe::spawn(EPISODE_WORKER_ARG, "episode worker", pin).map_err(|e| BatchError::Fatal(e.to_string()))?;
        let io = Duration::from_secs_f64(config.sumo.io_timeout.max(0.1));
        let mut w = EpisodeWorker { pipe, job_patience: io * JOB_PATIENCE };
        let hello = RequestOut::Hello {
            config,
            pin,
            prompts_dir: &shared.prompts.dir,
            layout: &shared.prompts.layout_name,
            net_dir: &p.net_dir,
            ego_edge: p.ego_edge.as_deref(),
            route_files: &p.route_files,
            memory: p.memory.as_deref(),
            sessions_dir: shared.spec.sessions_dir.as_deref(),
        };
        // The hello builds the network, loads SUMO and opens (or copies) the bank.
        let patience = Duration::from_secs_f64(config.sumo.connect_timeout.max(0.1)) + io * 3;
        match w.pipe.call(&hello, patience) {
            Ok(Reply::Ready { .. }) => Ok(w),
            Ok(Reply::Failed { message, bad_input }) => Err(BatchError::Worker { message, bad_input }),
            Ok(_) => Err(BatchError::Fatal(format!("episode worker {}: an unexpected reply to its hello", w.pid()))),
            Err(why) => Err(BatchError::Fatal(format!("episode worker {} did not start: {why}", w.pid()))),
        }
    }

    pub fn pid(&self) -> u32 {
        self.pipe.pid()
    }

    /// Run one job in the worker.
    pub(super) fn run(&mut self, job: &Job, sessions_dir: Option<&Path>) -> Result<Sent, BatchError> {
        let req = RequestOut::Job { index: job.index, scenario: job.scenario, policy: job.policy, seed: job.seed };
        match self.pipe.call(&req, self.job_patience) {
            Ok(Reply::Row { row, version }) => Ok(Sent::Row(*row, version)),
            Ok(Reply::Failed { message, bad_input }) => Err(BatchError::Worker { message, bad_input }),
            Ok(Reply::Ready { .. }) => Err(BatchError::Fatal(format!("episode worker {}: an unexpected reply to a job", self.pid()))),
            Err(why) => {
                self.pipe.kill();
                let name = super::session_name(job);
                let session = sessions_dir.filter(|d| d.join(&name).is_file()).map(|_| format!("sessions/{name}"));
                Ok(Sent::Died(EpisodeRow {
                    index: job.index,
                    scenario: job.scenario.name.clone(),
                    policy: job.policy.to_string(),
                    seed: job.seed,
                    outcome: Outcome::Error { message: format!("the episode's SUMO worker process {} {why}", self.pid()) },
                    metrics: None,
                    stats: PolicyStats::default(),
                    session,
                }))
            }
        }
    }
}
