//! The subcommands, one file each: its arguments (`#[derive(Args)]`) and one `exec`.
//! What they share — global and policy arguments, set-up, progress style, shard folders —
//! is in `common`.

mod audit;
mod bank;
mod bank_build;
mod batch;
mod bench;
mod common;
mod curate;
mod experiments;
mod gate;
mod merge;
mod progress;
mod run;
mod scenarios;
mod train;

use clap::{Parser, Subcommand};
use crosswalk::error::Result;

#[derive(Parser)]
#[command(name = "crosswalk", version = crosswalk::shard::BUILD, about = "An LLM drives a car in SUMO past pedestrians: run episodes, batches and benchmarks")]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
    /// The options every command takes, before or after its name.
    #[command(flatten)]
    common: common::Common,
}

#[derive(Subcommand)]
enum Command {
    /// Run one episode on SUMO; prints a summary and writes the session JSONL.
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
}

impl Cli {
    pub fn exec(&self) -> Result<()> {
        match &self.command {
            Command::Run(a) => run::exec(a, &self.common),
            Command::Batch(a) => batch::exec(a, &self.common),
            Command::Merge(a) => merge::exec(a, &self.common),
            Command::Bank(a) => bank::exec(a, &self.common),
            Command::Curate(a) => curate::exec(a, &self.common),
            Command::Audit(a) => audit::exec(a, &self.common),
            Command::Train(a) => train::exec(a, &self.common),
            Command::Experiments(a) => experiments::exec(a, &self.common),
            Command::Gate(a) => gate::exec(a, &self.common),
            Command::Scenarios(a) => scenarios::exec(a, &self.common),
            Command::Bench(a) => bench::exec(a, &self.common),
        }
    }
}
