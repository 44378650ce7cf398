//! The crate keeps to the layers `src/lib.rs` names: every `crate::MODULE` a module's code
//! (outside its unit tests) uses is on a line below its own. No import cycles follow.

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

fn declared(lib: &str) -> BTreeSet<String> {
    lib.lines().filter_map(|l| l.strip_prefix("pub mod ")).map(|m| m.trim_end_matches(';').to_string()).collect()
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

/// The code of a file without its `#[cfg(test)] mod tests { … }` (tests may reach anywhere).
fn without_tests(code: &str) -> &str {
    code.find("#[cfg(test)]\nmod tests").map_or(code, |i| &code[..i])
}

#[test]
fn every_module_uses_only_modules_on_lower_layers() {
    let lib = std::fs::read_to_string(Path::new(SRC).join("lib.rs")).unwrap();
    let layers = layers(&lib);
    let level: BTreeMap<String, usize> = layers.iter().enumerate().flat_map(|(i, l)| l.iter().map(move |m| (m.clone(), i))).collect();
    let declared = declared(&lib);
    let listed: BTreeSet<String> = level.keys().cloned().collect();
    assert_eq!(declared, listed, "lib.rs: the layer lines and the `pub mod` lines name different modules");
    let mut files = Vec::new();
    rust_files(Path::new(SRC), &mut files);
    let mut wrong = Vec::new();
    for f in &files {
        let rel = f.strip_prefix(SRC).unwrap();
        let top = rel.iter().next().unwrap().to_string_lossy().trim_end_matches(".rs").to_string();
        let Some(&own) = level.get(&top) else { continue };
        let code = std::fs::read_to_string(f).unwrap();
        for m in uses(without_tests(&code)) {
            match level.get(&m) {
                Some(&l) if l > own => {}
                Some(_) => wrong.push(format!("{}: uses crate::{m} (layer {}), on or above its own ({})", rel.display(), level[&m], own)),
                None if m == top => {}
                None => wrong.push(format!("{}: uses crate::{m}, which is on no layer", rel.display())),
            }
        }
    }
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
}

#[test]
fn the_checker_sees_grouped_and_nested_uses() {
    let code = "use crate::a::X;\nuse crate::{b::{C, D}, c, d::e::F};\nlet x = crate::e::f();";
    assert_eq!(uses(code), ["a", "b", "c", "d", "e"].iter().map(|s| s.to_string()).collect());
    let lib = "//! Intro\n//!\n//! - x, y — top\n//! - z — ground\n\npub mod x;\n";
    assert_eq!(layers(lib), vec![vec!["x".to_string(), "y".to_string()], vec!["z".to_string()]]);
}
