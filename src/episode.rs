//! One closed loop: simulator ⇄ policy ⇄ planner, with metrics and session records.
//!
//! `Episode` holds the state and does one thing per call (observe, apply a decision,
//! advance one step), so the batch loop here and the curation screen drive the same core.

use crate::action::Action;
use crate::config::Config;
use crate::decide::{Answered, Asked, DecisionError, DecisionStep};
use crate::error::{Classify, Kind};
use crate::memory::Retriever;
use crate::metrics::{EpisodeMetrics, MetricsAccumulator, Outcome, PolicyStats};
use crate::observe::{ego_rect, observe, parked_rect, vehicle_rect, Observation, ObserveInput};
use crate::parser::{ParseStatus, Parsed};
use crate::planner::Planner;
use crate::policy::{Pending, Policy, PolicyError, Proposal};
use crate::prompt::{PromptError, PromptSet};
use crate::record::unix_ms;
use crate::scenario::{PedestrianActor, Scenario, ScenarioInstance, Scheduled, Timing};
use crate::session::{Header, HeaderWall, Record, Recorder, Summary, SummaryWall, SCHEMA_VERSION};
use crate::sim::{EpisodeStart, SimError, Simulator};
use crate::world::{Pedestrian, Road, Vehicle};
use nalgebra::Vector2;
use std::time::Instant;

