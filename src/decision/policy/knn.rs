//! The retrieval-only ablation: the majority action of the retrieved neighbours, with no
//! model. What an LLM with memory does beyond this is what the model adds.

use super::{DecisionInput, Pending, Policy, PolicyError, PolicyInfo, Proposal};
use crate::action::Action;

/// `knn`: the action most of the k neighbours took (a tie goes to the one whose nearest
/// voter ranks first). With nothing retrieved (no pedestrian in sight, or an empty bank)
/// it drives on: accelerate below the speed limit, idle at it — the default the prompts'
/// fixed examples teach the models.
#[derive(Debug, Clone, Copy, Default)]
pub struct Knn;

/// The majority action of `actions` (nearest first); ties go to the earliest.
pub fn majority(actions: &[Action]) -> Option<Action> {
    let mut counts = [0usize; 5];
    for a in actions {
        counts[a.index() as usize] += 1;
    }
    let best = *counts.iter().max()?;
    actions.iter().copied().find(|a| counts[a.index() as usize] == best)
}

impl Policy for Knn {
    fn info(&self) -> PolicyInfo {
        PolicyInfo {
            name: "knn".into(),
            backend: "memory".into(),
            model: None,
            parameters: serde_json::json!({ "vote": "majority of the retrieved neighbours" }),
        }
    }

    fn request(&mut self, input: &DecisionInput) -> Result<Pending, PolicyError> {
        let actions: Vec<Action> = input.examples.iter().map(|e| e.action).collect();
        let (action, why) = match majority(&actions) {
            Some(a) => {
                let n = actions.iter().filter(|&&b| b == a).count();
                (a, format!("{n} of {} neighbours {}.", actions.len(), a.name()))
            }
            None if input.obs.ego.speed < input.obs.speed_limit - 0.5 => (Action::Accelerate, "Nothing retrieved; I drive on.".to_string()),
            None => (Action::Idle, "Nothing retrieved; I keep the limit.".to_string()),
        };
        Ok(Pending::Ready(Proposal::decided(action, &why)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use Action::*;

    #[test]
    fn majority_wins_and_ties_go_to_the_nearest() {
        assert_eq!(majority(&[Idle, Decelerate, Decelerate]), Some(Decelerate));
        assert_eq!(majority(&[Accelerate, Decelerate]), Some(Accelerate));
        assert_eq!(majority(&[TurnLeft, Idle, Idle, TurnLeft, Decelerate]), Some(TurnLeft));
        assert_eq!(majority(&[]), None);
    }
}
