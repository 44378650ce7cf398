//! The bank-size curve: how well `knn` drives over random subsets of a bank, by size, with
//! any whole banks beside them (curated, condensed). This module owns the subsets, the
//! aggregation, the table and the SVG plot; running the batches is `ops::curve`'s.

use crosswalk_base::stats::wilson;
use crosswalk_memory::Entry;
use rand::seq::index::sample;
use rand::SeedableRng;
use std::collections::BTreeMap;
use std::fmt::Write as _;

/// A random subset of `n` of `entries` (all of them when `n` is not smaller), drawn with
/// `seed`: the same seed gives the same subset. Kept in the bank's order.
pub fn subset(entries: &[Entry], n: usize, seed: u64) -> Vec<Entry> {
    if n >= entries.len() {
        return entries.to_vec();
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut picked = sample(&mut rng, entries.len(), n).into_vec();
    picked.sort_unstable();
    picked.into_iter().map(|i| entries[i].clone()).collect()
}

/// The seed of draw `draw` of size `size`.
pub fn draw_seed(size: usize, draw: usize) -> u64 {
    (size as u64) * 1_000 + draw as u64
}

/// One bank's episodes in one scenario.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Tally {
    pub episodes: usize,
    pub successes: usize,
    pub safe: usize,
}

impl Tally {
    pub fn add(&mut self, success: bool, safe: bool) {
        self.episodes += 1;
        self.successes += success as usize;
        self.safe += safe as usize;
    }
    fn rate(k: usize, n: usize) -> Option<f64> {
        (n > 0).then(|| k as f64 / n as f64)
    }
}

/// One point of the curve: a series (the random subsets, or a named bank), its size, and
/// per scenario the tallies of each draw.
#[derive(Debug, Clone, PartialEq)]
pub struct Point {
    pub series: String,
    pub size: usize,
    /// scenario → one tally per draw.
    pub draws: BTreeMap<String, Vec<Tally>>,
}

/// What a cell of the table says: the rate over all the draws' episodes with its Wilson
/// interval, and the lowest and highest draw.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cell {
    pub rate: f64,
    pub low: f64,
    pub high: f64,
    pub worst_draw: f64,
    pub best_draw: f64,
}

fn cell(tallies: &[Tally], safe: bool) -> Option<Cell> {
    let pick = |t: &Tally| if safe { t.safe } else { t.successes };
    let (k, n) = (tallies.iter().map(pick).sum::<usize>(), tallies.iter().map(|t| t.episodes).sum::<usize>());
    let (low, high) = wilson(k, n)?;
    let per: Vec<f64> = tallies.iter().filter_map(|t| Tally::rate(pick(t), t.episodes)).collect();
    Some(Cell {
        rate: k as f64 / n as f64,
        low,
        high,
        worst_draw: per.iter().copied().fold(f64::INFINITY, f64::min),
        best_draw: per.iter().copied().fold(f64::NEG_INFINITY, f64::max),
    })
}

impl Point {
    /// The cell of `scenario` (success, or safe success).
    pub fn cell(&self, scenario: &str, safe: bool) -> Option<Cell> {
        cell(self.draws.get(scenario)?, safe)
    }

    /// The worst scenario's rate (what a bank must lift), success or safe success.
    pub fn worst(&self, safe: bool) -> Option<(String, f64)> {
        self.draws.iter().filter_map(|(s, t)| cell(t, safe).map(|c| (s.clone(), c.rate))).min_by(|a, b| a.1.total_cmp(&b.1))
    }

    /// Every scenario's episodes together.
    pub fn overall(&self, safe: bool) -> Option<Cell> {
        let draws = self.draws.values().map(Vec::len).max().unwrap_or(0);
        let pooled: Vec<Tally> = (0..draws)
            .map(|d| {
                let mut t = Tally::default();
                for tallies in self.draws.values() {
                    if let Some(x) = tallies.get(d) {
                        t.episodes += x.episodes;
                        t.successes += x.successes;
                        t.safe += x.safe;
                    }
                }
                t
            })
            .collect();
        cell(&pooled, safe)
    }
}

fn pct(c: Option<Cell>) -> String {
    match c {
        Some(c) => format!("{:.0}", 100.0 * c.rate),
        None => "–".into(),
    }
}

