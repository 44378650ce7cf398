//! crosswalk: an LLM drives a car in SUMO past pedestrians.
//!
//! The pure core (world, geometry, observe, prompt, parser, action, planner, metrics, the
//! decision step and the episode) takes data and returns data; the simulator, the
//! policies' servers and files live at the edge behind small traits (`sim::Simulator`,
//! `policy::Policy`, `session::Recorder`, `memory::Retriever`).
//!
//! Layers, top to bottom. A module uses only modules on the lines below its own, never one
//! on its own line or above (tests/layers.rs checks it). The folders hold consecutive
//! layers: `runs/`, `decision/` and `base/` (their modules are re-exported here, so a path
//! reads `crate::episode`), with `ops/` and `tui/` on top:
//!
//! - ops — the workflows the commands run, over typed options: set-up, live curation, audit, batch, gate, experiments, banks
//! - tui — the curation screen's terminal side
//! - experiments, bench, gate, curve — the reference table, the benchmarks, the ego-only gate, the bank-size curve (runs/)
//! - curation, batch, train — what runs episodes: curation, batches and bank builds, training (runs/)
//! - shard, review — a grid split over cluster jobs and merged back; what a batch's results say needs a look (runs/)
//! - report — results files, tables and intervals (runs/)
//! - episode — the closed loop: simulator, decision step, planner, metrics, session (decision/)
//! - decide — the decision step: retrieve, render, ask, parse, record (decision/)
//! - policy — rules, model servers, replays, trained networks (decision/)
//! - session — the audit trail of a run (decision/)
//! - sim — SUMO over TraCI, and the in-memory simulator (decision/)
//! - scenario, planner — scripted pedestrians and traffic; the kinematic planner (decision/)
//! - config — every parameter, from TOML (decision/)
//! - memory, llm, learn — the memory bank; model-server clients; the baselines' encoding and networks (decision/)
//! - prompt, metrics, parser — prompt layouts; episode metrics; answer text to action (base/)
//! - observe — what the driver sees, and the memory features (base/)
//! - record, geometry — the record types sessions, memory and curation share; footprints and TTC (base/)
//! - action, world, stats, process, assets, error — the ground floor (base/)

pub mod ops;
pub mod tui;

mod base;
mod decision;
mod runs;

pub use runs::{batch, bench, curation, curve, experiments, gate, report, review, shard, train};

pub use decision::{config, decide, episode, learn, llm, memory, planner, policy, scenario, session, sim};

pub use base::{action, assets, error, geometry, metrics, observe, parser, process, prompt, record, stats, world};
