//! The scenario catalogue: a folder of TOML files, by name.

use super::{Scenario, ScenarioError};
use std::path::{Path, PathBuf};

/// The scenario catalogue: a folder of TOML files.
#[derive(Debug, Clone)]
pub struct Catalog {
    pub dir: PathBuf,
}

impl Catalog {
    pub fn new(dir: impl Into<PathBuf>) -> Catalog {
        Catalog { dir: dir.into() }
    }

    /// Names of the scenarios in the catalogue, sorted.
    pub fn names(&self) -> Vec<String> {
        let mut names: Vec<String> = std::fs::read_dir(&self.dir)
            .into_iter()
            .flatten()
            .flatten()
            .filter_map(|e| {
                let p = e.path();
                (p.extension()? == "toml").then(|| p.file_stem()?.to_str().map(String::from)).flatten()
            })
            .collect();
        names.sort();
        names
    }

    /// A scenario by catalogue name, or by path to a TOML file.
    pub fn resolve(&self, name_or_path: &str) -> Result<Scenario, ScenarioError> {
        let as_path = Path::new(name_or_path);
        if name_or_path.ends_with(".toml") || name_or_path.contains('/') {
            return Scenario::load(as_path);
        }
        let file = self.dir.join(format!("{name_or_path}.toml"));
        if file.is_file() {
            return Scenario::load(&file);
        }
        Err(ScenarioError::Unknown { name: name_or_path.into(), known: self.names() })
    }
}
