//! The durable memory bank: a sled database directory. Every write returns only after it
//! is on disk — sled's flush, then an fsync of the data file (flush alone only waits for
//! `sync_file_range`; sled's own fsync runs every 500 ms in the background). Entries carry
//! their revision history: an edit or label adds a revision, a removal adds a tombstone,
//! and undo steps back through them.
//!
//! Trees: `entries` (id → entry JSON), `vectors` (id → the key's raw numbers + a
//! retrievable flag, so opening a large bank reads 121 bytes per entry (41 in a schema-1
//! bank), not whole entries), `journal` (the
//! operator's changes in order, so `undo_last` works across restarts), `meta`.

mod error;

pub use error::BankError;
use error::{sled_words, storage_at, InWords};

use crate::entry::{Entry, Label, Revision};
use crate::features::MemoryConfig;
use crate::index::Index;
use crate::jsonl::{content_hash, retrievable, Header, Provenance, BANK_SCHEMA_VERSION};
use crate::retrieved::{BankInfo, Retrieved, Retriever};
use crosswalk_base::action::Action;
use crosswalk_base::observe::Features;
use sled::transaction::{ConflictableTransactionError, TransactionError};
use sled::Transactional;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

pub struct Bank {
    pub path: PathBuf,
    db: sled::Db,
    entries: sled::Tree,
    vectors: sled::Tree,
    journal: sled::Tree,
    meta: sled::Tree,
    data_file: Option<std::fs::File>,
    index: Index,
    cfg: MemoryConfig,
    pub bank_id: String,
    count: usize,
    /// Entries not removed; counted on first use, then kept up to date by every write
    /// (`UNCOUNTED` until then).
    live: std::sync::atomic::AtomicUsize,
    /// Opened to read from a private copy of its files (the bank itself could not be
    /// opened for writing: a read-only mount, a full disk): writes are refused. Last, so
    /// that sled is closed before the copy goes.
    snapshot: Option<Snapshot>,
}

/// The private copy a read-only bank is read from, and why the bank itself did not open.
struct Snapshot {
    _copy: tempfile::TempDir,
    why: String,
}

const UNCOUNTED: usize = usize::MAX;
/// Meta key of the live count, written in the same transaction as the entries (absent:
/// not known, counted on first use).
const LIVE_KEY: &str = "live_count";

fn encode_vector(f: &Features, retrievable: bool) -> Vec<u8> {
    let stored = f.to_stored();
    let mut b = Vec::with_capacity(stored.len() * 8 + 1);
    for v in stored {
        b.extend_from_slice(&v.to_be_bytes());
    }
    b.push(retrievable as u8);
    b
}

/// A vector record: 5 numbers (schema 1) or 11, then the flag.
fn decode_vector(b: &[u8]) -> Option<(Features, bool)> {
    if b.is_empty() || !(b.len() - 1).is_multiple_of(8) {
        return None;
    }
    let n = (b.len() - 1) / 8;
    let v: Vec<f64> = (0..n).map(|i| f64::from_be_bytes(b[i * 8..i * 8 + 8].try_into().expect("8 bytes"))).collect();
    Some((Features::from_stored(&v)?, b[n * 8] == 1))
}

/// What a write does to the journal of operator changes.
enum Journal {
    None,
    Push(String),
    Pop(Vec<u8>),
}

/// What a bank holds (`bank stats`; its JSON form with `--json`).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct BankStats {
    pub bank_id: String,
    pub path: String,
    /// Entries not removed.
    pub entries: usize,
    pub removed: usize,
    /// Entries retrieval can return (not excluded by their label).
    pub retrievable: usize,
    pub by_label: BTreeMap<String, usize>,
    pub by_action: BTreeMap<String, usize>,
    pub by_scenario: BTreeMap<String, usize>,
    /// SHA-256 over the retrievable entries, as a JSONL header states it.
    pub content_hash: String,
}

