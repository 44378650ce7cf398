//! Errors and exit codes. Every error type of the crate says what it is ([`Classify`]):
//! bad input — a file, a flag, a spec, a config the user gave (exit 2) — or a failure of
//! something that should have worked — SUMO, a model server, the disk (exit 1). A command
//! returns [`Error`], which carries that kind from where the error was made; `main` maps
//! it to the exit code without looking inside.

use std::fmt;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// The user's input is wrong: exit 2.
    BadInput,
    /// Something failed: exit 1.
    Failure,
}

impl Kind {
    pub fn exit_code(self) -> u8 {
        match self {
            Kind::BadInput => 2,
            Kind::Failure => 1,
        }
    }
}

/// Says whether an error is bad input or a failure.
pub trait Classify {
    fn kind(&self) -> Kind;
}

/// Bad input told in a sentence: a flag, a spec, a range or a field the user gave.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct BadInput(pub String);

impl Classify for BadInput {
    fn kind(&self) -> Kind {
        Kind::BadInput
    }
}

/// An error with its kind and the chain of what was being done.
pub struct Error {
    kind: Kind,
    inner: anyhow::Error,
}

pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    /// Bad input, told in a sentence (a flag out of range, a missing file).
    pub fn bad_input(message: impl fmt::Display) -> Error {
        Error { kind: Kind::BadInput, inner: anyhow::anyhow!("{message}") }
    }

    /// A failure, told in a sentence.
    pub fn failure(message: impl fmt::Display) -> Error {
        Error { kind: Kind::Failure, inner: anyhow::anyhow!("{message}") }
    }

    pub fn kind(&self) -> Kind {
        self.kind
    }

    /// The output was a pipe its reader closed (`crosswalk bank list | head -1`): not an
    /// error to report.
    pub fn is_broken_pipe(&self) -> bool {
        self.inner.chain().any(|c| c.downcast_ref::<std::io::Error>().is_some_and(|e| e.kind() == std::io::ErrorKind::BrokenPipe))
    }

    /// Say what was being done; the kind stays.
    pub fn context(self, context: impl fmt::Display + Send + Sync + 'static) -> Error {
        Error { kind: self.kind, inner: self.inner.context(context) }
    }
}

impl<E: Classify + std::error::Error + Send + Sync + 'static> From<E> for Error {
    fn from(e: E) -> Error {
        Error { kind: e.kind(), inner: e.into() }
    }
}

impl fmt::Display for Error {
    /// The whole chain, outermost first ("cannot write X: No space left on device"); a
    /// cause the message before it already ends with (an error that writes its source into
    /// its own message) is not repeated.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut told = String::new();
        for cause in self.inner.chain().map(|c| c.to_string()) {
            if told.ends_with(&cause) {
                continue;
            }
            if !told.is_empty() {
                told.push_str(": ");
            }
            told.push_str(&cause);
        }
        f.write_str(&told)
    }
}

impl fmt::Debug for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:?} ({:?})", self.inner, self.kind)
    }
}

/// `context` / `with_context` on any result whose error converts into [`Error`].
pub trait Context<T> {
    fn context(self, context: impl fmt::Display + Send + Sync + 'static) -> Result<T>;
    fn with_context<C: fmt::Display + Send + Sync + 'static>(self, context: impl FnOnce() -> C) -> Result<T>;
}

impl<T, E: Into<Error>> Context<T> for std::result::Result<T, E> {
    fn context(self, context: impl fmt::Display + Send + Sync + 'static) -> Result<T> {
        self.map_err(|e| e.into().context(context))
    }

    fn with_context<C: fmt::Display + Send + Sync + 'static>(self, context: impl FnOnce() -> C) -> Result<T> {
        self.map_err(|e| e.into().context(context()))
    }
}

/// The disk and the operating system fail; they are not the user's input.
impl Classify for std::io::Error {
    fn kind(&self) -> Kind {
        Kind::Failure
    }
}

impl Classify for serde_json::Error {
    fn kind(&self) -> Kind {
        Kind::Failure
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, thiserror::Error)]
    #[error("bad flag")]
    struct Bad;
    impl Classify for Bad {
        fn kind(&self) -> Kind {
            Kind::BadInput
        }
    }

    #[test]
    fn the_kind_survives_context_and_the_chain_is_shown() {
        let r: std::result::Result<(), Bad> = Err(Bad);
        let e = r.context("reading --x").unwrap_err();
        assert_eq!(e.kind().exit_code(), 2);
        assert_eq!(e.to_string(), "reading --x: bad flag");
        let io: std::result::Result<(), std::io::Error> = Err(std::io::Error::other("disk full"));
        let e = io.with_context(|| "cannot write f").unwrap_err();
        assert_eq!((e.kind(), e.to_string().as_str()), (Kind::Failure, "cannot write f: disk full"));
        assert_eq!(Error::bad_input("no").kind(), Kind::BadInput);
    }

    #[derive(Debug, thiserror::Error)]
    #[error("cannot read {path}: {source}")]
    struct Read {
        path: String,
        #[source]
        source: std::io::Error,
    }
    impl Classify for Read {
        fn kind(&self) -> Kind {
            Kind::BadInput
        }
    }

    #[test]
    fn an_os_error_is_said_once() {
        let e: Error = Read { path: "x.toml".into(), source: std::io::Error::from(std::io::ErrorKind::NotFound) }.into();
        assert_eq!(e.to_string(), "cannot read x.toml: entity not found");
        let e = e.context("loading the config");
        assert_eq!(e.to_string(), "loading the config: cannot read x.toml: entity not found");
    }
}
