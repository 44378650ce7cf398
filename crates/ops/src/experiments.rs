//! Running the experiments grid: train the missing baselines, run the baselines' cells and
//! each model's (connecting its server only when this shard runs its cells), record one
//! trajectory per Exp 2 cell, and write the tables and plots (or a shard's files).

use super::setup::{save_manifest, start_run, Setup};
use crosswalk_base::error::{Context, Error, Result};
use crosswalk_batch::experiments::{self as ex, Cells, ExperimentSpec};
use crosswalk_batch::report;
use crosswalk_batch::shard::Manifest;
use crosswalk_decision::policy;
use crosswalk_llm as llm;
use crosswalk_sim::Simulator;
use std::path::PathBuf;
use std::time::Instant;

pub struct ExperimentsOptions {
    /// The model specs of the llm rows (a pool's URLs joined to its spec: `join_pools`).
    pub models: Vec<String>,
    pub spec: ExperimentSpec,
    /// Only train the missing baselines, then stop.
    pub train_only: bool,
}

/// What a run of the grid left.
#[derive(Debug, Clone, PartialEq)]
pub enum Done {
    /// The baselines' weights are in this folder (`train_only`).
    Trained { weights: PathBuf },
    /// The whole grid: the tables (table.md then latency.md) are written into `out`.
    Tables { out: PathBuf, markdown: String, seconds: f64 },
    /// One shard's files are in `out`, for `crosswalk merge`.
    Shard { label: String, out: PathBuf, seconds: f64 },
}

/// `--models` split at commas: put a pool's bare URLs back with the spec before them.
pub fn join_pools(parts: &[String]) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for p in parts {
        match out.last_mut() {
            Some(last) if p.starts_with("http://") || p.starts_with("https://") => {
                last.push(',');
                last.push_str(p);
            }
            _ => out.push(p.clone()),
        }
    }
    out
}

/// Run the grid (the shard's part of it); `say` hears the progress.
pub fn run(mut setup: Setup, o: ExperimentsOptions, say: &mut dyn FnMut(&str)) -> Result<Done> {
    let (models, spec) = (&o.models, &o.spec);
    check(&setup, &o)?;
    let started = Instant::now();
    let prompts = setup.prompts()?;
    let out = &spec.out;
    let mut sim = setup.launch(false)?;
    let missing = ex::missing_weights(&spec.weights);
    let planned = ex::plan(models, &spec.weights, &spec.seeds, &spec.llm_seeds);
    if !o.train_only {
        say(&ex::estimate(&planned, spec, &missing).1);
        if spec.shard.count > 1 && !missing.is_empty() {
            return Err(missing_in_shard(spec, &missing));
        }
    }
    ex::ensure_weights(spec, &setup.config, &setup.catalog, &mut sim, say)?;
    if o.train_only {
        return Ok(Done::Trained { weights: spec.weights.clone() });
    }
    let banks = setup.data.join("memory_store");
    let grid = ex::grid_description(models, spec, &setup.config, &prompts.dir, &banks)?;
    let mut manifest = Manifest::new("experiments", grid, spec.shard, ex::plan_jobs(&planned));
    start_run(out, &manifest, &[report::ROWS, ex::TRAJECTORIES], &[])?;
    if spec.shard.count > 1 {
        say(&format!("shard {}: {} of {} episodes", spec.shard.label(), manifest.jobs, manifest.grid_jobs));
        setup.config.llm.shard_cache = Some(out.join("cache"));
    }
    let sharded = spec.concurrency > 1 || spec.shard.count > 1;
    let processes = setup.processes(None, spec.shard.index * spec.concurrency, sharded);
    let launch = |w: usize| crosswalk_sim::launch_worker(&setup.sim(), &setup.net_dir(), spec.shard.index * spec.concurrency + w, sharded);
    let baseline_policy = |s: &str| policy::from_spec(s, None);
    let baselines: Vec<ex::Planned> = planned.iter().filter(|p| p.cell.model.is_none()).cloned().collect();
    let mut progress = ex::GridProgress::new(&planned, spec.shard, spec.llm_decisions);
    let cells = Cells {
        spec,
        config: &setup.config,
        prompts: &prompts,
        catalog: &setup.catalog,
        banks_dir: &banks,
        make_policy: &baseline_policy,
        processes: processes.clone(),
    };
    let mut results = ex::run_cells(&cells, &baselines, &launch, &mut progress, say)?;
    let mut trajectories = ex::trajectory_runs(&cells, &baselines, &mut sim);
    let mut endpoints = Vec::new();
    // One model server per model spec, connected only when the shard runs its cells.
    for model in models {
        let mine: Vec<ex::Planned> = planned.iter().filter(|p| p.cell.model.as_ref() == Some(model)).cloned().collect();
        if mine.iter().all(|p| p.owned_by(spec.shard) == 0) {
            continue;
        }
        let mut cfg = setup.config.clone();
        cfg.llm.spec = model.clone();
        // Each model its layout: the config's, or the default for that model.
        let prompts = setup.prompts_for(&cfg)?;
        say(&format!("connecting to {model} (prompt layout {})", prompts.layout_name));
        let conn = llm::connect(&cfg.llm, &setup.data)?;
        let client = conn.client.clone();
        let make = |s: &str| policy::from_spec(s, Some(&client));
        let cells = Cells {
            spec,
            config: &cfg,
            prompts: &prompts,
            catalog: &setup.catalog,
            banks_dir: &banks,
            make_policy: &make,
            processes: processes.clone(),
        };
        results.extend(ex::run_cells(&cells, &mine, &launch, &mut progress, say)?);
        trajectories.extend(ex::trajectory_runs(&cells, &mine, &mut sim));
        endpoints.extend(client.endpoint_counts());
    }
    ex::trajectory_order(&planned, &mut trajectories);
    let markdown = write_results(spec, &mut results, &trajectories)?;
    let seconds = started.elapsed().as_secs_f64();
    finish(&mut manifest, sim.version(), seconds, &endpoints, out)?;
    Ok(if spec.shard.count > 1 {
        Done::Shard { label: spec.shard.label(), out: out.clone(), seconds }
    } else {
        Done::Tables { out: out.clone(), markdown, seconds }
    })
}

