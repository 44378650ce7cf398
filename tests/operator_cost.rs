//! What building a bank costs an operator: the real binary in a terminal (tmux), the local
//! model driving single-crossing on SUMO with the growing bank as its memory, an operator
//! who at every pause presses `a` when the model agrees with the expert and `t` (take the
//! expert's action) when it does not, until the bank holds the target. Keystrokes and
//! wall time are printed (`--nocapture`).
//!
//! CI builds a small bank (6 entries). The README's figure is this test at 82:
//! `CROSSWALK_OPERATOR_TARGET=82 cargo test --release --test operator_cost -- --ignored --nocapture`.

mod support;

use std::time::{Duration, Instant};
use support::tmux::{curate_command, Tmux};

/// A measurement (minutes, needs SUMO); scripts/test runs it: ignored by a plain `cargo test`, run with
/// `cargo test -- --ignored measure::` or `scripts/test`.
mod measure {
    use super::*;

    #[test]
    #[ignore = "a measurement (minutes, needs SUMO); scripts/test runs it"]
    fn building_a_bank_costs_about_one_key_an_entry() {
        let target: usize = std::env::var("CROSSWALK_OPERATOR_TARGET").ok().and_then(|t| t.parse().ok()).unwrap_or(6);
        let tmp = tempfile::tempdir().unwrap();
        let bank = tmp.path().join("bank");
        let tmux = Tmux::new("op");
        let command = curate_command(tmp.path(), &format!("--scenario single-crossing --policy llm --llm local --target {target}"));
        tmux.start_sized("op", &command, 140, 42);
        let started = Instant::now();
        let deadline = started + Duration::from_secs(60 * 30);
        let done = format!("bank bank {target}/{target}");
        let (mut accepts, mut experts) = (0usize, 0usize);
        let mut entries_seen = 0usize;
        loop {
            let s = tmux.screen("op");
            assert!(
                Instant::now() < deadline,
                "timed out; screen:\n{s}\nstderr:\n{}",
                std::fs::read_to_string(tmp.path().join("stderr")).unwrap_or_default()
            );
            if s.contains(&done) {
                break;
            }
            // A pause the last key has not answered yet: the bank count is where it was.
            let count = (0..=target).rev().find(|n| s.contains(&format!("bank bank {n}/{target}"))).unwrap_or(0);
            if s.contains("PAUSED") && !s.contains("storing") && count == entries_seen {
                if s.contains("(DISAGREES)") {
                    tmux.keys("op", "t");
                    experts += 1;
                } else {
                    tmux.keys("op", "a");
                    accepts += 1;
                }
                entries_seen += 1;
                // Wait until the key has been taken (the entry stored, or the screen moved on).
                let wait = Instant::now() + Duration::from_secs(30);
                while Instant::now() < wait {
                    let s = tmux.screen("op");
                    if s.contains(&format!("bank bank {entries_seen}/{target}")) || !s.contains("PAUSED") {
                        break;
                    }
                    std::thread::sleep(Duration::from_millis(50));
                }
                entries_seen =
                    (0..=target).rev().find(|n| tmux.screen("op").contains(&format!("bank bank {n}/{target}"))).unwrap_or(entries_seen);
            }
            std::thread::sleep(Duration::from_millis(100));
        }
        let elapsed = started.elapsed();
        tmux.keys("op", "q");
        // The program quits and lets go of the bank.
        tmux.gone("op");
        let keys = accepts + experts + 1;
        let entries = crosswalk::memory::Bank::open(&bank, &crosswalk::memory::MemoryConfig::default())
            .expect("the bank opens after the program quit")
            .live_len();
        println!(
            "operator cost: {target} entries in {:.1} min with {keys} keystrokes ({accepts} a, {experts} t, 1 q); the bank holds {entries}",
            elapsed.as_secs_f64() / 60.0
        );
        assert!(entries >= target, "the bank holds {entries} of {target}");
        assert!(keys <= target + target / 2 + 2, "{keys} keystrokes for {target} entries");
    }
}
