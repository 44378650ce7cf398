//! The crate keeps to the layers `src/lib.rs` names: every `crate::MODULE` a module's code
//! (outside its `#[cfg(test)]` items and `tests.rs` files) uses is on a line below its own,
//! so no import cycle follows; only `src/tui/` names a UI crate (ratatui, crossterm,
//! tui_textarea); and each folder of modules (`src/runs/`, `src/decision/`, `src/base/`)
//! holds consecutive layers, so the folders show the layering.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

const SRC: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/src");

/// The layer lines of lib.rs's opening comment, top first: `//! - a, b — what they are`.
fn layers(lib: &str) -> Vec<Vec<String>> {
    lib.lines()
        .take_while(|l| l.starts_with("//!"))
        .filter_map(|l| l.strip_prefix("//! - "))
        .map(|l| l.split(" — ").next().unwrap_or("").split(',').map(|m| m.trim().to_string()).collect())
        .collect()
}

/// The modules lib.rs declares (`pub mod m;`) or re-exports from a folder
/// (`pub use folder::{a, b};`), by folder ("" for the crate root).
fn declared(lib: &str) -> BTreeMap<String, BTreeSet<String>> {
    let mut out: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for l in lib.lines() {
        if let Some(m) = l.strip_prefix("pub mod ") {
            out.entry(String::new()).or_default().insert(m.trim_end_matches(';').to_string());
        } else if let Some((folder, list)) = l.strip_prefix("pub use ").and_then(|r| r.split_once("::{")) {
            let names = list.trim_end_matches("};").split(',').map(|m| m.trim().to_string());
            out.entry(folder.to_string()).or_default().extend(names);
        }
    }
    out
}

/// The module a file belongs to: its first path component, or, inside a folder of
/// modules, its second.
fn module_of(rel: &Path, folders: &BTreeSet<String>) -> String {
    let mut parts = rel.iter().map(|p| p.to_string_lossy().trim_end_matches(".rs").to_string());
    let first = parts.next().unwrap_or_default();
    if folders.contains(&first) {
        parts.next().unwrap_or(first)
    } else {
        first
    }
}

