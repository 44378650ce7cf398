//! `crosswalk experiments`: the grid of the reference experiments (Exp 1–4) with the
//! available models, memory off and on, and the RL baselines; one row per reference cell
//! with our value, its 95% interval and the reference value, a latency table, and SVG
//! plots.

use crate::batch::{run_batch, BatchSpec, Launch, MakePolicy};
use crate::config::Config;
use crate::learn::{agent, env::LearnEnv, net::Algo};
use crate::memory::{JsonlBank, Retriever};
use crate::metrics::Outcome;
use crate::prompt::PromptSet;
use crate::report::{aggregate, EpisodeRow};
use crate::scenario::Catalog;
use crate::session::{MemoryRecorder, Record};
use crate::sim::Simulator;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// One row of the reference table.
#[derive(Debug, Clone)]
pub struct Cell {
    pub experiment: &'static str,
    pub condition: String,
    pub scenario: &'static str,
    /// A policy spec (llm, dqn:FILE, ...), filled in when run.
    pub policy: String,
    /// The model behind `llm`, for the table.
    pub model: Option<String>,
    pub memory: Option<&'static str>,
    pub paper_model: &'static str,
    pub paper: f64,
}

/// Reference success rates (design §7) for a reference model name.
fn paper_llm(model: &str) -> (&'static str, [f64; 3]) {
    // (no memory, memory) on seen single-pedestrian, then three pedestrians with memory.
    match model {
        m if m.contains("qwen3") => ("qwen3:1.7b", [74.0, 92.0, 76.0]),
        m if m.contains("llama3.2") => ("llama3.2:1b", [76.0, 68.0, 68.0]),
        _ => ("gemma3:1b", [72.0, 96.0, 88.0]),
    }
}

pub fn cells(models: &[String]) -> Vec<Cell> {
    let mut v = Vec::new();
    let cell = |exp: &'static str, cond: &str, scenario: &'static str, policy: &str, model: Option<&str>, memory: Option<&'static str>, pm: &'static str, paper: f64| Cell {
        experiment: exp,
        condition: cond.into(),
        scenario,
        policy: policy.into(),
        model: model.map(String::from),
        memory,
        paper_model: pm,
        paper,
    };
    for m in models {
        v.push(cell("1 unseen single ped", "LLM, no memory", "single-crossing", "llm", Some(m), None, "gemma3:27b", 68.0));
    }
    v.push(cell("1 unseen single ped", "Dueling DQN (trained on vehicle traffic)", "single-crossing", "dueling@vehicle-traffic", None, None, "Dueling DQN", 17.7));
    v.push(cell("1 unseen single ped", "RPF (trained on vehicle traffic)", "single-crossing", "rpf@vehicle-traffic", None, None, "RPF", 42.8));
    for m in models {
        let (pm, p) = paper_llm(m);
        v.push(cell("2 seen single ped", "LLM, no memory", "single-crossing", "llm", Some(m), None, pm, p[0]));
        v.push(cell("2 seen single ped", "LLM, memory (single-crossing bank)", "single-crossing", "llm", Some(m), Some("single-crossing"), pm, p[1]));
    }
    v.push(cell("2 seen single ped", "DQN (trained on single crossing)", "single-crossing", "dqn@single-crossing", None, None, "DQN (200k steps)", 82.0));
    for m in models {
        let (pm, p) = paper_llm(m);
        v.push(cell("3 three peds", "LLM, single-ped memory", "three-pedestrians", "llm", Some(m), Some("single-crossing"), pm, p[2]));
    }
    v.push(cell("3 three peds", "DQN (trained on single crossing)", "three-pedestrians", "dqn@single-crossing", None, None, "DQN", 92.0));
    for m in models {
        for (scenario, paper) in [("turn-back", 94.0), ("hesitation", 82.0), ("bidirectional", 90.0)] {
            v.push(cell("4 turn-back memory", "LLM, turn-back memory", scenario, "llm", Some(m), Some("turn-back"), "gemma3:1b", paper));
        }
    }
    v
}

pub struct ExperimentSpec {
    pub out: PathBuf,
    pub seeds: Vec<u64>,
    /// Seeds for the model rows (a small CPU model is slow).
    pub llm_seeds: Vec<u64>,
    pub train_steps: u64,
    /// Decisions per LLM episode (None: whole episodes).
    pub llm_decisions: Option<u32>,
    pub concurrency: usize,
}

