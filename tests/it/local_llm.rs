//! The real local model server installed by scripts/setup (llama.cpp via xllamacpp, with
//! SmolLM2-135M and Gemma 3 270M), driven through the binary.
//!
//! One test function: the server it starts is tied to the thread that started it.

use crate::support;

use crosswalk_decision::session::{read_session, without_wall, Record};
use crosswalk_llm::local::{start, LocalConfig};
use std::path::{Path, PathBuf};

use support::bin::ROOT;

fn crosswalk(args: &[&str], cwd: &Path) -> (bool, String, String) {
    let o = support::bin::crosswalk().args(args).current_dir(cwd).output().unwrap();
    (o.status.success(), String::from_utf8_lossy(&o.stdout).into(), String::from_utf8_lossy(&o.stderr).into())
}

fn sessions(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir).unwrap().flatten().map(|e| e.path()).collect();
    v.sort();
    v
}

fn decisions(path: &Path) -> Vec<crosswalk_decision::session::Decision> {
    read_session(path)
        .unwrap()
        .into_iter()
        .filter_map(|r| match r {
            Record::Decision(d) => Some(*d),
            _ => None,
        })
        .collect()
}

/// Needs SUMO and the local model server; scripts/test runs it: ignored by a plain `cargo test`, run with
/// `cargo test -- --ignored needs_model::` or `scripts/test`.
mod needs_model {
    use super::*;

    #[test]
    #[ignore = "needs SUMO and the local model server; scripts/test runs it"]
    fn the_local_model_drives_through_the_binary() {
        let (server, _ep) = start("smollm2", &LocalConfig::default(), Path::new(ROOT))
            .unwrap_or_else(|e| panic!("the local LLM server from scripts/setup must start: {e}"));
        let port: u16 = server.url.rsplit(':').next().unwrap().parse().unwrap();
        let dir = support::bin::scratch();
        let cfg = dir.path().join("crosswalk.toml");
        let cache = dir.path().join("cache");
        std::fs::write(&cfg, format!("[llm]\ncache_dir = \"{}\"\n[llm.local]\nport = {port}\n", cache.display())).unwrap();
        let cfg = cfg.to_str().unwrap();

        short_batch_parses(dir.path(), cfg);
        same_seed_same_records(dir.path(), cfg);
        the_cache_answers_a_rerun(dir.path(), cfg);
        memory_fills_the_prompt(dir.path(), port);
        gemma_answers_in_its_layout(dir.path());
        drop(server);
    }

