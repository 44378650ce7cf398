//! SUMO's library in a worker process. libsumo holds one simulation per process, so
//! episodes that run at once (`-j`, shards on one node) each get a child process: the
//! crosswalk binary run as `crosswalk __sim-worker`, holding one [`LibsumoSim`] and
//! answering the [`Simulator`] calls that come over its stdin, on its stdout. A crash
//! inside SUMO ends that worker only: the parent sees the pipe close and reports the
//! episode's simulator as lost (the batch starts a fresh worker and goes on).
//!
//! The pipes, their wire and the worker's log are [`crate::pipe`]'s.

use crate::config::SimConfig;
use crate::libsumo::LibsumoSim;
use crate::pipe::{self, Pipe};
use crate::scenario::VehicleSpawn;
use crate::simulator::{EpisodeStart, SimError, Simulator, StepReport};
use crosswalk_base::process::{current_core, pin_current_thread};
use crosswalk_base::world::{Ego, Parked, Pedestrian, Road};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// The first argument that makes the crosswalk binary a worker (`main` checks it first).
pub const WORKER_ARG: &str = "__sim-worker";

/// A request, as the parent writes it (borrowing) ...
#[derive(Serialize)]
enum RequestOut<'a> {
    Launch { config: &'a SimConfig, net_dir: &'a Path },
    Start { seed: u64, ego: &'a Ego, ego_lane: i32, pedestrians: &'a [Pedestrian], traffic: &'a [VehicleSpawn], parked: &'a [Parked] },
    Step { ego: &'a Ego, pedestrians: &'a [Pedestrian] },
}

/// ... and as the worker reads it.
#[derive(Deserialize)]
enum Request {
    Launch { config: Box<SimConfig>, net_dir: PathBuf },
    Start { seed: u64, ego: Ego, ego_lane: i32, pedestrians: Vec<Pedestrian>, traffic: Vec<VehicleSpawn>, parked: Vec<Parked> },
    Step { ego: Ego, pedestrians: Vec<Pedestrian> },
}

#[derive(Serialize, Deserialize)]
enum Reply {
    Launched { road: Road, version: String, pid: u32 },
    Started,
    Stepped(StepReport),
    Failed(WireError),
}

/// A [`SimError`] as it crosses the pipe.
#[derive(Serialize, Deserialize)]
enum WireError {
    NotFound { binary: String },
    Netconvert { context: String, message: String },
    Command { context: String, message: String },
    Protocol { context: String, message: String },
    Other(String),
}

impl From<SimError> for WireError {
    fn from(e: SimError) -> WireError {
        match e {
            SimError::NotFound { binary } => WireError::NotFound { binary },
            SimError::Netconvert { context, message } => WireError::Netconvert { context, message },
            SimError::Command { context, message } => WireError::Command { context, message },
            SimError::Protocol { context, message } => WireError::Protocol { context, message },
            other => WireError::Other(other.to_string()),
        }
    }
}

impl From<WireError> for SimError {
    fn from(e: WireError) -> SimError {
        match e {
            WireError::NotFound { binary } => SimError::NotFound { binary },
            WireError::Netconvert { context, message } => SimError::Netconvert { context, message },
            WireError::Command { context, message } => SimError::Command { context, message },
            WireError::Protocol { context, message } => SimError::Protocol { context, message },
            WireError::Other(m) => SimError::Io(m),
        }
    }
}

/// The worker's side: answer requests on stdin until it closes. Returns the process's
/// exit code.
pub fn serve() -> i32 {
    let mut sim: Option<LibsumoSim> = None;
    pipe::serve("crosswalk SUMO worker", |req: Result<Request, serde_json::Error>| match req {
        Ok(req) => handle(&mut sim, req),
        Err(e) => Reply::Failed(WireError::Protocol { context: "worker request".into(), message: e.to_string() }),
    })
}

fn handle(sim: &mut Option<LibsumoSim>, req: Request) -> Reply {
    let failed = |e: SimError| Reply::Failed(e.into());
    match (req, sim.as_mut()) {
        (Request::Launch { config, net_dir }, None) => match LibsumoSim::launch(&config, &net_dir) {
            Ok(s) => {
                let reply = Reply::Launched { road: s.road().clone(), version: s.version(), pid: std::process::id() };
                *sim = Some(s);
                reply
            }
            Err(e) => failed(e),
        },
        (Request::Launch { .. }, Some(_)) => failed(SimError::Io("this SUMO worker has launched its simulation already".into())),
        (_, None) => failed(SimError::Io("the SUMO worker was asked to run before it launched".into())),
        (Request::Start { seed, ego, ego_lane, pedestrians, traffic, parked }, Some(s)) => {
            let start = EpisodeStart { seed, ego: &ego, ego_lane, pedestrians: &pedestrians, traffic: &traffic, parked: &parked };
            s.start_episode(&start).map_or_else(failed, |()| Reply::Started)
        }
        (Request::Step { ego, pedestrians }, Some(s)) => s.step(&ego, &pedestrians).map_or_else(failed, Reply::Stepped),
    }
}

