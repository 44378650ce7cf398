//! Every screen and mode of the curation TUI, drawn into a fixed-size TestBackend and
//! snapshot-tested (volatile fields filtered).

use crate::support;

use crosswalk_base::action::Action;
use crosswalk_base::observe::snapshot;
use crosswalk_base::prompt::PromptSet;
use crosswalk_base::world::{Ego, Pedestrian, Road};
use crosswalk_curation::{Curation, Event, PauseRule, Step, Trails, UiAction};
use crosswalk_decision::session::Decision;
use crosswalk_memory::{JsonlBank, MemoryConfig, Retriever};
use crosswalk_tui::keymap::Keymap;
use crosswalk_tui::view::draw;
use ratatui::backend::TestBackend;
use ratatui::Terminal;
use std::path::Path;

use support::bin::ROOT;

fn step(raw: &str) -> Step {
    step_in("reference", raw)
}

/// A paused step whose prompt was rendered by prompt layout `layout`.
fn step_in(layout: &str, raw: &str) -> Step {
    let ego = Ego { x: 52.0, y: 0.0, heading: 0.0, speed: 8.0, accel: -3.0, length: 4.5, width: 1.8 };
    let ped = Pedestrian { id: "ped0".into(), x: 70.0, y: 2.4, vx: 0.0, vy: -1.4, radius: 0.25, crossing: true, from_y: None };
    let mut obs = snapshot(&ego, &[ped], &[]);
    obs.step = 55;
    obs.time = 5.5;
    let prompts = PromptSet::load_layout(&Path::new(ROOT).join("prompts"), layout).unwrap();
    let bank = JsonlBank::load(&Path::new(ROOT).join("memory_store/single-crossing.jsonl"), &MemoryConfig::default()).unwrap();
    let neighbours = bank.retrieve(obs.features.as_ref().unwrap());
    // The prompt shows the nearest `prompt_examples` of the k the screen lists.
    let examples: Vec<_> = neighbours.iter().take(MemoryConfig::default().prompt_examples).map(|r| r.example()).collect();
    let prompt = prompts.render(&obs, (1, 3), "Drive east past x = 190 m.", 0.5, &examples).unwrap();
    let scene = prompts.scene(&obs, (1, 3)).unwrap();
    let mut decision = Decision::of_answer(11, obs, prompt, raw);
    decision.wall.latency_ms = 4321.0;
    Step {
        scenario: "single-crossing".into(),
        seed: 7,
        policy: "llm".into(),
        model: Some("smollm2".into()),
        decision,
        scene,
        neighbours,
        expert: Action::Decelerate,
        expert_reasoning: "The pedestrian is close ahead; I slow down.".into(),
        trails: Trails {
            ego: (0..10).map(|i| (42.0 + i as f64, 0.0)).collect(),
            pedestrians: vec![(0..10).map(|i| (70.0, 5.0 - 0.15 * i as f64)).collect()],
        },
        outcome: None,
    }
}

const GOOD: &str = r#"{"reasoning":"ped0 is crossing toward my lane; I slow down and let it cross.","action":"decelerate"}"#;
const EVIL: &str = "\u{1b}[2J\u{1b}]0;pwned\u{7}Action: accelerate";

fn render(app: &Curation, w: u16, h: u16) -> String {
    render_with(app, &Keymap::defaults(), w, h)
}

fn render_with(app: &Curation, keys: &Keymap, w: u16, h: u16) -> String {
    let mut t = Terminal::new(TestBackend::new(w, h)).unwrap();
    t.draw(|f| draw(f, app, keys)).unwrap();
    format!("{}", t.backend())
}

fn live_paused(raw: &str) -> Curation {
    let mut c = Curation::live(Road::reference(), PauseRule::Interaction, Some("curated".into()), 12, Some(82));
    c.handle(Event::Step(Box::new(step(raw))));
    c
}

macro_rules! snap {
    ($name:expr, $text:expr) => {
        insta::with_settings!({ filters => vec![(r"latency \d+ ms", "latency [ms]")] }, {
            insta::assert_snapshot!($name, $text);
        });
    };
}

#[test]
fn reviewing() {
    let c = live_paused(GOOD);
    let screen = render(&c, 120, 36);
    for pane in ["Road", "Prompt", "Neighbours", "Output"] {
        assert!(screen.contains(pane), "{pane} missing");
    }
    assert!(screen.contains("PAUSED") && screen.contains("bank curated 12/82"));
    snap!("reviewing", screen);
}

