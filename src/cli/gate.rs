//! `crosswalk gate`: the ego-only drivers beside the expert on the scenarios given; writes
//! results.json, summary.md (and the rest of what `batch` writes) and gate.md, and exits 1
//! when a scenario fails.

use super::common::{Common, SimEnv};
use super::progress::Progress;
use super::seeds::SeedArgs;
use clap::Args;
use crosswalk_base::error::{Error, Result};
use crosswalk_ops::gate::{self, GateEvent, GateOptions};
use std::path::PathBuf;

#[derive(Args)]
#[command(after_help = "Seeds: every driver runs the same seeds [default: --seeds 50].

Exit status: 0 when no ego-only driver passes a scenario; 1 when one does (the scenario \
does not test looking at pedestrians); 2 for bad input.

Examples:
  crosswalk gate
  crosswalk gate --scenario occluded-child,kerb-dart --seeds 20 --screen 0
  crosswalk gate --drivers constant,plan:444/340,hold:5 --seed-range 1001-1050")]
pub struct GateArgs {
    /// Comma-separated scenario names or TOML paths [default: every catalogue scenario].
    #[arg(long, value_delimiter = ',')]
    scenario: Vec<String>,
    /// Screen every driver on the first N of the seeds, then rerun the constants and the
    /// strongest (--finalists) of each scenario on all of them; 0 runs every driver on every
    /// seed.
    #[arg(long, value_name = "N", default_value_t = 10)]
    screen: usize,
    /// Drivers per scenario that go from the screening to the full seeds.
    #[arg(long, value_name = "N", default_value_t = 5)]
    finalists: usize,
    /// Comma-separated ego-only drivers to run instead of the built-in family (constant,
    /// constant:ACTION, plan:PREFIX/CYCLE, hold:SPEED, random:SEED).
    #[arg(long, value_delimiter = ',')]
    drivers: Vec<String>,
    /// Length-3 cycles in the family (a fixed sample), each after 0-4 decelerate steps.
    #[arg(long, default_value_t = 10)]
    cycles3: usize,
    /// Random sequences in the family.
    #[arg(long, default_value_t = 10)]
    randoms: u64,
    /// Episodes at once, each with its own SUMO.
    #[arg(long, short = 'j', value_name = "N", default_value_t = 2, alias = "jobs")]
    concurrency: usize,
    /// The results folder (a batch's files and gate.md).
    #[arg(long, value_name = "DIR", default_value = "results/gate", alias = "out")]
    out_dir: PathBuf,
    /// No progress lines (errors and results still show).
    #[arg(long, short)]
    quiet: bool,
    #[command(flatten)]
    seeds: SeedArgs,
    #[command(flatten)]
    pub env: SimEnv,
}

pub fn exec(a: &GateArgs, common: &Common) -> Result<()> {
    let o = GateOptions {
        scenarios: a.scenario.clone(),
        drivers: a.drivers.clone(),
        cycles3: a.cycles3,
        randoms: a.randoms,
        seeds: a.seeds.or(|| (1..=50).collect())?,
        screen: a.screen,
        finalists: a.finalists,
        concurrency: a.concurrency,
        out: a.out_dir.clone(),
    };
    let mut progress = Progress::new("gate", "episodes", 0, "{pos}/~{len} episodes  {elapsed} elapsed, ETA {eta}  {msg}", a.quiet);
    let done = gate::run(common.setup()?, &o, &mut |e| match e {
        GateEvent::Start { drivers, scenarios, seeds, screened, episodes } => {
            let screened = screened.map_or(String::new(), |s| format!(" (screened on {s})"));
            eprintln!("gate: {drivers} ego-only drivers and the expert on {scenarios} scenario(s), {seeds} seeds{screened}");
            progress.bar.set_length(episodes as u64);
        }
        GateEvent::Row(row) => progress.row(row, format!("{} {}", row.scenario, row.policy)),
    });
    progress.finish();
    let done = done?;
    print!("{}", done.markdown);
    let (n, s, sim) = (done.episodes, done.seconds, &done.simulator);
    eprintln!("{n} episodes in {s:.1} s ({sim}); gate.md, results.json and summary.md in {}", o.out.display());
    match done.failed.is_empty() {
        true => Ok(()),
        false => Err(Error::failure(format!("the gate fails on {}", done.failed.join(", ")))),
    }
}
