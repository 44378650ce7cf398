//! The experiments' outputs: the reference table (markdown and CSV), the latency table and
//! the SVG plots.

use super::{policy_name, CellResult, Trajectory};
use crate::report::{aggregate, EpisodeRow};
use crosswalk_base::error::{Context, Error};
use crosswalk_decision::session::Record;
use std::fmt::Write as _;
use std::path::Path;

/// table.md, table.csv, latency.md and the three plots.
pub fn write_outputs(
    out: &Path,
    results: &[CellResult],
    trajectories: &[Trajectory],
    seeds: usize,
    llm_seeds: usize,
) -> Result<String, Error> {
    let md = write_tables(out, results, seeds, llm_seeds).with_context(|| format!("cannot write tables into {}", out.display()))?;
    plot_metric(&out.join("min_distance.svg"), results, "Minimum pedestrian distance per episode", &|m| m.min_ped_distance)?;
    plot_metric(&out.join("min_lateral.svg"), results, "Minimum lateral clearance per episode", &|m| m.min_lateral)?;
    let runs: Vec<(String, Vec<Record>)> = trajectories.iter().map(|t| (t.label.clone(), t.records.clone())).collect();
    plot_trajectories(&out.join("trajectories.svg"), &runs)?;
    Ok(md)
}

fn pct(v: Option<f64>) -> String {
    v.map_or("–".into(), |v| format!("{:.1}", v * 100.0))
}

/// The columns of table.csv.
const CSV_COLUMNS: [&str; 21] = [
    "experiment",
    "condition",
    "scenario",
    "policy",
    "model",
    "success",
    "ci_low",
    "ci_high",
    "safe_success",
    "safe_ci_low",
    "safe_ci_high",
    "near_miss",
    "near_miss_ci_low",
    "near_miss_ci_high",
    "paper_model",
    "paper",
    "episodes",
    "truncated",
    "errors",
    "min_ped_distance_mean",
    "min_lateral_mean",
];

/// The policy as a row names it: `llm (MODEL)`, or the policy without its weights file.
fn who(c: &super::Cell) -> String {
    match &c.model {
        Some(m) => format!("llm ({m})"),
        None => policy_name(&c.policy),
    }
}

/// table.md and table.csv (the same for the same grid), and latency.md (wall time);
/// returns table.md followed by latency.md.
pub fn write_tables(out: &Path, results: &[CellResult], seeds: usize, llm_seeds: usize) -> std::io::Result<String> {
    std::fs::create_dir_all(out)?;
    let md = reference_table(out, results, seeds, llm_seeds)?;
    std::fs::write(out.join("table.md"), &md)?;
    let lat_md = latency_table(results);
    std::fs::write(out.join("latency.md"), &lat_md)?;
    Ok(md + "\n" + &lat_md)
}

/// The reference table: returned as markdown, written as OUT/table.csv.
fn reference_table(out: &Path, results: &[CellResult], seeds: usize, llm_seeds: usize) -> std::io::Result<String> {
    let mut md = String::new();
    let _ = writeln!(md, "# Reference table, reproduced\n\n{seeds} seeds per baseline condition, {llm_seeds} per model condition (`episodes`; `truncated` counts episodes stopped at the decision limit, which are not successes). `ours` is the success rate (collision-free finish) with its Wilson 95% interval; `safe %` is success without a near miss (a pedestrian within 1 m of the footprint, or TTC below 1 s), `near miss %` the share of collision-free episodes with one; `paper` is the reference value for the model or baseline named in `paper model`.\n");
    let _ = writeln!(md, "| experiment | condition | scenario | ours: policy | ours % | 95% CI | safe % | 95% CI | near miss % | paper model | paper % | episodes | truncated | min ped dist m | min lateral m |");
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    let mut csv = csv::Writer::from_path(out.join("table.csv"))?;
    csv.write_record(CSV_COLUMNS)?;
    for r in results {
        let c = &r.cell;
        let rows: Vec<&EpisodeRow> = r.rows.iter().collect();
        let a = aggregate(c.scenario, &c.policy, &rows);
        let f2 = |v: Option<f64>| v.map_or("–".into(), |v| format!("{v:.2}"));
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {}–{} | {} | {}–{} | {} | {} | {} | {} | {} | {} | {} |",
            c.experiment,
            c.condition,
            c.scenario,
            who(c),
            pct(a.success_rate),
            pct(a.success_ci_low),
            pct(a.success_ci_high),
            pct(a.safe_success_rate),
            pct(a.safe_success_ci_low),
            pct(a.safe_success_ci_high),
            pct(a.near_miss_rate),
            c.paper_model,
            c.paper.map_or("–".into(), |p| format!("{p:.1}")),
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
            o(a.safe_success_rate),
            o(a.safe_success_ci_low),
            o(a.safe_success_ci_high),
            o(a.near_miss_rate),
            o(a.near_miss_ci_low),
            o(a.near_miss_ci_high),
            c.paper_model.to_string(),
            c.paper.map_or(String::new(), |p| format!("{p:.1}")),
            a.episodes.to_string(),
            a.truncated.to_string(),
            a.errors.to_string(),
            o(a.min_ped_distance_mean),
            o(a.min_lateral_mean),
        ])?;
    }
    csv.flush()?;
    let _ = writeln!(md, "\nPlots: `min_distance.svg`, `min_lateral.svg`, `trajectories.svg`; latency per decision in `latency.md`.");
    Ok(md)
}

