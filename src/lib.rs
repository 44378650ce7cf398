//! crosswalk: an LLM drives a car in SUMO past pedestrians.
//!
//! The pure core (world, geometry, observe, prompt, parser, action, planner, metrics,
//! episode) takes data and returns data; the simulator, the policies' servers and files
//! live at the edge behind small traits (`sim::Simulator`, `policy::Policy`,
//! `session::Recorder`).

pub mod action;
pub mod config;
pub mod geometry;
pub mod observe;
pub mod parser;
pub mod planner;
pub mod process;
pub mod prompt;
pub mod scenario;
pub mod sim;
pub mod world;
pub mod episode;
pub mod curation;
pub mod metrics;
pub mod policy;
pub mod session;
pub mod assets;
pub mod batch;
pub mod bench;
pub mod report;
pub mod stats;
pub mod llm;
pub mod memory;
pub mod tui;
pub mod learn;
pub mod experiments;
pub mod shard;
