//! `crosswalk bank …`: create, import, export, inspect and build memory banks.

use super::bank_build::BuildArgs;
use super::bank_curve::CurveArgs;
use super::bank_inspect::{CheckArgs, CondenseArgs, ListArgs, StatsArgs, SynthArgs};
use super::common::{Common, Env};
use clap::{Args, Subcommand};
use crosswalk_base::error::{Error, Result};
use crosswalk_memory::MemoryConfig;
use crosswalk_ops::bank;
use std::path::PathBuf;

#[derive(Args)]
#[command(after_help = "Examples:
  crosswalk bank new banks/mine
  crosswalk bank import memory_store/scenes.jsonl --bank banks/mine
  crosswalk bank list --bank banks/mine | head
  crosswalk bank build --scenario all --target 60 --seed-range 1001-1400 -o banks/scenes.jsonl
  crosswalk bank check --bank memory_store/curated.jsonl
  crosswalk bank condense --bank memory_store/scenes.jsonl -o banks/condensed.jsonl
  crosswalk bank curve --bank memory_store/scenes.jsonl --sizes 100,400 --draws 3 -j 2")]
pub struct BankArgs {
    #[command(subcommand)]
    command: BankCommand,
    /// TOML file over the built-in parameters (the bank commands read [memory]: the
    /// scene key's weights; `bank build` reads them all).
    #[arg(long, global = true, value_name = "FILE", help_heading = "Set-up")]
    config: Option<PathBuf>,
}

#[derive(Subcommand)]
enum BankCommand {
    /// Create an empty bank (a sled directory): `bank new DIR` or `bank new --bank DIR`.
    New {
        /// The folder to create.
        #[arg(required_unless_present = "bank", conflicts_with = "bank")]
        dir: Option<PathBuf>,
        /// The folder to create (the same as DIR).
        #[arg(long, value_name = "DIR")]
        bank: Option<PathBuf>,
        /// Bank id [default: the folder's name].
        #[arg(long)]
        id: Option<String>,
    },
    /// Import a JSONL bank file: every line is checked first, then all entries are stored
    /// at once or none (the bank is created if missing).
    Import {
        /// A bank file: one JSON entry a line, after a header line (memory_store/*.jsonl).
        file: PathBuf,
        /// The bank (a folder).
        #[arg(long)]
        bank: PathBuf,
    },
    /// Write the bank as JSONL (to stdout without -o).
    Export {
        /// The bank (a folder, or a JSONL bank file to filter).
        #[arg(long)]
        bank: PathBuf,
        /// The file to write [default: stdout].
        #[arg(long, short = 'o', value_name = "FILE", alias = "out")]
        output: Option<PathBuf>,
        /// Leave out the entries recorded on these scenarios (comma-separated names): a
        /// leave-one-scenario-out bank, to drive a scenario its bank never saw.
        #[arg(long, value_delimiter = ',', value_name = "SCENARIO")]
        without_scenario: Vec<String>,
    },
    Stats(StatsArgs),
    List(ListArgs),
    /// One entry in full, with its revisions (indented JSON).
    Show {
        /// The entry's id (as `bank list` shows it).
        id: String,
        /// The bank: a folder or a JSONL file.
        #[arg(long)]
        bank: PathBuf,
        /// The entry as one JSON line.
        #[arg(long)]
        json: bool,
    },
    /// Remove an entry (a tombstone revision; `bank undo` brings it back).
    Rm {
        /// The entry's id.
        id: String,
        /// The bank (a folder).
        #[arg(long)]
        bank: PathBuf,
    },
    /// Step an entry back one revision.
    Undo {
        /// The entry's id.
        id: String,
        /// The bank (a folder).
        #[arg(long)]
        bank: PathBuf,
    },
    /// Build a bank from a teacher's successful decisions on real SUMO.
    Build(Box<BuildArgs>),
    Check(CheckArgs),
    Condense(CondenseArgs),
    /// Success against bank size: random subsets of a bank (and whole banks beside them)
    /// driven by knn over the same scenarios and seeds; a table, a CSV and an SVG plot.
    Curve(Box<CurveArgs>),
    #[command(hide = true)]
    Synth(SynthArgs),
}

pub fn exec(a: &BankArgs, common: &Common) -> Result<()> {
    let mut common = Common { config: a.config.clone().or(common.config.clone()), ..common.clone() };
    // The bank verbs read only the [memory] parameters; build runs SUMO with them all.
    let memory = || -> Result<MemoryConfig> { Ok(common.setup()?.config.memory) };
    let out = &mut std::io::stdout().lock();
    match &a.command {
        BankCommand::New { dir, bank, id } => {
            let dir = dir.as_ref().or(bank.as_ref()).ok_or_else(|| Error::bad_input("give the bank's folder: bank new DIR"))?;
            bank::create(dir, id.as_deref(), &memory()?, out)
        }
        BankCommand::Import { file, bank } => bank::import(file, bank, &memory()?, out),
        BankCommand::Export { bank, output, without_scenario } => bank::export(bank, output.as_deref(), without_scenario, &memory()?, out),
        BankCommand::Stats(s) => super::bank_inspect::stats(s, &memory()?, out),
        BankCommand::List(l) => super::bank_inspect::list(l, &memory()?, out),
        BankCommand::Show { id, bank, json } => bank::show(bank, id, *json, &memory()?, out),
        BankCommand::Rm { id, bank } => bank::remove(bank, id, &memory()?, out),
        BankCommand::Undo { id, bank } => bank::undo(bank, id, &memory()?, out),
        BankCommand::Build(b) => {
            b.over(&mut common);
            super::bank_build::exec(b, &common)
        }
        BankCommand::Check(c) => super::bank_inspect::check(c, &common, out),
        BankCommand::Condense(c) => super::bank_inspect::condense(c, &common, out),
        BankCommand::Curve(c) => {
            c.over(&mut common);
            super::bank_curve::exec(c, &common)
        }
        BankCommand::Synth(s) => super::bank_inspect::synth(s, &memory()?, out),
    }
}
