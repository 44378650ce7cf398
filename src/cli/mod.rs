//! The subcommands, one file each: its arguments (`#[derive(Args)]`) and one `exec`.
//! What they share — global and policy arguments, set-up, progress style, shard folders —
//! is in `common`.

mod audit;
mod bank;
mod bank_build;
mod bank_curve;
mod batch;
mod bench;
mod common;
mod completions;
mod config;
mod curate;
mod experiments;
mod gate;
mod merge;
mod progress;
mod run;
mod scenarios;
mod train;

use clap::{Parser, Subcommand};
use crosswalk_base::error::Result;

#[derive(Parser)]
#[command(
    name = "crosswalk",
    version = crosswalk_runs::shard::BUILD,
    about = "An LLM drives a car in SUMO past pedestrians: curate memory banks, run episodes, batches and benchmarks",
    after_help = "The set-up options may come before the subcommand (`crosswalk --data-dir X scenarios`) or after it; \
each subcommand offers those it uses.

Examples:
  crosswalk curate --target 20 --seed-range 5001-5100
  crosswalk run --scenario occluded-child --policy llm --llm local
  crosswalk batch --scenario single-crossing,turn-back --seeds 20 --policy expert,knn --memory memory_store/scenes.jsonl -j 2
  crosswalk gate --seeds 50

Exit status: 0 done; 1 something failed (SUMO, a model server, an errored episode, a failing gate); \
2 bad input (a flag, a file, a spec)."
)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
    /// The set-up options, given before the subcommand.
    #[command(flatten)]
    env: common::SimEnv,
}

#[derive(Subcommand)]
enum Command {
    /// Run episodes on SUMO, one per seed; prints a summary and writes a session JSONL each.
    Run(run::RunArgs),
    /// Run scenarios × policies × seeds; writes results.json, episodes.csv, summary.md.
    Batch(batch::BatchArgs),
    /// Combine the shards of a grid into the files one unsharded run writes
    /// (results.json, episodes.csv, summary.md, rows.jsonl, sessions/, cache/).
    Merge(merge::MergeArgs),
    /// Memory banks: new, import, export, stats, list, show, rm, undo, build.
    Bank(bank::BankArgs),
    /// The curation screen: run episodes on SUMO, pause at decision steps, and accept,
    /// edit or label them into a memory bank.
    Curate(curate::CurateArgs),
    /// The curation screen over a recorded session, no SUMO needed.
    Audit(audit::AuditArgs),
    /// Train a reinforcement-learning baseline on real SUMO; weights as safetensors
    /// (with FILE.json beside them), usable as --policy dqn:FILE (dueling:, rpf:).
    Train(train::TrainArgs),
    /// Regenerate the reference table (Exp 1–4): available models × memory off/on ×
    /// baselines, with the paper's values beside ours, a latency table and SVG plots.
    Experiments(experiments::ExperimentsArgs),
    /// The benchmark gate: a family of ego-only drivers (they never look at a pedestrian)
    /// beside the expert; writes gate.md and exits 1 when one of them passes a scenario.
    Gate(gate::GateArgs),
    /// List the scenario catalogue.
    Scenarios(scenarios::ScenariosArgs),
    /// Print SUMO steps/s and µs per decision for the non-LLM work (`bench`), or the
    /// model server's latency and decisions/s with pipelining and concurrency (`bench llm`).
    Bench(bench::BenchArgs),
    /// The effective configuration: every key, its value and where it came from (default,
    /// file or flag).
    Config(config::ConfigArgs),
    /// A shell completion script on stdout (`crosswalk completions bash > …`).
    Completions(completions::CompletionsArgs),
    /// The manual page (roff) on stdout, or every page into a folder.
    Man(completions::ManArgs),
}

/// Parse the command line and run it.
pub fn run() -> Result<()> {
    use clap::{CommandFactory, FromArgMatches};
    let matches = Cli::command().get_matches();
    let cli = Cli::from_arg_matches(&matches).unwrap_or_else(|e| e.exit());
    cli.refuse_unused_setup(&matches)?;
    cli.exec()
}

impl Cli {
    /// A set-up option given before a subcommand that does not use it (`crosswalk
    /// --sumo-port 9 scenarios`) would be dropped without a word: refuse it.
    fn refuse_unused_setup(&self, matches: &clap::ArgMatches) -> Result<()> {
        use clap::CommandFactory;
        let mut root = Cli::command();
        root.build();
        let (mut command, mut m, mut path) = (&root, matches, vec![]);
        while let Some((name, sub)) = m.subcommand() {
            let Some(c) = command.find_subcommand(name) else { break };
            (command, m) = (c, sub);
            path.push(name);
        }
        let offered: Vec<&str> = command.get_arguments().filter_map(|a| a.get_long()).collect();
        let files = &self.env.files;
        let given = [
            ("config", files.config.config.is_some()),
            ("data-dir", files.data.data_dir.is_some()),
            ("sumo-port", self.env.sumo.sumo_port.is_some()),
            ("sim", self.env.sumo.sim.is_some()),
        ];
        match given.iter().find(|(flag, given)| *given && !offered.contains(flag)) {
            Some((flag, _)) => Err(crosswalk_base::error::Error::bad_input(format!(
                "--{flag}: `crosswalk {}` does not use it (see `crosswalk {} --help`)",
                path.join(" "),
                path.join(" ")
            ))),
            None => Ok(()),
        }
    }

    pub fn exec(&self) -> Result<()> {
        let env = &self.env;
        match &self.command {
            Command::Run(a) => run::exec(a, &env.with(&a.env)),
            Command::Batch(a) => batch::exec(a, &env.with(&a.env)),
            Command::Merge(a) => merge::exec(a),
            Command::Bank(a) => bank::exec(a, &env.with(&())),
            Command::Curate(a) => curate::exec(a, &env.with(&a.env)),
            Command::Audit(a) => audit::exec(a, &env.with(&a.env)),
            Command::Train(a) => train::exec(a, &env.with(&a.env)),
            Command::Experiments(a) => experiments::exec(a, &env.with(&a.env)),
            Command::Gate(a) => gate::exec(a, &env.with(&a.env)),
            Command::Scenarios(a) => scenarios::exec(a, &env.with(&a.env)),
            Command::Bench(a) => bench::exec(a, &env.with(&a.env)),
            Command::Config(a) => config::exec(a, env),
            Command::Completions(a) => completions::completions(a),
            Command::Man(a) => completions::man(a),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::{Cli, Command};
    use clap::{CommandFactory, FromArgMatches, Parser};

    /// Every command below the root, with its path (`bank build`).
    fn commands() -> Vec<(String, clap::Command)> {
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

    fn longs(c: &clap::Command) -> Vec<String> {
        c.get_arguments().filter_map(|a| a.get_long().map(String::from)).collect()
    }

    #[test]
    fn the_definition_is_consistent() {
        Cli::command().debug_assert();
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
            Cli::from_arg_matches(&m).unwrap().refuse_unused_setup(&m).map_err(|e| e.to_string())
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
        let cli =
            Cli::try_parse_from(["crosswalk", "--config", "a.toml", "--sumo-port", "7", "run", "--config", "b.toml", "--data-dir", "d"])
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
}
