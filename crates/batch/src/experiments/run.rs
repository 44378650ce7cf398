//! Running the planned cells: each cell's batch, with progress over the whole grid.

use super::*;
use crate::batch::{run_batch, BatchSpec, Launch, MakePolicy};
use crosswalk_base::error::Error;
use crosswalk_base::prompt::PromptSet;
use crosswalk_decision::config::Config;
use crosswalk_memory::{JsonlBank, Retriever};
use crosswalk_sim::scenario::Catalog;
use std::path::Path;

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
