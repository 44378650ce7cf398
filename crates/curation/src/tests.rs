//! The state machine alone: events in, state and effects out. No I/O.

use super::*;
use crosswalk_base::observe::{snapshot, Features};
use crosswalk_base::prompt::Prompt;
use crosswalk_base::world::{Ego, Pedestrian};
use crosswalk_decision::session::Decision;

fn step(index: u32, crossing: bool, raw: &str) -> Step {
    let ego = Ego { x: 40.0, y: 0.0, heading: 0.0, speed: 8.0, accel: 0.0, length: 4.5, width: 1.8 };
    // Not crossing: the pedestrian has crossed and stands on the far sidewalk behind the
    // ego, so nothing in the memory key is present.
    let ped = if crossing {
        Pedestrian { id: "ped0".into(), x: 60.0, y: -3.0, vx: 0.0, vy: 1.4, radius: 0.25, crossing, from_y: Some(-5.8) }
    } else {
        Pedestrian { id: "ped0".into(), x: 30.0, y: 5.8, vx: 0.0, vy: 0.0, radius: 0.25, crossing, from_y: Some(-5.8) }
    };
    let mut obs = snapshot(&ego, &[ped], &[]);
    obs.step = index * 5;
    let prompt = Prompt { system: "sys".into(), user: "user".into(), ..Prompt::default() };
    let mut decision = Decision::of_answer(index, obs, prompt, raw);
    decision.wall.latency_ms = 12.0;
    Step {
        scenario: "single-crossing".into(),
        seed: 1,
        policy: "llm".into(),
        model: Some("m".into()),
        decision,
        scene: "scene".into(),
        neighbours: vec![],
        expert: Action::Decelerate,
        expert_reasoning: "The pedestrian is close ahead; I slow down.".into(),
        trails: Trails::default(),
        outcome: None,
    }
}

const DECEL: &str = r#"{"reasoning":"ped crossing, slow down","action":"decelerate"}"#;
const ACCEL: &str = r#"{"reasoning":"clear road","action":"accelerate"}"#;

fn live(rule: PauseRule) -> Curation {
    Curation::live(Road::reference(), rule, Some("bank".into()), 0, Some(82))
}

#[test]
fn pauses_by_rule_and_resumes_otherwise() {
    let mut c = live(PauseRule::Interaction);
    // No crossing pedestrian: the step is passed through with the proposed action.
    let fx = c.handle(Event::Step(Box::new(step(0, false, ACCEL))));
    assert_eq!(fx, vec![Effect::Resume { action: Action::Accelerate, verdict: None }]);
    assert!(!c.paused && c.thinking);
    // A crossing pedestrian: pause and wait.
    assert!(c.handle(Event::Step(Box::new(step(1, true, DECEL)))).is_empty());
    assert!(c.paused);
    // Doubtful: the expert agrees with decelerate at TTC > 3 → not doubtful.
    let mut d = live(PauseRule::Doubtful);
    let mut s = step(2, true, DECEL);
    s.decision.obs.features = Some(Features::pedestrian(20.0, 3.0, 8.0, 1.0, 5.0));
    assert!(!d.handle(Event::Step(Box::new(s))).is_empty());
    // ... but a disagreement is.
    assert!(d.handle(Event::Step(Box::new(step(3, true, ACCEL)))).is_empty());
    assert!(d.paused);
}

/// `unsure` pauses where the model's confidence in its action is below the threshold, and
/// passes steps that are sure, or that have no confidence (a rule policy, a server without
/// log-probabilities).
#[test]
fn unsure_pauses_below_the_confidence_threshold_only() {
    use crosswalk_llm::confidence::Confidence;
    let sure = |index: u32, chosen: Option<f64>| {
        let mut s = step(index, true, DECEL);
        s.decision.confidence = chosen.map(|c| Confidence { chosen: c, mass: [("decelerate".to_string(), c)].into() });
        Box::new(s)
    };
    let mut c = live(PauseRule::Unsure);
    assert_eq!(c.unsure_below, 0.6);
    for chosen in [Some(0.9), None] {
        let fx = c.handle(Event::Step(sure(0, chosen)));
        assert_eq!(fx, vec![Effect::Resume { action: Action::Decelerate, verdict: None }], "{chosen:?}");
    }
    assert!(c.handle(Event::Step(sure(1, Some(0.45)))).is_empty());
    assert!(c.paused);
    let mut c2 = live(PauseRule::Unsure);
    c2.unsure_below = 0.4;
    assert!(!c2.handle(Event::Step(sure(2, Some(0.45)))).is_empty(), "above a lowered threshold");
    // The audit filter keeps the same steps.
    assert!(Filter::Unsure.keeps(&sure(3, Some(0.3)), 3.0, 0.6) && !Filter::Unsure.keeps(&sure(3, None), 3.0, 0.6));
}