/// One evaluated cell.
pub struct CellResult {
    pub cell: Cell,
    pub rows: Vec<EpisodeRow>,
}

fn weights_path(out: &Path, algo: Algo, scenario: &str) -> PathBuf {
    out.join("weights").join(format!("{}-{scenario}.safetensors", algo.name()))
}

/// Train the baselines the table needs, unless their weights are there already.
pub fn ensure_weights(
    spec: &ExperimentSpec,
    config: &Config,
    catalog: &Catalog,
    sim: &mut dyn Simulator,
    progress: &mut dyn FnMut(&str),
) -> Result<(), String> {
    for (algo, scenario) in [(Algo::Dueling, "vehicle-traffic"), (Algo::Rpf, "vehicle-traffic"), (Algo::Dqn, "single-crossing")] {
        let path = weights_path(&spec.out, algo, scenario);
        if path.is_file() && path.with_extension("json").is_file() {
            progress(&format!("reusing {}", path.display()));
            continue;
        }
        progress(&format!("training {} on {scenario} ({} steps)", algo.name(), spec.train_steps));
        let sc = catalog.resolve(scenario).map_err(|e| e.to_string())?;
        let mut env = LearnEnv::new(config, &sc, sim.road().clone());
        let (net, _) = agent::train(&agent::TrainSpec::new(algo, spec.train_steps), &mut env, sim, &mut |_, _| {})?;
        std::fs::create_dir_all(path.parent().unwrap_or(Path::new("."))).map_err(|e| e.to_string())?;
        net.save(&path).map_err(|e| e.to_string())?;
    }
    Ok(())
}

/// Run every cell; `make_policy` receives the resolved spec.
#[allow(clippy::too_many_arguments)]
pub fn run_cells(
    spec: &ExperimentSpec,
    config: &Config,
    prompts: &PromptSet,
    catalog: &Catalog,
    banks_dir: &Path,
    cells: Vec<Cell>,
    launch: &Launch,
    make_policy: &MakePolicy,
    progress: &mut dyn FnMut(&str),
) -> Result<Vec<CellResult>, String> {
    let mut out = Vec::new();
    for mut cell in cells {
        let resolved = match cell.policy.split_once('@') {
            Some((algo, trained_on)) => {
                let algo = Algo::parse(algo).ok_or("bad baseline")?;
                format!("{}:{}", algo.name(), weights_path(&spec.out, algo, trained_on).display())
            }
            None => cell.policy.clone(),
        };
        let mut cfg = config.clone();
        if resolved == "llm" {
            cfg.episode.max_decisions = spec.llm_decisions;
        }
        let bank = match cell.memory {
            Some(b) => Some(JsonlBank::load(&banks_dir.join(format!("{b}.jsonl")), &cfg.memory).map_err(|e| e.to_string())?),
            None => None,
        };
        let scenario = catalog.resolve(cell.scenario).map_err(|e| e.to_string())?;
        progress(&format!("Exp {} · {} · {}", cell.experiment, cell.condition, cell.scenario));
        let scenarios = [scenario];
        let policies = [resolved.clone()];
        let seeds = if resolved == "llm" { &spec.llm_seeds } else { &spec.seeds };
        let bspec = BatchSpec {
            scenarios: &scenarios,
            policies: &policies,
            seeds,
            sessions_dir: None,
            concurrency: spec.concurrency,
            memory: bank.as_ref().map(|b| b as &dyn Retriever),
            shard: crate::shard::Shard::WHOLE,
        };
        let (rows, _) = run_batch(&bspec, &cfg, prompts, launch, make_policy, &mut |_| {}).map_err(|e| e.to_string())?;
        cell.policy = resolved;
        out.push(CellResult { cell, rows });
    }
    Ok(out)
}

fn pct(v: Option<f64>) -> String {
    v.map_or("–".into(), |v| format!("{:.1}", v * 100.0))
}

