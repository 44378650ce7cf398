//! The retrieval-only ablation: a decision from the retrieved neighbours alone, with no
//! model and no driving rule. What an LLM with memory does beyond this is what the model
//! adds.
//!
//! `knn` (the default vote) decides by the speed its neighbours want (`memory::vote`): an
//! entry teaches every speed of its scene, not only its own, which is what lets a bank of a
//! few hundred entries drive. `knn-majority` is the plain majority of the actions (the
//! earlier vote), kept to compare.

use super::{DecisionInput, Pending, Policy, PolicyError, PolicyInfo, Proposal};
use crosswalk_base::action::Action;
use crosswalk_base::record::Cause;
use crosswalk_memory::vote::{speed_vote, Query, Voter};

/// How the neighbours' actions become one.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Vote {
    /// The speed the neighbours want, turned into the action that reaches it (module doc).
    #[default]
    Speed,
    /// The action most neighbours took (a tie goes to the one whose nearest voter ranks
    /// first); with nothing retrieved it drives on, as the prompts' fixed examples teach.
    Majority,
}

#[derive(Debug, Clone, Copy, Default)]
pub struct Knn {
    pub vote: Vote,
}

impl Knn {
    pub fn majority() -> Knn {
        Knn { vote: Vote::Majority }
    }
}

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
        let vote = match self.vote {
            Vote::Speed => "the speed the retrieved neighbours want, reached by one action",
            Vote::Majority => "majority of the retrieved neighbours",
        };
        PolicyInfo {
            name: match self.vote {
                Vote::Speed => "knn".into(),
                Vote::Majority => "knn-majority".into(),
            },
            backend: "memory".into(),
            model: None,
            parameters: serde_json::json!({ "vote": vote }),
        }
    }

    fn request(&mut self, input: &DecisionInput) -> Result<Pending, PolicyError> {
        if self.vote == Vote::Speed {
            let voters: Vec<Voter> =
                input.examples.iter().filter_map(|e| Some(Voter::new(e.features.as_ref()?, e.action, e.distance.unwrap_or(0.0)))).collect();
            let here = input.obs.features_or_road();
            return Ok(Pending::Ready(match speed_vote(&voters, Query::of(&here), input.speed_step) {
                Some((action, why)) => Proposal::decided(action, &why),
                None => Proposal::failed(Cause::NoNeighbour, "memory retrieved no neighbour to decide from"),
            }));
        }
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