/// Latency per decision, per policy: wall time, so apart from the table.
fn latency_table(results: &[CellResult]) -> String {
    let mut lat_md = String::new();
    let _ = writeln!(
        lat_md,
        "## Latency per decision\n\n| policy | decisions | avg ms | max ms | min ms | std ms |\n|---|---|---|---|---|---|"
    );
    let mut by_policy: Vec<(String, Vec<f64>)> = Vec::new();
    for r in results {
        let who = who(&r.cell);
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
        let _ = writeln!(lat_md, "| {p} | {} | {mean:.3} | {max:.3} | {min:.3} | {sd:.3} |", lat.len());
    }
    let _ = writeln!(lat_md, "\nReference latency: Gemma3-1B avg 118 ms (max 1.26 s, std 0.19 s) on a GPU; Dueling DQN 1.3 ms.");
    lat_md
}

/// Strip plots of a per-episode metric per condition.
pub fn plot_metric(
    path: &Path,
    results: &[CellResult],
    title: &str,
    f: &dyn Fn(&crosswalk_base::metrics::EpisodeMetrics) -> Option<f64>,
) -> Result<(), Error> {
    use plotters::prelude::*;
    let points: Vec<(usize, f64)> = results
        .iter()
        .enumerate()
        .flat_map(|(i, r)| r.rows.iter().filter_map(|row| row.metrics.as_ref().and_then(f)).map(move |v| (i, v)))
        .collect();
    let (lo, hi) = points.iter().fold((0.0f64, 1.0f64), |(a, b), (_, v)| (a.min(*v), b.max(*v)));
    let root = SVGBackend::new(path, (1000, 500)).into_drawing_area();
    root.fill(&WHITE).map_err(Error::failure)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(-0.5f64..(results.len() as f64 - 0.5).max(0.5), (lo - 0.5)..(hi + 0.5))
        .map_err(Error::failure)?;
    chart
        .configure_mesh()
        .x_desc("condition (row of table.md)")
        .y_desc("metres")
        .x_label_formatter(&|x| format!("{}", x.round() as i64 + 1))
        .draw()
        .map_err(Error::failure)?;
    chart
        .draw_series(
            points
                .iter()
                .enumerate()
                .map(|(j, (i, v))| Circle::new((*i as f64 + ((j % 7) as f64 - 3.0) * 0.03, *v), 3, BLUE.mix(0.6).filled())),
        )
        .map_err(Error::failure)?;
    root.present().map_err(Error::failure)
}

/// Ego and pedestrian trajectories (decision steps) of one seed, per policy.
pub fn plot_trajectories(path: &Path, runs: &[(String, Vec<Record>)]) -> Result<(), Error> {
    use plotters::prelude::*;
    let root = SVGBackend::new(path, (1000, 400)).into_drawing_area();
    root.fill(&WHITE).map_err(Error::failure)?;
    let mut chart = ChartBuilder::on(&root)
        .caption("Trajectories (seed 1, single crossing)", ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(30)
        .y_label_area_size(40)
        .build_cartesian_2d(0f64..200f64, -7f64..7f64)
        .map_err(Error::failure)?;
    chart.configure_mesh().x_desc("x (m)").y_desc("y (m)").draw().map_err(Error::failure)?;
    let colours = [BLUE, RED, GREEN, MAGENTA, CYAN, BLACK];
    for (i, (label, records)) in runs.iter().enumerate() {
        let colour = colours[i % colours.len()];
        let ego: Vec<(f64, f64)> =
            records.iter().filter_map(|r| if let Record::Decision(d) = r { Some((d.obs.ego.x, d.obs.ego.y)) } else { None }).collect();
        chart
            .draw_series(LineSeries::new(ego, colour.stroke_width(2)))
            .map_err(Error::failure)?
            .label(label.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour));
        let peds: Vec<(f64, f64)> = records
            .iter()
            .filter_map(|r| {
                if let Record::Decision(d) = r {
                    Some(d.obs.pedestrians.iter().map(|p| (p.x, p.y)).collect::<Vec<_>>())
                } else {
                    None
                }
            })
            .flatten()
            .collect();
        chart.draw_series(peds.iter().map(|p| Circle::new(*p, 2, colour.mix(0.4).filled()))).map_err(Error::failure)?;
    }
    chart.configure_series_labels().background_style(WHITE.mix(0.8)).border_style(BLACK).draw().map_err(Error::failure)?;
    root.present().map_err(Error::failure)
}
