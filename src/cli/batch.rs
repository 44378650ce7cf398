//! `crosswalk batch`: scenarios × policies × seeds, with results.json, episodes.csv and
//! summary.md (one shard of the grid with --shard).

use super::common::{progress_bar, save_manifest, shard_arg, shard_out, start_run, Common, PolicyArgs};
use clap::Args;
use crosswalk::batch::{run_batch, seeds, BatchSpec};
use crosswalk::error::{Context, Error, Result};
use crosswalk::metrics::Outcome;
use crosswalk::policy;
use crosswalk::report;
use crosswalk::scenario::Scenario;
use crosswalk::shard::{Manifest, Shard};
use crosswalk::sim::SumoSim;
use std::path::PathBuf;
use std::time::Instant;

#[derive(Args)]
pub struct BatchArgs {
    /// Comma-separated scenario names or TOML paths.
    #[arg(long, value_delimiter = ',', default_value = "single-crossing")]
    scenario: Vec<String>,
    /// Seeds 1..=N (default 50).
    #[arg(long)]
    seeds: Option<u64>,
    /// Seeds A..=B, e.g. 1001-1100.
    #[arg(long)]
    seed_range: Option<String>,
    /// Comma-separated policies: expert; ego-only drivers (constant, constant:ACTION,
    /// plan:PREFIX/CYCLE with actions as digits 0-4, hold:SPEED, random:SEED); knn (the
    /// majority of the --memory neighbours), llm, replay:SESSION.jsonl, dqn:FILE,
    /// dueling:FILE, rpf:FILE
    #[arg(long, value_delimiter = ',', default_value = "expert")]
    policy: Vec<String>,
    #[command(flatten)]
    policy_args: PolicyArgs,
    /// Episodes at once, each with its own SUMO (sharing the model server's slots).
    #[arg(long, default_value_t = 1)]
    concurrency: usize,
    #[arg(long, default_value = "results")]
    out: PathBuf,
    /// Do not write a session file per episode.
    #[arg(long)]
    no_sessions: bool,
    /// Run only shard I of N (0-based) of the grid, into OUT/shard-III-of-NNN; merge the
    /// shards with `crosswalk merge`. Default: from $SLURM_ARRAY_TASK_ID or
    /// $JOB_COMPLETION_INDEX, with the count from $CROSSWALK_SHARDS or
    /// $SLURM_ARRAY_TASK_COUNT.
    #[arg(long, value_name = "I/N")]
    shard: Option<String>,
    #[command(flatten)]
    common: Common,
}

pub fn exec(a: &BatchArgs) -> Result<()> {
    let mut setup = a.common.setup()?;
    let seeds = seeds(a.seeds, a.seed_range.as_deref())?;
    let shard = shard_arg(a.shard.as_deref())?;
    let out = &shard_out(&a.out, shard);
    let shard = shard.unwrap_or(Shard::WHOLE);
    if a.concurrency == 0 {
        return Err(Error::bad_input("--concurrency must be at least 1"));
    }
    let policies = &a.policy;
    let scenarios: Vec<Scenario> = a.scenario.iter().map(|s| setup.catalog.resolve(s)).collect::<Result<_, _>>()?;
    setup.options(&a.policy_args.options());
    let prompts = setup.prompts()?;
    if shard.count > 1 {
        // The shard's own response cache; answers already in the shared one are reused.
        setup.config.llm.shard_cache = Some(out.join("cache"));
    }
    let connection = setup.policies(policies, &a.policy_args.options())?;
    let client = connection.as_ref().map(|c| c.client.clone());
    let memory = setup.memory(&a.policy_args.memory)?;
    let grid_jobs = scenarios.len() * policies.len() * seeds.len();
    let total = shard.owned_in(0..grid_jobs) as u64;
    let bar = progress_bar(total, "{pos}/{len} episodes  {elapsed} elapsed, ETA {eta}  {msg}");
    let started = Instant::now();
    let spec = BatchSpec {
        scenarios: &scenarios,
        policies,
        seeds: &seeds,
        sessions_dir: (!a.no_sessions).then(|| out.join("sessions")),
        concurrency: a.concurrency,
        memory: memory.as_deref(),
        shard,
        first_index: 0,
    };
    let grid = crosswalk::batch::grid_description(&spec, &setup.config, &prompts.dir)?;
    let mut manifest = Manifest::new("batch", grid, shard, grid_jobs);
    // A rerun of a killed shard starts it again from a clean folder; a shard's folder is
    // its own, so its old sessions go too.
    let stale_dirs: &[&str] = if shard.count > 1 { &["sessions"] } else { &[] };
    start_run(out, &manifest, &[report::ROWS, "results.json", "episodes.csv", "summary.md"], stale_dirs)?;
    if shard.count > 1 {
        eprintln!("shard {} of the grid: {total} of {grid_jobs} episodes, into {}", shard.label(), out.display());
    }
    // Shards that share a node (and are not bound to cores by the engine) spread over it.
    let concurrency = a.concurrency;
    let launch = |worker: usize| {
        SumoSim::launch_worker(&setup.config, &setup.net_dir(), shard.index * concurrency + worker, concurrency > 1 || shard.count > 1)
    };
    let make_policy = |spec: &str| policy::from_spec(spec, client.as_ref());
    let mut errors = 0;
    let mut progress = |row: &report::EpisodeRow| {
        if let Outcome::Error { message } = &row.outcome {
            errors += 1;
            bar.println(format!("{} {} seed {}: error: {}", row.scenario, row.policy, row.seed, message.lines().next().unwrap_or("")));
        }
        bar.set_message(format!("{} {} seed {}: {}", row.scenario, row.policy, row.seed, row.outcome.label()));
        bar.inc(1);
    };
    let (rows, simulator) = run_batch(&spec, &setup.config, &prompts, &launch, &make_policy, &mut progress)?;
    bar.finish_and_clear();
    let bank = memory.as_ref().map(|m| m.info());
    let mut wall = report::RunWall { elapsed_s: started.elapsed().as_secs_f64(), ..Default::default() };
    if let Some(c) = &client {
        let endpoints = serde_json::to_value(c.endpoint_counts())?;
        wall.extra.insert("endpoints".into(), endpoints.clone());
        manifest.wall["endpoints"] = endpoints;
    }
    let conds = report::write_all(out, &rows, &seeds, &simulator, bank.as_ref(), &wall)
        .with_context(|| format!("cannot write results into {}", out.display()))?;
    manifest.simulator = simulator.clone();
    manifest.finished = true;
    manifest.wall["elapsed_s"] = wall.elapsed_s.into();
    save_manifest(&manifest, out)?;
    print!("{}", report::summary_markdown(&conds));
    println!(
        "{} episodes in {:.1} s ({simulator}); results in {}",
        rows.len(),
        started.elapsed().as_secs_f64(),
        out.join("results.json").display()
    );
    if errors > 0 {
        println!("{errors} episode(s) ended in an error; see episodes.csv");
    }
    Ok(())
}
