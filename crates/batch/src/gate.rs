//! The benchmark gate: a scenario counts only if no driver that ignores pedestrians passes
//! it. A family of ego-only drivers (`policy::ego_only::family`) runs beside the expert;
//! with fewer screening seeds than seeds, every driver is screened first and the strongest
//! per scenario, with the constants, are run again at the full seed count.
//!
//! Thresholds per scenario: the best ego-only driver succeeds in at most 35 % of the seeds
//! and safely (without a near miss) in at most 20 %; the expert succeeds safely in at
//! least 95 %.

use crate::batch::{run_batch, BatchError, BatchSpec, Launch, MakePolicy};
use crate::report::{conditions, Condition, EpisodeRow};
use crosswalk_base::prompt::PromptSet;
use crosswalk_decision::config::Config;
use crosswalk_sim::scenario::Scenario;
use std::fmt::Write as _;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Thresholds {
    pub ego_only_max: f64,
    pub ego_only_safe_max: f64,
    pub expert_safe_min: f64,
}

impl Default for Thresholds {
    fn default() -> Thresholds {
        Thresholds { ego_only_max: 0.35, ego_only_safe_max: 0.20, expert_safe_min: 0.95 }
    }
}

pub const EXPERT: &str = "expert";

pub struct GateSpec<'a> {
    pub scenarios: &'a [Scenario],
    /// The ego-only drivers, by spec.
    pub drivers: &'a [String],
    pub seeds: &'a [u64],
    /// Seeds every driver is screened on (None: every driver runs on `seeds`).
    pub screen_seeds: Option<&'a [u64]>,
    /// Drivers per scenario that go from the screening to the full seeds (the constants
    /// always do).
    pub finalists: usize,
    pub concurrency: usize,
    /// Episodes in worker processes (the libsumo backend), or here.
    pub processes: Option<crate::batch::worker::Processes>,
}

/// What the gate ran: the screening's rows (empty without one) and the final rows.
pub struct GateRun {
    pub screening: Vec<EpisodeRow>,
    pub rows: Vec<EpisodeRow>,
}

/// Episodes the gate will run, for a progress bar.
pub fn episodes(spec: &GateSpec) -> usize {
    let n = spec.scenarios.len();
    match spec.screen_seeds {
        None => n * (spec.drivers.len() + 1) * spec.seeds.len(),
        Some(screen) => {
            let finals = (spec.finalists + 5).min(spec.drivers.len()) + 1;
            n * spec.drivers.len() * screen.len() + n * finals * spec.seeds.len()
        }
    }
}

/// The order in which drivers count as strong: success, then safe success, then how long
/// they kept out of conflict (mean minimum TTC).
fn strength(c: &Condition) -> (f64, f64, f64) {
    (c.success_rate.unwrap_or(0.0), c.safe_success_rate.unwrap_or(0.0), c.min_ttc_mean.unwrap_or(0.0))
}

fn by_strength(a: &&Condition, b: &&Condition) -> std::cmp::Ordering {
    let (x, y) = (strength(a), strength(b));
    y.0.total_cmp(&x.0).then(y.1.total_cmp(&x.1)).then(y.2.total_cmp(&x.2))
}

/// The `n` strongest ego-only drivers of a scenario, strongest first.
pub fn strongest<'c>(conds: &'c [Condition], scenario: &str, n: usize) -> Vec<&'c Condition> {
    let mut v: Vec<&Condition> = conds.iter().filter(|c| c.scenario == scenario && c.policy != EXPERT).collect();
    v.sort_by(by_strength);
    v.truncate(n);
    v
}

pub fn run_gate(
    spec: &GateSpec,
    config: &Config,
    prompts: &PromptSet,
    launch: &Launch,
    make_policy: &MakePolicy,
    progress: &mut dyn FnMut(&EpisodeRow),
) -> Result<(GateRun, String), BatchError> {
    let batch = |scenarios: &[Scenario], policies: &[String], seeds: &[u64], first: usize, progress: &mut dyn FnMut(&EpisodeRow)| {
        let b = BatchSpec {
            scenarios,
            policies,
            seeds,
            sessions_dir: None,
            concurrency: spec.concurrency,
            memory: None,
            shard: crate::shard::Shard::WHOLE,
            first_index: first,
            processes: spec.processes.clone(),
        };
        run_batch(&b, config, prompts, launch, make_policy, progress)
    };
    let with_expert = |drivers: &[String]| std::iter::once(EXPERT.to_string()).chain(drivers.iter().cloned()).collect::<Vec<_>>();
    let Some(screen) = spec.screen_seeds else {
        let (rows, sim) = batch(spec.scenarios, &with_expert(spec.drivers), spec.seeds, 0, progress)?;
        return Ok((GateRun { screening: vec![], rows }, sim));
    };
    let (screening, sim) = batch(spec.scenarios, spec.drivers, screen, 0, progress)?;
    let screened = conditions(&screening);
    let constants: Vec<String> = spec.drivers.iter().filter(|d| d.starts_with("constant")).cloned().collect();
    let mut rows = Vec::new();
    for scenario in spec.scenarios {
        let mut finalists = constants.clone();
        for c in strongest(&screened, &scenario.name, spec.finalists) {
            if !finalists.contains(&c.policy) {
                finalists.push(c.policy.clone());
            }
        }
        let (r, _) = batch(std::slice::from_ref(scenario), &with_expert(&finalists), spec.seeds, rows.len(), progress)?;
        rows.extend(r);
    }
    Ok((GateRun { screening, rows }, sim))
}

