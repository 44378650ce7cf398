//! Compare two results folders the way `merge` promises: the same bytes apart from the
//! wall-time fields (every key named `wall`).

#![allow(dead_code)]

use std::path::Path;

pub fn without_wall(v: serde_json::Value) -> serde_json::Value {
    match v {
        serde_json::Value::Object(m) => m.into_iter().filter(|(k, _)| k != "wall").map(|(k, v)| (k, without_wall(v))).collect(),
        serde_json::Value::Array(a) => a.into_iter().map(without_wall).collect(),
        v => v,
    }
}

fn json_lines(path: &Path) -> Vec<serde_json::Value> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    text.lines().map(|l| without_wall(serde_json::from_str(l).unwrap())).collect()
}

fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> =
        std::fs::read_dir(dir).map(|r| r.map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect()).unwrap_or_default();
    v.sort();
    v
}

/// The paths at which two JSON values differ.
pub fn differences(a: &serde_json::Value, b: &serde_json::Value, at: &str, out: &mut Vec<String>) {
    use serde_json::Value::*;
    match (a, b) {
        (Object(x), Object(y)) => {
            for k in x.keys().chain(y.keys().filter(|k| !x.contains_key(*k))) {
                match (x.get(k), y.get(k)) {
                    (Some(p), Some(q)) => differences(p, q, &format!("{at}.{k}"), out),
                    (p, q) => out.push(format!("{at}.{k}: {p:?} vs {q:?}")),
                }
            }
        }
        (Array(x), Array(y)) if x.len() == y.len() => {
            for (i, (p, q)) in x.iter().zip(y).enumerate() {
                differences(p, q, &format!("{at}[{i}]"), out);
            }
        }
        _ if a != b => out.push(format!("{at}: {} vs {}", short(a), short(b))),
        _ => {}
    }
}

fn short(v: &serde_json::Value) -> String {
    let s = v.to_string();
    if s.len() > 120 {
        format!("{}…", &s[..s.char_indices().nth(120).map_or(s.len(), |(i, _)| i)])
    } else {
        s
    }
}

fn assert_same_json(a: &[serde_json::Value], b: &[serde_json::Value], what: &str) {
    assert_eq!(a.len(), b.len(), "{what}: {} vs {} lines", a.len(), b.len());
    let mut diffs = Vec::new();
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        differences(x, y, &format!("line {}", i + 1), &mut diffs);
    }
    assert!(diffs.is_empty(), "{what} differs:\n{}", diffs.iter().take(10).cloned().collect::<Vec<_>>().join("\n"));
}

/// Panics with the first difference between the results in `a` and `b`.
pub fn assert_same_results(a: &Path, b: &Path) {
    for f in ["episodes.csv", "summary.md"] {
        let (x, y) = (std::fs::read(a.join(f)).unwrap(), std::fs::read(b.join(f)).unwrap());
        assert!(
            x == y,
            "{f} differs between {} and {}:\n{}\n---\n{}",
            a.display(),
            b.display(),
            String::from_utf8_lossy(&x),
            String::from_utf8_lossy(&y)
        );
    }
    let read = |d: &Path| without_wall(serde_json::from_str(&std::fs::read_to_string(d.join("results.json")).unwrap()).unwrap());
    // Same bytes once the wall fields are out: compare the serialised text.
    let (x, y) = (serde_json::to_string_pretty(&read(a)).unwrap(), serde_json::to_string_pretty(&read(b)).unwrap());
    assert!(x == y, "results.json differs:\n{x}\n---\n{y}");
    assert_same_json(&json_lines(&a.join("rows.jsonl")), &json_lines(&b.join("rows.jsonl")), "rows.jsonl");
    let (sa, sb) = (names(&a.join("sessions")), names(&b.join("sessions")));
    assert_eq!(sa, sb, "session files differ");
    for s in &sa {
        assert_same_json(&json_lines(&a.join("sessions").join(s)), &json_lines(&b.join("sessions").join(s)), &format!("session {s}"));
    }
}
