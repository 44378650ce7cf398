//! `crosswalk bank …`: create, import, export, inspect and build memory banks.

use super::common::{progress_bar, Common, PolicyArgs, Setup, Switch};
use clap::{Args, Subcommand};
use crosswalk::batch::seeds;
use crosswalk::error::{Context, Error, Result};
use crosswalk::memory::jsonl::{self, Provenance};
use crosswalk::memory::{Bank, MemoryConfig};
use crosswalk::policy;
use crosswalk::review::{self, EntryUse};
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Who teaches `bank build`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Teacher {
    /// The rule-based expert.
    Expert,
    /// The model server (`--llm`).
    Llm,
}

impl Teacher {
    /// Its policy spec.
    fn spec(self) -> &'static str {
        match self {
            Teacher::Expert => "expert",
            Teacher::Llm => "llm",
        }
    }
}

/// The order of `bank list`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum SortBy {
    /// By entry id.
    Id,
    /// Most retrieved in failed or near-miss episodes first (needs --results).
    Failures,
}

#[derive(Args)]
pub struct BankArgs {
    #[command(subcommand)]
    command: BankCommand,
    #[command(flatten)]
    common: Common,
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
        #[arg(long)]
        bank: PathBuf,
    },
    /// Write the bank as JSONL (to stdout without --out).
    Export {
        #[arg(long)]
        bank: PathBuf,
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Entries by label, action and scenario; with --results, how often each entry was
    /// retrieved in a batch and in how many failed or near-miss episodes, flagging those
    /// retrieved mostly in failures.
    Stats {
        #[arg(long)]
        bank: PathBuf,
        #[arg(long)]
        json: bool,
        /// A batch's results folder (its sessions' recorded neighbours).
        #[arg(long, value_name = "DIR")]
        results: Option<PathBuf>,
    },
    /// One line per entry.
    List {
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
    },
    /// One entry in full, with its revisions.
    Show {
        id: String,
        #[arg(long)]
        bank: PathBuf,
    },
    /// Remove an entry (a tombstone revision; `bank undo` brings it back).
    Rm {
        id: String,
        #[arg(long)]
        bank: PathBuf,
    },
    /// Step an entry back one revision.
    Undo {
        id: String,
        #[arg(long)]
        bank: PathBuf,
    },
    /// Build a bank from a teacher's successful decisions on real SUMO.
    Build {
        /// Comma-separated scenario names or TOML paths, or `all` (every scenario of the
        /// catalogue); each gives --target entries.
        #[arg(long)]
        scenario: String,
        /// Entries to collect (with several scenarios: at most this many from each; a
        /// scenario with fewer distinct steps gives what it has).
        #[arg(long)]
        target: usize,
        /// Whose successful decisions are stored.
        #[arg(long, value_enum, default_value_t = Teacher::Expert)]
        teacher: Teacher,
        /// Seeds to run, e.g. 1001-1400 (keep evaluation seeds 1-50 unseen).
        #[arg(long)]
        seed_range: String,
        /// The JSONL file to write.
        #[arg(long)]
        out: PathBuf,
        /// Bank id (default: the scenario name; `scenes` for several).
        #[arg(long)]
        id: Option<String>,
        /// Also import the result into this bank directory.
        #[arg(long)]
        bank: Option<PathBuf>,
        /// At most this many entries from one episode.
        #[arg(long, default_value_t = 8)]
        per_episode: usize,
        /// Then drive these seeds of each scenario with `knn` over the bank so far, and
        /// store the expert's decision at each step where it would act otherwise (e.g.
        /// 5001-5100; expert teacher only). The bank then also covers the situations the
        /// student's own mistakes lead to.
        #[arg(long)]
        student_seeds: Option<String>,
        /// At most this many entries from the student's episodes per scenario (with one
        /// scenario: exactly this many, or an error). Default: no limit.
        #[arg(long, requires = "student_seeds")]
        corrections: Option<usize>,
    },
    /// Insert synthetic entries (benchmarks, durability tests); with --ack, print each id
    /// once it is durable.
    #[command(hide = true)]
    Synth {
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

pub fn exec(a: &BankArgs) -> Result<()> {
    let mut setup = Setup::new(&a.common)?;
    let BankCommand::Build { scenario, target, teacher, seed_range, out, id, bank, per_episode, student_seeds, corrections } = &a.command
    else {
        return run(&a.command, &setup.config.memory);
    };
    let names: Vec<String> =
        if scenario == "all" { setup.catalog.names() } else { scenario.split(',').map(|s| s.trim().to_string()).collect() };
    let scenarios: Vec<crosswalk::scenario::Scenario> = names.iter().map(|n| setup.catalog.resolve(n)).collect::<Result<_, _>>()?;
    if scenarios.is_empty() {
        return Err(Error::bad_input(format!("--scenario {scenario}: no scenario named")));
    }
    let seeds = seeds(None, Some(seed_range))?;
    let student: Vec<u64> = match student_seeds {
        Some(_) if *teacher != Teacher::Expert => {
            return Err(Error::bad_input("--student-seeds: the student is corrected by the expert; not with --teacher llm"))
        }
        Some(r) => crosswalk::batch::seeds(None, Some(r))?,
        None => vec![],
    };
    let prompts = setup.prompts()?;
    let args = PolicyArgs { pipeline: Some(Switch::Off), ..PolicyArgs::default() };
    let teacher = teacher.spec().to_string();
    let connection = setup.policies(std::slice::from_ref(&teacher), &args)?;
    let mut policy = policy::from_spec(&teacher, connection.as_ref().map(|c| &c.client))?;
    let mut sim = setup.launch(false)?;
    let id = id.clone().unwrap_or_else(|| if scenarios.len() == 1 { scenarios[0].name.clone() } else { "scenes".into() });
    let student_arg = student_seeds.as_ref().map(|r| format!(" --student-seeds {r}")).unwrap_or_default()
        + &corrections.map(|c| format!(" --corrections {c}")).unwrap_or_default();
    let command_line = format!(
        "crosswalk bank build --scenario {scenario} --target {target} --teacher {teacher} --seed-range {seed_range} --per-episode {per_episode}{student_arg} --out {}",
        out.display()
    );
    let spec = crosswalk::batch::build::BuildSpec {
        bank_id: &id,
        scenarios: &scenarios,
        seeds: &seeds,
        target: *target,
        teacher: &teacher,
        command: &command_line,
        per_episode: *per_episode,
        student_seeds: &student,
        corrections: *corrections,
        now_ms: crosswalk::record::unix_ms(),
    };
    let bar = progress_bar((*target * scenarios.len()) as u64, "{pos}/{len} entries  {msg}");
    let (header, entries, rep) = crosswalk::batch::build::build(&spec, &setup.config, &prompts, &mut sim, policy.as_mut(), &mut |n, s| {
        bar.set_position(n as u64);
        bar.set_message(format!("{s} seeds"));
    })?;
    bar.finish_and_clear();
    jsonl::write(out, &header, &entries).with_context(|| format!("cannot write {}", out.display()))?;
    println!(
        "{} entries from {} seeds ({} successful episodes, {} candidate steps, {} near-duplicates dropped) -> {}",
        entries.len(),
        rep.seeds_used,
        rep.successful,
        rep.candidates,
        rep.duplicates,
        out.display()
    );
    if rep.corrections > 0 {
        println!("  {} of them from the student's episodes, where the expert would have acted otherwise", rep.corrections);
    }
    if rep.per_scenario.len() > 1 {
        let parts: Vec<String> = rep.per_scenario.iter().map(|(n, k)| format!("{n} {k}")).collect();
        println!("  per scenario: {}", parts.join(", "));
    }
    if let Some(dir) = bank {
        run(&BankCommand::Import { file: out.clone(), bank: dir.clone() }, &setup.config.memory)?;
    }
    Ok(())
}

/// The retrieval accounting, most failed episodes first.
fn print_retrieval(uses: &[EntryUse], dir: &Path) {
    let flagged = uses.iter().filter(|u| u.flagged).count();
    println!(
        "  retrieval in {}: {} entries retrieved; {flagged} flagged (retrieved in two or more failed or near-miss episodes, and in more of those than good ones)",
        dir.display(),
        uses.len()
    );
    println!("    {:<22} {:>9} {:>8} {:>15}", "entry", "retrieved", "episodes", "failed/near miss");
    for u in uses {
        println!(
            "    {:<22} {:>9} {:>8} {:>15}{}",
            u.id,
            u.retrieved,
            u.episodes,
            u.failed_episodes,
            if u.flagged { "  ! mostly in failures" } else { "" }
        );
    }
}

fn open(dir: &Path, cfg: &MemoryConfig) -> Result<Bank> {
    Ok(Bank::open(dir, cfg)?)
}

/// For the commands that only read: a bank on a read-only mount or a full disk still opens.
fn open_read(dir: &Path, cfg: &MemoryConfig) -> Result<Bank> {
    Ok(Bank::open_read(dir, cfg)?)
}

fn run(cmd: &BankCommand, cfg: &MemoryConfig) -> Result<()> {
    match cmd {
        BankCommand::New { dir, bank, id } => {
            let dir = dir.as_ref().or(bank.as_ref()).ok_or_else(|| Error::bad_input("give the bank's folder: bank new DIR"))?;
            let id = id.clone().unwrap_or_else(|| dir.file_name().map_or("bank".into(), |f| f.to_string_lossy().to_string()));
            let prov = Provenance {
                how: "new".into(),
                crosswalk_version: env!("CARGO_PKG_VERSION").into(),
                created_unix_ms: crosswalk::record::unix_ms(),
                ..Provenance::default()
            };
            Bank::create(dir, &id, &prov, cfg)?;
            println!("created bank `{id}` in {}", dir.display());
        }
        BankCommand::Import { file, bank } => {
            let (header, entries) = jsonl::read(file)?;
            let prov = Provenance { how: format!("import of {}", file.display()), ..header.provenance.clone() };
            let mut b = Bank::open_or_create(bank, &header.bank_id, &prov, cfg)?;
            b.import(&entries).with_context(|| format!("importing {} into {}", file.display(), bank.display()))?;
            println!("imported {} entries from {} into {} (now {})", entries.len(), file.display(), bank.display(), b.len());
        }
        BankCommand::Export { bank, out } => {
            let b = open_read(bank, cfg)?;
            let mut header = b.header();
            header.provenance.how = format!("export of {} ({})", bank.display(), header.provenance.how);
            let entries = b.entries()?;
            match out {
                Some(path) => {
                    jsonl::write(path, &header, &entries).with_context(|| format!("cannot write {}", path.display()))?;
                    println!("exported {} entries to {}", entries.len(), path.display());
                }
                None => {
                    let tmp = tempfile::NamedTempFile::new()?;
                    jsonl::write(tmp.path(), &header, &entries)?;
                    std::io::stdout().write_all(&std::fs::read(tmp.path())?)?;
                }
            }
        }
        BankCommand::Stats { bank, json, results } => {
            let s = open_read(bank, cfg)?.stats()?;
            let uses = results.as_deref().map(review::retrieval).transpose()?;
            if *json {
                let mut v = serde_json::to_value(&s)?;
                if let (Some(uses), Some(dir)) = (&uses, results) {
                    v["retrieval"] = serde_json::json!({ "results": dir.display().to_string(), "entries": uses });
                }
                println!("{}", serde_json::to_string_pretty(&v)?);
            } else {
                println!(
                    "bank {} ({}): {} entries, {} retrievable, {} removed",
                    s.bank_id,
                    bank.display(),
                    s.entries,
                    s.retrievable,
                    s.removed
                );
                for (name, counts) in [("label", &s.by_label), ("action", &s.by_action), ("scenario", &s.by_scenario)] {
                    let parts: Vec<String> = counts.iter().map(|(k, v)| format!("{k} {v}")).collect();
                    println!("  {name}: {}", parts.join(", "));
                }
                println!("  content hash: {}", s.content_hash);
                if let (Some(uses), Some(dir)) = (&uses, results) {
                    print_retrieval(uses, dir);
                }
            }
        }
        BankCommand::List { bank, all, sort, results } => {
            let b = open_read(bank, cfg)?;
            let mut entries = b.entries()?;
            let uses: BTreeMap<String, EntryUse> = match (sort, results) {
                (SortBy::Failures, None) => return Err(Error::bad_input("--sort failures needs --results DIR (a batch's results folder)")),
                (_, Some(dir)) => review::retrieval(dir)?.into_iter().map(|u| (u.id.clone(), u)).collect(),
                (_, None) => BTreeMap::new(),
            };
            if *sort == SortBy::Failures {
                let key = |id: &str| uses.get(id).map_or((0, 0), |u| (u.failed_episodes, u.retrieved));
                entries.sort_by(|a, b| key(&b.id).cmp(&key(&a.id)).then(a.id.cmp(&b.id)));
            }
            let never = EntryUse::default();
            for e in entries {
                if e.is_deleted() && !all {
                    continue;
                }
                let r = e.current();
                let first = r.reasoning.lines().next().unwrap_or("");
                let first: String = first.chars().filter(|c| !c.is_control()).take(70).collect();
                // With --results, every entry has the columns (never retrieved: zeros).
                let usage = match uses.get(&e.id).or(results.as_ref().map(|_| &never)) {
                    Some(u) => format!(
                        "{:>4}× {:>3}/{:<3} failed{} ",
                        u.retrieved,
                        u.failed_episodes,
                        u.episodes,
                        if u.flagged { " !" } else { "  " }
                    ),
                    None => String::new(),
                };
                println!(
                    "{:<22} {usage}{:<10} {:<9} {:<17} seed {:<5} step {:<4} {}{}",
                    e.id,
                    r.action.name(),
                    r.label.name(),
                    e.scenario,
                    e.seed,
                    e.step,
                    first,
                    if e.is_deleted() { " [removed]" } else { "" }
                );
            }
        }
        BankCommand::Show { id, bank } => {
            let e = open_read(bank, cfg)?.get(id)?;
            println!("{}", serde_json::to_string_pretty(&e)?);
        }
        BankCommand::Rm { id, bank } => {
            open(bank, cfg)?.remove(id)?;
            println!("removed {id} (undo with `crosswalk bank undo {id} --bank {}`)", bank.display());
        }
        BankCommand::Undo { id, bank } => {
            let e = open(bank, cfg)?.undo(id)?;
            println!("{id}: now revision {} ({}){}", e.current().rev, e.current().change, if e.is_deleted() { ", removed" } else { "" });
        }
        BankCommand::Build { .. } => return Err(Error::failure("bank build is run by `exec`")),
        BankCommand::Synth { bank, count, ack, bulk, seed } => {
            let mut b = Bank::open_or_create(bank, "synthetic", &Provenance { how: "synthetic".into(), ..Provenance::default() }, cfg)?;
            let start = b.len() as u64;
            if *bulk {
                let mut chunk = Vec::with_capacity(10_000);
                for i in start..start + *count as u64 {
                    chunk.push(crosswalk::memory::synthetic(i, *seed, cfg));
                    if chunk.len() == 10_000 {
                        b.insert_unsynced_batch(&chunk)?;
                        chunk.clear();
                    }
                }
                b.insert_unsynced_batch(&chunk)?;
                b.flush()?;
                println!("{} entries in {}", b.len(), bank.display());
            } else {
                let out = std::io::stdout();
                for i in start..start + *count as u64 {
                    let e = crosswalk::memory::synthetic(i, *seed, cfg);
                    b.insert(&e)?;
                    if *ack {
                        let mut o = out.lock();
                        writeln!(o, "ok {}", e.id)?;
                        o.flush()?;
                    }
                }
            }
        }
    }
    Ok(())
}
