//! A tmux server of its own for tests that drive the real binary in a real terminal;
//! killed when dropped.

#![allow(dead_code)]

use std::process::Command;
use std::time::{Duration, Instant};

pub struct Tmux {
    pub socket: String,
}

impl Tmux {
    pub fn new(name: &str) -> Tmux {
        Tmux { socket: format!("crosswalk-{name}-{}", std::process::id()) }
    }
    pub fn cmd(&self, args: &[&str]) -> String {
        let o = Command::new("tmux").arg("-L").arg(&self.socket).args(args).output().expect("tmux runs (scripts/setup installs it)");
        String::from_utf8_lossy(&o.stdout).to_string()
    }
    pub fn start(&self, name: &str, command: &str) {
        self.start_sized(name, command, 120, 36);
    }
    pub fn start_sized(&self, name: &str, command: &str, width: u16, height: u16) {
        self.cmd(&["new-session", "-d", "-s", name, "-x", &width.to_string(), "-y", &height.to_string(), command]);
    }
    pub fn screen(&self, name: &str) -> String {
        self.cmd(&["capture-pane", "-p", "-t", name])
    }
    pub fn keys(&self, name: &str, k: &str) {
        self.cmd(&["send-keys", "-t", name, k]);
    }
    pub fn pid(&self, name: &str) -> i32 {
        self.cmd(&["list-panes", "-t", name, "-F", "#{pane_pid}"]).trim().parse().expect("pane pid")
    }
    /// Wait (bounded) until the screen satisfies `ok`.
    pub fn wait(&self, name: &str, what: &str, ok: impl Fn(&str) -> bool) -> String {
        let deadline = Instant::now() + Duration::from_secs(60);
        loop {
            let s = self.screen(name);
            if ok(&s) {
                return s;
            }
            assert!(Instant::now() < deadline, "timed out waiting for {what}; screen:\n{s}");
            std::thread::sleep(Duration::from_millis(100));
        }
    }
    /// Wait (bounded) until the session `name` has ended (its program quit).
    pub fn gone(&self, name: &str) {
        let deadline = Instant::now() + Duration::from_secs(30);
        while self.cmd(&["list-sessions"]).contains(name) && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(100));
        }
    }
}

impl Drop for Tmux {
    fn drop(&mut self) {
        let _ = Command::new("tmux").arg("-L").arg(&self.socket).arg("kill-server").output();
    }
}

/// The shell command a test's pane runs: `crosswalk curate ARGS` in `dir`, with the bank
/// in `dir/bank`, the sessions in `dir/sessions` and stderr in `dir/stderr`.
pub fn curate_command(dir: &std::path::Path, args: &str) -> String {
    format!(
        "cd {} && exec env CROSSWALK_HOME={} {} curate {args} --bank {} --out-dir {} 2>{}",
        dir.display(),
        env!("CARGO_MANIFEST_DIR"),
        env!("CARGO_BIN_EXE_crosswalk"),
        dir.join("bank").display(),
        dir.join("sessions").display(),
        dir.join("stderr").display()
    )
}