#[derive(Debug, thiserror::Error)]
pub enum EpisodeError {
    #[error(transparent)]
    Sim(#[from] SimError),
    #[error(transparent)]
    Policy(#[from] PolicyError),
    #[error(transparent)]
    Prompt(#[from] PromptError),
    #[error("cannot write the session: {0}")]
    Record(#[from] std::io::Error),
}

impl From<DecisionError> for EpisodeError {
    fn from(e: DecisionError) -> EpisodeError {
        match e {
            DecisionError::Policy(e) => EpisodeError::Policy(e),
            DecisionError::Prompt(e) => EpisodeError::Prompt(e),
        }
    }
}

impl Classify for EpisodeError {
    fn kind(&self) -> Kind {
        match self {
            EpisodeError::Sim(e) => e.kind(),
            EpisodeError::Policy(e) => e.kind(),
            EpisodeError::Prompt(e) => e.kind(),
            EpisodeError::Record(_) => Kind::Failure,
        }
    }
}

/// Farther than this from where we put it, SUMO did not place the ego as asked.
const PLACEMENT_TOLERANCE: f64 = 0.5;

pub struct Episode<'a> {
    pub config: &'a Config,
    pub road: Road,
    pub instance: ScenarioInstance,
    pub planner: Planner,
    pub actors: Vec<PedestrianActor>,
    pub vehicles: Vec<Vehicle>,
    pub ego_lane: i32,
    pub step: u32,
    pub time: f64,
    pub decisions: u32,
    pub outcome: Option<Outcome>,
    metrics: MetricsAccumulator,
    crossing_lines: Vec<f64>,
    /// Past this simulated time, s, a driver still short of the finish has crawled.
    pub time_budget: Option<f64>,
}

impl<'a> Episode<'a> {
    pub fn new(config: &'a Config, scenario: &Scenario, seed: u64, road: &Road) -> Episode<'a> {
        let instance = scenario.instantiate(seed, road);
        let start_speed = instance.ego_start_speed.unwrap_or(config.ego.start_speed);
        let planner = Planner::new(&config.ego, road, start_speed);
        let v_max = config.ego.speed_limit;
        let actors: Vec<PedestrianActor> = instance.pedestrians.iter().cloned().map(|p| PedestrianActor::new(p, v_max)).collect();
        let route = config.episode.finish_x - planner.ego.rear_x();
        let time_budget = instance.time_budget(route, road);
        let crossing_lines = actors.iter().map(|a| a.plan.x).collect();
        Episode {
            config,
            road: road.clone(),
            ego_lane: planner.targets.lane,
            planner,
            metrics: MetricsAccumulator::new(actors.len()),
            actors,
            vehicles: vec![],
            step: 0,
            time: 0.0,
            decisions: 0,
            outcome: None,
            crossing_lines,
            instance,
            time_budget,
        }
    }

    pub fn pedestrians(&self) -> Vec<Pedestrian> {
        self.actors.iter().map(|a| a.state.clone()).collect()
    }

    pub fn start(&mut self, sim: &mut dyn Simulator) -> Result<(), SimError> {
        let peds = self.pedestrians();
        sim.start_episode(&EpisodeStart {
            seed: self.instance.seed,
            ego: &self.planner.ego,
            ego_lane: self.planner.targets.lane,
            pedestrians: &peds,
            traffic: &self.instance.traffic,
            parked: &self.instance.parked,
        })
    }

    pub fn horizon(&self) -> f64 {
        self.config.episode.horizon()
    }

    pub fn decision_due(&self) -> bool {
        self.outcome.is_none() && self.step.is_multiple_of(self.config.episode.decision_every)
    }

    fn observe_input<'e>(&'e self, pedestrians: &'e [Pedestrian]) -> ObserveInput<'e> {
        ObserveInput {
            step: self.step,
            time: self.time,
            ego: &self.planner.ego,
            ego_lane: self.ego_lane,
            speed_limit: self.config.ego.speed_limit,
            perception_range: self.config.episode.perception_range,
            pedestrians,
            vehicles: &self.vehicles,
            parked: &self.instance.parked,
        }
    }

    pub fn observe(&self) -> Observation {
        observe(&self.observe_input(&self.pedestrians()))
    }

    /// Pedestrians in perception range that the driver cannot see (behind a parked
    /// vehicle), as they truly are.
    pub fn unseen(&self) -> Vec<Pedestrian> {
        crate::observe::unseen(&self.observe_input(&self.pedestrians()))
    }

    /// Apply a decision: the planner holds the action over the horizon.
    pub fn apply(&mut self, parsed: &Parsed, fallback_cause: Option<&str>) {
        self.decisions += 1;
        self.metrics.decisions += 1;
        match parsed.status {
            ParseStatus::Fallback => {
                self.metrics.fallbacks += 1;
                *self.metrics.fallback_causes.entry(fallback_cause.unwrap_or("no_action").to_string()).or_default() += 1;
            }
            ParseStatus::Ambiguous => self.metrics.ambiguous += 1,
            ParseStatus::Ok => {}
        }
        if parsed.inconsistent {
            self.metrics.inconsistent += 1;
        }
        let horizon = self.horizon();
        self.planner.apply(parsed.action, horizon);
    }

    /// End the episode from outside the step (decision limit).
    pub fn stop(&mut self, outcome: Outcome) {
        self.outcome = Some(outcome);
    }

    /// Advance one step; returns the outcome when the episode ends.
    pub fn advance(&mut self, sim: &mut dyn Simulator) -> Result<Option<Outcome>, SimError> {
        if let Some(o) = &self.outcome {
            return Ok(Some(o.clone()));
        }
        let dt = self.config.episode.step_length;
        let ego_now = self.planner.ego;
        for a in &mut self.actors {
            a.advance(dt, self.time, &ego_now);
        }
        self.planner.step(dt);
        let peds = self.pedestrians();
        let report = sim.step(&self.planner.ego, &peds)?;
        self.step += 1;
        self.time = self.step as f64 * dt;
        let ego = self.planner.ego;
        let off = (report.ego_xy.0 - ego.x).hypot(report.ego_xy.1 - ego.y);
        if off > PLACEMENT_TOLERANCE {
            return Err(SimError::Command {
                context: format!("step {}", self.step),
                message: format!(
                    "SUMO holds the ego at ({:.2}, {:.2}) but it was moved to ({:.2}, {:.2})",
                    report.ego_xy.0, report.ego_xy.1, ego.x, ego.y
                ),
            });
        }
        self.ego_lane = report.ego_lane;
        self.vehicles = report.vehicles;
        let started: Vec<Option<f64>> = self.actors.iter().map(|a| a.started_at).collect();
        self.metrics.update(self.time, &ego, &peds, &self.crossing_lines, &started);
        let rect = ego_rect(&ego);
        let hit = peds.iter().find(|p| crate::geometry::rect_disc_contact(&rect, Vector2::new(p.x, p.y), p.radius));
        let parked_hit = self.instance.parked.iter().find(|v| crate::geometry::rects_overlap(&rect, &parked_rect(v)));
        let outcome = if let Some(p) = hit {
            Some(Outcome::Collision { with: p.id.clone(), agent: "pedestrian".into() })
        } else if let Some(v) = parked_hit {
            Some(Outcome::Collision { with: v.id.clone(), agent: "parked vehicle".into() })
        } else if let Some(v) = self.vehicles.iter().find(|v| crate::geometry::rects_overlap(&rect, &vehicle_rect(v))) {
            // SUMO sees a collision only between vehicles on one lane; footprints tell it
            // during a lane change too.
            Some(Outcome::Collision { with: v.id.clone(), agent: "vehicle".into() })
        } else if report.colliding.iter().any(|id| id == "ego") {
            let other = report.colliding.iter().find(|id| *id != "ego").cloned().unwrap_or_default();
            Some(Outcome::Collision { with: other, agent: "vehicle".into() })
        } else if ego.rear_x() > self.config.episode.finish_x {
            Some(Outcome::Finished)
        } else if self.time_budget.is_some_and(|b| self.time >= b - 1e-9 && b < self.config.episode.max_time) {
            Some(Outcome::TooSlow)
        } else if self.time >= self.config.episode.max_time - 1e-9 {
            Some(Outcome::Timeout)
        } else {
            None
        };
        self.outcome = outcome.clone();
        Ok(outcome)
    }

    pub fn metrics(&self, outcome: &Outcome) -> EpisodeMetrics {
        self.metrics.finish(outcome)
    }
}

/// What an episode run produced.
#[derive(Debug, Clone)]
pub struct EpisodeResult {
    pub outcome: Outcome,
    pub metrics: EpisodeMetrics,
    pub policy: PolicyStats,
    pub elapsed_ms: f64,
}

pub struct RunContext<'a> {
    pub config: &'a Config,
    pub prompts: &'a PromptSet,
    pub scenario: &'a Scenario,
    /// Few-shot examples come from here when set.
    pub memory: Option<&'a dyn Retriever>,
}

/// The session header of an episode about to start.
pub fn header(ctx: &RunContext, ep: &Episode, policy: &dyn Policy, pipelined: bool, sim: &dyn Simulator) -> Header {
    let seed = ep.instance.seed;
    Header {
        schema_version: SCHEMA_VERSION,
        crosswalk_version: env!("CARGO_PKG_VERSION").into(),
        scenario: ctx.scenario.name.clone(),
        scenario_source: ctx.scenario.source.clone(),
        seed,
        policy: policy.info(),
        pipelined,
        config: ctx.config.clone(),
        instance: ep.instance.clone(),
        road: ep.road.clone(),
        schedule: ep.schedule(),
        wall: HeaderWall {
            run_id: format!("{}-{}-{seed}", unix_ms(), std::process::id()),
            started_unix_ms: unix_ms(),
            simulator: sim.describe(),
        },
    }
}

impl Episode<'_> {
    /// The start each pedestrian was set to (None: not scheduled).
    pub fn schedule(&self) -> Vec<Option<Scheduled>> {
        self.actors.iter().map(|a| if let Timing::Scheduled(s) = a.timing { Some(s) } else { None }).collect()
    }

    /// Whether any crossing is timed to the ego (and can be scheduled).
    pub fn has_timed_crossings(&self) -> bool {
        self.actors.iter().any(|a| a.impact_timed())
    }
}

/// Answers a first pass gave, served again to the next pass as long as its prompts and
/// observations are the same: the passes that time the crossings and the episode itself
/// ask a model once for the decisions they share.
#[derive(Default)]
struct Memo {
    /// By request index: what the policy answered from — the prompt and the observation
    /// (a rule reads the latter; a chat layout's prompt need not name every pedestrian) —
    /// and its answer.
    answers: Vec<(crate::prompt::Prompt, Observation, Proposal)>,
    /// Serving from `answers` (false once a prompt or an observation differed).
    serving: bool,
}

struct Memoised<'p> {
    inner: &'p mut dyn Policy,
    memo: &'p mut Memo,
}

impl Policy for Memoised<'_> {
    fn info(&self) -> crate::policy::PolicyInfo {
        self.inner.info()
    }
    fn begin_episode(&mut self, scenario: &str, seed: u64) -> Result<(), PolicyError> {
        self.inner.begin_episode(scenario, seed)
    }
    fn request(&mut self, input: &crate::policy::DecisionInput) -> Result<Pending, PolicyError> {
        if self.memo.serving {
            match self.memo.answers.get(input.index as usize) {
                Some((prompt, obs, p)) if prompt == input.prompt && obs == input.obs => return Ok(Pending::Ready(p.clone())),
                _ => self.memo.serving = false,
            }
        }
        self.inner.request(input)
    }
    fn pipelined(&self) -> bool {
        self.inner.pipelined()
    }
}

