//! Training a baseline (DQN, dueling DQN, RPF) on one scenario, its weights saved to a file.

use super::setup::Setup;
use crosswalk_base::error::{Context, Error, Result};
use crosswalk_batch::train::agent::{self, TrainReport};
use crosswalk_batch::train::env::LearnEnv;
use crosswalk_learn::net::Algo;
use std::path::PathBuf;

pub struct TrainOptions {
    /// dqn, dueling or rpf.
    pub algo: String,
    pub scenario: String,
    pub steps: u64,
    pub seed: u64,
    /// The weights file written.
    pub output: PathBuf,
}

/// What a training left.
pub struct Trained {
    pub algo: Algo,
    pub report: TrainReport,
    pub simulator: String,
    pub weights: PathBuf,
}

/// Train, telling the step count and the report so far as it goes.
pub fn run(setup: Setup, o: &TrainOptions, progress: &mut dyn FnMut(u64, &TrainReport)) -> Result<Trained> {
    let algo = Algo::parse(&o.algo).ok_or_else(|| Error::bad_input(format!("--algo {}: expected dqn, dueling or rpf", o.algo)))?;
    if o.steps == 0 {
        return Err(Error::bad_input("--steps must be at least 1"));
    }
    let scenario = setup.catalog.resolve(&o.scenario)?;
    let mut sim = setup.launch(false)?;
    let road = sim.road().clone();
    let mut env = LearnEnv::new(&setup.config, &scenario, road);
    let mut spec = agent::TrainSpec::new(algo, o.steps);
    spec.seed = o.seed;
    let (net, report) = agent::train(&spec, &mut env, sim.as_mut(), progress)?;
    let out = &o.output;
    if let Some(dir) = out.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    net.save(out).map_err(|e| Error::failure(format!("cannot save {}: {e}", out.display())))?;
    Ok(Trained { algo, report, simulator: sim.describe(), weights: out.clone() })
}
