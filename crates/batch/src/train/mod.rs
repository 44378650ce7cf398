//! Training the reinforcement-learning baselines over the same decision loop on real SUMO:
//! the learning environment (one step is one decision) and the training loop.

pub mod agent;
pub mod env;
