//! The real binary in a real terminal (tmux) on real SUMO: the four panes appear, three
//! `a` presses store three entries, SIGKILL loses none of them, and `u` after a restart
//! reverts the last one.

use crate::support;

use crosswalk_memory::{Bank, MemoryConfig};
use std::path::Path;
use std::time::{Duration, Instant};
use support::tmux::{curate_command, Tmux};

use support::bin::ROOT;

fn live_entries(dir: &Path) -> usize {
    Bank::open(dir, &MemoryConfig::default()).unwrap().live_len()
}

/// Needs SUMO and tmux; scripts/test runs it: ignored by a plain `cargo test`, run with
/// `cargo test -- --ignored needs_tmux::` or `scripts/test`.
mod needs_tmux {
    use super::*;

    #[test]
    #[ignore = "needs SUMO and tmux; scripts/test runs it"]
    fn curate_in_a_terminal_stores_durably_and_undoes_after_restart() {
        let tmp = support::bin::scratch();
        let bank = tmp.path().join("bank");
        let tmux = Tmux::new("test");
        let command = curate_command(tmp.path(), "--scenario single-crossing --seed 1 --policy expert --pause interaction --target 82");
        tmux.start("c1", &command);
        let s = tmux.wait("c1", "the four panes and a pause", |s| {
            ["Road", "Prompt", "Neighbours", "Output"].iter().all(|p| s.contains(p)) && s.contains("PAUSED")
        });
        assert!(s.contains("bank bank 0/82"), "{s}");
        for n in 1..=3 {
            tmux.wait("c1", "a pause", |s| s.contains("PAUSED"));
            tmux.keys("c1", "a");
            // Stored means durable: the screen says so only after the bank write returned.
            tmux.wait("c1", &format!("entry {n} stored"), |s| s.contains(&format!("bank bank {n}/82")));
        }
        let pid = tmux.pid("c1");
        // SAFETY: killing the process we started in the pane.
        unsafe { libc::kill(pid, libc::SIGKILL) };
        std::thread::sleep(Duration::from_millis(300));
        tmux.cmd(&["kill-session", "-t", "c1"]);
        assert_eq!(live_entries(&bank), 3, "SIGKILL lost acknowledged entries");

        tmux.start("c2", &command);
        tmux.wait("c2", "the screen after restart", |s| s.contains("Output") && s.contains("bank bank 3/82"));
        tmux.keys("c2", "u");
        tmux.wait("c2", "undo", |s| s.contains("undone") || s.contains("undid"));
        tmux.keys("c2", "q");
        let deadline = Instant::now() + Duration::from_secs(20);
        while !tmux.cmd(&["list-sessions"]).is_empty() && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(100));
        }
        assert_eq!(live_entries(&bank), 2, "undo after reopen reverts the last entry");
        // The verdicts are in the session files.
        let sessions: String = std::fs::read_dir(tmp.path().join("sessions"))
            .unwrap()
            .flatten()
            .map(|e| std::fs::read_to_string(e.path()).unwrap_or_default())
            .collect();
        assert_eq!(sessions.matches("\"verdict\":\"accept\"").count(), 3, "three accept verdicts recorded");
        assert!(sessions.contains("\"verdict\":\"undo\""));
    }

    /// `curate --seed-range`: an operator curates on seeds the evaluation never sees.
    #[test]
    #[ignore = "needs SUMO and tmux; scripts/test runs it"]
    fn curate_runs_the_seeds_of_a_seed_range() {
        let tmp = support::bin::scratch();
        let tmux = Tmux::new("range");
        let command = curate_command(tmp.path(), "--scenario single-crossing --seed-range 5001-5002 --policy expert --pause every");
        tmux.start("r1", &command);
        tmux.wait("r1", "a pause", |s| s.contains("PAUSED"));
        tmux.keys("r1", "q");
        let deadline = Instant::now() + Duration::from_secs(20);
        while !tmux.cmd(&["list-sessions"]).is_empty() && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(100));
        }
        let names: Vec<String> = std::fs::read_dir(tmp.path().join("sessions"))
            .unwrap()
            .flatten()
            .map(|e| e.file_name().to_string_lossy().to_string())
            .collect();
        assert!(names.iter().any(|n| n.contains("__seed5001__")), "{names:?}");
        assert!(!names.iter().any(|n| n.contains("__seed1__")), "{names:?}");
    }

    /// `audit --results`: the batch's failures as a queue, opened at the worst one's critical
    /// step; `t` stores the expert's action into the bank and counts the episode reviewed;
    /// the progress survives a restart. A session with a torn last line opens, saying so.
    #[test]
    #[ignore = "needs SUMO and tmux; scripts/test runs it"]
    fn audit_of_a_batchs_results_queues_its_failures_and_remembers_the_progress() {
        let tmp = support::bin::scratch();
        let dir = tmp.path();
        let run = |args: &[&str]| {
            let o = support::bin::crosswalk().current_dir(dir).args(args).output().unwrap();
            assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
        };
        // knn over an empty bank has nothing to retrieve and drives on: episodes fail.
        run(&["bank", "new", "empty"]);
        run(&["batch", "--scenario", "turn-back", "--seeds", "4", "--policy", "knn", "--memory", "empty", "--out-dir", "res"]);
        let rows: Vec<serde_json::Value> =
            std::fs::read_to_string(dir.join("res/rows.jsonl")).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect();
        let failing = rows.iter().filter(|r| r["outcome"]["kind"] != "finished" || r["metrics"]["near_miss"] == true).count();
        assert!(failing >= 2, "knn without memory fails turn-back: {failing} of 4");
        let tmux = Tmux::new("audit");
        let command = format!(
            "cd {} && exec env CROSSWALK_HOME={ROOT} {} audit --results res --bank bank --out-dir s 2>stderr",
            dir.display(),
            support::bin::BIN
        );
        tmux.start_sized("a1", &command, 240, 42);
        let s = tmux.wait("a1", "the queue", |s| s.contains(&format!("0 of {failing} reviewed")));
        assert!(s.contains("at its critical step") && s.contains("episode 1 of"), "{s}");
        tmux.keys("a1", "t");
        tmux.wait("a1", "the expert's entry stored", |s| {
            s.contains("bank bank 1 entries") && s.contains(&format!("1 of {failing} reviewed"))
        });
        tmux.keys("a1", "]");
        tmux.wait("a1", "the next episode", |s| s.contains("episode 2 of"));
        tmux.keys("a1", "q");
        tmux.gone("a1");
        tmux.start_sized("a2", &command, 240, 42);
        tmux.wait("a2", "the progress after a restart", |s| s.contains(&format!("1 of {failing} reviewed")) && s.contains("episode 2 of"));
        tmux.keys("a2", "q");
        tmux.gone("a2");
        let entries = Bank::open(&dir.join("bank"), &MemoryConfig::default()).unwrap();
        assert_eq!(entries.live_len(), 1);
        assert_eq!(entries.entries().unwrap()[0].current().label.name(), "good");

        // A crash left a session's last line torn: the whole records open, and the screen says so.
        let session = dir.join("res/sessions").read_dir().unwrap().flatten().next().unwrap().path();
        let text = std::fs::read_to_string(&session).unwrap();
        let cut = text.trim_end().len() - 40;
        std::fs::write(dir.join("torn.jsonl"), &text[..cut]).unwrap();
        let command =
            format!("cd {} && exec env CROSSWALK_HOME={ROOT} {} audit torn.jsonl --out-dir s 2>stderr", dir.display(), support::bin::BIN);
        tmux.start_sized("a3", &command, 240, 42);
        tmux.wait("a3", "the torn line named", |s| s.contains("is torn"));
        tmux.keys("a3", "q");
    }
}
