//! What the policy sees at a decision step: the ego, nearby agents with their footprint
//! distance and TTC, parked vehicles, and the memory key (`key`: the critical pedestrian
//! and its phase, the nearest sight-blocking vehicle, the lead vehicle). Only pedestrians in the driver's line of
//! sight are seen: one hidden behind a parked vehicle appears nowhere in the observation
//! (so neither in the prompt nor in memory features).

use crate::geometry::{rect_disc_distance, segment_hits_rect, time_to_collision, Rect};
use crate::world::{Ego, Parked, Pedestrian, Vehicle};
use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

pub mod key;
pub mod measure;
pub use key::{Features, Key, Lead, Occluder, Phase};

/// TTC values are capped here in features and prompts, seconds.
pub const TTC_CAP: f64 = 10.0;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PedestrianView {
    pub id: String,
    pub x: f64,
    pub y: f64,
    pub vx: f64,
    pub vy: f64,
    /// Longitudinal gap: pedestrian x minus the ego's front x.
    pub dx: f64,
    /// Lateral offset: pedestrian y minus ego y.
    pub dy: f64,
    /// Distance between the ego footprint and the pedestrian disc.
    pub distance: f64,
    /// Constant-velocity time until the footprints touch; None if never.
    pub ttc: Option<f64>,
    pub crossing: bool,
    /// Where it stood before it started to cross (a driver sees which kerb it came from).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub from_y: Option<f64>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VehicleView {
    pub id: String,
    pub x: f64,
    pub y: f64,
    pub speed: f64,
    pub lane: i32,
    /// Centre-to-centre longitudinal gap (positive: ahead of the ego).
    pub dx: f64,
    #[serde(default = "default_vehicle_length")]
    pub length: f64,
}

fn default_vehicle_length() -> f64 {
    5.0
}

/// A parked vehicle ahead or beside the ego: it blocks the view behind it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ParkedView {
    pub id: String,
    pub x: f64,
    pub y: f64,
    pub length: f64,
    pub width: f64,
    /// Longitudinal gap from the ego's front to its rear end (negative once alongside).
    pub dx: f64,
    /// Lateral offset of its centre from the ego, m (positive: to the left).
    pub dy: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Observation {
    pub step: u32,
    pub time: f64,
    pub ego: Ego,
    /// SUMO's lane index of the ego.
    pub ego_lane: i32,
    /// (Absent from a schema-1 session's decisions, whose reader sets it from the header.)
    #[serde(default = "unknown")]
    pub speed_limit: f64,
    pub pedestrians: Vec<PedestrianView>,
    pub vehicles: Vec<VehicleView>,
    /// Parked vehicles in range (they hide what is behind them).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub parked: Vec<ParkedView>,
    /// Index into `pedestrians` of the most critical one.
    #[serde(default)]
    pub critical: Option<usize>,
    /// The memory key, when anything in it is present (`measure::scene_key`).
    pub features: Option<Features>,
}

fn unknown() -> f64 {
    f64::NAN
}

/// A pedestrian is crossing and not yet behind the ego.
pub fn interaction_under_way(pedestrians: &[PedestrianView], ego: &Ego) -> bool {
    pedestrians.iter().any(|p| p.crossing && p.dx > -ego.length)
}

/// How far an object may stand from where it was foreseen, m, and how much its speed may
/// differ, m/s, before a pipelined answer is asked again (`Observation::unforeseen`).
pub const FORESIGHT_POSITION: f64 = 0.3;
pub const FORESIGHT_SPEED: f64 = 0.3;

impl Observation {
    /// How the scene as it came differs from this one, foreseen for it: someone came into
    /// view or left it, or someone stands or moves off what their velocity foretold (a
    /// pedestrian who started, stopped or turned; a vehicle that braked). None when it came
    /// as foreseen.
    pub fn unforeseen(&self, came: &Observation) -> Option<String> {
        let ids = |o: &Observation| {
            let mut v: Vec<String> = o.pedestrians.iter().map(|p| p.id.clone()).chain(o.vehicles.iter().map(|v| v.id.clone())).collect();
            v.sort();
            v
        };
        if ids(self) != ids(came) {
            return Some(format!("in view: {:?} foreseen, {:?} came", ids(self), ids(came)));
        }
        let off = |id: &str, dp: f64, dv: f64| {
            (dp > FORESIGHT_POSITION || dv > FORESIGHT_SPEED).then(|| format!("{id} {dp:.2} m and {dv:.2} m/s off what was foreseen"))
        };
        for p in &self.pedestrians {
            let q = came.pedestrians.iter().find(|q| q.id == p.id)?;
            if let Some(why) = off(&p.id, (p.x - q.x).hypot(p.y - q.y), (p.vx - q.vx).hypot(p.vy - q.vy)) {
                return Some(why);
            }
        }
        for v in &self.vehicles {
            let w = came.vehicles.iter().find(|w| w.id == v.id)?;
            if let Some(why) = off(&v.id, (v.x - w.x).hypot(v.y - w.y), (v.speed - w.speed).abs()) {
                return Some(why);
            }
        }
        None
    }

