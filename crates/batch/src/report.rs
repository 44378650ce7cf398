//! Batch results: per-seed rows, per-condition aggregates with 95% intervals, and the
//! files they are written to (results.json, episodes.csv, summary.md).

use crosswalk_base::metrics::{EpisodeMetrics, Outcome, PolicyStats};
use crosswalk_base::observe::TTC_CAP;
use crosswalk_base::stats::{mean_ci, wilson, MeanCi};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

/// One episode of a batch.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeRow {
    /// Position in the whole grid (scenario, policy, seed order).
    #[serde(default)]
    pub index: usize,
    pub scenario: String,
    pub policy: String,
    pub seed: u64,
    pub outcome: Outcome,
    pub metrics: Option<EpisodeMetrics>,
    /// Wall-time figures of the policy calls.
    #[serde(rename = "wall")]
    pub stats: PolicyStats,
    /// The session file, relative to the results folder.
    pub session: Option<String>,
}

/// Wall-time figures of a condition's policy calls (they differ from run to run).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ContractWall {
    pub latency_p50_s: Option<f64>,
    pub latency_p95_s: Option<f64>,
    pub latency_max_s: Option<f64>,
    /// Answers served from the response cache (depends on what earlier runs cached).
    pub cache_hits: u64,
    /// Requests that reached a model server: the episodes', the answers asked again and
    /// those of the passes that time the crossings (answers from the response cache, or
    /// served again from a pass, are not calls).
    pub model_calls: u64,
    /// The calls of the episodes that ran (not errors) per decision: over 1 where the
    /// passes or the asked-again answers called, 0 when every answer came from the
    /// response cache.
    pub calls_per_decision: Option<f64>,
}

/// The LLM contract of a condition: how often answers parse, why they fall back, how
/// long they take, what they cost.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LlmContract {
    pub parse_rate: Option<f64>,
    pub fallback_rate: Option<f64>,
    pub fallback_causes: BTreeMap<crosswalk_base::record::Cause, u64>,
    pub prompt_tokens_mean: Option<f64>,
    pub completion_tokens_mean: Option<f64>,
    /// Decisions by the model's confidence in their action: how many, and how many of
    /// them were in episodes that succeeded. Empty where the server gave no
    /// log-probabilities.
    pub calibration: Vec<ConfidenceBucket>,
    /// Pipelined answers asked again because the scene did not come as foreseen.
    pub asked_again: u64,
    pub wall: ContractWall,
}

/// The decisions whose confidence lies in `[low, high)` (the last bucket includes 1).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ConfidenceBucket {
    pub low: f64,
    pub high: f64,
    pub decisions: u64,
    /// Of them, in episodes that succeeded.
    pub in_successes: u64,
    pub success_rate: Option<f64>,
}

/// Where the calibration table's buckets begin.
pub const CONFIDENCE_BUCKETS: [f64; 5] = [0.0, 0.5, 0.7, 0.9, 1.0];

fn calibration(rows: &[&EpisodeRow]) -> Vec<ConfidenceBucket> {
    if rows.iter().all(|r| r.stats.confidences.is_empty()) {
        return vec![];
    }
    CONFIDENCE_BUCKETS
        .windows(2)
        .map(|w| {
            let (low, high) = (w[0], w[1]);
            let inside = |c: f64| c >= low && (c < high || (high >= 1.0 && c <= high));
            let (mut decisions, mut in_successes) = (0, 0);
            for r in rows {
                let n = r.stats.confidences.iter().filter(|&&c| inside(c)).count() as u64;
                decisions += n;
                if r.metrics.as_ref().is_some_and(|m| m.success) {
                    in_successes += n;
                }
            }
            let success_rate = (decisions > 0).then(|| in_successes as f64 / decisions as f64);
            ConfidenceBucket { low, high, decisions, in_successes, success_rate }
        })
        .collect()
}

