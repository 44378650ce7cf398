//! What building a bank costs an operator: the real binary in a terminal (tmux), the local
//! model driving single-crossing on SUMO with the growing bank as its memory, an operator
//! who at every pause presses `a` when the model agrees with the expert and `t` (take the
//! expert's action) when it does not, until the bank holds the target. Keystrokes and
//! wall time are printed (`--nocapture`).
//!
//! CI builds a small bank (6 entries). The figure in docs/operator-guide.md is this test at 82:
//! `CROSSWALK_OPERATOR_TARGET=82 cargo test --release --test it operator_cost:: -- --ignored --nocapture`.

use crate::support;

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
        let tmp = support::bin::scratch();
        let bank = tmp.path().join("bank");
        let tmux = Tmux::new("op");
        let command = curate_command(tmp.path(), &format!("--scenario single-crossing --policy llm --llm local --target {target}"));
        tmux.start_sized("op", &command, 140, 42);
        let started = Instant::now();
        let deadline = started + Duration::from_secs(60 * 30);
        let done = format!("bank bank {target}/{target}");
        let (mut accepts, mut experts) = (0usize, 0usize);
        // The pause last answered (its episode, step and time, as the status line names it)
        // and when: each pause gets one key, and again only if the screen still shows it
        // well after the key (a key the program did not take).
        let mut answered: Option<(String, Instant)> = None;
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
            if let Some(pause) = pause_of(&s).filter(|_| !s.contains("storing")) {
                let fresh = answered.as_ref().is_none_or(|(last, at)| *last != pause || at.elapsed() > Duration::from_secs(10));
                if fresh {
                    if s.contains("(DISAGREES)") {
                        tmux.keys("op", "t");
                        experts += 1;
                    } else {
                        tmux.keys("op", "a");
                        accepts += 1;
                    }
                    answered = Some((pause, Instant::now()));
                }
            }
            std::thread::sleep(Duration::from_millis(100));
        }
        let elapsed = started.elapsed();
        tmux.keys("op", "q");
        // The program quits and lets go of the bank.
        tmux.gone("op");
        let keys = accepts + experts + 1;
        let entries = crosswalk_memory::Bank::open(&bank, &crosswalk_memory::MemoryConfig::default())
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

/// The pause the screen shows, named by its status line (`single-crossing seed 1 · step 35
/// · t 3.5 s`), or None while it runs.
fn pause_of(screen: &str) -> Option<String> {
    let line = screen.lines().find(|l| l.trim_start().starts_with("PAUSED · "))?;
    let rest = line.trim_start().trim_start_matches("PAUSED · ");
    Some(rest.split(" · bank").next().unwrap_or(rest).to_string())
}