    /// A pedestrian interaction is under way (one crossing, not yet behind the ego).
    pub fn interaction(&self) -> bool {
        interaction_under_way(&self.pedestrians, &self.ego)
    }

    /// The step's key numbers, the empty road (`Features::nothing`) when nothing in the key
    /// is in view.
    pub fn features_or_road(&self) -> Features {
        self.features.unwrap_or(Features::nothing(self.ego.speed))
    }

    /// The key memory retrieves with and stores under at this step, or None when there is
    /// nothing to remember: the conflict key at every step (an empty road is a scene: its
    /// cruise is taught like any other); the scene key whenever anything in it is present;
    /// the paper's key only while a pedestrian crosses ahead (the reference's rule). Banks
    /// hold such steps only (`bank build`, and curation stores nothing else); a step
    /// without one retrieves nothing: the prompt then shows its layout's default examples.
    pub fn memory_features(&self, key: Key) -> Option<Features> {
        match key {
            Key::Conflict => Some(self.features_or_road()),
            Key::Scene => self.features,
            Key::Paper => self.features.filter(|f| f.phase.is_some() && self.interaction()),
        }
    }

    /// Why a step has nothing to remember under `key` (None: it has something).
    pub fn nothing_to_remember(&self, key: Key) -> Option<&'static str> {
        if self.memory_features(key).is_some() {
            return None;
        }
        Some(match key {
            Key::Conflict => "nothing",
            Key::Scene => "no pedestrian, parked car or vehicle ahead",
            Key::Paper if self.pedestrians.is_empty() => "no pedestrian in view",
            Key::Paper => "no pedestrian crossing ahead",
        })
    }
}

pub fn ego_rect(ego: &Ego) -> Rect {
    Rect { center: Vector2::new(ego.x, ego.y), heading: ego.heading, length: ego.length, width: ego.width }
}

/// Footprint distance and TTC of one pedestrian against the ego.
pub fn pedestrian_risk(ego: &Ego, p: &Pedestrian) -> (f64, Option<f64>) {
    let rect = ego_rect(ego);
    let (evx, evy) = ego.velocity();
    let c = Vector2::new(p.x, p.y);
    let distance = rect_disc_distance(&rect, c, p.radius);
    let ttc = time_to_collision(&rect, Vector2::new(evx, evy), c, Vector2::new(p.vx, p.vy), p.radius);
    (distance, ttc)
}

pub struct ObserveInput<'a> {
    pub step: u32,
    pub time: f64,
    pub ego: &'a Ego,
    pub ego_lane: i32,
    pub speed_limit: f64,
    pub perception_range: f64,
    pub pedestrians: &'a [Pedestrian],
    pub vehicles: &'a [Vehicle],
    pub parked: &'a [Parked],
    /// The road's south and north edges (`Road::kerbs`), which tell the key which adjacent
    /// lanes exist; None: every one does.
    pub carriageway: Option<(f64, f64)>,
}

pub fn parked_rect(p: &Parked) -> Rect {
    Rect { center: Vector2::new(p.x, p.y), heading: 0.0, length: p.length, width: p.width }
}

pub fn vehicle_rect(v: &Vehicle) -> Rect {
    Rect { center: Vector2::new(v.x, v.y), heading: v.heading, length: v.length, width: v.width }
}

/// Whether a point is within the perception range of the ego's centre.
fn in_range(ego: &Ego, x: f64, y: f64, range: f64) -> bool {
    (x - ego.x).hypot(y - ego.y) <= range
}

/// The pedestrians in range that the driver cannot see: for audit records and the
/// curation screen, never for the policy.
pub fn unseen(input: &ObserveInput) -> Vec<Pedestrian> {
    let ego = input.ego;
    input
        .pedestrians
        .iter()
        .filter(|p| in_range(ego, p.x, p.y, input.perception_range) && !in_sight(ego, p, input.parked))
        .cloned()
        .collect()
}

