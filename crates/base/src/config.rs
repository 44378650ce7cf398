//! Parameters more than one capability reads: the ego vehicle's (the planner drives it,
//! the simulator places it), and where in a file a parse error is.

use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EgoConfig {
    pub length: f64,
    pub width: f64,
    /// Start position of the footprint centre, metres.
    pub start_x: f64,
    /// SUMO lane index to start on.
    pub start_lane: i32,
    pub start_speed: f64,
    pub speed_limit: f64,
    /// Largest acceleration and braking, m/s².
    pub a_max: f64,
    /// Heading gain per step toward the target heading.
    pub k_theta: f64,
    /// Look-ahead distance for lane changes: the target heading aims at the target lane
    /// centre this far ahead, metres.
    pub lane_change_lookahead: f64,
}

impl Default for EgoConfig {
    fn default() -> Self {
        EgoConfig {
            length: 4.5,
            width: 1.8,
            start_x: 5.0,
            start_lane: 2,
            start_speed: 8.0,
            speed_limit: 13.89,
            a_max: 3.0,
            k_theta: 0.3,
            lane_change_lookahead: 12.0,
        }
    }
}

/// 1-based line and column of a byte offset.
pub fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let offset = offset.min(text.len());
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let column = before.rfind('\n').map_or(offset, |i| offset - i - 1) + 1;
    (line, column)
}
