//! Showing the configuration: every key with its value and where it came from.

use super::setup::{PolicyOptions, Setup};
use crosswalk_base::error::{Context, Result};
use crosswalk_decision::config::{settings, Config, Setting};
use std::path::{Path, PathBuf};

pub struct Shown {
    pub settings: Vec<Setting>,
    /// The data folder the run would read.
    pub data: PathBuf,
}

/// The settings a command would run with, given these flags and this `--config` file.
pub fn show(mut setup: Setup, flags: &PolicyOptions, file: Option<&Path>) -> Result<Shown> {
    setup.options(flags);
    let text = match file {
        Some(p) => Some(std::fs::read_to_string(p).with_context(|| format!("cannot read {}", p.display()))?),
        None => None,
    };
    let from_file = match file {
        Some(p) => Config::load(p)?,
        None => Config::default(),
    };
    Ok(Shown { settings: settings(&setup.config, &from_file, text.as_deref()), data: setup.data })
}
