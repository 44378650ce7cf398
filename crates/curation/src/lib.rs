//! The curation screen as a state machine: `handle(Event) -> Vec<Effect>`. It decides
//! when to pause, turns the operator's verdicts into bank writes and resumes the episode;
//! it performs no I/O. The TUI driver performs the effects and feeds the results back as
//! events; `AutoDriver` (tests, headless use) answers every pause with a fixed verdict.

pub mod audit;
pub mod effects;
mod events;
mod feed;
mod modes;
pub mod runner;
pub mod screen;
pub mod step;
pub mod text;

pub use crosswalk_base::record::{Verdict, VerdictRecord};
pub use events::{Effect, Event, Failed, UiAction};
pub use feed::{CounterfactualAnswer, Feed, Filter, PauseRule, Queue, QueueItem};
pub use screen::Screen;
pub use step::{Origin, Step, Trails};

use crosswalk_base::action::Action;
use crosswalk_base::metrics::Outcome;
use crosswalk_base::world::Road;
use crosswalk_memory::entry::{Entry, Label, NewEntry, Source};
use crosswalk_memory::MemoryConfig;
use std::collections::VecDeque;

#[allow(clippy::large_enum_variant)]
pub enum Mode {
    Reviewing,
    Editing(Box<Editor>),
    Labelling(LabelPicker),
    Help,
    Neighbour(usize),
}

pub struct Editor {
    pub reasoning: text::TextField,
    pub action: Action,
    /// 0 reasoning, 1 action.
    pub field: u8,
}

pub struct LabelPicker {
    pub label: Label,
    pub tags: text::TextField,
}

pub struct Curation {
    pub feed: Feed,
    pub mode: Mode,
    pub road: Road,
    pub current: Option<Step>,
    /// The current step waits for a verdict (live).
    pub paused: bool,
    /// The policy is computing the next step (live).
    pub thinking: bool,
    pub rule: PauseRule,
    /// After a skip, pause at the very next step whatever the rule.
    step_once: bool,
    pub ttc_threshold: f64,
    /// Confidence below which a model's decision is unsure (`llm.unsure_below`).
    pub unsure_below: f64,
    pub bank_name: Option<String>,
    pub entries: usize,
    pub target: Option<usize>,
    /// Stores sent but not yet confirmed durable.
    pub storing: usize,
    pub history: VecDeque<String>,
    pub message: String,
    pub prompt_scroll: u16,
    /// The prompt pane shows the static rules too (folded by default).
    pub show_rules: bool,
    pub neighbour: usize,
    pub tick: u64,
    pub episode_line: String,
    pub done: bool,
    pub memory: MemoryConfig,
    /// Outcomes of the episodes that ended so far.
    pub tally: Tally,
}

/// Episode outcomes so far: how many succeeded, and how many of those were safe (no near
/// miss).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Tally {
    pub episodes: usize,
    pub successes: usize,
    pub near_misses: usize,
    pub safe_successes: usize,
}

impl Tally {
    pub fn add(&mut self, outcome: &Outcome, near_miss: bool) {
        let success = *outcome == Outcome::Finished;
        self.episodes += 1;
        self.successes += success as usize;
        self.near_misses += near_miss as usize;
        self.safe_successes += (success && !near_miss) as usize;
    }

    /// "2/3 ok, 1 safe, 1 near miss" (empty before the first episode ends).
    pub fn line(&self) -> String {
        if self.episodes == 0 {
            return String::new();
        }
        let s = if self.near_misses == 1 { "" } else { "es" };
        format!("{}/{} ok, {} safe, {} near miss{s}", self.successes, self.episodes, self.safe_successes, self.near_misses)
    }
}

const HISTORY: usize = 8;

impl Curation {
    pub fn live(road: Road, rule: PauseRule, bank_name: Option<String>, entries: usize, target: Option<usize>) -> Curation {
        Curation {
            feed: Feed::Live,
            mode: Mode::Reviewing,
            road,
            current: None,
            paused: false,
            thinking: true,
            rule,
            step_once: false,
            ttc_threshold: 3.0,
            unsure_below: crosswalk_llm::LlmConfig::default().unsure_below,
            bank_name,
            entries,
            target,
            storing: 0,
            history: VecDeque::new(),
            message: "starting…".into(),
            prompt_scroll: 0,
            show_rules: false,
            neighbour: 0,
            tick: 0,
            episode_line: String::new(),
            done: false,
            memory: MemoryConfig::default(),
            tally: Tally::default(),
        }
    }

    pub fn recorded(road: Road, steps: Vec<Step>, bank_name: Option<String>, entries: usize, other: Option<String>) -> Curation {
        let first = steps.first().cloned();
        let mut c = Curation::live(road, PauseRule::Every, bank_name, entries, None);
        c.thinking = false;
        c.paused = first.is_some();
        c.current = first;
        c.message = format!("{} recorded decision steps", steps.len());
        c.feed = Feed::Recorded { steps, cursor: 0, filter: Filter::All, counterfactual: None, other, queue: None };
        c
    }

