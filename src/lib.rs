//! crosswalk: an LLM drives a car in SUMO past pedestrians.
//!
//! The pure core (world, geometry, observe, prompt, parser, action, planner, metrics,
//! episode) takes data and returns data; the simulator, the policies' servers and files
//! live at the edge behind small traits (`sim::Simulator`, `policy::Policy`,
//! `session::Recorder`).

pub mod action;
pub mod assets;
pub mod batch;
pub mod bench;
pub mod config;
pub mod curation;
pub mod episode;
pub mod experiments;
pub mod geometry;
pub mod learn;
pub mod llm;
pub mod memory;
pub mod metrics;
pub mod observe;
pub mod parser;
pub mod planner;
pub mod policy;
pub mod process;
pub mod prompt;
pub mod report;
pub mod scenario;
pub mod session;
pub mod shard;
pub mod sim;
pub mod stats;
pub mod tui;
pub mod world;
