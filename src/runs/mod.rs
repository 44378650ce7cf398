//! What runs episodes, many at a time, and what is made of them: results and their
//! intervals, shards, the review queue, curation, batches and bank builds, training, the
//! reference experiments, the benchmarks and the ego-only gate.
//!
//! The modules are re-exported at the crate root (`crate::report`); their layers are in
//! `src/lib.rs`.

pub mod batch;
pub mod bench;
pub mod curation;
pub mod curve;
pub mod experiments;
pub mod gate;
pub mod report;
pub mod review;
pub mod shard;
pub mod train;
