//! The simulator: a small trait the episode loop drives, SUMO behind it (over TraCI, or
//! libsumo through a C++ shim, in this process or a worker), an in-memory one for tests
//! that need no SUMO, the road networks SUMO is given, and the scripted scenarios it
//! plays.
//!
//! Layers, top to bottom; a module uses only modules on the lines below its own
//! (tests/it/layers.rs checks it):
//!
//! - worker — libsumo in a worker process, stepped over a pipe
//! - libsumo — SUMO's library through the shim
//! - sumo, opendrive — SUMO over TraCI; an OpenDRIVE road converted by netconvert once, cached
//! - network, route, pipe, traci — the networks and routes SUMO loads; the ego's route through a network file, in its frame; the worker's pipe; the TraCI wire
//! - simulator — the trait the episode loop drives, its start and step report, its errors; an in-memory one
//! - scenario, config — scripted pedestrians and traffic; the `[sumo]` parameters
//! - shim — where the libsumo shim is

pub mod config;
pub mod libsumo;
pub mod network;
pub mod opendrive;
pub mod pipe;
pub mod route;
pub mod scenario;
pub mod shim;
pub mod simulator;
pub mod sumo;
pub mod traci;
pub mod worker;

use crate::config::{Backend, SimConfig};

pub use libsumo::LibsumoSim;
pub use simulator::{EpisodeStart, FreeSim, SimError, Simulator, StepReport, PARKED_PREFIX};
pub use sumo::{Placement, SumoSim, SumoVehicle};
pub use worker::WorkerSim;

/// The simulator the config names: SUMO's library in this process (libsumo, headless
/// only) or a sumo process over TraCI (sumo-gui always).
pub fn launch(config: &SimConfig, net_dir: &std::path::Path, gui: bool) -> Result<Box<dyn Simulator>, SimError> {
    match config.sumo.headless_backend() {
        Backend::Libsumo if !gui => Ok(Box::new(LibsumoSim::launch(config, net_dir)?)),
        _ => Ok(Box::new(SumoSim::launch(config, net_dir, gui)?)),
    }
}

/// As [`launch`], headless, with libsumo in a worker process: for a screen that SUMO's own
/// output must not reach and whose operator's work a crash inside SUMO must not end (the
/// curation screen).
pub fn launch_apart(config: &SimConfig, net_dir: &std::path::Path) -> Result<Box<dyn Simulator>, SimError> {
    match config.sumo.headless_backend() {
        Backend::Libsumo => Ok(Box::new(WorkerSim::launch(config, net_dir)?)),
        _ => Ok(Box::new(SumoSim::launch(config, net_dir, false)?)),
    }
}

/// A simulator's version without the backend it ran through: `SUMO 1.15.0 (TraCI API 20)`
/// and `SUMO 1.15.0 (libsumo, API 20)` are both `SUMO 1.15.0 (API 20)`.
pub fn sumo_version(simulator: &str) -> String {
    simulator.replace("(TraCI API ", "(API ").replace("(libsumo, API ", "(API ")
}

/// A simulator for batch worker `worker`: with `spread`, the workers' SUMO instances
/// (and their client threads) are pinned round-robin over the cores this process may
/// use (number the workers of all shards on a node together, so that shards started
/// at once do not share a core).
pub fn launch_worker(config: &SimConfig, net_dir: &std::path::Path, worker: usize, spread: bool) -> Result<Box<dyn Simulator>, SimError> {
    let mut config = config.clone();
    if spread && config.sumo.pin_core.is_none() {
        let cores = crosswalk_base::process::allowed_cores();
        if !cores.is_empty() {
            config.sumo.pin_core = Some(cores[worker % cores.len()]);
        }
    }
    if config.sumo.headless_backend() == Backend::Libsumo {
        return WorkerSim::launch(&config, net_dir).map(|s| Box::new(s) as Box<dyn Simulator>);
    }
    SumoSim::launch(&config, net_dir, false).map(|s| Box::new(s) as Box<dyn Simulator>)
}
