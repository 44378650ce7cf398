//! `crosswalk experiments`: the grid of the reference experiments (Exp 1–4) with the
//! available models, memory off and on, and the RL baselines; one row per reference cell
//! with our value, its 95% interval and the reference value, a latency table, and SVG
//! plots.

use crate::batch::{run_batch, BatchSpec, Launch, MakePolicy};
use crate::report::EpisodeRow;
use crate::shard::MergeError;
use crate::train::{agent, env::LearnEnv};
use crosswalk_base::error::{BadInput, Context, Error};
use crosswalk_base::prompt::PromptSet;
use crosswalk_decision::config::Config;
use crosswalk_decision::session::{MemoryRecorder, Record};
use crosswalk_learn::net::Algo;
use crosswalk_memory::{JsonlBank, Retriever};
use crosswalk_sim::scenario::Catalog;
use crosswalk_sim::Simulator;
use std::path::{Path, PathBuf};

mod tables;

pub use tables::{plot_metric, plot_trajectories, write_outputs, write_tables};

/// One row of the reference table.
#[derive(Debug, Clone)]
pub struct Cell {
    pub experiment: &'static str,
    pub condition: String,
    pub scenario: &'static str,
    /// A policy spec (llm, dqn:FILE, ...), filled in when run.
    pub policy: String,
    /// The model behind `llm`, for the table.
    pub model: Option<String>,
    pub memory: Option<&'static str>,
    pub paper_model: &'static str,
    /// The reference's figure, where it reports one.
    pub paper: Option<f64>,
}

/// A policy as the tables name it: without the weights file of a trained baseline.
fn policy_name(spec: &str) -> String {
    match crosswalk_decision::policy::spec_file(spec) {
        Some(_) => spec.split(':').next().unwrap_or("").to_string(),
        None => spec.to_string(),
    }
}

/// Reference success rates (design §7) for a reference model name.
fn paper_llm(model: &str) -> (&'static str, [f64; 3]) {
    // (no memory, memory) on seen single-pedestrian, then three pedestrians with memory.
    match model {
        m if m.contains("qwen3") => ("qwen3:1.7b", [74.0, 92.0, 76.0]),
        m if m.contains("llama3.2") => ("llama3.2:1b", [76.0, 68.0, 68.0]),
        _ => ("gemma3:1b", [72.0, 96.0, 88.0]),
    }
}

