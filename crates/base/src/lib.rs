//! The ground floor: plain types and pure functions — the action, the world and what the
//! driver sees of it, footprints and TTC, the prompt, the answer parser, episode metrics,
//! and the records sessions, memory and curation share. Nothing here runs a simulator or
//! calls a server.
//!
//! Layers, top to bottom; a module uses only modules on the lines below its own
//! (tests/it/layers.rs checks it):
//!
//! - prompt, metrics, parser — prompt layouts; episode metrics; answer text to action
//! - observe — what the driver sees, and the memory features
//! - record, geometry — the record types sessions, memory and curation share; footprints and TTC
//! - action, world, stats, process, assets, error, config — the ground floor
//! - frame — the route frame: along and across the ego's route, and the world

pub mod action;
pub mod assets;
pub mod config;
pub mod error;
pub mod frame;
pub mod geometry;
pub mod metrics;
pub mod observe;
pub mod parser;
pub mod process;
pub mod prompt;
pub mod record;
pub mod stats;
pub mod world;
