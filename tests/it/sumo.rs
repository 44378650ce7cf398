//! Integration tests against the real SUMO (Debian's `sumo` package).

use crate::support;

use crosswalk_base::metrics::Outcome;
use crosswalk_base::prompt::PromptSet;
use crosswalk_base::world::{Ego, Pedestrian, Road};
use crosswalk_batch::batch::{run_batch, BatchSpec};
use crosswalk_decision::config::Config;
use crosswalk_decision::episode::{actions, run_episode, RunContext};
use crosswalk_decision::policy::{Constant, Expert, Replay};
use crosswalk_decision::session::{read_session, without_wall, MemoryRecorder, Record, SessionWriter};
use crosswalk_sim::scenario::{Catalog, Scenario};
use crosswalk_sim::{EpisodeStart, SimError, Simulator, StepReport, SumoSim};
use std::path::PathBuf;
use std::sync::atomic::{AtomicU32, Ordering};

fn root() -> PathBuf {
    PathBuf::from(support::bin::ROOT)
}

fn launch(config: &Config) -> SumoSim {
    SumoSim::launch(&config.sim(), &root().join("net"), false).unwrap_or_else(|e| panic!("SUMO must start for this test: {e}"))
}

fn scenario(name: &str) -> Scenario {
    Catalog::new(root().join("scenarios")).resolve(name).unwrap()
}

fn prompts() -> PromptSet {
    PromptSet::load(&root().join("prompts")).unwrap()
}

/// Kills the real SUMO process in the middle of one episode.
struct KillDuring {
    inner: SumoSim,
    episode: u32,
    kill_episode: u32,
    step: u32,
    kill_step: u32,
}

impl Simulator for KillDuring {
    fn road(&self) -> &Road {
        self.inner.road()
    }
    fn describe(&self) -> String {
        self.inner.describe()
    }
    fn version(&self) -> String {
        self.inner.version()
    }
    fn start_episode(&mut self, start: &EpisodeStart) -> Result<(), SimError> {
        self.episode += 1;
        self.step = 0;
        self.inner.start_episode(start)
    }
    fn step(&mut self, ego: &Ego, pedestrians: &[Pedestrian]) -> Result<StepReport, SimError> {
        self.step += 1;
        if self.episode == self.kill_episode && self.step == self.kill_step {
            // SAFETY: signalling a child process we own.
            unsafe { libc::kill(self.inner.pid() as i32, libc::SIGKILL) };
        }
        self.inner.step(ego, pedestrians)
    }
}

#[test]
fn missing_sumo_says_how_to_install() {
    let mut config = Config::default();
    config.sumo.binary = "/nonexistent/bin/sumo".into();
    match SumoSim::launch(&config.sim(), &root().join("net"), false) {
        Err(e @ SimError::NotFound { .. }) => {
            let m = e.to_string();
            assert!(m.contains("/nonexistent/bin/sumo") && m.contains("apt-get install -y sumo") && m.contains("scripts/setup"), "{m}");
        }
        Err(e) => panic!("wrong error: {e}"),
        Ok(_) => panic!("launched a missing binary"),
    }
}

/// Needs SUMO; scripts/test runs it: ignored by a plain `cargo test`, run with
/// `cargo test -- --ignored needs_sumo::` or `scripts/test`.
mod needs_sumo {
    use super::*;

    #[test]
    #[ignore = "needs SUMO; scripts/test runs it"]
    fn road_geometry_comes_from_sumo() {
        let sim = launch(&Config::default());
        let road = sim.road();
        let reference = Road::reference();
        assert_eq!(road.lanes.len(), 5);
        for (got, want) in road.lanes.iter().zip(&reference.lanes) {
            assert_eq!(got.index, want.index);
            assert_eq!(got.sidewalk, want.sidewalk, "lane {}", got.index);
            assert!((got.y_center - want.y_center).abs() < 1e-6, "lane {} at y = {}", got.index, got.y_center);
            assert!((got.width - want.width).abs() < 1e-6);
        }
        assert!((road.length - 200.0).abs() < 1e-6);
        assert!(sim.version.contains("1."), "{}", sim.version);
    }

    #[test]
    #[ignore = "needs SUMO; scripts/test runs it"]
    fn expert_finishes_and_constant_collides_on_sumo() {
        let config = Config::default();
        let mut sim = launch(&config);
        let prompts = prompts();
        let scenario = scenario("single-crossing");
        let ctx = RunContext { config: &config, prompts: &prompts, scenario: &scenario, memory: None };
        let (mut ok, mut hits) = (0, 0);
        for seed in 1..=10 {
            let r = run_episode(&ctx, seed, &mut sim, &mut Expert::default(), &mut MemoryRecorder::default()).unwrap();
            ok += r.metrics.success as u32;
            assert!(r.metrics.min_ped_distance.unwrap() > 0.0);
            let r = run_episode(&ctx, seed, &mut sim, &mut Constant::default(), &mut MemoryRecorder::default()).unwrap();
            if let Outcome::Collision { with, agent } = &r.outcome {
                assert_eq!((with.as_str(), agent.as_str()), ("ped0", "pedestrian"));
                assert_eq!(r.metrics.min_ped_distance, Some(0.0));
                hits += 1;
            }
        }
        assert_eq!(ok, 10, "expert success");
        assert!(hits >= 5, "constant collided in {hits} of 10 seeds");
    }