/// table.md, table.csv, latency rows; returns the markdown.
pub fn write_tables(out: &Path, results: &[CellResult], seeds: usize, llm_seeds: usize) -> std::io::Result<String> {
    std::fs::create_dir_all(out)?;
    let mut md = String::new();
    let _ = writeln!(md, "# Reference table, reproduced\n\n{seeds} seeds per baseline condition, {llm_seeds} per model condition (`episodes`; `truncated` counts episodes stopped at the decision limit, which are not successes). `ours` is the success rate (collision-free finish) with its Wilson 95% interval; `paper` is the reference value for the model or baseline named in `paper model`.\n");
    let _ = writeln!(md, "| experiment | condition | scenario | ours: policy | ours % | 95% CI | paper model | paper % | episodes | truncated | min ped dist m | min lateral m |");
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|---|---|---|");
    let mut csv = csv::Writer::from_path(out.join("table.csv"))?;
    csv.write_record(["experiment", "condition", "scenario", "policy", "model", "success", "ci_low", "ci_high", "paper_model", "paper", "episodes", "truncated", "errors", "min_ped_distance_mean", "min_lateral_mean"])?;
    for r in results {
        let c = &r.cell;
        let rows: Vec<&EpisodeRow> = r.rows.iter().collect();
        let a = aggregate(c.scenario, &c.policy, &rows);
        let who = match &c.model {
            Some(m) => format!("llm ({m})"),
            None => c.policy.split(':').next().unwrap_or("").to_string(),
        };
        let f2 = |v: Option<f64>| v.map_or("–".into(), |v| format!("{v:.2}"));
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {}–{} | {} | {:.1} | {} | {} | {} | {} |",
            c.experiment,
            c.condition,
            c.scenario,
            who,
            pct(a.success_rate),
            pct(a.success_ci_low),
            pct(a.success_ci_high),
            c.paper_model,
            c.paper,
            a.episodes,
            a.truncated,
            f2(a.min_ped_distance_mean),
            f2(a.min_lateral_mean)
        );
        let o = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v:.4}"));
        csv.write_record([
            c.experiment.to_string(),
            c.condition.clone(),
            c.scenario.to_string(),
            c.policy.clone(),
            c.model.clone().unwrap_or_default(),
            o(a.success_rate),
            o(a.success_ci_low),
            o(a.success_ci_high),
            c.paper_model.to_string(),
            format!("{:.1}", c.paper),
            a.episodes.to_string(),
            a.truncated.to_string(),
            a.errors.to_string(),
            o(a.min_ped_distance_mean),
            o(a.min_lateral_mean),
        ])?;
    }
    csv.flush()?;
    // Latency per decision, per policy.
    let _ = writeln!(md, "\n## Latency per decision\n\n| policy | decisions | avg ms | max ms | min ms | std ms |\n|---|---|---|---|---|---|");
    let mut by_policy: Vec<(String, Vec<f64>)> = Vec::new();
    for r in results {
        let who = match &r.cell.model {
            Some(m) => format!("llm ({m})"),
            None => r.cell.policy.split(':').next().unwrap_or("").to_string(),
        };
        let lat: Vec<f64> = r.rows.iter().flat_map(|row| row.stats.latencies_ms.iter().copied()).collect();
        match by_policy.iter_mut().find(|(p, _)| *p == who) {
            Some((_, v)) => v.extend(lat),
            None => by_policy.push((who, lat)),
        }
    }
    for (p, lat) in &by_policy {
        if lat.is_empty() {
            continue;
        }
        let n = lat.len() as f64;
        let mean = lat.iter().sum::<f64>() / n;
        let sd = (lat.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n).sqrt();
        let max = lat.iter().copied().fold(f64::MIN, f64::max);
        let min = lat.iter().copied().fold(f64::MAX, f64::min);
        let _ = writeln!(md, "| {p} | {} | {mean:.3} | {max:.3} | {min:.3} | {sd:.3} |", lat.len());
    }
    let _ = writeln!(md, "\nReference latency: Gemma3-1B avg 118 ms (max 1.26 s, std 0.19 s) on a GPU; Dueling DQN 1.3 ms.\n\nPlots: `min_distance.svg`, `min_lateral.svg`, `trajectories.svg`.");
    std::fs::write(out.join("table.md"), &md)?;
    Ok(md)
}

