//! Every `crosswalk …` command the README and the operator's guide show in their code
//! blocks is run by a test. The fast tier parses each (the command with `--help` after it:
//! every subcommand and flag must exist and every typed value parse). With SUMO, the ones
//! that need no model server, terminal or long grid run for real in a scratch folder, with
//! fewer seeds and steps (`shortened`); the model's, the screens', sumo-gui's and the long
//! grids' are parsed only (their own tests run them: tests/it/local_llm.rs, tests/it/tui.rs,
//! tests/it/cli.rs, tests/it/gate.rs, tests/it/shard.rs).

use crate::support;

use std::path::Path;

/// The documents whose commands are checked.
const DOCS: [&str; 2] = ["README.md", "docs/operator-guide.md"];

/// The `crosswalk …` commands in a Markdown text's fenced code blocks: continuation lines
/// joined, `# comments` and `[optional]` parts left out, split into words.
fn documented(markdown: &str) -> Vec<Vec<String>> {
    let mut out = Vec::new();
    let (mut fenced, mut pending) = (false, String::new());
    for line in markdown.lines() {
        if line.trim_start().starts_with("```") {
            fenced = !fenced;
            continue;
        }
        if !fenced {
            continue;
        }
        let line = line.split(" # ").next().unwrap_or("").trim_end();
        let joined = format!("{pending}{}", line.trim_start());
        if let Some(more) = joined.strip_suffix('\\') {
            pending = format!("{} ", more.trim_end());
            continue;
        }
        pending.clear();
        let Some(args) = joined.strip_prefix("crosswalk ") else { continue };
        let mut words = Vec::new();
        let mut optional = 0;
        for w in args.split_whitespace() {
            optional += w.matches('[').count();
            if optional == 0 {
                words.push(w.to_string());
            }
            optional -= w.matches(']').count().min(optional);
        }
        out.push(words);
    }
    out
}

fn all_documented() -> Vec<(String, Vec<String>)> {
    let mut out = Vec::new();
    for doc in DOCS {
        let text = std::fs::read_to_string(Path::new(support::bin::ROOT).join(doc)).unwrap();
        out.extend(documented(&text).into_iter().map(|c| (doc.to_string(), c)));
    }
    out
}

/// Why a command does not parse, if it does not: its `--help` must succeed.
fn parse_error(args: &[String]) -> Option<String> {
    let dir = support::bin::scratch();
    let mut with_help: Vec<&str> = args.iter().map(String::as_str).collect();
    with_help.push("--help");
    let o = support::bin::run_in(dir.path(), &with_help);
    let (out, err) = support::bin::text(&o);
    (!o.status.success() || !out.contains("Usage:")).then(|| format!("crosswalk {}: {err}", args.join(" ")))
}

#[test]
fn every_documented_command_parses() {
    let commands = all_documented();
    assert!(commands.len() >= 25, "too few commands read: {commands:?}");
    let wrong: Vec<String> = commands.iter().filter_map(|(doc, c)| parse_error(c).map(|e| format!("{doc}: {e}"))).collect();
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
}

#[test]
fn a_broken_example_is_caught() {
    let md =
        "Try:\n\n```sh\ncrosswalk run --sceanrio turn-back   # misspelt\ncrosswalk batch --seeds 5 \\\n    --policy expert [--json]\n```\n\
              \n```text\nnot crosswalk\n```\n";
    let commands = documented(md);
    assert_eq!(commands, [vec!["run", "--sceanrio", "turn-back"], vec!["batch", "--seeds", "5", "--policy", "expert"]]);
    let e = parse_error(&commands[0]).expect("a misspelt flag fails");
    assert!(e.contains("--sceanrio"), "{e}");
    assert_eq!(parse_error(&commands[1]), None);
}