#[test]
fn accept_stores_then_resumes_and_durability_is_reported_after() {
    let mut c = live(PauseRule::Every);
    c.handle(Event::Step(Box::new(step(1, true, DECEL))));
    let fx = c.handle(Event::Action(UiAction::Accept));
    assert_eq!(fx.len(), 2);
    let Effect::Store { draft, verdict } = &fx[0] else { panic!("{fx:?}") };
    assert_eq!(draft.current().action, Action::Decelerate);
    assert_eq!(draft.current().label, Label::Good);
    assert_eq!(verdict.verdict, Verdict::Accept);
    assert!(matches!(draft.source, crosswalk_memory::Source::Auto { .. }));
    assert_eq!(fx[1], Effect::Resume { action: Action::Decelerate, verdict: None });
    assert_eq!(c.storing, 1);
    assert!(c.message.contains("storing"), "not stored until the driver says so");
    c.handle(Event::Stored { result: Ok("op-1".into()), entries: 1 });
    assert_eq!((c.storing, c.entries), (0, 1));
    assert!(c.message.contains("op-1") && c.message.contains("durable"));
    // Keys do nothing while the next step is being computed.
    assert!(c.handle(Event::Action(UiAction::Accept)).is_empty());
}

#[test]
fn edit_applies_and_stores_the_operators_decision() {
    let mut c = live(PauseRule::Every);
    c.handle(Event::Step(Box::new(step(1, true, ACCEL))));
    assert!(c.handle(Event::Action(UiAction::Edit)).is_empty());
    assert!(matches!(c.mode, Mode::Editing(_)));
    // Clear the reasoning and type a new one.
    if let Mode::Editing(ed) = &mut c.mode {
        ed.reasoning = super::text::TextField::default();
    }
    for ch in "yield".chars() {
        c.handle(Event::EditorInput(super::text::Edit::Char(ch)));
    }
    c.handle(Event::Action(UiAction::ActionNext)); // accelerate → decelerate
    let fx = c.handle(Event::Action(UiAction::Confirm));
    let Effect::Store { draft, verdict } = &fx[0] else { panic!("{fx:?}") };
    assert_eq!(draft.current().reasoning, "yield");
    assert_eq!(draft.current().action, Action::Decelerate);
    assert_eq!(draft.source, crosswalk_memory::Source::Operator);
    assert_eq!(verdict.verdict, Verdict::Edit);
    assert_eq!(fx[1], Effect::Resume { action: Action::Decelerate, verdict: None }, "the edited action is applied");
    assert!(matches!(c.mode, Mode::Reviewing));
}

#[test]
fn label_reject_skip_continue_and_undo() {
    let mut c = live(PauseRule::Every);
    c.handle(Event::Step(Box::new(step(1, true, DECEL))));
    c.handle(Event::Action(UiAction::Label));
    c.handle(Event::Action(UiAction::LabelUnsafe));
    for ch in "near-miss".chars() {
        c.handle(Event::EditorInput(super::text::Edit::Char(ch)));
    }
    let fx = c.handle(Event::Action(UiAction::Confirm));
    let Effect::Store { draft, .. } = &fx[0] else { panic!("{fx:?}") };
    assert_eq!(draft.current().label, Label::Unsafe);
    assert_eq!(draft.current().tags, vec!["near-miss".to_string()]);

    c.handle(Event::Step(Box::new(step(2, true, DECEL))));
    let fx = c.handle(Event::Action(UiAction::Reject));
    assert_eq!(fx.len(), 1, "reject stores nothing: {fx:?}");
    let Effect::Resume { verdict: Some(v), .. } = &fx[0] else { panic!("{fx:?}") };
    assert_eq!(v.verdict, Verdict::Reject);

    // Skip: pause at the very next step even if the rule would not.
    c.rule = PauseRule::Interaction;
    c.handle(Event::Step(Box::new(step(3, true, DECEL))));
    c.handle(Event::Action(UiAction::Skip));
    assert!(c.handle(Event::Step(Box::new(step(4, false, ACCEL)))).is_empty(), "stepping pauses here");
    // Continue: back to the rule.
    c.handle(Event::Action(UiAction::Continue));
    assert!(!c.handle(Event::Step(Box::new(step(5, false, ACCEL)))).is_empty());

    c.handle(Event::Step(Box::new(step(6, true, DECEL))));
    let fx = c.handle(Event::Action(UiAction::Undo));
    assert_eq!(fx[0], Effect::UndoLast);
    c.handle(Event::Undone { result: Ok(Some("op-1".into())), entries: 0 });
    assert!(c.message.contains("op-1"));
    assert!(c.paused, "undo does not resume");
}

