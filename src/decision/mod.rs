//! One decision and one episode: the memory bank, model-server clients and trained
//! networks; the config; scripted scenarios and the planner; the simulator; sessions; the
//! policies; the decision step; the closed loop.
//!
//! The modules are re-exported at the crate root (`crate::memory`); their layers are in
//! `src/lib.rs`.

pub mod config;
pub mod decide;
pub mod episode;
pub mod learn;
pub mod llm;
pub mod memory;
pub mod planner;
pub mod policy;
pub mod scenario;
pub mod session;
pub mod sim;
