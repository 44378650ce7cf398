//! A worker process on the other end of two pipes, as the libsumo backend's workers use it
//! (`crosswalk __sim-worker`, one simulator call a message; `crosswalk __episode-worker`,
//! one episode a message): the parent's [`Pipe`] and the worker's [`serve`] loop.
//!
//! The wire: each message is a little-endian u32 length and that many bytes of JSON, one
//! request and one reply at a time. The worker's stderr (SUMO's messages too) goes to a log
//! file in the worker's own temporary folder, whose tail comes with the error when the
//! worker dies.

use crosswalk_base::process::{log_tail, ProcessGuard};
use serde::de::DeserializeOwned;
use serde::Serialize;
use std::io::{BufReader, BufWriter, Read, Write};
use std::os::fd::{AsRawFd, FromRawFd};
use std::path::{Path, PathBuf};
use std::process::{ChildStdin, ChildStdout, Command};
use std::time::Duration;

/// Write one message: its length, then its JSON.
fn write_frame(w: &mut impl Write, buf: &mut Vec<u8>, msg: &impl Serialize) -> std::io::Result<()> {
    buf.clear();
    buf.extend_from_slice(&[0; 4]);
    serde_json::to_writer(&mut *buf, msg).map_err(std::io::Error::other)?;
    let len = (buf.len() - 4) as u32;
    buf[..4].copy_from_slice(&len.to_le_bytes());
    w.write_all(buf)?;
    w.flush()
}

