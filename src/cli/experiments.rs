//! `crosswalk experiments`: the reference table (Exp 1–4) regenerated — models × memory
//! off/on × baselines — with a latency table and plots; shardable like `batch`.

use super::common::{save_manifest, shard_arg, shard_out, start_run, Common, Setup};
use clap::Args;
use crosswalk::error::{Context, Error, Result};
use crosswalk::experiments as ex;
use crosswalk::llm;
use crosswalk::policy;
use crosswalk::report;
use crosswalk::shard::{Manifest, Shard};
use crosswalk::sim::{Simulator, SumoSim};
use std::path::PathBuf;
use std::time::Instant;

#[derive(Args)]
pub struct ExperimentsArgs {
    /// 10 seeds, short training, 3 seeds per model row (whole episodes; about 10 min with
    /// the local model here).
    #[arg(long)]
    quick: bool,
    /// Models for the llm rows (each a --llm spec); a pool's further servers follow
    /// its spec as bare URLs: openai:m@http://a:8080,http://b:8080,local.
    #[arg(long, value_delimiter = ',', default_value = "local")]
    models: Vec<String>,
    /// Seeds per condition (default 50, or 10 with --quick).
    #[arg(long)]
    seeds: Option<u64>,
    /// Seeds per model condition (default: --seeds, or 3 with --quick).
    #[arg(long)]
    llm_seeds: Option<u64>,
    /// Training steps per baseline (default 200000, or 2000 with --quick).
    #[arg(long)]
    train_steps: Option<u64>,
    /// Stop each LLM episode after N decisions (default: whole episodes).
    #[arg(long)]
    llm_decisions: Option<u32>,
    #[arg(long, default_value_t = 1)]
    concurrency: usize,
    #[arg(long, default_value = "results/experiments")]
    out: PathBuf,
    /// Folder of the trained baselines (default OUT/weights): reused when there,
    /// trained into otherwise. Shards of one grid must share it.
    #[arg(long)]
    weights: Option<PathBuf>,
    /// Run only shard I of N (0-based) into OUT/shard-III-of-NNN (default: from
    /// $SLURM_ARRAY_TASK_ID or $JOB_COMPLETION_INDEX, with $CROSSWALK_SHARDS); merge
    /// with `crosswalk merge`. The weights must exist: train them first with --train-only.
    #[arg(long, value_name = "I/N")]
    shard: Option<String>,
    /// Only train the missing baselines into --weights, then stop (the first job of a
    /// sharded run).
    #[arg(long)]
    train_only: bool,
    #[command(flatten)]
    common: Common,
}

