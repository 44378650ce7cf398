//! What the reinforcement-learning baselines (DQN, dueling DQN, RPF) are at decision
//! time: the observation encoding and the Q-networks. Training them over episodes is in
//! `train`, above the episode loop; this module imports nothing above `observe`.

pub mod encode;
pub mod mlp;
pub mod net;
