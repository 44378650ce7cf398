//! Options that do something, where they are given, under their headings, with examples.

use super::{commands, longs};
use crate::cli::{Cli, Command};
use clap::{CommandFactory, FromArgMatches, Parser};

/// A command offers only the set-up options it uses; all of them work before the
/// subcommand.
#[test]
fn options_that_do_nothing_are_not_offered() {
    let all = commands();
    let has = |p: &str, flag: &str| all.iter().find(|(q, _)| q == p).is_some_and(|(_, c)| longs(c).iter().any(|x| x == flag));
    for (p, flag) in [
        ("bank show", "sumo-port"),
        ("scenarios", "sumo-port"),
        ("audit", "sumo-port"),
        ("audit", "pipeline"),
        ("merge", "data-dir"),
        ("curate", "pipeline"),
        ("bench", "pipeline"),
    ] {
        assert!(!has(p, flag), "{p} offers --{flag}, which it does not use");
    }
    for (p, flag) in
        [("run", "sumo-port"), ("bank build", "sumo-port"), ("bank show", "config"), ("audit", "data-dir"), ("curate", "max-decisions")]
    {
        assert!(has(p, flag), "{p} lacks --{flag}");
    }
    for args in [&["crosswalk", "--data-dir", "d", "scenarios"][..], &["crosswalk", "--sumo-port", "9", "--config", "c", "batch"]] {
        assert!(Cli::try_parse_from(args).is_ok(), "{args:?}");
    }
    assert!(Cli::try_parse_from(["crosswalk", "bank", "show", "x", "--bank", "b", "--sumo-port", "9"]).is_err());
    // Before a subcommand that does not use them, they are refused, not dropped.
    let refused = |args: &[&str]| {
        let m = Cli::command().try_get_matches_from(args).unwrap();
        crate::cli::unused::refuse_unused_setup(&Cli::from_arg_matches(&m).unwrap(), &m).map_err(|e| e.to_string())
    };
    let e = refused(&["crosswalk", "--sumo-port", "9", "scenarios"]).unwrap_err();
    assert!(e.contains("--sumo-port") && e.contains("crosswalk scenarios"), "{e}");
    assert!(refused(&["crosswalk", "--config", "c.toml", "merge", "d", "--out-dir", "m"]).is_err());
    assert!(refused(&["crosswalk", "--data-dir", "d", "bank", "list", "--bank", "b"]).is_err());
    assert!(refused(&[
        "crosswalk",
        "--data-dir",
        "d",
        "--sumo-port",
        "9",
        "bank",
        "build",
        "--scenario",
        "x",
        "--target",
        "1",
        "--seeds",
        "2",
        "-o",
        "f"
    ])
    .is_ok());
    assert!(refused(&["crosswalk", "--config", "c.toml", "bank", "list", "--bank", "b"]).is_ok());
    assert!(refused(&["crosswalk", "--data-dir", "d", "config", "show"]).is_ok());
}

/// The options after the subcommand win over those before it; each reaches the set-up.
#[test]
fn options_after_the_subcommand_win() {
    let cli = Cli::try_parse_from(["crosswalk", "--config", "a.toml", "--sumo-port", "7", "run", "--config", "b.toml", "--data-dir", "d"])
        .unwrap();
    let Command::Run(a) = &cli.command else { panic!("not run") };
    let c = cli.env.with(&a.env);
    assert_eq!(
        (c.config.as_deref(), c.data_dir.as_deref(), c.sumo_port),
        (Some(std::path::Path::new("b.toml")), Some(std::path::Path::new("d")), Some(7))
    );
    let cli = Cli::try_parse_from(["crosswalk", "--config", "a.toml", "bank", "list", "--bank", "b"]).unwrap();
    let Command::Bank(_) = &cli.command else { panic!("not bank") };
    assert_eq!(cli.env.with(&()).config.as_deref(), Some(std::path::Path::new("a.toml")));
}

/// A command's own options are not listed under a shared group's heading.
#[test]
fn headings_hold_their_own_options() {
    let groups: [(&str, &[&str]); 3] = [
        ("Seeds", &["seed", "seeds", "seed_range"]),
        ("Set-up", &["config", "data_dir", "sumo_port", "sim"]),
        ("Model", &["llm", "no_cache", "prompt_cache", "no_prompt_cache", "prompt_layout", "memory", "max_decisions", "pipeline"]),
    ];
    for (path, c) in commands() {
        for a in c.get_arguments() {
            for (heading, ids) in groups {
                let id = a.get_id().as_str();
                assert!(a.get_help_heading() != Some(heading) || ids.contains(&id), "{path}: --{id} is listed under {heading}");
            }
        }
    }
}

/// Every subcommand a user starts from has examples in its help.
#[test]
fn help_has_examples() {
    for (path, c) in commands() {
        if matches!(
            path.as_str(),
            "bank new"
                | "bank import"
                | "bank export"
                | "bank stats"
                | "bank list"
                | "bank show"
                | "bank rm"
                | "bank undo"
                | "bank synth"
                | "bank build"
                | "scenarios"
                | "completions"
                | "man"
                | "config"
                | "bench"
        ) {
            continue;
        }
        let after = c.get_after_help().map(|h| h.to_string()).unwrap_or_default();
        assert!(after.contains("Examples:\n  crosswalk "), "{path} has no examples");
    }
}
