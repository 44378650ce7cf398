//! The grid planned: the spec, the cells with their seeds, the baselines' weights (and
//! training the missing ones).

use super::*;
use crate::report::EpisodeRow;
use crate::train::{agent, env::LearnEnv};
use crosswalk_base::error::{Context, Error};
use crosswalk_decision::config::Config;
use crosswalk_decision::session::Record;
use crosswalk_learn::net::Algo;
use crosswalk_sim::scenario::Catalog;
use crosswalk_sim::Simulator;
use std::path::{Path, PathBuf};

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
