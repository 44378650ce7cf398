//! The screen's modes, one file each: what a key does while a step is under review, while
//! its entry is edited or labelled, and while help or a neighbour is open.

mod editing;
mod labelling;
mod modal;
mod reviewing;

use super::{Curation, Effect, Mode, UiAction};

impl Curation {
    /// What the operator's action does in the mode the screen is in.
    pub(super) fn action(&mut self, a: UiAction) -> Vec<Effect> {
        match self.mode {
            Mode::Help | Mode::Neighbour(_) => self.modal_action(a),
            Mode::Editing(_) => self.editing_action(a),
            Mode::Labelling(_) => self.labelling_action(a),
            Mode::Reviewing => self.reviewing_action(a),
        }
    }
}