/// A model's confidence shows in the Output pane: the chosen action's probability, then
/// the mass on each action, largest first.
#[test]
fn reviewing_shows_the_model_s_confidence() {
    let mut c = Curation::live(Road::reference(), PauseRule::Interaction, Some("curated".into()), 12, Some(82));
    let mut s = step_in("chat", "decelerate");
    let mass = [("decelerate", 0.54), ("idle", 0.38), ("accelerate", 0.08)].map(|(a, m)| (a.to_string(), m)).into();
    s.decision.confidence = Some(crosswalk_llm::confidence::Confidence { chosen: 0.54, mass });
    c.handle(Event::Step(Box::new(s)));
    let screen = render(&c, 120, 36);
    assert!(screen.contains("confidence 0.54 (decelerate 0.54, idle 0.38, accelerate 0.08)"), "{screen}");
    snap!("reviewing_confidence", screen);
}

/// The panes show the layout that ran: with the default `chat` layout the Prompt pane
/// reads the examples as chat turns and the action-only answer in the Output pane.
#[test]
fn reviewing_a_chat_layout_step() {
    let mut c = Curation::live(Road::reference(), PauseRule::Interaction, Some("curated".into()), 12, Some(82));
    c.handle(Event::Step(Box::new(step_in("chat", "decelerate"))));
    let screen = render(&c, 120, 36);
    // What changes per step first: the scene, then the examples as the prompt gave them.
    assert!(screen.contains("This step") && screen.contains("Examples in the prompt (3)"), "{screen}");
    assert!(screen.contains("• Speed 5. Pedestrian"), "{screen}");
    let tall = render(&c, 120, 60);
    assert!(tall.contains("→ decelerate"), "{tall}");
    assert!(!screen.contains("[user] Speed"), "the prompt as sent is folded: {screen}");
    snap!("reviewing_chat_layout", screen);
    // s shows it, below the scene and the examples (scrolled to).
    c.handle(Event::Action(UiAction::ToggleRules));
    for _ in 0..6 {
        c.handle(Event::Action(UiAction::ScrollDown));
    }
    let shown = render(&c, 120, 36);
    assert!(shown.contains("s folds the rules") && shown.contains("[user] Speed"), "{shown}");
    assert!(shown.contains("[assistant] decelerate"), "{shown}");
}

