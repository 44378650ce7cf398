use super::*;
use crate::policy::{Constant, Expert};
use crate::session::{without_wall, Decision, MemoryRecorder};
use crosswalk_sim::FreeSim;
use std::path::Path;

fn setup() -> (Config, PromptSet, Scenario) {
    let prompts = PromptSet::load(Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../prompts"))).unwrap();
    let scenario = Scenario::load(Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/single-crossing.toml"))).unwrap();
    (Config::default(), prompts, scenario)
}

#[test]
fn expert_finishes_and_constant_collides_in_memory() {
    let (config, prompts, scenario) = setup();
    let ctx = RunContext { config: &config, prompts: &prompts, scenario: &scenario, memory: None };
    let mut expert_ok = 0;
    let mut constant_hits = 0;
    for seed in 1..=10 {
        let mut sim = FreeSim::new(0.1);
        let r = run_episode(&ctx, seed, &mut sim, &mut Expert::default(), &mut MemoryRecorder::default()).unwrap();
        expert_ok += r.metrics.success as u32;
        let r = run_episode(&ctx, seed, &mut sim, &mut Constant::default(), &mut MemoryRecorder::default()).unwrap();
        constant_hits += matches!(r.outcome, Outcome::Collision { .. }) as u32;
    }
    assert_eq!(expert_ok, 10);
    assert!(constant_hits >= 5, "constant collided in {constant_hits} of 10");
}

#[test]
fn same_seed_same_records() {
    let (config, prompts, scenario) = setup();
    let ctx = RunContext { config: &config, prompts: &prompts, scenario: &scenario, memory: None };
    let run = || {
        let mut rec = MemoryRecorder::default();
        run_episode(&ctx, 7, &mut FreeSim::new(0.1), &mut Expert::default(), &mut rec).unwrap();
        rec.records.iter().skip(1).map(without_wall).collect::<Vec<_>>()
    };
    let (a, b) = (run(), run());
    assert!(a.len() > 10);
    assert_eq!(a, b);
}

#[test]
fn an_occluded_child_is_absent_from_prompt_and_features_until_it_is_in_sight() {
    let (config, prompts, _) = setup();
    let scenario = Scenario::load(Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/occluded-child.toml"))).unwrap();
    let ctx = RunContext { config: &config, prompts: &prompts, scenario: &scenario, memory: None };
    let mut rec = MemoryRecorder::default();
    let r = run_episode(&ctx, 3, &mut FreeSim::new(0.1), &mut Expert::default(), &mut rec).unwrap();
    assert!(r.metrics.success, "{:?}", r.outcome);
    let decisions: Vec<&Decision> =
        rec.records.iter().filter_map(|r| if let Record::Decision(d) = r { Some(d.as_ref()) } else { None }).collect();
    let hidden: Vec<&&Decision> = decisions.iter().filter(|d| !d.unseen.is_empty()).collect();
    let seen: Vec<&&Decision> = decisions.iter().filter(|d| !d.obs.pedestrians.is_empty()).collect();
    assert!(!hidden.is_empty() && !seen.is_empty(), "hidden at {} and seen at {} decisions", hidden.len(), seen.len());
    for d in &hidden {
        let key = d.obs.features.expect("the parked cars are in the memory key");
        assert!(
            d.obs.pedestrians.is_empty() && key.phase.is_none() && key.others == 0,
            "step {}: a hidden child leaks into the observation",
            d.obs.step
        );
        assert!(key.occluder.is_some(), "step {}: {key:?}", d.obs.step);
        assert!(!d.prompt.user.contains("ped0"), "step {}: {}", d.obs.step, d.prompt.user);
        assert!(d.prompt.user.contains("it blocks the view behind it"), "the prompt names the parked cars: {}", d.prompt.user);
    }
    let first_seen = seen[0];
    assert!(first_seen.obs.step > hidden[0].obs.step, "hidden first, then seen");
    assert!(
        first_seen.prompt.user.contains("ped0:") && first_seen.obs.features.is_some_and(|f| f.phase.is_some()),
        "{}",
        first_seen.prompt.user
    );
    // Seen once it has stepped past the parked cars' road-side edge.
    assert!(first_seen.obs.pedestrians[0].y.abs() < 3.0, "{:?}", first_seen.obs.pedestrians[0]);
}

/// Yielding is never a timeout: a pedestrian waiting at the kerb crosses once the ego
/// has stood before its line, and the ego can go once it has crossed.
#[test]
fn a_waiting_pedestrian_crosses_after_the_ego_yields() {
    let (config, prompts, _) = setup();
    let text = "name = \"yield\"\n[crossing]\nx = 30\n[[pedestrian]]\nside = \"south\"\nspeed = 1.4\nscript = [{ walk = \"far\" }]\n";
    let scenario = Scenario::parse(text, "yield.toml").unwrap();
    let ctx = RunContext { config: &config, prompts: &prompts, scenario: &scenario, memory: None };
    // Brake to a stop about 12 m before the line, stand 9 s, then drive on.
    let mut policy = crate::policy::from_spec("plan:444444000000000000000000/3", None).unwrap();
    let mut rec = MemoryRecorder::default();
    let r = run_episode(&ctx, 1, &mut FreeSim::new(0.1), policy.as_mut(), &mut rec).unwrap();
    assert_eq!(r.outcome, Outcome::Finished, "{:?}", r.metrics);
    let decisions: Vec<&Decision> =
        rec.records.iter().filter_map(|r| if let Record::Decision(d) = r { Some(d.as_ref()) } else { None }).collect();
    let first = decisions.iter().position(|d| d.obs.pedestrians.first().is_some_and(|p| p.crossing)).expect("it crossed");
    assert!(decisions[first - 1].obs.ego.speed < 0.5 && decisions[first].obs.ego.speed < 0.5, "it crossed while the ego stood");
    assert!(decisions[first].obs.time >= 3.0 + crosswalk_sim::scenario::script::YIELD_ACCEPT, "after the ego had stood a while");
    assert!(r.metrics.min_pet.is_some_and(|t| t > 1.0), "the ego crossed its path well after it: {:?}", r.metrics.min_pet);
}

#[test]
fn hitting_a_parked_car_is_a_collision() {
    let (config, prompts, _) = setup();
    let scenario = Scenario::load(Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/occluded-child.toml"))).unwrap();
    let ctx = RunContext { config: &config, prompts: &prompts, scenario: &scenario, memory: None };
    // A seed whose parked cars stand at the south kerb: keeping right runs into the
    // first of them long before the child steps out.
    let road = Road::reference();
    let seed = (1..50).find(|&s| scenario.instantiate(s, &road).parked[0].y < 0.0).unwrap();
    let r = run_episode(&ctx, seed, &mut FreeSim::new(0.1), &mut Constant(Action::TurnRight), &mut MemoryRecorder::default()).unwrap();
    assert_eq!(r.outcome, Outcome::Collision { with: "parked0".into(), agent: "parked vehicle".into() });
}

/// A hook that puts the expert's action in place of a constant driver's: the episode is
/// the expert's (the same outcome and metrics), while the session still records what the
/// policy answered.
#[test]
fn a_hook_puts_its_action_in_place_of_the_policys() {
    use crate::decide::Answered;
    use crate::session::Recorder;
    struct ExpertSteers(Expert);
    impl Hook for ExpertSteers {
        fn decided(&mut self, ep: &Episode, d: &Answered, _: &mut dyn Recorder) -> Result<Flow, EpisodeError> {
            Ok(Flow::Apply { action: self.0.choose(&d.obs, &ep.road).0, then: vec![] })
        }
    }
    let (config, prompts, scenario) = setup();
    let ctx = RunContext { config: &config, prompts: &prompts, scenario: &scenario, memory: None };
    let live = |hook: &mut dyn Hook, policy: &mut dyn Policy, rec: &mut MemoryRecorder| {
        let how = Drive { crossings: Crossings::Live, ..Drive::new(hook) };
        drive_episode(&ctx, 4, &mut FreeSim::new(0.1), policy, rec, how).unwrap()
    };
    let expert = live(&mut PolicyDrives, &mut Expert::default(), &mut MemoryRecorder::default());
    let mut rec = MemoryRecorder::default();
    let steered = live(&mut ExpertSteers(Expert::default()), &mut Constant::default(), &mut rec);
    assert!(expert.metrics.success);
    assert_eq!((steered.outcome, steered.metrics.steps), (expert.outcome, expert.metrics.steps));
    let answered: Vec<Action> = actions(&rec.records).into_iter().map(|(_, a)| a).collect();
    assert!(!answered.is_empty() && answered.iter().all(|a| *a == Constant::default().0), "{answered:?}");
}

/// A hook that stops, at a decision or at a step, ends the episode as truncated with its
/// summary written.
#[test]
fn a_hook_that_stops_truncates_the_episode() {
    use crate::decide::Answered;
    use crate::session::Recorder;
    struct StopAt(u32);
    impl Hook for StopAt {
        fn decided(&mut self, _: &Episode, d: &Answered, _: &mut dyn Recorder) -> Result<Flow, EpisodeError> {
            Ok(if d.index >= self.0 { Flow::Stop } else { Flow::policy(d) })
        }
        fn stepped(&mut self, ep: &Episode) -> std::ops::ControlFlow<()> {
            if ep.step >= 200 {
                std::ops::ControlFlow::Break(())
            } else {
                std::ops::ControlFlow::Continue(())
            }
        }
    }
    let (config, prompts, scenario) = setup();
    let ctx = RunContext { config: &config, prompts: &prompts, scenario: &scenario, memory: None };
    for (at, decisions, steps) in [(3, 3, None), (1000, 40, Some(200))] {
        let mut rec = MemoryRecorder::default();
        let r = drive_episode(&ctx, 2, &mut FreeSim::new(0.1), &mut Expert::default(), &mut rec, Drive::new(&mut StopAt(at))).unwrap();
        assert_eq!(r.outcome, Outcome::Truncated);
        assert_eq!(actions(&rec.records).len(), decisions, "decisions recorded before the stop");
        if let Some(s) = steps {
            assert_eq!(r.metrics.steps, s);
        }
        assert!(matches!(rec.records.last(), Some(Record::Summary(s)) if s.outcome == Outcome::Truncated));
    }
}

/// Pipelined, each answer is applied one decision after it was asked, so it is asked from
/// the scene foreseen for then: where the ego will be under its targets (exactly, the
/// planner is deterministic), each pedestrian moved on at its velocity. A walker crossing
/// at a steady pace is where it was foreseen; the scene as it stood when asking is
/// half a second of walking off.
#[test]
fn a_pipelined_answer_is_asked_from_the_scene_foreseen_for_when_it_lands() {
    use crate::decide::Answered;
    use crate::session::Recorder;
    #[derive(Default)]
    struct Compare {
        ego_off: Vec<f64>,
        walker_off: Vec<f64>,
        steps: Vec<(u32, u32)>,
    }
    impl Hook for Compare {
        fn decided(&mut self, ep: &Episode, d: &Answered, _: &mut dyn Recorder) -> Result<Flow, EpisodeError> {
            let truth = ep.observe();
            self.steps.push((d.obs.step, truth.step));
            self.ego_off.push((d.obs.ego.x - truth.ego.x).hypot(d.obs.ego.y - truth.ego.y));
            for p in &d.obs.pedestrians {
                if let Some(t) = truth.pedestrians.iter().find(|t| t.id == p.id && t.vx.hypot(t.vy) > 0.5) {
                    self.walker_off.push((p.x - t.x).hypot(p.y - t.y));
                }
            }
            Ok(Flow::policy(d))
        }
    }
    let (config, prompts, scenario) = setup();
    let ctx = RunContext { config: &config, prompts: &prompts, scenario: &scenario, memory: None };
    let mut hook = Compare::default();
    let how = Drive { crossings: Crossings::Live, pipelined: Some(true), ..Drive::new(&mut hook) };
    let r = drive_episode(&ctx, 3, &mut FreeSim::new(0.1), &mut Expert::default(), &mut MemoryRecorder::default(), how).unwrap();
    assert!(r.metrics.success, "{:?}", r.outcome);
    assert!(hook.steps.len() > 20);
    assert!(hook.steps.iter().all(|(asked, applied)| asked == applied), "{:?}", hook.steps);
    assert!(hook.ego_off.iter().all(|&e| e < 1e-9), "{:?}", hook.ego_off);
    assert!(hook.walker_off.len() >= 5, "a walker is in view at {} decisions", hook.walker_off.len());
    let mean = hook.walker_off.iter().sum::<f64>() / hook.walker_off.len() as f64;
    assert!(mean < 0.2, "a walker was {mean:.2} m from where it was foreseen, on average");
}

/// Pipelined, a dart from the kerb comes unforeseen: the answer that read the scene
/// without it is asked again from the scene as it is, so every applied answer read the
/// scene it acts in (within the foresight tolerance).
#[test]
fn a_pipelined_answer_the_scene_overtook_is_asked_again() {
    let (config, prompts, _) = setup();
    let scenario = Scenario::load(Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/kerb-dart.toml"))).unwrap();
    let ctx = RunContext { config: &config, prompts: &prompts, scenario: &scenario, memory: None };
    let mut again = 0;
    for seed in 1..=5 {
        let mut rec = MemoryRecorder::default();
        let mut hook = PolicyDrives;
        let how = Drive { pipelined: Some(true), ..Drive::new(&mut hook) };
        let r = drive_episode(&ctx, seed, &mut FreeSim::new(0.1), &mut Expert::default(), &mut rec, how).unwrap();
        assert!(r.metrics.success, "seed {seed}: {:?}", r.outcome);
        again += r.policy.asked_again;
        let decisions: Vec<&Decision> =
            rec.records.iter().filter_map(|r| if let Record::Decision(d) = r { Some(d.as_ref()) } else { None }).collect();
        assert!(decisions.iter().all(|d| d.obs.step == d.applied_step));
    }
    assert!(again >= 5, "the darts were asked again {again} times in 5 episodes");
}

/// The expert's answers timed as a model's, every `cached_every`-th one from the response
/// cache; counts the requests that reach it.
struct AsModel {
    expert: Expert,
    requests: u32,
    cached_every: u32,
}

impl crate::policy::Policy for AsModel {
    fn info(&self) -> crate::policy::PolicyInfo {
        self.expert.info()
    }
    fn request(&mut self, input: &crate::policy::DecisionInput) -> Result<crate::policy::Pending, crate::policy::PolicyError> {
        self.requests += 1;
        let mut p = self.expert.request(input)?.wait();
        p.latency_ms = Some(1.0);
        p.cached = self.requests.is_multiple_of(self.cached_every);
        Ok(crate::policy::Pending::Ready(p))
    }
}

/// The calls an episode counts are the requests that reached the model: those of the
/// passes that time the crossings too, not the answers served again from them nor those
/// from the response cache.
#[test]
fn model_calls_count_the_passes_and_leave_out_what_was_served_again_or_cached() {
    let (config, prompts, scenario) = setup();
    assert!(Episode::new(&config, &scenario, 1, &crosswalk_base::world::Road::reference()).has_timed_crossings());
    let ctx = RunContext { config: &config, prompts: &prompts, scenario: &scenario, memory: None };
    for cached_every in [u32::MAX, 3] {
        let mut policy = AsModel { expert: Expert::default(), requests: 0, cached_every };
        let r = run_episode(&ctx, 4, &mut FreeSim::new(0.1), &mut policy, &mut MemoryRecorder::default()).unwrap();
        let cached = policy.requests / cached_every;
        assert_eq!(r.policy.model_calls, policy.requests - cached, "{} requests, {cached} cached", policy.requests);
        let decisions = r.metrics.decisions;
        assert!(policy.requests > decisions, "the pass asked too: {} requests for {decisions} decisions", policy.requests);
        assert!(policy.requests < 2 * decisions, "the episode was served the pass's answers: {} requests", policy.requests);
    }
}

#[test]
fn a_sumo_collision_with_a_parked_vehicle_alone_is_left_to_the_footprints() {
    let ids = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    assert_eq!(sumo_collision(&ids(&["veh0", "parked1"])), None, "the ego is not in it");
    assert_eq!(sumo_collision(&ids(&["ego", "veh0"])).as_deref(), Some("veh0"));
    assert_eq!(sumo_collision(&ids(&["ego", "parkedObstructionLarge"])), None);
    assert_eq!(sumo_collision(&ids(&["parked0", "ego", "veh1"])).as_deref(), Some("veh1"));
    assert_eq!(sumo_collision(&ids(&["ego"])).as_deref(), Some(""));
}
