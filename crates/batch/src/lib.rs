//! What runs episodes, many at a time, and what is made of them: results and their
//! intervals, shards, the review queue, batches and bank builds, training, the
//! reference experiments, the benchmarks and the ego-only gate.
//!
//! Layers, top to bottom; a module uses only modules on the lines below its own
//! (tests/it/layers.rs checks it):
//!
//! - experiments, bench, gate, curve — the reference table, the benchmarks, the ego-only gate, the bank-size curve
//! - batch, train — what runs episodes: batches and bank builds, training
//! - shard, review — a grid split over cluster jobs and merged back; what a batch's results say needs a look
//! - report — results files, tables and intervals
//! - version — the code version manifests record

pub mod batch;
pub mod bench;
pub mod curve;
pub mod experiments;
pub mod gate;
pub mod report;
pub mod review;
pub mod shard;
pub mod train;
pub mod version;
