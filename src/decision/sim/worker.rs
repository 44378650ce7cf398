//! SUMO's library in a worker process. libsumo holds one simulation per process, so
//! episodes that run at once (`-j`, shards on one node) each get a child process: the
//! crosswalk binary run as `crosswalk __sim-worker`, holding one [`LibsumoSim`] and
//! answering the [`Simulator`] calls that come over its stdin, on its stdout. A crash
//! inside SUMO ends that worker only: the parent sees the pipe close and reports the
//! episode's simulator as lost (the batch starts a fresh worker and goes on).
//!
//! The wire: each message is a little-endian u32 length and that many bytes of JSON, one
//! request and one reply at a time. The worker's stderr (SUMO's messages) goes to a log
//! file whose tail comes with the error when the worker dies.

use super::{EpisodeStart, LibsumoSim, SimError, Simulator, StepReport};
use crate::config::Config;
use crate::process::{current_core, log_tail, pin_current_thread, ProcessGuard};
use crate::scenario::VehicleSpawn;
use crate::world::{Ego, Parked, Pedestrian, Road};
use serde::{Deserialize, Serialize};
use std::io::{BufReader, BufWriter, Read, Write};
use std::os::fd::{AsRawFd, FromRawFd};
use std::path::{Path, PathBuf};
use std::process::{ChildStdin, ChildStdout, Command};
use std::time::Duration;

/// The first argument that makes the crosswalk binary a worker (`main` checks it first).
pub const WORKER_ARG: &str = "__sim-worker";

/// The program run as a worker: `CROSSWALK_WORKER` if set, else this executable when it
/// is the crosswalk binary, else (a test harness or another program on the library) the
/// crosswalk binary cargo builds beside it (`target/PROFILE/crosswalk`, next to `deps/`).
pub fn worker_program() -> Result<PathBuf, SimError> {
    if let Some(p) = std::env::var_os("CROSSWALK_WORKER") {
        return Ok(PathBuf::from(p));
    }
    let exe = std::env::current_exe().map_err(|e| SimError::Io(format!("cannot find this program to start a SUMO worker: {e}")))?;
    if exe.file_stem().is_some_and(|s| s == "crosswalk") {
        return Ok(exe);
    }
    let dir = exe.parent();
    let beside = [dir.map(|d| d.join("crosswalk")), dir.and_then(Path::parent).map(|d| d.join("crosswalk"))];
    beside.into_iter().flatten().find(|p| p.is_file()).ok_or_else(|| {
        SimError::Io(format!(
            "SUMO worker processes run the crosswalk binary, and {} is not it: set CROSSWALK_WORKER to the crosswalk binary, or use --sim traci",
            exe.display()
        ))
    })
}

/// A request, as the parent writes it (borrowing) ...
#[derive(Serialize)]
enum RequestOut<'a> {
    Launch { config: &'a Config, net_dir: &'a Path },
    Start { seed: u64, ego: &'a Ego, ego_lane: i32, pedestrians: &'a [Pedestrian], traffic: &'a [VehicleSpawn], parked: &'a [Parked] },
    Step { ego: &'a Ego, pedestrians: &'a [Pedestrian] },
}

