//! The Euro NCAP suite (`crosswalk ncap`): every scenario and variation file of a suite's
//! folder read into its concrete test cases, and why a file is refused.

use crosswalk_base::error::{Error, Result};
use crosswalk_openscenario::suite::{self, SuiteFile};
use std::path::{Path, PathBuf};

/// A suite, read.
pub struct Suite {
    /// The folder its files were found in.
    pub folder: PathBuf,
    pub files: Vec<SuiteFile>,
}

impl Suite {
    /// The cases read, over every file.
    pub fn cases(&self) -> usize {
        self.files.iter().map(|f| f.cases.len()).sum()
    }
}

/// Read every file of the suite at `dir` (the Euro NCAP repository, or a folder of
/// OpenSCENARIO files). A broken file ends the reading with its file and line; a file this
/// reader does not support is listed as refused, with why.
pub fn read(dir: &Path, progress: &mut dyn FnMut(usize, usize, &Path)) -> Result<Suite> {
    if !dir.is_dir() {
        return Err(Error::bad_input(format!(
            "--suite {}: no such folder (clone the Euro NCAP scenarios, vectorgrp/OSC-NCAP-scenarios, and name its folder)",
            dir.display()
        )));
    }
    let paths = suite::files(dir).map_err(|e| Error::bad_input(format!("--suite {}: {e}", dir.display())))?;
    let mut files = Vec::new();
    for (i, p) in paths.iter().enumerate() {
        progress(i, paths.len(), p);
        files.push(suite::read_file(p)?);
    }
    Ok(Suite { folder: suite::folder(dir), files })
}