/// Every Markdown document of the repository: the README, CONTRIBUTING and docs/.
fn markdown_docs() -> Vec<(String, String)> {
    let root = Path::new(support::bin::ROOT);
    let mut paths = vec!["README.md".to_string(), "CONTRIBUTING.md".to_string()];
    let mut more: Vec<String> = std::fs::read_dir(root.join("docs"))
        .unwrap()
        .filter_map(|e| e.ok()?.file_name().into_string().ok())
        .filter(|n| n.ends_with(".md"))
        .map(|n| format!("docs/{n}"))
        .collect();
    more.sort();
    paths.extend(more);
    paths
        .into_iter()
        .map(|p| {
            let text = std::fs::read_to_string(root.join(&p)).unwrap();
            (p, text)
        })
        .collect()
}

/// The fenced blocks of a Markdown text: (the fence's language, its lines).
fn fenced_blocks(markdown: &str) -> Vec<(String, Vec<String>)> {
    let mut out = Vec::new();
    let mut open: Option<(String, Vec<String>)> = None;
    for line in markdown.lines() {
        let fence = line.trim_start().strip_prefix("```");
        match (fence, open.take()) {
            (Some(lang), None) => open = Some((lang.trim().to_string(), Vec::new())),
            (Some(_), Some(block)) => out.push(block),
            (None, Some((lang, mut lines))) => {
                lines.push(line.to_string());
                open = Some((lang, lines));
            }
            (None, None) => {}
        }
    }
    out
}

/// The lines of `shown` (a `…` line stands for lines left out) missing from `real`, or out
/// of its order.
fn not_in_order(shown: &[String], real: &str) -> Vec<String> {
    let mut rest = real.lines();
    shown.iter().filter(|l| l.trim() != "…").filter(|l| !rest.any(|r| r.trim_end() == l.trim_end())).cloned().collect()
}

/// What a documented console session prints, run as the reader would (`$ ` lines are the
/// commands, in a scratch folder, `crosswalk` being this build); the data folder named as
/// the docs name it.
fn console_output(commands: &[&str]) -> String {
    let dir = support::bin::scratch();
    let bin_dir = Path::new(support::bin::BIN).parent().unwrap();
    let path = format!("{}:{}", bin_dir.display(), std::env::var("PATH").unwrap_or_default());
    let mut out = String::new();
    for c in commands {
        let o = std::process::Command::new("sh")
            .args(["-c", c])
            .current_dir(dir.path())
            .env("PATH", &path)
            .env("CROSSWALK_HOME", support::bin::ROOT)
            .output()
            .unwrap();
        assert!(o.status.success(), "{c}: {}", String::from_utf8_lossy(&o.stderr));
        out.push_str(&String::from_utf8_lossy(&o.stdout));
    }
    out.replace(support::bin::ROOT, "/path/to/crosswalk")
}

#[test]
fn every_console_output_the_docs_show_is_the_real_one() {
    let mut checked = 0;
    for (doc, text) in markdown_docs() {
        for (lang, lines) in fenced_blocks(&text).into_iter().filter(|(l, _)| l == "console") {
            let commands: Vec<&str> = lines.iter().filter_map(|l| l.strip_prefix("$ ")).collect();
            assert!(!commands.is_empty(), "{doc}: a {lang} block with no `$ ` command");
            let shown: Vec<String> = lines.iter().filter(|l| !l.starts_with("$ ")).cloned().collect();
            let missing = not_in_order(&shown, &console_output(&commands));
            assert!(
                missing.is_empty(),
                "{doc}: `{}` does not print these lines (in this order):\n{}",
                commands.join("; "),
                missing.join("\n")
            );
            checked += 1;
        }
    }
    assert!(checked >= 1, "no console block read");
}

