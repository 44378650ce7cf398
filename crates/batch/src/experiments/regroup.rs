//! The rows regrouped by cell, the trajectory runs, the shard files and their merge.

use super::*;
use crate::report::EpisodeRow;
use crate::shard::MergeError;
use crosswalk_base::error::BadInput;
use crosswalk_decision::config::Config;
use crosswalk_decision::session::MemoryRecorder;
use crosswalk_memory::{JsonlBank, Retriever};
use crosswalk_sim::Simulator;
use std::path::Path;

/// Put shard rows back into their cells (rows must cover the whole plan).
pub fn regroup(planned: &[Planned], rows: Vec<EpisodeRow>) -> Result<Vec<CellResult>, MergeError> {
    let mut results: Vec<CellResult> =
        planned.iter().map(|p| CellResult { cell: p.cell.clone(), index: p.index, rows: Vec::new() }).collect();
    for r in rows {
        let p = planned
            .iter()
            .find(|p| (p.first_index..p.first_index + p.seeds.len()).contains(&r.index))
            .ok_or_else(|| MergeError(format!("row {} ({} {} seed {}) is outside the plan", r.index, r.scenario, r.policy, r.seed)))?;
        results[p.index].rows.push(r);
    }
    for (p, res) in planned.iter().zip(&mut results) {
        res.rows.sort_by_key(|r| r.index);
        if res.rows.len() != p.seeds.len() {
            return Err(MergeError(format!(
                "cell {} ({}, {}): {} of {} episodes",
                p.index,
                p.cell.condition,
                p.cell.scenario,
                res.rows.len(),
                p.seeds.len()
            )));
        }
    }
    Ok(results)
}

/// Table order: by experiment, as the reference lists them (stable within one).
pub fn table_order(results: &mut [CellResult]) {
    results.sort_by(|a, b| a.cell.experiment.cmp(b.cell.experiment));
}

/// Trajectory plot order: the model cells' traces, then the baselines'.
pub fn trajectory_order(planned: &[Planned], t: &mut [Trajectory]) {
    t.sort_by_key(|t| (planned.get(t.cell).is_none_or(|p| p.cell.model.is_none()), t.cell));
}

/// One recorded episode (seed 1) per Exp 2 cell, for the trajectory plot; when sharded,
/// recorded by the shard that runs the cell's first job.
pub fn trajectory_runs(cells: &Cells, planned: &[Planned], sim: &mut dyn Simulator) -> Vec<Trajectory> {
    let Cells { spec, config, prompts, catalog, banks_dir, make_policy, .. } = *cells;
    let mut out = Vec::new();
    let Ok(scenario) = catalog.resolve("single-crossing") else { return out };
    for p in planned.iter().filter(|p| p.cell.experiment.starts_with('2') && spec.shard.owns(p.first_index)) {
        let Ok(mut policy) = make_policy(&p.cell.policy) else { continue };
        let bank = p.cell.memory.and_then(|b| JsonlBank::load(&banks_dir.join(format!("{b}.jsonl")), &config.memory).ok());
        let cfg = cell_config(config, spec.llm_decisions, &p.cell);
        let ctx = crosswalk_decision::episode::RunContext {
            config: &cfg,
            prompts,
            scenario: &scenario,
            memory: bank.as_ref().map(|b| b as &dyn Retriever),
        };
        let mut rec = MemoryRecorder::default();
        if crosswalk_decision::episode::run_episode(&ctx, 1, sim, policy.as_mut(), &mut rec).is_ok() {
            let label = match &p.cell.model {
                Some(m) => format!("{} ({m})", p.cell.condition),
                None => p.cell.condition.clone(),
            };
            out.push(Trajectory { cell: p.index, label, records: rec.records });
        }
    }
    out
}

/// The trajectory traces a run recorded, one JSON object a line.
pub const TRAJECTORIES: &str = "trajectories.jsonl";

/// rows.jsonl and trajectories.jsonl: what `merge` rebuilds the tables and plots from.
pub fn write_shard_files(out: &Path, rows: &[EpisodeRow], trajectories: &[Trajectory]) -> std::io::Result<()> {
    std::fs::create_dir_all(out)?;
    crate::report::write_jsonl(&out.join(crate::report::ROWS), rows)?;
    crate::report::write_jsonl(&out.join(TRAJECTORIES), trajectories)
}