/// Drive an episode from its current state: ask, apply, advance, until it ends (or, with
/// `until`, until the ego's front reaches that x: then `Ok(None)`; past the decision limit,
/// which ends an episode as truncated, the ego then holds its last action without asking
/// the policy, since a crossing's start may come before the limit even when the ego reaches
/// its line after it). Answers go to `memo` when given.
#[allow(clippy::too_many_arguments)]
fn drive(
    ctx: &RunContext,
    ep: &mut Episode,
    sim: &mut dyn Simulator,
    policy: &mut dyn Policy,
    recorder: &mut dyn Recorder,
    stats: &mut PolicyStats,
    mut memo: Option<&mut Memo>,
    until: Option<f64>,
) -> Result<Option<Outcome>, EpisodeError> {
    let road = ep.road.clone();
    let pipelined = ctx.config.episode.pipeline.unwrap_or_else(|| policy.pipelined());
    let decide = DecisionStep::new(ctx.config, ctx.prompts, ctx.memory, &road);
    let mut in_flight: Option<Asked> = None;
    let mut requests = 0u32;
    // Answers come back in request order, so a memo's position is the request index.
    let keep = |memo: &mut Option<&mut Memo>, d: &Answered| {
        if let Some(m) = memo.as_deref_mut() {
            debug_assert_eq!(m.answers.len(), d.index as usize);
            m.answers.push((d.prompt.clone(), d.obs.clone(), d.proposal.clone()));
        }
    };
    loop {
        if until.is_some_and(|x| ep.planner.ego.front_x() >= x) {
            if let Some(asked) = in_flight.take() {
                keep(&mut memo, &asked.wait());
            }
            return Ok(None);
        }
        let limited = ctx.config.episode.max_decisions.is_some_and(|n| ep.decisions >= n);
        if ep.decision_due() && limited && until.is_none() {
            return Ok(Some(Outcome::Truncated));
        }
        if ep.decision_due() && !limited {
            let now = decide.ask(policy, requests, ep.observe(), ep.unseen())?;
            requests += 1;
            let due = if pipelined { in_flight.replace(now) } else { Some(now) };
            if let Some(asked) = due {
                let d = asked.wait();
                keep(&mut memo, &d);
                stats.add(&d);
                recorder.record(&Record::Decision(Box::new(d.record(ep.step, ep.planner.targets))))?;
                ep.apply(&d.parsed, d.fallback_cause.as_deref());
            }
        }
        if let Some(outcome) = ep.advance(sim)? {
            return Ok(Some(outcome));
        }
    }
}

