//! The command line's definition: consistent, every flag described, one vocabulary;
//! options in the right places and help with examples (options.rs).

mod options;

use super::Cli;
use clap::{CommandFactory, Parser};

/// Every command below the root, with its path (`bank build`).
pub(super) fn commands() -> Vec<(String, clap::Command)> {
    fn walk(path: &str, c: &clap::Command, out: &mut Vec<(String, clap::Command)>) {
        for s in c.get_subcommands().filter(|s| s.get_name() != "help") {
            let p = format!("{path} {}", s.get_name()).trim().to_string();
            out.push((p.clone(), s.clone()));
            walk(&p, s, out);
        }
    }
    let mut out = vec![];
    let mut root = Cli::command();
    root.build();
    walk("", &root, &mut out);
    out
}

pub(super) fn longs(c: &clap::Command) -> Vec<String> {
    c.get_arguments().filter_map(|a| a.get_long().map(String::from)).collect()
}

#[test]
fn the_definition_is_consistent() {
    Cli::command().debug_assert();
}

/// Every command says what it does, and no two the same (a doc comment on the wrong type
/// gave `bank stats` the text of `bank check`, and `bank check` none).
#[test]
fn every_command_is_described_once() {
    let mut seen: Vec<(String, String)> = vec![];
    for (path, c) in commands().into_iter().filter(|(_, c)| !c.is_hide_set()) {
        let about = c.get_about().map(|h| h.to_string()).unwrap_or_default();
        assert!(!about.trim().is_empty(), "`crosswalk {path}` has no description");
        if let Some((other, _)) = seen.iter().find(|(_, a)| *a == about) {
            panic!("`crosswalk {path}` and `crosswalk {other}` have the same description: {about}");
        }
        seen.push((path, about));
    }
}

/// Every flag says what it does, and a default shows one way: `[default: …]`.
#[test]
fn every_flag_is_described_and_defaults_read_one_way() {
    let root = ("crosswalk".to_string(), Cli::command());
    for (path, c) in std::iter::once(root).chain(commands()) {
        for a in c.get_arguments().filter(|a| !matches!(a.get_id().as_str(), "help" | "version")) {
            let help = a.get_help().map(|h| h.to_string()).unwrap_or_default();
            assert!(!help.trim().is_empty(), "{path}: {} has no description", a.get_id());
            let lower = help.to_lowercase();
            let loose = lower.match_indices("default").any(|(i, _)| !(lower[..i].ends_with('[') && lower[i..].starts_with("default:")));
            assert!(!loose, "{path} {}: say the default as [default: …]: {help}", a.get_id());
        }
    }
}

/// The commands that run episodes take the same seed flags; folders are --out-dir and
/// files -o/--output, with the old --out as a hidden alias; -j is concurrency.
#[test]
fn one_vocabulary_for_seeds_outputs_and_concurrency() {
    let all = commands();
    let find = |p: &str| all.iter().find(|(q, _)| q == p).map(|(_, c)| c.clone()).unwrap_or_else(|| panic!("no command {p}"));
    for p in ["run", "batch", "curate", "bank build", "experiments", "gate"] {
        let l = longs(&find(p));
        for flag in ["seed", "seeds", "seed-range"] {
            assert!(l.iter().any(|x| x == flag), "{p} lacks --{flag}");
        }
    }
    for (path, c) in &all {
        let l = longs(c);
        assert!(!l.iter().any(|x| x == "out" || x == "sessions"), "{path} still offers --out or --sessions");
    }
    for p in ["batch", "gate", "experiments"] {
        let c = find(p);
        let j = c.get_arguments().find(|a| a.get_short() == Some('j')).unwrap_or_else(|| panic!("{p} has no -j"));
        assert_eq!(j.get_long(), Some("concurrency"));
    }
    for p in ["bank export", "bank build", "train"] {
        let c = find(p);
        let o = c.get_arguments().find(|a| a.get_short() == Some('o')).unwrap_or_else(|| panic!("{p} has no -o"));
        assert_eq!(o.get_long(), Some("output"));
    }
    // The old spellings still parse.
    for old in [
        &["crosswalk", "batch", "--out", "r", "--jobs", "2"][..],
        &["crosswalk", "run", "--sessions", "s"],
        &["crosswalk", "bank", "export", "--bank", "b", "--out", "f.jsonl"],
        &["crosswalk", "merge", "d", "--out", "m"],
        &["crosswalk", "train", "--algo", "dqn", "--out", "w"],
        &["crosswalk", "gate", "--out", "g"],
        &["crosswalk", "experiments", "--out", "x"],
        &["crosswalk", "curate", "--sessions", "s"],
        &["crosswalk", "audit", "s.jsonl", "--sessions", "s"],
        &["crosswalk", "bank", "build", "--scenario", "x", "--target", "1", "--seeds", "2", "--out", "f"],
    ] {
        assert!(Cli::try_parse_from(old).is_ok(), "{old:?}");
    }
}
