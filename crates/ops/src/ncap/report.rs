//! The suite's results as ncap.md (a line per driver, then a row per case), ncap.json (the
//! rows, and each driver's totals) and ncap.svg (the colour matrix: tests × test speeds, a
//! panel per driver).

use super::drive::NcapRow;
use super::score::{Band, PROTOCOL};
use std::collections::BTreeSet;
use std::fmt::Write as _;

/// One driver's totals over the suite.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Totals {
    pub driver: String,
    pub cases: usize,
    pub avoided: usize,
    /// Cases the physical bound calls avoidable, and of them avoided.
    pub avoidable: usize,
    pub avoided_of_avoidable: usize,
    pub too_slow: usize,
    pub points: f64,
}

pub fn totals(rows: &[NcapRow], drivers: &[String]) -> Vec<Totals> {
    drivers
        .iter()
        .map(|d| {
            let mine: Vec<&NcapRow> = rows.iter().filter(|r| &r.driver == d).collect();
            let avoidable: Vec<&&NcapRow> = mine.iter().filter(|r| r.avoidable == Some(true)).collect();
            Totals {
                driver: d.clone(),
                cases: mine.len(),
                avoided: mine.iter().filter(|r| r.avoided).count(),
                avoidable: avoidable.len(),
                avoided_of_avoidable: avoidable.iter().filter(|r| r.avoided && !r.too_slow).count(),
                too_slow: mine.iter().filter(|r| r.too_slow).count(),
                points: mine.iter().map(|r| r.points).sum(),
            }
        })
        .collect()
}

fn pct(n: usize, of: usize) -> String {
    if of == 0 {
        "–".into()
    } else {
        format!("{:.0} %", 100.0 * n as f64 / of as f64)
    }
}

/// One cell of the table: avoided, or the impact speed and band; too slow apart.
fn cell(r: &NcapRow) -> String {
    match (r.avoided, r.too_slow, r.impact_kmh) {
        (true, true, _) => format!("{} (avoided)", r.outcome),
        (true, false, _) => "avoided".into(),
        (false, _, Some(v)) if v * 1000.0 < super::score::STANDSTILL * 3600.0 => "stood; the VRU ran into it (green)".into(),
        (false, _, Some(v)) => format!("hit at {v:.0} km/h ({})", r.band.name()),
        (false, _, None) => r.outcome.clone(),
    }
}

pub fn markdown(rows: &[NcapRow], drivers: &[String], simulator: &str) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# Euro NCAP VRU cases in SUMO\n");
    let _ = writeln!(s, "Scored by {PROTOCOL}. Simulator: {simulator}.\n");
    let _ = writeln!(
        s,
        "`avoidable`: a driver braking at the ego's maxDeceleration from the first moment the VRU is in sight stops short of it. \
`too_slow`: no collision, but short of the end of the test road when the case's time ran out (a driver that stops at the start \"avoids\" every case); \
the protocol counts it avoided, crosswalk a failure.\n"
    );
    let _ = writeln!(s, "| driver | cases | avoided | avoidable cases avoided (and on time) | too slow | points |");
    let _ = writeln!(s, "|---|---:|---:|---:|---:|---:|");
    for t in totals(rows, drivers) {
        let _ = writeln!(
            s,
            "| {} | {} | {} ({}) | {} of {} ({}) | {} | {:.2} of {} |",
            t.driver,
            t.cases,
            t.avoided,
            pct(t.avoided, t.cases),
            t.avoided_of_avoidable,
            t.avoidable,
            pct(t.avoided_of_avoidable, t.avoidable),
            t.too_slow,
            t.points,
            t.cases
        );
    }
    let _ = writeln!(s);
    let _ = write!(s, "| case | bound |");
    for d in drivers {
        let _ = write!(s, " {d} |");
    }
    let _ = writeln!(s);
    let _ = writeln!(s, "|---|---|{}", "---|".repeat(drivers.len()));
    let cases: Vec<(&str, f64)> = {
        let mut seen = BTreeSet::new();
        rows.iter().filter(|r| seen.insert(r.case.clone())).map(|r| (r.case.as_str(), r.speed_kmh)).collect()
    };
    for (case, _) in cases {
        let first = rows.iter().find(|r| r.case == case).expect("a row of the case");
        let bound = match (first.avoidable, first.seen_m) {
            (Some(true), Some(m)) => format!("avoidable (seen {m:.1} m before)"),
            (Some(false), Some(m)) => format!("no driver could (seen {m:.1} m before)"),
            (Some(false), None) => "never in sight".into(),
            _ => "–".into(),
        };
        let _ = write!(s, "| {case} | {bound} |");
        for d in drivers {
            let c = rows.iter().find(|r| r.case == case && &r.driver == d).map_or("–".into(), cell);
            let _ = write!(s, " {c} |");
        }
        let _ = writeln!(s);
    }
    s
}