/// ... and as the worker reads it.
#[derive(Deserialize)]
enum Request {
    Launch { config: Box<Config>, net_dir: PathBuf },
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

/// Write one message: its length, then its JSON.
pub fn write_frame(w: &mut impl Write, buf: &mut Vec<u8>, msg: &impl Serialize) -> std::io::Result<()> {
    buf.clear();
    buf.extend_from_slice(&[0; 4]);
    serde_json::to_writer(&mut *buf, msg).map_err(std::io::Error::other)?;
    let len = (buf.len() - 4) as u32;
    buf[..4].copy_from_slice(&len.to_le_bytes());
    w.write_all(buf)?;
    w.flush()
}

/// One frame into `buf`; Ok(false) at a clean end of input (no byte of a next frame).
pub fn read_frame(r: &mut impl Read, buf: &mut Vec<u8>) -> std::io::Result<bool> {
    let mut len = [0u8; 4];
    match r.read_exact(&mut len[..1]) {
        Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => return Ok(false),
        other => other?,
    }
    r.read_exact(&mut len[1..])?;
    buf.resize(u32::from_le_bytes(len) as usize, 0);
    r.read_exact(buf)?;
    Ok(true)
}

/// A worker's reply channel: a copy of its stdout, with stdout itself sent where stderr
/// goes (the worker's log), since SUMO writes its own messages to stdout.
pub fn protocol_output() -> std::io::Result<std::fs::File> {
    // SAFETY: plain descriptor calls on this process's own stdout and stderr; `fd` is a
    // fresh descriptor owned by nothing else.
    unsafe {
        // Close-on-exec: netconvert, started in the worker, must not hold the replies open.
        let fd = libc::fcntl(1, libc::F_DUPFD_CLOEXEC, 3);
        if fd < 0 || libc::dup2(2, 1) < 0 {
            return Err(std::io::Error::last_os_error());
        }
        Ok(std::fs::File::from_raw_fd(fd))
    }
}

/// The worker's side: answer requests on stdin until it closes. Returns the process's
/// exit code.
pub fn serve() -> i32 {
    let proto = match protocol_output() {
        Ok(f) => f,
        Err(e) => {
            eprintln!("crosswalk SUMO worker: cannot set up its output: {e}");
            return 1;
        }
    };
    let (mut input, mut output) = (std::io::stdin().lock(), BufWriter::new(proto));
    let (mut inbuf, mut outbuf) = (Vec::new(), Vec::new());
    let mut sim: Option<LibsumoSim> = None;
    loop {
        match read_frame(&mut input, &mut inbuf) {
            Ok(true) => {}
            Ok(false) => return 0,
            Err(e) => {
                eprintln!("crosswalk SUMO worker: cannot read a request: {e}");
                return 1;
            }
        }
        let reply = match serde_json::from_slice::<Request>(&inbuf) {
            Err(e) => Reply::Failed(WireError::Protocol { context: "worker request".into(), message: e.to_string() }),
            Ok(req) => handle(&mut sim, req),
        };
        if let Err(e) = write_frame(&mut output, &mut outbuf, &reply) {
            eprintln!("crosswalk SUMO worker: cannot write a reply: {e}");
            return 1;
        }
    }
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
    guard: ProcessGuard,
    /// None once dropped (closing it tells the worker to end).
    tx: Option<BufWriter<ChildStdin>>,
    rx: BufReader<ChildStdout>,
    road: Road,
    version: String,
    pinned_core: Option<usize>,
    io_timeout: Duration,
    _dir: tempfile::TempDir,
    buf: Vec<u8>,
}

impl WorkerSim {
    /// Start a worker and launch SUMO's library in it. With pinning on (`[sumo]
    /// pin_same_core`), the worker and the calling thread share one core (`pin_core`, else
    /// the one this thread is on): a request and its reply then cost a few µs.
    pub fn launch(config: &Config, net_dir: &Path) -> Result<WorkerSim, SimError> {
        super::libsumo::available()?;
        let program = worker_program()?;
        let dir = tempfile::Builder::new()
            .prefix("crosswalk-worker-")
            .tempdir()
            .map_err(|e| SimError::Io(format!("cannot create a work folder for the SUMO worker: {e}")))?;
        let cfg = &config.sumo;
        let pin = cfg.pin_same_core.then(|| cfg.pin_core.or_else(current_core)).flatten();
        if let Some(core) = pin {
            pin_current_thread(core);
        }
        let mut config = config.clone();
        config.sumo.pin_core = pin;
        config.sumo.pin_same_core = pin.is_some();
        let log = dir.path().join("worker.log");
        let mut cmd = Command::new(&program);
        // Its temporary files go in this folder, gone with it even if the worker is killed.
        cmd.arg(WORKER_ARG).env("TMPDIR", dir.path());
        let (guard, stdin, stdout) = ProcessGuard::spawn_piped(cmd, "crosswalk SUMO worker", &log, pin)
            .map_err(|e| SimError::Io(format!("cannot start the SUMO worker {}: {e}", program.display())))?;
        let mut sim = WorkerSim {
            guard,
            tx: Some(BufWriter::new(stdin)),
            rx: BufReader::new(stdout),
            road: Road { edge: String::new(), length: 0.0, lanes: vec![] },
            version: String::new(),
            pinned_core: pin,
            // The launch builds the network (netconvert) and loads it: give it the
            // connect timeout on top.
            io_timeout: Duration::from_secs_f64(cfg.io_timeout.max(0.1)),
            _dir: dir,
            buf: Vec::new(),
        };
        let patience = Duration::from_secs_f64(cfg.connect_timeout.max(0.1)) + sim.io_timeout;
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
        self.guard.pid()
    }