/// Everything the experiments' results depend on, by part, for the shard manifest.
pub fn grid_description(
    models: &[String],
    spec: &ExperimentSpec,
    config: &Config,
    prompts_dir: &Path,
    banks_dir: &Path,
) -> Result<std::collections::BTreeMap<String, serde_json::Value>, BadInput> {
    use serde_json::json;
    let mut g = std::collections::BTreeMap::new();
    let mut model_ids = Vec::new();
    for m in models {
        model_ids.push(crate::batch::config_description(config, Some(m))?["llm"].clone());
    }
    g.insert("config".into(), crate::batch::config_description(config, None)?);
    g.insert("models".into(), json!(models));
    g.insert("model_ids".into(), json!(model_ids));
    g.insert("seeds".into(), json!(spec.seeds));
    g.insert("llm_seeds".into(), json!(spec.llm_seeds));
    g.insert("llm_decisions".into(), json!(spec.llm_decisions));
    g.insert("weights_dir".into(), json!(spec.weights.display().to_string()));
    let mut weights = serde_json::Map::new();
    for (algo, scenario) in BASELINES {
        let p = weights_path(&spec.weights, algo, scenario);
        for f in [p.clone(), p.with_extension("json")] {
            let bytes = std::fs::read(&f).map_err(|e| BadInput(format!("cannot read {}: {e}", f.display())))?;
            weights.insert(
                f.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default(),
                json!(crate::shard::sha256_hex(&bytes)),
            );
        }
    }
    g.insert("weights".into(), serde_json::Value::Object(weights));
    g.insert(
        "memory_store".into(),
        json!(crate::shard::hash_dir(banks_dir).map_err(|e| BadInput(format!("cannot read {}: {e}", banks_dir.display())))?),
    );
    g.insert(
        "prompts".into(),
        json!(crate::shard::hash_dir(prompts_dir).map_err(|e| BadInput(format!("cannot read {}: {e}", prompts_dir.display())))?),
    );
    Ok(g)
}

/// Combine checked `experiments` shards into `out`: the same table, CSV and plots as
/// one unsharded run. Returns table.md and latency.md.
pub fn merge(shards: &[crate::shard::ShardDir], out: &Path) -> Result<String, crate::shard::MergeError> {
    let first = &shards.first().ok_or_else(|| MergeError("no shards to merge".into()))?.manifest;
    let part = |k: &str| first.grid.get(k).cloned().unwrap_or_default();
    let bad = |k: &str| MergeError(format!("{}: the manifest's grid has no valid `{k}`", shards[0].dir.display()));
    let models: Vec<String> = serde_json::from_value(part("models")).map_err(|_| bad("models"))?;
    let seeds: Vec<u64> = serde_json::from_value(part("seeds")).map_err(|_| bad("seeds"))?;
    let llm_seeds: Vec<u64> = serde_json::from_value(part("llm_seeds")).map_err(|_| bad("llm_seeds"))?;
    let weights: String = serde_json::from_value(part("weights_dir")).map_err(|_| bad("weights_dir"))?;
    let planned = plan(&models, Path::new(&weights), &seeds, &llm_seeds);
    if plan_jobs(&planned) != first.grid_jobs {
        return Err(MergeError(format!("the shards' grid has {} episodes but this build plans {}", first.grid_jobs, plan_jobs(&planned))));
    }
    let rows = crate::shard::collect_rows(shards)?;
    let mut trajectories = Vec::new();
    for s in shards {
        trajectories.extend(crate::report::read_jsonl::<Trajectory>(&s.dir.join(TRAJECTORIES)).map_err(|e| MergeError(e.0))?);
    }
    trajectory_order(&planned, &mut trajectories);
    crate::shard::prepare_out(out, &shards[0])?;
    let io = |e: std::io::Error| MergeError(format!("cannot write into {}: {e}", out.display()));
    write_shard_files(out, &rows, &trajectories).map_err(io)?;
    let mut results = regroup(&planned, rows)?;
    table_order(&mut results);
    let md = write_outputs(out, &results, &trajectories, seeds.len(), llm_seeds.len()).map_err(|e| MergeError(e.to_string()))?;
    let mut cached = 0;
    for s in shards {
        cached += crate::shard::link_tree(&s.dir.join("cache"), &out.join("cache")).map_err(io)?;
    }
    first.merged(serde_json::json!({ "merged_from": shards.len(), "cached_answers": cached })).write(out).map_err(io)?;
    Ok(md)
}
