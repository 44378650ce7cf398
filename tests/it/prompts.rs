//! The shipped prompt layouts, rendered from one observation with the neighbours the
//! shipped bank retrieves for it, and snapshot-tested as the model receives them (the
//! request body) and as an operator reads them (`Prompt::full`).

use crate::support;

use crosswalk_base::observe::snapshot;
use crosswalk_base::prompt::{AnswerForm, Example, Prompt, PromptSet};
use crosswalk_base::world::{Ego, Pedestrian};
use crosswalk_llm::{openai, ApiKind, Endpoint, LlmParams};
use crosswalk_memory::{JsonlBank, MemoryConfig, Retriever};
use std::path::Path;

use support::bin::ROOT;

fn observation(ped: bool) -> crosswalk_base::observe::Observation {
    let ego = Ego { x: 52.0, y: 0.0, heading: 0.0, speed: 8.0, accel: 0.0, length: 4.5, width: 1.8 };
    let peds = [Pedestrian { id: "ped0".into(), x: 80.0, y: -4.6, vx: 0.0, vy: 1.3, radius: 0.25, crossing: true, from_y: None }];
    let mut obs = snapshot(&ego, if ped { &peds } else { &[] }, &[]);
    obs.step = 55;
    obs.time = 5.5;
    obs
}

/// The prompt's examples: the nearest `prompt_examples` of the k retrieved.
fn examples(obs: &crosswalk_base::observe::Observation) -> Vec<Example> {
    let cfg = MemoryConfig::default();
    let bank = JsonlBank::load(&Path::new(ROOT).join("memory_store/single-crossing.jsonl"), &cfg).unwrap();
    bank.retrieve(obs.features.as_ref().unwrap()).iter().take(cfg.prompt_examples).map(|r| r.example()).collect()
}

fn render(layout: &str, ped: bool) -> Prompt {
    let prompts = PromptSet::load_layout(&Path::new(ROOT).join("prompts"), layout).unwrap();
    let obs = observation(ped);
    let ex = if ped { examples(&obs) } else { vec![] };
    prompts.render(&obs, (1, 3), "Drive east along the road past x = 190 m.", 0.5, &ex).unwrap()
}

fn body(p: &Prompt) -> String {
    let ep = Endpoint { kind: ApiKind::OpenAi, url: "http://h".into(), model: "m".into(), llama_cpp: true };
    serde_json::to_string_pretty(&openai::body(&ep, &LlmParams::default(), p)).unwrap()
}

#[test]
fn chat_layout_sends_examples_as_turns_nearest_last_and_asks_for_the_action_name_alone() {
    let p = render("chat", true);
    assert_eq!(p.turns.len(), 3, "one turn pair per neighbour");
    // The nearest neighbour is the last example, next to the query.
    let obs = observation(true);
    let nearest = &examples(&obs)[0];
    let prompts = PromptSet::load_layout(&Path::new(ROOT).join("prompts"), "chat").unwrap();
    let alone = prompts.render(&obs, (1, 3), "x", 0.5, std::slice::from_ref(nearest)).unwrap();
    assert_eq!(p.turns.last(), alone.turns.first(), "{:?}", p.turns);
    assert_ne!(p.turns.first(), alone.turns.first());
    assert_eq!(p.answer, AnswerForm::Word);
    assert!(p.completion.is_none());
    // The example scenes and the query read alike (both from features); an example's answer
    // is its action's name, as the model is asked to answer.
    let names: Vec<&str> = crosswalk_base::action::Action::ALL.iter().map(|a| a.name()).collect();
    assert!(
        p.turns.iter().all(|t| t.user.starts_with("Speed ") && t.user.contains(" Pedestrian ") && names.contains(&t.assistant.as_str())),
        "{p:?}"
    );
    assert_eq!(p.user, "Speed 8. Pedestrian 26 m ahead, 5 m right, crossing at 1.3 m/s, TTC 3.2 s.");
    let b = body(&p);
    insta::assert_snapshot!("chat_request", b);
    insta::assert_snapshot!("chat_full", p.full());
}