    fn protocol(&self, context: &str, message: &str) -> SimError {
        SimError::Protocol { context: format!("{context} (SUMO worker {})", self.guard.pid()), message: message.into() }
    }

    /// The worker has gone (or stopped answering): what it left in its log, and how it ended.
    fn lost(&mut self, context: &str, what: String) -> SimError {
        std::thread::sleep(Duration::from_millis(20));
        let status = self.guard.exited().map(|s| format!(" ({s})")).unwrap_or_default();
        let log = self.guard.log_path.display().to_string();
        SimError::Disconnected {
            context: context.into(),
            message: format!("the SUMO worker process {} {what}{status}", self.guard.pid()),
            tail: log_tail(&self.guard.log_path, 2000),
            log,
        }
    }

    fn call(&mut self, req: &RequestOut, context: &str) -> Result<Reply, SimError> {
        self.call_within(req, context, self.io_timeout)
    }

    fn call_within(&mut self, req: &RequestOut, context: &str, patience: Duration) -> Result<Reply, SimError> {
        let sent = match self.tx.as_mut() {
            Some(tx) => write_frame(tx, &mut self.buf, req),
            None => Err(std::io::Error::other("its input is closed")),
        };
        if let Err(e) = sent {
            return Err(self.lost(context, format!("did not take the request: {e}")));
        }
        if self.rx.buffer().is_empty() && !readable(&self.rx, patience) {
            self.guard.kill();
            return Err(self.lost(context, format!("did not answer within {:.1} s and was stopped", patience.as_secs_f64())));
        }
        match read_frame(&mut self.rx, &mut self.buf) {
            Ok(true) => {}
            Ok(false) => return Err(self.lost(context, "ended".into())),
            Err(e) => return Err(self.lost(context, format!("broke off its reply: {e}"))),
        }
        match serde_json::from_slice::<Reply>(&self.buf) {
            Ok(Reply::Failed(e)) => Err(e.into()),
            Ok(reply) => Ok(reply),
            Err(e) => Err(self.protocol(context, &format!("unreadable reply: {e}"))),
        }
    }
}

/// Whether the pipe has something to read (or has closed) within `patience`.
pub fn readable(rx: &BufReader<ChildStdout>, patience: Duration) -> bool {
    let mut fd = libc::pollfd { fd: rx.get_ref().as_raw_fd(), events: libc::POLLIN, revents: 0 };
    let ms = patience.as_millis().min(i32::MAX as u128) as i32;
    loop {
        // SAFETY: one valid pollfd for the call.
        let n = unsafe { libc::poll(&mut fd, 1, ms) };
        if n >= 0 {
            return n > 0;
        }
        if std::io::Error::last_os_error().kind() != std::io::ErrorKind::Interrupted {
            return true; // let the read report it
        }
    }
}

/// Closing its input ends a worker: it closes SUMO and removes its files. One that does
/// not end within a second is killed.
impl Drop for WorkerSim {
    fn drop(&mut self) {
        self.tx.take();
        self.guard.wait_for(Duration::from_secs(1));
    }
}

impl Simulator for WorkerSim {
    fn road(&self) -> &Road {
        &self.road
    }

    fn describe(&self) -> String {
        let pid = self.guard.pid();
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