/// Time each crossing that is timed to the ego to the trajectory the ego drives while that
/// pedestrian waits at the kerb: in crossing order, run the episode with the earlier
/// crossings at their starts and this one and the later ones waiting, up to this one's
/// line; the ego's arrival there and its lateral position set the start. A driver that does
/// not react to a pedestrian drives the same trajectory when it does cross, so it meets it;
/// only reacting to it makes a difference. Yielding still starts a waiting crossing in the
/// episode itself, never in these passes.
fn schedule_crossings(
    ctx: &RunContext,
    seed: u64,
    actors: &[PedestrianActor],
    sim: &mut dyn Simulator,
    policy: &mut dyn Policy,
    memo: &mut Memo,
) -> Result<Vec<Option<Scheduled>>, EpisodeError> {
    let road = sim.road().clone();
    let mut order: Vec<usize> = (0..actors.len()).filter(|&i| actors[i].impact_timed()).collect();
    order.sort_by(|&a, &b| actors[a].plan.x.total_cmp(&actors[b].plan.x));
    let mut schedule: Vec<Option<Scheduled>> = vec![None; actors.len()];
    let mut pending: Vec<usize> = order.clone();
    for &i in &order {
        let mut ep = Episode::new(ctx.config, ctx.scenario, seed, &road);
        for (j, a) in ep.actors.iter_mut().enumerate() {
            if let Some(s) = schedule[j] {
                a.timing = Timing::Scheduled(s);
            } else if pending.contains(&j) {
                a.timing = Timing::Hold { yielding: false };
            }
        }
        memo.answers.clear();
        policy.begin_episode(&ctx.scenario.name, seed)?;
        ep.start(sim)?;
        let line = ep.actors[i].plan.x;
        let ended =
            drive(ctx, &mut ep, sim, policy, &mut crate::session::NullRecorder, &mut PolicyStats::default(), Some(memo), Some(line))?;
        schedule[i] = if ended.is_none() { ep.actors[i].schedule_for(ep.time, ep.planner.ego.y) } else { None };
        pending.retain(|&j| j != i);
    }
    Ok(schedule)
}

