//! Scenarios as data: TOML files describing pedestrians as scripts of segments with
//! seeded distributions. This module parses and validates them; `script` turns a
//! validated scenario and a seed into concrete pedestrian plans and runs them.

mod catalog;
pub mod dist;
mod parse;
mod raw;
pub mod script;

pub use catalog::Catalog;
pub use dist::Dist;
pub use script::{EgoStart, PedestrianActor, PedestrianPlan, PlanStart, ScenarioInstance, Scheduled, Timing, VehicleSpawn};

use serde::{Deserialize, Serialize};

/// Which sidewalk a pedestrian starts from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Side {
    South,
    North,
    Random,
    /// The side opposite to the first pedestrian's.
    Opposite,
}

/// Where a pedestrian stands before it crosses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StartAt {
    /// The centre of its sidewalk.
    Sidewalk,
    /// Half a metre into the carriageway at its kerb (between parked cars).
    Kerb,
    /// On its sidewalk, at the kerb's edge (in plain view, about to step out).
    KerbEdge,
}

/// Where a walk segment ends.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Target {
    /// Back to the centre of the sidewalk the pedestrian started from.
    Near,
    /// The centre of the other sidewalk.
    Far,
    /// A point across the carriageway: 0 is the near kerb, 1 the far kerb.
    RoadFraction(Dist),
    /// This many metres before the ego's lateral position when the crossing starts (on
    /// the pedestrian's side), kept on the carriageway: where a hesitating pedestrian
    /// stops, just outside the ego's path.
    ShortOfEgo(Dist),
    /// This many metres beyond the ego's lateral position when the crossing starts, kept
    /// on the carriageway: where a pedestrian turns back after crossing the ego's path.
    PastEgo(Dist),
    /// Along the sidewalk: this many metres in x (negative: toward the ego's start).
    Along(Dist),
}

/// When a pedestrian starts to cross.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StartRule {
    /// The reference's rule: when the ego's time to arrival at the crossing line (at its
    /// current speed) falls below this many seconds.
    Trigger(Dist),
    /// Timed to the ego, as Euro NCAP times its dummies: the crossing starts at the moment
    /// when, were the ego to hold its lane, speed and acceleration, the pedestrian would
    /// reach the ego's lateral position plus `offset` metres `delay` seconds after the
    /// ego's front reaches the crossing line. After it starts the pedestrian follows its
    /// script and never reacts to the ego. With `lane`, the pedestrian aims at that road
    /// lane's centre instead of the ego's lateral position (the one lane a scenario leaves
    /// open past the crossing).
    Impact { offset: Dist, delay: Dist, lane: Option<i32> },
}

/// Which pass through the ego's lateral position the impact timing aims at.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Pass {
    /// On the way in (crossing, hesitation).
    First,
    /// On the way back (a pedestrian that turns back into the ego's path).
    Last,
}

/// Which kerb a parked vehicle stands at.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ParkedSide {
    South,
    North,
    /// The kerb the first pedestrian starts from.
    Pedestrian,
}

/// Which road lane a stopped vehicle stands in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ParkedLane {
    /// The outer road lane on its `side` (parked at the kerb).
    Kerb,
    /// This road lane.
    Index(i32),
    /// One of the two outer road lanes, drawn per seed (a bus at a stop on one side or a
    /// delivery van on the other).
    Outer,
}

