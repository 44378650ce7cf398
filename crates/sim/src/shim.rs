//! Where the libsumo backend's shim is: the shared object build.rs compiles from
//! `libsumo_shim.cpp`, looked up without opening it.

use std::path::{Path, PathBuf};

/// The libsumo backend's shim, as build.rs names it.
pub const SHIM_FILE: &str = "libcrosswalk_libsumo.so";

/// Where build.rs put the shim; empty when it could not build it.
const BUILT_SHIM: &str = env!("CROSSWALK_LIBSUMO_SHIM");

/// Why there is no libsumo shim to load.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ShimError {
    #[error("CROSSWALK_LIBSUMO names {}, which is not a file", .0.display())]
    NotAFile(PathBuf),
    #[error("this crosswalk was built without the libsumo backend: {missing}{}; put the shim there or name it with CROSSWALK_LIBSUMO", none_beside(.beside))]
    NotBuilt { missing: String, beside: Option<PathBuf> },
    #[error("the libsumo shim built with this crosswalk ({built}) is not there (a binary copied away from its build){}; put the shim there or name it with CROSSWALK_LIBSUMO", none_beside(.beside))]
    Moved { built: String, beside: Option<PathBuf> },
}

fn none_beside(beside: &Option<PathBuf>) -> String {
    beside.as_ref().map(|p| format!(", and there is none beside it ({})", p.display())).unwrap_or_default()
}

/// The libsumo backend's shim: `$CROSSWALK_LIBSUMO` if set (and then only that), else
/// [`SHIM_FILE`] beside the executable (a binary installed or copied with its shim), else
/// where build.rs put it. Err says why there is none. Only looked up, not opened: opening
/// it loads SUMO's library, which a process that does not run libsumo should not pay for.
pub fn libsumo_shim() -> Result<PathBuf, ShimError> {
    if let Some(p) = std::env::var_os("CROSSWALK_LIBSUMO") {
        let p = PathBuf::from(p);
        return if p.is_file() { Ok(p) } else { Err(ShimError::NotAFile(p)) };
    }
    let beside = std::env::current_exe().ok().and_then(|e| e.parent().map(|d| d.join(SHIM_FILE)));
    if let Some(p) = beside.as_ref().filter(|p| p.is_file()) {
        return Ok(p.clone());
    }
    if !BUILT_SHIM.is_empty() && Path::new(BUILT_SHIM).is_file() {
        return Ok(PathBuf::from(BUILT_SHIM));
    }
    Err(if BUILT_SHIM.is_empty() {
        let missing = option_env!("CROSSWALK_LIBSUMO_MISSING").unwrap_or("the shim was not built").to_string();
        ShimError::NotBuilt { missing, beside }
    } else {
        ShimError::Moved { built: BUILT_SHIM.to_string(), beside }
    })
}
