//! `crosswalk experiments`: the grid of the reference experiments (Exp 1–4) with the
//! available models, memory off and on, and the RL baselines; one row per reference cell
//! with our value, its 95% interval and the reference value, a latency table, and SVG
//! plots.
mod cost;
mod plan;
mod reference;
mod regroup;
mod run;
mod tables;

pub use cost::*;
pub use plan::*;
pub use reference::*;
pub use regroup::*;
pub use run::*;
pub use tables::{plot_metric, plot_trajectories, write_outputs, write_tables};