/// A row of the table; `paper` is the reference model's name and figure.
fn cell(
    experiment: &'static str,
    condition: &str,
    scenario: &'static str,
    policy: &str,
    model: Option<&str>,
    memory: Option<&'static str>,
    paper: (&'static str, Option<f64>),
) -> Cell {
    Cell {
        experiment,
        condition: condition.into(),
        scenario,
        policy: policy.into(),
        model: model.map(String::from),
        memory,
        paper_model: paper.0,
        paper: paper.1,
    }
}

/// The rows of the grid, experiment by experiment.
pub fn cells(models: &[String]) -> Vec<Cell> {
    let mut v = gate_cells();
    v.extend(unseen_cells(models));
    v.extend(seen_cells(models));
    v.extend(three_pedestrian_cells(models));
    v.extend(turn_back_cells(models));
    v
}

/// The gate every scenario must pass (design §3): the rule-based expert and the five
/// blind drivers on the table's main scenario, so each figure below has its floor.
fn gate_cells() -> Vec<Cell> {
    let mut v = vec![cell("0 gate", "rule-based expert (yields)", "single-crossing", "expert", None, None, ("–", None))];
    for blind in crosswalk_decision::policy::Constant::all() {
        let cond = format!("blind: always {}", blind.0.name());
        v.push(cell("0 gate", &cond, "single-crossing", &blind.spec(), None, None, ("–", None)));
    }
    v
}

/// Exp 1: a single pedestrian, unseen (no memory; the RL baselines trained elsewhere).
fn unseen_cells(models: &[String]) -> Vec<Cell> {
    const EXP: &str = "1 unseen single ped";
    let mut v: Vec<Cell> =
        models.iter().map(|m| cell(EXP, "LLM, no memory", "single-crossing", "llm", Some(m), None, ("gemma3:27b", Some(68.0)))).collect();
    let trained = "(trained on vehicle traffic)";
    v.push(cell(
        EXP,
        &format!("Dueling DQN {trained}"),
        "single-crossing",
        "dueling@vehicle-traffic",
        None,
        None,
        ("Dueling DQN", Some(17.7)),
    ));
    v.push(cell(EXP, &format!("RPF {trained}"), "single-crossing", "rpf@vehicle-traffic", None, None, ("RPF", Some(42.8))));
    v
}

/// Exp 2: a single pedestrian, seen: memory off and on, DQN, and retrieval alone.
fn seen_cells(models: &[String]) -> Vec<Cell> {
    const EXP: &str = "2 seen single ped";
    let mut v = Vec::new();
    for m in models {
        let (pm, p) = paper_llm(m);
        v.push(cell(EXP, "LLM, no memory", "single-crossing", "llm", Some(m), None, (pm, Some(p[0]))));
        v.push(cell(
            EXP,
            "LLM, memory (single-crossing bank)",
            "single-crossing",
            "llm",
            Some(m),
            Some("single-crossing"),
            (pm, Some(p[1])),
        ));
    }
    v.push(cell(
        EXP,
        "DQN (trained on single crossing)",
        "single-crossing",
        "dqn@single-crossing",
        None,
        None,
        ("DQN (200k steps)", Some(82.0)),
    ));
    // Retrieval alone: what a model adds beyond its memory is its row minus this one.
    let knn = "kNN vote of the single-crossing bank (no model)";
    v.push(cell(EXP, knn, "single-crossing", "knn", None, Some("single-crossing"), ("–", None)));
    v
}

/// Exp 3: three pedestrians with the single-pedestrian memory.
fn three_pedestrian_cells(models: &[String]) -> Vec<Cell> {
    const EXP: &str = "3 three peds";
    let mut v: Vec<Cell> = models
        .iter()
        .map(|m| {
            let (pm, p) = paper_llm(m);
            cell(EXP, "LLM, single-ped memory", "three-pedestrians", "llm", Some(m), Some("single-crossing"), (pm, Some(p[2])))
        })
        .collect();
    v.push(cell(EXP, "DQN (trained on single crossing)", "three-pedestrians", "dqn@single-crossing", None, None, ("DQN", Some(92.0))));
    v
}

/// Exp 4: the turn-back memory on turn-back, hesitation and bidirectional crossings.
fn turn_back_cells(models: &[String]) -> Vec<Cell> {
    const EXP: &str = "4 turn-back memory";
    let knn = "kNN vote of the turn-back bank (no model)";
    let mut v = vec![cell(EXP, knn, "turn-back", "knn", None, Some("turn-back"), ("–", None))];
    for m in models {
        for (scenario, paper) in [("turn-back", 94.0), ("hesitation", 82.0), ("bidirectional", 90.0)] {
            v.push(cell(EXP, "LLM, turn-back memory", scenario, "llm", Some(m), Some("turn-back"), ("gemma3:1b", Some(paper))));
        }
    }
    v
}

pub struct ExperimentSpec {
    pub out: PathBuf,
    /// Trained baselines are read from (and, unsharded, written to) here; default
    /// OUT/weights.
    pub weights: PathBuf,
    pub seeds: Vec<u64>,
    /// Seeds for the model rows (a small CPU model is slow).
    pub llm_seeds: Vec<u64>,
    pub train_steps: u64,
    /// Decisions per LLM episode (None: whole episodes).
    pub llm_decisions: Option<u32>,
    pub concurrency: usize,
    /// The part of the grid to run.
    pub shard: crate::shard::Shard,
}

/// A cell of the grid with its place: its jobs (one per seed) are numbered from
/// `first_index` in the whole grid, in plan order.
#[derive(Debug, Clone)]
pub struct Planned {
    /// Position in the plan.
    pub index: usize,
    pub cell: Cell,
    pub first_index: usize,
    pub seeds: Vec<u64>,
}

impl Planned {
    /// How many of this cell's jobs `shard` runs.
    pub fn owned_by(&self, shard: crate::shard::Shard) -> usize {
        shard.owned_in(self.first_index..self.first_index + self.seeds.len())
    }
}

/// One evaluated cell (the rows of the shard's jobs only, when sharded).
pub struct CellResult {
    pub cell: Cell,
    pub index: usize,
    pub rows: Vec<EpisodeRow>,
}

/// An ego/pedestrian trace for the trajectory plot, from the cell it belongs to.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct Trajectory {
    pub cell: usize,
    pub label: String,
    pub records: Vec<Record>,
}

