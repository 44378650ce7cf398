//! Benchmarks that print figures (`crosswalk bench`): SUMO steps per second through the
//! real step path, the non-LLM work of one decision, the model's decisions, and the
//! memory bank.

mod decision;
mod llm;
mod memory;
mod steps;

pub use decision::*;
pub use llm::*;
pub use memory::*;
pub use steps::*;
