//! A bank's errors, and its storage errors in words: an OS error as the OS says it, never
//! its debug form.

use crate::jsonl::BANK_SCHEMA_VERSION;
use std::path::Path;

#[derive(Debug, thiserror::Error)]
pub enum BankError {
    #[error("bank {path} is in use by another process (sled holds its lock); stop that process, or retrieve from an exported JSONL file instead")]
    InUse { path: String },
    #[error("{path} is not a crosswalk bank (no bank metadata); create one with `crosswalk bank new`")]
    NotABank { path: String },
    #[error("no bank at {path}: no such folder; create one with `crosswalk bank new {path}`")]
    NoSuchBank { path: String },
    #[error("{path} is a file, not a bank folder; a JSONL bank is read with --memory {path}, or made a bank with `crosswalk bank import {path} --bank DIR`")]
    FileNotBank { path: String },
    #[error("bank {path} has schema version {found}, newer than this crosswalk ({BANK_SCHEMA_VERSION}); upgrade crosswalk")]
    TooNew { path: String, found: u32 },
    #[error("bank {path} already exists")]
    Exists { path: String },
    #[error("no entry `{id}` in the bank")]
    NoEntry { id: String },
    #[error("entry `{id}` already exists in the bank")]
    Duplicate { id: String },
    #[error("{0}")]
    Invalid(String),
    /// A JSONL bank file read as a bank that does not read.
    #[error(transparent)]
    File(#[from] crate::jsonl::JsonlError),
    #[error("bank {path}: {message}")]
    Storage { path: String, message: String },
    #[error("bank {path} is open to read only (it could not be opened for writing: {why}); nothing was changed")]
    ReadOnly { path: String, why: String },
}

/// A bank or an entry the user named that is not there, or already is: bad input. A bank
/// in use, too new, invalid or failing on disk: a failure.
impl crosswalk_base::error::Classify for BankError {
    fn kind(&self) -> crosswalk_base::error::Kind {
        use crosswalk_base::error::Kind;
        match self {
            BankError::Duplicate { .. }
            | BankError::NoEntry { .. }
            | BankError::NotABank { .. }
            | BankError::NoSuchBank { .. }
            | BankError::FileNotBank { .. }
            | BankError::File(_)
            | BankError::Exists { .. } => Kind::BadInput,
            BankError::InUse { .. }
            | BankError::TooNew { .. }
            | BankError::Invalid(_)
            | BankError::Storage { .. }
            | BankError::ReadOnly { .. } => Kind::Failure,
        }
    }
}

/// A sled error in words: its I/O errors read as the OS says them ("No space left on device
/// (os error 28)"), not as sled's debug form of them.
pub(super) fn sled_words(e: sled::Error) -> String {
    match e {
        sled::Error::Io(io) => {
            let text = io.to_string();
            // sled rewraps some OS errors with their debug text ("Os { code: 28, kind: …").
            let code = text.split("Os { code: ").nth(1).and_then(|r| r.split(',').next()).and_then(|c| c.trim().parse().ok());
            code.map_or(text, |c| std::io::Error::from_raw_os_error(c).to_string())
        }
        sled::Error::Corruption { .. } => "its files are damaged (sled read corrupted data)".to_string(),
        e => e.to_string(),
    }
}

/// An error as a bank's storage error tells it: sled's in words (`sled_words`), the
/// others as they display.
pub(super) trait InWords {
    fn in_words(self) -> String;
}

impl InWords for sled::Error {
    fn in_words(self) -> String {
        sled_words(self)
    }
}

impl InWords for std::io::Error {
    fn in_words(self) -> String {
        self.to_string()
    }
}

impl InWords for serde_json::Error {
    fn in_words(self) -> String {
        self.to_string()
    }
}

impl InWords for String {
    fn in_words(self) -> String {
        self
    }
}

impl InWords for &str {
    fn in_words(self) -> String {
        self.to_string()
    }
}

/// A storage error of the bank at `path`, in words.
pub(super) fn storage_at(path: &Path, e: impl InWords) -> BankError {
    BankError::Storage { path: path.display().to_string(), message: e.in_words() }
}

#[cfg(test)]
mod tests {
    use super::sled_words;

    #[test]
    fn storage_errors_read_in_words() {
        let full = std::io::Error::from_raw_os_error(28);
        assert_eq!(sled_words(sled::Error::Io(full)), "No space left on device (os error 28)");
        // sled rewraps some OS errors with their debug text.
        let rewrapped = std::io::Error::other("Os { code: 28, kind: StorageFull, message: \"No space left on device\" }");
        assert_eq!(sled_words(sled::Error::Io(rewrapped)), "No space left on device (os error 28)");
        let plain = std::io::Error::other("the disk went away");
        assert_eq!(sled_words(sled::Error::Io(plain)), "the disk went away");
    }
}