    #[test]
    #[ignore = "needs SUMO; scripts/test runs it"]
    fn same_seed_gives_identical_records_and_replay_reproduces_them() {
        let config = Config::default();
        let mut sim = launch(&config);
        let prompts = prompts();
        let scenario = scenario("hesitation");
        let ctx = RunContext { config: &config, prompts: &prompts, scenario: &scenario, memory: None };
        let dir = support::bin::scratch();
        let run = |sim: &mut SumoSim, policy: &mut dyn crosswalk_decision::policy::Policy, name: &str| -> Vec<serde_json::Value> {
            let path = dir.path().join(name);
            let mut w = SessionWriter::create(&path).unwrap();
            run_episode(&ctx, 5, sim, policy, &mut w).unwrap();
            drop(w);
            read_session(&path).unwrap().iter().skip(1).map(without_wall).collect()
        };
        let a = run(&mut sim, &mut Expert::default(), "a.jsonl");
        let b = run(&mut sim, &mut Expert::default(), "b.jsonl");
        assert!(a.len() > 20);
        assert_eq!(a, b, "same seed, same decision records");
        let mut replay = Replay::load(&dir.path().join("a.jsonl")).unwrap();
        let c = run(&mut sim, &mut replay, "c.jsonl");
        assert_eq!(a, c, "replay reproduces the recorded decisions");
        let recorded = read_session(&dir.path().join("a.jsonl")).unwrap();
        assert!(actions(&recorded).iter().any(|(_, a)| *a == crosswalk_base::action::Action::Decelerate));
    }

    #[test]
    #[ignore = "needs SUMO; scripts/test runs it"]
    fn background_traffic_is_seen() {
        let config = Config::default();
        let mut sim = launch(&config);
        let prompts = prompts();
        let scenario = scenario("background-traffic");
        let ctx = RunContext { config: &config, prompts: &prompts, scenario: &scenario, memory: None };
        let mut rec = MemoryRecorder::default();
        run_episode(&ctx, 2, &mut sim, &mut Expert::default(), &mut rec).unwrap();
        let seen = rec.records.iter().any(|r| match r {
            Record::Decision(d) => !d.obs.vehicles.is_empty() && d.prompt.user.contains("veh0"),
            _ => false,
        });
        assert!(seen, "background vehicles appear in observations and prompts");
    }

    #[test]
    #[ignore = "needs SUMO; scripts/test runs it"]
    fn sumo_killed_mid_episode_is_an_error_and_the_batch_goes_on() {
        let config = Config::default();
        let prompts = prompts();
        let scenarios = [scenario("single-crossing")];
        let seeds = [1, 2, 3, 4];
        let policies = ["expert".to_string()];
        let spec = BatchSpec {
            scenarios: &scenarios,
            policies: &policies,
            seeds: &seeds,
            sessions_dir: None,
            concurrency: 1,
            memory: None,
            shard: crosswalk_batch::shard::Shard::WHOLE,
            first_index: 0,
            processes: None,
        };
        let launches = AtomicU32::new(0);
        // Each episode loads SUMO twice: once for the run that times its crossing, once for
        // itself; the fourth load is seed 2's episode.
        let launcher = |_worker: usize| {
            let n = launches.fetch_add(1, Ordering::SeqCst) + 1;
            let inner = SumoSim::launch(&config.sim(), &root().join("net"), false)?;
            Ok(Box::new(KillDuring { inner, episode: 0, kill_episode: if n == 1 { 4 } else { 0 }, step: 0, kill_step: 50 })
                as Box<dyn Simulator>)
        };
        let make_policy = |spec: &str| crosswalk_decision::policy::from_spec(spec, None);
        let (rows, _) = run_batch(&spec, &config, &prompts, &launcher, &make_policy, &mut |_| {}).unwrap();
        assert_eq!(rows.len(), 4);
        match &rows[1].outcome {
            Outcome::Error { message } => assert!(message.contains("SUMO connection lost"), "{message}"),
            other => panic!("seed 2 should be an error, was {other:?}"),
        }
        for i in [0, 2, 3] {
            assert_eq!(rows[i].outcome, Outcome::Finished, "seed {}", rows[i].seed);
        }
        assert_eq!(launches.load(Ordering::SeqCst), 2, "one SUMO for seeds 1-2, a fresh one for 3-4 (reused between episodes)");
        let conds = crosswalk_batch::report::conditions(&rows);
        assert_eq!(conds[0].errors, 1);
        assert_eq!(conds[0].success_rate, Some(0.75), "the errored episode stays in the denominator");
    }

