//! Running the bank-size curve (`crosswalk bank curve`): random subsets of a bank by size,
//! and whole banks beside them, each driven by `knn` over the same scenarios and seeds;
//! writes curve.md, curve.csv and curve.svg (`crosswalk_batch::curve`), with the subsets' banks and
//! each batch's results kept under the output folder.

use super::bank::load_entries;
use super::batch::{self, BatchEvent, BatchOptions};
use super::setup::{PolicyOptions, Setup};
use crosswalk_base::error::{Context, Error, Result};
use crosswalk_base::metrics::Outcome;
use crosswalk_batch::curve::{self, Point, Tally};
use crosswalk_batch::shard::Shard;
use crosswalk_memory::jsonl;
use std::collections::BTreeMap;
use std::path::PathBuf;

pub struct CurveOptions {
    /// The bank to draw subsets from (a JSONL file or a bank folder).
    pub bank: PathBuf,
    /// Subset sizes; a size at or above the bank's is the whole bank (drawn once).
    pub sizes: Vec<usize>,
    pub draws: usize,
    /// Whole banks to put on the curve beside the subsets: (name, bank).
    pub also: Vec<(String, PathBuf)>,
    pub scenarios: Vec<String>,
    pub seeds: Vec<u64>,
    /// The policy that drives with each bank (knn, or knn-majority, or llm).
    pub policy: String,
    pub policy_options: PolicyOptions,
    pub concurrency: usize,
    pub out: PathBuf,
    pub title: String,
}

/// What a finished curve left.
pub struct CurveDone {
    pub points: Vec<Point>,
    pub table: String,
    pub files: Vec<PathBuf>,
}

/// One run of the curve: what to drive with, and where it goes.
struct Run {
    series: String,
    size: usize,
    draw: usize,
    bank: PathBuf,
}

/// Run the curve. `setup` makes a fresh set-up for each batch; `tell` hears each batch as
/// it starts (its index, the count, a label).
pub fn run(setup: &dyn Fn() -> Result<Setup>, o: &CurveOptions, tell: &mut dyn FnMut(usize, usize, &str)) -> Result<CurveDone> {
    if o.draws == 0 {
        return Err(Error::bad_input("--draws must be at least 1"));
    }
    if o.sizes.is_empty() && o.also.is_empty() {
        return Err(Error::bad_input("give --sizes or --also: nothing to put on the curve"));
    }
    let cfg = setup()?.config.memory.clone();
    let (header, entries) = load_entries(&o.bank, &cfg)?;
    if entries.is_empty() {
        return Err(Error::bad_input(format!("--bank {}: holds no entry to draw from", o.bank.display())));
    }
    let banks = o.out.join("banks");
    std::fs::create_dir_all(&banks).with_context(|| format!("cannot create {}", banks.display()))?;
    let mut runs = Vec::new();
    let mut sizes: Vec<usize> = o.sizes.iter().map(|&s| s.min(entries.len())).collect();
    sizes.sort_unstable();
    sizes.dedup();
    for &size in &sizes {
        let draws = if size == entries.len() { 1 } else { o.draws };
        for draw in 0..draws {
            let picked = curve::subset(&entries, size, curve::draw_seed(size, draw));
            let mut h = header.clone();
            h.bank_id = format!("{}-{size}-{draw}", header.bank_id);
            h.entries = Some(picked.len());
            h.provenance.how =
                format!("random subset of {} ({size} entries, draw {draw}, seed {})", o.bank.display(), curve::draw_seed(size, draw));
            let path = banks.join(format!("random-{size}-{draw}.jsonl"));
            jsonl::write(&path, &h, &picked).with_context(|| format!("cannot write {}", path.display()))?;
            runs.push(Run { series: format!("random subsets of {}", header.bank_id), size, draw, bank: path });
        }
    }
    for (name, path) in &o.also {
        let (_, e) = load_entries(path, &cfg).with_context(|| format!("--also {name}={}", path.display()))?;
        runs.push(Run { series: name.clone(), size: e.len(), draw: 0, bank: path.clone() });
    }
    let mut points: BTreeMap<(String, usize), Point> = BTreeMap::new();
    let count = runs.len();
    for (i, r) in runs.iter().enumerate() {
        tell(i, count, &format!("{} · {} entries · draw {}", r.series, r.size, r.draw + 1));
        let out = o.out.join("runs").join(format!("{}-{}-{}", crosswalk_decision::session::slug(&r.series), r.size, r.draw));
        let bo = BatchOptions {
            scenarios: o.scenarios.clone(),
            policies: vec![o.policy.clone()],
            seeds: o.seeds.clone(),
            policy: PolicyOptions { memory: Some(r.bank.clone()), ..o.policy_options.clone() },
            memory: Some(r.bank.clone()),
            concurrency: o.concurrency,
            out,
            sessions: false,
            shard: Shard::WHOLE,
        };
        let mut tallies: BTreeMap<String, Tally> = BTreeMap::new();
        batch::run(setup()?, &bo, &mut |e| {
            if let BatchEvent::Row(row) = e {
                let t = tallies.entry(row.scenario.clone()).or_default();
                let ok = !matches!(row.outcome, Outcome::Error { .. });
                let m = row.metrics.as_ref().filter(|_| ok);
                t.add(m.is_some_and(|m| m.success), m.is_some_and(|m| m.safe_success()));
            }
        })
        .with_context(|| format!("the batch over {}", r.bank.display()))?;
        let p = points.entry((r.series.clone(), r.size)).or_insert_with(|| Point {
            series: r.series.clone(),
            size: r.size,
            draws: BTreeMap::new(),
        });
        for (sc, t) in tallies {
            p.draws.entry(sc).or_default().push(t);
        }
    }
    let points: Vec<Point> = points.into_values().collect();
    let table = curve::markdown(&points, &o.title);
    let files = vec![o.out.join("curve.md"), o.out.join("curve.csv"), o.out.join("curve.svg")];
    for (path, text) in files.iter().zip([table.clone(), curve::csv(&points), curve::svg(&points, &o.title)]) {
        std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))?;
    }
    Ok(CurveDone { points, table, files })
}

/// Redraw a curve's table and plot from its CSV (`curve.csv` of an earlier run): no
/// episode runs. Writes curve.md and curve.svg into `out`.
pub fn replot(csv: &std::path::Path, title: &str, out: &std::path::Path) -> Result<CurveDone> {
    let text = std::fs::read_to_string(csv).with_context(|| format!("cannot read {}", csv.display()))?;
    let points = curve::from_csv(&text).map_err(|e| Error::bad_input(format!("{}: {e}", csv.display())))?;
    if points.is_empty() {
        return Err(Error::bad_input(format!("{}: no rows to plot", csv.display())));
    }
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let table = curve::markdown(&points, title);
    let files = vec![out.join("curve.md"), out.join("curve.svg")];
    for (path, text) in files.iter().zip([table.clone(), curve::svg(&points, title)]) {
        std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))?;
    }
    Ok(CurveDone { points, table, files })
}