/// The curve as a Markdown table: a row per point, a column per scenario with success %
/// (safe success %), then every scenario together with its 95 % interval and the worst.
pub fn markdown(points: &[Point], title: &str) -> String {
    let scenarios: Vec<String> =
        points.iter().flat_map(|p| p.draws.keys().cloned()).collect::<std::collections::BTreeSet<_>>().into_iter().collect();
    let mut s = format!(
        "### {title}\n\nsuccess % (safe success %); several draws of a size pool their episodes; the interval is Wilson's 95 %.\n\n"
    );
    let _ = write!(s, "| bank | entries | draws |");
    for sc in &scenarios {
        let _ = write!(s, " {sc} |");
    }
    s.push_str(" all scenarios (95 % CI) | worst draw, all | worst scenario |\n|---|---|---|");
    for _ in &scenarios {
        s.push_str("---|");
    }
    s.push_str("---|---|---|\n");
    for p in points {
        let draws = p.draws.values().map(Vec::len).max().unwrap_or(0);
        let _ = write!(s, "| {} | {} | {} |", p.series, p.size, draws);
        for sc in &scenarios {
            let _ = write!(s, " {} ({}) |", pct(p.cell(sc, false)), pct(p.cell(sc, true)));
        }
        match (p.overall(false), p.overall(true)) {
            (Some(a), Some(b)) => {
                let _ = write!(
                    s,
                    " {:.1} ({:.1}–{:.1}) / safe {:.1} ({:.1}–{:.1}) | {:.0} ({:.0}) |",
                    100.0 * a.rate,
                    100.0 * a.low,
                    100.0 * a.high,
                    100.0 * b.rate,
                    100.0 * b.low,
                    100.0 * b.high,
                    100.0 * a.worst_draw,
                    100.0 * b.worst_draw
                );
            }
            _ => s.push_str(" – | – |"),
        }
        match p.worst(false) {
            Some((sc, r)) => {
                let _ = writeln!(s, " {sc} {:.0} |", 100.0 * r);
            }
            None => s.push_str(" – |\n"),
        }
    }
    s
}

/// The curve as CSV: one row per series, size, scenario and draw.
pub fn csv(points: &[Point]) -> String {
    let mut s = String::from("series,size,scenario,draw,episodes,successes,safe_successes\n");
    for p in points {
        for (sc, tallies) in &p.draws {
            for (d, t) in tallies.iter().enumerate() {
                let _ = writeln!(s, "{},{},{},{},{},{},{}", p.series, p.size, sc, d, t.episodes, t.successes, t.safe);
            }
        }
    }
    s
}

/// The curve read back from its CSV (`csv`): the points in the order a run makes them
/// (by series, then size). Err names the line that does not read.
pub fn from_csv(text: &str) -> Result<Vec<Point>, String> {
    let mut lines = text.lines().enumerate();
    match lines.next() {
        Some((_, h)) if h.trim() == "series,size,scenario,draw,episodes,successes,safe_successes" => {}
        _ => return Err("line 1: not a curve's CSV (want the header series,size,scenario,draw,episodes,successes,safe_successes)".into()),
    }
    let mut points: BTreeMap<(String, usize), Point> = BTreeMap::new();
    for (i, line) in lines.filter(|(_, l)| !l.trim().is_empty()) {
        let bad = |what: &str| format!("line {}: {what}: {line}", i + 1);
        // The series comes first and may hold a comma; the six fields after it do not.
        let fields: Vec<&str> = line.rsplitn(7, ',').collect();
        let [safe, successes, episodes, draw, scenario, size, series] = fields[..] else { return Err(bad("want 7 fields")) };
        let num = |v: &str, what: &str| v.trim().parse::<usize>().map_err(|_| bad(&format!("{what} is not a count")));
        let (size, draw) = (num(size, "size")?, num(draw, "draw")?);
        let t = Tally { episodes: num(episodes, "episodes")?, successes: num(successes, "successes")?, safe: num(safe, "safe_successes")? };
        if t.successes > t.episodes || t.safe > t.successes {
            return Err(bad("more successes than episodes, or more safe successes than successes"));
        }
        let p =
            points.entry((series.to_string(), size)).or_insert_with(|| Point { series: series.to_string(), size, draws: BTreeMap::new() });
        let draws = p.draws.entry(scenario.to_string()).or_default();
        if draw != draws.len() {
            return Err(bad(&format!("draw {draw} of {scenario} out of order (want {})", draws.len())));
        }
        draws.push(t);
    }
    Ok(points.into_values().collect())
}

/// The plot's geometry: the canvas, the margins, and the log-size axis's range.
struct Frame {
    w: f64,
    h: f64,
    left: f64,
    top: f64,
    pw: f64,
    ph: f64,
    lo: f64,
    hi: f64,
}