/// Copy a folder's files (and folders) into another.
fn copy_tree(from: &Path, to: &Path) -> std::io::Result<()> {
    for e in std::fs::read_dir(from)? {
        let e = e?;
        let dest = to.join(e.file_name());
        if e.file_type()?.is_dir() {
            std::fs::create_dir_all(&dest)?;
            copy_tree(&e.path(), &dest)?;
        } else {
            std::fs::copy(e.path(), &dest)?;
        }
    }
    Ok(())
}

impl Bank {
    fn storage(&self, e: impl InWords) -> BankError {
        storage_at(&self.path, e)
    }

    fn open_db(path: &Path) -> Result<sled::Db, BankError> {
        // A holder that just closed the bank releases sled's lock only once its flusher
        // thread stops: keep trying for a moment before calling the bank in use.
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(1);
        loop {
            match sled::Config::new().path(path).open() {
                Ok(db) => return Ok(db),
                Err(e) => {
                    let m = sled_words(e);
                    let locked = m.contains("lock") || m.contains("WouldBlock") || m.contains("Resource temporarily unavailable");
                    if !locked {
                        return Err(BankError::Storage { path: path.display().to_string(), message: m });
                    }
                    if std::time::Instant::now() > deadline {
                        return Err(BankError::InUse { path: path.display().to_string() });
                    }
                    std::thread::sleep(std::time::Duration::from_millis(50));
                }
            }
        }
    }

    /// Whether `path` holds a bank's files (sled's `conf` or `db`).
    pub fn exists(path: &Path) -> bool {
        path.join("conf").exists() || path.join("db").exists()
    }

