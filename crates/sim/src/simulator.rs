//! What the episode loop drives: the simulator trait, what it is told at an episode's
//! start and reports after a step, its errors, and an in-memory simulator for tests that
//! need no SUMO.

use crate::scenario::VehicleSpawn;
use crosswalk_base::world::{Ego, Pedestrian, Road, Vehicle};

/// SUMO ids of stopped vehicles start with this (`parked0`, ...): they are reported as
/// parked, not as traffic.
pub const PARKED_PREFIX: &str = "parked";

#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error("SUMO binary `{binary}` not found. Install it with `scripts/setup` (or `apt-get install -y sumo`), or set sumo.binary in the config")]
    NotFound { binary: String },
    #[error("netconvert failed ({context}): {message}")]
    Netconvert { context: String, message: String },
    #[error("port {port} on 127.0.0.1 is already in use; pick another with --sumo-port or leave it at 0 for a free one")]
    PortInUse { port: u16 },
    #[error("SUMO did not start: {message}\n--- SUMO log ({log}) ---\n{tail}")]
    Start { message: String, log: String, tail: String },
    #[error("SUMO connection lost during {context}: {message}\n--- SUMO log ({log}) ---\n{tail}")]
    Disconnected { context: String, message: String, log: String, tail: String },
    #[error("SUMO refused {context}: {message}")]
    Command { context: String, message: String },
    #[error("TraCI protocol error during {context}: {message}")]
    Protocol { context: String, message: String },
    #[error("{0}")]
    Io(String),
}

/// A port the user asked for that is taken is their input; everything else is SUMO failing.
impl crosswalk_base::error::Classify for SimError {
    fn kind(&self) -> crosswalk_base::error::Kind {
        match self {
            SimError::PortInUse { .. } => crosswalk_base::error::Kind::BadInput,
            _ => crosswalk_base::error::Kind::Failure,
        }
    }
}

/// What the simulator needs to set up an episode.
pub struct EpisodeStart<'a> {
    pub seed: u64,
    pub ego: &'a Ego,
    pub ego_lane: i32,
    pub pedestrians: &'a [Pedestrian],
    pub traffic: &'a [VehicleSpawn],
    /// Vehicles stopped on their lane for the whole episode (SUMO vehicles: they show in
    /// sumo-gui and SUMO's traffic treats them as obstacles).
    pub parked: &'a [crosswalk_base::world::Parked],
}

/// What the simulator reports after a step.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StepReport {
    /// Simulation time after the step, as the simulator counts it.
    pub time: f64,
    pub ego_lane: i32,
    /// The ego position the simulator holds (footprint centre, in the world), to check
    /// placement.
    pub ego_xy: (f64, f64),
    pub vehicles: Vec<Vehicle>,
    /// Vehicles the simulator reports in a collision this step.
    pub colliding: Vec<String>,
}

impl StepReport {
    /// The report of a simulator working in the world, in the route frame `path` sets
    /// (none: the world is the frame).
    /// The ego's place stays the world's: it is checked there.
    pub fn in_frame(mut self, path: Option<&crosswalk_base::frame::Path>) -> StepReport {
        let Some(path) = path else { return self };
        for v in &mut self.vehicles {
            (v.x, v.y, v.heading) = crosswalk_base::frame::pose_to_frame(Some(path), v.x, v.y, v.heading);
        }
        self
    }
}

/// The ego's front bumper centre and heading in the world, from its pose in the frame.
pub fn ego_front(path: Option<&crosswalk_base::frame::Path>, ego: &Ego) -> ((f64, f64), f64) {
    let (x, y, heading) = crosswalk_base::frame::pose_to_world(path, ego.x, ego.y, ego.heading);
    let (hx, hy) = (heading.cos(), heading.sin());
    ((x + hx * ego.length / 2.0, y + hy * ego.length / 2.0), heading)
}

/// A pedestrian's place in the world, and the way it walks (radians from east) when it does.
pub fn pedestrian_in_world(path: Option<&crosswalk_base::frame::Path>, p: &Pedestrian) -> (f64, f64, Option<f64>) {
    let (x, y) = path.map_or((p.x, p.y), |path| path.to_world(p.x, p.y));
    let (vx, vy) = crosswalk_base::frame::rotate_at(path, p.x, (p.vx, p.vy), 1.0);
    (x, y, (p.vx != 0.0 || p.vy != 0.0).then(|| vy.atan2(vx)))
}

pub trait Simulator {
    /// The road geometry, as the simulator's network describes it.
    fn road(&self) -> &Road;
    /// A short description for reports ("sumo 1.15 on core 0 with the client", ...).
    fn describe(&self) -> String;
    /// What the results depend on (the simulator and its version), without how this
    /// process placed it (pinning), which differs from run to run.
    fn version(&self) -> String {
        self.describe()
    }
    fn start_episode(&mut self, start: &EpisodeStart) -> Result<(), SimError>;
    /// Place the ego and the pedestrians and advance one step.
    fn step(&mut self, ego: &Ego, pedestrians: &[Pedestrian]) -> Result<StepReport, SimError>;
}

/// A boxed simulator (the backend chosen at run time) is one.
impl<S: Simulator + ?Sized> Simulator for Box<S> {
    fn road(&self) -> &Road {
        (**self).road()
    }
    fn describe(&self) -> String {
        (**self).describe()
    }
    fn version(&self) -> String {
        (**self).version()
    }
    fn start_episode(&mut self, start: &EpisodeStart) -> Result<(), SimError> {
        (**self).start_episode(start)
    }
    fn step(&mut self, ego: &Ego, pedestrians: &[Pedestrian]) -> Result<StepReport, SimError> {
        (**self).step(ego, pedestrians)
    }
}

/// An in-memory simulator: the reference road, no other vehicles, time counted by steps.
/// For tests of the loop that must not depend on SUMO.
pub struct FreeSim {
    road: Road,
    step_length: f64,
    time: f64,
}

impl FreeSim {
    pub fn new(step_length: f64) -> FreeSim {
        FreeSim { road: Road::reference(), step_length, time: 0.0 }
    }
}

impl Simulator for FreeSim {
    fn road(&self) -> &Road {
        &self.road
    }
    fn describe(&self) -> String {
        "in-memory".into()
    }
    fn start_episode(&mut self, _start: &EpisodeStart) -> Result<(), SimError> {
        self.time = 0.0;
        Ok(())
    }
    fn step(&mut self, ego: &Ego, _pedestrians: &[Pedestrian]) -> Result<StepReport, SimError> {
        self.time += self.step_length;
        let lane = self.road.nearest_road_lane(ego.y).map_or(-1, |l| l.index);
        Ok(StepReport { time: self.time, ego_lane: lane, ego_xy: (ego.x, ego.y), vehicles: vec![], colliding: vec![] })
    }
}
