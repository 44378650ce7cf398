//! Where the data the program reads at run time lives: `scenarios/`, `prompts/` and `net/`.
//! Looked up in `$CROSSWALK_HOME`, then the current folder, then beside the executable
//! (a build inside the repository), then the source tree it was built from.

use std::path::{Path, PathBuf};

fn has_assets(dir: &Path) -> bool {
    dir.join("scenarios").is_dir() && dir.join("prompts").is_dir() && dir.join("net").is_dir()
}

pub fn data_dir() -> PathBuf {
    if let Some(home) = std::env::var_os("CROSSWALK_HOME") {
        return PathBuf::from(home);
    }
    if let Ok(cwd) = std::env::current_dir() {
        if has_assets(&cwd) {
            return cwd;
        }
    }
    if let Ok(exe) = std::env::current_exe() {
        if let Some(found) = exe.ancestors().skip(1).find(|d| has_assets(d)) {
            return found.to_path_buf();
        }
    }
    // This crate lies two folders below the repository: crates/base.
    Path::new(env!("CARGO_MANIFEST_DIR")).ancestors().nth(2).map(Path::to_path_buf).unwrap_or_default()
}