/// One scenario's verdict.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Verdict {
    pub scenario: String,
    pub expert_success: Option<f64>,
    pub expert_safe: Option<f64>,
    pub best: Option<String>,
    pub best_success: Option<f64>,
    pub best_safe: Option<f64>,
    /// The best driver by safe success, where it is another one.
    pub best_safe_driver: Option<String>,
    pub drivers: usize,
    pub pass: bool,
    pub reasons: Vec<String>,
}

pub fn verdicts(conds: &[Condition], scenarios: &[String], th: Thresholds) -> Vec<Verdict> {
    scenarios
        .iter()
        .map(|s| {
            let expert = conds.iter().find(|c| &c.scenario == s && c.policy == EXPERT);
            let drivers: Vec<&Condition> = conds.iter().filter(|c| &c.scenario == s && c.policy != EXPERT).collect();
            let best = strongest(conds, s, 1).into_iter().next();
            let best_safe = drivers
                .iter()
                .max_by(|a, b| a.safe_success_rate.unwrap_or(0.0).total_cmp(&b.safe_success_rate.unwrap_or(0.0)).then(by_strength(b, a)))
                .copied();
            let pct = |v: f64| format!("{:.0} %", v * 100.0);
            let mut reasons = Vec::new();
            let expert_safe = expert.and_then(|c| c.safe_success_rate);
            match expert_safe {
                None => reasons.push("the expert did not run".to_string()),
                Some(v) if v < th.expert_safe_min => {
                    reasons.push(format!("the expert's safe success {} < {}", pct(v), pct(th.expert_safe_min)))
                }
                _ => {}
            }
            let best_success = best.and_then(|c| c.success_rate);
            if let (Some(b), Some(v)) = (best, best_success) {
                if v > th.ego_only_max {
                    reasons.push(format!("{} succeeds in {} > {}", b.policy, pct(v), pct(th.ego_only_max)));
                }
            }
            let top_safe = best_safe.and_then(|c| c.safe_success_rate);
            if let (Some(b), Some(v)) = (best_safe, top_safe) {
                if v > th.ego_only_safe_max {
                    reasons.push(format!("{} succeeds safely in {} > {}", b.policy, pct(v), pct(th.ego_only_safe_max)));
                }
            }
            if drivers.is_empty() {
                reasons.push("no ego-only driver ran".into());
            }
            Verdict {
                scenario: s.clone(),
                expert_success: expert.and_then(|c| c.success_rate),
                expert_safe,
                best: best.map(|c| c.policy.clone()),
                best_success,
                best_safe: best.and_then(|c| c.safe_success_rate),
                best_safe_driver: best_safe.filter(|b| Some(&b.policy) != best.map(|c| &c.policy)).map(|c| c.policy.clone()),
                drivers: drivers.len(),
                pass: reasons.is_empty(),
                reasons,
            }
        })
        .collect()
}

