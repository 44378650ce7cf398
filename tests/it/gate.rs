//! The benchmark gate: a scenario is only useful if no driver that ignores pedestrians
//! passes it. `crosswalk gate` runs, through the real binary on real SUMO at 30 seeds, the
//! five constants and the strongest ego-only drivers the full gate (the whole family at 50
//! seeds, docs/results.md, "The gate") found, beside the expert; each scenario must hold the
//! thresholds (best ego-only ≤ 35 % success and ≤ 20 % safe success, the expert ≥ 95 %
//! safe success). The table is printed (`--nocapture`) for the record.

use crate::support;

use std::path::Path;

const SEEDS: u64 = 30;

/// The constants, the drivers that came nearest to passing in the full gate (seeds 1-50:
/// plan:233 12 % on turn-back, plan:23, plan:13 and plan:4/233 up to 10 %), and three that
/// passed earlier designs (the open-loop plan, a random sequence, speed holders:
/// `hold:5` passed the second vehicle-traffic), and `plan:44/002`, which came nearest to
/// passing the third while it was tuned.
const DRIVERS: &[&str] = &[
    "constant",
    "constant:turn_left",
    "constant:turn_right",
    "constant:accelerate",
    "constant:decelerate",
    "plan:233",
    "plan:23",
    "plan:13",
    "plan:4/233",
    "plan:444/340",
    "random:5",
    "hold:8",
    "hold:5",
    "plan:44/002",
];

/// Scenarios where no design tried so far holds the thresholds (docs/results.md, "The gate", has
/// the numbers and what was tried): the gate runs them and prints their verdict, but only
/// the others must pass.
const KNOWN_FAILING: &[&str] = &[];

fn gate(scenarios: &[&str], dir: &Path) -> (bool, Vec<serde_json::Value>, String) {
    let out = support::bin::crosswalk()
        .env("CROSSWALK_HOME", support::bin::ROOT)
        .current_dir(dir)
        .args([
            "gate",
            "--scenario",
            &scenarios.join(","),
            "--seeds",
            &SEEDS.to_string(),
            "--screen",
            "0",
            "--drivers",
            &DRIVERS.join(","),
            "--out-dir",
            "gate",
        ])
        .output()
        .expect("binary runs");
    let stdout = String::from_utf8_lossy(&out.stdout).to_string();
    println!("{stdout}");
    let results: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("gate/results.json")).unwrap_or_else(|e| panic!("{e}: {stdout}"))).unwrap();
    assert!(dir.join("gate/gate.md").is_file() && dir.join("gate/summary.md").is_file());
    (out.status.success(), results["conditions"].as_array().unwrap().clone(), stdout)
}

fn check(scenarios: &[&str]) {
    let dir = support::bin::scratch();
    let (ok, conditions, stdout) = gate(scenarios, dir.path());
    let (mut failures, mut any_fail) = (Vec::new(), false);
    for s in scenarios {
        let expert =
            conditions.iter().find(|c| c["scenario"] == *s && c["policy"] == "expert").unwrap_or_else(|| panic!("no expert on {s}"));
        assert_eq!(expert["episodes"], SEEDS);
        let rate = |c: &serde_json::Value, k: &str| c[k].as_f64().unwrap_or(0.0);
        let mut fails = rate(expert, "safe_success_rate") < 0.95;
        for d in DRIVERS {
            let c =
                conditions.iter().find(|c| c["scenario"] == *s && c["policy"] == *d).unwrap_or_else(|| panic!("no condition {s} × {d}"));
            assert_eq!(c["episodes"], SEEDS, "{s} × {d}");
            assert_eq!(c["errors"], 0, "{s} × {d}");
            assert!(rate(c, "safe_success_rate") <= rate(c, "success_rate") + 1e-12);
            for k in ["too_slow", "min_pet_mean", "impact_speed_mean", "impact_speed_max"] {
                assert!(c.get(k).is_some(), "{s} × {d}: {k} missing");
            }
            fails |= rate(c, "success_rate") > 0.35 || rate(c, "safe_success_rate") > 0.20;
        }
        let verdict_says_fail = stdout.lines().any(|l| l.starts_with(&format!("| {s} |")) && l.contains("**fail**"));
        assert_eq!(fails, verdict_says_fail, "{s}: gate.md agrees with results.json");
        any_fail |= fails;
        if fails && !KNOWN_FAILING.contains(s) {
            failures.push(s.to_string());
        }
    }
    assert_eq!(ok, !any_fail, "exit code 1 exactly when a scenario fails");
    assert!(failures.is_empty(), "outside the gate: {failures:?}");
}

