//! Labelling a step: good, unsafe or ambiguous, with free tags, stored on confirm.

use super::super::{Curation, Effect, Mode, UiAction, Verdict};
use crosswalk_memory::entry::Label;

impl Curation {
    /// A key while the label picker is open: pick the label, store or cancel.
    pub(super) fn labelling_action(&mut self, a: UiAction) -> Vec<Effect> {
        let Mode::Labelling(p) = &mut self.mode else { return vec![] };
        match a {
            UiAction::Cancel => self.mode = Mode::Reviewing,
            UiAction::LabelGood => p.label = Label::Good,
            UiAction::LabelUnsafe => p.label = Label::Unsafe,
            UiAction::LabelAmbiguous => p.label = Label::Ambiguous,
            UiAction::NextField | UiAction::ActionNext => {
                p.label = match p.label {
                    Label::Good => Label::Unsafe,
                    Label::Unsafe => Label::Ambiguous,
                    Label::Ambiguous => Label::Good,
                }
            }
            UiAction::Confirm => {
                let label = p.label;
                let tags: Vec<String> =
                    p.tags.text(",").split([',', ' ']).map(|t| t.trim().to_string()).filter(|t| !t.is_empty()).collect();
                let Some(s) = self.current.clone() else { return vec![] };
                let draft = self.draft(&s, &s.decision.parsed.reasoning, s.decision.parsed.action, label, tags, false);
                let v = self.verdict(&s, Verdict::Label, Some(s.decision.parsed.action), Some(label));
                return self.conclude(Some(draft), v, s.decision.parsed.action);
            }
            _ => {}
        }
        vec![]
    }
}