impl Frame {
    fn new(points: &[Point]) -> Frame {
        let (w, h, left, right, top, bottom) = (760.0, 440.0, 60.0, 200.0, 40.0, 70.0);
        let sizes: Vec<f64> = points.iter().map(|p| (p.size.max(1) as f64).log10()).collect();
        let (lo, hi) = sizes.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| (a.min(x), b.max(x)));
        let (lo, hi) = if hi - lo < 1e-9 { (lo - 0.5, hi + 0.5) } else { (lo - 0.05, hi + 0.05) };
        Frame { w, h, left, top, pw: w - left - right, ph: h - top - bottom, lo, hi }
    }
    fn x(&self, size: usize) -> f64 {
        self.left + self.pw * (((size.max(1) as f64).log10() - self.lo) / (self.hi - self.lo))
    }
    fn y(&self, rate: f64) -> f64 {
        self.top + self.ph * (1.0 - rate)
    }
}

/// The curve as an SVG plot: success (solid, filled dots) and safe success (dashed, open
/// dots) over every scenario together, each with its 95 % interval as a bar, against
/// entries on a log axis; one colour a series, its legend its name over its two lines.
pub fn svg(points: &[Point], title: &str) -> String {
    let f = Frame::new(points);
    let (w, h, left) = (f.w, f.h, f.left);
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\" font-family=\"sans-serif\" font-size=\"12\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n<text x=\"{left}\" y=\"22\" font-size=\"14\">{}</text>\n",
        escape(title)
    );
    axes(&mut s, &f, points);
    let mut series: Vec<&str> = Vec::new();
    for p in points {
        if !series.contains(&p.series.as_str()) {
            series.push(&p.series);
        }
    }
    let mut legend_y = f.top + 10.0;
    for (i, name) in series.iter().enumerate() {
        plot_series(&mut s, &f, points, i, name, &mut legend_y);
    }
    s.push_str("</svg>\n");
    s
}

/// The grid lines, the rate and size ticks, and the size axis's label.
fn axes(s: &mut String, f: &Frame, points: &[Point]) {
    let (left, top, pw, ph) = (f.left, f.top, f.pw, f.ph);
    for pctl in [0, 25, 50, 75, 90, 100] {
        let yy = f.y(pctl as f64 / 100.0);
        let _ = writeln!(
            s,
            "<line x1=\"{left}\" y1=\"{yy:.1}\" x2=\"{:.1}\" y2=\"{yy:.1}\" stroke=\"#ddd\"/><text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"end\">{pctl} %</text>",
            left + pw,
            left - 6.0,
            yy + 4.0
        );
    }
    let mut ticks: Vec<usize> = points.iter().map(|p| p.size).collect();
    ticks.sort_unstable();
    ticks.dedup();
    let rows = tick_rows(&ticks.iter().map(|t| (f.x(*t), t.to_string())).collect::<Vec<_>>());
    let below = top + ph + 40.0 + TICK_ROW * rows.iter().max().copied().unwrap_or(0) as f64;
    for (t, &row) in ticks.iter().zip(&rows) {
        let xx = f.x(*t);
        let _ = writeln!(
            s,
            "<line x1=\"{xx:.1}\" y1=\"{top}\" x2=\"{xx:.1}\" y2=\"{:.1}\" stroke=\"#eee\"/><text x=\"{xx:.1}\" y=\"{:.1}\" text-anchor=\"middle\">{t}</text>",
            top + ph,
            top + ph + 16.0 + TICK_ROW * row as f64
        );
    }
    let _ =
        writeln!(s, "<text x=\"{:.1}\" y=\"{below:.1}\" text-anchor=\"middle\">entries in the bank (log scale)</text>", left + pw / 2.0,);
}

/// The characters of a legend line: what the right margin holds at 12 px.
const LEGEND_CHARS: usize = 26;

