//! One decision and one episode, over the capabilities' traits (`crosswalk_sim::Simulator`,
//! `crosswalk_memory::Retriever`): the kinematic planner, the policies (rules, model servers,
//! replays, trained networks), the session record, the decision step and the closed loop.
//!
//! Layers, top to bottom; a module uses only modules on the lines below its own
//! (tests/it/layers.rs checks it):
//!
//! - episode — the closed loop: simulator, decision step, planner, metrics, session
//! - case — an OpenSCENARIO test case as an episode's world
//! - decide, keyed_scene — the decision step: retrieve, render, ask, parse, record; the scene a memory key describes, and the expert in it
//! - policy — rules, model servers, replays, trained networks
//! - session — the audit trail of a run
//! - planner — the kinematic planner
//! - config — every parameter, from TOML: the episode's, and each capability's part

pub mod case;
pub mod config;
pub mod decide;
pub mod episode;
pub mod keyed_scene;
pub mod planner;
pub mod policy;
pub mod session;
