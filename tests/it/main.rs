//! The integration tests, one binary (cargo's `tests/it/main.rs` layout): a module a file,
//! sharing `support` and one link of every crate, where a binary a file compiled `support`
//! and linked the workspace once each. The tool-bound tests sit in `needs_*` and `measure`
//! modules and are `#[ignore]`d for a plain `cargo test` (CONTRIBUTING.md, "Test tiers").

mod support;

mod bank;
mod cli;
mod curate_live;
mod curation_round;
mod deploy;
mod docs;
mod gate;
mod layers;
mod learn;
mod llm;
mod llm_pool;
mod local_llm;
mod ncap;
mod networks;
mod operator_cost;
mod prompts;
mod screens;
mod shard;
mod slurm;
mod sumo;
mod tui;
