//! The process guard shared by every server the program starts (SUMO, the local LLM
//! server): spawn on a free port, log to a file, optional core pinning, and kill exactly
//! that process on drop — also on error and panic (unwinding runs Drop). If this process
//! dies without unwinding (SIGKILL), the child gets SIGKILL from PR_SET_PDEATHSIG.

use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::net::{Ipv4Addr, TcpListener};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, ChildStdout, Command, ExitStatus, Stdio};

pub struct ProcessGuard {
    child: Child,
    pub name: String,
    pub log_path: PathBuf,
}

impl ProcessGuard {
    /// Spawn `cmd` with stdout and stderr appended to `log_path`. `pin` puts the child on
    /// one core.
    pub fn spawn(mut cmd: Command, name: &str, log_path: &Path, pin: Option<usize>) -> std::io::Result<ProcessGuard> {
        let log = File::create(log_path)?;
        cmd.stdin(Stdio::null()).stdout(log.try_clone()?).stderr(log);
        Self::start(cmd, name, log_path, pin)
    }

    /// Spawn `cmd` talking over its stdin and stdout (returned), stderr appended to
    /// `log_path`.
    pub fn spawn_piped(
        mut cmd: Command,
        name: &str,
        log_path: &Path,
        pin: Option<usize>,
    ) -> std::io::Result<(ProcessGuard, ChildStdin, ChildStdout)> {
        cmd.stdin(Stdio::piped()).stdout(Stdio::piped()).stderr(File::create(log_path)?);
        let mut guard = Self::start(cmd, name, log_path, pin)?;
        let (Some(stdin), Some(stdout)) = (guard.child.stdin.take(), guard.child.stdout.take()) else {
            return Err(std::io::Error::other("the child's pipes were not set up"));
        };
        Ok((guard, stdin, stdout))
    }

    fn start(mut cmd: Command, name: &str, log_path: &Path, pin: Option<usize>) -> std::io::Result<ProcessGuard> {
        // SAFETY: only async-signal-safe libc calls between fork and exec.
        unsafe {
            cmd.pre_exec(move || {
                libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL);
                if let Some(core) = pin {
                    let mut set: libc::cpu_set_t = std::mem::zeroed();
                    libc::CPU_SET(core, &mut set);
                    libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set);
                }
                Ok(())
            });
        }
        let child = cmd.spawn()?;
        Ok(ProcessGuard { child, name: name.into(), log_path: log_path.into() })
    }

    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// The exit status if the process has ended.
    pub fn exited(&mut self) -> Option<ExitStatus> {
        self.child.try_wait().ok().flatten()
    }

    /// The last `max_bytes` of the process log, for error messages.
    pub fn log_tail(&self, max_bytes: u64) -> String {
        log_tail(&self.log_path, max_bytes)
    }

    /// Wait up to `patience` for the process to end by itself; whether it did.
    pub fn wait_for(&mut self, patience: std::time::Duration) -> bool {
        let deadline = std::time::Instant::now() + patience;
        while self.exited().is_none() {
            if std::time::Instant::now() >= deadline {
                return false;
            }
            std::thread::sleep(std::time::Duration::from_millis(2));
        }
        true
    }

    pub fn kill(&mut self) {
        if self.exited().is_none() {
            let _ = self.child.kill();
        }
        let _ = self.child.wait();
    }
}

impl Drop for ProcessGuard {
    fn drop(&mut self) {
        self.kill();
    }
}

pub fn log_tail(path: &Path, max_bytes: u64) -> String {
    let Ok(mut f) = File::open(path) else { return String::new() };
    let len = f.metadata().map(|m| m.len()).unwrap_or(0);
    let _ = f.seek(SeekFrom::Start(len.saturating_sub(max_bytes)));
    let mut s = String::new();
    let _ = f.read_to_string(&mut s);
    s.trim().to_string()
}

/// A port on 127.0.0.1 that was free a moment ago.
pub fn free_port() -> std::io::Result<u16> {
    Ok(TcpListener::bind((Ipv4Addr::LOCALHOST, 0))?.local_addr()?.port())
}

/// Whether something already listens on (or holds) the port on 127.0.0.1.
pub fn port_in_use(port: u16) -> bool {
    TcpListener::bind((Ipv4Addr::LOCALHOST, port)).is_err()
}

/// The core the calling thread runs on.
pub fn current_core() -> Option<usize> {
    // SAFETY: sched_getcpu has no preconditions.
    let c = unsafe { libc::sched_getcpu() };
    (c >= 0).then_some(c as usize)
}

/// The cores this process may run on (what a cluster engine's CPU binding left it),
/// in order.
pub fn allowed_cores() -> Vec<usize> {
    // SAFETY: a zeroed cpu_set_t is a valid empty set, filled in by the kernel.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        if libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set) != 0 {
            return Vec::new();
        }
        (0..libc::CPU_SETSIZE as usize).filter(|&c| libc::CPU_ISSET(c, &set)).collect()
    }
}

/// Pin the calling thread to one core.
pub fn pin_current_thread(core: usize) -> bool {
    // SAFETY: a zeroed cpu_set_t is a valid empty set.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(core, &mut set);
        libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) == 0
    }
}

/// Let the calling thread run on every core again.
pub fn unpin_current_thread() -> bool {
    // SAFETY: as above; the set holds every core this machine has.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        let n = libc::sysconf(libc::_SC_NPROCESSORS_ONLN).max(1) as usize;
        for core in 0..n {
            libc::CPU_SET(core, &mut set);
        }
        libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) == 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn guard_kills_its_child_on_drop() {
        let dir = tempfile::tempdir().unwrap();
        let mut cmd = Command::new("sleep");
        cmd.arg("30");
        let g = ProcessGuard::spawn(cmd, "sleep", &dir.path().join("log"), None).unwrap();
        let pid = g.pid();
        assert!(Path::new(&format!("/proc/{pid}")).exists());
        drop(g);
        // Reaped by wait(): the pid is gone (or reused by something that is not our sleep).
        let stat = std::fs::read_to_string(format!("/proc/{pid}/cmdline")).unwrap_or_default();
        assert!(!stat.starts_with("sleep"), "{stat}");
    }

    #[test]
    fn ports() {
        let p = free_port().unwrap();
        assert!(!port_in_use(p));
        let _l = TcpListener::bind((Ipv4Addr::LOCALHOST, p)).unwrap();
        assert!(port_in_use(p));
    }
}
