//! Banks as JSONL: a header line (schema version, bank id, provenance), then one entry per
//! line. Reading validates every line before anything is used, and an error names the
//! line and the field. A JSONL file also serves directly as a read-only bank.

use crate::entry::{Entry, ENTRY_SCHEMA_VERSION};
use crate::features::MemoryConfig;
use crate::index::Index;
use crate::retrieved::{BankInfo, Retrieved, Retriever};
use crosswalk_base::observe::Features;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::collections::{HashMap, HashSet};
use std::io::Write;
use std::path::Path;

/// 2: entries carry the scene key (`memory::entry`); version-1 files and banks still open.
pub const BANK_SCHEMA_VERSION: u32 = 2;

/// How a bank came to be.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Provenance {
    /// How it was made: build, export, curate, ...
    pub how: String,
    pub command: String,
    pub teacher: Option<String>,
    pub scenario: Option<String>,
    /// SHA-256 of the scenario file the entries were drawn from (scenarios change).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub scenario_sha256: Option<String>,
    pub seeds: Option<String>,
    pub crosswalk_version: String,
    pub created_unix_ms: u64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Header {
    pub schema_version: u32,
    pub bank_id: String,
    pub provenance: Provenance,
    /// Number of entry lines that follow.
    pub entries: Option<usize>,
}

#[derive(Debug, thiserror::Error)]
pub enum JsonlError {
    #[error("cannot read {path}: {source}")]
    Read { path: String, source: std::io::Error },
    #[error("{path}:{line}: {field}: {message}")]
    Invalid { path: String, line: usize, field: String, message: String },
}

/// A JSONL bank file the user named.
impl crosswalk_base::error::Classify for JsonlError {
    fn kind(&self) -> crosswalk_base::error::Kind {
        crosswalk_base::error::Kind::BadInput
    }
}

/// Parse a whole JSONL bank; nothing is returned unless every line is valid.
pub fn parse(text: &str, path: &str) -> Result<(Header, Vec<Entry>), JsonlError> {
    let err = |line: usize, field: &str, message: String| JsonlError::Invalid { path: path.into(), line, field: field.into(), message };
    let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty());
    let Some((hl, first)) = lines.next() else {
        return Err(err(1, "header", "the file is empty; expected a header line".into()));
    };
    let header_value: serde_json::Value = serde_json::from_str(first).map_err(|e| err(hl + 1, "header", format!("not JSON: {e}")))?;
    let header: Header = take_typed(header_value, "header").map_err(|(f, m)| err(hl + 1, &f, m))?;
    if header.schema_version > BANK_SCHEMA_VERSION {
        return Err(err(
            hl + 1,
            "schema_version",
            format!("{} is newer than this crosswalk supports ({BANK_SCHEMA_VERSION}); upgrade crosswalk", header.schema_version),
        ));
    }
    let mut entries = Vec::new();
    let mut seen = HashSet::new();
    for (i, line) in lines {
        let n = i + 1;
        let v: serde_json::Value =
            serde_json::from_str(line).map_err(|e| err(n, "line", format!("not JSON (truncated or corrupt?): {e}")))?;
        let entry = take_typed::<Entry>(v, "entry").map_err(|(f, m)| err(n, &f, m))?.upgraded();
        entry.check().map_err(|(f, m)| err(n, &f, m))?;
        if !seen.insert(entry.id.clone()) {
            return Err(err(n, "id", format!("duplicate id `{}`", entry.id)));
        }
        entries.push(entry);
    }
    if let Some(expected) = header.entries {
        if expected != entries.len() {
            return Err(err(
                hl + 1,
                "entries",
                format!("the header announces {expected} entries but the file has {} (truncated?)", entries.len()),
            ));
        }
    }
    Ok((header, entries))
}

/// Check the `type` tag, then deserialize the rest, naming the failing field.
fn take_typed<T: serde::de::DeserializeOwned>(mut v: serde_json::Value, kind: &str) -> Result<T, (String, String)> {
    let obj = v.as_object_mut().ok_or(("line".to_string(), format!("expected a JSON object ({kind})")))?;
    match obj.remove("type") {
        Some(serde_json::Value::String(t)) if t == kind => {}
        Some(t) => return Err(("type".into(), format!("expected \"{kind}\", found {t}"))),
        None => return Err(("type".into(), format!("missing; expected \"{kind}\""))),
    }
    serde_path_to_error::deserialize(v).map_err(|e| {
        let path = e.path().to_string();
        (if path == "." { kind.to_string() } else { path }, e.into_inner().to_string())
    })
}