pub fn weights_path(weights: &Path, algo: Algo, scenario: &str) -> PathBuf {
    weights.join(format!("{}-{scenario}.safetensors", algo.name()))
}

/// The baselines the table needs: (algorithm, training scenario).
pub const BASELINES: [(Algo, &str); 3] =
    [(Algo::Dueling, "vehicle-traffic"), (Algo::Rpf, "vehicle-traffic"), (Algo::Dqn, "single-crossing")];

/// Trained weights and the description beside them are both there.
fn has_weights(path: &Path) -> bool {
    path.is_file() && path.with_extension("json").is_file()
}

/// The weights files that are missing.
pub fn missing_weights(weights: &Path) -> Vec<PathBuf> {
    BASELINES.iter().map(|(a, s)| weights_path(weights, *a, s)).filter(|p| !has_weights(p)).collect()
}

/// The whole grid in run order: the baseline cells, then each model's cells; policies
/// resolved (`dqn@single-crossing` becomes `dqn:WEIGHTS/dqn-single-crossing.safetensors`).
pub fn plan(models: &[String], weights: &Path, seeds: &[u64], llm_seeds: &[u64]) -> Vec<Planned> {
    let mut cells_in_order: Vec<Cell> = cells(&[]).into_iter().filter(|c| c.model.is_none()).collect();
    for m in models {
        cells_in_order.extend(cells(std::slice::from_ref(m)).into_iter().filter(|c| c.model.is_some()));
    }
    let mut next = 0;
    cells_in_order
        .into_iter()
        .enumerate()
        .map(|(index, mut cell)| {
            if let Some((algo, trained_on)) = cell.policy.split_once('@') {
                let algo = Algo::parse(algo).expect("the plan names known baselines");
                cell.policy = format!("{}:{}", algo.name(), weights_path(weights, algo, trained_on).display());
            }
            let seeds = if cell.policy == "llm" { llm_seeds.to_vec() } else { seeds.to_vec() };
            let p = Planned { index, cell, first_index: next, seeds };
            next += p.seeds.len();
            p
        })
        .collect()
}

/// Jobs in the whole plan.
pub fn plan_jobs(plan: &[Planned]) -> usize {
    plan.last().map_or(0, |p| p.first_index + p.seeds.len())
}

/// Train the baselines the table needs, unless their weights are there already.
pub fn ensure_weights(
    spec: &ExperimentSpec,
    config: &Config,
    catalog: &Catalog,
    sim: &mut dyn Simulator,
    progress: &mut dyn FnMut(&str),
) -> Result<(), Error> {
    for (algo, scenario) in BASELINES {
        let path = weights_path(&spec.weights, algo, scenario);
        if has_weights(&path) {
            progress(&format!("reusing {}", path.display()));
            continue;
        }
        progress(&format!("training {} on {scenario} ({} steps)", algo.name(), spec.train_steps));
        let sc = catalog.resolve(scenario)?;
        let mut env = LearnEnv::new(config, &sc, sim.road().clone());
        let (net, _) = agent::train(&agent::TrainSpec::new(algo, spec.train_steps), &mut env, sim, &mut |_, _| {})?;
        std::fs::create_dir_all(path.parent().unwrap_or(Path::new(".")))
            .with_context(|| format!("cannot create the folder of {}", path.display()))?;
        net.save(&path).map_err(|e| Error::failure(format!("cannot save {}: {e}", path.display())))?;
    }
    Ok(())
}