fn contract(rows: &[&EpisodeRow], ran: &[&EpisodeMetrics]) -> LlmContract {
    let decisions: u64 = ran.iter().map(|m| m.decisions as u64).sum();
    let fallbacks: u64 = ran.iter().map(|m| m.fallbacks as u64).sum();
    let mut causes = BTreeMap::new();
    for m in ran {
        for (c, n) in &m.fallback_causes {
            *causes.entry(*c).or_insert(0) += *n as u64;
        }
    }
    let model_calls: u64 = rows.iter().map(|r| r.stats.model_calls as u64).sum();
    let ran_calls: u64 = rows.iter().filter(|r| ran_metrics(r).is_some()).map(|r| r.stats.model_calls as u64).sum();
    let mut lat: Vec<f64> = rows.iter().flat_map(|r| r.stats.latencies_ms.iter().map(|ms| ms / 1e3)).collect();
    lat.sort_by(f64::total_cmp);
    let mean_u32 = |f: &dyn Fn(&PolicyStats) -> &Vec<u32>| {
        let all: Vec<f64> = rows.iter().flat_map(|r| f(&r.stats).iter().map(|&n| n as f64)).collect();
        (!all.is_empty()).then(|| all.iter().sum::<f64>() / all.len() as f64)
    };
    LlmContract {
        parse_rate: (decisions > 0).then(|| (decisions - fallbacks) as f64 / decisions as f64),
        fallback_rate: (decisions > 0).then(|| fallbacks as f64 / decisions as f64),
        fallback_causes: causes,
        prompt_tokens_mean: mean_u32(&|s| &s.prompt_tokens),
        completion_tokens_mean: mean_u32(&|s| &s.completion_tokens),
        calibration: calibration(rows),
        asked_again: rows.iter().map(|r| r.stats.asked_again as u64).sum(),
        wall: ContractWall {
            model_calls,
            calls_per_decision: (decisions > 0).then(|| ran_calls as f64 / decisions as f64),
            latency_p50_s: crosswalk_base::stats::percentile(&lat, 50.0),
            latency_p95_s: crosswalk_base::stats::percentile(&lat, 95.0),
            latency_max_s: lat.last().copied(),
            cache_hits: rows.iter().map(|r| r.stats.cache_hits as u64).sum(),
        },
    }
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Condition {
    pub scenario: String,
    pub policy: String,
    pub episodes: usize,
    pub errors: usize,
    pub collisions: usize,
    pub timeouts: usize,
    /// Short of the finish when the scenario's time budget ran out.
    pub too_slow: usize,
    pub truncated: usize,
    /// Over every episode of the condition: an errored one counts as not successful
    /// (`errors` says how many there were).
    pub success_rate: Option<f64>,
    pub success_ci_low: Option<f64>,
    pub success_ci_high: Option<f64>,
    /// Collision-free episodes in which a pedestrian came within 1 m of the footprint or
    /// the TTC fell below 1 s, over the episodes that ran (Wilson interval).
    pub near_miss_rate: Option<f64>,
    pub near_miss_ci_low: Option<f64>,
    pub near_miss_ci_high: Option<f64>,
    /// Success without a near miss.
    pub safe_success_rate: Option<f64>,
    pub safe_success_ci_low: Option<f64>,
    pub safe_success_ci_high: Option<f64>,
    /// Over successful episodes, as in the reference.
    pub avg_speed_mean: Option<f64>,
    pub avg_speed_ci_low: Option<f64>,
    pub avg_speed_ci_high: Option<f64>,
    /// Steps to finish, over successful episodes.
    pub steps_mean: Option<f64>,
    pub steps_ci_low: Option<f64>,
    pub steps_ci_high: Option<f64>,
    pub min_ped_distance_mean: Option<f64>,
    pub min_ped_distance_ci_low: Option<f64>,
    pub min_ped_distance_ci_high: Option<f64>,
    pub min_lateral_mean: Option<f64>,
    pub min_lateral_ci_low: Option<f64>,
    pub min_lateral_ci_high: Option<f64>,
    /// Minimum TTC capped at 10 s (an episode never on a collision course counts 10 s).
    pub min_ttc_mean: Option<f64>,
    pub min_ttc_ci_low: Option<f64>,
    pub min_ttc_ci_high: Option<f64>,
    pub ttf_mean: Option<f64>,
    pub ttf_ci_low: Option<f64>,
    pub ttf_ci_high: Option<f64>,
    /// The episodes' smallest post-encroachment time (where the ego crossed a
    /// pedestrian's path), s.
    pub min_pet_mean: Option<f64>,
    pub min_pet_ci_low: Option<f64>,
    pub min_pet_ci_high: Option<f64>,
    /// The ego's speed at impact over the collisions, m/s.
    pub impact_speed_mean: Option<f64>,
    pub impact_speed_max: Option<f64>,
    pub decisions: u64,
    pub fallbacks: u64,
    pub inconsistent: u64,
    pub llm: LlmContract,
    /// The memory bank the condition retrieved from.
    pub bank: Option<crosswalk_memory::BankInfo>,
}

fn split(ci: Option<MeanCi>) -> (Option<f64>, Option<f64>, Option<f64>) {
    ci.map_or((None, None, None), |c| (Some(c.mean), Some(c.low), Some(c.high)))
}

/// The metrics of an episode that ran: one that ended in an error has none to count.
fn ran_metrics(r: &EpisodeRow) -> Option<&EpisodeMetrics> {
    r.metrics.as_ref().filter(|_| !matches!(r.outcome, Outcome::Error { .. }))
}

pub fn aggregate(scenario: &str, policy: &str, rows: &[&EpisodeRow]) -> Condition {
    let ran: Vec<&EpisodeMetrics> = rows.iter().copied().filter_map(ran_metrics).collect();
    let ok: Vec<&EpisodeMetrics> = ran.iter().copied().filter(|m| m.success).collect();
    let errors = rows.iter().filter(|r| matches!(r.outcome, Outcome::Error { .. })).count();
    // Rates count every episode: one that errored is not a success.
    let all = rows.len();
    let rate = wilson(ok.len(), all);
    let share = |n: usize| (all > 0).then(|| n as f64 / all as f64);
    let near = ran.iter().filter(|m| m.near_miss).count();
    let safe = ran.iter().filter(|m| m.safe_success()).count();
    let (near_ci, safe_ci) = (wilson(near, all), wilson(safe, all));
    let collect = |set: &[&EpisodeMetrics], f: &dyn Fn(&EpisodeMetrics) -> Option<f64>| -> Option<MeanCi> {
        mean_ci(&set.iter().filter_map(|m| f(m)).collect::<Vec<_>>())
    };
    let (avg_speed_mean, avg_speed_ci_low, avg_speed_ci_high) = split(collect(&ok, &|m| Some(m.avg_speed)));
    let (steps_mean, steps_ci_low, steps_ci_high) = split(collect(&ok, &|m| Some(m.steps as f64)));
    let (min_ped_distance_mean, min_ped_distance_ci_low, min_ped_distance_ci_high) = split(collect(&ran, &|m| m.min_ped_distance));
    let (min_lateral_mean, min_lateral_ci_low, min_lateral_ci_high) = split(collect(&ran, &|m| m.min_lateral));
    let (min_ttc_mean, min_ttc_ci_low, min_ttc_ci_high) = split(collect(&ran, &|m| Some(m.min_ttc.unwrap_or(TTC_CAP).min(TTC_CAP))));
    let (ttf_mean, ttf_ci_low, ttf_ci_high) = split(collect(&ran, &|m| m.ttf));
    let (min_pet_mean, min_pet_ci_low, min_pet_ci_high) = split(collect(&ran, &|m| m.min_pet));
    let impacts: Vec<f64> = ran.iter().filter_map(|m| m.impact_speed).collect();
    Condition {
        scenario: scenario.into(),
        policy: policy.into(),
        episodes: rows.len(),
        errors,
        collisions: rows.iter().filter(|r| matches!(r.outcome, Outcome::Collision { .. })).count(),
        timeouts: rows.iter().filter(|r| r.outcome == Outcome::Timeout).count(),
        too_slow: rows.iter().filter(|r| r.outcome == Outcome::TooSlow).count(),
        truncated: rows.iter().filter(|r| r.outcome == Outcome::Truncated).count(),
        success_rate: share(ok.len()),
        success_ci_low: rate.map(|r| r.0),
        success_ci_high: rate.map(|r| r.1),
        near_miss_rate: share(near),
        near_miss_ci_low: near_ci.map(|r| r.0),
        near_miss_ci_high: near_ci.map(|r| r.1),
        safe_success_rate: share(safe),
        safe_success_ci_low: safe_ci.map(|r| r.0),
        safe_success_ci_high: safe_ci.map(|r| r.1),
        avg_speed_mean,
        avg_speed_ci_low,
        avg_speed_ci_high,
        steps_mean,
        steps_ci_low,
        steps_ci_high,
        min_ped_distance_mean,
        min_ped_distance_ci_low,
        min_ped_distance_ci_high,
        min_lateral_mean,
        min_lateral_ci_low,
        min_lateral_ci_high,
        min_ttc_mean,
        min_ttc_ci_low,
        min_ttc_ci_high,
        ttf_mean,
        ttf_ci_low,
        ttf_ci_high,
        min_pet_mean,
        min_pet_ci_low,
        min_pet_ci_high,
        impact_speed_mean: (!impacts.is_empty()).then(|| impacts.iter().sum::<f64>() / impacts.len() as f64),
        impact_speed_max: impacts.iter().copied().reduce(f64::max),
        decisions: ran.iter().map(|m| m.decisions as u64).sum(),
        fallbacks: ran.iter().map(|m| m.fallbacks as u64).sum(),
        inconsistent: ran.iter().map(|m| m.inconsistent as u64).sum(),
        llm: contract(rows, &ran),
        bank: None,
    }
}

/// Conditions in first-seen order of (scenario, policy).
pub fn conditions(rows: &[EpisodeRow]) -> Vec<Condition> {
    let mut keys: Vec<(String, String)> = Vec::new();
    for r in rows {
        let k = (r.scenario.clone(), r.policy.clone());
        if !keys.contains(&k) {
            keys.push(k);
        }
    }
    keys.iter()
        .map(|(s, p)| {
            let rs: Vec<&EpisodeRow> = rows.iter().filter(|r| &r.scenario == s && &r.policy == p).collect();
            aggregate(s, p, &rs)
        })
        .collect()
}

#[derive(Serialize)]
struct ResultsFile<'a> {
    crosswalk_version: &'a str,
    simulator: &'a str,
    seeds: &'a [u64],
    conditions: &'a [Condition],
    wall: serde_json::Value,
}

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or("–".into(), |v| format!("{v:.digits$}"))
}

