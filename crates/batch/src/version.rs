//! The code version every manifest records and `crosswalk --version` prints: the package
//! version and the git commit it was built from, `.dirty` when the tree had changes
//! (build.rs reads it), so that shards of one grid can be checked to come from one build.

/// The code version: the package version and the git commit it was built from.
pub const BUILD: &str = env!("CROSSWALK_BUILD");