#[test]
fn nothing_is_stored_without_a_bank_or_without_features() {
    let mut c = Curation::live(Road::reference(), PauseRule::Every, None, 0, None);
    c.handle(Event::Step(Box::new(step(1, true, DECEL))));
    assert!(c.handle(Event::Action(UiAction::Accept)).is_empty());
    assert!(c.message.contains("--bank"));
    // The scene key remembers only steps with something in view.
    let mut c = live(PauseRule::Every);
    c.memory.key = crosswalk_base::observe::Key::Scene;
    let mut s = step(1, true, DECEL);
    s.decision.obs.features = None;
    c.handle(Event::Step(Box::new(s)));
    // Nothing in the key: nothing is stored, and `a` moves on as space would.
    let fx = c.handle(Event::Action(UiAction::Accept));
    assert!(matches!(&fx[..], [Effect::Resume { verdict: Some(v), .. }] if v.verdict == Verdict::Skip), "{fx:?}");
    assert!(
        c.message.contains("no pedestrian, parked car or vehicle ahead: nothing to remember at this step — stepped on"),
        "{}",
        c.message
    );
    assert!(c.handle(Event::Action(UiAction::Quit)) == vec![Effect::Quit]);
}

#[test]
fn audit_navigates_filters_and_asks_counterfactuals() {
    let mut steps = vec![step(0, true, DECEL), step(1, true, "gibberish"), step(2, true, ACCEL), step(3, true, DECEL)];
    steps[3].outcome = Some(Outcome::Collision { with: "ped0".into(), agent: "pedestrian".into() });
    let mut c = Curation::recorded(Road::reference(), steps, Some("bank".into()), 0, Some("llm".into()));
    assert_eq!(c.current.as_ref().map(|s| s.index()), Some(0));
    c.handle(Event::Action(UiAction::Forward));
    assert_eq!(c.current.as_ref().map(|s| s.index()), Some(1));
    c.handle(Event::Action(UiAction::Filter)); // fallbacks
    assert_eq!(c.current.as_ref().map(|s| s.index()), Some(1));
    c.handle(Event::Action(UiAction::Forward));
    assert_eq!(c.current.as_ref().map(|s| s.index()), Some(1), "the only fallback");
    for _ in 0..3 {
        c.handle(Event::Action(UiAction::Filter)); // inconsistent, low TTC, collisions
    }
    assert_eq!(c.current.as_ref().map(|s| s.index()), Some(3));
    c.handle(Event::Action(UiAction::Filter)); // disagreements: the accelerate step
    assert_eq!(c.current.as_ref().map(|s| s.index()), Some(2));
    let fx = c.handle(Event::Action(UiAction::Counterfactual));
    assert_eq!(fx, vec![Effect::AskCounterfactual { step: 2 }]);
    c.handle(Event::Counterfactual { step: 2, result: Ok(("{}".into(), Action::Decelerate)) });
    // Verdicts in audit store and log without resuming anything.
    let fx = c.handle(Event::Action(UiAction::Accept));
    assert!(matches!(fx[0], Effect::Store { .. }));
    assert_eq!(fx.len(), 1, "nothing to resume; the driver logs the verdict once stored");
    let fx = c.handle(Event::Action(UiAction::Reject));
    assert!(matches!(&fx[0], Effect::Record(v) if v.verdict == Verdict::Reject));
}

#[test]
fn auto_driver_answers_pauses() {
    let mut c = live(PauseRule::Every);
    let auto = AutoDriver { verdict: UiAction::Accept };
    let mut fx = c.handle(Event::Step(Box::new(step(1, true, DECEL))));
    auto.respond(&mut c, &mut fx);
    assert!(matches!(fx[0], Effect::Store { .. }));
}