    /// The audit queue of a batch: `steps` holds the queued episodes' steps, `queue` says
    /// which are whose. Opens at the first unreviewed episode's critical step.
    pub fn queued(
        road: Road,
        steps: Vec<Step>,
        queue: Queue,
        bank_name: Option<String>,
        entries: usize,
        other: Option<String>,
    ) -> Curation {
        let mut c = Curation::recorded(road, steps, bank_name, entries, other);
        if let Feed::Recorded { queue: q, .. } = &mut c.feed {
            *q = Some(queue);
        }
        if !c.open_next_unreviewed(None) {
            c.message = format!("{} — nothing left to review", c.queue().map(Queue::progress).unwrap_or_default());
        }
        c
    }

    pub fn queue(&self) -> Option<&Queue> {
        match &self.feed {
            Feed::Recorded { queue, .. } => queue.as_ref(),
            Feed::Live => None,
        }
    }

    /// Open the first unreviewed queue item after `after` (from the start when None, and
    /// wrapping round) at its critical step. False when every item is reviewed.
    fn open_next_unreviewed(&mut self, after: Option<usize>) -> bool {
        let Feed::Recorded { steps, cursor, queue: Some(q), .. } = &mut self.feed else { return false };
        let n = q.items.len();
        let start = after.map_or(0, |a| a + 1);
        let Some(i) = (0..n).map(|k| (start + k) % n).find(|&i| !q.items[i].reviewed) else { return false };
        let item = &q.items[i];
        *cursor = item.critical;
        self.current = steps.get(item.critical).cloned();
        self.message = format!("episode {} of {}: {} — at its critical step", i + 1, n, item.why);
        self.prompt_scroll = 0;
        self.neighbour = 0;
        true
    }

    /// Mark the queue item under the cursor reviewed; the effect persists it.
    fn mark_reviewed(&mut self) -> Vec<Effect> {
        let Feed::Recorded { cursor, queue: Some(q), .. } = &mut self.feed else { return vec![] };
        let Some(i) = q.item_at(*cursor) else { return vec![] };
        if q.items[i].reviewed {
            return vec![];
        }
        q.items[i].reviewed = true;
        vec![Effect::Reviewed { session: q.items[i].session.clone() }]
    }

    /// `]`: this episode is done; open the next unreviewed one.
    fn next_episode(&mut self) -> Vec<Effect> {
        let at = match &self.feed {
            Feed::Recorded { cursor, queue: Some(q), .. } => q.item_at(*cursor),
            _ => {
                self.message = "no queue: start audit with --results DIR".into();
                return vec![];
            }
        };
        let fx = self.mark_reviewed();
        if !self.open_next_unreviewed(at) {
            self.message = format!("{} — the queue is done ({{quit}} quits)", self.queue().map(Queue::progress).unwrap_or_default());
        }
        fx
    }

    pub fn is_live(&self) -> bool {
        matches!(self.feed, Feed::Live)
    }

    fn should_pause(&self, s: &Step) -> bool {
        self.step_once
            || match self.rule {
                PauseRule::Every => true,
                PauseRule::Interaction => s.interaction(self.memory.key),
                PauseRule::Doubtful => s.doubtful(self.ttc_threshold),
                PauseRule::Disagrees => s.disagrees() || s.decision.parsed.status == crosswalk_base::parser::ParseStatus::Fallback,
                PauseRule::Unsure => s.unsure(self.unsure_below),
            }
    }

    fn push_history(&mut self, line: String) {
        self.history.push_front(line);
        self.history.truncate(HISTORY);
    }

    fn verdict(&self, s: &Step, verdict: Verdict, action: Option<Action>, label: Option<Label>) -> VerdictRecord {
        VerdictRecord {
            scenario: s.scenario.clone(),
            seed: s.seed,
            decision: s.index(),
            step: s.decision.obs.step,
            verdict,
            action,
            label,
            entry: None,
        }
    }

    fn draft(&self, s: &Step, reasoning: &str, action: Action, label: Label, tags: Vec<String>, operator: bool) -> Entry {
        let features = s.decision.obs.features_or_road();
        let source = if operator { Source::Operator } else { Source::Auto { policy: s.policy.clone(), model: s.model.clone() } };
        NewEntry {
            id: String::new(),
            now_ms: 0,
            scenario: s.scenario.clone(),
            seed: s.seed,
            step: s.decision.obs.step,
            features,
            normalized: self.memory.normalize(&features),
            scene: s.scene.clone(),
            // An action-only answer (the `chat` layout) gives no reasoning: say what it does.
            reasoning: if reasoning.trim().is_empty() { format!("I {}.", action.describe()) } else { reasoning.to_string() },
            action,
            label,
            tags,
            source,
        }
        .entry()
    }