/// The driver's eye: 0.5 m ahead of the footprint centre and 0.4 m left of it (a
/// left-hand-drive car's seat).
pub fn driver_eye(ego: &Ego) -> Vector2<f64> {
    let (c, s) = (ego.heading.cos(), ego.heading.sin());
    Vector2::new(ego.x + 0.5 * c - 0.4 * s, ego.y + 0.5 * s + 0.4 * c)
}

/// Whether the driver sees the pedestrian: the segment from the eye to the pedestrian's
/// centre crosses no parked footprint.
pub fn in_sight(ego: &Ego, p: &Pedestrian, parked: &[Parked]) -> bool {
    let (eye, target) = (driver_eye(ego), Vector2::new(p.x, p.y));
    !parked.iter().any(|v| segment_hits_rect(&parked_rect(v), eye, target))
}

/// An observation with the default speed limit and range, at step 0 (tests, samples).
pub fn snapshot(ego: &Ego, pedestrians: &[Pedestrian], vehicles: &[Vehicle]) -> Observation {
    let lane = if ego.y.abs() < 1.6 {
        2
    } else if ego.y > 0.0 {
        3
    } else {
        1
    };
    observe(&ObserveInput {
        step: 0,
        time: 0.0,
        ego,
        ego_lane: lane,
        speed_limit: 13.89,
        perception_range: 60.0,
        pedestrians,
        vehicles,
        parked: &[],
        carriageway: None,
    })
}

/// The most critical pedestrian: lowest TTC; among pedestrians that never meet the ego, the
/// one whose crossing line is nearest ahead (behind-the-ego pedestrians count last).
pub fn critical(pedestrians: &[PedestrianView], ego: &Ego) -> Option<usize> {
    let key = |p: &PedestrianView| {
        let behind = p.dx < -ego.length;
        (p.ttc.unwrap_or(f64::INFINITY), behind, if p.dx >= -ego.length { p.dx.abs() } else { -p.dx })
    };
    (0..pedestrians.len()).min_by(|&a, &b| {
        let (ka, kb) = (key(&pedestrians[a]), key(&pedestrians[b]));
        ka.0.total_cmp(&kb.0).then(ka.1.cmp(&kb.1)).then(ka.2.total_cmp(&kb.2))
    })
}

