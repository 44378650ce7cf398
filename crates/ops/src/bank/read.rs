//! The verbs that read a bank (opened to read only, so a bank on a read-only mount or a
//! full disk still lists, exports and shows): export, stats, list, show; and a bank's
//! entries loaded from a folder or a JSONL file alike.

use crosswalk_base::error::{Context, Error, Result};
use crosswalk_batch::review::{self, EntryUse};
use crosswalk_memory::jsonl::{self};
use crosswalk_memory::{Bank, MemoryConfig};
use std::collections::BTreeMap;
use std::io::Write;
use std::path::Path;

/// The bank as JSONL: into `file`, or onto `out`.
/// Write a bank (a folder, with its removed entries' history; or a JSONL file) as JSONL,
/// without the entries recorded on the scenarios in `without`.
pub fn export(bank: &Path, file: Option<&Path>, without: &[String], cfg: &MemoryConfig, out: &mut dyn Write) -> Result<()> {
    let (mut header, mut entries) = if bank.is_file() {
        jsonl::read(bank)?
    } else {
        let b = Bank::open_read(bank, cfg)?;
        (b.header(), b.entries()?)
    };
    let how = header.provenance.how.clone();
    header.provenance.how = format!("export of {} ({how})", bank.display());
    if !without.is_empty() {
        let known: std::collections::BTreeSet<&str> = entries.iter().map(|e| e.scenario.as_str()).collect();
        if let Some(s) = without.iter().find(|s| !known.contains(s.as_str())) {
            let list = known.into_iter().collect::<Vec<_>>().join(", ");
            return Err(Error::bad_input(format!(
                "--without-scenario {s}: no entry of {} was recorded on it (its scenarios: {list})",
                bank.display()
            )));
        }
        let before = entries.len();
        entries.retain(|e| !without.contains(&e.scenario));
        header.provenance.how =
            format!("export of {} without {} ({} of {before} entries; {how})", bank.display(), without.join(", "), entries.len());
        header.bank_id = format!("{}-without-{}", header.bank_id, without.join("-"));
    }
    header.entries = Some(entries.len());
    match file {
        Some(path) => {
            jsonl::write(path, &header, &entries).with_context(|| format!("cannot write {}", path.display()))?;
            writeln!(out, "exported {} entries to {}", entries.len(), path.display())?;
        }
        None => {
            let tmp = tempfile::NamedTempFile::new()?;
            jsonl::write(tmp.path(), &header, &entries)?;
            out.write_all(&std::fs::read(tmp.path())?)?;
        }
    }
    Ok(())
}

/// Entries by label, action and scenario; with `results`, how often each was retrieved in
/// that batch and in how many failed or near-miss episodes.
pub fn stats(bank: &Path, json: bool, results: Option<&Path>, cfg: &MemoryConfig, out: &mut dyn Write) -> Result<()> {
    let s = Bank::open_read(bank, cfg)?.stats()?;
    let uses = results.map(review::retrieval).transpose()?;
    if json {
        let mut v = serde_json::to_value(&s)?;
        if let (Some(uses), Some(dir)) = (&uses, results) {
            v["retrieval"] = serde_json::json!({ "results": dir.display().to_string(), "entries": uses });
        }
        writeln!(out, "{}", serde_json::to_string_pretty(&v)?)?;
        return Ok(());
    }
    writeln!(out, "bank {} ({}): {} entries, {} retrievable, {} removed", s.bank_id, bank.display(), s.entries, s.retrievable, s.removed)?;
    for (name, counts) in [("label", &s.by_label), ("action", &s.by_action), ("scenario", &s.by_scenario)] {
        let parts: Vec<String> = counts.iter().map(|(k, v)| format!("{k} {v}")).collect();
        writeln!(out, "  {name}: {}", parts.join(", "))?;
    }
    writeln!(out, "  content hash: {}", s.content_hash)?;
    if let (Some(uses), Some(dir)) = (&uses, results) {
        retrieval(uses, dir, out)?;
    }
    Ok(())
}

/// The retrieval accounting, most failed episodes first.
fn retrieval(uses: &[EntryUse], dir: &Path, out: &mut dyn Write) -> std::io::Result<()> {
    let flagged = uses.iter().filter(|u| u.flagged).count();
    writeln!(
        out,
        "  retrieval in {}: {} entries retrieved; {flagged} flagged (retrieved in two or more failed or near-miss episodes, and in more of those than good ones)",
        dir.display(),
        uses.len()
    )?;
    writeln!(out, "    {:<22} {:>9} {:>8} {:>15}", "entry", "retrieved", "episodes", "failed/near miss")?;
    for u in uses {
        let flag = if u.flagged { "  ! mostly in failures" } else { "" };
        writeln!(out, "    {:<22} {:>9} {:>8} {:>15}{flag}", u.id, u.retrieved, u.episodes, u.failed_episodes)?;
    }
    Ok(())
}