pub fn json(rows: &[NcapRow], drivers: &[String], simulator: &str) -> serde_json::Value {
    serde_json::json!({
        "assessment": PROTOCOL,
        "simulator": simulator,
        "drivers": totals(rows, drivers),
        "cases": rows,
    })
}

/// The colour matrix: a panel per driver; in each, a row per test and a column per test
/// speed, each cell its band's colour; a cross where no driver could avoid the case, a
/// ring where the driver was too slow.
pub fn svg(rows: &[NcapRow], drivers: &[String]) -> String {
    let tests: Vec<String> = {
        let mut seen = BTreeSet::new();
        rows.iter().filter(|r| seen.insert(r.test.clone())).map(|r| r.test.clone()).collect()
    };
    let mut speeds: Vec<f64> = rows.iter().map(|r| r.speed_kmh).collect();
    speeds.sort_by(f64::total_cmp);
    speeds.dedup();
    let (cell, label_w, top, panel_gap) = (26.0, 120.0, 48.0, 30.0);
    let panel_h = top + cell * tests.len() as f64;
    let width = (label_w + cell * speeds.len() as f64 + 20.0).max(360.0);
    let legend_h = 40.0;
    let height = (panel_h + panel_gap) * drivers.len() as f64 + legend_h;
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width:.0}" height="{height:.0}" font-family="sans-serif" font-size="11">"#
    );
    let _ = writeln!(s, r#"<rect width="100%" height="100%" fill="white"/>"#);
    for (p, d) in drivers.iter().enumerate() {
        let y0 = p as f64 * (panel_h + panel_gap);
        let _ = writeln!(s, r#"<text x="4" y="{:.0}" font-size="13" font-weight="bold">{}</text>"#, y0 + 16.0, escape(d));
        for (j, v) in speeds.iter().enumerate() {
            let x = label_w + cell * j as f64 + cell / 2.0;
            let _ = writeln!(s, r#"<text x="{x:.0}" y="{:.0}" text-anchor="middle">{v:.0}</text>"#, y0 + top - 6.0);
        }
        for (i, t) in tests.iter().enumerate() {
            let y = y0 + top + cell * i as f64;
            let _ = writeln!(s, r#"<text x="4" y="{:.0}">{}</text>"#, y + cell * 0.65, escape(t));
            for (j, v) in speeds.iter().enumerate() {
                let x = label_w + cell * j as f64;
                let Some(r) = rows.iter().find(|r| &r.driver == d && &r.test == t && r.speed_kmh == *v) else { continue };
                let _ = writeln!(
                    s,
                    r#"<rect x="{x:.0}" y="{y:.0}" width="{w:.0}" height="{w:.0}" fill="{}" stroke="white"><title>{} — {}</title></rect>"#,
                    r.band.rgb(),
                    escape(&r.case),
                    escape(&self::cell(r)),
                    w = cell
                );
                if r.avoidable == Some(false) {
                    let (a, b) = (x + 6.0, x + cell - 6.0);
                    let (c, e) = (y + 6.0, y + cell - 6.0);
                    let _ = writeln!(
                        s,
                        r#"<path d="M{a:.0},{c:.0}L{b:.0},{e:.0}M{b:.0},{c:.0}L{a:.0},{e:.0}" stroke="black" stroke-width="1.5"/>"#
                    );
                }
                if r.too_slow {
                    let _ = writeln!(
                        s,
                        r#"<circle cx="{:.1}" cy="{:.1}" r="{:.1}" fill="none" stroke="black" stroke-width="2"/>"#,
                        x + cell / 2.0,
                        y + cell / 2.0,
                        cell / 3.0
                    );
                }
            }
        }
        let _ = writeln!(
            s,
            r#"<text x="{:.0}" y="{:.0}" text-anchor="middle" fill="grey">test speed, km/h</text>"#,
            label_w + cell * speeds.len() as f64 / 2.0,
            y0 + 30.0
        );
    }
    let ly = height - legend_h + 14.0;
    let mut x = 4.0;
    for b in [Band::Green, Band::Yellow, Band::Orange, Band::Brown, Band::Red] {
        let _ = writeln!(s, r#"<rect x="{x:.0}" y="{:.0}" width="12" height="12" fill="{}"/>"#, ly - 10.0, b.rgb());
        let _ = writeln!(s, r#"<text x="{:.0}" y="{ly:.0}">{}</text>"#, x + 16.0, b.name());
        x += 62.0;
    }
    let _ = writeln!(s, r#"<text x="4" y="{:.0}">✕ no driver could avoid it (physical bound) · ○ too slow</text>"#, ly + 18.0);
    let _ = writeln!(s, "</svg>");
    s
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}