/// Series `name` (the `i`th, for its colour): its success and safe-success lines with their
/// intervals, and their two legend lines from `legend_y` down.
fn plot_series(s: &mut String, f: &Frame, points: &[Point], i: usize, name: &str, legend_y: &mut f64) {
    const COLOURS: [&str; 6] = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b"];
    let colour = COLOURS[i % COLOURS.len()];
    let mut ps: Vec<&Point> = points.iter().filter(|p| p.series == name).collect();
    ps.sort_by_key(|p| p.size);
    // The legend: the series' name (wrapped to the margin), then its two lines under it.
    for line in wrapped(name, LEGEND_CHARS) {
        let _ =
            writeln!(s, "<text x=\"{:.1}\" y=\"{:.1}\" fill=\"{colour}\">{}</text>", f.left + f.pw + 12.0, *legend_y + 4.0, escape(&line));
        *legend_y += 16.0;
    }
    for (safe, dash, label) in [(false, "", "success"), (true, "6,3", "safe success")] {
        let pts: Vec<(f64, Cell)> = ps.iter().filter_map(|p| p.overall(safe).map(|c| (f.x(p.size), c))).collect();
        if pts.len() > 1 {
            let path: Vec<String> = pts.iter().map(|(xx, c)| format!("{xx:.1},{:.1}", f.y(c.rate))).collect();
            let _ = writeln!(
                s,
                "<polyline fill=\"none\" stroke=\"{colour}\" stroke-width=\"2\" stroke-dasharray=\"{dash}\" points=\"{}\"/>",
                path.join(" ")
            );
        }
        for (xx, c) in &pts {
            let _ = writeln!(
                s,
                "<line x1=\"{xx:.1}\" y1=\"{:.1}\" x2=\"{xx:.1}\" y2=\"{:.1}\" stroke=\"{colour}\"/><circle cx=\"{xx:.1}\" cy=\"{:.1}\" r=\"3.5\" fill=\"{}\" stroke=\"{colour}\"/>",
                f.y(c.low),
                f.y(c.high),
                f.y(c.rate),
                if safe { "white" } else { colour }
            );
        }
        let ly = *legend_y;
        let _ = writeln!(
            s,
            "<line x1=\"{:.1}\" y1=\"{ly:.1}\" x2=\"{:.1}\" y2=\"{ly:.1}\" stroke=\"{colour}\" stroke-width=\"2\" stroke-dasharray=\"{dash}\"/><text x=\"{:.1}\" y=\"{:.1}\">{label}</text>",
            f.left + f.pw + 20.0,
            f.left + f.pw + 44.0,
            f.left + f.pw + 50.0,
            ly + 4.0,
        );
        *legend_y += 18.0;
    }
    *legend_y += 8.0;
}

/// The height of a row of tick labels, px: a label that would overlap one already placed
/// goes a row down.
const TICK_ROW: f64 = 14.0;
/// The width a character of the 12 px labels takes, at most, px.
const CHAR_W: f64 = 7.0;

/// The row (0 first) of each tick label, centred at its x: the first row where it keeps
/// clear of every label placed before it.
fn tick_rows(labels: &[(f64, String)]) -> Vec<usize> {
    let mut placed: Vec<(usize, f64, f64)> = Vec::new();
    labels
        .iter()
        .map(|(x, text)| {
            let half = text.chars().count() as f64 * CHAR_W / 2.0 + 3.0;
            let (a, b) = (x - half, x + half);
            let row = (0..).find(|r| placed.iter().all(|&(pr, pa, pb)| pr != *r || b <= pa || a >= pb)).unwrap_or(0);
            placed.push((row, a, b));
            row
        })
        .collect()
}

/// A series' name in lines of at most `width` characters, broken at spaces.
fn wrapped(name: &str, width: usize) -> Vec<String> {
    let mut lines: Vec<String> = Vec::new();
    for word in name.split_whitespace() {
        match lines.last_mut() {
            Some(l) if l.chars().count() + 1 + word.chars().count() <= width => {
                l.push(' ');
                l.push_str(word);
            }
            _ => lines.push(word.to_string()),
        }
    }
    lines
}