/// The default layout shows each retrieved example at the ego's speed, answered with what
/// its label says at that speed here (its speed bound carried over, as knn reads it); the
/// policy still gets the neighbours as stored.
#[test]
fn chat_layout_shows_examples_at_the_ego_s_speed_with_their_lesson_there() {
    use crosswalk_base::action::Action;
    use crosswalk_decision::config::Config;
    use crosswalk_decision::decide::DecisionStep;
    use crosswalk_memory::vote::label_at_query;
    let cfg = Config::default();
    let bank = JsonlBank::load(&Path::new(ROOT).join("memory_store/single-crossing.jsonl"), &cfg.memory).unwrap();
    let prompts = PromptSet::load_layout(&Path::new(ROOT).join("prompts"), "chat").unwrap();
    let road = crosswalk_base::world::Road::reference();
    let step = DecisionStep::new(&cfg, &prompts, Some(&bank), &road);
    for speed in [2.0, 8.0, 13.0] {
        let ego = Ego { speed, ..observation(true).ego };
        let obs = snapshot(
            &ego,
            &[Pedestrian { id: "ped0".into(), x: 80.0, y: -4.6, vx: 0.0, vy: 1.3, radius: 0.25, crossing: true, from_y: None }],
            &[],
        );
        let here = obs.features.unwrap();
        let asked = step.ask(&mut crosswalk_decision::policy::Knn::default(), 0, obs, vec![]).unwrap();
        let shown: Vec<_> = asked.retrieved.iter().take(cfg.memory.prompt_examples).collect();
        assert_eq!(asked.prompt.turns.len(), shown.len());
        // Nearest last: turn i shows neighbour n - 1 - i.
        for (t, r) in asked.prompt.turns.iter().zip(shown.iter().rev()) {
            assert!(t.user.starts_with(&format!("Speed {speed:.0}.")), "{speed}: {t:?}");
            let e = r.example();
            let want = label_at_query(e.features.as_ref().unwrap(), e.action, &here, cfg.ego.a_max * cfg.episode.horizon());
            assert_eq!(t.assistant, want.name(), "{speed}: {t:?}");
        }
        // At 2 m/s far from the pedestrian no example says slow down; at 13 m/s 26 m before
        // a pedestrian crossing toward the path, none says speed up.
        let said: Vec<&str> = asked.prompt.turns.iter().map(|t| t.assistant.as_str()).collect();
        if speed == 2.0 {
            assert!(!said.contains(&Action::Decelerate.name()), "{said:?}");
        }
        if speed == 13.0 {
            assert!(!said.contains(&Action::Accelerate.name()), "{said:?}");
        }
    }
}

/// Two neighbours worded alike at the ego's speed ("Speed 9. Road clear ahead.") with two
/// answers would ask the model one question two ways: the nearer one's answer stands, and
/// the farther is left out. Worded alike with the same answer, both stay.
#[test]
fn chat_layout_never_asks_one_question_with_two_answers() {
    use crosswalk_base::action::Action;
    use crosswalk_base::observe::Features;
    let prompts = PromptSet::load_layout(&Path::new(ROOT).join("prompts"), "chat").unwrap();
    let ego = Ego { speed: 9.0, ..observation(false).ego };
    let obs = snapshot(&ego, &[], &[]);
    let clear = |action, distance: f64| Example {
        scene: String::new(),
        reasoning: String::new(),
        action,
        features: Some(Features::nothing(9.0)),
        distance: Some(distance),
    };
    // Nearest first, as retrieval gives them.
    let p = prompts.render(&obs, (1, 3), "x", 0.5, &[clear(Action::Accelerate, 0.01), clear(Action::Idle, 0.02)]).unwrap();
    assert_eq!(p.turns.len(), 1, "{:?}", p.turns);
    assert_eq!((p.turns[0].user.as_str(), p.turns[0].assistant.as_str()), ("Speed 9. Road clear ahead.", "accelerate"));
    let p = prompts.render(&obs, (1, 3), "x", 0.5, &[clear(Action::Idle, 0.01), clear(Action::Accelerate, 0.02)]).unwrap();
    assert_eq!(p.turns.iter().map(|t| t.assistant.as_str()).collect::<Vec<_>>(), ["idle"]);
    let p = prompts.render(&obs, (1, 3), "x", 0.5, &[clear(Action::Accelerate, 0.01), clear(Action::Accelerate, 0.02)]).unwrap();
    assert_eq!(p.turns.len(), 2, "{:?}", p.turns);
}

