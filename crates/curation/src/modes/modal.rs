//! Help and a neighbour read whole: any closing key goes back to reviewing.

use super::super::{Curation, Effect, Mode, UiAction};

impl Curation {
    /// A key while help or a neighbour is open.
    pub(super) fn modal_action(&mut self, a: UiAction) -> Vec<Effect> {
        if matches!(a, UiAction::Cancel | UiAction::Help | UiAction::Confirm | UiAction::OpenNeighbour | UiAction::Quit) {
            self.mode = Mode::Reviewing;
        }
        vec![]
    }
}
