//! Running a batch: scenarios × policies × seeds (one shard of the grid, with a shard), each
//! episode on its own SUMO, into results.json, episodes.csv, summary.md and the sessions;
//! the shard's manifest says what ran and whether it finished.

use super::setup::{distinct, save_manifest, start_run, PolicyOptions, Setup};
use crosswalk_base::error::{Context, Result};
use crosswalk_base::metrics::Outcome;
use crosswalk_batch::batch::{grid_description, run_batch, BatchSpec};
use crosswalk_batch::report::{self, EpisodeRow};
use crosswalk_batch::shard::{Manifest, Shard};
use crosswalk_decision::policy;
use crosswalk_sim::scenario::Scenario;
use std::path::PathBuf;
use std::time::Instant;

pub struct BatchOptions {
    pub scenarios: Vec<String>,
    pub policies: Vec<String>,
    pub seeds: Vec<u64>,
    pub policy: PolicyOptions,
    /// Few-shot examples from this bank (a directory or a JSONL file).
    pub memory: Option<PathBuf>,
    pub concurrency: usize,
    /// Where this shard writes (OUT, or OUT/shard-III-of-NNN).
    pub out: PathBuf,
    pub sessions: bool,
    pub shard: Shard,
}

/// What a batch tells as it runs.
pub enum BatchEvent<'r> {
    /// A shard of the grid starts: its episodes of the grid's.
    Shard { label: String, episodes: usize, grid: usize },
    /// An episode finished (in finishing order).
    Row(&'r EpisodeRow),
}

/// What a batch left.
pub struct BatchDone {
    pub episodes: usize,
    /// Episodes that ended in an error (see episodes.csv).
    pub errors: usize,
    pub seconds: f64,
    pub simulator: String,
    /// summary.md's text.
    pub summary: String,
    pub results: PathBuf,
}

/// The episodes of the grid this shard runs.
pub fn shard_episodes(o: &BatchOptions) -> usize {
    o.shard.owned_in(0..o.scenarios.len() * o.policies.len() * o.seeds.len())
}

pub fn run(mut setup: Setup, o: &BatchOptions, tell: &mut dyn FnMut(BatchEvent)) -> Result<BatchDone> {
    setup.check_concurrency(o.concurrency)?;
    distinct("--scenario", &o.scenarios)?;
    distinct("--policy", &o.policies)?;
    distinct("seeds", &o.seeds)?;
    let (out, shard) = (&o.out, o.shard);
    let scenarios: Vec<Scenario> = setup.resolve(&o.scenarios)?;
    setup.options(&o.policy);
    let prompts = setup.prompts()?;
    if shard.count > 1 {
        // The shard's own response cache; answers already in the shared one are reused.
        setup.config.llm.shard_cache = Some(out.join("cache"));
    }
    let connection = setup.policies(&o.policies, &o.policy)?;
    let client = connection.as_ref().map(|c| c.client.clone());
    let memory = setup.memory(&o.memory)?;
    let grid_jobs = scenarios.len() * o.policies.len() * o.seeds.len();
    let started = Instant::now();
    let spec = BatchSpec {
        scenarios: &scenarios,
        policies: &o.policies,
        seeds: &o.seeds,
        sessions_dir: o.sessions.then(|| out.join("sessions")),
        concurrency: o.concurrency,
        memory: memory.as_deref(),
        shard,
        first_index: 0,
        processes: setup.processes(o.memory.as_deref(), shard.index * o.concurrency, o.concurrency > 1 || shard.count > 1),
    };
    let grid = grid_description(&spec, &setup.config, &prompts.dir)?;
    let mut manifest = Manifest::new("batch", grid, shard, grid_jobs);
    // A batch owns what it writes into its folder: a rerun (or a killed shard's restart)
    // replaces all of it, sessions too, so no old session is counted or merged with the
    // new grid. The response cache stays.
    start_run(out, &manifest, &[report::ROWS, "results.json", "episodes.csv", "summary.md"], &["sessions"])?;
    if shard.count > 1 {
        tell(BatchEvent::Shard { label: shard.label(), episodes: shard_episodes(o), grid: grid_jobs });
    }
    // Shards that share a node (and are not bound to cores by the engine) spread over it.
    let concurrency = o.concurrency;
    let launch = |worker: usize| {
        crosswalk_sim::launch_worker(&setup.sim(), &setup.net_dir(), shard.index * concurrency + worker, concurrency > 1 || shard.count > 1)
    };
    let make_policy = |spec: &str| policy::from_spec(spec, client.as_ref());
    let mut errors = 0;
    let mut progress = |row: &EpisodeRow| {
        errors += matches!(row.outcome, Outcome::Error { .. }) as usize;
        tell(BatchEvent::Row(row));
    };
    let (rows, simulator) = run_batch(&spec, &setup.config, &prompts, &launch, &make_policy, &mut progress)?;
    let bank = memory.as_ref().map(|m| m.info());
    let mut wall = report::RunWall { elapsed_s: started.elapsed().as_secs_f64(), ..Default::default() };
    if let Some(c) = &client {
        let endpoints = serde_json::to_value(c.endpoint_counts())?;
        wall.extra.insert("endpoints".into(), endpoints.clone());
        manifest.wall["endpoints"] = endpoints;
    }
    let conds = report::write_all(out, &rows, &o.seeds, &simulator, bank.as_ref(), &wall)
        .with_context(|| format!("cannot write results into {}", out.display()))?;
    manifest.finish(simulator.clone(), wall.elapsed_s);
    save_manifest(&manifest, out)?;
    let summary = report::summary_markdown(&conds);
    Ok(BatchDone {
        episodes: rows.len(),
        errors,
        seconds: started.elapsed().as_secs_f64(),
        simulator,
        summary,
        results: out.join("results.json"),
    })
}
