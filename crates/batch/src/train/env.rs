//! The learning environment over the same decision loop on real SUMO: one environment
//! step is one decision (the action held over the horizon). Observation vector: the ego's
//! state, the two most critical pedestrians (relative position, velocity, TTC), and lane
//! occupancy; reward: progress, with penalties for collision, low clearance and harsh
//! acceleration.

use crosswalk_base::action::Action;
use crosswalk_base::metrics::Outcome;
use crosswalk_base::world::Road;
use crosswalk_decision::config::Config;
use crosswalk_decision::episode::{Advanced, Episode};
use crosswalk_learn::encode::{encode, OBS_DIM};
use crosswalk_sim::scenario::Scenario;
use crosswalk_sim::{SimError, Simulator};

/// Reward shaping weights.
#[derive(Debug, Clone)]
pub struct Reward {
    pub progress: f64,
    pub collision: f64,
    pub finish: f64,
    pub clearance: f64,
    pub harsh: f64,
}

impl Default for Reward {
    fn default() -> Self {
        Reward { progress: 1.0, collision: -10.0, finish: 2.0, clearance: -1.0, harsh: -0.05 }
    }
}

pub struct StepResult {
    pub obs: [f32; OBS_DIM],
    pub reward: f32,
    pub done: bool,
    pub outcome: Option<Outcome>,
}

pub struct LearnEnv<'a> {
    pub config: &'a Config,
    pub scenario: &'a Scenario,
    pub road: Road,
    pub reward: Reward,
    episode: Option<Episode<'a>>,
}

impl<'a> LearnEnv<'a> {
    pub fn new(config: &'a Config, scenario: &'a Scenario, road: Road) -> LearnEnv<'a> {
        LearnEnv { config, scenario, road, reward: Reward::default(), episode: None }
    }

    pub fn reset(&mut self, sim: &mut dyn Simulator, seed: u64) -> Result<[f32; OBS_DIM], SimError> {
        let mut ep = Episode::new(self.config, self.scenario, seed, &self.road);
        ep.start(sim)?;
        let obs = encode(&ep.observe(), &self.road);
        self.episode = Some(ep);
        Ok(obs)
    }

    /// Apply `action` over one decision horizon.
    pub fn step(&mut self, sim: &mut dyn Simulator, action: Action) -> Result<StepResult, SimError> {
        let ep = self.episode.as_mut().expect("reset first");
        ep.apply(action);
        let x0 = ep.planner.ego.x;
        let mut min_gap = f64::INFINITY;
        let mut harsh = 0.0;
        let a_max = self.config.ego.a_max;
        let mut each = |ep: &Episode| {
            harsh += ep.planner.ego.accel.abs() / a_max;
            for p in &ep.observe().pedestrians {
                min_gap = min_gap.min(p.distance);
            }
            std::ops::ControlFlow::Continue(())
        };
        let outcome = match ep.advance_to_decision(sim, &mut each)? {
            Advanced::Ended(o) => Some(o),
            Advanced::Due | Advanced::Stopped => None,
        };
        let r = &self.reward;
        let horizon = ep.horizon();
        let progress = (ep.planner.ego.x - x0) / (self.config.ego.speed_limit * horizon);
        let mut reward = r.progress * progress + r.harsh * harsh / self.config.episode.decision_every as f64;
        if min_gap < 1.0 {
            reward += r.clearance * (1.0 - min_gap);
        }
        match &outcome {
            Some(Outcome::Collision { .. }) => reward += r.collision,
            Some(Outcome::Finished) => reward += r.finish,
            _ => {}
        }
        Ok(StepResult { obs: encode(&ep.observe(), &self.road), reward: reward as f32, done: outcome.is_some(), outcome })
    }
}
