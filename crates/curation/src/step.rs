//! A decision step ready for review: a recorded decision with the neighbours its examples
//! came from, the expert's answer to it and the recent trails. Made in one place
//! ([`Step::new`]), for the live session and for recorded ones alike.

use crosswalk_base::action::Action;
use crosswalk_base::metrics::Outcome;
use crosswalk_base::prompt::PromptSet;
use crosswalk_base::world::Road;
use crosswalk_decision::policy::Expert;
use crosswalk_decision::session::Decision;
use crosswalk_memory::Retrieved;

/// Where a step comes from: the episode and its policy.
#[derive(Debug, Clone, PartialEq)]
pub struct Origin {
    pub scenario: String,
    pub seed: u64,
    pub policy: String,
    pub model: Option<String>,
}

/// Recent positions: the ego's, then each pedestrian's.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Trails {
    pub ego: Vec<(f64, f64)>,
    pub pedestrians: Vec<Vec<(f64, f64)>>,
}

#[derive(Debug, Clone)]
pub struct Step {
    pub scenario: String,
    pub seed: u64,
    pub policy: String,
    pub model: Option<String>,
    /// The decision as recorded: observation, prompt, answer and its parse.
    pub decision: Decision,
    /// The scene text alone, stored with an entry.
    pub scene: String,
    /// The neighbours the prompt's examples came from, with their entries.
    pub neighbours: Vec<Retrieved>,
    /// What the rule-based expert would do here, and why.
    pub expert: Action,
    pub expert_reasoning: String,
    pub trails: Trails,
    /// How the episode ended (recorded sessions).
    pub outcome: Option<Outcome>,
}

impl Step {
    /// A step of `decision`, with its scene text (`Step::scene`): the expert's answer is
    /// worked out here.
    pub fn new(origin: Origin, decision: Decision, neighbours: Vec<Retrieved>, trails: Trails, scene: String, road: &Road) -> Step {
        let (expert, expert_reasoning) = Expert::default().choose(&decision.obs, road);
        let Origin { scenario, seed, policy, model } = origin;
        Step { scenario, seed, policy, model, decision, scene, neighbours, expert, expert_reasoning, trails, outcome: None }
    }

    /// The scene text of an observation, as an entry stores it.
    pub fn scene(
        prompts: &PromptSet,
        obs: &crosswalk_base::observe::Observation,
        road: &Road,
    ) -> Result<String, crosswalk_base::prompt::PromptError> {
        Ok(prompts.scene(obs, road.road_lane_range())?.trim().to_string())
    }

    /// The decision's number in its episode.
    pub fn index(&self) -> u32 {
        self.decision.index
    }

    /// The critical pedestrian's TTC, when there is one ahead.
    pub fn ttc(&self) -> Option<f64> {
        self.decision.obs.features.filter(|f| f.phase.is_some()).map(|f| f.ttc)
    }
    /// Something in view to act on: memory's retrieval rule for the paper and scene keys;
    /// for the conflict key, which remembers every step (the empty road too), anything of
    /// the scene key ahead.
    pub fn interaction(&self, key: crosswalk_base::observe::Key) -> bool {
        match key {
            crosswalk_base::observe::Key::Conflict => self.decision.obs.features.is_some(),
            _ => self.decision.obs.memory_features(key).is_some(),
        }
    }
    pub fn disagrees(&self) -> bool {
        self.decision.parsed.action != self.expert
    }
    /// The model's confidence in the action is known and below `below`.
    pub fn unsure(&self, below: f64) -> bool {
        self.decision.confidence.as_ref().is_some_and(|c| c.chosen < below)
    }

    pub fn doubtful(&self, ttc_threshold: f64) -> bool {
        self.decision.parsed.status == crosswalk_base::parser::ParseStatus::Fallback
            || self.decision.parsed.inconsistent
            || self.disagrees()
            || self.ttc().is_some_and(|t| t < ttc_threshold)
    }
}