/// The options a grid cannot run with: a model twice, a concurrency the machine cannot
/// give, a model spec that does not parse.
fn check(setup: &Setup, o: &ExperimentsOptions) -> Result<()> {
    super::setup::distinct("--models", &o.models)?;
    setup.check_concurrency(o.spec.concurrency)?;
    for m in &o.models {
        llm::LlmSpec::parse(m).context("--models")?;
    }
    Ok(())
}

/// The manifest of a finished run: the simulator, the wall time, the model endpoints' counts.
fn finish(manifest: &mut Manifest, simulator: String, seconds: f64, endpoints: &[llm::EndpointCount], out: &std::path::Path) -> Result<()> {
    manifest.finish(simulator, seconds);
    manifest.wall["endpoints"] = serde_json::to_value(endpoints)?;
    save_manifest(manifest, out)
}

/// A shard cannot train the baselines: every shard must read the same weights.
fn missing_in_shard(spec: &ExperimentSpec, missing: &[PathBuf]) -> Error {
    Error::bad_input(format!(
        "shard {}: the baselines' weights are missing ({}); train them once with `crosswalk experiments --train-only --weights {}` and give every shard the same --weights",
        spec.shard.label(),
        missing.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", "),
        spec.weights.display()
    ))
}

/// The shard's files (rows in grid order, trajectories), and unsharded the tables and
/// plots, whose markdown it returns (empty for a shard).
fn write_results(spec: &ExperimentSpec, results: &mut [ex::CellResult], trajectories: &[ex::Trajectory]) -> Result<String> {
    let out = &spec.out;
    let mut rows: Vec<report::EpisodeRow> = results.iter().flat_map(|r| r.rows.iter().cloned()).collect();
    rows.sort_by_key(|r| r.index);
    ex::write_shard_files(out, &rows, trajectories).with_context(|| format!("cannot write into {}", out.display()))?;
    if spec.shard.count > 1 {
        return Ok(String::new());
    }
    ex::table_order(results);
    ex::write_outputs(out, results, trajectories, spec.seeds.len(), spec.llm_seeds.len())
}

#[cfg(test)]
mod tests {
    use super::join_pools;

    #[test]
    fn pools_in_models_keep_their_urls() {
        let parts: Vec<String> =
            ["openai:m@http://a:1", "http://b:2", "local", "ollama:g@http://c:3", "https://d:4"].map(String::from).into();
        assert_eq!(join_pools(&parts), ["openai:m@http://a:1,http://b:2", "local", "ollama:g@http://c:3,https://d:4"]);
    }
}