/// Folders whose modules are not on consecutive layers (another module's layer lies
/// between two of theirs).
fn scattered(folders: &BTreeMap<String, BTreeSet<String>>, level: &BTreeMap<String, usize>) -> Vec<String> {
    let mut wrong = Vec::new();
    for (folder, modules) in folders.iter().filter(|(f, _)| !f.is_empty()) {
        let levels: Vec<usize> = modules.iter().filter_map(|m| level.get(m)).copied().collect();
        let (Some(&lo), Some(&hi)) = (levels.iter().min(), levels.iter().max()) else { continue };
        for (m, &l) in level {
            if (lo..=hi).contains(&l) && !modules.contains(m) {
                wrong.push(format!("{folder}/: {m} (layer {l}, not in {folder}/) lies between its layers {lo} and {hi}"));
            }
        }
    }
    wrong
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// The modules `code` names as `crate::m` or inside `crate::{m, n::x}`.
fn uses(code: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    for (i, _) in code.match_indices("crate::") {
        let rest = &code[i + "crate::".len()..];
        if let Some(group) = rest.strip_prefix('{') {
            // The first path segment of each item at the group's own depth.
            let (mut depth, mut name, mut at_start) = (1, String::new(), true);
            for c in group.chars() {
                match c {
                    '{' => depth += 1,
                    '}' => depth -= 1,
                    ',' if depth == 1 => {
                        if !name.is_empty() {
                            out.insert(std::mem::take(&mut name));
                        }
                        at_start = true;
                        continue;
                    }
                    _ => {}
                }
                if depth == 0 {
                    break;
                }
                if depth == 1 && at_start {
                    if c.is_ascii_alphanumeric() || c == '_' {
                        name.push(c);
                    } else if !name.is_empty() {
                        out.insert(std::mem::take(&mut name));
                        at_start = false;
                    }
                }
            }
            if !name.is_empty() {
                out.insert(name);
            }
        } else {
            let name: String = rest.chars().take_while(|c| c.is_ascii_alphanumeric() || *c == '_').collect();
            out.insert(name);
        }
    }
    out
}

/// The end (exclusive byte index) of the brace block opening at or after `from`, skipping
/// string and character literals; the code's end when unbalanced.
fn block_end(code: &str, from: usize) -> usize {
    let b = code.as_bytes();
    let (mut i, mut depth, mut opened) = (from, 0usize, false);
    while i < b.len() {
        match b[i] {
            b'"' => {
                i += 1;
                while i < b.len() && b[i] != b'"' {
                    i += if b[i] == b'\\' { 2 } else { 1 };
                }
            }
            b'\'' if i + 2 < b.len() && (b[i + 2] == b'\'' || b[i + 1] == b'\\') => {
                i += if b[i + 1] == b'\\' { 3 } else { 2 };
            }
            b'{' => {
                depth += 1;
                opened = true;
            }
            b'}' => {
                depth = depth.saturating_sub(1);
                if opened && depth == 0 {
                    return i + 1;
                }
            }
            b';' if !opened => return i + 1,
            _ => {}
        }
        i += 1;
    }
    b.len()
}

/// The code of a file without its `#[cfg(test)]` items (`mod tests { … }`, `mod tests;`, a
/// test-only helper): tests may reach anywhere. Code after a test module is kept.
fn without_tests(code: &str) -> String {
    let mut out = String::new();
    let mut rest = code;
    while let Some(i) = rest.find("#[cfg(test)]") {
        out.push_str(&rest[..i]);
        let after = i + "#[cfg(test)]".len();
        rest = &rest[block_end(rest, after).min(rest.len())..];
    }
    out.push_str(rest);
    out
}

/// The UI crates: only `src/tui/` may name them.
const UI_CRATES: [&str; 3] = ["ratatui", "crossterm", "tui_textarea"];

/// What breaks the layering in these files (paths relative to `src/`, with their code).
fn violations(files: &[(PathBuf, String)], level: &BTreeMap<String, usize>, folders: &BTreeSet<String>) -> Vec<String> {
    let mut wrong = Vec::new();
    for (rel, code) in files {
        if rel.file_name().is_some_and(|n| n == "tests.rs") {
            continue; // a unit-test module in a file of its own
        }
        let code = without_tests(code);
        let top = module_of(rel, folders);
        if top != "tui" {
            for c in UI_CRATES {
                let named = code.match_indices(c).any(|(i, _)| {
                    let before = code[..i].chars().next_back();
                    let after = &code[i + c.len()..];
                    !before.is_some_and(|b| b.is_ascii_alphanumeric() || b == '_') && (after.starts_with("::") || after.starts_with(';'))
                });
                if named {
                    wrong.push(format!("{}: uses the UI crate {c}, which only tui/ may", rel.display()));
                }
            }
        }
        let Some(&own) = level.get(&top) else { continue };
        for m in uses(&code) {
            match level.get(&m) {
                // A module's files may name the module itself (`crate::memory::jsonl` in
                // memory/bank/).
                _ if m == top => {}
                Some(&l) if l > own => {}
                Some(_) => wrong.push(format!("{}: uses crate::{m} (layer {}), on or above its own ({})", rel.display(), level[&m], own)),
                None => wrong.push(format!("{}: uses crate::{m}, which is on no layer", rel.display())),
            }
        }
    }
    wrong
}

fn levels(lib: &str) -> BTreeMap<String, usize> {
    layers(lib).iter().enumerate().flat_map(|(i, l)| l.iter().map(move |m| (m.clone(), i))).collect()
}

#[test]
fn every_module_uses_only_modules_on_lower_layers() {
    let lib = std::fs::read_to_string(Path::new(SRC).join("lib.rs")).unwrap();
    let level = levels(&lib);
    let declared = declared(&lib);
    let listed: BTreeSet<String> = level.keys().cloned().collect();
    let all: BTreeSet<String> = declared.values().flatten().cloned().collect();
    assert_eq!(all, listed, "lib.rs: the layer lines and the `pub mod` and `pub use` lines name different modules");
    let folders: BTreeSet<String> = declared.keys().filter(|f| !f.is_empty()).cloned().collect();
    for f in &folders {
        // A folder's mod.rs declares what lib.rs re-exports from it.
        let inner = std::fs::read_to_string(Path::new(SRC).join(f).join("mod.rs")).unwrap();
        let mods: BTreeSet<String> =
            inner.lines().filter_map(|l| l.strip_prefix("pub mod ")).map(|m| m.trim_end_matches(';').to_string()).collect();
        assert_eq!(mods, declared[f], "src/{f}/mod.rs declares other modules than lib.rs re-exports");
    }
    let wrong = scattered(&declared, &level);
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
    let mut paths = Vec::new();
    rust_files(Path::new(SRC), &mut paths);
    let files: Vec<(PathBuf, String)> =
        paths.iter().map(|f| (f.strip_prefix(SRC).unwrap().to_path_buf(), std::fs::read_to_string(f).unwrap())).collect();
    // Every module on a layer has its files read (none is skipped as unknown).
    let read: BTreeSet<String> = files.iter().map(|(rel, _)| module_of(rel, &folders)).collect();
    let unread: Vec<&String> = listed.iter().filter(|m| !read.contains(*m)).collect();
    assert!(unread.is_empty(), "modules whose files the check did not find: {unread:?}");
    let wrong = violations(&files, &level, &folders);
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
}

#[test]
fn injected_violations_of_each_kind_are_caught() {
    let level = levels("//! - tui — top\n//! - curation — middle\n//! - world — ground\n");
    let file = |p: &str, code: &str| (PathBuf::from(p), code.to_string());
    let clean = [
        file("curation/mod.rs", "use crate::world::Road;\n#[cfg(test)]\nmod tests;\nfn f() { let s = \"}\"; }\n"),
        file("curation/tests.rs", "use crate::tui::X;\nuse ratatui::Frame;\n"),
        file(
            "curation/a.rs",
            "fn f() {}\n#[cfg(test)]\nmod tests {\n    use crate::tui::X;\n    use ratatui::Frame;\n    fn g() { let c = '{'; }\n}\n",
        ),
        file("tui/view.rs", "use crate::curation::Curation;\nuse ratatui::Frame;\n"),
        file("world.rs", "// a comment on the ratatuis of old\nfn crossterms() {}\n"),
    ];
    let folders: BTreeSet<String> = ["runs".to_string()].into();
    assert_eq!(violations(&clean, &level, &folders), Vec::<String>::new());
    for (f, want) in [
        // Production code after a test module is still read.
        (
            file("curation/b.rs", "#[cfg(test)]\nmod tests {\n    fn t() {}\n}\nuse crate::tui::X;\n"),
            "curation/b.rs: uses crate::tui (layer 0)",
        ),
        (file("world.rs", "use crate::curation::Step;\n"), "world.rs: uses crate::curation (layer 1)"),
        (file("curation/c.rs", "pub fn f(i: tui_textarea::Input) {}\n"), "curation/c.rs: uses the UI crate tui_textarea"),
        (file("world.rs", "use crossterm::event::KeyEvent;\n"), "world.rs: uses the UI crate crossterm"),
        (file("curation/d.rs", "use ratatui;\n"), "curation/d.rs: uses the UI crate ratatui"),
        (file("curation/e.rs", "use crate::nowhere::X;\n"), "curation/e.rs: uses crate::nowhere, which is on no layer"),
        // Inside a folder of modules, a file belongs to the module after the folder.
        (file("runs/curation/f.rs", "use crate::tui::X;\n"), "runs/curation/f.rs: uses crate::tui (layer 0)"),
        (file("runs/curation/g.rs", "use ratatui::Frame;\n"), "runs/curation/g.rs: uses the UI crate ratatui"),
    ] {
        let wrong = violations(&[f], &level, &folders);
        assert!(wrong.len() == 1 && wrong[0].starts_with(want), "{want}: {wrong:?}");
    }
}

#[test]
fn a_folder_whose_layers_another_module_splits_is_caught() {
    let level = levels("//! - tui — top\n//! - curation — middle\n//! - world — ground\n");
    let lib = "pub mod tui;\nmod runs;\npub use runs::{curation};\nmod base;\npub use base::{world};\n";
    assert_eq!(scattered(&declared(lib), &level), Vec::<String>::new());
    let split = "pub mod curation;\nmod both;\npub use both::{tui, world};\n";
    assert_eq!(scattered(&declared(split), &level), ["both/: curation (layer 1, not in both/) lies between its layers 0 and 2"]);
}

#[test]
fn the_checker_sees_grouped_and_nested_uses() {
    let code = "use crate::a::X;\nuse crate::{b::{C, D}, c, d::e::F};\nlet x = crate::e::f();";
    assert_eq!(uses(code), ["a", "b", "c", "d", "e"].iter().map(|s| s.to_string()).collect());
    let lib = "//! Intro\n//!\n//! - x, y — top\n//! - z — ground\n\npub mod x;\n";
    assert_eq!(layers(lib), vec![vec!["x".to_string(), "y".to_string()], vec!["z".to_string()]]);
}
