//! Records the code version (git commit, and whether the tree had changes) so that
//! shards of one grid can be checked to come from the same build; builds the libsumo shim
//! (src/decision/sim/libsumo_shim.cpp) against the installed SUMO headers and libsumocpp,
//! or records why it could not.

use std::process::Command;

fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git").args(args).output().ok()?;
    out.status.success().then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

fn main() {
    println!("cargo:rerun-if-changed=.git/HEAD");
    println!("cargo:rerun-if-changed=.git/index");
    println!("cargo:rerun-if-changed=.git/refs");
    println!("cargo:rerun-if-changed=src");
    let version = std::env::var("CARGO_PKG_VERSION").unwrap_or_default();
    let build = match git(&["rev-parse", "--short=12", "HEAD"]) {
        Some(commit) => {
            let dirty = git(&["status", "--porcelain", "--untracked-files=no", "--", "src", "Cargo.toml", "Cargo.lock"])
                .is_some_and(|s| !s.is_empty());
            format!("{version}+{commit}{}", if dirty { ".dirty" } else { "" })
        }
        None => version,
    };
    println!("cargo:rustc-env=CROSSWALK_BUILD={build}");
    libsumo_shim();
}

/// The shim as a shared object in OUT_DIR, opened at run time only by the libsumo backend
/// (linking SUMO into every crosswalk process would cost each start some 0.1 s and 70 MB).
/// `CROSSWALK_LIBSUMO_SHIM` is its path, or empty with `CROSSWALK_LIBSUMO_MISSING` saying why.
fn libsumo_shim() {
    let src = "src/decision/sim/libsumo_shim.cpp";
    println!("cargo:rerun-if-changed={src}");
    println!("cargo:rerun-if-env-changed=SUMO_INCLUDE");
    let include = std::env::var("SUMO_INCLUDE").unwrap_or_else(|_| "/usr/include".into());
    let out = std::path::PathBuf::from(std::env::var("OUT_DIR").unwrap_or_default()).join("libcrosswalk_libsumo.so");
    let why = if !std::path::Path::new(&include).join("libsumo/libsumo.h").is_file() {
        Some(format!("no libsumo headers in {include} (install the Debian package sumo, or set SUMO_INCLUDE)"))
    } else {
        let cxx = std::env::var("CXX").unwrap_or_else(|_| "c++".into());
        let built = Command::new(&cxx)
            .args(["-O2", "-std=c++17", "-shared", "-fPIC", "-I", &include, src, "-o"])
            .arg(&out)
            .arg("-lsumocpp")
            .output();
        match built {
            Ok(o) if o.status.success() => None,
            Ok(o) => Some(format!("{cxx} could not build {src}: {}", String::from_utf8_lossy(&o.stderr).lines().next().unwrap_or(""))),
            Err(e) => Some(format!("no C++ compiler ({cxx}): {e}")),
        }
    };
    match why {
        None => println!("cargo:rustc-env=CROSSWALK_LIBSUMO_SHIM={}", out.display()),
        Some(why) => {
            println!("cargo:warning=the libsumo backend is not built: {why}");
            println!("cargo:rustc-env=CROSSWALK_LIBSUMO_SHIM=");
            println!("cargo:rustc-env=CROSSWALK_LIBSUMO_MISSING={why}");
        }
    }
}
