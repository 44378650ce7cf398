//! Records the code version (git commit, and whether the tree had changes) so that
//! shards of one grid can be checked to come from the same build.

use std::process::Command;

fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git").args(args).output().ok()?;
    out.status.success().then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

fn main() {
    // This crate lies two folders below the repository (crates/batch).
    for watched in ["../../.git/HEAD", "../../.git/index", "../../.git/refs", "../../src", "../../crates"] {
        println!("cargo:rerun-if-changed={watched}");
    }
    let version = std::env::var("CARGO_PKG_VERSION").unwrap_or_default();
    let build = match git(&["rev-parse", "--short=12", "HEAD"]) {
        Some(commit) => {
            let dirty = git(&["status", "--porcelain", "--untracked-files=no", "--", ":/src", ":/crates", ":/Cargo.toml", ":/Cargo.lock"])
                .is_some_and(|s| !s.is_empty());
            format!("{version}+{commit}{}", if dirty { ".dirty" } else { "" })
        }
        None => version,
    };
    println!("cargo:rustc-env=CROSSWALK_BUILD={build}");
}
