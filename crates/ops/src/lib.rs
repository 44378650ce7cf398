//! The workflows the commands run, as library functions over typed options (as cargo's
//! `ops`): the set-up every command starts from, the live curation session, opening an
//! audit, a batch, the ego-only gate, the experiments grid, and the bank commands. `src/cli/` maps arguments
//! onto these and prints what they return.

pub mod audit;
pub mod bank;
pub mod batch;
pub mod bench;
pub mod config;
pub mod curate;
pub mod curve;
pub mod experiments;
pub mod gate;
pub mod merge;
pub mod ncap;
pub mod run;
pub mod scenarios;
pub mod setup;
pub mod train;
pub mod worker;

pub use setup::{PolicyOptions, Setup, SetupOptions};
