//! Editing a step's entry: its reasoning and its action, stored on confirm.

use super::super::{Curation, Effect, Mode, UiAction, Verdict};
use crosswalk_base::action::Action;
use crosswalk_memory::entry::Label;

impl Curation {
    /// A key while the editor is open: switch field, change the action, store or cancel.
    pub(super) fn editing_action(&mut self, a: UiAction) -> Vec<Effect> {
        let Mode::Editing(ed) = &mut self.mode else { return vec![] };
        match a {
            UiAction::Cancel => self.mode = Mode::Reviewing,
            UiAction::NextField => ed.field = 1 - ed.field.min(1),
            UiAction::ActionNext => ed.action = Action::from_index((ed.action.index() + 1) % 5).unwrap_or(ed.action),
            UiAction::ActionPrev => ed.action = Action::from_index((ed.action.index() + 4) % 5).unwrap_or(ed.action),
            UiAction::Confirm => {
                let reasoning = ed.reasoning.text("\n").trim().to_string();
                let action = ed.action;
                let Some(s) = self.current.clone() else { return vec![] };
                if reasoning.is_empty() {
                    self.message = "the reasoning is empty".into();
                    return vec![];
                }
                let draft = self.draft(&s, &reasoning, action, Label::Good, vec![], true);
                let v = self.verdict(&s, Verdict::Edit, Some(action), Some(Label::Good));
                return self.conclude(Some(draft), v, action);
            }
            _ => {}
        }
        vec![]
    }
}