#[test]
fn a_shown_line_the_command_does_not_print_is_caught() {
    let real = "a 1\nb 2\nc 3\n";
    let shown = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    assert!(not_in_order(&shown(&["a 1", "…", "c 3"]), real).is_empty());
    assert_eq!(not_in_order(&shown(&["a 1", "b 5"]), real), ["b 5"]);
    assert_eq!(not_in_order(&shown(&["c 3", "a 1"]), real), ["a 1"], "out of order");
    let md = "x\n```console\n$ crosswalk config show\nmemory.k 3\n```\n```sh\nrun\n```\n";
    assert_eq!(
        fenced_blocks(md),
        [("console".to_string(), shown(&["$ crosswalk config show", "memory.k 3"])), ("sh".to_string(), shown(&["run"]))]
    );
}

/// The screens the screen tests draw: each snapshot's rows.
fn screen_snapshots() -> Vec<(String, Vec<String>)> {
    let dir = Path::new(support::bin::ROOT).join("tests/it/snapshots");
    let mut out = Vec::new();
    for e in std::fs::read_dir(&dir).unwrap() {
        let p = e.unwrap().path();
        let name = p.file_name().unwrap().to_string_lossy().to_string();
        if !name.starts_with("it__screens__") {
            continue;
        }
        let text = std::fs::read_to_string(&p).unwrap();
        let body = text.splitn(3, "---\n").nth(2).unwrap_or("");
        let rows = body.lines().filter_map(|l| serde_json::from_str::<String>(l).ok()).collect();
        out.push((name, rows));
    }
    out
}

#[test]
fn every_screen_the_docs_show_is_a_screen_test_s_snapshot() {
    let snapshots = screen_snapshots();
    assert!(snapshots.len() >= 10, "screen snapshots read: {}", snapshots.len());
    let mut checked = 0;
    for (doc, text) in markdown_docs() {
        for (_, lines) in fenced_blocks(&text).into_iter().filter(|(_, l)| l.first().is_some_and(|f| f.starts_with('┌'))) {
            assert!(
                snapshots.iter().any(|(_, rows)| *rows == lines),
                "{doc}: a screen beginning {:?} is none of the screen tests' snapshots (tests/it/snapshots/it__screens__*.snap); paste one",
                lines.get(1)
            );
            checked += 1;
        }
    }
    assert!(checked >= 2, "screens read in the docs: {checked}");
}

/// The command as it runs in the test: fewer seeds and steps, a small target.
fn shortened(c: &[String]) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    let mut it = c.iter().peekable();
    while let Some(w) = it.next() {
        out.push(w.clone());
        let short = match w.as_str() {
            "--seeds" => Some("1".to_string()),
            // A bank build needs a few seeds to reach its (shortened) target.
            "--seed-range" => {
                let extra = if c.iter().any(|w| w == "--target") { 4 } else { 0 };
                it.peek().and_then(|r| r.split('-').next()?.parse::<u64>().ok()).map(|a| format!("{a}-{}", a + extra))
            }
            "--target" => Some("3".to_string()),
            _ => None,
        };
        if let Some(s) = short {
            it.next();
            out.push(s);
        }
    }
    match out.first().map(String::as_str) {
        Some("bench") if out.get(1).map(String::as_str) == Some("memory") => out.extend(["--large".into(), "2000".into()]),
        Some("bench") => out.extend(["--steps".into(), "300".into(), "--rounds".into(), "1".into()]),
        Some("batch") if !out.iter().any(|w| w.starts_with("--seed")) => out.extend(["--seeds".into(), "1".into()]),
        _ => {}
    }
    out
}

/// Commands that need a model server, a terminal, sumo-gui, a cluster's other shards or a
/// grid of hundreds of episodes: parsed only here.
fn runs_elsewhere(c: &[String]) -> bool {
    let joined = c.join(" ");
    ["llm", "curate", "audit", "--gui", "--shard", "merge", "gate", "--results"]
        .iter()
        .any(|w| c.iter().any(|x| x == w) || joined.contains(&format!(" {w}")))
}

mod needs_sumo {
    use super::*;

