//! The state of the road and its actors at one instant, in the road frame
//! (x east along the road, y north, heading θ in radians counter-clockwise from east).

use serde::{Deserialize, Serialize};

/// One lane of the road, as SUMO reports it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Lane {
    pub index: i32,
    pub y_center: f64,
    pub width: f64,
    pub sidewalk: bool,
}

/// The road section: its lanes (from SUMO's network) and its length.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Road {
    pub edge: String,
    pub length: f64,
    pub lanes: Vec<Lane>,
    /// The whole carriageway (south and north kerb), where it is wider than the lanes of
    /// the ego's edge: a two-way road whose other direction is another SUMO edge.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub carriageway: Option<(f64, f64)>,
    /// The edges the ego's route goes on to past `edge` (through a junction), in order.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub onward: Vec<String>,
    /// Where the route runs in the world, when it is not straight along world x: the frame
    /// every position here is in (x along the route, y across it; `crate::frame`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub path: Option<crate::frame::Path>,
}

impl Road {
    /// The reference road of the design (used by unit tests; the program reads the real
    /// geometry from SUMO).
    pub fn reference() -> Road {
        let lane = |index, y_center, width, sidewalk| Lane { index, y_center, width, sidewalk };
        Road {
            edge: "road".into(),
            length: 200.0,
            lanes: vec![
                lane(0, -5.8, 2.0, true),
                lane(1, -3.2, 3.2, false),
                lane(2, 0.0, 3.2, false),
                lane(3, 3.2, 3.2, false),
                lane(4, 5.8, 2.0, true),
            ],
            carriageway: None,
            onward: vec![],
            path: None,
        }
    }

    /// A road of `edge`'s lanes alone.
    pub fn of_lanes(edge: &str, length: f64, lanes: Vec<Lane>) -> Road {
        Road { edge: edge.into(), length, lanes, carriageway: None, onward: vec![], path: None }
    }

    pub fn road_lanes(&self) -> impl Iterator<Item = &Lane> {
        self.lanes.iter().filter(|l| !l.sidewalk)
    }

    pub fn lane(&self, index: i32) -> Option<&Lane> {
        self.lanes.iter().find(|l| l.index == index)
    }

    /// The lowest and highest road (non-sidewalk) lane index.
    pub fn road_lane_range(&self) -> (i32, i32) {
        let min = self.road_lanes().map(|l| l.index).min().unwrap_or(0);
        let max = self.road_lanes().map(|l| l.index).max().unwrap_or(0);
        (min, max)
    }

    /// The road lane whose centre is nearest to `y`.
    pub fn nearest_road_lane(&self, y: f64) -> Option<&Lane> {
        self.road_lanes().min_by(|a, b| (a.y_center - y).abs().total_cmp(&(b.y_center - y).abs()))
    }

    /// South and north kerb of the carriageway (edges of the outer road lanes, or the
    /// carriageway set for a two-way road).
    pub fn kerbs(&self) -> (f64, f64) {
        if let Some(c) = self.carriageway {
            return c;
        }
        let south = self.road_lanes().map(|l| l.y_center - l.width / 2.0).fold(f64::INFINITY, f64::min);
        let north = self.road_lanes().map(|l| l.y_center + l.width / 2.0).fold(f64::NEG_INFINITY, f64::max);
        (south, north)
    }

    /// Centre of the south and north sidewalk.
    pub fn sidewalk_centers(&self) -> (f64, f64) {
        let ys: Vec<f64> = self.lanes.iter().filter(|l| l.sidewalk).map(|l| l.y_center).collect();
        let (s, n) = self.kerbs();
        let south = ys.iter().copied().filter(|&y| y < s).fold(f64::NAN, f64::max);
        let north = ys.iter().copied().filter(|&y| y > n).fold(f64::NAN, f64::min);
        (if south.is_nan() { s - 1.0 } else { south }, if north.is_nan() { n + 1.0 } else { north })
    }
}

/// The ego vehicle: centre of its footprint, heading, speed, acceleration.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Ego {
    pub x: f64,
    pub y: f64,
    pub heading: f64,
    pub speed: f64,
    pub accel: f64,
    pub length: f64,
    pub width: f64,
}

impl Ego {
    pub fn front_x(&self) -> f64 {
        self.x + self.length / 2.0 * self.heading.cos()
    }
    pub fn rear_x(&self) -> f64 {
        self.x - self.length / 2.0 * self.heading.cos()
    }
    pub fn velocity(&self) -> (f64, f64) {
        (self.speed * self.heading.cos(), self.speed * self.heading.sin())
    }
}

/// A pedestrian's true state, kept by the program (SUMO's read-back for moved persons is
/// unreliable).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Pedestrian {
    pub id: String,
    pub x: f64,
    pub y: f64,
    pub vx: f64,
    pub vy: f64,
    pub radius: f64,
    /// True while the pedestrian has left the sidewalk or is walking a crossing script.
    pub crossing: bool,
    /// Where it stood before it started to cross.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub from_y: Option<f64>,
}

/// A vehicle parked at the kerb: a static obstacle the program keeps (SUMO does not hold
/// it). It can be hit, and it hides what stands behind it from the driver.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Parked {
    pub id: String,
    /// Footprint centre.
    pub x: f64,
    pub y: f64,
    pub length: f64,
    pub width: f64,
}

/// Another vehicle, as SUMO reports it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Vehicle {
    pub id: String,
    pub x: f64,
    pub y: f64,
    pub heading: f64,
    pub speed: f64,
    pub lane: i32,
    pub length: f64,
    pub width: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reference_road_kerbs_and_sidewalks() {
        let road = Road::reference();
        let (s, n) = road.kerbs();
        assert!((s + 4.8).abs() < 1e-9 && (n - 4.8).abs() < 1e-9);
        let (ss, sn) = road.sidewalk_centers();
        assert!((ss + 5.8).abs() < 1e-9 && (sn - 5.8).abs() < 1e-9);
        assert_eq!(road.road_lane_range(), (1, 3));
        assert_eq!(road.nearest_road_lane(2.0).map(|l| l.index), Some(3));
    }
}
