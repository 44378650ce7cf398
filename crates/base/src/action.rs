//! The five tactical actions of the decision loop.

use serde::{Deserialize, Serialize};

/// A tactical action, numbered as in the prompt: 0 idle, 1 turn left, 2 turn right,
/// 3 accelerate, 4 decelerate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, PartialOrd, Ord)]
#[serde(rename_all = "snake_case")]
pub enum Action {
    Idle,
    TurnLeft,
    TurnRight,
    Accelerate,
    Decelerate,
}

impl Action {
    pub const ALL: [Action; 5] = [Action::Idle, Action::TurnLeft, Action::TurnRight, Action::Accelerate, Action::Decelerate];

    /// The action a decision falls back to when no usable answer exists.
    pub const FALLBACK: Action = Action::Decelerate;

    /// A lane change.
    pub fn is_turn(self) -> bool {
        matches!(self, Action::TurnLeft | Action::TurnRight)
    }

    /// The action seen in a mirror (left and right swapped): a turn the other way.
    pub fn mirrored(self) -> Action {
        match self {
            Action::TurnLeft => Action::TurnRight,
            Action::TurnRight => Action::TurnLeft,
            a => a,
        }
    }

    pub fn index(self) -> u8 {
        match self {
            Action::Idle => 0,
            Action::TurnLeft => 1,
            Action::TurnRight => 2,
            Action::Accelerate => 3,
            Action::Decelerate => 4,
        }
    }

    pub fn from_index(i: u8) -> Option<Action> {
        Action::ALL.get(i as usize).copied()
    }

    /// The canonical name used in prompts and answers.
    pub fn name(self) -> &'static str {
        match self {
            Action::Idle => "idle",
            Action::TurnLeft => "turn_left",
            Action::TurnRight => "turn_right",
            Action::Accelerate => "accelerate",
            Action::Decelerate => "decelerate",
        }
    }

    /// A human phrase for the action.
    pub fn describe(self) -> &'static str {
        match self {
            Action::Idle => "keep the current lane and speed",
            Action::TurnLeft => "change to the adjacent lane on the left",
            Action::TurnRight => "change to the adjacent lane on the right",
            Action::Accelerate => "speed up",
            Action::Decelerate => "slow down",
        }
    }
}

impl std::fmt::Display for Action {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} ({})", self.index(), self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_mirror_turns_the_other_way_and_keeps_the_speed_actions() {
        assert_eq!(Action::TurnLeft.mirrored(), Action::TurnRight);
        assert_eq!(Action::TurnRight.mirrored(), Action::TurnLeft);
        for a in [Action::Idle, Action::Accelerate, Action::Decelerate] {
            assert_eq!(a.mirrored(), a);
        }
    }

    #[test]
    fn index_round_trips() {
        for a in Action::ALL {
            assert_eq!(Action::from_index(a.index()), Some(a));
        }
        assert_eq!(Action::from_index(5), None);
    }
}
