//! `crosswalk train`: a reinforcement-learning baseline trained on real SUMO.

use super::common::{Common, SimEnv};
use super::progress::Progress;
use clap::Args;
use crosswalk_base::error::{Context, Error, Result};
use crosswalk_edges::learn::net::Algo;
use crosswalk_edges::sim::Simulator;
use crosswalk_runs::train::{agent, env::LearnEnv};
use std::path::PathBuf;

#[derive(Args)]
#[command(after_help = "Examples:
  crosswalk train --algo dqn --steps 200000 -o weights/dqn.safetensors
  crosswalk batch --policy dqn:weights/dqn.safetensors,expert --seeds 50")]
pub struct TrainArgs {
    /// The learner: dqn, dueling or rpf.
    #[arg(long, value_name = "ALGO")]
    algo: String,
    /// Scenario name from the catalogue, or a path to a TOML file.
    #[arg(long, default_value = "single-crossing")]
    scenario: String,
    /// Environment steps to train for.
    #[arg(long, value_name = "N", default_value_t = 200_000)]
    steps: u64,
    /// The weights file to write (safetensors; FILE.json beside it).
    #[arg(long, short = 'o', value_name = "FILE", alias = "out")]
    output: PathBuf,
    /// The learner's seed (exploration, replay sampling, initial weights); training
    /// episodes run seeds from 100000 on, so the evaluation's stay unseen.
    #[arg(long, value_name = "N", default_value_t = 1)]
    seed: u64,
    /// No progress lines (errors and the result still show).
    #[arg(long, short)]
    quiet: bool,
    #[command(flatten)]
    pub env: SimEnv,
}

pub fn exec(a: &TrainArgs, common: &Common) -> Result<()> {
    let setup = common.setup()?;
    let algo = Algo::parse(&a.algo).ok_or_else(|| Error::bad_input(format!("--algo {}: expected dqn, dueling or rpf", a.algo)))?;
    if a.steps == 0 {
        return Err(Error::bad_input("--steps must be at least 1"));
    }
    let scenario = setup.catalog.resolve(&a.scenario)?;
    let mut sim = setup.launch(false)?;
    let road = sim.road().clone();
    let mut env = LearnEnv::new(&setup.config, &scenario, road);
    let mut spec = agent::TrainSpec::new(algo, a.steps);
    spec.seed = a.seed;
    let mut progress = Progress::new("train", "steps", a.steps, "{pos}/{len} steps  {per_sec}  ETA {eta}  {msg}", a.quiet);
    let trained = agent::train(&spec, &mut env, &mut sim, &mut |t, r| {
        let mean = if r.last_returns.is_empty() { 0.0 } else { r.last_returns.iter().sum::<f64>() / r.last_returns.len() as f64 };
        let message =
            format!("episodes {} · return {:.2} (last 20) · collisions {} · finished {}", r.episodes, mean, r.collisions, r.finished);
        progress.set(t, message);
    });
    progress.finish();
    let (net, report) = trained?;
    let out = &a.output;
    if let Some(dir) = out.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    net.save(out).map_err(|e| Error::failure(format!("cannot save {}: {e}", out.display())))?;
    println!(
        "{} trained {} steps in {:.1} s ({:.0} steps/s; {}): {} episodes, {} collisions, {} finished; weights {}",
        algo.name(),
        report.steps,
        report.seconds,
        report.steps as f64 / report.seconds,
        sim.describe(),
        report.episodes,
        report.collisions,
        report.finished,
        out.display()
    );
    Ok(())
}
