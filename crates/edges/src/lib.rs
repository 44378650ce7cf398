//! The edges and the parameters they take: the simulator (SUMO over TraCI or libsumo, and
//! an in-memory one), the model-server clients, the sled-backed memory bank, the
//! baselines' networks, the config, and the scripted scenarios the simulator plays.
//!
//! Layers, top to bottom; a module uses only modules on the lines below its own
//! (tests/layers.rs checks it):
//!
//! - sim — SUMO over TraCI or libsumo, and the in-memory simulator
//! - scenario — scripted pedestrians and traffic
//! - config — every parameter, from TOML
//! - memory, llm, learn, shim — the memory bank; model-server clients; the baselines' encoding and networks; where the libsumo shim is

pub mod config;
pub mod learn;
pub mod llm;
pub mod memory;
pub mod scenario;
pub mod shim;
pub mod sim;
