//! The non-LLM work of one decision: observe, features, prompt, parse, plan.

use super::steps::whole_episodes;
use crosswalk_base::observe::{observe, ObserveInput};
use crosswalk_base::parser::parse;
use crosswalk_base::prompt::PromptSet;
use crosswalk_base::world::{Ego, Pedestrian, Vehicle};
use crosswalk_decision::config::Config;
use crosswalk_decision::decide::{Answered, DecisionStep};
use crosswalk_decision::episode::{drive_episode, Crossings, Drive, Episode, EpisodeError, Flow, Hook, RunContext};
use crosswalk_decision::policy::Expert;
use crosswalk_decision::session::{NullRecorder, Recorder};
use crosswalk_sim::scenario::Scenario;
use crosswalk_sim::{FreeSim, Simulator};
use std::time::Instant;

/// The raw inputs of one decision step.
struct Sample {
    step: u32,
    time: f64,
    ego: Ego,
    lane: i32,
    peds: Vec<Pedestrian>,
    vehicles: Vec<Vehicle>,
    raw: String,
}

#[derive(Debug, Clone)]
pub struct DecisionFigure {
    pub decisions: u64,
    pub micros_per_decision: f64,
}

/// µs per decision for the work around the policy: observe (features, TTC), prompt
/// rendering, parsing the answer and planning the horizon.
pub fn decision_work(config: &Config, prompts: &PromptSet, scenario: &Scenario, rounds: u32) -> DecisionFigure {
    let mut sim = FreeSim::new(config.episode.step_length);
    let road = sim.road().clone();
    /// Keeps the raw inputs of every decision.
    struct Keep(Vec<Sample>);
    impl Hook for Keep {
        fn decided(&mut self, ep: &Episode, d: &Answered, _: &mut dyn Recorder) -> Result<Flow, EpisodeError> {
            self.0.push(Sample {
                step: ep.step,
                time: ep.time,
                ego: ep.planner.ego,
                lane: ep.ego_lane,
                peds: ep.pedestrians(),
                vehicles: ep.vehicles.clone(),
                // The answer as a model writes it, for the parser to read.
                raw: crosswalk_decision::policy::answer(&d.parsed.reasoning, d.parsed.action),
            });
            Ok(Flow::policy(d))
        }
    }
    let mut keep = Keep(Vec::new());
    let whole = whole_episodes(config);
    let ctx = RunContext { config: &whole, prompts, scenario, memory: None };
    for seed in 1..=5 {
        let how = Drive { crossings: Crossings::Live, pipelined: Some(false), ..Drive::new(&mut keep) };
        let _ = drive_episode(&ctx, seed, &mut sim, &mut Expert::default(), &mut NullRecorder, how);
    }
    let samples = keep.0;
    let ep = Episode::new(config, scenario, 1, &road);
    let decide = DecisionStep::new(config, prompts, None, &road);
    let horizon = decide.horizon();
    let mut planner = ep.planner.clone();
    let t = Instant::now();
    let mut n = 0u64;
    let mut sink = 0usize;
    for _ in 0..rounds {
        for s in &samples {
            let obs = observe(&ObserveInput {
                step: s.step,
                time: s.time,
                ego: &s.ego,
                ego_lane: s.lane,
                speed_limit: config.ego.speed_limit,
                perception_range: config.episode.perception_range,
                pedestrians: &s.peds,
                vehicles: &s.vehicles,
                parked: &ep.instance.parked,
                carriageway: Some(ep.road.kerbs()),
            });
            let prompt = decide.render(&obs, &[]).expect("renders");
            let parsed = parse(&s.raw);
            planner.ego = s.ego;
            planner.apply(parsed.action, horizon);
            for _ in 0..config.episode.decision_every {
                planner.step(config.episode.step_length);
            }
            sink += prompt.user.len();
            n += 1;
        }
    }
    let secs = t.elapsed().as_secs_f64();
    std::hint::black_box(sink);
    DecisionFigure { decisions: n, micros_per_decision: secs * 1e6 / n.max(1) as f64 }
}
