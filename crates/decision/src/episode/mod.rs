//! One closed loop: simulator ⇄ policy ⇄ planner, with metrics and session records.
//!
//! `Episode` holds the state and does one thing per call (observe, apply a decision,
//! advance one step or to the next decision); `drive` is the one loop over it that every
//! run goes through, and the learning environment steps it one decision at a time.

use crate::config::Config;
use crate::decide::DecisionError;
use crate::planner::Planner;
use crate::policy::{Policy, PolicyError};
use crate::session::{Header, HeaderWall, Record, SCHEMA_VERSION};
use crosswalk_base::action::Action;
use crosswalk_base::error::{Classify, Kind};
use crosswalk_base::geometry::point_in_world;
use crosswalk_base::metrics::{EpisodeMetrics, MetricsAccumulator, Outcome, PolicyStats};
use crosswalk_base::observe::{ego_rect, observe, parked_rect, vehicle_rect, Observation, ObserveInput};
use crosswalk_base::parser::{ParseStatus, Parsed};
use crosswalk_base::prompt::{PromptError, PromptSet};
use crosswalk_base::record::unix_ms;
use crosswalk_base::world::{Pedestrian, Road, Vehicle};
use crosswalk_memory::Retriever;
use crosswalk_sim::scenario::{PedestrianActor, Scenario, ScenarioInstance, Scheduled, Timing};
use crosswalk_sim::{EpisodeStart, SimError, Simulator};
use nalgebra::Vector2;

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
    /// The model server could not be reached for this many decisions in a row: the server
    /// is gone, which is no outcome of the policy's driving.
    #[error("the model server stopped answering: {decisions} decisions in a row could not reach it ({last})")]
    ServerGone { decisions: u32, last: String },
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
            EpisodeError::Record(_) | EpisodeError::ServerGone { .. } => Kind::Failure,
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
    /// The speed limit the driver is told (the config's, or a test's speed), m/s.
    pub speed_limit: f64,
    /// The episode finishes when the ego's rear passes this x, m.
    pub finish_x: f64,
    /// Each pedestrian's place before the step under way (for where a collision began).
    before: Vec<(f64, f64)>,
}

