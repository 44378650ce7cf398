//! ASAM OpenSCENARIO (1.x XML) read into test cases: parameter declarations with their
//! `${…}` expressions and value constraints, catalogs and catalog references with their
//! parameter assignments, the entities with their boxes and performance, the road file, the
//! init and the story's actions, and `ParameterValueDistribution` files expanded into
//! concrete cases. Enough for the Euro NCAP suite's straight-road VRU tests; an element it
//! does not support is refused with the file, line and element named, never skipped.
//!
//! Layers, top to bottom; a module uses only modules on the lines below its own
//! (tests/it/layers.rs checks it):
//!
//! - suite — a folder of scenario and variation files, read into cases
//! - scenario, distribution — one scenario with its parameters set; variation files
//! - entity — what each entity is, its box and performance
//! - catalog — catalogs and their entries
//! - params — parameter declarations, overrides and constraints
//! - odr — the OpenDRIVE roads, far enough to place a lane position
//! - expr, xml — `${…}` expressions; a file's XML tree and the error that names a line

pub mod catalog;
pub mod distribution;
pub mod entity;
pub mod expr;
pub mod odr;
pub mod params;
pub mod scenario;
pub mod suite;
pub mod xml;

pub use expr::Value;
pub use scenario::{Clothoid, Position, Scenario, StoryAction, Trajectory, Trigger};
pub use suite::{SuiteFile, TestCase};
pub use xml::XoscError;