pub fn summary_markdown(conds: &[Condition]) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "| scenario | policy | episodes | success % (95% CI) | near miss % (95% CI) | safe success % (95% CI) | avg speed m/s | steps | min ped dist m | min lateral m | min TTC s | TTF s | min PET s | collisions (impact m/s mean/max) | timeouts | too slow | truncated | errors |");
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for c in conds {
        let pct = |v: Option<f64>| opt(v.map(|v| v * 100.0), 1);
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} ({}–{}) | {} ({}–{}) | {} ({}–{}) | {} | {} | {} | {} | {} | {} | {} | {} ({}/{}) | {} | {} | {} | {} |",
            c.scenario,
            c.policy,
            c.episodes,
            pct(c.success_rate),
            pct(c.success_ci_low),
            pct(c.success_ci_high),
            pct(c.near_miss_rate),
            pct(c.near_miss_ci_low),
            pct(c.near_miss_ci_high),
            pct(c.safe_success_rate),
            pct(c.safe_success_ci_low),
            pct(c.safe_success_ci_high),
            opt(c.avg_speed_mean, 2),
            opt(c.steps_mean, 0),
            opt(c.min_ped_distance_mean, 2),
            opt(c.min_lateral_mean, 2),
            opt(c.min_ttc_mean, 2),
            opt(c.ttf_mean, 2),
            opt(c.min_pet_mean, 2),
            c.collisions,
            opt(c.impact_speed_mean, 1),
            opt(c.impact_speed_max, 1),
            c.timeouts,
            c.too_slow,
            c.truncated,
            c.errors
        );
    }
    s
}