    #[test]
    #[ignore = "needs SUMO; scripts/test runs it"]
    fn the_documented_commands_run() {
        let dir = support::bin::scratch();
        std::fs::copy(Path::new(support::bin::ROOT).join("scenarios/kerb-dart.toml"), dir.path().join("my-scenario.toml")).unwrap();
        // The shipped banks, as the documented paths name them from the repository.
        std::os::unix::fs::symlink(Path::new(support::bin::ROOT).join("memory_store"), dir.path().join("memory_store")).unwrap();
        // The networks the tests ship, as the documented paths name them.
        std::os::unix::fs::symlink(Path::new(support::bin::ROOT).join("tests"), dir.path().join("tests")).unwrap();
        // The Euro NCAP suite, as the docs name a clone of it, when it is beside the
        // repository; without it its commands are skipped, saying so.
        let suite = Path::new(support::bin::ROOT).join("../shared/ncap");
        let have_suite = suite.join("OpenSCENARIO").is_dir();
        if have_suite {
            std::os::unix::fs::symlink(&suite, dir.path().join("OSC-NCAP-scenarios")).unwrap();
        }
        let mut ran = 0;
        for (doc, c) in all_documented().iter().filter(|(_, c)| !runs_elsewhere(c)) {
            if !have_suite && c.iter().any(|w| w.contains("OSC-NCAP-scenarios")) {
                eprintln!("skipped: {doc}: crosswalk {} (no Euro NCAP suite at {})", c.join(" "), suite.display());
                continue;
            }
            let mut args = shortened(c);
            if args.iter().any(|w| w.contains("sessions/FILE.jsonl")) {
                // The session the documented run before it wrote.
                let session = std::fs::read_dir(dir.path().join("sessions")).unwrap().flatten().map(|e| e.path()).max().unwrap();
                args = args.iter().map(|w| w.replace("sessions/FILE.jsonl", &session.display().to_string())).collect();
            }
            let o = support::bin::run_in(dir.path(), &args.iter().map(String::as_str).collect::<Vec<_>>());
            let (out, err) = support::bin::text(&o);
            assert!(o.status.success(), "{doc}: crosswalk {}:\n{out}\n{err}", args.join(" "));
            ran += 1;
        }
        assert!(ran >= 10, "ran {ran} commands");
    }
}

/// The rows of docs/architecture.md's "Where is it" table: (what, file, item).
fn where_is_it(markdown: &str) -> Vec<(String, String, String)> {
    let section = markdown.split("### Where is it").nth(1).unwrap_or("");
    let cell = |c: &str| c.trim().trim_matches('`').to_string();
    section
        .lines()
        .skip_while(|l| !l.starts_with('|'))
        .take_while(|l| l.starts_with('|'))
        .skip(2)
        .filter_map(|l| {
            let cells: Vec<&str> = l.trim().trim_matches('|').split('|').collect();
            (cells.len() == 3).then(|| (cell(cells[0]), cell(cells[1]), cell(cells[2])))
        })
        .collect()
}

#[test]
fn every_file_and_item_the_architecture_map_names_is_there() {
    let root = Path::new(support::bin::ROOT);
    let rows = where_is_it(&std::fs::read_to_string(root.join("docs/architecture.md")).unwrap());
    assert!(rows.len() >= 10, "rows read from the table: {rows:?}");
    let mut wrong = Vec::new();
    for (what, file, item) in &rows {
        match std::fs::read_to_string(root.join(file)) {
            Err(_) => wrong.push(format!("{what}: {file} does not exist")),
            Ok(code) if !code.contains(item.as_str()) => wrong.push(format!("{what}: {file} has no `{item}`")),
            Ok(_) => {}
        }
    }
    assert!(wrong.is_empty(), "docs/architecture.md, \"Where is it\":\n{}", wrong.join("\n"));
    // The table is read as the test reads it: a row naming a missing file is caught.
    let broken = "### Where is it\n\n| what | file | item |\n|---|---|---|\n| x | `crates/nowhere.rs` | `f` |\n";
    assert_eq!(where_is_it(broken), [("x".to_string(), "crates/nowhere.rs".to_string(), "f".to_string())]);
}
