//! What cargo cannot check about the layers. Cargo keeps the crates in order (a crate
//! names only the crates its manifest lists, and the manifests admit no cycle), so this
//! checks the rest:
//! - inside each crate, every `crate::MODULE` a module's code (outside its `#[cfg(test)]`
//!   items and `tests.rs` files) uses is on a line below its own in the crate's `lib.rs`
//!   opening comment, so no import cycle follows;
//! - only the screen crate (`crates/tui`) depends on a UI crate (ratatui, crossterm,
//!   tui-textarea); the binary may for its tests only;
//! - the capability crates (sim, memory, llm, learn, openscenario) name crosswalk-base
//!   alone, so none can import another (an import from memory into sim does not compile:
//!   sim's manifest has no crosswalk-memory);
//! - a crate lists tempfile as a normal dependency only where its code makes temporary
//!   files (elsewhere it is a dev-dependency);
//! - the binary names nothing below ops but types.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// Our library crates, bottom first.
const CRATES: [&str; 11] = ["base", "sim", "memory", "llm", "learn", "openscenario", "decision", "batch", "curation", "tui", "ops"];

/// The layer lines of a lib.rs's opening comment, top first: `//! - a, b — what they are`.
fn layers(lib: &str) -> Vec<Vec<String>> {
    lib.lines()
        .take_while(|l| l.starts_with("//!"))
        .filter_map(|l| l.strip_prefix("//! - "))
        .map(|l| l.split(" — ").next().unwrap_or("").split(',').map(|m| m.trim().to_string()).collect())
        .collect()
}

/// The modules a lib.rs declares (`pub mod m;`).
fn declared(lib: &str) -> BTreeSet<String> {
    lib.lines().filter_map(|l| l.strip_prefix("pub mod ")).map(|m| m.trim_end_matches(';').to_string()).collect()
}