/// Per-seed rows, one JSON object a line, with everything `merge` needs to recompute
/// the results (wall-time figures under `wall`).
pub const ROWS: &str = "rows.jsonl";

/// A rows file that cannot be read or parsed (named with its line and field).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct ReadError(pub String);

/// Read the rows a batch wrote.
pub fn read_rows(dir: &Path) -> Result<Vec<EpisodeRow>, ReadError> {
    read_jsonl(&dir.join(ROWS))
}

/// One JSON object a line; errors name the file, the line and the field.
pub fn read_jsonl<T: serde::de::DeserializeOwned>(path: &Path) -> Result<Vec<T>, ReadError> {
    let text = std::fs::read_to_string(path).map_err(|e| ReadError(format!("cannot read {}: {e}", path.display())))?;
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(n, l)| {
            let de = &mut serde_json::Deserializer::from_str(l);
            serde_path_to_error::deserialize(de)
                .map_err(|e| ReadError(format!("{}:{}: {}: {}", path.display(), n + 1, e.path(), e.inner())))
        })
        .collect()
}

/// Write one JSON object a line.
pub fn write_jsonl<T: Serialize>(path: &Path, items: &[T]) -> std::io::Result<()> {
    let mut lines = String::new();
    for item in items {
        lines.push_str(&serde_json::to_string(item)?);
        lines.push('\n');
    }
    std::fs::write(path, lines)
}

