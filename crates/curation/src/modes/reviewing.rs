//! Reviewing a step: the verdict keys, scrolling, the neighbours, undo, and moving
//! through a recorded run.

use super::super::text;
use super::super::{Curation, Editor, Effect, Feed, LabelPicker, Mode, UiAction, Verdict, VerdictRecord};
use crosswalk_memory::entry::Label;

impl Curation {
    /// A key while a step is under review.
    pub(super) fn reviewing_action(&mut self, a: UiAction) -> Vec<Effect> {
        match a {
            UiAction::Quit => return vec![Effect::Quit],
            UiAction::Help => self.mode = Mode::Help,
            UiAction::PauseRule => {
                self.rule = self.rule.next();
                self.message = format!("pause rule: {}", self.rule.name());
            }
            UiAction::ScrollUp => self.prompt_scroll = self.prompt_scroll.saturating_sub(3),
            UiAction::ScrollDown => self.prompt_scroll = self.prompt_scroll.saturating_add(3),
            UiAction::NextNeighbour => {
                let n = self.current.as_ref().map_or(0, |s| s.neighbours.len());
                if n > 0 {
                    self.neighbour = (self.neighbour + 1) % n;
                }
            }
            UiAction::OpenNeighbour if self.current.as_ref().is_some_and(|s| !s.neighbours.is_empty()) => {
                self.mode = Mode::Neighbour(self.neighbour);
            }
            UiAction::Undo => {
                if !self.has_bank() {
                    self.message = "no bank to undo in".into();
                    return vec![];
                }
                self.message = "undoing…".into();
                let record = match &self.current {
                    Some(s) => self.verdict(s, Verdict::Undo, None, None),
                    None => VerdictRecord {
                        scenario: String::new(),
                        seed: 0,
                        decision: 0,
                        step: 0,
                        verdict: Verdict::Undo,
                        action: None,
                        label: None,
                        entry: None,
                    },
                };
                return vec![Effect::UndoLast, Effect::Record(record)];
            }
            UiAction::Forward | UiAction::Back | UiAction::Filter => self.navigate(a),
            UiAction::Counterfactual => {
                if let Feed::Recorded { cursor, other, .. } = &self.feed {
                    if other.is_none() {
                        self.message = "no other model or bank: start audit with --llm or --memory".into();
                        return vec![];
                    }
                    self.message = "asking the other model…".into();
                    return vec![Effect::AskCounterfactual { step: *cursor }];
                }
            }
            UiAction::ToggleRules => {
                self.show_rules = !self.show_rules;
                self.prompt_scroll = 0;
            }
            UiAction::NextEpisode => return self.next_episode(),
            UiAction::Accept
            | UiAction::TakeExpert
            | UiAction::Edit
            | UiAction::Label
            | UiAction::Reject
            | UiAction::Skip
            | UiAction::Continue => {
                return self.verdict_key(a);
            }
            _ => {}
        }
        vec![]
    }

    fn verdict_key(&mut self, a: UiAction) -> Vec<Effect> {
        let Some(s) = self.current.clone() else { return vec![] };
        if self.is_live() && !self.paused {
            return vec![];
        }
        let stores = matches!(a, UiAction::Accept | UiAction::TakeExpert | UiAction::Edit | UiAction::Label);
        if stores && !self.has_bank() {
            self.message = "no bank: pass --bank DIR to store entries".into();
            return vec![];
        }
        if let Some(why) = s.decision.obs.nothing_to_remember(self.memory.key).filter(|_| stores) {
            if matches!(a, UiAction::Accept | UiAction::TakeExpert) {
                // Nothing to store: go on as `step` would, and say why.
                let fx = self.verdict_key(UiAction::Skip);
                self.message = format!("{why}: nothing to remember at this step — stepped on");
                return fx;
            }
            self.message = format!("{why}: nothing to remember at this step");
            return vec![];
        }
        match a {
            UiAction::Accept => {
                let draft = self.draft(&s, &s.decision.parsed.reasoning, s.decision.parsed.action, Label::Good, vec![], false);
                let v = self.verdict(&s, Verdict::Accept, Some(s.decision.parsed.action), Some(Label::Good));
                self.conclude(Some(draft), v, s.decision.parsed.action)
            }
            UiAction::TakeExpert => {
                let draft = self.draft(&s, &s.expert_reasoning, s.expert, Label::Good, vec![], true);
                let v = self.verdict(&s, Verdict::Expert, Some(s.expert), Some(Label::Good));
                self.conclude(Some(draft), v, s.expert)
            }
            UiAction::Edit => {
                let reasoning = text::TextField::new(&s.decision.parsed.reasoning, "why this action");
                self.mode = Mode::Editing(Box::new(Editor { reasoning, action: s.decision.parsed.action, field: 0 }));
                vec![]
            }
            UiAction::Label => {
                self.mode = Mode::Labelling(LabelPicker { label: Label::Good, tags: text::TextField::default() });
                vec![]
            }
            UiAction::Reject => {
                let v = self.verdict(&s, Verdict::Reject, Some(s.decision.parsed.action), None);
                self.conclude(None, v, s.decision.parsed.action)
            }
            UiAction::Skip | UiAction::Continue => {
                if a == UiAction::Skip {
                    self.step_once = true;
                }
                if !self.is_live() {
                    self.navigate(UiAction::Forward);
                    return vec![];
                }
                self.paused = false;
                self.thinking = true;
                self.message =
                    if a == UiAction::Skip { "stepping".into() } else { format!("continuing (pause rule: {})", self.rule.name()) };
                vec![Effect::Resume {
                    action: s.decision.parsed.action,
                    verdict: Some(self.verdict(&s, Verdict::Skip, None, None)).filter(|_| a == UiAction::Skip),
                }]
            }
            _ => vec![],
        }
    }

    fn navigate(&mut self, a: UiAction) {
        let (threshold, unsure_below) = (self.ttc_threshold, self.unsure_below);
        let Feed::Recorded { steps, cursor, filter, queue, .. } = &mut self.feed else { return };
        if a == UiAction::Filter {
            *filter = filter.next();
        }
        // In a queue, the steps of the episode under review (] moves on to the next one).
        let episode = queue.as_ref().and_then(|q| q.item_at(*cursor).map(|i| q.items[i].steps()));
        let keep: Vec<usize> =
            episode.clone().unwrap_or(0..steps.len()).filter(|&i| filter.keeps(&steps[i], threshold, unsure_below)).collect();
        let scope = if episode.is_some() { " in this episode" } else { "" };
        if keep.is_empty() {
            self.message = format!("filter {}: no steps{scope}", filter.name());
            return;
        }
        let next = match a {
            UiAction::Forward => keep.iter().copied().find(|&i| i > *cursor).unwrap_or(*cursor),
            UiAction::Back => keep.iter().rev().copied().find(|&i| i < *cursor).unwrap_or(*cursor),
            _ => {
                if keep.contains(cursor) {
                    *cursor
                } else {
                    keep[0]
                }
            }
        };
        let next = if keep.contains(&next) { next } else { keep[0] };
        *cursor = next;
        let pos = keep.iter().position(|&i| i == next).unwrap_or(0);
        self.message = format!("step {} of {}{scope} ({}: {})", pos + 1, keep.len(), filter.name(), keep.len());
        self.current = Some(steps[next].clone());
        self.prompt_scroll = 0;
        self.neighbour = 0;
    }
}