    #[test]
    #[ignore = "needs SUMO; scripts/test runs it"]
    fn a_taken_port_is_a_clear_error() {
        let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        let port = listener.local_addr().unwrap().port();
        let mut config = Config::default();
        config.sumo.port = port;
        match SumoSim::launch(&config.sim(), &root().join("net"), false) {
            Err(e @ SimError::PortInUse { .. }) => assert!(e.to_string().contains(&port.to_string())),
            Err(e) => panic!("wrong error: {e}"),
            Ok(_) => panic!("launched on a taken port"),
        }
    }

    #[test]
    #[ignore = "needs SUMO; scripts/test runs it"]
    fn sumo_is_killed_when_the_simulator_is_dropped() {
        let sim = launch(&Config::default());
        let pid = sim.pid();
        let alive = |pid: u32| {
            std::fs::read_to_string(format!("/proc/{pid}/stat"))
                .map(|s| s.split(' ').nth(2).is_none_or(|state| state != "Z"))
                .unwrap_or(false)
        };
        assert!(alive(pid));
        drop(sim);
        assert!(!alive(pid), "SUMO {pid} still runs after drop");
    }

    #[test]
    #[ignore = "needs SUMO; scripts/test runs it"]
    fn a_broken_net_folder_is_reported() {
        let dir = support::bin::scratch();
        match SumoSim::launch(&Config::default().sim(), dir.path(), false) {
            Err(e) => assert!(e.to_string().contains("road.nod.xml"), "{e}"),
            Ok(_) => panic!("launched without a network"),
        }
    }

    /// Stopped vehicles are SUMO's own: they are in SUMO's vehicle list where the scenario put
    /// them, standing; SUMO's traffic queues behind one instead of driving through it; and
    /// running into one is a collision named after it.
    #[test]
    #[ignore = "needs SUMO; scripts/test runs it"]
    fn stopped_vehicles_are_sumo_vehicles_that_traffic_stops_for() {
        let text = r#"
name = "stopped"
[[parked]]
lane = 2
x_offset = 0
length = 12.0
width = 2.5
[[parked]]
lane = 1
x_offset = 20
[[traffic]]
lane = 1
depart_pos = 40
speed = 8
[crossing]
x = 80
"#;
        let scenario = Scenario::parse(text, "stopped.toml").unwrap();
        let config = Config::default();
        let mut sim = launch(&config);
        let prompts = prompts();
        let ctx = RunContext { config: &config, prompts: &prompts, scenario: &scenario, memory: None };
        let road = sim.road().clone();
        let instance = scenario.instantiate(1, &road);
        assert_eq!(instance.parked.len(), 2);
        let mut ep = crosswalk_decision::episode::Episode::new(&config, &scenario, 1, &road);
        ep.start(&mut sim).unwrap();
        // The ego stops well short of them; SUMO runs on for 20 s.
        for _ in 0..200 {
            ep.planner.apply(crosswalk_base::action::Action::Decelerate, 0.5);
            ep.advance(&mut sim).unwrap();
        }
        let vehicles = sim.sumo_vehicles().unwrap();
        let ids: Vec<&str> = vehicles.iter().map(|v| v.id.as_str()).collect();
        assert!(ids.contains(&"parked0") && ids.contains(&"parked1") && ids.contains(&"veh0"), "{ids:?}");
        for p in &instance.parked {
            let v = vehicles.iter().find(|v| v.id == p.id).unwrap();
            let (x, y) = (v.x, v.y);
            assert!(
                (x - p.x).abs() < 0.05 && (y - p.y).abs() < 0.05,
                "{}: SUMO has it at ({x}, {y}), the scenario at ({}, {})",
                p.id,
                p.x,
                p.y
            );
            assert_eq!(v.speed, 0.0, "{} stands", p.id);
        }
        // The car in lane 1 departed at 40 m at 8 m/s; after 20 s it would be at 200 m, but
        // parked1 stands in its lane at 100 m: it waits behind it.
        let veh0 = vehicles.iter().find(|v| v.id == "veh0").unwrap();
        let p1 = &instance.parked[1];
        assert!(
            veh0.x < p1.x - p1.length / 2.0 && (veh0.y - p1.y).abs() < 0.5,
            "veh0 at ({}, {}) did not stop behind parked1 at {}",
            veh0.x,
            veh0.y,
            p1.x
        );
        // They are not reported as traffic (they are the scenario's parked vehicles).
        assert!(ep.vehicles.iter().all(|v| !v.id.starts_with("parked")), "{:?}", ep.vehicles);
        // Driving on in lane 2 meets parked0.
        let r = run_episode(&ctx, 1, &mut sim, &mut Constant::default(), &mut MemoryRecorder::default()).unwrap();
        assert_eq!(r.outcome, Outcome::Collision { with: "parked0".into(), agent: "parked vehicle".into() });
        assert!(r.metrics.impact_speed.is_some_and(|v| v > 7.0), "{:?}", r.metrics.impact_speed);
    }
}