/// The module a file belongs to: its first path component below `src/`.
fn module_of(rel: &Path) -> String {
    rel.iter().next().map(|p| p.to_string_lossy().trim_end_matches(".rs").to_string()).unwrap_or_default()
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

/// What breaks the layering in one crate's files (paths relative to its `src/`, with
/// their code).
fn violations(files: &[(PathBuf, String)], level: &BTreeMap<String, usize>) -> Vec<String> {
    let mut wrong = Vec::new();
    for (rel, code) in files {
        if rel.file_name().is_some_and(|n| n == "tests.rs" || n == "lib.rs") {
            continue; // a unit-test module in a file of its own; the crate root
        }
        let code = without_tests(code);
        let top = module_of(rel);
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
fn inside_each_crate_every_module_uses_only_modules_on_lower_layers() {
    for krate in CRATES {
        let src = Path::new(ROOT).join("crates").join(krate).join("src");
        let lib = std::fs::read_to_string(src.join("lib.rs")).unwrap();
        let level = levels(&lib);
        if level.is_empty() {
            continue; // one layer: nothing to order
        }
        let listed: BTreeSet<String> = level.keys().cloned().collect();
        assert_eq!(declared(&lib), listed, "crates/{krate}/src/lib.rs: the layer lines and the `pub mod` lines name different modules");
        let mut paths = Vec::new();
        rust_files(&src, &mut paths);
        let files: Vec<(PathBuf, String)> =
            paths.iter().map(|f| (f.strip_prefix(&src).unwrap().to_path_buf(), std::fs::read_to_string(f).unwrap())).collect();
        let read: BTreeSet<String> = files.iter().map(|(rel, _)| module_of(rel)).collect();
        let unread: Vec<&String> = listed.iter().filter(|m| !read.contains(*m)).collect();
        assert!(unread.is_empty(), "crates/{krate}: modules whose files the check did not find: {unread:?}");
        let wrong = violations(&files, &level);
        assert!(wrong.is_empty(), "crates/{krate}:\n{}", wrong.join("\n"));
    }
}

/// The UI crates, as manifests name them.
const UI_CRATES: [&str; 3] = ["ratatui", "crossterm", "tui-textarea-2"];

/// The packages a manifest's `[dependencies]` table names (not dev- or build-).
fn dependencies(manifest: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    let mut inside = false;
    for l in manifest.lines() {
        let l = l.trim();
        if l.starts_with('[') {
            inside = l == "[dependencies]";
        } else if inside && !l.is_empty() && !l.starts_with('#') {
            let name = l.split(['=', '.']).next().unwrap_or("").trim();
            out.insert(name.to_string());
        }
    }
    out
}

#[test]
fn only_the_screen_crate_depends_on_a_ui_crate() {
    let mut manifests = vec![("the binary".to_string(), Path::new(ROOT).join("Cargo.toml"))];
    manifests.extend(CRATES.iter().map(|c| (format!("crates/{c}"), Path::new(ROOT).join("crates").join(c).join("Cargo.toml"))));
    let mut wrong = Vec::new();
    for (who, path) in manifests {
        let deps = dependencies(&std::fs::read_to_string(&path).unwrap());
        assert!(!deps.is_empty() || who == "crates/base", "{who}: no [dependencies] read from {}", path.display());
        for ui in UI_CRATES.iter().filter(|u| deps.contains(**u)) {
            if who != "crates/tui" {
                wrong.push(format!("{who} depends on the UI crate {ui}, which only crates/tui may"));
            }
        }
    }
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
    let tui = dependencies(&std::fs::read_to_string(Path::new(ROOT).join("crates/tui/Cargo.toml")).unwrap());
    assert!(UI_CRATES.iter().all(|u| tui.contains(*u)), "crates/tui lists {tui:?}");
}

#[test]
fn injected_violations_of_each_kind_are_caught() {
    let level = levels("//! - curation — top\n//! - report — middle\n//! - shard — ground\n");
    let file = |p: &str, code: &str| (PathBuf::from(p), code.to_string());
    let clean = [
        file("curation/mod.rs", "use crate::report::Row;\n#[cfg(test)]\nmod tests;\nfn f() { let s = \"}\"; }\n"),
        file("report/tests.rs", "use crate::curation::X;\n"),
        file("report/a.rs", "fn f() {}\n#[cfg(test)]\nmod tests {\n    use crate::curation::X;\n    fn g() { let c = '{'; }\n}\n"),
        file("shard.rs", "use crosswalk_base::world::Road;\n"),
    ];
    assert_eq!(violations(&clean, &level), Vec::<String>::new());
    for (f, want) in [
        // Production code after a test module is still read.
        (
            file("report/b.rs", "#[cfg(test)]\nmod tests {\n    fn t() {}\n}\nuse crate::curation::X;\n"),
            "report/b.rs: uses crate::curation (layer 0)",
        ),
        (file("shard.rs", "use crate::report::Step;\n"), "shard.rs: uses crate::report (layer 1)"),
        (file("report/e.rs", "use crate::nowhere::X;\n"), "report/e.rs: uses crate::nowhere, which is on no layer"),
        (file("report/c.rs", "use crate::{shard, curation::Y};\n"), "report/c.rs: uses crate::curation (layer 0)"),
    ] {
        let wrong = violations(&[f], &level);
        assert!(wrong.len() == 1 && wrong[0].starts_with(want), "{want}: {wrong:?}");
    }
}

#[test]
fn the_checker_reads_grouped_uses_and_manifests() {
    let code = "use crate::a::X;\nuse crate::{b::{C, D}, c, d::e::F};\nlet x = crate::e::f();";
    assert_eq!(uses(code), ["a", "b", "c", "d", "e"].iter().map(|s| s.to_string()).collect());
    let lib = "//! Intro\n//!\n//! - x, y — top\n//! - z — ground\n\npub mod x;\n";
    assert_eq!(layers(lib), vec![vec!["x".to_string(), "y".to_string()], vec!["z".to_string()]]);
    let manifest = "[package]\nname = \"a\"\n\n[dependencies]\nratatui.workspace = true\nserde = { version = \"1\" }\n\n[dev-dependencies]\ninsta = \"1\"\n";
    assert_eq!(dependencies(manifest), ["ratatui", "serde"].iter().map(|s| s.to_string()).collect());
}

/// Our crates below ops, as the binary's code names them.
const BELOW_OPS: [&str; 10] = [
    "crosswalk_base",
    "crosswalk_sim",
    "crosswalk_memory",
    "crosswalk_llm",
    "crosswalk_learn",
    "crosswalk_openscenario",
    "crosswalk_decision",
    "crosswalk_batch",
    "crosswalk_curation",
    "crosswalk_tui",
];

/// The paths of a `use` tree or an inline path, from just after its crate's `::`: each leaf
/// as its segments (`a::{B, c::D}` → [a, B], [a, c, D]).
fn leaves(rest: &str) -> Vec<Vec<String>> {
    fn skip_space(s: &[char], i: &mut usize) {
        while *i < s.len() && s[*i].is_whitespace() {
            *i += 1;
        }
    }
    /// The items of a `{…}` group opening at `i`, each under `prefix`.
    fn group(s: &[char], i: &mut usize, prefix: &[String], out: &mut Vec<Vec<String>>) {
        *i += 1;
        loop {
            skip_space(s, i);
            if s.get(*i) == Some(&'}') {
                *i += 1;
                return;
            }
            tree(s, i, prefix.to_vec(), out, true);
            skip_space(s, i);
            match s.get(*i) {
                Some(',') => *i += 1,
                Some('}') => {
                    *i += 1;
                    return;
                }
                _ => return,
            }
        }
    }
    fn tree(s: &[char], i: &mut usize, mut path: Vec<String>, out: &mut Vec<Vec<String>>, grouped: bool) {
        loop {
            if grouped {
                skip_space(s, i);
            }
            if s.get(*i) == Some(&'{') {
                return group(s, i, &path, out);
            }
            let start = *i;
            while *i < s.len() && (s[*i].is_ascii_alphanumeric() || s[*i] == '_') {
                *i += 1;
            }
            if *i > start {
                path.push(s[start..*i].iter().collect());
            }
            if *i > start && s[*i..].starts_with(&[':', ':']) {
                *i += 2;
                continue;
            }
            out.push(path);
            return;
        }
    }
    let chars: Vec<char> = rest.chars().collect();
    let mut out = Vec::new();
    tree(&chars, &mut 0, Vec::new(), &mut out, false);
    out
}

/// Where the binary's code names a layer crate below ops for something other than a type,
/// a trait or a constant (a path with no segment that starts upper-case: a function, a
/// module, a free item of work).
fn work_below_ops(rel: &str, code: &str) -> Vec<String> {
    let mut wrong = Vec::new();
    for krate in BELOW_OPS {
        let prefix = format!("{krate}::");
        for (i, _) in code.match_indices(&prefix) {
            if code[..i].chars().next_back().is_some_and(|c| c.is_ascii_alphanumeric() || c == '_') {
                continue;
            }
            for leaf in leaves(&code[i + prefix.len()..]) {
                if !leaf.iter().any(|s| s.starts_with(|c: char| c.is_ascii_uppercase())) {
                    wrong.push(format!("{rel}: names {krate}::{}, not a type: go through crosswalk_ops", leaf.join("::")));
                }
            }
        }
    }
    wrong
}

#[test]
fn the_command_line_names_only_ops_and_types() {
    let src = Path::new(ROOT).join("src");
    let mut paths = Vec::new();
    rust_files(&src, &mut paths);
    assert!(paths.len() > 10, "the binary's files: {paths:?}");
    let mut wrong = Vec::new();
    for p in &paths {
        let rel = p.strip_prefix(ROOT).unwrap().display().to_string();
        wrong.extend(work_below_ops(&rel, &std::fs::read_to_string(p).unwrap()));
    }
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
}

#[test]
fn work_below_ops_named_by_the_command_line_is_caught() {
    let clean = "use crosswalk_base::metrics::{EpisodeMetrics, Outcome::{self, Error}};\nuse crosswalk_ops::batch::run;\n\
                 let e = crosswalk_base::error::Error::bad_input(\"x\");\nprintln!(\"{}\", crosswalk_batch::version::BUILD);";
    assert_eq!(work_below_ops("a.rs", clean), Vec::<String>::new());
    for (code, want) in [
        ("use crosswalk_decision::config::{settings, Config};", "crosswalk_decision::config::settings"),
        ("let r = crosswalk_batch::batch::run_batch(&spec);", "crosswalk_batch::batch::run_batch"),
        ("use crosswalk_decision::{policy, episode::RunContext};", "crosswalk_decision::policy"),
        ("use crosswalk_tui::keymap::{\n    self,\n    Keymap,\n};", "crosswalk_tui::keymap::self"),
    ] {
        let wrong = work_below_ops("a.rs", code);
        assert!(wrong.len() == 1 && wrong[0].contains(want), "{code}: {wrong:?}");
    }
}

/// The crates of one capability each, side by side on base.
const CAPABILITIES: [&str; 5] = ["sim", "memory", "llm", "learn", "openscenario"];

#[test]
fn the_capability_crates_name_base_and_no_crate_beside_them() {
    let mut wrong = Vec::new();
    for c in CAPABILITIES {
        let path = Path::new(ROOT).join("crates").join(c).join("Cargo.toml");
        let ours: Vec<String> =
            dependencies(&std::fs::read_to_string(&path).unwrap()).into_iter().filter(|d| d.starts_with("crosswalk-")).collect();
        if ours != ["crosswalk-base"] {
            wrong.push(format!("crates/{c} depends on {ours:?}; a capability crate names crosswalk-base alone"));
        }
    }
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
}

#[test]
fn a_crate_lists_tempfile_as_a_normal_dependency_only_where_its_code_makes_temporary_files() {
    let mut wrong = Vec::new();
    let mut manifests: Vec<(String, PathBuf, PathBuf)> =
        vec![("the binary".into(), Path::new(ROOT).join("Cargo.toml"), Path::new(ROOT).join("src"))];
    manifests.extend(CRATES.iter().map(|c| {
        (
            format!("crates/{c}"),
            Path::new(ROOT).join("crates").join(c).join("Cargo.toml"),
            Path::new(ROOT).join("crates").join(c).join("src"),
        )
    }));
    for (who, manifest, src) in manifests {
        if !dependencies(&std::fs::read_to_string(&manifest).unwrap()).contains("tempfile") {
            continue;
        }
        let mut files = Vec::new();
        rust_files(&src, &mut files);
        let used = files.iter().any(|f| {
            let code = std::fs::read_to_string(f).unwrap();
            !f.ends_with("tests.rs") && without_tests(&code).contains("tempfile::")
        });
        if !used {
            wrong.push(format!("{who} lists tempfile under [dependencies], but only its tests use it: move it to [dev-dependencies]"));
        }
    }
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
}