pub fn observe(input: &ObserveInput) -> Observation {
    let ego = input.ego;
    let front = ego.front_x();
    let range = input.perception_range;
    let pedestrians: Vec<PedestrianView> = input
        .pedestrians
        .iter()
        .filter(|p| in_range(ego, p.x, p.y, range) && in_sight(ego, p, input.parked))
        .map(|p| {
            let (distance, ttc) = pedestrian_risk(ego, p);
            PedestrianView {
                id: p.id.clone(),
                x: p.x,
                y: p.y,
                vx: p.vx,
                vy: p.vy,
                dx: p.x - front,
                dy: p.y - ego.y,
                distance,
                ttc,
                crossing: p.crossing,
                from_y: p.from_y,
            }
        })
        .collect();
    let vehicles: Vec<VehicleView> = input
        .vehicles
        .iter()
        .filter(|v| in_range(ego, v.x, v.y, range))
        .map(|v| VehicleView { id: v.id.clone(), x: v.x, y: v.y, speed: v.speed, lane: v.lane, dx: v.x - ego.x, length: v.length })
        .collect();
    let parked: Vec<ParkedView> = input
        .parked
        .iter()
        .filter(|v| v.x + v.length / 2.0 > ego.rear_x() && in_range(ego, v.x, v.y, range))
        .map(|v| ParkedView {
            id: v.id.clone(),
            x: v.x,
            y: v.y,
            length: v.length,
            width: v.width,
            dx: v.x - v.length / 2.0 - front,
            dy: v.y - ego.y,
        })
        .collect();
    let critical = critical(&pedestrians, ego);
    let features = measure::scene_key(ego, &pedestrians, critical, &vehicles, &parked, input.carriageway);
    Observation {
        step: input.step,
        time: input.time,
        ego: *ego,
        ego_lane: input.ego_lane,
        speed_limit: input.speed_limit,
        pedestrians,
        vehicles,
        parked,
        critical,
        features,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ego() -> Ego {
        Ego { x: 10.0, y: 0.0, heading: 0.0, speed: 8.0, accel: 0.0, length: 4.5, width: 1.8 }
    }

    fn ped(id: &str, x: f64, y: f64, vy: f64) -> Pedestrian {
        Pedestrian { id: id.into(), x, y, vx: 0.0, vy, radius: 0.25, crossing: vy != 0.0, from_y: None }
    }

    fn obs(peds: &[Pedestrian]) -> Observation {
        snapshot(&ego(), peds, &[])
    }

    /// A scene comes as foreseen when everyone is where their velocity foretold; not when
    /// a pedestrian who stood starts to walk, or someone comes into view.
    #[test]
    fn a_scene_is_unforeseen_where_someone_starts_or_comes_into_view() {
        let foreseen = obs(&[ped("ped0", 30.0, -5.8, 0.0), ped("ped1", 40.0, -4.0, 1.4)]);
        assert_eq!(foreseen.unforeseen(&obs(&[ped("ped0", 30.0, -5.8, 0.0), ped("ped1", 40.0, -3.9, 1.4)])), None);
        let started = obs(&[ped("ped0", 30.0, -5.5, 1.2), ped("ped1", 40.0, -4.0, 1.4)]);
        assert!(foreseen.unforeseen(&started).is_some_and(|w| w.starts_with("ped0")), "{:?}", foreseen.unforeseen(&started));
        let more = obs(&[ped("ped0", 30.0, -5.8, 0.0), ped("ped1", 40.0, -4.0, 1.4), ped("child", 45.0, -3.0, 2.0)]);
        assert!(foreseen.unforeseen(&more).is_some_and(|w| w.contains("child")));
    }

    #[test]
    fn features_of_critical_pedestrian() {
        // ped1 walks toward the lane and will be hit; ped0 stands on the far sidewalk.
        let o = obs(&[ped("ped0", 30.0, 5.8, 0.0), ped("ped1", 40.0, -4.0, 1.4)]);
        assert_eq!(o.critical, Some(1));
        let f = o.features.unwrap();
        assert!((f.dx - (40.0 - 12.25)).abs() < 1e-9);
        assert!((f.dy + 4.0).abs() < 1e-9);
        assert!((f.v_ped - 1.4).abs() < 1e-9, "moving toward the ego is positive");
        assert!(f.ttc > 0.0 && f.ttc < 10.0);
        assert_eq!(f.v_ego, 8.0);
    }

    #[test]
    fn no_conflict_caps_ttc_and_out_of_range_is_hidden() {
        let o = obs(&[ped("ped0", 30.0, 5.8, 0.0), ped("far", 200.0, 0.0, 0.0)]);
        assert_eq!(o.pedestrians.len(), 1);
        let f = o.features.unwrap();
        assert_eq!(f.ttc, TTC_CAP);
        assert!(obs(&[]).features.is_none());
    }

    #[test]
    fn walking_away_is_negative() {
        let o = obs(&[ped("p", 40.0, 2.0, 1.4)]);
        assert!(o.features.unwrap().v_ped < 0.0);
    }

    #[test]
    fn a_pedestrian_behind_a_parked_car_is_not_seen_until_it_steps_out() {
        let parked = [Parked { id: "parked0".into(), x: 37.0, y: -3.7, length: 4.5, width: 1.8 }];
        let see_at = |ped_x: f64, ped_y: f64| {
            let o = observe(&ObserveInput {
                step: 0,
                time: 0.0,
                ego: &ego(),
                ego_lane: 2,
                speed_limit: 13.89,
                perception_range: 60.0,
                pedestrians: &[ped("child", ped_x, ped_y, 1.2)],
                vehicles: &[],
                parked: &parked,
                carriageway: None,
            });
            assert_eq!(o.parked.len(), 1);
            assert!(o.features.is_some_and(|f| f.occluder.is_some()), "the parked car is in the key");
            (o.pedestrians.len(), o.features.filter(|f| f.phase.is_some()))
        };
        let see = |ped_y: f64| see_at(40.0, ped_y);
        // From 30 m the car hides the sidewalk a few metres past its end, not right at it.
        assert_eq!(see_at(45.0, -5.8).0, 0);
        assert_eq!(see_at(40.0, -5.8).0, 1);
        // In the gap between parked cars, at the kerb: hidden, so not in the key either.
        assert_eq!(see(-4.0), (0, None));
        // Past the car's road-side edge: seen.
        let (n, f) = see(-2.5);
        assert_eq!(n, 1);
        assert!((f.unwrap().dy + 2.5).abs() < 1e-9);
    }
}
