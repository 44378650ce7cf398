//! A pool of two real local model servers (llama.cpp via xllamacpp, SmolLM2-135M): one is
//! stopped in the middle of a batch; the batch completes and loses no decision — the
//! fallback count is the same as with one healthy server.

use crate::support;

use crosswalk_llm::local::{start, LocalConfig};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use support::bin::ROOT;
const GRID: &[&str] = &["--policy", "llm", "--seeds", "2", "--max-decisions", "4", "--no-cache", "--concurrency", "2"];

fn batch(dir: &Path, llm: &str, out: &str) -> std::process::Child {
    support::bin::crosswalk()
        .env("CROSSWALK_HOME", ROOT)
        .current_dir(dir)
        .args(["batch", "--llm", llm, "--out-dir", out])
        .args(GRID)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

fn finish(child: std::process::Child) -> String {
    let o = child.wait_with_output().unwrap();
    let text = format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    assert!(o.status.success(), "the batch failed:\n{text}");
    text
}

fn results(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("results.json")).unwrap()).unwrap()
}

/// Decisions recorded so far in the session files.
fn decisions_so_far(sessions: &Path) -> usize {
    std::fs::read_dir(sessions)
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| std::fs::read_to_string(e.path()).unwrap_or_default().matches("\"type\":\"decision\"").count())
        .sum()
}

/// Needs SUMO and the local model server; scripts/test runs it: ignored by a plain `cargo test`, run with
/// `cargo test -- --ignored needs_model::` or `scripts/test`.
mod needs_model {
    use super::*;

    #[test]
    #[ignore = "needs SUMO and the local model server; scripts/test runs it"]
    fn stopping_one_server_of_the_pool_mid_batch_loses_no_decision() {
        // One thread each: two servers share the machine's two cores.
        let cfg = LocalConfig { threads: 1, parallel: 2, ..LocalConfig::default() };
        let (a, _) =
            start("smollm2", &cfg, Path::new(ROOT)).unwrap_or_else(|e| panic!("the local LLM server from scripts/setup must start: {e}"));
        let (b, _) = start("smollm2", &cfg, Path::new(ROOT)).unwrap_or_else(|e| panic!("a second local LLM server must start: {e}"));
        let dir = support::bin::scratch();
        let d = dir.path();

        // The reference: one healthy server.
        let single = format!("openai:smollm2@{}", a.url);
        finish(batch(d, &single, "single"));
        let one = results(&d.join("single"));

        // The pool; server b is stopped once a few decisions are done.
        let pool = format!("openai:smollm2@{},{}", a.url, b.url);
        let child = batch(d, &pool, "pool");
        let started = Instant::now();
        while decisions_so_far(&d.join("pool/sessions")) < 3 {
            assert!(started.elapsed() < Duration::from_secs(300), "the pooled batch made no progress");
            std::thread::sleep(Duration::from_millis(100));
        }
        let b_url = b.url.clone();
        drop(b);
        let text = finish(child);
        let two = results(&d.join("pool"));

        let c1 = &one["conditions"][0];
        let c2 = &two["conditions"][0];
        assert_eq!(c2["episodes"], 2, "{text}");
        assert_eq!(c2["decisions"], c1["decisions"], "every decision was made: {text}");
        assert_eq!(c2["decisions"], 8);
        assert_eq!(c2["fallbacks"], c1["fallbacks"], "no more fallbacks than with one healthy server: {text}");
        assert_eq!(c2["truncated"], 2);
        // Per-endpoint counts: both served before the stop, every answer was served (with
        // pipelining, a request in flight when an episode is cut short is served and unused),
        // and every request that failed on the stopped server was moved to the other.
        let eps = two["wall"]["endpoints"].as_array().unwrap_or_else(|| panic!("no endpoint counts: {two}"));
        assert_eq!(eps.len(), 2);
        let n = |e: &serde_json::Value, k: &str| e[k].as_u64().unwrap();
        let served: u64 = eps.iter().map(|e| n(e, "served")).sum();
        assert!(served >= 8, "{eps:?}");
        let eb = eps.iter().find(|e| e["url"] == b_url.as_str()).unwrap();
        assert!(n(eb, "served") >= 1, "the second server took part before it stopped: {eps:?}");
        assert!(n(eb, "failures") >= 1, "requests reached the stopped server and failed there: {eps:?}");
        assert_eq!(n(eb, "moved"), n(eb, "failures"), "{eps:?}");
        eprintln!("endpoint counts: {eps:?}");
    }

    /// A model server killed with SIGKILL in the middle of a batch: the episode it served
    /// is not scored as driving. The batch stops with exit 1, naming the server, and
    /// writes no success rate.
    #[test]
    #[ignore = "needs SUMO and the local model server; scripts/test runs it"]
    fn a_server_killed_mid_batch_stops_the_batch_instead_of_scoring_it() {
        let cfg = LocalConfig { threads: 1, parallel: 2, ..LocalConfig::default() };
        let (server, _) =
            start("smollm2", &cfg, Path::new(ROOT)).unwrap_or_else(|e| panic!("the local LLM server from scripts/setup must start: {e}"));
        let pid = server.guard.as_ref().expect("a server of our own").pid();
        let dir = support::bin::scratch();
        let d = dir.path();
        let child = support::bin::crosswalk()
            .env("CROSSWALK_HOME", ROOT)
            .current_dir(d)
            .args(["batch", "--llm", &format!("openai:smollm2@{}", server.url), "--out-dir", "res"])
            .args(["--policy", "llm", "--seeds", "4", "--no-cache"])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let started = Instant::now();
        while decisions_so_far(&d.join("res/sessions")) < 3 {
            assert!(started.elapsed() < Duration::from_secs(300), "the batch made no progress");
            std::thread::sleep(Duration::from_millis(100));
        }
        let killed = Command::new("kill").args(["-9", &pid.to_string()]).status().unwrap();
        assert!(killed.success());
        let o = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr).into_owned();
        assert_eq!(o.status.code(), Some(1), "{err}");
        assert!(err.contains("the model server stopped answering") && err.contains(&server.url), "{err}");
        assert!(err.contains("the batch stops"), "{err}");
        assert!(!d.join("res/results.json").exists(), "no success rate is written for a batch whose server was lost");
        let manifest: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(d.join("res/manifest.json")).unwrap()).unwrap();
        assert_eq!(manifest["finished"].as_bool(), Some(false), "{manifest}");
    }
}