/// `--models` is split at commas: put a pool's bare URLs back with the spec before them.
fn join_pools(parts: &[String]) -> Vec<String> {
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

pub fn exec(a: &ExperimentsArgs) -> Result<()> {
    let models = join_pools(&a.models);
    for m in &models {
        llm::LlmSpec::parse(m).context("--models")?;
    }
    let mut setup = Setup::new(&a.common)?;
    let prompts = setup.prompts()?;
    let shard = shard_arg(a.shard.as_deref())?;
    let out = &shard_out(&a.out, shard);
    let spec = ex::ExperimentSpec {
        out: out.clone(),
        weights: a.weights.clone().unwrap_or_else(|| a.out.join("weights")),
        seeds: (1..=a.seeds.unwrap_or(if a.quick { 10 } else { 50 })).collect(),
        llm_seeds: (1..=a.llm_seeds.or(if a.quick { None } else { a.seeds }).unwrap_or(if a.quick { 3 } else { 50 })).collect(),
        train_steps: a.train_steps.unwrap_or(if a.quick { 2000 } else { 200_000 }),
        llm_decisions: a.llm_decisions,
        concurrency: a.concurrency.max(1),
        shard: shard.unwrap_or(Shard::WHOLE),
    };
    let started = Instant::now();
    let mut say = |m: &str| eprintln!("[{:>6.1} s] {m}", started.elapsed().as_secs_f64());
    let mut sim = setup.launch(false)?;
    let missing = ex::missing_weights(&spec.weights);
    let planned = ex::plan(&models, &spec.weights, &spec.seeds, &spec.llm_seeds);
    if !a.train_only {
        say(&ex::estimate(&planned, &spec, &missing).1);
    }
    if spec.shard.count > 1 && !a.train_only && !missing.is_empty() {
        return Err(Error::bad_input(format!(
            "shard {}: the baselines' weights are missing ({}); train them once with `crosswalk experiments --train-only --weights {}` and give every shard the same --weights",
            spec.shard.label(),
            missing.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", "),
            spec.weights.display()
        )));
    }
    ex::ensure_weights(&spec, &setup.config, &setup.catalog, &mut sim, &mut say)?;
    if a.train_only {
        println!("baseline weights in {}", spec.weights.display());
        return Ok(());
    }
    let banks = setup.data.join("memory_store");
    let grid = ex::grid_description(&models, &spec, &setup.config, &prompts.dir, &banks)?;
    let mut manifest = Manifest::new("experiments", grid, spec.shard, ex::plan_jobs(&planned));
    start_run(out, &manifest, &[report::ROWS, ex::TRAJECTORIES], &[])?;
    if spec.shard.count > 1 {
        say(&format!("shard {}: {} of {} episodes", spec.shard.label(), manifest.jobs, manifest.grid_jobs));
        setup.config.llm.shard_cache = Some(out.join("cache"));
    }
    let mut results = Vec::new();
    let launch = |w: usize| {
        SumoSim::launch_worker(
            &setup.config,
            &setup.net_dir(),
            spec.shard.index * spec.concurrency + w,
            spec.concurrency > 1 || spec.shard.count > 1,
        )
    };
    let baseline_policy = |s: &str| policy::from_spec(s, None);
    let baselines: Vec<ex::Planned> = planned.iter().filter(|p| p.cell.model.is_none()).cloned().collect();
    let mut grid_progress = ex::GridProgress::new(&planned, spec.shard, spec.llm_decisions);
    results.extend(ex::run_cells(
        &spec,
        &setup.config,
        &prompts,
        &setup.catalog,
        &banks,
        &baselines,
        &launch,
        &baseline_policy,
        &mut grid_progress,
        &mut say,
    )?);
    let mut trajectories =
        ex::trajectory_runs(&spec, &baselines, &setup.config, &prompts, &setup.catalog, &banks, &mut sim, &baseline_policy);
    let mut endpoints = Vec::new();
    // One model server per model spec, connected only when the shard runs its cells.
    for model in &models {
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
        results.extend(ex::run_cells(&spec, &cfg, &prompts, &setup.catalog, &banks, &mine, &launch, &make, &mut grid_progress, &mut say)?);
        trajectories.extend(ex::trajectory_runs(&spec, &mine, &cfg, &prompts, &setup.catalog, &banks, &mut sim, &make));
        endpoints.extend(client.endpoint_counts());
    }
    let mut rows: Vec<report::EpisodeRow> = results.iter().flat_map(|r| r.rows.iter().cloned()).collect();
    rows.sort_by_key(|r| r.index);
    ex::trajectory_order(&planned, &mut trajectories);
    ex::write_shard_files(out, &rows, &trajectories).with_context(|| format!("cannot write into {}", out.display()))?;
    if spec.shard.count == 1 {
        ex::table_order(&mut results);
        let md = ex::write_outputs(out, &results, &trajectories, spec.seeds.len(), spec.llm_seeds.len())?;
        print!("{md}");
    }
    manifest.simulator = sim.version();
    manifest.finished = true;
    manifest.wall["elapsed_s"] = started.elapsed().as_secs_f64().into();
    manifest.wall["endpoints"] = serde_json::to_value(&endpoints)?;
    save_manifest(&manifest, out)?;
    if spec.shard.count > 1 {
        println!(
            "shard {} written to {} in {:.0} s; merge the shards with `crosswalk merge {} --out DIR`",
            spec.shard.label(),
            out.display(),
            started.elapsed().as_secs_f64(),
            a.out.display()
        );
    } else {
        println!("written to {} in {:.0} s", out.display(), started.elapsed().as_secs_f64());
    }
    Ok(())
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