#[test]
fn chat_layout_without_neighbours_shows_its_default_examples() {
    let p = render("chat", false);
    assert_eq!(p.user, "Speed 8. Road clear ahead.");
    assert_eq!(p.turns.len(), 2);
    assert!(p.turns.iter().all(|t| t.user.ends_with("Road clear ahead.") && t.assistant == "accelerate"), "{:?}", p.turns);
}

#[test]
fn reasoning_layout_bounds_the_reasoning_to_a_short_clause() {
    let p = render("chat-reasoning", true);
    assert_eq!(p.answer, AnswerForm::ReasoningAction);
    assert_eq!(p.reasoning_max_chars, Some(48));
    for t in &p.turns {
        let v: serde_json::Value = serde_json::from_str(&t.assistant).unwrap();
        let r = v["reasoning"].as_str().unwrap();
        assert!(!r.is_empty() && r.len() <= 48, "{r}");
    }
    let b: serde_json::Value = serde_json::from_str(&body(&p)).unwrap();
    assert_eq!(b["response_format"]["json_schema"]["schema"]["properties"]["reasoning"]["maxLength"], 48);
    insta::assert_snapshot!("chat_reasoning_full", p.full());
}

#[test]
fn completion_layout_is_one_text_for_base_models() {
    let p = render("completion", true);
    let text = p.completion.clone().unwrap();
    assert!(text.trim_end().ends_with("Answer:"), "{text}");
    assert_eq!(text.matches("Scene: ").count(), 4, "three examples and the query: {text}");
    let b: serde_json::Value = serde_json::from_str(&body(&p)).unwrap();
    assert_eq!(b["prompt"], serde_json::json!(text));
    assert!(b.get("messages").is_none() && b.get("response_format").is_none());
    assert!(b["grammar"].as_str().unwrap().contains("action ::="), "llama.cpp gets the answer's grammar");
    assert_eq!(b["stop"], serde_json::json!(["\n"]));
    insta::assert_snapshot!("completion_text", text);
}

#[test]
fn reference_layout_is_the_reference_prompt() {
    let p = render("reference", true);
    assert!(p.turns.is_empty() && p.completion.is_none());
    assert_eq!(p.answer, AnswerForm::ReasoningAction);
    assert!(p.user.starts_with("Past decisions in similar situations that turned out well:"), "{}", p.user);
    assert!(p.user.contains("Ego at x = 52.0 m"));
    // Sessions recorded before layouts read the same as a reference prompt today.
    assert_eq!(serde_json::to_value(&p).unwrap().as_object().unwrap().keys().collect::<Vec<_>>(), ["system", "user"]);
    insta::assert_snapshot!("reference_full", p.full());
}

#[test]
fn a_missing_or_broken_layout_is_a_clear_error() {
    let e = PromptSet::load_layout(&Path::new(ROOT).join("prompts"), "nonsense").err().unwrap().to_string();
    assert!(e.contains("nonsense.toml") && e.contains("chat") && e.contains("reference"), "{e}");
    let dir = support::bin::scratch();
    std::fs::write(dir.path().join("mine.toml"), "form = \"chat\"\nanswer = \"action\"\nsystem = \"s.j2\"\nscene = \"c.j2\"\n").unwrap();
    let e = PromptSet::load_layout(dir.path(), "mine").err().unwrap().to_string();
    assert!(e.contains("mine.toml") && e.contains("example_answer"), "{e}");
    std::fs::write(dir.path().join("mine.toml"), "form = \"chat\"\nanswer = \"shout\"\nsystem = \"s.j2\"\nscene = \"c.j2\"\n").unwrap();
    let e = PromptSet::load_layout(dir.path(), "mine").err().unwrap().to_string();
    assert!(e.contains("mine.toml") && e.contains("shout"), "{e}");
}

/// Needs SUMO; scripts/test runs it: ignored by a plain `cargo test`, run with
/// `cargo test -- --ignored needs_sumo::` or `scripts/test`.
mod needs_sumo {
    use super::*;