/// One frame into `buf`; Ok(false) at a clean end of input (no byte of a next frame).
fn read_frame(r: &mut impl Read, buf: &mut Vec<u8>) -> std::io::Result<bool> {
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
fn protocol_output() -> std::io::Result<std::fs::File> {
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

/// The worker's side: read requests on stdin until it closes, answering each with
/// `handle` (given the request, or why it could not be read). `name` starts the worker's
/// own complaints in its log. Returns the process's exit code.
pub fn serve<Req: DeserializeOwned, Rep: Serialize>(name: &str, mut handle: impl FnMut(Result<Req, serde_json::Error>) -> Rep) -> i32 {
    let say = |m: String| {
        eprintln!("{name}: {m}");
        1
    };
    let proto = match protocol_output() {
        Ok(f) => f,
        Err(e) => return say(format!("cannot set up its output: {e}")),
    };
    let (mut input, mut output) = (std::io::stdin().lock(), BufWriter::new(proto));
    let (mut inbuf, mut outbuf) = (Vec::new(), Vec::new());
    loop {
        match read_frame(&mut input, &mut inbuf) {
            Ok(true) => {}
            Ok(false) => return 0,
            Err(e) => return say(format!("cannot read a request: {e}")),
        }
        let reply = handle(serde_json::from_slice::<Req>(&inbuf));
        if let Err(e) = write_frame(&mut output, &mut outbuf, &reply) {
            return say(format!("cannot write a reply: {e}"));
        }
    }
}

/// Why a worker process could not be started.
#[derive(Debug, thiserror::Error)]
pub enum SpawnError {
    #[error("cannot find this program to start a SUMO worker: {0}")]
    CurrentExe(std::io::Error),
    #[error("SUMO worker processes run the crosswalk binary, and {} is not it: set CROSSWALK_WORKER to the crosswalk binary, or use --sim traci", .0.display())]
    NotCrosswalk(PathBuf),
    #[error("cannot create a work folder for the {name}: {source}")]
    WorkFolder { name: String, source: std::io::Error },
    #[error("cannot start the {name} ({}): {source}", .program.display())]
    Start { name: String, program: PathBuf, source: std::io::Error },
}

/// The program run as a worker: `CROSSWALK_WORKER` if set, else this executable when it
/// is the crosswalk binary, else (a test harness or another program on the library) the
/// crosswalk binary cargo builds beside it (`target/PROFILE/crosswalk`, next to `deps/`).
pub fn worker_program() -> Result<PathBuf, SpawnError> {
    if let Some(p) = std::env::var_os("CROSSWALK_WORKER") {
        return Ok(PathBuf::from(p));
    }
    let exe = std::env::current_exe().map_err(SpawnError::CurrentExe)?;
    if exe.file_stem().is_some_and(|s| s == "crosswalk") {
        return Ok(exe);
    }
    let dir = exe.parent();
    let beside = [dir.map(|d| d.join("crosswalk")), dir.and_then(Path::parent).map(|d| d.join("crosswalk"))];
    beside.into_iter().flatten().find(|p| p.is_file()).ok_or(SpawnError::NotCrosswalk(exe))
}

/// How a worker failed to answer a request.
#[derive(Debug)]
pub struct Gone {
    /// What happened, with how the process ended when it has: `ended (signal: 9 (SIGKILL))`.
    pub what: String,
    pub log: PathBuf,
    /// The end of its log.
    pub tail: String,
}

impl std::fmt::Display for Gone {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        write!(f, "{}", self.what)?;
        if !self.tail.is_empty() {
            write!(f, "; its log ({}) ends: {}", self.log.display(), self.tail)?;
        }
        Ok(())
    }
}

/// The parent's side: a worker process, its pipes and its temporary folder (its log, and
/// the worker's own temporary files: TMPDIR points there, so they go with the folder even
/// when the worker is killed). Dropping it closes the worker's input, which ends it; one
/// that has not ended within a second is killed.
pub struct Pipe {
    guard: ProcessGuard,
    /// None once dropped.
    tx: Option<BufWriter<ChildStdin>>,
    rx: BufReader<ChildStdout>,
    buf: Vec<u8>,
    _dir: tempfile::TempDir,
}

impl Pipe {
    /// Start the crosswalk binary as the worker `arg` names (`name` in messages), on core
    /// `pin` if given.
    pub fn spawn(arg: &str, name: &str, pin: Option<usize>) -> Result<Pipe, SpawnError> {
        let program = worker_program()?;
        let dir = tempfile::Builder::new()
            .prefix("crosswalk-worker-")
            .tempdir()
            .map_err(|source| SpawnError::WorkFolder { name: name.into(), source })?;
        let log = dir.path().join("worker.log");
        let mut cmd = Command::new(&program);
        cmd.arg(arg).env("TMPDIR", dir.path());
        let (guard, stdin, stdout) = ProcessGuard::spawn_piped(cmd, name, &log, pin).map_err(|source| SpawnError::Start {
            name: name.into(),
            program: program.clone(),
            source,
        })?;
        Ok(Pipe { guard, tx: Some(BufWriter::new(stdin)), rx: BufReader::new(stdout), buf: Vec::new(), _dir: dir })
    }

    pub fn pid(&self) -> u32 {
        self.guard.pid()
    }

    pub fn kill(&mut self) {
        self.guard.kill();
    }

    /// Send `req` and read the reply, waiting at most `patience` for it (a worker that
    /// takes longer is killed). A reply that does not read as `Rep` counts as the worker
    /// gone: what it does next cannot be trusted.
    pub fn call<Rep: DeserializeOwned>(&mut self, req: &impl Serialize, patience: Duration) -> Result<Rep, Gone> {
        let sent = match self.tx.as_mut() {
            Some(tx) => write_frame(tx, &mut self.buf, req),
            None => Err(std::io::Error::other("its input is closed")),
        };
        if let Err(e) = sent {
            return Err(self.gone(format!("did not take the request: {e}")));
        }
        if self.rx.buffer().is_empty() && !readable(&self.rx, patience) {
            self.guard.kill();
            return Err(self.gone(format!("did not answer within {:.1} s and was stopped", patience.as_secs_f64())));
        }
        match read_frame(&mut self.rx, &mut self.buf) {
            Ok(true) => {}
            Ok(false) => return Err(self.gone("ended".into())),
            Err(e) => return Err(self.gone(format!("broke off its reply: {e}"))),
        }
        serde_json::from_slice::<Rep>(&self.buf).map_err(|e| self.gone(format!("sent an unreadable reply ({e})")))
    }

    /// What the worker left in its log, and how it ended if it has (given a moment to).
    fn gone(&mut self, what: String) -> Gone {
        std::thread::sleep(Duration::from_millis(20));
        let status = self.guard.exited().map(|s| format!(" ({s})")).unwrap_or_default();
        Gone { what: format!("{what}{status}"), log: self.guard.log_path.clone(), tail: log_tail(&self.guard.log_path, 2000) }
    }
}

/// Whether the pipe has something to read (or has closed) within `patience`.
fn readable(rx: &BufReader<ChildStdout>, patience: Duration) -> bool {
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

impl Drop for Pipe {
    fn drop(&mut self) {
        self.tx.take();
        self.guard.wait_for(Duration::from_secs(1));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_round_trip_and_a_cut_frame_is_an_error_not_an_end() {
        let (mut wire, mut buf) = (Vec::new(), Vec::new());
        write_frame(&mut wire, &mut buf, &("step", 1.5)).unwrap();
        write_frame(&mut wire, &mut buf, &vec![1, 2, 3]).unwrap();
        let mut r = wire.as_slice();
        assert!(read_frame(&mut r, &mut buf).unwrap());
        assert_eq!(serde_json::from_slice::<(String, f64)>(&buf).unwrap(), ("step".to_string(), 1.5));
        assert!(read_frame(&mut r, &mut buf).unwrap());
        assert_eq!(serde_json::from_slice::<Vec<i32>>(&buf).unwrap(), vec![1, 2, 3]);
        assert!(!read_frame(&mut r, &mut buf).unwrap(), "no byte left is a clean end");
        let first = 4 + u32::from_le_bytes(wire[..4].try_into().unwrap()) as usize;
        for cut in [1, 3, 5, first - 1] {
            let mut r = &wire[..cut];
            assert!(read_frame(&mut r, &mut buf).is_err(), "a frame cut after {cut} bytes");
        }
    }

    #[test]
    fn a_gone_worker_names_its_log_only_when_it_left_one() {
        let gone = Gone { what: "ended (signal: 9 (SIGKILL))".into(), log: "/tmp/w/worker.log".into(), tail: String::new() };
        assert_eq!(gone.to_string(), "ended (signal: 9 (SIGKILL))");
        let gone = Gone { tail: "Error: boom".into(), ..gone };
        assert_eq!(gone.to_string(), "ended (signal: 9 (SIGKILL)); its log (/tmp/w/worker.log) ends: Error: boom");
    }
}
