//! Builds the libsumo shim (src/libsumo_shim.cpp) against the installed SUMO headers
//! and libsumocpp, or records why it could not.

use std::process::Command;

fn main() {
    libsumo_shim();
}

/// The shim as a shared object in OUT_DIR, opened at run time only by the libsumo backend
/// (linking SUMO into every crosswalk process would cost each start some 0.1 s and 70 MB).
/// `CROSSWALK_LIBSUMO_SHIM` is its path, or empty with `CROSSWALK_LIBSUMO_MISSING` saying why.
fn libsumo_shim() {
    let src = "src/libsumo_shim.cpp";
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