    /// Expert parity: at every decision of an expert episode of each scenario (real SUMO),
    /// each object an expert rule acts on is in the default layout's prompt.
    #[test]
    #[ignore = "needs SUMO; scripts/test runs it"]
    fn the_default_prompt_shows_every_object_the_expert_acts_on() {
        use crosswalk_decision::config::Config;
        use crosswalk_decision::episode::{run_episode, RunContext};
        use crosswalk_decision::policy::Expert;
        use crosswalk_decision::session::{MemoryRecorder, Record};
        use crosswalk_sim::scenario::Catalog;
        let config = Config::default();
        let mut sim =
            crosswalk_sim::SumoSim::launch(&config.sim(), &Path::new(ROOT).join("net"), false).expect("SUMO must start for this test");
        let road = crosswalk_sim::Simulator::road(&sim).clone();
        let prompts = PromptSet::load_layout(&Path::new(ROOT).join("prompts"), "chat").unwrap();
        let catalog = Catalog::new(Path::new(ROOT).join("scenarios"));
        let expert = Expert::default();
        let mut checked = [0usize; 4];
        for name in catalog.names() {
            let scenario = catalog.resolve(&name).unwrap();
            let ctx = RunContext { config: &config, prompts: &prompts, scenario: &scenario, memory: None };
            for seed in [1, 2] {
                let mut rec = MemoryRecorder::default();
                run_episode(&ctx, seed, &mut sim, &mut Expert::default(), &mut rec).unwrap();
                for r in &rec.records {
                    let Record::Decision(d) = r else { continue };
                    let obs = d.obs.clone();
                    let prompt = prompts.render(&obs, road.road_lane_range(), "Drive east.", 0.5, &[]).unwrap().user;
                    let used = expert.used(&obs, &road);
                    let at = format!("{name} seed {seed} step {}:\n{prompt}", obs.step);
                    for &i in &used.pedestrians {
                        let p = &obs.pedestrians[i];
                        let line = format!(
                            "Pedestrian {:.0} m {}, {:.0} m {}",
                            p.dx.abs(),
                            if p.dx >= 0.0 { "ahead" } else { "behind" },
                            p.dy.abs(),
                            if p.dy >= 0.0 { "left" } else { "right" }
                        );
                        assert!(prompt.contains(&line), "{} ({line}) is not in the prompt at {at}", p.id);
                        checked[0] += 1;
                    }
                    for &i in &used.parked {
                        let v = &obs.parked[i];
                        let side = format!("parked on my {}", if v.dy >= 0.0 { "left" } else { "right" });
                        let covers = prompt.split(". ").filter(|l| l.contains(&side)).any(|l| {
                            let num =
                                |after: &str| l.split(after).nth(1).and_then(|r| r.split(' ').next()).and_then(|n| n.parse::<f64>().ok());
                            let from = if l.contains("beside me") { Some(0.0) } else { num(" from ") };
                            let to = num(" to ");
                            from.is_some_and(|a| a <= v.dx.max(0.0) + 0.5) && to.is_some_and(|b| b >= v.dx + v.length - 0.5)
                        });
                        assert!(covers, "{} ({side}, {:.1}–{:.1} m ahead) is in no parked line at {at}", v.id, v.dx, v.dx + v.length);
                        checked[1] += 1;
                    }
                    for &i in &used.vehicles {
                        let v = &obs.vehicles[i];
                        let bumper = v.dx.abs() - (obs.ego.length + v.length) / 2.0;
                        let dy = v.y - obs.ego.y;
                        if dy.abs() < crosswalk_base::observe::key::SAME_LANE {
                            let line = format!("Car ahead in my lane, {bumper:.0} m");
                            assert!(prompt.contains(&line), "{} ({line}) is not in the prompt at {at}", v.id);
                            checked[2] += 1;
                            continue;
                        }
                        // In an adjacent lane: the room there (a car alongside closes it).
                        let side = if dy > 0.0 { "Left lane: " } else { "Right lane: " };
                        let lane = prompt.split(". ").find(|l| l.contains(side)).unwrap_or_else(|| panic!("no {side} sentence at {at}"));
                        let said = format!("a car {:.0} m {}", bumper.max(0.0), if v.dx > 0.0 { "ahead" } else { "behind" });
                        assert!(lane.contains("a car beside me") || lane.contains(&said), "{} ({said}) is not in {lane:?} at {at}", v.id);
                        checked[3] += 1;
                    }
                }
            }
        }
        assert!(checked.iter().all(|&n| n > 20), "pedestrians, parked vehicles, leads and vehicles beside checked: {checked:?}");
    }
}
