//! SUMO steps per second through the real step path (libsumo or TraCI, pinned or not),
//! over whole episodes of the expert.

use crosswalk_base::process::unpin_current_thread;
use crosswalk_base::prompt::PromptSet;
use crosswalk_base::world::{Ego, Pedestrian};
use crosswalk_decision::config::Config;
use crosswalk_decision::episode::{drive_episode, Crossings, Drive, Episode, EpisodeError, Hook, RunContext};
use crosswalk_decision::policy::Expert;
use crosswalk_decision::session::NullRecorder;
use crosswalk_sim::scenario::Scenario;
use crosswalk_sim::{SimError, Simulator, SumoSim};
use std::cell::Cell;
use std::ops::ControlFlow;
use std::path::Path;
use std::time::Instant;

#[derive(Debug, Clone)]
pub struct StepFigure {
    pub steps: u64,
    pub seconds: f64,
    pub episodes: u64,
    pub placement: String,
}

impl StepFigure {
    pub fn per_second(&self) -> f64 {
        self.steps as f64 / self.seconds
    }
}

/// How the benchmark's steps reach SUMO.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StepPath {
    /// A sumo process, one TraCI round trip per step.
    Traci,
    /// SUMO's library in this process, direct calls.
    Libsumo,
}

/// A run of the steps benchmark.
#[derive(Debug, Clone, Copy)]
pub struct StepRun<'a> {
    /// Steps to time.
    pub steps: u64,
    /// SUMO and the client on one core (`[sumo] pin_same_core`).
    pub pin: bool,
    pub path: StepPath,
    /// Log the calls into SUMO's library in this folder (`StepPath::Libsumo` only), for a
    /// peer to replay (`LibsumoSim::trace_into`).
    pub trace: Option<&'a Path>,
}

/// Steps/s of whole episodes (ego, the scenario's pedestrians, state read every step) on
/// real SUMO — one TraCI round trip per step, or direct calls into libsumo — driven by the
/// expert. Only the steps are timed: not `load`, not the decisions (those are
/// `decision_work`).
pub fn sumo_steps(config: &Config, net_dir: &Path, prompts: &PromptSet, scenario: &Scenario, run: StepRun) -> Result<StepFigure, SimError> {
    let StepRun { steps, pin, path, trace } = run;
    let mut cfg = whole_episodes(config);
    cfg.sumo.pin_same_core = pin;
    cfg.sumo.backend =
        if path == StepPath::Traci { crosswalk_decision::config::Backend::Traci } else { crosswalk_decision::config::Backend::Libsumo };
    if !pin {
        unpin_current_thread();
    }
    let mut sim: Box<dyn Simulator> = match path {
        StepPath::Libsumo => {
            let mut sim = crosswalk_sim::LibsumoSim::launch(&cfg.sim(), net_dir)?;
            if let Some(dir) = trace {
                sim.trace_into(dir)?;
            }
            Box::new(sim)
        }
        StepPath::Traci => Box::new(SumoSim::launch(&cfg.sim(), net_dir, false)?),
    };
    let ctx = RunContext { config: &cfg, prompts, scenario, memory: None };
    let (done, secs) = (Cell::new(0u64), Cell::new(0.0));
    let mut episodes = 0;
    while done.get() < steps {
        let mut timed = Timed { inner: sim.as_mut(), steps: &done, seconds: &secs };
        let mut hook = StopAfter { steps: &done, limit: steps };
        let how = Drive { crossings: Crossings::Live, pipelined: Some(false), ..Drive::new(&mut hook) };
        drive_episode(&ctx, episodes + 1, &mut timed, &mut Expert::default(), &mut NullRecorder, how).map_err(sim_error)?;
        episodes += 1;
    }
    Ok(StepFigure { steps: done.get(), seconds: secs.get(), episodes, placement: sim.describe() })
}

/// A simulator whose steps are counted and timed.
struct Timed<'s> {
    inner: &'s mut dyn Simulator,
    steps: &'s Cell<u64>,
    seconds: &'s Cell<f64>,
}

impl Simulator for Timed<'_> {
    fn road(&self) -> &crosswalk_base::world::Road {
        self.inner.road()
    }
    fn describe(&self) -> String {
        self.inner.describe()
    }
    fn start_episode(&mut self, start: &crosswalk_sim::EpisodeStart) -> Result<(), SimError> {
        self.inner.start_episode(start)
    }
    fn step(&mut self, ego: &Ego, pedestrians: &[Pedestrian]) -> Result<crosswalk_sim::StepReport, SimError> {
        let t = Instant::now();
        let report = self.inner.step(ego, pedestrians);
        self.seconds.set(self.seconds.get() + t.elapsed().as_secs_f64());
        self.steps.set(self.steps.get() + 1);
        report
    }
}

/// Ends the episode once `steps` has reached `limit`.
struct StopAfter<'s> {
    steps: &'s Cell<u64>,
    limit: u64,
}

impl Hook for StopAfter<'_> {
    fn stepped(&mut self, _ep: &Episode) -> ControlFlow<()> {
        if self.steps.get() >= self.limit {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    }
}

/// The simulator's failure of an episode driven by the expert (which cannot fail itself).
fn sim_error(e: EpisodeError) -> SimError {
    match e {
        EpisodeError::Sim(e) => e,
        other => SimError::Command { context: "benchmark episode".into(), message: other.to_string() },
    }
}

/// The config without its decision limit: the benchmarks' episodes run whole.
pub(super) fn whole_episodes(config: &Config) -> Config {
    let mut c = config.clone();
    c.episode.max_decisions = None;
    c
}