    /// After a verdict on the current step: store (maybe), record, and move on.
    fn conclude(&mut self, store: Option<Entry>, verdict: VerdictRecord, apply: Action) -> Vec<Effect> {
        let mut fx = Vec::new();
        let label = verdict.verdict.name();
        // A stored verdict is recorded by the driver once the entry is durable (with its id).
        let stores = store.is_some();
        if let Some(draft) = store {
            self.storing += 1;
            self.message = "storing…".into();
            fx.push(Effect::Store { draft: Box::new(draft), verdict: verdict.clone() });
        } else {
            self.push_history(label.to_string());
            self.message = label.to_string();
        }
        match &self.feed {
            Feed::Live => {
                self.paused = false;
                self.thinking = true;
                fx.push(Effect::Resume { action: apply, verdict: (!stores).then_some(verdict) });
            }
            Feed::Recorded { .. } => {
                if !stores {
                    fx.push(Effect::Record(verdict));
                }
                fx.extend(self.mark_reviewed());
            }
        }
        self.mode = Mode::Reviewing;
        fx
    }

    fn has_bank(&self) -> bool {
        self.bank_name.is_some()
    }

    pub fn handle(&mut self, ev: Event) -> Vec<Effect> {
        match ev {
            Event::Thinking => self.thinking = true,
            Event::Tick => self.tick += 1,
            Event::Step(s) => return self.on_step(*s),
            Event::EpisodeDone { scenario, seed, outcome, near_miss } => {
                let close = if near_miss { " (near miss)" } else { "" };
                self.tally.add(&outcome, near_miss);
                self.push_history(format!("{scenario} seed {seed}: {}{close}", outcome.label()));
                self.message = format!("{scenario} seed {seed} ended: {}{close}", outcome.label());
            }
            Event::AllDone => self.finish("all episodes done — {quit} to quit".into()),
            Event::Failed(e) => self.finish(format!("stopped: {e} — {{quit}} to quit")),
            Event::Stored { result, entries } => self.on_stored(result, entries),
            Event::Undone { result, entries } => self.on_undone(result, entries),
            Event::Notice(m) => self.message = m,
            Event::Counterfactual { step, result } => {
                if let Feed::Recorded { counterfactual, .. } = &mut self.feed {
                    *counterfactual = Some((step, result));
                }
                self.message = "counterfactual ready".into();
            }
            Event::EditorInput(input) => match &mut self.mode {
                Mode::Editing(ed) if ed.field == 0 => ed.reasoning.apply(input),
                Mode::Labelling(p) => p.tags.apply(input),
                _ => {}
            },
            Event::Action(a) => return self.action(a),
        }
        vec![]
    }

    /// A new step: pause on it if the rule says so, else drive on with its action.
    fn on_step(&mut self, s: Step) -> Vec<Effect> {
        self.thinking = false;
        self.prompt_scroll = 0;
        self.neighbour = 0;
        self.episode_line = format!("{} seed {}", s.scenario, s.seed);
        let pause = self.should_pause(&s);
        let action = s.decision.parsed.action;
        self.current = Some(s);
        if pause {
            self.step_once = false;
            self.paused = true;
            self.message =
                "paused: {accept} accept · {edit} edit · {label} label · {reject} reject · {skip} step · {continue} continue".into();
            vec![]
        } else {
            self.thinking = true;
            self.message = format!("running to the next pause ({})", self.rule.name());
            vec![Effect::Resume { action, verdict: None }]
        }
    }

    /// Nothing more will come: say so and wait for quit.
    fn finish(&mut self, message: String) {
        self.done = true;
        self.thinking = false;
        self.paused = false;
        self.message = message;
    }

    /// The bank's answer to a store: durable (with the entry's id) or not stored.
    fn on_stored(&mut self, result: Result<String, Failed>, entries: usize) {
        self.storing = self.storing.saturating_sub(1);
        self.entries = entries;
        match result {
            Ok(id) => {
                self.message = format!("stored {id} ✓ durable");
                self.push_history(format!("stored {id}"));
                if self.target.is_some_and(|t| entries >= t) {
                    self.message = format!("stored {id} ✓ — target of {} entries reached", self.target.unwrap_or(0));
                }
            }
            Err(e) => self.message = format!("NOT stored: {e}"),
        }
    }

    /// The bank's answer to an undo.
    fn on_undone(&mut self, result: Result<Option<String>, Failed>, entries: usize) {
        self.entries = entries;
        self.message = match result {
            Ok(Some(id)) => {
                self.push_history(format!("undid {id}"));
                format!("undone: {id} reverted")
            }
            Ok(None) => "nothing to undo".into(),
            Err(e) => format!("undo failed: {e}"),
        };
    }
}

/// Answers every pause with one verdict (tests, headless runs): the same core, another
/// driver.
pub struct AutoDriver {
    pub verdict: UiAction,
}

impl AutoDriver {
    /// Answer the pause the state is at, if any: true when it pressed its key.
    pub fn respond(&self, state: &mut Curation, effects: &mut Vec<Effect>) -> bool {
        if state.paused && effects.is_empty() {
            effects.extend(state.handle(Event::Action(self.verdict)));
            return true;
        }
        false
    }
}

#[cfg(test)]
mod tests;