/// Run one episode to its end, recording header, decisions and summary. A simulator or
/// policy failure ends the episode with an `Error` outcome in the session and is returned
/// as the error, so the caller can restart what failed. A model that gives no usable
/// answer is not a failure: the decision falls back, with its cause recorded.
///
/// Crossings timed to the ego are scheduled first (`schedule_crossings`; a replayed
/// session brings its recorded schedule), by running the episode up to each crossing line
/// with the same policy; the answers those runs got are served again while the episode's
/// prompts match theirs.
///
/// Pipelined, the request made at decision step k goes out at once and its answer is
/// applied at step k+1, while the answer to step k-1 is applied now: the model works while
/// the current action executes (and two requests can share a server's parallel slots).
pub fn run_episode(
    ctx: &RunContext,
    seed: u64,
    sim: &mut dyn Simulator,
    policy: &mut dyn Policy,
    recorder: &mut dyn Recorder,
) -> Result<EpisodeResult, EpisodeError> {
    let started = Instant::now();
    let road = sim.road().clone();
    let mut ep = Episode::new(ctx.config, ctx.scenario, seed, &road);
    let mut stats = PolicyStats::default();
    let result = (|| -> Result<Outcome, EpisodeError> {
        let mut memo = Memo::default();
        if ep.has_timed_crossings() {
            policy.begin_episode(&ctx.scenario.name, seed)?;
            let schedule = match policy.recorded_schedule() {
                Some(s) => s,
                None => schedule_crossings(ctx, seed, &ep.actors, sim, policy, &mut memo)?,
            };
            for (a, s) in ep.actors.iter_mut().zip(schedule) {
                if a.impact_timed() {
                    a.timing = match s {
                        Some(s) => Timing::Scheduled(s),
                        None => Timing::Hold { yielding: true },
                    };
                }
            }
        }
        memo.serving = !memo.answers.is_empty();
        let mut policy = Memoised { inner: policy, memo: &mut memo };
        policy.begin_episode(&ctx.scenario.name, seed)?;
        let pipelined = ctx.config.episode.pipeline.unwrap_or_else(|| policy.pipelined());
        recorder.record(&Record::Header(Box::new(header(ctx, &ep, &policy, pipelined, sim))))?;
        ep.start(sim)?;
        let outcome = drive(ctx, &mut ep, sim, &mut policy, recorder, &mut stats, None, None)?;
        Ok(outcome.expect("an episode driven without a line ends with an outcome"))
    })();
    let elapsed_ms = started.elapsed().as_secs_f64() * 1e3;
    let (outcome, err) = match result {
        Ok(o) => (o, None),
        Err(e) => (Outcome::Error { message: e.to_string() }, Some(e)),
    };
    ep.stop(outcome.clone());
    let metrics = ep.metrics(&outcome);
    recorder.record(&Record::Summary(Box::new(Summary {
        outcome: outcome.clone(),
        metrics: metrics.clone(),
        wall: SummaryWall { elapsed_ms, policy: stats.clone() },
    })))?;
    match err {
        Some(e) => Err(e),
        None => Ok(EpisodeResult { outcome, metrics, policy: stats, elapsed_ms }),
    }
}