    /// A short batch with real answers: parsed, calibrated, pipelined.
    fn short_batch_parses(dir: &Path, cfg: &str) {
        let (ok, out, err) = crosswalk(
            &["batch", "--policy", "llm", "--seeds", "1", "--max-decisions", "4", "--no-cache", "--out-dir", "res", "--config", cfg],
            dir,
        );
        assert!(ok, "{out}{err}");
        let results: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("res/results.json")).unwrap()).unwrap();
        let c = &results["conditions"][0];
        assert_eq!(c["policy"], "llm");
        assert_eq!(c["truncated"], 1);
        assert_eq!(c["decisions"], 4);
        let llm = &c["llm"];
        assert_eq!(llm["parse_rate"], 1.0, "constrained answers always parse: {llm}");
        assert_eq!(llm["fallback_rate"], 0.0);
        assert!(llm["wall"]["latency_p50_s"].as_f64().unwrap() > 0.0);
        // The calibration table: the four decisions, each in a bucket.
        let buckets = llm["calibration"].as_array().unwrap_or_else(|| panic!("no calibration: {llm}"));
        assert_eq!(buckets.iter().map(|b| b["decisions"].as_u64().unwrap()).sum::<u64>(), 4, "{llm}");
        // The server counts the prompt: without memory, the system line, the two default
        // examples and the scene (about 98 tokens with SmolLM2).
        assert!(llm["prompt_tokens_mean"].as_f64().unwrap() > 60.0, "{llm}");
        assert!(llm["completion_tokens_mean"].as_f64().unwrap() > 1.0);
        let session = &sessions(&dir.join("res/sessions"))[0];
        let ds = decisions(session);
        assert_eq!(ds.len(), 4);
        for d in &ds {
            // The default layout's answer is the action's name alone, held to it by a grammar.
            assert_eq!(d.raw_output, d.parsed.action.name(), "{:?}", d.raw_output);
            assert_eq!(d.parsed.rule, crosswalk_base::parser::ParseRule::Word);
            assert!(d.fallback_cause.is_none());
            // llama.cpp gives log-probabilities: the confidence is the chosen action's
            // probability among the five, the masses summing to 1.
            let c = d.confidence.as_ref().unwrap_or_else(|| panic!("no confidence from llama.cpp: {d:?}"));
            assert!(c.chosen > 0.0 && c.chosen <= 1.0 + 1e-9, "{c:?}");
            assert!((c.mass.values().sum::<f64>() - 1.0).abs() < 1e-6, "{c:?}");
            assert_eq!(c.mass.get(d.parsed.action.name()), Some(&c.chosen), "{c:?}");
            // The default layout: examples as chat turns, the compact scene last.
            assert_eq!(d.prompt.layout, "chat");
            assert!(
                d.prompt.user.starts_with("Speed ")
                    && [" Pedestrian ", " Car", " Road clear ahead."].iter().any(|p| d.prompt.user.contains(p)),
                "{}",
                d.prompt.user
            );
        }
        // Pipelined by default, each answer asked from the scene foreseen for the step it
        // is applied at.
        assert!(
            ds.iter().all(|d| d.applied_step == d.obs.step),
            "{:?}",
            ds.iter().map(|d| (d.obs.step, d.applied_step)).collect::<Vec<_>>()
        );
    }

    /// Same seed, same model, caches off: identical records, pipelined or not.
    fn same_seed_same_records(dir: &Path, cfg: &str) {
        // The claim in docs/models.md: same seed, same model, response cache off, prompt cache off
        // (`--no-prompt-cache`), one request at a time: identical decision records apart from `wall` — with
        // memory, through the crossing (decisions 8-20 of seed 1 retrieve neighbours).
        // Pipelined too: one request is in flight at a time, so the server's numerics do
        // not depend on arrival timing.
        let bank = Path::new(ROOT).join("memory_store/single-crossing.jsonl");
        for pipeline in ["off", "on"] {
            let mut runs = Vec::new();
            for i in 0..2 {
                let out_dir = format!("det-{pipeline}-{i}");
                let (ok, out, err) = crosswalk(
                    &[
                        "run",
                        "--policy",
                        "llm",
                        "--pipeline",
                        pipeline,
                        "--max-decisions",
                        "16",
                        "--no-cache",
                        "--no-prompt-cache",
                        "--memory",
                        bank.to_str().unwrap(),
                        "--out-dir",
                        &out_dir,
                        "--config",
                        cfg,
                    ],
                    dir,
                );
                assert!(ok, "{out}{err}");
                let s = &sessions(&dir.join(&out_dir))[0];
                runs.push(read_session(s).unwrap().iter().skip(1).map(without_wall).collect::<Vec<_>>());
                let ds = decisions(s);
                assert!(
                    ds.iter().filter(|d| !d.neighbours.is_empty()).count() >= 4,
                    "the run must reach the crossing: {:?}",
                    ds.iter().map(|d| d.neighbours.len()).collect::<Vec<_>>()
                );
            }
            assert_eq!(runs[0], runs[1], "pipeline {pipeline}: two runs differ");
        }
    }

    /// With the cache: the second run is answered from it.
    fn the_cache_answers_a_rerun(dir: &Path, cfg: &str) {
        for i in 0..2 {
            let (ok, out, err) = crosswalk(
                &["batch", "--policy", "llm", "--seeds", "1", "--max-decisions", "3", "--out-dir", &format!("cached-{i}"), "--config", cfg],
                dir,
            );
            assert!(ok, "{out}{err}");
        }
        let hits = |i: usize| -> serde_json::Value {
            let r: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(dir.join(format!("cached-{i}/results.json"))).unwrap()).unwrap();
            r["conditions"][0]["llm"]["wall"]["cache_hits"].clone()
        };
        assert_eq!(hits(0), 0);
        assert_eq!(hits(1), 3);
        let a = decisions(&sessions(&dir.join("cached-0/sessions"))[0]);
        let b = decisions(&sessions(&dir.join("cached-1/sessions"))[0]);
        assert_eq!(a.iter().map(|d| &d.raw_output).collect::<Vec<_>>(), b.iter().map(|d| &d.raw_output).collect::<Vec<_>>());
    }

    /// With memory: the retrieved examples in the prompt, in both layouts.
    fn memory_fills_the_prompt(dir: &Path, port: u16) {
        let bank = Path::new(ROOT).join("memory_store/single-crossing.jsonl");
        // With memory: the prompt carries the retrieved examples and the session their ids.
        // (A long perception range puts the pedestrian in view from the first decision.)
        let far = dir.join("far.toml");
        std::fs::write(&far, format!("[episode]\nperception_range = 200.0\n[llm.local]\nport = {port}\n")).unwrap();
        let (ok, out, err) = crosswalk(
            &[
                "run",
                "--policy",
                "llm",
                "--memory",
                bank.to_str().unwrap(),
                "--max-decisions",
                "8",
                "--no-cache",
                "--out-dir",
                "mem",
                "--config",
                far.to_str().unwrap(),
            ],
            dir,
        );
        assert!(ok, "{out}{err}");
        let ds = decisions(&sessions(&dir.join("mem"))[0]);
        assert!(ds.iter().any(|d| !d.neighbours.is_empty()), "the crossing starts within 8 decisions");
        assert!(
            // knn votes over k; the prompt shows the nearest few.
            ds.iter().filter(|d| !d.neighbours.is_empty()).all(|d| {
                let m = crosswalk_memory::MemoryConfig::default();
                d.neighbours.len() == m.k && d.prompt.turns.len() == m.prompt_examples
            }),
            "{:?}",
            ds.iter().map(|d| &d.neighbours).collect::<Vec<_>>()
        );
        // The reference layout stays selectable: examples inline, the full scene.
        let (ok, out, err) = crosswalk(
            &[
                "run",
                "--policy",
                "llm",
                "--prompt-layout",
                "reference",
                "--memory",
                bank.to_str().unwrap(),
                "--max-decisions",
                "2",
                "--no-cache",
                "--out-dir",
                "ref",
                "--config",
                far.to_str().unwrap(),
            ],
            dir,
        );
        assert!(ok, "{out}{err}");
        let ds = decisions(&sessions(&dir.join("ref"))[0]);
        assert!(ds.iter().all(|d| d.prompt.turns.is_empty() && d.prompt.user.contains("Ego at x =")), "{:?}", ds[0].prompt);
    }

    /// Gemma 3 270M, a base model, on its own server with the completion layout.
    fn gemma_answers_in_its_layout(dir: &Path) {
        // The base model Gemma 3 270M, served with the gemma template: its own server.
        let (ok, out, err) = crosswalk(
            &["run", "--policy", "llm", "--llm", "local:gemma3-270m", "--max-decisions", "2", "--no-cache", "--out-dir", "gemma"],
            dir,
        );
        assert!(ok, "{out}{err}");
        let ds = decisions(&sessions(&dir.join("gemma"))[0]);
        assert_eq!(ds.len(), 2);
        assert!(
            ds.iter().all(|d| d.prompt.layout == "completion" && d.prompt.completion.as_deref().is_some_and(|t| t.ends_with("Answer:"))),
            "{:?}",
            ds[0].prompt
        );
        assert!(ds.iter().all(|d| d.fallback_cause.is_none()), "{:?}", ds.iter().map(|d| &d.raw_output).collect::<Vec<_>>());
    }
}