/// Wall-time figures of a whole run, for results.json.
#[derive(Debug, Clone, Default)]
pub struct RunWall {
    pub elapsed_s: f64,
    /// More wall-time figures (per-endpoint counts, shard timings).
    pub extra: serde_json::Map<String, serde_json::Value>,
}

/// Write results.json, episodes.csv, summary.md and rows.jsonl into `dir`.
pub fn write_all(
    dir: &Path,
    rows: &[EpisodeRow],
    seeds: &[u64],
    simulator: &str,
    bank: Option<&crosswalk_memory::BankInfo>,
    run: &RunWall,
) -> std::io::Result<Vec<Condition>> {
    std::fs::create_dir_all(dir)?;
    let mut conds = conditions(rows);
    for c in &mut conds {
        c.bank = bank.cloned();
    }
    let results = ResultsFile {
        crosswalk_version: env!("CARGO_PKG_VERSION"),
        simulator,
        seeds,
        conditions: &conds,
        wall: {
            let mut w = serde_json::Map::new();
            w.insert("elapsed_s".into(), run.elapsed_s.into());
            w.insert("finished_unix_ms".into(), crosswalk_base::record::unix_ms().into());
            w.extend(run.extra.clone());
            serde_json::Value::Object(w)
        },
    };
    std::fs::write(dir.join("results.json"), serde_json::to_string_pretty(&results)? + "\n")?;
    write_jsonl(&dir.join(ROWS), rows)?;
    let mut w = csv::Writer::from_path(dir.join("episodes.csv"))?;
    w.write_record([
        "scenario",
        "policy",
        "seed",
        "outcome",
        "success",
        "near_miss",
        "safe_success",
        "steps",
        "sim_time",
        "avg_speed",
        "min_ped_distance",
        "min_lateral",
        "min_ttc",
        "ttf",
        "min_pet",
        "impact_speed",
        "decisions",
        "fallbacks",
        "inconsistent",
        "detail",
        "session",
    ])?;
    for r in rows {
        let m = r.metrics.as_ref();
        let f = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v:.4}"));
        let detail = match &r.outcome {
            Outcome::Collision { with, agent } => format!("{agent} {with}"),
            Outcome::Error { message } => message.lines().next().unwrap_or("").to_string(),
            _ => String::new(),
        };
        w.write_record([
            r.scenario.clone(),
            r.policy.clone(),
            r.seed.to_string(),
            r.outcome.label().to_string(),
            m.map_or(String::new(), |m| m.success.to_string()),
            m.map_or(String::new(), |m| m.near_miss.to_string()),
            m.map_or(String::new(), |m| m.safe_success().to_string()),
            m.map_or(String::new(), |m| m.steps.to_string()),
            f(m.map(|m| m.sim_time)),
            f(m.map(|m| m.avg_speed)),
            f(m.and_then(|m| m.min_ped_distance)),
            f(m.and_then(|m| m.min_lateral)),
            f(m.and_then(|m| m.min_ttc)),
            f(m.and_then(|m| m.ttf)),
            f(m.and_then(|m| m.min_pet)),
            f(m.and_then(|m| m.impact_speed)),
            m.map_or(String::new(), |m| m.decisions.to_string()),
            m.map_or(String::new(), |m| m.fallbacks.to_string()),
            m.map_or(String::new(), |m| m.inconsistent.to_string()),
            detail,
            r.session.clone().unwrap_or_default(),
        ])?;
    }
    w.flush()?;
    std::fs::write(dir.join("summary.md"), summary_markdown(&conds))?;
    Ok(conds)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(seed: u64, outcome: Outcome, speed: f64) -> EpisodeRow {
        let success = outcome == Outcome::Finished;
        let metrics = (!matches!(outcome, Outcome::Error { .. })).then_some(EpisodeMetrics {
            success,
            near_miss: seed == 2,
            steps: 200,
            sim_time: 20.0,
            avg_speed: speed,
            min_ped_distance: Some(3.0),
            min_lateral: Some(1.0),
            min_ttc: None,
            ttf: Some(3.0),
            min_pet: Some(seed as f64),
            impact_speed: matches!(outcome, Outcome::Collision { .. }).then_some(6.5),
            impact_offset: None,
            decisions: 40,
            fallbacks: 1,
            ambiguous: 0,
            inconsistent: 0,
            fallback_causes: [(crosswalk_base::record::Cause::Timeout, 1)].into(),
        });
        let stats = PolicyStats { latencies_ms: vec![100.0 * seed as f64], model_calls: 50, ..PolicyStats::default() };
        EpisodeRow { index: seed as usize, scenario: "s".into(), policy: "p".into(), seed, outcome, metrics, stats, session: None }
    }

    #[test]
    fn aggregates_exclude_errors_and_failures_where_the_reference_does() {
        let rows = vec![
            row(1, Outcome::Finished, 8.0),
            row(2, Outcome::Finished, 10.0),
            row(3, Outcome::Collision { with: "ped0".into(), agent: "pedestrian".into() }, 2.0),
            row(4, Outcome::Error { message: "SUMO died".into() }, 0.0),
            row(5, Outcome::TooSlow, 3.0),
        ];
        let c = &conditions(&rows)[0];
        assert_eq!((c.episodes, c.errors, c.collisions, c.too_slow), (5, 1, 1, 1));
        assert!((c.success_rate.unwrap() - 2.0 / 5.0).abs() < 1e-12, "the errored episode stays in the denominator");
        assert_eq!((c.impact_speed_mean, c.impact_speed_max), (Some(6.5), Some(6.5)));
        assert_eq!(c.min_pet_mean, Some((1.0 + 2.0 + 3.0 + 5.0) / 4.0));
        assert_eq!(c.avg_speed_mean, Some(9.0), "successful episodes only");
        assert_eq!(c.min_ttc_mean, Some(10.0), "never on a collision course counts the cap");
        assert_eq!(c.fallbacks, 4);
        assert_eq!(c.llm.fallback_causes[&crosswalk_base::record::Cause::Timeout], 4);
        assert_eq!(c.llm.parse_rate, Some(156.0 / 160.0));
        assert_eq!(c.llm.wall.model_calls, 250, "the errored episode's calls were made too");
        assert_eq!(c.llm.wall.calls_per_decision, Some(200.0 / 160.0), "over the episodes that ran");
        assert_eq!(c.llm.wall.latency_max_s, Some(0.5));
        assert_eq!(c.llm.wall.latency_p50_s, Some(0.3));
        assert!((c.near_miss_rate.unwrap() - 1.0 / 5.0).abs() < 1e-12, "seed 2 came close");
        assert!((c.safe_success_rate.unwrap() - 1.0 / 5.0).abs() < 1e-12);
        assert!(c.near_miss_ci_low.unwrap() < 1.0 / 5.0 && c.near_miss_ci_high.unwrap() > 1.0 / 5.0);
        let md = summary_markdown(std::slice::from_ref(c));
        assert!(md.contains("| s | p | 5 | 40.0 ("), "{md}");
        assert!(md.contains("near miss %") && md.contains("safe success %") && md.contains("| 20.0 ("), "{md}");
        assert!(
            md.contains("min PET s") && md.contains("| 1 (6.5/6.5) | 0 | 1 | 0 | 1 |"),
            "collisions, timeouts, too slow, truncated, errors: {md}"
        );
    }

    /// The calibration table counts each decision's confidence in its bucket, with the
    /// share of them in episodes that succeeded; without confidences it is empty.
    #[test]
    fn calibration_buckets_decisions_by_confidence_and_episode_success() {
        let mut ok = row(1, Outcome::Finished, 8.0);
        ok.stats.confidences = vec![0.95, 1.0, 0.6, 0.3];
        let mut hit = row(2, Outcome::Collision { with: "ped0".into(), agent: "pedestrian".into() }, 2.0);
        hit.stats.confidences = vec![0.92, 0.4, 0.45];
        let c = &conditions(&[ok.clone(), hit])[0];
        let b: Vec<(u64, u64)> = c.llm.calibration.iter().map(|b| (b.decisions, b.in_successes)).collect();
        assert_eq!(b, vec![(3, 1), (1, 1), (0, 0), (3, 2)], "{:?}", c.llm.calibration);
        assert_eq!(c.llm.calibration[0].success_rate, Some(1.0 / 3.0));
        assert_eq!(c.llm.calibration[2].success_rate, None);
        ok.stats.confidences.clear();
        assert!(conditions(&[ok])[0].llm.calibration.is_empty());
    }
}