impl PolicyStats {
    /// Count one answered decision.
    fn add(&mut self, d: &Answered) {
        self.latencies_ms.push(d.latency_ms());
        self.waited_ms.push(d.waited_ms);
        self.prompt_tokens.extend(d.proposal.prompt_tokens);
        self.completion_tokens.extend(d.proposal.completion_tokens);
        self.cache_hits += d.proposal.cached as u32;
    }
}

/// The action sequence of a recorded run, for comparisons.
pub fn actions(records: &[Record]) -> Vec<(u32, Action)> {
    records
        .iter()
        .filter_map(|r| match r {
            Record::Decision(d) => Some((d.step, d.action)),
            _ => None,
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::policy::{Constant, Expert};
    use crate::session::{without_wall, Decision, MemoryRecorder};
    use crate::sim::FreeSim;
    use std::path::Path;

    fn setup() -> (Config, PromptSet, Scenario) {
        let prompts = PromptSet::load(Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/prompts"))).unwrap();
        let scenario = Scenario::load(Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/single-crossing.toml"))).unwrap();
        (Config::default(), prompts, scenario)
    }

    #[test]
    fn expert_finishes_and_constant_collides_in_memory() {
        let (config, prompts, scenario) = setup();
        let ctx = RunContext { config: &config, prompts: &prompts, scenario: &scenario, memory: None };
        let mut expert_ok = 0;
        let mut constant_hits = 0;
        for seed in 1..=10 {
            let mut sim = FreeSim::new(0.1);
            let r = run_episode(&ctx, seed, &mut sim, &mut Expert::default(), &mut MemoryRecorder::default()).unwrap();
            expert_ok += r.metrics.success as u32;
            let r = run_episode(&ctx, seed, &mut sim, &mut Constant::default(), &mut MemoryRecorder::default()).unwrap();
            constant_hits += matches!(r.outcome, Outcome::Collision { .. }) as u32;
        }
        assert_eq!(expert_ok, 10);
        assert!(constant_hits >= 5, "constant collided in {constant_hits} of 10");
    }

    #[test]
    fn same_seed_same_records() {
        let (config, prompts, scenario) = setup();
        let ctx = RunContext { config: &config, prompts: &prompts, scenario: &scenario, memory: None };
        let run = || {
            let mut rec = MemoryRecorder::default();
            run_episode(&ctx, 7, &mut FreeSim::new(0.1), &mut Expert::default(), &mut rec).unwrap();
            rec.records.iter().skip(1).map(without_wall).collect::<Vec<_>>()
        };
        let (a, b) = (run(), run());
        assert!(a.len() > 10);
        assert_eq!(a, b);
    }

    #[test]
    fn an_occluded_child_is_absent_from_prompt_and_features_until_it_is_in_sight() {
        let (config, prompts, _) = setup();
        let scenario = Scenario::load(Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/occluded-child.toml"))).unwrap();
        let ctx = RunContext { config: &config, prompts: &prompts, scenario: &scenario, memory: None };
        let mut rec = MemoryRecorder::default();
        let r = run_episode(&ctx, 3, &mut FreeSim::new(0.1), &mut Expert::default(), &mut rec).unwrap();
        assert!(r.metrics.success, "{:?}", r.outcome);
        let decisions: Vec<&Decision> =
            rec.records.iter().filter_map(|r| if let Record::Decision(d) = r { Some(d.as_ref()) } else { None }).collect();
        let hidden: Vec<&&Decision> = decisions.iter().filter(|d| !d.unseen.is_empty()).collect();
        let seen: Vec<&&Decision> = decisions.iter().filter(|d| !d.pedestrians.is_empty()).collect();
        assert!(!hidden.is_empty() && !seen.is_empty(), "hidden at {} and seen at {} decisions", hidden.len(), seen.len());
        for d in &hidden {
            let key = d.features.expect("the parked cars are in the memory key");
            assert!(
                d.pedestrians.is_empty() && key.phase.is_none() && key.others == 0,
                "step {}: a hidden child leaks into the observation",
                d.step
            );
            assert!(key.occluder.is_some(), "step {}: {key:?}", d.step);
            assert!(!d.prompt.user.contains("ped0"), "step {}: {}", d.step, d.prompt.user);
            assert!(d.prompt.user.contains("it blocks the view behind it"), "the prompt names the parked cars: {}", d.prompt.user);
        }
        let first_seen = seen[0];
        assert!(first_seen.step > hidden[0].step, "hidden first, then seen");
        assert!(
            first_seen.prompt.user.contains("ped0:") && first_seen.features.is_some_and(|f| f.phase.is_some()),
            "{}",
            first_seen.prompt.user
        );
        // Seen once it has stepped past the parked cars' road-side edge.
        assert!(first_seen.pedestrians[0].y.abs() < 3.0, "{:?}", first_seen.pedestrians[0]);
    }

    /// Yielding is never a timeout: a pedestrian waiting at the kerb crosses once the ego
    /// has stood before its line, and the ego can go once it has crossed.
    #[test]
    fn a_waiting_pedestrian_crosses_after_the_ego_yields() {
        let (config, prompts, _) = setup();
        let text = "name = \"yield\"\n[crossing]\nx = 30\n[[pedestrian]]\nside = \"south\"\nspeed = 1.4\nscript = [{ walk = \"far\" }]\n";
        let scenario = Scenario::parse(text, "yield.toml").unwrap();
        let ctx = RunContext { config: &config, prompts: &prompts, scenario: &scenario, memory: None };
        // Brake to a stop about 12 m before the line, stand 9 s, then drive on.
        let mut policy = crate::policy::from_spec("plan:444444000000000000000000/3", None).unwrap();
        let mut rec = MemoryRecorder::default();
        let r = run_episode(&ctx, 1, &mut FreeSim::new(0.1), policy.as_mut(), &mut rec).unwrap();
        assert_eq!(r.outcome, Outcome::Finished, "{:?}", r.metrics);
        let decisions: Vec<&Decision> =
            rec.records.iter().filter_map(|r| if let Record::Decision(d) = r { Some(d.as_ref()) } else { None }).collect();
        let first = decisions.iter().position(|d| d.pedestrians.first().is_some_and(|p| p.crossing)).expect("it crossed");
        assert!(decisions[first - 1].ego.speed < 0.5 && decisions[first].ego.speed < 0.5, "it crossed while the ego stood");
        assert!(decisions[first].time >= 3.0 + crate::scenario::script::YIELD_ACCEPT, "after the ego had stood a while");
        assert!(r.metrics.min_pet.is_some_and(|t| t > 1.0), "the ego crossed its path well after it: {:?}", r.metrics.min_pet);
    }

    #[test]
    fn hitting_a_parked_car_is_a_collision() {
        let (config, prompts, _) = setup();
        let scenario = Scenario::load(Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/occluded-child.toml"))).unwrap();
        let ctx = RunContext { config: &config, prompts: &prompts, scenario: &scenario, memory: None };
        // A seed whose parked cars stand at the south kerb: keeping right runs into the
        // first of them long before the child steps out.
        let road = Road::reference();
        let seed = (1..50).find(|&s| scenario.instantiate(s, &road).parked[0].y < 0.0).unwrap();
        let r = run_episode(&ctx, seed, &mut FreeSim::new(0.1), &mut Constant(Action::TurnRight), &mut MemoryRecorder::default()).unwrap();
        assert_eq!(r.outcome, Outcome::Collision { with: "parked0".into(), agent: "parked vehicle".into() });
    }
}