/// The config a cell runs with: LLM episodes stop after `llm_decisions`.
fn cell_config(config: &Config, spec_llm_decisions: Option<u32>, cell: &Cell) -> Config {
    let mut cfg = config.clone();
    if cell.policy == "llm" {
        cfg.episode.max_decisions = spec_llm_decisions;
    }
    cfg
}

/// Expected cost of one episode, seconds, on this 2-core machine with the local SmolLM2 and
/// the default layout (about 0.9 s a call, `crosswalk bench llm`, and 1.2–1.7 calls a
/// decision with the passes that time the crossings): with memory a model drives the whole
/// way (47–117 s an episode measured on 2026-12-21, 74 s on average: 51–80 s on
/// single-crossing, 71–117 s on turn-back); without, it meets the pedestrian within ~10
/// decisions (7–10 s). A rule or network episode on SUMO takes a few ms.
pub const LLM_MEMORY_EPISODE_S: f64 = 75.0;
pub const LLM_EPISODE_S: f64 = 8.0;
pub const RULE_EPISODE_S: f64 = 0.02;
/// Training rate measured here, steps/s (RPF trains ten networks).
fn train_steps_per_s(algo: Algo) -> f64 {
    match algo {
        Algo::Dqn | Algo::Dueling => 850.0,
        Algo::Rpf => 147.0,
    }
}

fn episode_cost(cell: &Cell, llm_decisions: Option<u32>) -> f64 {
    let whole = match (cell.policy.as_str(), cell.memory) {
        ("llm", Some(_)) => LLM_MEMORY_EPISODE_S,
        ("llm", None) => LLM_EPISODE_S,
        _ => return RULE_EPISODE_S,
    };
    // About 0.7 s a decision.
    llm_decisions.map_or(whole, |d| whole.min(0.7 * d as f64))
}

/// What the shard's part of the grid is expected to cost before it starts, seconds, and
/// the sentence that says how that figure was made.
pub fn estimate(planned: &[Planned], spec: &ExperimentSpec, missing: &[PathBuf]) -> (f64, String) {
    let (mut llm, mut other, mut llm_s) = (0usize, 0usize, 0.0);
    for p in planned {
        let n = p.owned_by(spec.shard);
        if p.cell.policy == "llm" {
            llm += n;
            llm_s += n as f64 * episode_cost(&p.cell, spec.llm_decisions);
        } else {
            other += n;
        }
    }
    let episodes = (llm_s + other as f64 * RULE_EPISODE_S) / spec.concurrency.max(1) as f64;
    let training: f64 = BASELINES
        .iter()
        .filter(|(a, s)| missing.contains(&weights_path(&spec.weights, *a, s)))
        .map(|(a, _)| spec.train_steps as f64 / train_steps_per_s(*a))
        .sum();
    let total = episodes + training;
    let text = format!(
        "expected wall time ≈ {}: {llm} model episodes ({} at ~{LLM_MEMORY_EPISODE_S:.0} s with memory, ~{LLM_EPISODE_S:.0} s without, on the local model here), {other} rule and network episodes{}; answers already in the response cache cost nothing",
        human_secs(total),
        human_secs(llm_s),
        if training > 0.0 { format!(", {} of baseline training", human_secs(training)) } else { String::new() }
    );
    (total, text)
}

/// 42 s, 3.5 min, 1.2 h.
pub fn human_secs(s: f64) -> String {
    if s < 90.0 {
        format!("{s:.0} s")
    } else if s < 5400.0 {
        format!("{:.1} min", s / 60.0)
    } else {
        format!("{:.1} h", s / 3600.0)
    }
}

/// Progress over the grid with an ETA: the remaining episodes' expected cost, scaled by
/// how the finished ones compared with theirs.
pub struct GridProgress {
    started: std::time::Instant,
    total_cost: f64,
    done_cost: f64,
    pub total: usize,
    pub done: usize,
    llm_decisions: Option<u32>,
}

