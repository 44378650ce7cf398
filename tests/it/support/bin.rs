//! The crosswalk binary as the tests run it, the repository as its data folder, and
//! scratch folders: every test file starts the binary and makes its folders through here.

#![allow(dead_code)]

use std::path::Path;
use std::process::{Command, Output};

/// The repository: the data folder (scenarios/, prompts/, net/, memory_store/).
pub const ROOT: &str = env!("CARGO_MANIFEST_DIR");
/// The binary cargo built for these tests.
pub const BIN: &str = env!("CARGO_BIN_EXE_crosswalk");
/// Variables that would make a batch run one shard of itself (`--shard`'s defaults).
pub const SHARD_VARS: [&str; 4] = ["SLURM_ARRAY_TASK_ID", "SLURM_ARRAY_TASK_COUNT", "JOB_COMPLETION_INDEX", "CROSSWALK_SHARDS"];

/// The binary with the repository as its data folder (`CROSSWALK_HOME`), and none of the
/// outer environment's shard variables (a test run under Slurm must not shard its grids).
pub fn crosswalk() -> Command {
    let mut c = Command::new(BIN);
    c.env("CROSSWALK_HOME", ROOT);
    for k in SHARD_VARS {
        c.env_remove(k);
    }
    c
}

/// Run the binary with `args` in `cwd` and wait for it.
pub fn run_in(cwd: &Path, args: &[&str]) -> Output {
    crosswalk().args(args).current_dir(cwd).output().expect("the crosswalk binary runs")
}

/// Standard output and standard error as text.
pub fn text(o: &Output) -> (String, String) {
    (String::from_utf8_lossy(&o.stdout).into_owned(), String::from_utf8_lossy(&o.stderr).into_owned())
}

/// A scratch folder, removed when dropped.
pub fn scratch() -> tempfile::TempDir {
    tempfile::Builder::new().prefix("crosswalk-test-").tempdir().expect("a scratch folder")
}