/// The parent's side: a [`Simulator`] whose SUMO runs in a worker process.
pub struct WorkerSim {
    pipe: Pipe,
    road: Road,
    version: String,
    pinned_core: Option<usize>,
    io_timeout: Duration,
}

impl WorkerSim {
    /// Start a worker and launch SUMO's library in it. With pinning on (`[sumo]
    /// pin_same_core`), the worker and the calling thread share one core (`pin_core`, else
    /// the one this thread is on): a request and its reply then cost a few µs.
    pub fn launch(config: &SimConfig, net_dir: &Path) -> Result<WorkerSim, SimError> {
        crate::libsumo::available()?;
        let cfg = &config.sumo;
        let pin = cfg.pin_same_core.then(|| cfg.pin_core.or_else(current_core)).flatten();
        if let Some(core) = pin {
            pin_current_thread(core);
        }
        let mut config = config.clone();
        config.sumo.pin_core = pin;
        config.sumo.pin_same_core = pin.is_some();
        let pipe = Pipe::spawn(WORKER_ARG, "SUMO worker", pin).map_err(|e| SimError::Io(e.to_string()))?;
        let io_timeout = Duration::from_secs_f64(cfg.io_timeout.max(0.1));
        let mut sim = WorkerSim { pipe, road: Road::of_lanes("", 0.0, vec![]), version: String::new(), pinned_core: pin, io_timeout };
        // The launch builds the network (netconvert) and loads it: give it the connect
        // timeout on top.
        let patience = Duration::from_secs_f64(cfg.connect_timeout.max(0.1)) + io_timeout;
        match sim.call_within(&RequestOut::Launch { config: &config, net_dir }, "launch", patience)? {
            Reply::Launched { road, version, .. } => {
                sim.road = road;
                sim.version = version;
                Ok(sim)
            }
            _ => Err(sim.protocol("launch", "an unexpected reply")),
        }
    }

    pub fn pid(&self) -> u32 {
        self.pipe.pid()
    }

    fn protocol(&self, context: &str, message: &str) -> SimError {
        SimError::Protocol { context: format!("{context} (SUMO worker {})", self.pid()), message: message.into() }
    }

    fn call(&mut self, req: &RequestOut, context: &str) -> Result<Reply, SimError> {
        self.call_within(req, context, self.io_timeout)
    }

    fn call_within(&mut self, req: &RequestOut, context: &str, patience: Duration) -> Result<Reply, SimError> {
        match self.pipe.call::<Reply>(req, patience) {
            Ok(Reply::Failed(e)) => Err(e.into()),
            Ok(reply) => Ok(reply),
            Err(gone) => Err(SimError::Disconnected {
                context: context.into(),
                message: format!("the SUMO worker process {} {}", self.pid(), gone.what),
                log: gone.log.display().to_string(),
                tail: gone.tail,
            }),
        }
    }
}

impl Simulator for WorkerSim {
    fn road(&self) -> &Road {
        &self.road
    }

    fn describe(&self) -> String {
        let pid = self.pid();
        match self.pinned_core {
            Some(core) => format!("{}, in worker process {pid} on core {core} with the client", self.version),
            None => format!("{}, in worker process {pid}, unpinned", self.version),
        }
    }

    fn version(&self) -> String {
        self.version.clone()
    }

    fn start_episode(&mut self, s: &EpisodeStart) -> Result<(), SimError> {
        let req = RequestOut::Start {
            seed: s.seed,
            ego: s.ego,
            ego_lane: s.ego_lane,
            pedestrians: s.pedestrians,
            traffic: s.traffic,
            parked: s.parked,
        };
        match self.call(&req, "episode start")? {
            Reply::Started => Ok(()),
            _ => Err(self.protocol("episode start", "an unexpected reply")),
        }
    }

    fn step(&mut self, ego: &Ego, pedestrians: &[Pedestrian]) -> Result<StepReport, SimError> {
        match self.call(&RequestOut::Step { ego, pedestrians }, "step")? {
            Reply::Stepped(report) => Ok(report),
            _ => Err(self.protocol("step", "an unexpected reply")),
        }
    }
}