#[test]
fn an_action_only_answer_is_stored_with_a_reasoning_that_says_what_it_does() {
    let mut c = live(PauseRule::Every);
    c.handle(Event::Step(Box::new(step(1, true, r#"{"action":"decelerate"}"#))));
    let fx = c.handle(Event::Action(UiAction::Accept));
    let Effect::Store { draft, .. } = &fx[0] else { panic!("{fx:?}") };
    assert_eq!(draft.current().action, Action::Decelerate);
    assert_eq!(draft.current().reasoning, "I slow down.");
}

#[test]
fn a_step_after_the_crossing_has_nothing_to_remember_under_the_scene_key() {
    // The pedestrian has crossed and stands behind the ego: the scene key retrieves
    // nothing there, so nothing is stored there either.
    let mut c = live(PauseRule::Every);
    c.memory.key = crosswalk_base::observe::Key::Scene;
    c.handle(Event::Step(Box::new(step(1, false, ACCEL))));
    // `a` moves on like space (and pauses at the very next step), saying why.
    let fx = c.handle(Event::Action(UiAction::Accept));
    assert_eq!(fx.len(), 1);
    assert!(matches!(&fx[0], Effect::Resume { action: Action::Accelerate, verdict: Some(v) } if v.verdict == Verdict::Skip), "{fx:?}");
    assert!(
        c.message.contains("no pedestrian, parked car or vehicle ahead: nothing to remember at this step — stepped on"),
        "{}",
        c.message
    );
    assert!(!c.paused && c.thinking);
    assert!(c.handle(Event::Step(Box::new(step(2, false, ACCEL)))).is_empty(), "space pauses at the next step whatever the rule");
    // `e` and `l` say why and stay.
    assert!(c.handle(Event::Action(UiAction::Edit)).is_empty());
    assert!(matches!(c.mode, Mode::Reviewing) && c.paused);
    // In an audit, `a` there moves to the next step.
    let mut r = Curation::recorded(Road::reference(), vec![step(0, false, ACCEL), step(1, true, DECEL)], Some("bank".into()), 0, None);
    r.memory.key = crosswalk_base::observe::Key::Scene;
    assert!(r.handle(Event::Action(UiAction::Accept)).is_empty());
    assert_eq!(r.current.as_ref().map(|s| s.index()), Some(1));
    assert!(r.message.contains("stepped on"), "{}", r.message);
}

#[test]
fn take_expert_stores_the_experts_action_and_reasoning_and_drives_on_with_it() {
    let mut c = live(PauseRule::Every);
    c.handle(Event::Step(Box::new(step(1, true, ACCEL))));
    let fx = c.handle(Event::Action(UiAction::TakeExpert));
    let Effect::Store { draft, verdict } = &fx[0] else { panic!("{fx:?}") };
    assert_eq!(
        (draft.current().action, draft.current().reasoning.as_str()),
        (Action::Decelerate, "The pedestrian is close ahead; I slow down.")
    );
    assert_eq!(draft.source, crosswalk_memory::Source::Operator);
    assert_eq!((verdict.verdict, verdict.action), (Verdict::Expert, Some(Action::Decelerate)));
    assert_eq!(fx[1], Effect::Resume { action: Action::Decelerate, verdict: None }, "the episode goes on with the expert's action");
}

#[test]
fn toggle_rules_shows_and_folds_the_static_prompt() {
    let mut c = live(PauseRule::Every);
    assert!(!c.show_rules, "folded by default");
    c.handle(Event::Action(UiAction::ToggleRules));
    assert!(c.show_rules);
    c.handle(Event::Action(UiAction::ToggleRules));
    assert!(!c.show_rules);
}

fn queue_of(items: &[(usize, usize, usize, bool)]) -> Queue {
    Queue {
        items: items
            .iter()
            .enumerate()
            .map(|(i, &(first, len, critical, reviewed))| QueueItem {
                session: format!("sessions/e{i}.jsonl"),
                why: format!("episode {i}"),
                first,
                len,
                critical,
                reviewed,
            })
            .collect(),
    }
}

#[test]
fn the_audit_queue_opens_each_episode_at_its_critical_step_and_counts_what_is_reviewed() {
    // Three episodes of three steps; the first was reviewed before a restart.
    let steps: Vec<Step> = (0..9).map(|i| step(i, true, if i % 3 == 1 { ACCEL } else { DECEL })).collect();
    let q = queue_of(&[(0, 3, 2, true), (3, 3, 5, false), (6, 3, 7, false)]);
    let mut c = Curation::queued(Road::reference(), steps, q, Some("bank".into()), 0, None);
    assert_eq!(c.current.as_ref().map(|s| s.index()), Some(5), "the first unreviewed episode, at its critical step");
    assert_eq!(c.queue().unwrap().progress(), "1 of 3 reviewed");
    // Steps stay within the episode under review.
    c.handle(Event::Action(UiAction::Forward));
    assert_eq!(c.current.as_ref().map(|s| s.index()), Some(5), "5 is this episode's last step");
    c.handle(Event::Action(UiAction::Back));
    c.handle(Event::Action(UiAction::Back));
    c.handle(Event::Action(UiAction::Back));
    assert_eq!(c.current.as_ref().map(|s| s.index()), Some(3), "3 is its first");
    assert!(c.message.contains("in this episode"), "{}", c.message);
    // A verdict marks the episode reviewed (once), to be persisted by the driver.
    let fx = c.handle(Event::Action(UiAction::TakeExpert));
    assert!(matches!(fx[0], Effect::Store { .. }));
    assert_eq!(fx[1], Effect::Reviewed { session: "sessions/e1.jsonl".into() });
    assert_eq!(c.queue().unwrap().progress(), "2 of 3 reviewed");
    let fx = c.handle(Event::Action(UiAction::Reject));
    assert_eq!(fx.len(), 1, "reviewed already: {fx:?}");
    // ] opens the next unreviewed episode at its critical step.
    assert!(c.handle(Event::Action(UiAction::NextEpisode)).is_empty());
    assert_eq!(c.current.as_ref().map(|s| s.index()), Some(7));
    assert!(c.message.contains("episode 3 of 3"), "{}", c.message);
    let fx = c.handle(Event::Action(UiAction::NextEpisode));
    assert_eq!(fx, vec![Effect::Reviewed { session: "sessions/e2.jsonl".into() }]);
    assert!(c.message.contains("3 of 3 reviewed — the queue is done"), "{}", c.message);
    // Without a queue, ] says what it is for.
    let mut r = Curation::recorded(Road::reference(), vec![step(0, true, DECEL)], None, 0, None);
    assert!(r.handle(Event::Action(UiAction::NextEpisode)).is_empty());
    assert!(r.message.contains("--results"));
}

#[test]
fn a_step_beside_parked_cars_with_no_pedestrian_in_sight_can_be_stored() {
    // The occluded-child lesson: slow beside the parked row before anyone is in view.
    let ego = Ego { x: 40.0, y: 0.0, heading: 0.0, speed: 9.0, accel: 0.0, length: 4.5, width: 1.8 };
    let parked = [crosswalk_base::world::Parked { id: "parked0".into(), x: 60.0, y: -3.7, length: 4.5, width: 1.8 }];
    let obs = crosswalk_base::observe::observe(&crosswalk_base::observe::ObserveInput {
        step: 20,
        time: 2.0,
        ego: &ego,
        ego_lane: 2,
        speed_limit: 13.89,
        perception_range: 60.0,
        pedestrians: &[],
        vehicles: &[],
        parked: &parked,
        carriageway: None,
    });
    let mut s = step(4, true, ACCEL);
    s.decision.obs = obs;
    assert!(s.decision.obs.pedestrians.is_empty());
    let mut c = live(PauseRule::Interaction);
    assert!(c.handle(Event::Step(Box::new(s))).is_empty(), "the interaction rule pauses beside parked cars");
    let fx = c.handle(Event::Action(UiAction::TakeExpert));
    let Effect::Store { draft, .. } = &fx[0] else { panic!("{fx:?}") };
    assert_eq!(draft.current().action, Action::Decelerate);
    let occ = draft.features.occluder.expect("the parked car is in the key");
    assert!((occ.ahead - (60.0 - 2.25 - 42.25)).abs() < 1e-9, "{occ:?}");
    assert_eq!(draft.features.phase, None);
    // Under the paper's key the same step has nothing to remember.
    let mut p = live(PauseRule::Every);
    p.memory = crosswalk_memory::MemoryConfig::paper();
    let mut s = step(4, true, ACCEL);
    s.decision.obs.pedestrians.clear();
    s.decision.obs.critical = None;
    s.decision.obs.features = crosswalk_base::observe::measure::scene_key(&s.decision.obs.ego, &[], None, &[], &[], None);
    p.handle(Event::Step(Box::new(s)));
    p.handle(Event::Action(UiAction::TakeExpert));
    assert!(p.message.contains("no pedestrian in view"), "{}", p.message);
}

#[test]
fn the_empty_road_is_taught_under_the_conflict_key() {
    // Nothing in view (the pedestrian is behind): `t` stores the expert's decision there,
    // under the empty road's key, and says so.
    let mut c = live(PauseRule::Every);
    assert_eq!(c.memory.key, crosswalk_base::observe::Key::Conflict);
    c.handle(Event::Step(Box::new(step(1, false, ACCEL))));
    let fx = c.handle(Event::Action(UiAction::TakeExpert));
    let Effect::Store { draft, .. } = &fx[0] else { panic!("{fx:?}") };
    assert_eq!(draft.current().action, Action::Decelerate);
    assert_eq!(draft.features, Features::nothing(8.0));
    // The interaction rule still passes the empty road by.
    let mut c = live(PauseRule::Interaction);
    assert!(!c.handle(Event::Step(Box::new(step(2, false, ACCEL)))).is_empty());
}