impl GridProgress {
    pub fn new(planned: &[Planned], shard: crate::shard::Shard, llm_decisions: Option<u32>) -> GridProgress {
        let total_cost = planned.iter().map(|p| p.owned_by(shard) as f64 * episode_cost(&p.cell, llm_decisions)).sum();
        let total = planned.iter().map(|p| p.owned_by(shard)).sum();
        GridProgress { started: std::time::Instant::now(), total_cost, done_cost: 0.0, total, done: 0, llm_decisions }
    }

    fn finished(&mut self, cell: &Cell) {
        self.done += 1;
        self.done_cost += episode_cost(cell, self.llm_decisions);
    }

    /// Seconds left, once something has finished.
    pub fn eta_s(&self) -> Option<f64> {
        (self.done_cost > 0.0).then(|| self.started.elapsed().as_secs_f64() * (self.total_cost - self.done_cost).max(0.0) / self.done_cost)
    }

    pub fn line(&self) -> String {
        let eta = self.eta_s().map_or("–".to_string(), human_secs);
        format!("{}/{} episodes, {} elapsed, ETA {eta}", self.done, self.total, human_secs(self.started.elapsed().as_secs_f64()))
    }
}

/// What the cells of one model (or the baselines) run with.
pub struct Cells<'a> {
    pub spec: &'a ExperimentSpec,
    pub config: &'a Config,
    pub prompts: &'a PromptSet,
    pub catalog: &'a Catalog,
    /// The shipped banks (`memory_store/`).
    pub banks_dir: &'a Path,
    /// Receives the resolved policy spec.
    pub make_policy: &'a MakePolicy<'a>,
    /// Episodes in worker processes (the libsumo backend), or here.
    pub processes: Option<crate::batch::worker::Processes>,
}

/// Run the shard's jobs of the planned cells.
pub fn run_cells(
    cells: &Cells,
    planned: &[Planned],
    launch: &Launch,
    grid: &mut GridProgress,
    progress: &mut dyn FnMut(&str),
) -> Result<Vec<CellResult>, Error> {
    let Cells { spec, config, prompts, catalog, banks_dir, make_policy, .. } = *cells;
    let mut out = Vec::new();
    for p in planned {
        let cell = &p.cell;
        let cfg = cell_config(config, spec.llm_decisions, cell);
        let owned = p.owned_by(spec.shard);
        if owned == 0 {
            out.push(CellResult { cell: cell.clone(), index: p.index, rows: Vec::new() });
            continue;
        }
        let bank_file = cell.memory.map(|b| banks_dir.join(format!("{b}.jsonl")));
        let bank = match &bank_file {
            Some(f) => Some(JsonlBank::load(f, &cfg.memory)?),
            None => None,
        };
        let scenario = catalog.resolve(cell.scenario)?;
        progress(&format!("Exp {} · {} · {} ({owned} episodes)", cell.experiment, cell.condition, cell.scenario));
        let scenarios = [scenario];
        let policies = [cell.policy.clone()];
        let bspec = BatchSpec {
            scenarios: &scenarios,
            policies: &policies,
            seeds: &p.seeds,
            sessions_dir: None,
            concurrency: spec.concurrency,
            memory: bank.as_ref().map(|b| b as &dyn Retriever),
            shard: spec.shard,
            first_index: p.first_index,
            processes: cells.processes.clone().map(|p| crate::batch::worker::Processes { memory: bank_file.clone(), ..p }),
        };
        let model = cell.policy == "llm";
        let (rows, _) = run_batch(&bspec, &cfg, prompts, launch, make_policy, &mut |row| {
            grid.finished(cell);
            if model {
                // Model episodes take a minute each: say each one.
                progress(&format!("  seed {} {}: {}", row.seed, row.outcome.label(), grid.line()));
            }
        })?;
        if !model {
            progress(&format!("  {}", grid.line()));
        }
        out.push(CellResult { cell: cell.clone(), index: p.index, rows });
    }
    Ok(out)
}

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
