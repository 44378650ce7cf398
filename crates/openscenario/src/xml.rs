//! An OpenSCENARIO (or OpenDRIVE) file as read: its text, its XML tree (roxmltree, which
//! keeps each node's place in the text), and the error that names a file, a line and an
//! element.

use std::path::{Path, PathBuf};

/// Why a file does not read as the reader needs it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}:{line}: <{element}>: {message}", file.display())]
pub struct XoscError {
    pub file: PathBuf,
    /// 1-based; 0 where the file itself is the matter (it cannot be read).
    pub line: u32,
    pub element: String,
    pub message: String,
    /// Something this reader does not support (as against a file that is wrong).
    pub unsupported: bool,
}

/// A file the user named, or one it names: their input.
impl crosswalk_base::error::Classify for XoscError {
    fn kind(&self) -> crosswalk_base::error::Kind {
        crosswalk_base::error::Kind::BadInput
    }
}

/// A file's text, kept so that its tree (which borrows it) can be made when wanted.
#[derive(Debug, Clone)]
pub struct Source {
    pub path: PathBuf,
    pub text: String,
}

impl Source {
    /// Read `path`; `wanted_by` says who names it (for the error: "the scenario's
    /// RoadNetwork names …").
    pub fn read(path: &Path, wanted_by: Option<(&Source, roxmltree::Node)>) -> Result<Source, XoscError> {
        let text = std::fs::read_to_string(path).map_err(|e| match wanted_by {
            Some((src, node)) => src.error(node, format!("cannot read {}: {e}", path.display())),
            None => XoscError {
                file: path.to_path_buf(),
                line: 0,
                element: "file".into(),
                message: format!("cannot read it: {e}"),
                unsupported: false,
            },
        })?;
        Ok(Source { path: path.to_path_buf(), text })
    }

    /// Its XML tree; broken XML is an error at its line.
    pub fn parse(&self) -> Result<roxmltree::Document<'_>, XoscError> {
        roxmltree::Document::parse(&self.text).map_err(|e| XoscError {
            file: self.path.clone(),
            line: e.pos().row,
            element: "xml".into(),
            message: format!("not well-formed XML: {e}"),
            unsupported: false,
        })
    }

    /// The line a node starts on.
    pub fn line(&self, node: roxmltree::Node) -> u32 {
        node.document().text_pos_at(node.range().start).row
    }

    pub fn error(&self, node: roxmltree::Node, message: impl Into<String>) -> XoscError {
        XoscError {
            file: self.path.clone(),
            line: self.line(node),
            element: node.tag_name().name().to_string(),
            message: message.into(),
            unsupported: false,
        }
    }

    pub fn unsupported(&self, node: roxmltree::Node, why: impl Into<String>) -> XoscError {
        XoscError { unsupported: true, ..self.error(node, format!("not supported: {}", why.into())) }
    }

    /// A path the file names, relative to the file's folder.
    pub fn beside(&self, named: &str) -> PathBuf {
        self.path.parent().unwrap_or(Path::new(".")).join(named)
    }
}

/// The element children of `node` named `name`.
pub fn children<'a, 'i>(node: roxmltree::Node<'a, 'i>, name: &'a str) -> impl Iterator<Item = roxmltree::Node<'a, 'i>> + 'a {
    node.children().filter(move |c| c.is_element() && c.tag_name().name() == name)
}

/// The first element child of `node` named `name`.
pub fn child<'a, 'i>(node: roxmltree::Node<'a, 'i>, name: &'a str) -> Option<roxmltree::Node<'a, 'i>> {
    children(node, name).next()
}

/// The element children of `node`.
pub fn elements<'a, 'i>(node: roxmltree::Node<'a, 'i>) -> impl Iterator<Item = roxmltree::Node<'a, 'i>> {
    node.children().filter(|c| c.is_element())
}

/// The first descendant of `node` (itself included) named `name`.
pub fn find<'a, 'i>(node: roxmltree::Node<'a, 'i>, name: &str) -> Option<roxmltree::Node<'a, 'i>> {
    node.descendants().find(|d| d.is_element() && d.tag_name().name() == name)
}
