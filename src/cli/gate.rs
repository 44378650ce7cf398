//! `crosswalk gate`: the ego-only drivers beside the expert on the scenarios given; writes
//! results.json, summary.md (and the rest of what `batch` writes) and gate.md, and exits 1
//! when a scenario fails.

use super::common::{progress_bar, Common};
use clap::Args;
use crosswalk::batch::seeds;
use crosswalk::error::{Context, Error, Result};
use crosswalk::gate::{self, GateSpec, Thresholds};
use crosswalk::metrics::Outcome;
use crosswalk::policy;
use crosswalk::report;
use crosswalk::scenario::Scenario;
use crosswalk::sim::SumoSim;
use std::path::PathBuf;
use std::time::Instant;

#[derive(Args)]
pub struct GateArgs {
    /// Comma-separated scenario names or TOML paths (default: every catalogue scenario
    /// with a pedestrian who crosses).
    #[arg(long, value_delimiter = ',')]
    scenario: Vec<String>,
    /// Seeds 1..=N (default 50).
    #[arg(long)]
    seeds: Option<u64>,
    /// Seeds A..=B, e.g. 1001-1100.
    #[arg(long)]
    seed_range: Option<String>,
    /// Screen every driver on the first N of the seeds, then rerun the constants and the
    /// strongest (--finalists) of each scenario on all of them; 0 runs every driver on every
    /// seed.
    #[arg(long, default_value_t = 10)]
    screen: usize,
    /// Drivers per scenario that go from the screening to the full seeds.
    #[arg(long, default_value_t = 5)]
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
    #[arg(long, default_value_t = 2)]
    concurrency: usize,
    #[arg(long, default_value = "results/gate")]
    out: PathBuf,
    #[command(flatten)]
    common: Common,
}

pub fn exec(a: &GateArgs) -> Result<()> {
    let setup = a.common.setup()?;
    let seeds = seeds(a.seeds, a.seed_range.as_deref())?;
    if a.concurrency == 0 {
        return Err(Error::bad_input("--concurrency must be at least 1"));
    }
    let scenarios: Vec<Scenario> = if a.scenario.is_empty() {
        let all: Vec<Scenario> = setup.catalog.names().iter().map(|n| setup.catalog.resolve(n)).collect::<Result<_, _>>()?;
        all.into_iter().filter(|s| s.pedestrians.iter().any(|p| p.crosses)).collect()
    } else {
        a.scenario.iter().map(|s| setup.catalog.resolve(s)).collect::<Result<_, _>>()?
    };
    if scenarios.is_empty() {
        return Err(Error::bad_input(format!("no scenario with a crossing pedestrian in {}", setup.catalog.dir.display())));
    }
    let drivers: Vec<String> = if a.drivers.is_empty() { policy::ego_only::family(a.cycles3, a.randoms) } else { a.drivers.clone() };
    for d in &drivers {
        if !policy::ego_only::is_ego_only(d) {
            return Err(Error::bad_input(format!(
                "--drivers: `{d}` is not an ego-only driver (constant, constant:ACTION, plan:PREFIX/CYCLE, hold:SPEED, random:SEED)"
            )));
        }
        policy::from_spec(d, None)?;
    }
    let screen = (a.screen > 0 && a.screen < seeds.len()).then(|| &seeds[..a.screen]);
    let prompts = setup.prompts()?;
    let spec = GateSpec {
        scenarios: &scenarios,
        drivers: &drivers,
        seeds: &seeds,
        screen_seeds: screen,
        finalists: a.finalists,
        concurrency: a.concurrency,
    };
    eprintln!(
        "gate: {} ego-only drivers and the expert on {} scenario(s), {} seeds{}",
        drivers.len(),
        scenarios.len(),
        seeds.len(),
        screen.map_or(String::new(), |s| format!(" (screened on {})", s.len()))
    );
    let bar = progress_bar(gate::episodes(&spec) as u64, "{pos}/~{len} episodes  {elapsed} elapsed, ETA {eta}  {msg}");
    let started = Instant::now();
    let concurrency = a.concurrency;
    let launch = |worker: usize| SumoSim::launch_worker(&setup.config, &setup.net_dir(), worker, concurrency > 1);
    let make_policy = |spec: &str| policy::from_spec(spec, None);
    let mut progress = |row: &report::EpisodeRow| {
        if let Outcome::Error { message } = &row.outcome {
            bar.println(format!("{} {} seed {}: error: {}", row.scenario, row.policy, row.seed, message.lines().next().unwrap_or("")));
        }
        bar.set_message(format!("{} {}", row.scenario, row.policy));
        bar.inc(1);
    };
    let (run, simulator) = gate::run_gate(&spec, &setup.config, &prompts, &launch, &make_policy, &mut progress)?;
    bar.finish_and_clear();
    let out = &a.out;
    let wall = report::RunWall { elapsed_s: started.elapsed().as_secs_f64(), ..Default::default() };
    if !run.screening.is_empty() {
        report::write_all(&out.join("screen"), &run.screening, &seeds[..a.screen], &simulator, None, &wall)
            .with_context(|| format!("cannot write the screening into {}", out.join("screen").display()))?;
    }
    let conds = report::write_all(out, &run.rows, &seeds, &simulator, None, &wall)
        .with_context(|| format!("cannot write results into {}", out.display()))?;
    let th = Thresholds::default();
    let names: Vec<String> = scenarios.iter().map(|s| s.name.clone()).collect();
    let verdicts = gate::verdicts(&conds, &names, th);
    let md = gate::markdown(&verdicts, th, drivers.len(), seeds.len(), screen.map(|s| s.len()));
    std::fs::write(out.join("gate.md"), &md).with_context(|| format!("cannot write {}", out.join("gate.md").display()))?;
    print!("{md}");
    println!(
        "{} episodes in {:.1} s ({simulator}); gate.md, results.json and summary.md in {}",
        run.rows.len() + run.screening.len(),
        started.elapsed().as_secs_f64(),
        out.display()
    );
    let failed: Vec<&str> = verdicts.iter().filter(|v| !v.pass).map(|v| v.scenario.as_str()).collect();
    if failed.is_empty() {
        Ok(())
    } else {
        Err(Error::failure(format!("the gate fails on {}", failed.join(", "))))
    }
}