/// The order of `bank list`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum SortBy {
    /// By entry id.
    Id,
    /// Most retrieved in failed or near-miss episodes first (needs --results).
    Failures,
}

/// What `bank list` shows.
pub struct ListOptions<'a> {
    /// Include removed entries.
    pub all: bool,
    pub sort: SortBy,
    /// A batch's results folder: each entry's retrieval counts.
    pub results: Option<&'a Path>,
    /// One JSON object a line instead of a table row.
    pub json: bool,
}

/// One line per entry.
pub fn list(bank: &Path, o: &ListOptions, cfg: &MemoryConfig, out: &mut dyn Write) -> Result<()> {
    let b = Bank::open_read(bank, cfg)?;
    let mut entries = b.entries()?;
    let uses: BTreeMap<String, EntryUse> = match (o.sort, o.results) {
        (SortBy::Failures, None) => return Err(Error::bad_input("--sort failures needs --results DIR (a batch's results folder)")),
        (_, Some(dir)) => review::retrieval(dir)?.into_iter().map(|u| (u.id.clone(), u)).collect(),
        (_, None) => BTreeMap::new(),
    };
    if o.sort == SortBy::Failures {
        let key = |id: &str| uses.get(id).map_or((0, 0), |u| (u.failed_episodes, u.retrieved));
        entries.sort_by(|a, b| key(&b.id).cmp(&key(&a.id)).then(a.id.cmp(&b.id)));
    }
    let never = EntryUse::default();
    for e in entries.iter().filter(|e| o.all || !e.is_deleted()) {
        let r = e.current();
        if o.json {
            let mut v = serde_json::json!({
                "id": e.id, "action": r.action.name(), "label": r.label.name(), "scenario": e.scenario, "seed": e.seed,
                "step": e.step, "removed": e.is_deleted(), "revision": r.rev, "reasoning": r.reasoning,
            });
            if let Some(u) = uses.get(&e.id).or(o.results.map(|_| &never)) {
                v["retrieval"] = serde_json::json!({ "retrieved": u.retrieved, "episodes": u.episodes, "failed_episodes": u.failed_episodes, "flagged": u.flagged });
            }
            writeln!(out, "{v}")?;
            continue;
        }
        let first: String = r.reasoning.lines().next().unwrap_or("").chars().filter(|c| !c.is_control()).take(70).collect();
        // With --results, every entry has the columns (never retrieved: zeros).
        let usage = match uses.get(&e.id).or(o.results.map(|_| &never)) {
            Some(u) => {
                let flag = if u.flagged { " !" } else { "  " };
                format!("{:>4}× {:>3}/{:<3} failed{flag} ", u.retrieved, u.failed_episodes, u.episodes)
            }
            None => String::new(),
        };
        let removed = if e.is_deleted() { " [removed]" } else { "" };
        writeln!(
            out,
            "{:<22} {usage}{:<10} {:<9} {:<17} seed {:<5} step {:<4} {first}{removed}",
            e.id,
            r.action.name(),
            r.label.name(),
            e.scenario,
            e.seed,
            e.step
        )?;
    }
    Ok(())
}

/// One entry in full, with its revisions.
/// One entry with its revisions: indented JSON, or one line with `json`.
pub fn show(bank: &Path, id: &str, json: bool, cfg: &MemoryConfig, out: &mut dyn Write) -> Result<()> {
    let e = Bank::open_read(bank, cfg)?.get(id)?;
    let text = if json { serde_json::to_string(&e)? } else { serde_json::to_string_pretty(&e)? };
    writeln!(out, "{text}")?;
    Ok(())
}

/// A bank's header and live entries, from a JSONL file or a bank folder.
pub fn load_entries(path: &Path, cfg: &MemoryConfig) -> Result<(jsonl::Header, Vec<crosswalk_memory::Entry>)> {
    if path.is_file() {
        return Ok(jsonl::read(path)?);
    }
    if path.is_dir() {
        let b = Bank::open_read(path, cfg)?;
        let entries = b.entries()?.into_iter().filter(|e| !e.is_deleted()).collect();
        return Ok((b.header(), entries));
    }
    Err(Error::bad_input(format!("--bank {}: no such bank folder or JSONL file", path.display())))
}
