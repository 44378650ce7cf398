//! Running the ego-only gate: a family of drivers that never look at a pedestrian, beside
//! the expert, on every scenario with a crossing; gate.md says on which a driver passes.

use super::setup::{distinct, Setup};
use crosswalk_base::error::{Context, Error, Result};
use crosswalk_batch::gate::{self, GateSpec, Thresholds};
use crosswalk_batch::report::{self, EpisodeRow};
use crosswalk_decision::policy;
use crosswalk_sim::scenario::Scenario;
use std::path::PathBuf;
use std::time::Instant;

pub struct GateOptions {
    /// Scenario names (default: every catalogue scenario).
    pub scenarios: Vec<String>,
    /// Ego-only driver specs (default: the family).
    pub drivers: Vec<String>,
    pub cycles3: usize,
    pub randoms: u64,
    pub seeds: Vec<u64>,
    /// Screen the drivers on this many seeds first (0: no screening).
    pub screen: usize,
    pub finalists: usize,
    pub concurrency: usize,
    pub out: PathBuf,
}

/// What the gate tells as it runs.
pub enum GateEvent<'r> {
    Start { drivers: usize, scenarios: usize, seeds: usize, screened: Option<usize>, episodes: usize },
    Row(&'r EpisodeRow),
}

pub struct GateDone {
    /// gate.md's text.
    pub markdown: String,
    pub episodes: usize,
    pub seconds: f64,
    pub simulator: String,
    /// The scenarios an ego-only driver passes.
    pub failed: Vec<String>,
}

pub fn run(mut setup: Setup, o: &GateOptions, tell: &mut dyn FnMut(GateEvent)) -> Result<GateDone> {
    let seeds = &o.seeds;
    setup.check_concurrency(o.concurrency)?;
    distinct("--scenario", &o.scenarios)?;
    distinct("--drivers", &o.drivers)?;
    let scenarios: Vec<Scenario> = if o.scenarios.is_empty() {
        setup.catalog.names().iter().map(|n| setup.catalog.resolve(n)).collect::<Result<_, _>>()?
    } else {
        setup.resolve(&o.scenarios)?
    };
    if scenarios.is_empty() {
        return Err(Error::bad_input(format!("no scenario in {}", setup.catalog.dir.display())));
    }
    let drivers: Vec<String> = if o.drivers.is_empty() { policy::ego_only::family(o.cycles3, o.randoms) } else { o.drivers.clone() };
    for d in &drivers {
        if !policy::ego_only::is_ego_only(d) {
            return Err(Error::bad_input(format!(
                "--drivers: `{d}` is not an ego-only driver (constant, constant:ACTION, plan:PREFIX/CYCLE, hold:SPEED, random:SEED)"
            )));
        }
        policy::from_spec(d, None)?;
    }
    let screen = (o.screen > 0 && o.screen < seeds.len()).then(|| &seeds[..o.screen]);
    let prompts = setup.prompts()?;
    let spec = GateSpec {
        scenarios: &scenarios,
        drivers: &drivers,
        seeds,
        screen_seeds: screen,
        finalists: o.finalists,
        concurrency: o.concurrency,
        processes: setup.processes(None, 0, o.concurrency > 1),
    };
    let episodes = gate::episodes(&spec);
    tell(GateEvent::Start {
        drivers: drivers.len(),
        scenarios: scenarios.len(),
        seeds: seeds.len(),
        screened: screen.map(|s| s.len()),
        episodes,
    });
    let started = Instant::now();
    let concurrency = o.concurrency;
    let launch = |worker: usize| crosswalk_sim::launch_worker(&setup.sim(), &setup.net_dir(), worker, concurrency > 1);
    let make_policy = |spec: &str| policy::from_spec(spec, None);
    let (run, simulator) = gate::run_gate(&spec, &setup.config, &prompts, &launch, &make_policy, &mut |row| tell(GateEvent::Row(row)))?;
    let out = &o.out;
    let wall = report::RunWall { elapsed_s: started.elapsed().as_secs_f64(), ..Default::default() };
    if !run.screening.is_empty() {
        report::write_all(&out.join("screen"), &run.screening, &seeds[..o.screen], &simulator, None, &wall)
            .with_context(|| format!("cannot write the screening into {}", out.join("screen").display()))?;
    }
    let conds = report::write_all(out, &run.rows, seeds, &simulator, None, &wall)
        .with_context(|| format!("cannot write results into {}", out.display()))?;
    let th = Thresholds::default();
    let names: Vec<String> = scenarios.iter().map(|s| s.name.clone()).collect();
    let verdicts = gate::verdicts(&conds, &names, th);
    let markdown = gate::markdown(&verdicts, th, drivers.len(), seeds.len(), screen.map(|s| s.len()));
    std::fs::write(out.join("gate.md"), &markdown).with_context(|| format!("cannot write {}", out.join("gate.md").display()))?;
    let failed = verdicts.iter().filter(|v| !v.pass).map(|v| v.scenario.clone()).collect();
    Ok(GateDone { markdown, episodes: run.rows.len() + run.screening.len(), seconds: started.elapsed().as_secs_f64(), simulator, failed })
}