/// A stopped vehicle (a SUMO vehicle stopped on its lane): an obstacle that hides what is
/// behind it from the driver.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ParkedSpec {
    pub side: ParkedSide,
    /// Centre x relative to the crossing line (of pedestrian `pedestrian`, if set), m.
    pub x_offset: Dist,
    pub pedestrian: Option<usize>,
    pub length: f64,
    pub width: f64,
    pub lane: ParkedLane,
    /// The share of seeds in which it is there.
    pub chance: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Segment {
    Walk { to: Target, speed: Option<Dist> },
    Wait { duration: Dist },
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PedestrianSpec {
    pub side: Side,
    pub x_offset: Dist,
    /// Added to the crossing's start timing (the trigger or the impact delay), s.
    pub trigger_offset: Dist,
    pub speed: Dist,
    pub radius: f64,
    /// Which pass the impact timing aims at.
    pub impact_pass: Pass,
    pub start_at: StartAt,
    /// False for a pedestrian who never crosses (one who stands or walks along the
    /// sidewalk): it starts its script at once and is never counted as crossing.
    pub crosses: bool,
    pub script: Vec<Segment>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VehicleSpec {
    pub lane: i32,
    pub depart_pos: Dist,
    pub speed: Dist,
}

/// A validated scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Scenario {
    pub name: String,
    pub description: String,
    /// Where it was read from.
    pub source: String,
    pub ego_start_speed: Option<Dist>,
    /// x of the crossing line that pedestrian x offsets are relative to.
    pub crossing_x: Dist,
    /// When a crossing starts.
    pub start: StartRule,
    pub pedestrians: Vec<PedestrianSpec>,
    pub traffic: Vec<VehicleSpec>,
    pub parked: Vec<ParkedSpec>,
    pub budget: Budget,
    /// The one episode of a scenario that draws nothing (a test case read from
    /// OpenSCENARIO): every seed gives it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fixed: Option<Box<ScenarioInstance>>,
    /// The SUMO network it runs on and the ego's route through it (none: the repository's
    /// road).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub network: Option<NetworkSpec>,
    /// The crossing the pedestrians cross, by its id in the network (`[crossing] id`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub crossing_id: Option<String>,
    /// Or the sidewalk lane the pedestrians step off, and where along it, m (its middle
    /// when none): a crossing away from the network's crossings (`[crossing] sidewalk`,
    /// `at`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub crossing_sidewalk: Option<(String, Option<f64>)>,
    /// That crossing found on the route: where along it, and its kerbs across it. Set
    /// when the scenario is resolved against its network.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub at_crossing: Option<CrossingPlace>,
    /// Where the episode finishes along the route (the config's `finish_x` when none), m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub finish_x: Option<f64>,
}

/// `[network]`: a SUMO network (`.net.xml`, or an OpenStreetMap `.osm` file netconvert
/// converts with its sidewalks and crossings), and the ego's route through it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NetworkSpec {
    /// As the file gives it, resolved against the scenario file's directory.
    pub file: std::path::PathBuf,
    pub route: Vec<String>,
    /// A SUMO route file of vehicles that drive the network beside the ego (`vehicles`),
    /// resolved against the scenario file's directory.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vehicles: Option<std::path::PathBuf>,
}

/// A network crossing on the ego's route, in the route frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CrossingPlace {
    /// Along the route, m.
    pub s: f64,
    /// Its two ends (the kerbs it joins) across the route, right first, m.
    pub kerbs: (f64, f64),
}

/// The time a careful driver may take, per seed: `margin` × (the route at `speed`, plus
/// each crossing pedestrian's time on the carriageway, which is what yielding to it can
/// cost). A driver still short of the finish then has crawled: `too_slow`, a failure.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Budget {
    /// m/s.
    pub speed: f64,
    pub margin: f64,
}

