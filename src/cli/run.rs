//! `crosswalk run`: one episode on SUMO per seed, a summary and its session file each.

use super::common::{Common, SimEnv};
use super::model::PolicyArgs;
use super::seeds::SeedArgs;
use clap::Args;
use crosswalk_base::error::Result;
use crosswalk_base::metrics::{EpisodeMetrics, Outcome, PolicyStats};
use crosswalk_ops::run::{RunEvent, RunOptions};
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
    let o = RunOptions {
        scenario: a.scenario.clone(),
        policy: a.policy.clone(),
        seeds: a.seeds.given()?,
        gui: a.gui,
        gui_speed: a.gui_speed,
        out_dir: a.out_dir.clone(),
        policy_options: a.policy_args.options(),
    };
    let json = a.json;
    let mut session = PathBuf::new();
    let mut data = String::new();
    let mut policy = String::new();
    crosswalk_ops::run::run(common.setup()?, &o, &mut |e| match e {
        RunEvent::Start { scenario, seed, policy: p, simulator, data: d, session: s } => {
            (session, data, policy) = (s.to_path_buf(), d.display().to_string(), p.to_string());
            if !json {
                println!("scenario: {scenario} (seed {seed}), policy: {p}, {simulator}; data from {data}");
                println!("session: {}", s.display());
            }
        }
        RunEvent::Done { scenario, seed, simulator, result: r } if json => {
            let v = serde_json::json!({
                "scenario": scenario, "seed": seed, "policy": policy, "simulator": simulator,
                "data_dir": data, "session": session.display().to_string(),
                "outcome": r.outcome, "metrics": r.metrics,
            });
            println!("{v}");
        }
        RunEvent::Done { result: r, .. } => {
            print_metrics(&r.outcome, &r.metrics);
            print_latency(&r.policy);
        }
    })
}

/// The policy's latency, when it took any time at all (a model).
fn print_latency(p: &PolicyStats) {
    let (Some(p50), Some(max)) = (p.latency_percentile_ms(50.0), p.latency_percentile_ms(100.0)) else { return };
    if max > 1.0 {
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
