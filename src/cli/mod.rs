//! The subcommands, one file each: its arguments (`#[derive(Args)]`) and one `exec`.
//! What they share — global and policy arguments, set-up, progress style, shard folders —
//! is in `common`.

mod audit;
mod bank;
mod bank_build;
mod bank_curve;
mod bank_inspect;
mod batch;
mod bench;
mod bench_sim;
mod common;
mod completions;
mod config;
mod curate;
mod experiments;
mod gate;
mod merge;
mod model;
mod ncap;
mod progress;
mod run;
mod scenarios;
mod seeds;
mod train;
mod unused;

use clap::{Parser, Subcommand};
use crosswalk_base::error::Result;

#[derive(Parser)]
#[command(
    name = "crosswalk",
    version = crosswalk_batch::version::BUILD,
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
    /// List the scenario catalogue; check a scenario file (`check`); generate scenarios from
    /// a network's crossings on a route (`generate`).
    Scenarios(scenarios::ScenariosArgs),
    /// The Euro NCAP suite's test cases, read from OpenSCENARIO (`--list`).
    Ncap(ncap::NcapArgs),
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
    unused::refuse_unused_setup(&cli, &matches)?;
    cli.exec()
}

impl Cli {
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
            Command::Ncap(a) => ncap::exec(a, &env.with(&a.env)),
            Command::Bench(a) => bench::exec(a, &env.with(&a.env)),
            Command::Config(a) => config::exec(a, env),
            Command::Completions(a) => completions::completions(a),
            Command::Man(a) => completions::man(a),
        }
    }
}

#[cfg(test)]
mod tests;