pub fn read(path: &Path) -> Result<(Header, Vec<Entry>), JsonlError> {
    let p = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| JsonlError::Read { path: p.clone(), source })?;
    parse(&text, &p)
}

/// Write a bank as JSONL, atomically (temp file, then rename).
pub fn write(path: &Path, header: &Header, entries: &[Entry]) -> std::io::Result<()> {
    let tmp = path.with_extension("jsonl.tmp");
    {
        let mut f = std::io::BufWriter::new(std::fs::File::create(&tmp)?);
        let mut h = serde_json::to_value(header)?;
        h.as_object_mut().map(|o| o.insert("type".into(), "header".into()));
        writeln!(f, "{}", serde_json::to_string(&h)?)?;
        for e in entries {
            let mut v = serde_json::to_value(e)?;
            v.as_object_mut().map(|o| o.insert("type".into(), "entry".into()));
            writeln!(f, "{}", serde_json::to_string(&v)?)?;
        }
        f.flush()?;
        f.get_ref().sync_all()?;
    }
    std::fs::rename(&tmp, path)
}

/// A content hash of what a bank can retrieve: ids and current revisions, in id order.
pub fn content_hash<'a>(entries: impl Iterator<Item = &'a Entry>) -> String {
    let mut v: Vec<&Entry> = entries.collect();
    v.sort_by(|a, b| a.id.cmp(&b.id));
    let mut h = Sha256::new();
    for e in v {
        h.update(e.id.as_bytes());
        h.update(serde_json::to_vec(&(&e.features, &e.scene, e.current())).unwrap_or_default());
    }
    h.finalize().iter().take(8).map(|b| format!("{b:02x}")).collect()
}

pub fn retrievable(e: &Entry, cfg: &MemoryConfig) -> bool {
    !e.is_deleted() && !cfg.excluded_labels.contains(&e.current().label) && e.schema_version <= ENTRY_SCHEMA_VERSION
}

/// A JSONL file used as a read-only bank, held in memory.
pub struct JsonlBank {
    pub header: Header,
    pub path: String,
    entries: HashMap<String, Entry>,
    index: Index,
    cfg: MemoryConfig,
    hash: String,
}

impl JsonlBank {
    pub fn load(path: &Path, cfg: &MemoryConfig) -> Result<JsonlBank, JsonlError> {
        let (header, list) = read(path)?;
        Ok(JsonlBank::from_entries(header, list, &path.display().to_string(), cfg))
    }

    /// A bank held in memory from entries already read (or being built).
    pub fn from_entries(header: Header, list: Vec<Entry>, source: &str, cfg: &MemoryConfig) -> JsonlBank {
        let mut index = Index::new(cfg);
        for e in list.iter().filter(|e| retrievable(e, cfg)) {
            index.insert(&e.id, &e.features);
        }
        let hash = content_hash(list.iter().filter(|e| retrievable(e, cfg)));
        let entries = list.into_iter().map(|e| (e.id.clone(), e)).collect();
        JsonlBank { header, path: source.to_string(), entries, index, cfg: cfg.clone(), hash }
    }

    pub fn len(&self) -> usize {
        self.entries.len()
    }

    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }
}

impl Retriever for JsonlBank {
    fn retrieve(&self, features: &Features) -> Vec<Retrieved> {
        self.index
            .query_sided(features, self.cfg.k)
            .into_iter()
            .enumerate()
            .filter_map(|(i, h)| {
                self.entries.get(&h.id).map(|e| Retrieved {
                    entry: e.clone(),
                    distance: h.distance,
                    rank: i as u32 + 1,
                    mirrored: h.mirrored,
                })
            })
            .collect()
    }

    fn info(&self) -> BankInfo {
        BankInfo {
            id: self.header.bank_id.clone(),
            entries: self.entries.len(),
            retrievable: self.index.len(),
            content_hash: self.hash.clone(),
            source: self.path.clone(),
        }
    }

    fn key(&self) -> crosswalk_base::observe::Key {
        self.cfg.key
    }
}
