//! The verbs that write a bank: create, import, remove, undo, synth.

use crosswalk_base::error::{Context, Result};
use crosswalk_memory::jsonl::{self, Provenance};
use crosswalk_memory::{Bank, MemoryConfig};
use std::io::Write;
use std::path::Path;

/// An empty bank in `dir`, with `id` (default: the folder's name).
pub fn create(dir: &Path, id: Option<&str>, cfg: &MemoryConfig, out: &mut dyn Write) -> Result<()> {
    let id = id.map_or_else(|| dir.file_name().map_or("bank".into(), |f| f.to_string_lossy().to_string()), str::to_string);
    let prov = Provenance {
        how: "new".into(),
        crosswalk_version: env!("CARGO_PKG_VERSION").into(),
        created_unix_ms: crosswalk_base::record::unix_ms(),
        ..Provenance::default()
    };
    Bank::create(dir, &id, &prov, cfg)?;
    writeln!(out, "created bank `{id}` in {}", dir.display())?;
    Ok(())
}

/// Every line of a JSONL bank file checked, then all entries stored at once or none (the
/// bank is created if missing).
pub fn import(file: &Path, bank: &Path, cfg: &MemoryConfig, out: &mut dyn Write) -> Result<()> {
    let (header, entries) = jsonl::read(file)?;
    let prov = Provenance { how: format!("import of {}", file.display()), ..header.provenance.clone() };
    let mut b = Bank::open_or_create(bank, &header.bank_id, &prov, cfg)?;
    b.import(&entries).with_context(|| format!("importing {} into {}", file.display(), bank.display()))?;
    writeln!(out, "imported {} entries from {} into {} (now {})", entries.len(), file.display(), bank.display(), b.len())?;
    Ok(())
}

/// Remove an entry (a tombstone revision).
pub fn remove(bank: &Path, id: &str, cfg: &MemoryConfig, out: &mut dyn Write) -> Result<()> {
    match Bank::open(bank, cfg)?.remove(id)? {
        (_, true) => writeln!(out, "removed {id} (undo with `crosswalk bank undo {id} --bank {}`)", bank.display())?,
        (_, false) => writeln!(out, "{id} was already removed; nothing changed (`crosswalk bank undo {id}` restores it)")?,
    }
    Ok(())
}

/// Step an entry back one revision.
pub fn undo(bank: &Path, id: &str, cfg: &MemoryConfig, out: &mut dyn Write) -> Result<()> {
    let e = Bank::open(bank, cfg)?.undo(id)?;
    let removed = if e.is_deleted() { ", removed" } else { "" };
    writeln!(out, "{id}: now revision {} ({}){removed}", e.current().rev, e.current().change)?;
    Ok(())
}

/// Synthetic entries (benchmarks, durability tests).
pub struct SynthOptions {
    pub count: usize,
    /// Print each id once it is durable.
    pub ack: bool,
    /// One flush at the end instead of one per entry.
    pub bulk: bool,
    pub seed: u64,
}

pub fn synth(bank: &Path, o: &SynthOptions, cfg: &MemoryConfig, out: &mut dyn Write) -> Result<()> {
    let mut b = Bank::open_or_create(bank, "synthetic", &Provenance { how: "synthetic".into(), ..Provenance::default() }, cfg)?;
    let ids = b.len() as u64..b.len() as u64 + o.count as u64;
    if o.bulk {
        // Made and written 10 000 at a time: a million entries never sit in memory at once.
        let mut chunk = Vec::with_capacity(10_000);
        for i in ids {
            chunk.push(crosswalk_memory::synthetic(i, o.seed, cfg));
            if chunk.len() == 10_000 {
                b.insert_unsynced_batch(&chunk)?;
                chunk.clear();
            }
        }
        b.insert_unsynced_batch(&chunk)?;
        b.flush()?;
        writeln!(out, "{} entries in {}", b.len(), bank.display())?;
        return Ok(());
    }
    for i in ids {
        let e = crosswalk_memory::synthetic(i, o.seed, cfg);
        b.insert(&e)?;
        if o.ack {
            writeln!(out, "ok {}", e.id)?;
            out.flush()?;
        }
    }
    Ok(())
}
