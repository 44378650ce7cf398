//! The benchmark gate (design §3): a scenario is only useful if a driver that ignores
//! pedestrians fails it. On every shipped scenario, each of the five blind drivers
//! (`constant:ACTION`, the same action at every decision) succeeds in at most 35 % of the
//! seeds and the rule-based expert in at least 95 %. Run through the real binary on real
//! SUMO, 30 seeds per condition; the table is printed (`--nocapture`) for the record.

use std::path::Path;
use std::process::Command;

const BLIND: [&str; 5] = ["constant:idle", "constant:turn_left", "constant:turn_right", "constant:accelerate", "constant:decelerate"];
const SEEDS: u64 = 30;
const BLIND_MAX: f64 = 0.35;
const EXPERT_MIN: f64 = 0.95;

fn gate(scenarios: &[&str], dir: &Path) -> Vec<serde_json::Value> {
    let policies = std::iter::once("expert").chain(BLIND).collect::<Vec<_>>().join(",");
    let out = Command::new(env!("CARGO_BIN_EXE_crosswalk"))
        .env("CROSSWALK_HOME", env!("CARGO_MANIFEST_DIR"))
        .current_dir(dir)
        .args([
            "batch",
            "--scenario",
            &scenarios.join(","),
            "--seeds",
            &SEEDS.to_string(),
            "--policy",
            &policies,
            "--no-sessions",
            "--out",
            "gate",
        ])
        .output()
        .expect("binary runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    println!("{stdout}");
    let results: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("gate/results.json")).unwrap()).unwrap();
    results["conditions"].as_array().unwrap().clone()
}

fn check(conditions: &[serde_json::Value], scenarios: &[&str]) {
    let mut failures = Vec::new();
    for s in scenarios {
        for p in std::iter::once("expert").chain(BLIND) {
            let c = conditions.iter().find(|c| c["scenario"] == *s && c["policy"] == p).unwrap_or_else(|| panic!("no condition {s} × {p}"));
            assert_eq!(c["episodes"], SEEDS, "{s} × {p}");
            assert_eq!(c["errors"], 0, "{s} × {p}");
            let rate = c["success_rate"].as_f64().unwrap();
            // The near-miss figures come with every condition, with their intervals.
            for k in [
                "near_miss_rate",
                "near_miss_ci_low",
                "near_miss_ci_high",
                "safe_success_rate",
                "safe_success_ci_low",
                "safe_success_ci_high",
            ] {
                assert!(c[k].is_number(), "{s} × {p}: {k} missing");
            }
            assert!(c["safe_success_rate"].as_f64().unwrap() <= rate + 1e-12);
            let ok = if p == "expert" { rate >= EXPERT_MIN } else { rate <= BLIND_MAX };
            if !ok {
                failures.push(format!("{s} × {p}: {:.0} %", rate * 100.0));
            }
        }
    }
    assert!(failures.is_empty(), "outside the gate (blind ≤ 35 %, expert ≥ 95 %): {failures:?}");
}

#[test]
fn only_a_yielding_driver_passes_the_reference_scenarios() {
    let dir = tempfile::tempdir().unwrap();
    let scenarios = ["single-crossing", "three-pedestrians", "turn-back", "hesitation", "bidirectional"];
    check(&gate(&scenarios, dir.path()), &scenarios);
}

#[test]
fn only_a_yielding_driver_passes_traffic_and_occlusion() {
    let dir = tempfile::tempdir().unwrap();
    let scenarios = ["background-traffic", "vehicle-traffic", "occluded-child"];
    check(&gate(&scenarios, dir.path()), &scenarios);
}

/// The retrieval-only ablation: `knn` (the majority action of the k neighbours) with the
/// shipped bank of a scenario yields and passes it where every blind driver fails; with
/// nothing to retrieve it only drives on, and fails like one.
#[test]
fn knn_with_a_shipped_bank_yields_and_without_one_drives_blind() {
    let dir = tempfile::tempdir().unwrap();
    let run = |scenario: &str, memory: Option<&str>, out: &str| -> (serde_json::Value, std::collections::BTreeMap<String, u64>) {
        let mut args = vec!["batch", "--scenario", scenario, "--seeds", "20", "--policy", "knn", "--out", out];
        let bank;
        if let Some(m) = memory {
            bank = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("memory_store/{m}.jsonl"));
            args.extend(["--memory", bank.to_str().unwrap()]);
        }
        let o = Command::new(env!("CARGO_BIN_EXE_crosswalk"))
            .env("CROSSWALK_HOME", env!("CARGO_MANIFEST_DIR"))
            .current_dir(dir.path())
            .args(&args)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let results: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.path().join(out).join("results.json")).unwrap()).unwrap();
        let mut actions = std::collections::BTreeMap::new();
        for f in std::fs::read_dir(dir.path().join(out).join("sessions")).unwrap() {
            for r in crosswalk::session::read_session(&f.unwrap().path()).unwrap() {
                if let crosswalk::session::Record::Decision(d) = r {
                    *actions.entry(d.action.name().to_string()).or_insert(0) += 1;
                }
            }
        }
        (results["conditions"][0].clone(), actions)
    };
    for (scenario, bank) in [("single-crossing", "single-crossing"), ("turn-back", "turn-back")] {
        let (c, actions) = run(scenario, Some(bank), &format!("{scenario}-mem"));
        let rate = c["success_rate"].as_f64().unwrap();
        assert!(rate >= 0.85, "{scenario}: knn with its bank {:.0} % ({actions:?})", rate * 100.0);
        assert!(actions.get("decelerate").copied().unwrap_or(0) > 20, "{scenario}: it yields: {actions:?}");
        assert!(!actions.contains_key("turn_left") && !actions.contains_key("turn_right"), "{actions:?}");
        let (c, actions) = run(scenario, None, &format!("{scenario}-none"));
        assert!(c["success_rate"].as_f64().unwrap() <= BLIND_MAX, "{scenario}: knn without memory is blind: {c}");
        assert!(actions.keys().all(|a| a == "accelerate" || a == "idle"), "{scenario}: it only drives on: {actions:?}");
    }
}