#[test]
fn the_editor_wraps_a_long_reasoning() {
    let long = "ped0 steps off the kerb on the left while a second pedestrian waits on the right; the gap closes fast, so I brake now and keep my lane until both are clear of it";
    let mut c = live_paused(&format!(r#"{{"reasoning":"{long}","action":"decelerate"}}"#));
    c.handle(Event::Action(UiAction::Edit));
    let screen = render(&c, 120, 36);
    assert!(screen.contains("until both are clear of it"), "the end of the reasoning is on screen, wrapped: {screen}");
    snap!("editing_long_reasoning", screen);
}

#[test]
fn thinking() {
    let mut c = live_paused(GOOD);
    c.handle(Event::Action(UiAction::Reject));
    c.handle(Event::Tick);
    snap!("thinking", render(&c, 120, 36));
}

#[test]
fn editing() {
    let mut c = live_paused(GOOD);
    c.handle(Event::Action(UiAction::Edit));
    c.handle(Event::Action(UiAction::NextField));
    snap!("editing", render(&c, 120, 36));
}

#[test]
fn labelling() {
    let mut c = live_paused(GOOD);
    c.handle(Event::Action(UiAction::Label));
    c.handle(Event::Action(UiAction::LabelAmbiguous));
    snap!("labelling", render(&c, 120, 36));
}

/// An operator's keymap: accept on y (a now rejects), the rules on v (s now steps), the editor's store
/// on ctrl-w (ctrl-s now cancels). The help, the help bar, the status hint and the pane titles name those keys.
#[test]
fn a_remapped_key_shows_in_the_help_and_the_hints() {
    let mut keys = Keymap::defaults();
    keys.merge("[reviewing]\ny = \"accept\"\na = \"reject\"\nv = \"toggle_rules\"\ns = \"skip\"\n[editing]\nctrl-w = \"confirm\"\nctrl-s = \"cancel\"\n", "mine.toml").unwrap();
    let mut c = Curation::live(Road::reference(), PauseRule::Every, Some("curated".into()), 12, Some(82));
    c.handle(Event::Step(Box::new(step(GOOD))));
    let screen = render_with(&c, &keys, 120, 36);
    let wide = render_with(&c, &keys, 240, 36);
    let status = wide.lines().rev().nth(1).unwrap();
    let bar = screen.lines().last().unwrap();
    assert!(
        status.contains("paused: y accept · e edit · l label · a reject") && bar.contains(" y accept ") && bar.contains(" a reject "),
        "{status}\n{bar}"
    );
    assert!(screen.contains("v shows the rules") && !screen.contains("s shows"), "{screen}");
    snap!("remapped_keys", screen);
    c.handle(Event::Action(UiAction::Help));
    let help = render_with(&c, &keys, 120, 36);
    assert!(help.contains("y accept: store the step") && help.contains("a/x reject"), "{help}");
    c.handle(Event::Action(UiAction::Cancel));
    c.handle(Event::Action(UiAction::Edit));
    let edit = render_with(&c, &keys, 120, 36);
    assert!(edit.contains("Edit the decision (ctrl-w store · tab field · ctrl-s cancel)") && edit.contains(" ctrl-w store "), "{edit}");
}

#[test]
fn help() {
    let mut c = live_paused(GOOD);
    c.handle(Event::Action(UiAction::Help));
    snap!("help", render(&c, 120, 36));
}

#[test]
fn neighbour_entry() {
    let mut c = live_paused(GOOD);
    c.handle(Event::Action(UiAction::NextNeighbour));
    c.handle(Event::Action(UiAction::OpenNeighbour));
    snap!("neighbour_entry", render(&c, 120, 36));
}

#[test]
fn stored_and_hostile_output() {
    let mut c = live_paused(EVIL);
    c.handle(Event::Stored { result: Ok("op-000042".into()), entries: 13 });
    let screen = render(&c, 120, 36);
    assert!(!screen.contains('\u{1b}'), "escape bytes reached the screen");
    assert!(screen.contains("␛"));
    snap!("stored_and_hostile_output", screen);
}

#[test]
fn audit_with_counterfactual() {
    let steps = vec![step(GOOD), step(r#"{"reasoning":"clear","action":"accelerate"}"#)];
    let mut c = Curation::recorded(Road::reference(), steps, Some("curated".into()), 12, Some("llm (smollm2)".into()));
    c.handle(Event::Action(UiAction::Forward));
    c.handle(Event::Counterfactual { step: 1, result: Ok((GOOD.into(), Action::Decelerate)) });
    snap!("audit_counterfactual", render(&c, 120, 36));
}

#[test]
fn smallest_terminal() {
    let c = live_paused(GOOD);
    let screen = render(&c, 80, 24);
    assert!(screen.contains("Road") && screen.contains("Output"));
    snap!("smallest_terminal", screen);
}

#[test]
fn occluded_child_and_episode_tally() {
    // Parked cars at the south kerb hide a child the policy cannot see.
    let ego = Ego { x: 52.0, y: 0.0, heading: 0.0, speed: 4.0, accel: 0.0, length: 4.5, width: 1.8 };
    let parked: Vec<crosswalk_base::world::Parked> = [62.0, 68.0, 74.0]
        .iter()
        .enumerate()
        .map(|(i, &x)| crosswalk_base::world::Parked { id: format!("parked{i}"), x, y: -3.7, length: 4.5, width: 1.8 })
        .collect();
    let child = Pedestrian { id: "ped0".into(), x: 71.0, y: -4.3, vx: 0.0, vy: 0.0, radius: 0.15, crossing: false, from_y: None };
    let obs = crosswalk_base::observe::observe(&crosswalk_base::observe::ObserveInput {
        step: 40,
        time: 4.0,
        ego: &ego,
        ego_lane: 2,
        speed_limit: 13.89,
        perception_range: 60.0,
        pedestrians: std::slice::from_ref(&child),
        vehicles: &[],
        parked: &parked,
        carriageway: None,
    });
    assert!(obs.pedestrians.is_empty(), "the child is hidden from the policy");
    let mut s = step(GOOD);
    s.scene = PromptSet::load(&Path::new(ROOT).join("prompts")).unwrap().scene(&obs, (1, 3)).unwrap();
    s.decision.obs = obs;
    s.neighbours.clear();
    s.trails.pedestrians.clear();
    s.decision.unseen = vec![child];
    let mut c = Curation::live(Road::reference(), PauseRule::Every, Some("curated".into()), 12, Some(82));
    c.handle(Event::EpisodeDone {
        scenario: "occluded-child".into(),
        seed: 1,
        outcome: crosswalk_base::metrics::Outcome::Finished,
        near_miss: true,
    });
    c.handle(Event::EpisodeDone {
        scenario: "occluded-child".into(),
        seed: 2,
        outcome: crosswalk_base::metrics::Outcome::Collision { with: "ped0".into(), agent: "pedestrian".into() },
        near_miss: false,
    });
    c.handle(Event::Step(Box::new(s)));
    let screen = render(&c, 140, 36);
    assert!(screen.contains("ped0 unseen"), "{screen}");
    assert!(screen.contains("episodes 1/2 ok, 0 safe, 1 near miss"), "{screen}");
    snap!("occluded_child_and_episode_tally", screen);
}