/// A measurement (minutes, needs SUMO); scripts/test runs it: ignored by a plain `cargo test`, run with
/// `cargo test -- --ignored measure::` or `scripts/test`.
mod measure {
    use super::*;

    #[test]
    #[ignore = "a measurement (minutes, needs SUMO); scripts/test runs it"]
    fn no_ego_only_driver_passes_the_crossing_scenarios() {
        check(&["single-crossing", "three-pedestrians", "turn-back", "hesitation", "bidirectional"]);
    }

    #[test]
    #[ignore = "a measurement (minutes, needs SUMO); scripts/test runs it"]
    fn no_ego_only_driver_passes_occlusion_traffic_and_the_new_pedestrians() {
        check(&["occluded-child", "background-traffic", "vehicle-traffic", "kerb-dart", "distractors", "running-adult", "slow-adult"]);
    }
}

/// Needs SUMO; scripts/test runs it: ignored by a plain `cargo test`, run with
/// `cargo test -- --ignored needs_sumo::` or `scripts/test`.
mod needs_sumo {
    use super::*;

    /// The retrieval-only ablation: `knn` (the speed its neighbours want) with the shipped
    /// bank of a scenario yields and does far better than with nothing to retrieve, where it
    /// has no action of its own: every decision falls back (and is counted so).
    #[test]
    #[ignore = "needs SUMO; scripts/test runs it"]
    fn knn_with_a_shipped_bank_yields_and_without_one_drives_blind() {
        let dir = support::bin::scratch();
        let run = |scenario: &str, memory: Option<&str>, out: &str| -> (serde_json::Value, std::collections::BTreeMap<String, u64>) {
            let mut args = vec!["batch", "--scenario", scenario, "--seeds", "20", "--policy", "knn", "--out-dir", out];
            // Without memory: an empty bank (knn without --memory is a usage error).
            let bank = match memory {
                Some(m) => Path::new(support::bin::ROOT).join(format!("memory_store/{m}.jsonl")),
                None => dir.path().join("empty"),
            };
            if memory.is_none() && !bank.exists() {
                let o = support::bin::crosswalk().args(["bank", "new"]).arg(&bank).output().unwrap();
                assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
            }
            args.extend(["--memory", bank.to_str().unwrap()]);
            let o =
                support::bin::crosswalk().env("CROSSWALK_HOME", support::bin::ROOT).current_dir(dir.path()).args(&args).output().unwrap();
            assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
            let results: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(dir.path().join(out).join("results.json")).unwrap()).unwrap();
            let mut actions = std::collections::BTreeMap::new();
            for f in std::fs::read_dir(dir.path().join(out).join("sessions")).unwrap() {
                for r in crosswalk_decision::session::read_session(&f.unwrap().path()).unwrap() {
                    if let crosswalk_decision::session::Record::Decision(d) = r {
                        *actions.entry(d.parsed.action.name().to_string()).or_insert(0) += 1;
                    }
                }
            }
            (results["conditions"][0].clone(), actions)
        };
        // Measured with the scene key (seeds 1-30): single-crossing 100 % over its 82-entry
        // bank, turn-back 40 % over its 114 entries; the catalogue-wide scenes bank ≥ 96 %
        // safe on every scenario (held-out seeds 1001-1050, docs/results.md, "The memory effect").
        // Without memory 0 %. (Not vehicle-traffic: it asks for lane changes timed to the
        // traffic, which neither bank teaches; knn scores 0 % there, docs/scenarios.md.)
        for (scenario, bank, at_least) in [
            ("single-crossing", "single-crossing", 0.8),
            ("turn-back", "turn-back", 0.3),
            ("occluded-child", "scenes", 0.9),
            ("background-traffic", "scenes", 0.9),
            ("kerb-dart", "scenes", 0.9),
        ] {
            let (c, actions) = run(scenario, Some(bank), &format!("{scenario}-{bank}"));
            let with = c["success_rate"].as_f64().unwrap();
            assert!(with >= at_least, "{scenario}: knn with its bank {:.0} % ({actions:?})", with * 100.0);
            assert!(actions.get("decelerate").copied().unwrap_or(0) > 20, "{scenario}: it yields: {actions:?}");
            let (c, actions) = run(scenario, None, &format!("{scenario}-none"));
            let without = c["success_rate"].as_f64().unwrap();
            assert!(without <= 0.35 && with >= without + 0.25, "{scenario}: knn without memory is blind: {c}");
            assert!(actions.keys().all(|a| a == "decelerate"), "{scenario}: only the fallback action: {actions:?}");
            let decisions: u64 = actions.values().sum();
            assert_eq!(c["fallbacks"].as_u64(), Some(decisions), "{scenario}: every decision a fallback: {c}");
        }
    }
}
