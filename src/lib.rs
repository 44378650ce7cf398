//! crosswalk: an LLM drives a car in SUMO past pedestrians.
//!
//! The pure core (world, geometry, observe, prompt, parser, action, planner, metrics, the
//! decision step and the episode) takes data and returns data; the simulator, the
//! policies' servers and files live at the edge behind small traits (`sim::Simulator`,
//! `policy::Policy`, `session::Recorder`, `memory::Retriever`).
//!
//! Layers, top to bottom. A module uses only modules on the lines below its own, never one
//! on its own line or above (tests/layers.rs checks it):
//!
//! - ops — the workflows the commands run, over typed options: set-up, live curation, audit, experiments, banks
//! - experiments, bench, gate — the reference table, the benchmarks, the ego-only gate
//! - tui — the curation screen's terminal side
//! - curation, batch, train — what runs episodes: curation, batches and bank builds, training
//! - shard, review — a grid split over cluster jobs and merged back; what a batch's results say needs a look
//! - report — results files, tables and intervals
//! - episode — the closed loop: simulator, decision step, planner, metrics, session
//! - decide — the decision step: retrieve, render, ask, parse, record
//! - policy — rules, model servers, replays, trained networks
//! - session — the audit trail of a run
//! - sim — SUMO over TraCI, and the in-memory simulator
//! - scenario, planner — scripted pedestrians and traffic; the kinematic planner
//! - config — every parameter, from TOML
//! - memory, llm, learn — the memory bank; model-server clients; the baselines' encoding and networks
//! - prompt, metrics, parser — prompt layouts; episode metrics; answer text to action
//! - observe — what the driver sees, and the memory features
//! - record, geometry — the record types sessions, memory and curation share; footprints and TTC
//! - action, world, stats, process, assets, error — the ground floor

pub mod ops;

pub mod bench;
pub mod experiments;
pub mod gate;

pub mod tui;

pub mod batch;
pub mod curation;
pub mod train;

pub mod review;
pub mod shard;

pub mod report;

pub mod episode;

pub mod decide;

pub mod policy;

pub mod session;

pub mod sim;

pub mod planner;
pub mod scenario;

pub mod config;

pub mod learn;
pub mod llm;
pub mod memory;

pub mod metrics;
pub mod parser;
pub mod prompt;

pub mod observe;

pub mod geometry;
pub mod record;

pub mod action;
pub mod assets;
pub mod error;
pub mod process;
pub mod stats;
pub mod world;