fn escape(t: &str) -> String {
    t.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn entry(i: usize) -> Entry {
        let mut e = crosswalk_memory::synthetic(i as u64, 1, &crosswalk_memory::MemoryConfig::default());
        e.id = format!("e{i}");
        e
    }

    #[test]
    fn subsets_are_seeded_distinct_and_in_order() {
        let all: Vec<Entry> = (0..50).map(entry).collect();
        let a = subset(&all, 10, 7);
        assert_eq!(a.len(), 10);
        assert_eq!(a, subset(&all, 10, 7), "the same seed draws the same subset");
        assert_ne!(a, subset(&all, 10, 8));
        let ids: Vec<usize> = a.iter().map(|e| e.id[1..].parse().unwrap()).collect();
        assert!(ids.windows(2).all(|w| w[0] < w[1]), "{ids:?}");
        assert_eq!(subset(&all, 80, 1).len(), 50);
    }

    #[test]
    fn cells_pool_the_draws_and_keep_the_worst() {
        let t = |n, k, safe| Tally { episodes: n, successes: k, safe };
        let p = Point {
            series: "random".into(),
            size: 100,
            draws: [("a".to_string(), vec![t(10, 10, 9), t(10, 5, 5)]), ("b".to_string(), vec![t(10, 8, 8), t(10, 8, 6)])].into(),
        };
        let a = p.cell("a", false).unwrap();
        assert_eq!((a.rate, a.worst_draw, a.best_draw), (0.75, 0.5, 1.0));
        assert!(a.low < 0.75 && a.high > 0.75);
        assert_eq!(p.cell("b", true).unwrap().rate, 0.7);
        assert_eq!(p.worst(false), Some(("a".to_string(), 0.75)));
        let all = p.overall(false).unwrap();
        assert_eq!((all.rate, all.worst_draw), (31.0 / 40.0, 13.0 / 20.0));
        let md = markdown(std::slice::from_ref(&p), "t");
        assert!(md.contains("| random | 100 | 2 | 75 (70) | 80 (70) |"), "{md}");
        assert_eq!(csv(std::slice::from_ref(&p)).lines().count(), 5);
        let plot = svg(&[p.clone(), Point { size: 400, ..p }], "t");
        assert!(plot.starts_with("<svg") && plot.contains("<polyline") && plot.trim_end().ends_with("</svg>"));
    }

    /// The text of every `<text>` element, with its x and y.
    fn texts(svg: &str) -> Vec<(f64, f64, String)> {
        svg.split("<text ")
            .skip(1)
            .map(|t| {
                let attr = |name: &str| {
                    t.split(&format!("{name}=\"")).nth(1).and_then(|r| r.split('"').next()).and_then(|v| v.parse().ok()).unwrap_or(0.0)
                };
                let body = t.split('>').nth(1).unwrap_or("").split('<').next().unwrap_or("").to_string();
                (attr("x"), attr("y"), body)
            })
            .collect()
    }

    #[test]
    fn tick_labels_never_overlap_and_the_legend_names_both_rates_of_each_series() {
        let t = |n, k, safe| Tally { episodes: n, successes: k, safe };
        let point = |series: &str, size| Point { series: series.into(), size, draws: [("a".to_string(), vec![t(10, 9, 8)])].into() };
        let long = "random subsets of scenes.jsonl with a long name";
        let points: Vec<Point> = [point("curated", 397), point("curated", 399)]
            .into_iter()
            .chain([25, 50, 100, 200, 400, 800, 1600, 3334].iter().map(|&n| point(long, n)))
            .collect();
        let plot = svg(&points, "t");
        let ticks: Vec<(f64, f64, String)> = texts(&plot).into_iter().filter(|(_, _, b)| b.parse::<usize>().is_ok()).collect();
        assert_eq!(ticks.len(), 10, "{ticks:?}");
        for (i, a) in ticks.iter().enumerate() {
            for b in &ticks[i + 1..] {
                let clear = (a.0 - b.0).abs() >= (a.2.len() + b.2.len()) as f64 * CHAR_W / 2.0 || (a.1 - b.1).abs() >= TICK_ROW;
                assert!(clear, "tick labels {} and {} overlap: {a:?} {b:?}", a.2, b.2);
            }
        }
        assert!(ticks.iter().any(|t| t.1 > ticks[0].1), "397 and 399 on one row: {ticks:?}");
        // Each series: its name (wrapped to the margin), then "success" and "safe success".
        let legend: Vec<String> = texts(&plot).into_iter().map(|t| t.2).skip_while(|b| b != "curated").collect();
        assert_eq!(legend[..3], ["curated", "success", "safe success"], "{legend:?}");
        let words: Vec<String> = legend[3..].iter().take_while(|b| *b != "success").cloned().collect();
        assert_eq!(words.join(" "), long);
        assert!(words.iter().all(|w| w.chars().count() <= LEGEND_CHARS), "{words:?}");
        assert_eq!(legend[3 + words.len()..], ["success", "safe success"]);
    }

    #[test]
    fn a_curve_reads_back_from_its_csv_and_a_bad_line_is_named() {
        let t = |n, k, safe| Tally { episodes: n, successes: k, safe };
        let p = Point {
            series: "random, drawn".into(),
            size: 100,
            draws: [("a".to_string(), vec![t(10, 9, 8), t(10, 7, 7)]), ("b".to_string(), vec![t(10, 10, 10)])].into(),
        };
        let q = Point { series: "curated".into(), size: 397, draws: [("a".to_string(), vec![t(30, 30, 29)])].into() };
        let points = vec![q, p];
        let back = from_csv(&csv(&points)).unwrap();
        assert_eq!(back.len(), 2);
        assert_eq!(csv(&back), csv(&points));
        assert_eq!(svg(&back, "t"), svg(&points, "t"));
        let e = from_csv("series,size,scenario,draw,episodes,successes,safe_successes\nx,10,a,0,5,6,1\n").unwrap_err();
        assert!(e.starts_with("line 2:"), "{e}");
        assert!(from_csv("size,series\n").unwrap_err().starts_with("line 1:"));
    }
}