/// Strip plots of a per-episode metric per condition.
pub fn plot_metric(path: &Path, results: &[CellResult], title: &str, f: &dyn Fn(&crate::metrics::EpisodeMetrics) -> Option<f64>) -> Result<(), String> {
    use plotters::prelude::*;
    let points: Vec<(usize, f64)> = results
        .iter()
        .enumerate()
        .flat_map(|(i, r)| r.rows.iter().filter_map(|row| row.metrics.as_ref().and_then(f)).map(move |v| (i, v)))
        .collect();
    let (lo, hi) = points.iter().fold((0.0f64, 1.0f64), |(a, b), (_, v)| (a.min(*v), b.max(*v)));
    let root = SVGBackend::new(path, (1000, 500)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(-0.5f64..(results.len() as f64 - 0.5).max(0.5), (lo - 0.5)..(hi + 0.5))
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc("condition (row of table.md)")
        .y_desc("metres")
        .x_label_formatter(&|x| format!("{}", x.round() as i64 + 1))
        .draw()
        .map_err(|e| e.to_string())?;
    chart
        .draw_series(points.iter().enumerate().map(|(j, (i, v))| Circle::new((*i as f64 + ((j % 7) as f64 - 3.0) * 0.03, *v), 3, BLUE.mix(0.6).filled())))
        .map_err(|e| e.to_string())?;
    root.present().map_err(|e| e.to_string())
}

/// Ego and pedestrian trajectories (decision steps) of one seed, per policy.
pub fn plot_trajectories(path: &Path, runs: &[(String, Vec<Record>)]) -> Result<(), String> {
    use plotters::prelude::*;
    let root = SVGBackend::new(path, (1000, 400)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let mut chart = ChartBuilder::on(&root)
        .caption("Trajectories (seed 1, single crossing)", ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(30)
        .y_label_area_size(40)
        .build_cartesian_2d(0f64..200f64, -7f64..7f64)
        .map_err(|e| e.to_string())?;
    chart.configure_mesh().x_desc("x (m)").y_desc("y (m)").draw().map_err(|e| e.to_string())?;
    let colours = [BLUE, RED, GREEN, MAGENTA, CYAN, BLACK];
    for (i, (label, records)) in runs.iter().enumerate() {
        let colour = colours[i % colours.len()];
        let ego: Vec<(f64, f64)> = records.iter().filter_map(|r| if let Record::Decision(d) = r { Some((d.ego.x, d.ego.y)) } else { None }).collect();
        chart
            .draw_series(LineSeries::new(ego, colour.stroke_width(2)))
            .map_err(|e| e.to_string())?
            .label(label.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour));
        let peds: Vec<(f64, f64)> = records
            .iter()
            .filter_map(|r| if let Record::Decision(d) = r { Some(d.pedestrians.iter().map(|p| (p.x, p.y)).collect::<Vec<_>>()) } else { None })
            .flatten()
            .collect();
        chart.draw_series(peds.iter().map(|p| Circle::new(*p, 2, colour.mix(0.4).filled()))).map_err(|e| e.to_string())?;
    }
    chart.configure_series_labels().background_style(WHITE.mix(0.8)).border_style(BLACK).draw().map_err(|e| e.to_string())?;
    root.present().map_err(|e| e.to_string())
}

/// One recorded episode per distinct policy of Exp 2, for the trajectory plot.
pub fn trajectory_runs(
    results: &[CellResult],
    config: &Config,
    prompts: &PromptSet,
    catalog: &Catalog,
    banks_dir: &Path,
    sim: &mut dyn Simulator,
    make_policy: &MakePolicy,
) -> Vec<(String, Vec<Record>)> {
    let mut out = Vec::new();
    let Ok(scenario) = catalog.resolve("single-crossing") else { return out };
    for r in results.iter().filter(|r| r.cell.experiment.starts_with('2')) {
        let Ok(mut policy) = make_policy(&r.cell.policy) else { continue };
        let bank = r.cell.memory.and_then(|b| JsonlBank::load(&banks_dir.join(format!("{b}.jsonl")), &config.memory).ok());
        let mut cfg = config.clone();
        if r.cell.policy == "llm" {
            cfg.episode.max_decisions = r.rows.first().and_then(|row| row.metrics.as_ref()).filter(|_| r.rows.iter().any(|x| x.outcome == Outcome::Truncated)).map(|m| m.decisions);
        }
        let ctx = crate::episode::RunContext { config: &cfg, prompts, scenario: &scenario, memory: bank.as_ref().map(|b| b as &dyn Retriever) };
        let mut rec = MemoryRecorder::default();
        if crate::episode::run_episode(&ctx, 1, sim, policy.as_mut(), &mut rec).is_ok() {
            let label = match &r.cell.model {
                Some(m) => format!("{} ({m})", r.cell.condition),
                None => r.cell.condition.clone(),
            };
            out.push((label, rec.records));
        }
    }
    out
}
