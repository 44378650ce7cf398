//! The learning encoding: an observation as the fixed-size vector the trained baselines
//! see — the ego's state, the two most critical pedestrians (relative position, velocity,
//! TTC), and lane occupancy. It imports only the observation and the road.

use crosswalk_base::observe::{Observation, TTC_CAP};
use crosswalk_base::world::Road;

pub const OBS_DIM: usize = 22;

/// The observation vector of an observation (also what a trained policy sees).
pub fn encode(obs: &Observation, road: &Road) -> [f32; OBS_DIM] {
    let mut v = [0f32; OBS_DIM];
    let e = &obs.ego;
    let (lo, hi) = road.road_lane_range();
    v[0] = (e.speed / 15.0) as f32;
    v[1] = (e.y / 8.0) as f32;
    v[2] = e.heading as f32;
    v[3] = if hi > lo { ((obs.ego_lane - lo) as f64 / (hi - lo) as f64) as f32 } else { 0.5 };
    // Pedestrians ahead of the rear, most critical first (lowest TTC, then nearest).
    let mut peds: Vec<_> = obs.pedestrians.iter().filter(|p| p.dx > -e.length).collect();
    peds.sort_by(|a, b| {
        let ka = (a.ttc.unwrap_or(f64::INFINITY), a.dx.abs());
        let kb = (b.ttc.unwrap_or(f64::INFINITY), b.dx.abs());
        ka.0.total_cmp(&kb.0).then(ka.1.total_cmp(&kb.1))
    });
    for (i, p) in peds.iter().take(2).enumerate() {
        let o = 4 + i * 6;
        v[o] = 1.0;
        v[o + 1] = (p.dx / 60.0) as f32;
        v[o + 2] = (p.dy / 8.0) as f32;
        v[o + 3] = (p.vx / 2.0) as f32;
        v[o + 4] = (p.vy / 2.0) as f32;
        v[o + 5] = (p.ttc.unwrap_or(TTC_CAP).min(TTC_CAP) / TTC_CAP) as f32;
    }
    // Lane occupancy: gap to the nearest vehicle ahead and behind in each road lane.
    for (i, lane) in road.road_lanes().take(3).enumerate() {
        let in_lane = obs.vehicles.iter().filter(|x| x.lane == lane.index);
        let ahead = in_lane.clone().filter(|x| x.dx >= 0.0).map(|x| x.dx).fold(60.0, f64::min);
        let behind = in_lane.filter(|x| x.dx < 0.0).map(|x| -x.dx).fold(60.0, f64::min);
        v[16 + i * 2] = (ahead / 60.0) as f32;
        v[17 + i * 2] = (behind / 60.0) as f32;
    }
    v
}
