//! Baselines on real SUMO: short training runs, weights round trips, trained policies in
//! the decision loop.

use crate::support;

use crosswalk_base::prompt::PromptSet;
use crosswalk_batch::train::agent::{train, TrainSpec};
use crosswalk_batch::train::env::LearnEnv;
use crosswalk_decision::config::Config;
use crosswalk_decision::episode::{run_episode, RunContext};
use crosswalk_decision::policy::{from_spec, PolicyError};
use crosswalk_decision::session::MemoryRecorder;
use crosswalk_learn::encode::{encode, OBS_DIM};
use crosswalk_learn::net::act;
use crosswalk_learn::net::{Algo, QNet};
use crosswalk_sim::scenario::Catalog;
use crosswalk_sim::{Simulator, SumoSim};
use std::path::Path;

use support::bin::ROOT;

#[test]
fn observation_vector_has_the_documented_layout() {
    use crosswalk_base::observe::snapshot;
    use crosswalk_base::world::{Ego, Pedestrian, Road, Vehicle};
    let ego = Ego { x: 10.0, y: 0.0, heading: 0.0, speed: 7.5, accel: 0.0, length: 4.5, width: 1.8 };
    let peds = [Pedestrian { id: "p".into(), x: 40.0, y: -4.0, vx: 0.0, vy: 1.0, radius: 0.25, crossing: true, from_y: None }];
    let veh = [Vehicle { id: "v".into(), x: 30.0, y: 3.2, heading: 0.0, speed: 8.0, lane: 3, length: 5.0, width: 1.8 }];
    let v = encode(&snapshot(&ego, &peds, &veh), &Road::reference());
    assert_eq!(v.len(), OBS_DIM);
    assert!((v[0] - 0.5).abs() < 1e-6, "speed / 15");
    assert_eq!(v[4], 1.0, "first pedestrian present");
    assert!((v[5] - (40.0 - 12.25) / 60.0).abs() < 1e-6);
    assert_eq!(v[10], 0.0, "no second pedestrian");
    assert!((v[20] - 20.0 / 60.0).abs() < 1e-6, "lane 3 gap ahead");
    assert_eq!(v[16], 1.0, "lane 1 empty");
}

/// Needs SUMO; scripts/test runs it: ignored by a plain `cargo test`, run with
/// `cargo test -- --ignored needs_sumo::` or `scripts/test`.
mod needs_sumo {
    use super::*;

    #[test]
    #[ignore = "needs SUMO; scripts/test runs it"]
    fn train_save_load_and_drive_each_baseline() {
        let config = Config::default();
        let scenario = Catalog::new(Path::new(ROOT).join("scenarios")).resolve("single-crossing").unwrap();
        let mut sim = SumoSim::launch(&config.sim(), &Path::new(ROOT).join("net"), false).unwrap();
        let road = sim.road().clone();
        let prompts = PromptSet::load(&Path::new(ROOT).join("prompts")).unwrap();
        let dir = support::bin::scratch();
        for algo in [Algo::Dqn, Algo::Dueling, Algo::Rpf] {
            let mut env = LearnEnv::new(&config, &scenario, road.clone());
            let spec = TrainSpec { warmup: 64, ..TrainSpec::new(algo, 300) };
            let mut calls = 0;
            let (net, report) = train(&spec, &mut env, &mut sim, &mut |_, _| calls += 1).unwrap();
            assert_eq!(report.steps, 300);
            assert!(report.episodes >= 1 && calls >= 1);
            if algo == Algo::Dqn {
                // The weights are drawn from the training seed: the same seed, the same net.
                let mut env = LearnEnv::new(&config, &scenario, road.clone());
                let (again, _) = train(&spec, &mut env, &mut sim, &mut |_, _| {}).unwrap();
                assert!(again == net, "two trainings with one seed differ");
                let other = TrainSpec { seed: 2, ..spec.clone() };
                let mut env = LearnEnv::new(&config, &scenario, road.clone());
                let (third, _) = train(&other, &mut env, &mut sim, &mut |_, _| {}).unwrap();
                assert!(third != net, "another seed, another net");
            }
            let path = dir.path().join(format!("{}.safetensors", algo.name()));
            net.save(&path).unwrap();
            let loaded = QNet::load(&path).unwrap();
            let mut env = LearnEnv::new(&config, &scenario, road.clone());
            let s = env.reset(&mut sim, 3).unwrap();
            assert_eq!(act(&net, &s), act(&loaded, &s), "{}: weights (and priors) round-trip", algo.name());
            // As a policy in the ordinary decision loop.
            let mut policy = from_spec(&format!("{}:{}", algo.name(), path.display()), None).unwrap();
            let ctx = RunContext { config: &config, prompts: &prompts, scenario: &scenario, memory: None };
            let r = run_episode(&ctx, 1, &mut sim, policy.as_mut(), &mut MemoryRecorder::default()).unwrap();
            assert!(r.metrics.decisions > 0 && r.metrics.fallbacks == 0, "{:?}", r.metrics);
        }
        // A file of another kind, or none, is a clear error.
        match from_spec(&format!("dueling:{}", dir.path().join("dqn.safetensors").display()), None) {
            Err(PolicyError::Weights { message, .. }) => assert!(message.contains("dqn weights"), "{message}"),
            Err(e) => panic!("{e}"),
            Ok(_) => panic!("loaded the wrong kind of weights"),
        }
        assert!(matches!(from_spec("rpf:/no/such/file.safetensors", None), Err(PolicyError::NoWeights { .. })));
    }
}