impl Default for Budget {
    fn default() -> Budget {
        Budget { speed: 10.0, margin: 1.5 }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    #[error("unknown scenario `{name}`; known scenarios: {}. Pass a path to a .toml file for your own.", known.join(", "))]
    Unknown { name: String, known: Vec<String> },
    #[error("cannot read scenario {path}: {source}")]
    Read { path: String, source: std::io::Error },
    #[error("{path}:{line}:{column}: {field}: {message}")]
    Invalid { path: String, line: usize, column: usize, field: String, message: String },
}

/// A scenario the user names or writes.
impl crosswalk_base::error::Classify for ScenarioError {
    fn kind(&self) -> crosswalk_base::error::Kind {
        crosswalk_base::error::Kind::BadInput
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TURN_BACK: &str = r#"
name = "turn-back"
[crossing]
x = { uniform = [50, 100] }
[[pedestrian]]
side = "random"
script = [
  { walk = { road_fraction = { uniform = [0.3, 0.7] } } },
  { walk = "near" },
]
"#;

    #[test]
    fn parses_a_scenario() {
        let s = Scenario::parse(TURN_BACK, "t.toml").unwrap();
        assert_eq!(s.name, "turn-back");
        assert_eq!(s.pedestrians.len(), 1);
        assert_eq!(s.pedestrians[0].speed, Dist::Uniform { low: 1.2, high: 1.6 });
        assert_eq!(s.pedestrians[0].script.len(), 2);
        assert_eq!(
            s.start,
            StartRule::Impact { offset: Dist::Uniform { low: -0.5, high: 0.5 }, delay: Dist::Uniform { low: -0.3, high: 0.6 }, lane: None }
        );
        let with_trigger = TURN_BACK.replace("[crossing]", "[crossing]\ntrigger = 4");
        assert_eq!(Scenario::parse(&with_trigger, "t.toml").unwrap().start, StartRule::Trigger(Dist::Fixed(4.0)));
    }

    fn err_of(text: &str) -> String {
        Scenario::parse(text, "bad.toml").unwrap_err().to_string()
    }

    #[test]
    fn out_of_range_names_file_line_and_field() {
        let text = TURN_BACK.replace("{ uniform = [0.3, 0.7] }", "{ uniform = [0.3, 1.7] }");
        let e = err_of(&text);
        assert!(e.starts_with("bad.toml:8:"), "{e}");
        assert!(e.contains("pedestrian[0].script[0].walk.road_fraction"), "{e}");
        let e = err_of("name = \"x\"\n[[pedestrian]]\nspeed = 9\nscript = [{ walk = \"far\" }]\n");
        assert!(e.starts_with("bad.toml:3:") && e.contains("pedestrian[0].speed"), "{e}");
    }

    #[test]
    fn malformed_toml_names_line() {
        let e = err_of("name = \"x\"\n[[pedestrian]\n");
        assert!(e.starts_with("bad.toml:2:"), "{e}");
        let e = err_of("name = \"x\"\ncolour = 3\n");
        assert!(e.starts_with("bad.toml:2:") && e.contains("colour"), "{e}");
    }

    #[test]
    fn bad_segments_and_sides() {
        let e = err_of("name = \"x\"\n[[pedestrian]]\nside = \"up\"\nscript = [{ walk = \"far\" }]\n");
        assert!(e.contains("pedestrian[0].side") && e.contains("`up`"), "{e}");
        let e = err_of("name = \"x\"\n[[pedestrian]]\nscript = [{ walk = \"far\", wait = 1 }]\n");
        assert!(e.contains("exactly one"), "{e}");
        let e = err_of("name = \"x\"\n[[pedestrian]]\nscript = []\n");
        assert!(e.contains("at least one segment"), "{e}");
        let e = err_of("name = \"x\"\n[[pedestrian]]\nside = \"opposite\"\nscript = [{ walk = \"far\" }]\n");
        assert!(e.contains("earlier pedestrian"), "{e}");
        let e = err_of("name = \"x\"\n[crossing]\ntrigger = 4\nimpact_delay = 0.2\n");
        assert!(e.starts_with("bad.toml:3:") && e.contains("not both"), "{e}");
        let e = err_of("name = \"x\"\n[[pedestrian]]\nimpact_pass = \"second\"\nscript = [{ walk = \"far\" }]\n");
        assert!(e.contains("pedestrian[0].impact_pass") && e.contains("`second`"), "{e}");
        let e = err_of("name = \"x\"\n[[parked]]\nx_offset = -3\nwidth = 9\n");
        assert!(e.starts_with("bad.toml:4:") && e.contains("parked[0].width"), "{e}");
    }

    #[test]
    fn shipped_catalogue_is_valid() {
        let cat = Catalog::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios"));
        let names = cat.names();
        for n in ["single-crossing", "three-pedestrians", "turn-back", "hesitation", "bidirectional"] {
            assert!(names.contains(&n.to_string()), "{n} missing from {names:?}");
        }
        for n in &names {
            cat.resolve(n).unwrap_or_else(|e| panic!("{e}"));
        }
        match cat.resolve("nope") {
            Err(ScenarioError::Unknown { known, .. }) => assert_eq!(known, names),
            other => panic!("{other:?}"),
        }
    }
}
