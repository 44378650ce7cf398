//! `crosswalk train`: a reinforcement-learning baseline trained on real SUMO.

use super::common::{Common, SimEnv};
use super::progress::Progress;
use clap::Args;
use crosswalk_base::error::Result;
use crosswalk_ops::train::{TrainOptions, Trained};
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
    let o = TrainOptions { algo: a.algo.clone(), scenario: a.scenario.clone(), steps: a.steps, seed: a.seed, output: a.output.clone() };
    let mut progress = Progress::new("train", "steps", a.steps, "{pos}/{len} steps  {per_sec}  ETA {eta}  {msg}", a.quiet);
    let trained = crosswalk_ops::train::run(common.setup()?, &o, &mut |t, r| {
        let mean = if r.last_returns.is_empty() { 0.0 } else { r.last_returns.iter().sum::<f64>() / r.last_returns.len() as f64 };
        let message =
            format!("episodes {} · return {:.2} (last 20) · collisions {} · finished {}", r.episodes, mean, r.collisions, r.finished);
        progress.set(t, message);
    });
    progress.finish();
    let Trained { algo, report, simulator, weights } = trained?;
    println!(
        "{} trained {} steps in {:.1} s ({:.0} steps/s; {simulator}): {} episodes, {} collisions, {} finished; weights {}",
        algo.name(),
        report.steps,
        report.seconds,
        report.steps as f64 / report.seconds,
        report.episodes,
        report.collisions,
        report.finished,
        weights.display()
    );
    Ok(())
}