    /// Open the bank in `path`, or create an empty one there (and its parent folders) with
    /// this id and provenance.
    pub fn open_or_create(path: &Path, bank_id: &str, provenance: &Provenance, cfg: &MemoryConfig) -> Result<Bank, BankError> {
        if Bank::exists(path) {
            return Bank::open(path, cfg);
        }
        if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
            std::fs::create_dir_all(parent).map_err(|e| BankError::Storage {
                path: path.display().to_string(),
                message: format!("cannot create {}: {e}", parent.display()),
            })?;
        }
        Bank::create(path, bank_id, provenance, cfg)
    }

    /// Create a new, empty bank.
    pub fn create(path: &Path, bank_id: &str, provenance: &Provenance, cfg: &MemoryConfig) -> Result<Bank, BankError> {
        if Bank::exists(path) {
            return Err(BankError::Exists { path: path.display().to_string() });
        }
        let db = Self::open_db(path)?;
        let meta = db.open_tree("meta").map_err(|e| storage_at(path, e))?;
        let put = |k: &str, v: Vec<u8>| meta.insert(k, v).map(|_| ());
        put("schema_version", BANK_SCHEMA_VERSION.to_be_bytes().to_vec())
            .and_then(|_| put("bank_id", bank_id.as_bytes().to_vec()))
            .and_then(|_| put("provenance", serde_json::to_vec(provenance).unwrap_or_default()))
            .and_then(|_| put(LIVE_KEY, 0u64.to_be_bytes().to_vec()))
            .map_err(|e| storage_at(path, e))?;
        drop(meta);
        // Keep this handle: a dropped sled Db releases its lock only once its background
        // flusher has stopped, so reopening at once can find the bank "in use".
        let bank = Bank::from_db(db, path, cfg)?;
        bank.sync()?;
        Ok(bank)
    }

    /// Open an existing bank (migrating an older schema) and build its index.
    pub fn open(path: &Path, cfg: &MemoryConfig) -> Result<Bank, BankError> {
        let shown = path.display().to_string();
        if !path.exists() {
            return Err(BankError::NoSuchBank { path: shown });
        }
        if path.is_file() {
            return Err(BankError::FileNotBank { path: shown });
        }
        if !Bank::exists(path) {
            return Err(BankError::NotABank { path: shown });
        }
        Bank::from_db(Self::open_db(path)?, path, cfg)
    }

    /// Open a bank to read it (list, export, stats, retrieval). One this process cannot
    /// open for writing (sled writes even to read: a read-only mount, a full disk) is read
    /// from a private copy of its files in a temporary folder, and refuses writes.
    /// A JSONL bank file reads the same way ([`Bank::open_file`]).
    pub fn open_read(path: &Path, cfg: &MemoryConfig) -> Result<Bank, BankError> {
        if path.is_file() {
            return Bank::open_file(path, cfg);
        }
        let (shown, why) = match Bank::open(path, cfg) {
            Ok(b) => return Ok(b),
            Err(BankError::Storage { path, message }) => (path, message),
            Err(e) => return Err(e),
        };
        Bank::open_copy(path, cfg, why.clone()).map_err(|_| BankError::Storage { path: shown, message: why })
    }

    /// Open a JSONL bank file to read it as a bank folder is read: every line checked, then
    /// its entries (with their revisions) put at once into a private bank in a temporary
    /// folder. Writes are refused: they would not reach the file.
    pub fn open_file(path: &Path, cfg: &MemoryConfig) -> Result<Bank, BankError> {
        let (header, entries) = crate::jsonl::read(path)?;
        let dir = tempfile::Builder::new().prefix("crosswalk-bank-").tempdir().map_err(|e| BankError::Storage {
            path: path.display().to_string(),
            message: format!("cannot make a temporary folder: {e}"),
        })?;
        let inside = dir.path().join("bank");
        let mut bank = Bank::open_or_create(&inside, &header.bank_id, &header.provenance, cfg)?;
        bank.import(&entries)?;
        bank.path = path.to_path_buf();
        let why = "it is a JSONL file; `crosswalk bank import FILE --bank DIR` makes a bank folder to change".to_string();
        bank.snapshot = Some(Snapshot { _copy: dir, why });
        Ok(bank)
    }

    /// Open a private copy of a bank, to read: for a worker process of a batch whose own
    /// process holds the bank (sled's lock) and only reads it. Writes are refused, saying
    /// `why`.
    pub fn open_copy(path: &Path, cfg: &MemoryConfig, why: String) -> Result<Bank, BankError> {
        let copy = std::iter::once(std::env::temp_dir()).chain(Some(PathBuf::from("/dev/shm")).filter(|p| p.is_dir())).find_map(|dir| {
            let t = tempfile::Builder::new().prefix("crosswalk-bank-").tempdir_in(dir).ok()?;
            copy_tree(path, t.path()).ok().map(|_| t)
        });
        let Some(copy) = copy else {
            return Err(BankError::Storage { path: path.display().to_string(), message: "cannot copy it into a temporary folder".into() });
        };
        let mut bank = Bank::open(copy.path(), cfg)?;
        bank.path = path.to_path_buf();
        bank.snapshot = Some(Snapshot { _copy: copy, why });
        Ok(bank)
    }

    fn writable(&self) -> Result<(), BankError> {
        match &self.snapshot {
            Some(s) => Err(BankError::ReadOnly { path: self.path.display().to_string(), why: s.why.clone() }),
            None => Ok(()),
        }
    }

    fn from_db(db: sled::Db, path: &Path, cfg: &MemoryConfig) -> Result<Bank, BankError> {
        let p = path.display().to_string();
        let st = |e: sled::Error| storage_at(path, e);
        let meta = db.open_tree("meta").map_err(st)?;
        let version = match meta.get("schema_version").map_err(st)? {
            Some(v) if v.len() == 4 => u32::from_be_bytes(v.as_ref().try_into().expect("4 bytes")),
            Some(_) => return Err(BankError::Storage { path: p, message: "corrupt schema_version".into() }),
            None => return Err(BankError::NotABank { path: p }),
        };
        if version > BANK_SCHEMA_VERSION {
            return Err(BankError::TooNew { path: p, found: version });
        }
        let bank_id = meta.get("bank_id").map_err(st)?.map(|v| String::from_utf8_lossy(&v).to_string()).unwrap_or_default();
        let entries = db.open_tree("entries").map_err(st)?;
        let vectors = db.open_tree("vectors").map_err(st)?;
        let journal = db.open_tree("journal").map_err(st)?;
        let data_file = std::fs::OpenOptions::new().read(true).open(path.join("db")).ok();
        let live = match meta.get(LIVE_KEY).map_err(st)? {
            Some(v) if v.len() == 8 => u64::from_be_bytes(v.as_ref().try_into().expect("8 bytes")) as usize,
            _ => UNCOUNTED,
        };
        let mut bank = Bank {
            path: path.to_path_buf(),
            db,
            entries,
            vectors,
            journal,
            meta,
            data_file,
            index: Index::new(cfg),
            cfg: cfg.clone(),
            bank_id,
            count: 0,
            live: live.into(),
            snapshot: None,
        };
        if version < BANK_SCHEMA_VERSION {
            bank.migrate(version)?;
        }
        bank.load_index()?;
        Ok(bank)
    }

    /// Version 0 banks had no `vectors` tree, version 1 ones hold five numbers: rebuild it
    /// from the entries (read in the current schema).
    fn migrate(&mut self, from: u32) -> Result<(), BankError> {
        let mut batch = sled::Batch::default();
        for kv in self.entries.iter() {
            let (k, v) = kv.map_err(|e| self.storage(e))?;
            let entry = Entry::from_json(&v).map_err(|e| self.storage(format!("entry {}: {e}", String::from_utf8_lossy(&k))))?;
            batch.insert(k, encode_vector(&entry.features, retrievable(&entry, &self.cfg)));
        }
        self.vectors.apply_batch(batch).map_err(|e| self.storage(e))?;
        self.meta.insert("schema_version", &BANK_SCHEMA_VERSION.to_be_bytes()).map_err(|e| self.storage(e))?;
        self.meta.insert("migrated_from", &from.to_be_bytes()).map_err(|e| self.storage(e))?;
        self.sync()
    }

    fn load_index(&mut self) -> Result<(), BankError> {
        let mut index = Index::new(&self.cfg);
        let mut count = 0;
        for kv in self.vectors.iter() {
            let (k, v) = kv.map_err(|e| self.storage(e))?;
            let (features, ok) = decode_vector(&v).ok_or_else(|| self.storage("corrupt vector record"))?;
            count += 1;
            if ok {
                index.insert(&String::from_utf8_lossy(&k), &features);
            }
        }
        self.index = index;
        self.count = count;
        Ok(())
    }

    /// Make everything written so far durable.
    fn sync(&self) -> Result<(), BankError> {
        self.db.flush().map_err(|e| self.storage(e))?;
        if let Some(f) = &self.data_file {
            f.sync_all().map_err(|e| self.storage(e))?;
        }
        Ok(())
    }

    pub fn len(&self) -> usize {
        self.count
    }

    pub fn is_empty(&self) -> bool {
        self.count == 0
    }

    /// Entries that are not removed: one scan on first use, then kept by the writes.
    pub fn live_len(&self) -> usize {
        use std::sync::atomic::Ordering;
        let known = self.live.load(Ordering::Relaxed);
        if known != UNCOUNTED {
            return known;
        }
        let Ok(all) = self.entries() else { return 0 };
        let n = all.iter().filter(|e| !e.is_deleted()).count();
        self.live.store(n, Ordering::Relaxed);
        // Kept for the next opening; every later write updates it with its entries.
        let _ = self.meta.insert(LIVE_KEY, &(n as u64).to_be_bytes());
        n
    }

    pub fn retrievable_len(&self) -> usize {
        self.index.len()
    }

    pub fn provenance(&self) -> Provenance {
        self.meta.get("provenance").ok().flatten().and_then(|v| serde_json::from_slice(&v).ok()).unwrap_or_default()
    }

    pub fn get(&self, id: &str) -> Result<Entry, BankError> {
        let v = self.entries.get(id).map_err(|e| self.storage(e))?.ok_or_else(|| BankError::NoEntry { id: id.into() })?;
        Entry::from_json(&v).map_err(|e| self.storage(format!("entry {id}: {e}")))
    }

    pub fn contains(&self, id: &str) -> bool {
        self.entries.contains_key(id).unwrap_or(false)
    }

    /// Every entry, in id order.
    pub fn entries(&self) -> Result<Vec<Entry>, BankError> {
        self.entries
            .iter()
            .values()
            .map(|v| {
                let v = v.map_err(|e| self.storage(e))?;
                Entry::from_json(&v).map_err(|e| self.storage(e))
            })
            .collect()
    }

    /// A fresh id with this prefix.
    pub fn next_id(&self, prefix: &str) -> Result<String, BankError> {
        let n = self.db.generate_id().map_err(|e| self.storage(e))?;
        let mut id = format!("{prefix}-{n:06}");
        let mut bump = n;
        while self.contains(&id) {
            bump += 1;
            id = format!("{prefix}-{bump:06}");
        }
        Ok(id)
    }

    /// Store a curated draft as a new entry: a fresh `op-` id, stamped now, durable when
    /// this returns. Returns its id.
    pub fn store_draft(&mut self, mut draft: crate::entry::Entry) -> Result<String, BankError> {
        draft.id = self.next_id("op")?;
        let now = crosswalk_base::record::unix_ms();
        draft.created_unix_ms = now;
        draft.revisions.iter_mut().for_each(|r| r.unix_ms = now);
        self.insert(&draft)?;
        Ok(draft.id)
    }

    /// Write entries (new or changed) in one atomic, durable step, with the journal change.
    fn put(&mut self, list: &[Entry], journal: Journal) -> Result<(), BankError> {
        self.writable()?;
        let encoded: Vec<(String, Vec<u8>, Vec<u8>)> = list
            .iter()
            .map(|e| {
                let json = serde_json::to_vec(e).map_err(|x| self.storage(x))?;
                Ok((e.id.clone(), json, encode_vector(&e.features, retrievable(e, &self.cfg))))
            })
            .collect::<Result<_, BankError>>()?;
        // New entries, and how the live count changes: +1 for a new live entry, ±1 for a
        // removal or an undo.
        let (mut new, mut live_delta) = (0, 0isize);
        for e in list {
            let was_live = match self.entries.get(e.id.as_bytes()).map_err(|x| self.storage(x))? {
                Some(v) => Entry::from_json(&v).map(|old| !old.is_deleted()).unwrap_or(true),
                None => {
                    new += 1;
                    false
                }
            };
            live_delta += (!e.is_deleted()) as isize - was_live as isize;
        }
        let push_key = match &journal {
            Journal::Push(_) => Some(self.db.generate_id().map_err(|e| self.storage(e))?.to_be_bytes()),
            _ => None,
        };
        let known = self.live.load(std::sync::atomic::Ordering::Relaxed);
        let new_live = (known != UNCOUNTED).then(|| known.saturating_add_signed(live_delta));
        let r: Result<(), TransactionError<()>> =
            (&self.entries, &self.vectors, &self.journal, &self.meta).transaction(|(te, tv, tj, tm)| {
                match new_live {
                    Some(n) => tm.insert(LIVE_KEY, &(n as u64).to_be_bytes())?,
                    None => tm.remove(LIVE_KEY)?,
                };
                for (id, json, vec) in &encoded {
                    te.insert(id.as_bytes(), json.as_slice())?;
                    tv.insert(id.as_bytes(), vec.as_slice())?;
                }
                match (&journal, push_key) {
                    (Journal::Push(id), Some(k)) => {
                        tj.insert(&k, id.as_bytes())?;
                    }
                    (Journal::Pop(k), _) => {
                        tj.remove(k.as_slice())?;
                    }
                    _ => {}
                }
                Ok::<(), ConflictableTransactionError<()>>(())
            });
        r.map_err(|e| {
            self.storage(match e {
                sled::transaction::TransactionError::Storage(e) => e.in_words(),
                sled::transaction::TransactionError::Abort(()) => "the write was aborted".to_string(),
            })
        })?;
        self.sync()?;
        self.count += new;
        self.live.store(new_live.unwrap_or(UNCOUNTED), std::sync::atomic::Ordering::Relaxed);
        for e in list {
            if retrievable(e, &self.cfg) {
                self.index.insert(&e.id, &e.features);
            } else {
                self.index.remove(&e.id);
            }
        }
        Ok(())
    }

    /// Store a new entry; returns once it is durable.
    pub fn insert(&mut self, entry: &Entry) -> Result<(), BankError> {
        entry.check().map_err(|(f, m)| BankError::Invalid(format!("entry {}: {f}: {m}", entry.id)))?;
        if self.contains(&entry.id) {
            return Err(BankError::Duplicate { id: entry.id.clone() });
        }
        self.put(std::slice::from_ref(entry), Journal::Push(entry.id.clone()))
    }

    /// Import entries all or nothing: every id must be new.
    pub fn import(&mut self, list: &[Entry]) -> Result<(), BankError> {
        for e in list {
            if self.contains(&e.id) {
                return Err(BankError::Duplicate { id: e.id.clone() });
            }
        }
        self.put(list, Journal::None)
    }

    fn revise(&mut self, id: &str, change: &str, f: impl FnOnce(&mut Revision)) -> Result<Entry, BankError> {
        let mut e = self.get(id)?;
        let mut r = e.current().clone();
        f(&mut r);
        r.rev = e.revisions.len() as u32 + 1;
        r.unix_ms = crosswalk_base::record::unix_ms();
        r.change = change.into();
        e.revisions.push(r);
        self.put(std::slice::from_ref(&e), Journal::Push(id.to_string()))?;
        Ok(e)
    }

    pub fn edit(&mut self, id: &str, reasoning: &str, action: Action) -> Result<Entry, BankError> {
        self.revise(id, "edited", |r| {
            r.reasoning = reasoning.into();
            r.action = action;
        })
    }

    pub fn label(&mut self, id: &str, label: Label, tags: &[String]) -> Result<Entry, BankError> {
        self.revise(id, "labelled", |r| {
            r.label = label;
            r.tags = tags.to_vec();
        })
    }

    /// Remove as a tombstone revision (undo brings it back).
    /// Remove an entry (a tombstone revision). One already removed stays as it is: the
    /// second bool is false, and no revision is added (an `undo` then restores it).
    pub fn remove(&mut self, id: &str) -> Result<(Entry, bool), BankError> {
        let e = self.get(id)?;
        if e.is_deleted() {
            return Ok((e, false));
        }
        Ok((self.revise(id, "removed", |r| r.deleted = true)?, true))
    }

    /// Step back one revision; undoing the creation leaves a tombstone.
    pub fn undo(&mut self, id: &str) -> Result<Entry, BankError> {
        self.undo_with(id, Journal::None)
    }

    fn undo_with(&mut self, id: &str, journal: Journal) -> Result<Entry, BankError> {
        let mut e = self.get(id)?;
        if e.revisions.len() > 1 {
            e.revisions.pop();
        } else {
            let mut r = e.current().clone();
            r.rev = 2;
            r.unix_ms = crosswalk_base::record::unix_ms();
            r.change = "undo of insert".into();
            r.deleted = true;
            e.revisions.push(r);
        }
        self.put(std::slice::from_ref(&e), journal)?;
        Ok(e)
    }

    /// Revert the last change made through insert, edit, label or remove (also after a
    /// restart): returns the entry as it is now, or None when there is nothing to undo.
    pub fn undo_last(&mut self) -> Result<Option<Entry>, BankError> {
        let Some((key, id)) = self.journal.last().map_err(|e| self.storage(e))? else { return Ok(None) };
        let id = String::from_utf8_lossy(&id).to_string();
        self.undo_with(&id, Journal::Pop(key.to_vec())).map(Some)
    }

    /// The id the next `undo_last` would revert.
    pub fn last_change(&self) -> Option<String> {
        self.journal.last().ok().flatten().map(|(_, id)| String::from_utf8_lossy(&id).to_string())
    }

    pub fn header(&self) -> Header {
        Header {
            schema_version: BANK_SCHEMA_VERSION,
            bank_id: self.bank_id.clone(),
            provenance: self.provenance(),
            entries: Some(self.count),
        }
    }

    /// Entries by label, action and scenario (tombstones counted apart).
    pub fn stats(&self) -> Result<BankStats, BankError> {
        let all = self.entries()?;
        let live: Vec<&Entry> = all.iter().filter(|e| !e.is_deleted()).collect();
        let mut stats = BankStats {
            bank_id: self.bank_id.clone(),
            path: self.path.display().to_string(),
            entries: live.len(),
            removed: all.len() - live.len(),
            retrievable: self.index.len(),
            by_label: BTreeMap::new(),
            by_action: BTreeMap::new(),
            by_scenario: BTreeMap::new(),
            content_hash: content_hash(all.iter().filter(|e| retrievable(e, &self.cfg))),
        };
        for e in &live {
            *stats.by_label.entry(e.current().label.name().to_string()).or_insert(0) += 1;
            *stats.by_action.entry(e.current().action.name().to_string()).or_insert(0) += 1;
            *stats.by_scenario.entry(e.scenario.clone()).or_insert(0) += 1;
        }
        Ok(stats)
    }

    /// Bulk synthetic inserts for benchmarks: one flush at the end.
    pub fn insert_unsynced_batch(&mut self, list: &[Entry]) -> Result<(), BankError> {
        self.writable()?;
        let mut be = sled::Batch::default();
        let mut bv = sled::Batch::default();
        for e in list {
            be.insert(e.id.as_bytes(), serde_json::to_vec(e).map_err(|x| self.storage(x))?);
            bv.insert(e.id.as_bytes(), encode_vector(&e.features, retrievable(e, &self.cfg)));
        }
        self.entries.apply_batch(be).map_err(|e| self.storage(e))?;
        self.vectors.apply_batch(bv).map_err(|e| self.storage(e))?;
        self.live.store(UNCOUNTED, std::sync::atomic::Ordering::Relaxed);
        self.meta.remove(LIVE_KEY).map_err(|e| self.storage(e))?;
        for e in list {
            self.count += 1;
            self.index.insert(&e.id, &e.features);
        }
        Ok(())
    }

    pub fn flush(&self) -> Result<(), BankError> {
        self.sync()
    }
}

impl Retriever for Bank {
    fn retrieve(&self, features: &Features) -> Vec<Retrieved> {
        self.index
            .query_sided(features, self.cfg.k)
            .into_iter()
            .enumerate()
            .filter_map(|(i, h)| {
                self.get(&h.id).ok().map(|entry| Retrieved { entry, distance: h.distance, rank: i as u32 + 1, mirrored: h.mirrored })
            })
            .collect()
    }

    fn info(&self) -> BankInfo {
        let hash = self.stats().map(|s| s.content_hash).unwrap_or_default();
        BankInfo {
            id: self.bank_id.clone(),
            entries: self.live_len(),
            retrievable: self.index.len(),
            content_hash: hash,
            source: self.path.display().to_string(),
        }
    }

    fn key(&self) -> crosswalk_base::observe::Key {
        self.cfg.key
    }
}
