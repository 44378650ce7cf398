//! The ground floor: plain types and pure functions — the action, the world and what the
//! driver sees of it, footprints and TTC, the prompt, the answer parser, episode metrics,
//! and the records sessions, memory and curation share. Nothing here runs a simulator or
//! calls a server.
//!
//! The modules are re-exported at the crate root (`crate::action`); their layers are in
//! `src/lib.rs`.

pub mod action;
pub mod assets;
pub mod error;
pub mod geometry;
pub mod metrics;
pub mod observe;
pub mod parser;
pub mod process;
pub mod prompt;
pub mod record;
pub mod stats;
pub mod world;
