//! `crosswalk bank …`: create, import, export, inspect and build memory banks.

use super::bank_build::BuildArgs;
use super::common::Common;
use clap::{Args, Subcommand};
use crosswalk::error::{Error, Result};
use crosswalk::ops::bank::{self, ListOptions, SortBy, SynthOptions};
use std::path::PathBuf;

#[derive(Args)]
pub struct BankArgs {
    #[command(subcommand)]
    command: BankCommand,
}

#[derive(Subcommand)]
enum BankCommand {
    /// Create an empty bank (a sled directory): `bank new DIR` or `bank new --bank DIR`.
    New {
        #[arg(required_unless_present = "bank", conflicts_with = "bank")]
        dir: Option<PathBuf>,
        #[arg(long)]
        bank: Option<PathBuf>,
        /// Bank id (default: the directory name).
        #[arg(long)]
        id: Option<String>,
    },
    /// Import a JSONL bank file: every line is checked first, then all entries are stored
    /// at once or none (the bank is created if missing).
    Import {
        file: PathBuf,
        /// The bank (a folder).
        #[arg(long)]
        bank: PathBuf,
    },
    /// Write the bank as JSONL (to stdout without --out).
    Export {
        /// The bank (a folder).
        #[arg(long)]
        bank: PathBuf,
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Entries by label, action and scenario; with --results, how often each entry was
    /// retrieved in a batch and in how many failed or near-miss episodes, flagging those
    /// retrieved mostly in failures.
    Stats {
        /// The bank (a folder).
        #[arg(long)]
        bank: PathBuf,
        /// The figures as one JSON object.
        #[arg(long)]
        json: bool,
        /// A batch's results folder (its sessions' recorded neighbours).
        #[arg(long, value_name = "DIR")]
        results: Option<PathBuf>,
    },
    /// One line per entry.
    List {
        /// The bank (a folder).
        #[arg(long)]
        bank: PathBuf,
        /// Include removed entries.
        #[arg(long)]
        all: bool,
        /// Order: id (default), or failures (most failed or near-miss episodes retrieved
        /// in first; needs --results).
        #[arg(long, value_enum, default_value_t = SortBy::Id)]
        sort: SortBy,
        /// A batch's results folder, for --sort failures.
        #[arg(long, value_name = "DIR")]
        results: Option<PathBuf>,
        /// One JSON object per entry, a line each.
        #[arg(long)]
        json: bool,
    },
    /// One entry in full, with its revisions.
    Show {
        id: String,
        /// The bank (a folder).
        #[arg(long)]
        bank: PathBuf,
    },
    /// Remove an entry (a tombstone revision; `bank undo` brings it back).
    Rm {
        id: String,
        /// The bank (a folder).
        #[arg(long)]
        bank: PathBuf,
    },
    /// Step an entry back one revision.
    Undo {
        id: String,
        /// The bank (a folder).
        #[arg(long)]
        bank: PathBuf,
    },
    /// Build a bank from a teacher's successful decisions on real SUMO.
    Build(BuildArgs),
    /// Insert synthetic entries (benchmarks, durability tests); with --ack, print each id
    /// once it is durable.
    #[command(hide = true)]
    Synth {
        /// The bank (a folder).
        #[arg(long)]
        bank: PathBuf,
        #[arg(long)]
        count: usize,
        #[arg(long)]
        ack: bool,
        /// One flush at the end instead of one per entry.
        #[arg(long)]
        bulk: bool,
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
}

pub fn exec(a: &BankArgs, common: &Common) -> Result<()> {
    let setup = common.setup()?;
    let cfg = &setup.config.memory;
    let out = &mut std::io::stdout().lock();
    match &a.command {
        BankCommand::New { dir, bank, id } => {
            let dir = dir.as_ref().or(bank.as_ref()).ok_or_else(|| Error::bad_input("give the bank's folder: bank new DIR"))?;
            bank::create(dir, id.as_deref(), cfg, out)
        }
        BankCommand::Import { file, bank } => bank::import(file, bank, cfg, out),
        BankCommand::Export { bank, out: file } => bank::export(bank, file.as_deref(), cfg, out),
        BankCommand::Stats { bank, json, results } => bank::stats(bank, *json, results.as_deref(), cfg, out),
        BankCommand::List { bank, all, sort, results, json } => {
            bank::list(bank, &ListOptions { all: *all, sort: *sort, results: results.as_deref(), json: *json }, cfg, out)
        }
        BankCommand::Show { id, bank } => bank::show(bank, id, cfg, out),
        BankCommand::Rm { id, bank } => bank::remove(bank, id, cfg, out),
        BankCommand::Undo { id, bank } => bank::undo(bank, id, cfg, out),
        BankCommand::Build(b) => super::bank_build::exec(b, setup),
        BankCommand::Synth { bank, count, ack, bulk, seed } => {
            bank::synth(bank, &SynthOptions { count: *count, ack: *ack, bulk: *bulk, seed: *seed }, cfg, out)
        }
    }
}