impl<'a> Episode<'a> {
    pub fn new(config: &'a Config, scenario: &Scenario, seed: u64, road: &Road) -> Episode<'a> {
        let instance = scenario.instantiate(seed, road);
        let road = Road { carriageway: instance.carriageway.or(road.carriageway), ..road.clone() };
        let start_speed = instance.ego_start_speed.unwrap_or(config.ego.start_speed);
        let mut ego_cfg = config.ego.clone();
        // On a route through junctions the ego starts in the route's lane (the frame's 0).
        if road.path.is_some() {
            ego_cfg.start_lane = road.nearest_road_lane(0.0).map_or(ego_cfg.start_lane, |l| l.index);
        }
        if let Some(e) = instance.ego {
            ego_cfg.start_x = e.x;
            ego_cfg.start_lane = road.nearest_road_lane(e.y).map_or(ego_cfg.start_lane, |l| l.index);
            ego_cfg.length = e.length;
            ego_cfg.width = e.width;
            // A test drives at its test speed, which may be above the config's limit.
            ego_cfg.speed_limit = start_speed;
        }
        let mut planner = Planner::new(&ego_cfg, &road, start_speed);
        if let Some(b) = instance.ego.and_then(|e| e.brake) {
            planner = planner.with_brake(b);
        }
        let v_max = ego_cfg.speed_limit;
        let actors: Vec<PedestrianActor> = instance.pedestrians.iter().cloned().map(|p| PedestrianActor::new(p, v_max)).collect();
        let finish_x = instance.finish_x.unwrap_or(config.episode.finish_x);
        let route = finish_x - planner.ego.rear_x();
        let time_budget = instance.time_budget(route, &road);
        let crossing_lines = actors.iter().map(|a| a.plan.x).collect();
        Episode {
            config,
            speed_limit: v_max,
            finish_x,
            before: Vec::with_capacity(actors.len()),
            road,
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
            speed_limit: self.speed_limit,
            perception_range: self.config.episode.perception_range,
            pedestrians,
            vehicles: &self.vehicles,
            parked: &self.instance.parked,
            carriageway: Some(self.road.kerbs()),
        }
    }

    pub fn observe(&self) -> Observation {
        observe(&self.observe_input(&self.pedestrians()))
    }

    /// Pedestrians in perception range that the driver cannot see (behind a parked
    /// vehicle), as they truly are.
    pub fn unseen(&self) -> Vec<Pedestrian> {
        crosswalk_base::observe::unseen(&self.observe_input(&self.pedestrians()))
    }

    /// The scene as the driver foresees it `steps` steps on, and who it will not see then:
    /// the ego moved by the planner under its current targets, each pedestrian and vehicle
    /// at its present velocity. A pipelined decision is asked from it, because its answer
    /// is applied then, not now.
    pub fn foreseen(&self, steps: u32) -> (Observation, Vec<Pedestrian>) {
        let dt = self.config.episode.step_length;
        let ahead = f64::from(steps) * dt;
        let mut planner = self.planner.clone();
        for _ in 0..steps {
            planner.step(dt);
        }
        let pedestrians: Vec<Pedestrian> = self
            .pedestrians()
            .into_iter()
            .map(|mut p| {
                p.x += p.vx * ahead;
                p.y += p.vy * ahead;
                p
            })
            .collect();
        let vehicles: Vec<Vehicle> = self
            .vehicles
            .iter()
            .cloned()
            .map(|mut v| {
                v.x += v.speed * v.heading.cos() * ahead;
                v.y += v.speed * v.heading.sin() * ahead;
                v
            })
            .collect();
        let input = ObserveInput {
            step: self.step + steps,
            time: f64::from(self.step + steps) * dt,
            ego: &planner.ego,
            vehicles: &vehicles,
            ..self.observe_input(&pedestrians)
        };
        (observe(&input), crosswalk_base::observe::unseen(&input))
    }

    /// Count a decision's answer: fallbacks (with their cause), ambiguous and
    /// inconsistent answers.
    pub fn count(&mut self, parsed: &Parsed, fallback_cause: Option<crosswalk_base::record::Cause>) {
        match parsed.status {
            ParseStatus::Fallback => {
                self.metrics.fallbacks += 1;
                *self.metrics.fallback_causes.entry(fallback_cause.unwrap_or(crosswalk_base::record::Cause::NoAction)).or_default() += 1;
            }
            ParseStatus::Ambiguous => self.metrics.ambiguous += 1,
            ParseStatus::Ok => {}
        }
        if parsed.inconsistent {
            self.metrics.inconsistent += 1;
        }
    }

    /// Apply a decision: the planner holds the action over the horizon.
    pub fn apply(&mut self, action: Action) {
        self.decisions += 1;
        self.metrics.decisions += 1;
        let horizon = self.horizon();
        self.planner.apply(action, horizon);
    }

    /// Advance step by step until the next decision is due, the episode ends, or `each`
    /// (called after every step that did not end it) says stop.
    pub fn advance_to_decision(
        &mut self,
        sim: &mut dyn Simulator,
        each: &mut dyn FnMut(&Episode) -> std::ops::ControlFlow<()>,
    ) -> Result<Advanced, SimError> {
        loop {
            if let Some(outcome) = self.advance(sim)? {
                return Ok(Advanced::Ended(outcome));
            }
            if each(self).is_break() {
                return Ok(Advanced::Stopped);
            }
            if self.decision_due() {
                return Ok(Advanced::Due);
            }
        }
    }

    /// End the episode from outside the step (its outcome as the driver decided it).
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
        self.before.clear();
        self.before.extend(self.actors.iter().map(|a| (a.state.x, a.state.y)));
        for a in &mut self.actors {
            a.advance(dt, self.time, &ego_now);
        }
        self.planner.step(dt);
        let peds = self.pedestrians();
        let report = sim.step(&self.planner.ego, &peds)?;
        self.step += 1;
        self.time = self.step as f64 * dt;
        let ego = self.planner.ego;
        // Where SUMO holds it is checked in the world, where it was put.
        let placed = point_in_world(self.road.path.as_ref(), ego.x, ego.y);
        let off = (report.ego_xy.0 - placed.x).hypot(report.ego_xy.1 - placed.y);
        if off > PLACEMENT_TOLERANCE {
            return Err(SimError::Command {
                context: format!("step {}", self.step),
                message: format!(
                    "SUMO holds the ego at ({:.2}, {:.2}) but it was moved to ({:.2}, {:.2})",
                    report.ego_xy.0, report.ego_xy.1, placed.x, placed.y
                ),
            });
        }
        // On a route through junctions SUMO's lane is that of whichever edge the ego is on:
        // the road's lane is the one nearest in the frame.
        self.ego_lane = match &self.road.path {
            Some(_) => self.road.nearest_road_lane(ego.y).map_or(report.ego_lane, |l| l.index),
            None => report.ego_lane,
        };
        self.vehicles = report.vehicles;
        let started: Vec<Option<f64>> = self.actors.iter().map(|a| a.started_at).collect();
        self.metrics.update(self.time, &ego, &peds, &self.crossing_lines, &started);
        // Footprints meet in the world (the route frame bends them in a turn).
        let path = self.road.path.as_ref();
        let rect = ego_rect(&ego).in_world(path);
        let hit = peds.iter().position(|p| crosswalk_base::geometry::rect_disc_contact(&rect, point_in_world(path, p.x, p.y), p.radius));
        let parked_hit =
            self.instance.parked.iter().find(|v| crosswalk_base::geometry::rects_overlap(&rect, &parked_rect(v).in_world(path)));
        let outcome = if let Some(i) = hit {
            let p = &peds[i];
            self.metrics.impact_at(first_contact(&ego_now, &ego, self.before[i], p));
            Some(Outcome::Collision { with: p.id.clone(), agent: "pedestrian".into() })
        } else if let Some(v) = parked_hit {
            Some(Outcome::Collision { with: v.id.clone(), agent: "parked vehicle".into() })
        } else if let Some(v) =
            self.vehicles.iter().find(|v| crosswalk_base::geometry::rects_overlap(&rect, &vehicle_rect(v).in_world(path)))
        {
            // SUMO sees a collision only between vehicles on one lane; footprints tell it
            // during a lane change too.
            Some(Outcome::Collision { with: v.id.clone(), agent: "vehicle".into() })
        } else if let Some(other) = sumo_collision(&report.colliding) {
            Some(Outcome::Collision { with: other, agent: "vehicle".into() })
        } else if ego.rear_x() > self.finish_x || self.instance.finish_behind.is_some_and(|gap| following(&ego, &peds, gap)) {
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

/// Whether the ego follows a pedestrian going its way in its path (within `gap` plus two
/// seconds of its speed behind it, m, no faster than it, less a tolerance of 0.3 m/s), or
/// has passed every pedestrian by `gap`.
fn following(ego: &crosswalk_base::world::Ego, peds: &[Pedestrian], gap: f64) -> bool {
    let passed = !peds.is_empty() && peds.iter().all(|p| ego.rear_x() > p.x + p.radius + gap);
    passed
        || peds.iter().any(|p| {
            let behind = p.x - p.radius - ego.front_x();
            let in_path = (p.y - ego.y).abs() < ego.width / 2.0 + p.radius;
            p.vx > 0.1 && in_path && (0.0..=gap + 2.0 * p.vx).contains(&behind) && ego.speed <= p.vx + 0.3
        })
}

/// Where the pedestrian met the ego's front, from its centre line (left positive), m: at
/// the first moment of contact within the step, both moving straight from where they were
/// (`ego0`, `p0`) to where they are (`ego1`, `p1`), found by bisection.
fn first_contact(ego0: &crosswalk_base::world::Ego, ego1: &crosswalk_base::world::Ego, p0: (f64, f64), p1: &Pedestrian) -> f64 {
    let at = |t: f64| {
        let mut e = *ego0;
        e.x += (ego1.x - ego0.x) * t;
        e.y += (ego1.y - ego0.y) * t;
        e.heading += (ego1.heading - ego0.heading) * t;
        (e, Vector2::new(p0.0 + (p1.x - p0.0) * t, p0.1 + (p1.y - p0.1) * t))
    };
    let touches = |t: f64| {
        let (e, p) = at(t);
        crosswalk_base::geometry::rect_disc_contact(&ego_rect(&e), p, p1.radius)
    };
    let (mut lo, mut hi) = (0.0, 1.0);
    if touches(lo) {
        hi = 0.0;
    }
    for _ in 0..30 {
        let mid = 0.5 * (lo + hi);
        if touches(mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    let (e, p) = at(hi);
    let (sin, cos) = e.heading.sin_cos();
    (p.y - e.y) * cos - (p.x - e.x) * sin
}

/// The vehicle SUMO reports the ego in a collision with ("" when it names none). SUMO
/// checks along its lanes, not across them: one it reports with a parked vehicle alone is
/// not taken, since the parked vehicles' footprints are checked here (a parked car beside
/// the ego's path on a wide lane is on the ego's lane to SUMO).
fn sumo_collision(colliding: &[String]) -> Option<String> {
    if !colliding.iter().any(|id| id == "ego") {
        return None;
    }
    let others: Vec<&String> = colliding.iter().filter(|id| *id != "ego").collect();
    match others.iter().find(|id| !id.starts_with(crosswalk_sim::PARKED_PREFIX)) {
        Some(id) => Some((*id).clone()),
        None if others.is_empty() => Some(String::new()),
        None => None,
    }
}

/// Where [`Episode::advance_to_decision`] stopped.
#[derive(Debug, Clone, PartialEq)]
pub enum Advanced {
    Due,
    Ended(Outcome),
    Stopped,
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

/// The action sequence of a recorded run, for comparisons.
pub fn actions(records: &[Record]) -> Vec<(u32, Action)> {
    records
        .iter()
        .filter_map(|r| match r {
            Record::Decision(d) => Some((d.obs.step, d.parsed.action)),
            _ => None,
        })
        .collect()
}

mod drive;
#[cfg(test)]
mod tests;

pub use drive::{drive_episode, run_episode, Crossings, Drive, Flow, Hook, PolicyDrives, SERVER_GONE};
