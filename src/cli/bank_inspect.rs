//! The bank verbs that read a bank and report: `bank stats`, `bank list`, `bank check`,
//! `bank condense`; and the hidden `bank synth` (synthetic entries for the benchmarks).

use super::common::Common;
use clap::Args;
use crosswalk_base::error::Result;
use crosswalk_memory::MemoryConfig;
use crosswalk_ops::bank::{self, CheckOptions, ListOptions, SortBy, SynthOptions};
use std::io::Write;
use std::path::PathBuf;

/// Entries by label, action and scenario; with --results, how often each entry was
/// retrieved in a batch and in how many failed or near-miss episodes, flagging those
/// retrieved mostly in failures.
#[derive(Args)]
pub struct StatsArgs {
    /// The bank: a folder or a JSONL file.
    #[arg(long)]
    pub bank: PathBuf,
    /// The figures as one JSON object.
    #[arg(long)]
    pub json: bool,
    /// A batch's results folder (its sessions' recorded neighbours).
    #[arg(long, value_name = "DIR")]
    pub results: Option<PathBuf>,
}

/// One line per entry.
#[derive(Args)]
pub struct ListArgs {
    /// The bank: a folder or a JSONL file.
    #[arg(long)]
    pub bank: PathBuf,
    /// Include removed entries.
    #[arg(long)]
    pub all: bool,
    /// Order: id, or failures (most failed or near-miss episodes retrieved in first;
    /// needs --results).
    #[arg(long, value_enum, default_value_t = SortBy::Id)]
    pub sort: SortBy,
    /// A batch's results folder, for --sort failures.
    #[arg(long, value_name = "DIR")]
    pub results: Option<PathBuf>,
    /// One JSON object per entry, a line each.
    #[arg(long)]
    pub json: bool,
}

/// Suspect entries, with their reasons: actions the expert contradicts in the scene the
/// entry's key describes, actions their own neighbours contradict (leave-one-out with
/// knn's vote), near-duplicates, and with --results entries a batch never retrieved.
/// Exit status 0 whatever it finds.
#[derive(Args)]
#[command(after_help = "Examples:
  crosswalk bank check --bank memory_store/curated.jsonl
  crosswalk bank check --bank banks/mine --results results --json | jq -r .id")]
pub struct CheckArgs {
    /// The bank: a folder or a JSONL file.
    #[arg(long)]
    pub bank: PathBuf,
    /// One JSON object a line: {"id", "action", "reasons": [{"reason", ...}]}.
    #[arg(long)]
    pub json: bool,
    /// A batch's results folder (its sessions' recorded neighbours).
    #[arg(long, value_name = "DIR")]
    pub results: Option<PathBuf>,
    /// Contradicted: the neighbours want a speed more than this off the entry's own
    /// label, m/s [default: three actions' speed change, 3 × a_max × horizon].
    #[arg(long, value_name = "M/S")]
    pub threshold: Option<f64>,
}

/// A subset that decides the bank's entries as they are labelled (Hart's condensation
/// with knn's vote), for reading and auditing; prints the sizes and the agreements.
#[derive(Args)]
#[command(after_help = "Examples:
  crosswalk bank condense --bank memory_store/scenes.jsonl -o banks/scenes-condensed.jsonl")]
pub struct CondenseArgs {
    /// The bank: a folder or a JSONL file.
    #[arg(long)]
    pub bank: PathBuf,
    /// The JSONL file to write.
    #[arg(long, short = 'o', value_name = "FILE")]
    pub output: PathBuf,
}

/// Insert synthetic entries (benchmarks, durability tests); with --ack, print each id
/// once it is durable.
#[derive(Args)]
pub struct SynthArgs {
    /// The bank (a folder).
    #[arg(long)]
    pub bank: PathBuf,
    /// Entries to insert.
    #[arg(long)]
    pub count: usize,
    /// Print each id once it is durable.
    #[arg(long)]
    pub ack: bool,
    /// One flush at the end instead of one per entry.
    #[arg(long)]
    pub bulk: bool,
    /// The generator's seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

pub fn stats(s: &StatsArgs, memory: &MemoryConfig, out: &mut dyn Write) -> Result<()> {
    bank::stats(&s.bank, s.json, s.results.as_deref(), memory, out)
}

pub fn list(l: &ListArgs, memory: &MemoryConfig, out: &mut dyn Write) -> Result<()> {
    bank::list(&l.bank, &ListOptions { all: l.all, sort: l.sort, results: l.results.as_deref(), json: l.json }, memory, out)
}

/// One action's change of speed over a decision's horizon, m/s (a_max × horizon): the
/// unit the check's threshold and the condensation's vote measure in.
fn action_step(setup: &crosswalk_ops::Setup) -> f64 {
    setup.config.ego.a_max * setup.config.episode.horizon()
}

pub fn check(c: &CheckArgs, common: &Common, out: &mut dyn Write) -> Result<()> {
    let setup = common.setup()?;
    let step = action_step(&setup);
    let o = CheckOptions { results: c.results.as_deref(), json: c.json, threshold: c.threshold.unwrap_or(3.0 * step), step };
    bank::check(&c.bank, &o, &setup.config.memory, out).map(|_| ())
}

pub fn condense(c: &CondenseArgs, common: &Common, out: &mut dyn Write) -> Result<()> {
    let setup = common.setup()?;
    let step = action_step(&setup);
    let command = std::env::args().collect::<Vec<_>>().join(" ");
    bank::condense(&c.bank, &c.output, step, &command, &setup.config.memory, out)
}

pub fn synth(s: &SynthArgs, memory: &MemoryConfig, out: &mut dyn Write) -> Result<()> {
    bank::synth(&s.bank, &SynthOptions { count: s.count, ack: s.ack, bulk: s.bulk, seed: s.seed }, memory, out)
}
