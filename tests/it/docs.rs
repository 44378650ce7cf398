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
        let mut ran = 0;
        for (doc, c) in all_documented().iter().filter(|(_, c)| !runs_elsewhere(c)) {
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
