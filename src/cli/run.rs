//! `crosswalk run`: one episode on SUMO per seed, a summary and its session file each.

use super::common::{Common, PolicyArgs, SeedArgs, SimEnv};
use clap::Args;
use crosswalk_base::error::{Context, Error, Result};
use crosswalk_base::metrics::{EpisodeMetrics, Outcome};
use crosswalk_decision::episode::{run_episode, RunContext};
use crosswalk_decision::policy;
use crosswalk_decision::session::SessionWriter;
use crosswalk_edges::sim::Simulator;
use crosswalk_runs::batch::slug;
use crosswalk_runs::report;
use std::path::PathBuf;

#[derive(Args)]
#[command(after_help = "Seeds: one episode per seed [default: --seed 1; for replay:, the session's].

Examples:
  crosswalk run --scenario occluded-child --policy llm --llm local
  crosswalk run --policy knn --memory memory_store/scenes.jsonl --seed-range 1001-1005
  crosswalk run --gui --gui-speed 2
  crosswalk run --policy replay:sessions/S.jsonl --json")]
pub struct RunArgs {
    /// Scenario name from the catalogue, or a path to a TOML file [default:
    /// single-crossing; for replay:, the session's].
    #[arg(long)]
    scenario: Option<String>,
    /// expert; an ego-only driver: constant (idle), constant:ACTION (turn_left,
    /// turn_right, accelerate, decelerate), plan:PREFIX/CYCLE (actions as digits 0-4, e.g.
    /// plan:444/340), hold:SPEED (m/s), random:SEED; knn (the speed the --memory
    /// neighbours want), knn-majority (their majority action), llm, replay:SESSION.jsonl, dqn:FILE, dueling:FILE, rpf:FILE
    #[arg(long, default_value = "expert")]
    policy: String,
    /// Watch in sumo-gui (paced to real time; see --gui-speed).
    #[arg(long)]
    gui: bool,
    /// With --gui: simulated seconds per real second (2 is twice as fast, 0 as fast as
    /// SUMO goes) [default: `[sumo] gui_speed`, 1].
    #[arg(long, value_name = "FACTOR")]
    gui_speed: Option<f64>,
    /// Folder for the session files.
    #[arg(long, value_name = "DIR", default_value = "sessions", alias = "sessions")]
    out_dir: PathBuf,
    /// Each episode's result as one JSON line (scenario, seed, policy, simulator, data dir,
    /// session, outcome, metrics) instead of text.
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    seeds: SeedArgs,
    #[command(flatten)]
    policy_args: PolicyArgs,
    #[command(flatten)]
    pub env: SimEnv,
}

pub fn exec(a: &RunArgs, common: &Common) -> Result<()> {
    let mut setup = common.setup()?;
    let policies = std::slice::from_ref(&a.policy);
    let default = (vec!["single-crossing".to_string()], vec![1]);
    let (scenario, seeds) = setup.episodes(policies, a.scenario.clone().map(|s| vec![s]), a.seeds.given()?, default)?;
    let [scenario] = &scenario[..] else {
        return Err(Error::bad_input(format!("--policy {}: the session holds several scenarios; give --scenario", a.policy)));
    };
    let scenario = setup.catalog.resolve(scenario)?;
    setup.options(&a.policy_args.options());
    let prompts = setup.prompts()?;
    let connection = setup.policies(policies, &a.policy_args.options())?;
    let mut policy = policy::from_spec(&a.policy, connection.as_ref().map(|c| &c.client))?;
    if let Some(f) = a.gui_speed {
        if !f.is_finite() || f < 0.0 {
            return Err(Error::bad_input(format!("--gui-speed {f}: give a factor of 0 or more (1 is real time)")));
        }
        setup.config.sumo.gui_speed = f;
    }
    let memory = setup.memory(&a.policy_args.model.memory)?;
    let mut sim = setup.launch(a.gui)?;
    let ctx = RunContext { config: &setup.config, prompts: &prompts, scenario: &scenario, memory: memory.as_deref() };
    for seed in seeds {
        let name = format!("{}__{}__seed{seed}__{}.jsonl", scenario.name, slug(&a.policy), crosswalk_base::record::unix_ms());
        let path = a.out_dir.join(name);
        let mut writer = SessionWriter::create(&path).with_context(|| format!("cannot create session file {}", path.display()))?;
        if !a.json {
            println!(
                "scenario: {} (seed {seed}), policy: {}, {}; data from {}",
                scenario.name,
                a.policy,
                sim.describe(),
                setup.data.display()
            );
        }
        let result = run_episode(&ctx, seed, &mut sim, policy.as_mut(), &mut writer);
        if a.json {
            let r = result?;
            let v = serde_json::json!({
                "scenario": scenario.name, "seed": seed, "policy": a.policy, "simulator": sim.version(),
                "data_dir": setup.data.display().to_string(), "session": path.display().to_string(),
                "outcome": r.outcome, "metrics": r.metrics,
            });
            println!("{v}");
            continue;
        }
        println!("session: {}", path.display());
        let r = result?;
        print_metrics(&r.outcome, &r.metrics);
        print_latency(&r.policy);
    }
    drop(connection);
    Ok(())
}

/// The policy's latency, when it took any time at all (a model).
fn print_latency(p: &crosswalk_base::metrics::PolicyStats) {
    let mut lat = p.latencies_ms.clone();
    lat.sort_by(f64::total_cmp);
    let (Some(p50), Some(max)) = (report::percentile(&lat, 50.0), lat.last()) else { return };
    if *max > 1.0 {
        let waited: f64 = p.waited_ms.iter().sum();
        let called: f64 = p.latencies_ms.iter().sum();
        println!(
            "policy latency: p50 {:.2} s, max {:.2} s; waited {:.1} s of {:.1} s of calls ({} cache hits)",
            p50 / 1e3,
            max / 1e3,
            waited / 1e3,
            called / 1e3,
            p.cache_hits
        );
    }
}

fn print_metrics(outcome: &Outcome, m: &EpisodeMetrics) {
    let f = |v: Option<f64>, unit: &str| v.map_or("–".to_string(), |v| format!("{v:.2} {unit}"));
    let detail = match outcome {
        Outcome::Collision { with, agent } => format!(" with {agent} {with}"),
        Outcome::Error { message } => format!(": {message}"),
        _ => String::new(),
    };
    println!("outcome: {}{detail}", outcome.label());
    println!("steps: {} ({:.1} s simulated)", m.steps, m.sim_time);
    println!("average speed: {:.2} m/s", m.avg_speed);
    println!("min pedestrian distance: {}", f(m.min_ped_distance, "m"));
    println!("min lateral clearance: {}", f(m.min_lateral, "m"));
    println!("min TTC: {}", m.min_ttc.map_or("∞ (never on a collision course)".into(), |t| format!("{t:.2} s")));
    println!("TTF (first crossing start to the ego past every crossing line): {}", f(m.ttf, "s"));
    println!("decisions: {} (fallbacks {}, ambiguous {}, inconsistent {})", m.decisions, m.fallbacks, m.ambiguous, m.inconsistent);
    if !m.fallback_causes.is_empty() {
        let causes: Vec<String> = m.fallback_causes.iter().map(|(c, n)| format!("{c} {n}")).collect();
        println!("fallback causes: {}", causes.join(", "));
    }
}