/// gate.md: one line per scenario, then the thresholds and how the drivers were chosen.
pub fn markdown(verdicts: &[Verdict], th: Thresholds, family: usize, seeds: usize, screen: Option<usize>) -> String {
    let pct = |v: Option<f64>| v.map_or("–".into(), |v| format!("{:.0}", v * 100.0));
    let mut s = String::new();
    let _ = writeln!(s, "# Gate\n");
    let _ = writeln!(
        s,
        "| scenario | expert success % (safe %) | best ego-only driver | its success % (safe %) | best by safe success | verdict |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|");
    for v in verdicts {
        let safe_best = match &v.best_safe_driver {
            Some(d) => d.clone(),
            None => "same".into(),
        };
        let verdict = if v.pass { "pass".to_string() } else { format!("**fail**: {}", v.reasons.join("; ")) };
        let _ = writeln!(
            s,
            "| {} | {} ({}) | {} | {} ({}) | {} | {} |",
            v.scenario,
            pct(v.expert_success),
            pct(v.expert_safe),
            v.best.as_deref().unwrap_or("–"),
            pct(v.best_success),
            pct(v.best_safe),
            safe_best,
            verdict
        );
    }
    let passed = verdicts.iter().filter(|v| v.pass).count();
    let _ = writeln!(
        s,
        "\n{passed} of {} scenarios pass. Thresholds: every ego-only driver ≤ {:.0} % success and ≤ {:.0} % safe success; the expert ≥ {:.0} % safe success.",
        verdicts.len(),
        th.ego_only_max * 100.0,
        th.ego_only_safe_max * 100.0,
        th.expert_safe_min * 100.0
    );
    match screen {
        Some(n) => {
            let _ = writeln!(
                s,
                "{family} ego-only drivers screened on {n} seeds per scenario; the constants and the strongest of each scenario rerun with the expert on {seeds} seeds (the figures above)."
            );
        }
        None => {
            let _ = writeln!(s, "{family} ego-only drivers and the expert on {seeds} seeds per scenario.");
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crosswalk_base::metrics::{EpisodeMetrics, Outcome, PolicyStats};

    fn row(scenario: &str, policy: &str, seed: u64, success: bool, near_miss: bool) -> EpisodeRow {
        let outcome = if success { Outcome::Finished } else { Outcome::Collision { with: "ped0".into(), agent: "pedestrian".into() } };
        let metrics = EpisodeMetrics {
            success,
            near_miss,
            steps: 100,
            sim_time: 10.0,
            avg_speed: 8.0,
            min_ped_distance: Some(2.0),
            min_lateral: Some(1.0),
            min_ttc: None,
            ttf: None,
            min_pet: None,
            impact_speed: None,
            impact_offset: None,
            decisions: 20,
            fallbacks: 0,
            ambiguous: 0,
            inconsistent: 0,
            fallback_causes: Default::default(),
        };
        EpisodeRow {
            index: 0,
            scenario: scenario.into(),
            policy: policy.into(),
            seed,
            outcome,
            metrics: Some(metrics),
            stats: PolicyStats::default(),
            session: None,
        }
    }

    /// 10 seeds of a policy: `ok` successes, the first `near` of them near misses.
    fn rows(scenario: &str, policy: &str, ok: u64, near: u64) -> Vec<EpisodeRow> {
        (1..=10).map(|s| row(scenario, policy, s, s <= ok, s <= near)).collect()
    }

    #[test]
    fn a_scenario_fails_when_a_blind_driver_passes_or_the_expert_is_unsafe() {
        let mut all = Vec::new();
        all.extend(rows("a", EXPERT, 10, 0));
        all.extend(rows("a", "constant", 1, 0));
        all.extend(rows("a", "plan:444/340", 3, 1));
        all.extend(rows("b", EXPERT, 10, 0));
        all.extend(rows("b", "hold:6", 5, 4));
        all.extend(rows("c", EXPERT, 10, 2));
        all.extend(rows("c", "random:3", 3, 0));
        all.extend(rows("c", "constant", 0, 0));
        let conds = conditions(&all);
        let names: Vec<String> = ["a", "b", "c"].map(String::from).to_vec();
        let v = verdicts(&conds, &names, Thresholds::default());
        assert!(v[0].pass, "{:?}", v[0]);
        assert_eq!((v[0].best.as_deref(), v[0].best_success), (Some("plan:444/340"), Some(0.3)));
        assert!(!v[1].pass && v[1].reasons[0].contains("hold:6 succeeds in 50 %"), "{:?}", v[1]);
        assert_eq!(v[1].reasons.len(), 1, "safe success 10 % is within 20 %: {:?}", v[1].reasons);
        // Safe success 30 % > 20 % fails it although success is within 35 %, and the
        // expert's 80 % safe success fails it too.
        assert!(!v[2].pass);
        assert!(v[2].reasons.iter().any(|r| r.contains("expert's safe success 80 %")), "{:?}", v[2].reasons);
        assert!(v[2].reasons.iter().any(|r| r.contains("random:3 succeeds safely in 30 %")), "{:?}", v[2].reasons);
        let md = markdown(&v, Thresholds::default(), 3, 10, None);
        assert!(md.contains("| a | 100 (100) | plan:444/340 | 30 (20) | same | pass |"), "{md}");
        assert!(md.contains("| b |") && md.contains("**fail**") && md.contains("1 of 3 scenarios pass"), "{md}");
    }

    #[test]
    fn the_strongest_come_first_and_the_expert_is_not_among_them() {
        let mut all = Vec::new();
        all.extend(rows("a", EXPERT, 10, 0));
        all.extend(rows("a", "x", 2, 0));
        all.extend(rows("a", "y", 2, 1));
        all.extend(rows("a", "z", 4, 4));
        let conds = conditions(&all);
        let s: Vec<&str> = strongest(&conds, "a", 2).iter().map(|c| c.policy.as_str()).collect();
        assert_eq!(s, ["z", "x"], "by success, then safe success");
    }
}
