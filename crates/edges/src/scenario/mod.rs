//! Scenarios as data: TOML files describing pedestrians as scripts of segments with
//! seeded distributions. This module parses and validates them; `script` turns a
//! validated scenario and a seed into concrete pedestrian plans and runs them.

pub mod dist;
pub mod script;

pub use dist::Dist;
pub use script::{PedestrianActor, PedestrianPlan, PlanStart, ScenarioInstance, Scheduled, Timing, VehicleSpawn};

use crate::config::line_col;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use toml::Spanned;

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

// ---- raw form: what the TOML says, with spans for error messages ----

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScenario {
    name: Spanned<String>,
    #[serde(default)]
    description: String,
    ego: Option<RawEgo>,
    crossing: Option<RawCrossing>,
    #[serde(default)]
    pedestrian: Vec<RawPedestrian>,
    #[serde(default)]
    traffic: Vec<RawVehicle>,
    #[serde(default)]
    parked: Vec<RawParked>,
    budget: Option<RawBudget>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawBudget {
    speed: Option<Spanned<f64>>,
    margin: Option<Spanned<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawParked {
    side: Option<Spanned<String>>,
    x_offset: Spanned<toml::Value>,
    length: Option<Spanned<f64>>,
    width: Option<Spanned<f64>>,
    lane: Option<Spanned<toml::Value>>,
    pedestrian: Option<Spanned<i64>>,
    chance: Option<Spanned<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawEgo {
    start_speed: Option<Spanned<toml::Value>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCrossing {
    x: Option<Spanned<toml::Value>>,
    trigger: Option<Spanned<toml::Value>>,
    impact_offset: Option<Spanned<toml::Value>>,
    impact_delay: Option<Spanned<toml::Value>>,
    impact_lane: Option<Spanned<i64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPedestrian {
    side: Option<Spanned<String>>,
    x_offset: Option<Spanned<toml::Value>>,
    trigger_offset: Option<Spanned<toml::Value>>,
    speed: Option<Spanned<toml::Value>>,
    radius: Option<Spanned<f64>>,
    impact_pass: Option<Spanned<String>>,
    start_at: Option<Spanned<String>>,
    crosses: Option<bool>,
    script: Spanned<Vec<RawSegment>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSegment {
    walk: Option<Spanned<toml::Value>>,
    wait: Option<Spanned<toml::Value>>,
    speed: Option<Spanned<toml::Value>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawVehicle {
    lane: Spanned<i64>,
    depart_pos: Spanned<toml::Value>,
    speed: Spanned<toml::Value>,
}

struct Checker<'a> {
    text: &'a str,
    path: &'a str,
}

impl Checker<'_> {
    fn err(&self, span: std::ops::Range<usize>, field: &str, message: impl Into<String>) -> ScenarioError {
        let (line, column) = line_col(self.text, span.start);
        ScenarioError::Invalid { path: self.path.into(), line, column, field: field.into(), message: message.into() }
    }

    /// A distribution whose every value lies in [lo, hi].
    fn dist(&self, v: &Spanned<toml::Value>, field: &str, lo: f64, hi: f64) -> Result<Dist, ScenarioError> {
        let d = Dist::from_toml(v.get_ref()).map_err(|m| self.err(v.span(), field, m.0))?;
        let (a, b) = d.bounds();
        if a < lo || b > hi {
            let range = |x: f64| if x.is_infinite() { "∞".to_string() } else { format!("{x}") };
            return Err(self.err(
                v.span(),
                field,
                format!("values from {} to {} fall outside the allowed range [{lo}, {hi}]", range(a), range(b)),
            ));
        }
        Ok(d)
    }

    /// One of a fixed set of words (the default when absent).
    fn word<T: Copy>(&self, v: &Option<Spanned<String>>, field: &str, choices: &[(&str, T)], default: T) -> Result<T, ScenarioError> {
        let Some(v) = v else { return Ok(default) };
        choices.iter().find(|(w, _)| w == v.get_ref()).map(|(_, t)| *t).ok_or_else(|| {
            let names: Vec<&str> = choices.iter().map(|(w, _)| *w).collect();
            self.err(v.span(), field, format!("`{}` is not one of {}", v.get_ref(), names.join(", ")))
        })
    }

    fn opt_dist(&self, v: &Option<Spanned<toml::Value>>, field: &str, lo: f64, hi: f64, default: Dist) -> Result<Dist, ScenarioError> {
        v.as_ref().map_or(Ok(default), |v| self.dist(v, field, lo, hi))
    }
}

impl Scenario {
    /// Parse and validate a scenario file's text. `path` is used in error messages.
    pub fn parse(text: &str, path: &str) -> Result<Scenario, ScenarioError> {
        let raw: RawScenario = toml::from_str(text).map_err(|e| {
            let (line, column) = e.span().map_or((1, 1), |s| line_col(text, s.start));
            ScenarioError::Invalid { path: path.into(), line, column, field: "toml".into(), message: e.message().trim().to_string() }
        })?;
        let c = Checker { text, path };
        if raw.name.get_ref().trim().is_empty() {
            return Err(c.err(raw.name.span(), "name", "must not be empty"));
        }
        let ego_start_speed = match raw.ego.as_ref().and_then(|e| e.start_speed.as_ref()) {
            Some(v) => Some(c.dist(v, "ego.start_speed", 0.0, 13.89)?),
            None => None,
        };
        let crossing = raw.crossing.as_ref();
        let crossing_x =
            c.opt_dist(&crossing.and_then(|c| c.x.clone()), "crossing.x", 10.0, 185.0, Dist::Uniform { low: 50.0, high: 100.0 })?;
        let impact_lane = match crossing.and_then(|c| c.impact_lane.as_ref()) {
            None => None,
            Some(l) if (0..=16).contains(l.get_ref()) => Some(*l.get_ref() as i32),
            Some(l) => return Err(c.err(l.span(), "crossing.impact_lane", format!("{} is not a lane index", l.get_ref()))),
        };
        let start = match crossing.map(|c| (&c.trigger, &c.impact_offset, &c.impact_delay, &c.impact_lane)) {
            Some((Some(t), None, None, None)) => StartRule::Trigger(c.dist(t, "crossing.trigger", 0.0, 30.0)?),
            Some((Some(t), _, _, _)) => return Err(c.err(
                t.span(),
                "crossing.trigger",
                "give either `trigger` (the reference rule) or `impact_offset`/`impact_delay`/`impact_lane` (timed to the ego), not both",
            )),
            other => {
                let (offset, delay) = other.map_or((None, None), |(_, o, d, _)| (o.clone(), d.clone()));
                StartRule::Impact {
                    offset: c.opt_dist(&offset, "crossing.impact_offset", -3.0, 3.0, Dist::Uniform { low: -0.5, high: 0.5 })?,
                    delay: c.opt_dist(&delay, "crossing.impact_delay", -5.0, 5.0, Dist::Uniform { low: -0.3, high: 0.6 })?,
                    lane: impact_lane,
                }
            }
        };

        let mut pedestrians = Vec::new();
        for (i, p) in raw.pedestrian.iter().enumerate() {
            let f = |name: &str| format!("pedestrian[{i}].{name}");
            let side = c.word(
                &p.side,
                &f("side"),
                &[("south", Side::South), ("north", Side::North), ("random", Side::Random), ("opposite", Side::Opposite)],
                Side::Random,
            )?;
            if let (Side::Opposite, 0, Some(s)) = (side, i, &p.side) {
                return Err(c.err(s.span(), &f("side"), "`opposite` needs an earlier pedestrian"));
            }
            let radius = match &p.radius {
                None => 0.25,
                Some(r) if *r.get_ref() > 0.0 && *r.get_ref() <= 1.0 => *r.get_ref(),
                Some(r) => return Err(c.err(r.span(), &f("radius"), format!("{} is outside (0, 1] m", r.get_ref()))),
            };
            let speed = c.opt_dist(&p.speed, &f("speed"), 0.1, 5.0, Dist::Uniform { low: 1.2, high: 1.6 })?;
            let x_offset = c.opt_dist(&p.x_offset, &f("x_offset"), -80.0, 80.0, Dist::Fixed(0.0))?;
            let trigger_offset = c.opt_dist(&p.trigger_offset, &f("trigger_offset"), -20.0, 20.0, Dist::Fixed(0.0))?;
            let impact_pass = c.word(&p.impact_pass, &f("impact_pass"), &[("first", Pass::First), ("last", Pass::Last)], Pass::First)?;
            let start_at = c.word(
                &p.start_at,
                &f("start_at"),
                &[("sidewalk", StartAt::Sidewalk), ("kerb", StartAt::Kerb), ("kerb_edge", StartAt::KerbEdge)],
                StartAt::Sidewalk,
            )?;
            if p.script.get_ref().is_empty() {
                return Err(c.err(p.script.span(), &f("script"), "needs at least one segment"));
            }
            let mut script = Vec::new();
            for (j, s) in p.script.get_ref().iter().enumerate() {
                let g = |name: &str| format!("pedestrian[{i}].script[{j}].{name}");
                let seg = match (&s.walk, &s.wait) {
                    (Some(w), None) => {
                        let to =
                            match w.get_ref() {
                                toml::Value::String(t) if t == "far" => Target::Far,
                                toml::Value::String(t) if t == "near" => Target::Near,
                                toml::Value::Table(t) if t.len() == 1 && t.contains_key("road_fraction") => {
                                    let inner = Spanned::new(w.span(), t["road_fraction"].clone());
                                    Target::RoadFraction(c.dist(&inner, &g("walk.road_fraction"), 0.0, 1.0)?)
                                }
                                toml::Value::Table(t) if t.len() == 1 && t.contains_key("short_of_ego") => {
                                    let inner = Spanned::new(w.span(), t["short_of_ego"].clone());
                                    Target::ShortOfEgo(c.dist(&inner, &g("walk.short_of_ego"), 0.0, 12.0)?)
                                }
                                toml::Value::Table(t) if t.len() == 1 && t.contains_key("past_ego") => {
                                    let inner = Spanned::new(w.span(), t["past_ego"].clone());
                                    Target::PastEgo(c.dist(&inner, &g("walk.past_ego"), 0.0, 12.0)?)
                                }
                                toml::Value::Table(t) if t.len() == 1 && t.contains_key("along") => {
                                    let inner = Spanned::new(w.span(), t["along"].clone());
                                    Target::Along(c.dist(&inner, &g("walk.along"), -200.0, 200.0)?)
                                }
                                _ => return Err(c.err(
                                    w.span(),
                                    &g("walk"),
                                    "expected \"far\", \"near\", { road_fraction = <0..1> }, { short_of_ego = <m> }, { past_ego = <m> } or { along = <m> }",
                                )),
                            };
                        let speed = match &s.speed {
                            Some(v) => Some(c.dist(v, &g("speed"), 0.1, 5.0)?),
                            None => None,
                        };
                        Segment::Walk { to, speed }
                    }
                    (None, Some(w)) => {
                        if s.speed.is_some() {
                            return Err(c.err(w.span(), &g("speed"), "a wait segment has no speed"));
                        }
                        Segment::Wait { duration: c.dist(w, &g("wait"), 0.0, 60.0)? }
                    }
                    _ => return Err(c.err(p.script.span(), &g("walk|wait"), "each segment has exactly one of `walk` or `wait`")),
                };
                script.push(seg);
            }
            let crosses = p.crosses.unwrap_or(true);
            pedestrians.push(PedestrianSpec { side, x_offset, trigger_offset, speed, radius, impact_pass, start_at, crosses, script });
        }
        let mut traffic = Vec::new();
        for (i, v) in raw.traffic.iter().enumerate() {
            let f = |name: &str| format!("traffic[{i}].{name}");
            let lane = *v.lane.get_ref();
            if !(0..=16).contains(&lane) {
                return Err(c.err(v.lane.span(), &f("lane"), format!("{lane} is not a lane index")));
            }
            traffic.push(VehicleSpec {
                lane: lane as i32,
                depart_pos: c.dist(&v.depart_pos, &f("depart_pos"), 0.0, 195.0)?,
                speed: c.dist(&v.speed, &f("speed"), 0.0, 40.0)?,
            });
        }
        let mut parked = Vec::new();
        for (i, v) in raw.parked.iter().enumerate() {
            let f = |name: &str| format!("parked[{i}].{name}");
            let side = c.word(
                &v.side,
                &f("side"),
                &[("south", ParkedSide::South), ("north", ParkedSide::North), ("pedestrian", ParkedSide::Pedestrian)],
                ParkedSide::Pedestrian,
            )?;
            if let (ParkedSide::Pedestrian, true, Some(s)) = (side, pedestrians.is_empty(), &v.side) {
                return Err(c.err(s.span(), &f("side"), "`pedestrian` needs a [[pedestrian]]"));
            }
            let size = |v: &Option<Spanned<f64>>, name: &str, default: f64, lo: f64, hi: f64| match v {
                None => Ok(default),
                Some(x) if (lo..=hi).contains(x.get_ref()) => Ok(*x.get_ref()),
                Some(x) => Err(c.err(x.span(), &f(name), format!("{} is outside [{lo}, {hi}] m", x.get_ref()))),
            };
            let lane = match v.lane.as_ref().map(|l| (l, l.get_ref())) {
                None => ParkedLane::Kerb,
                Some((l, _)) if v.side.is_some() => {
                    return Err(c.err(l.span(), &f("lane"), "a vehicle stopped in a given lane has no `side`"))
                }
                Some((_, toml::Value::Integer(n))) if (0..=16).contains(n) => ParkedLane::Index(*n as i32),
                Some((_, toml::Value::String(w))) if w == "outer" => ParkedLane::Outer,
                Some((l, other)) => {
                    return Err(c.err(
                        l.span(),
                        &f("lane"),
                        format!("{other} is not a lane index or \"outer\" (either outer lane, drawn per seed)"),
                    ))
                }
            };
            let chance = match &v.chance {
                None => 1.0,
                Some(x) if (0.0..=1.0).contains(x.get_ref()) => *x.get_ref(),
                Some(x) => return Err(c.err(x.span(), &f("chance"), format!("{} is outside [0, 1]", x.get_ref()))),
            };
            let pedestrian = match &v.pedestrian {
                None => None,
                Some(n) if (0..pedestrians.len() as i64).contains(n.get_ref()) => Some(*n.get_ref() as usize),
                Some(n) => {
                    return Err(c.err(
                        n.span(),
                        &f("pedestrian"),
                        format!("there is no pedestrian {} (the file has {})", n.get_ref(), pedestrians.len()),
                    ))
                }
            };
            parked.push(ParkedSpec {
                pedestrian,
                lane,
                side,
                x_offset: c.dist(&v.x_offset, &f("x_offset"), -150.0, 150.0)?,
                length: size(&v.length, "length", 4.5, 1.0, 20.0)?,
                width: size(&v.width, "width", 1.8, 0.5, 3.0)?,
                chance,
            });
        }
        let budget = match &raw.budget {
            None => Budget::default(),
            Some(b) => {
                let pick = |v: &Option<Spanned<f64>>, name: &str, default: f64, lo: f64, hi: f64| match v {
                    None => Ok(default),
                    Some(x) if (lo..=hi).contains(x.get_ref()) => Ok(*x.get_ref()),
                    Some(x) => Err(c.err(x.span(), &format!("budget.{name}"), format!("{} is outside [{lo}, {hi}]", x.get_ref()))),
                };
                let d = Budget::default();
                Budget { speed: pick(&b.speed, "speed", d.speed, 1.0, 30.0)?, margin: pick(&b.margin, "margin", d.margin, 1.0, 10.0)? }
            }
        };
        Ok(Scenario {
            name: raw.name.into_inner(),
            description: raw.description,
            source: path.into(),
            ego_start_speed,
            crossing_x,
            start,
            pedestrians,
            traffic,
            parked,
            budget,
        })
    }

    pub fn load(path: &Path) -> Result<Scenario, ScenarioError> {
        let p = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Read { path: p.clone(), source })?;
        Scenario::parse(&text, &p)
    }
}

/// The scenario catalogue: a folder of TOML files.
#[derive(Debug, Clone)]
pub struct Catalog {
    pub dir: PathBuf,
}

impl Catalog {
    pub fn new(dir: impl Into<PathBuf>) -> Catalog {
        Catalog { dir: dir.into() }
    }

    /// Names of the scenarios in the catalogue, sorted.
    pub fn names(&self) -> Vec<String> {
        let mut names: Vec<String> = std::fs::read_dir(&self.dir)
            .into_iter()
            .flatten()
            .flatten()
            .filter_map(|e| {
                let p = e.path();
                (p.extension()? == "toml").then(|| p.file_stem()?.to_str().map(String::from)).flatten()
            })
            .collect();
        names.sort();
        names
    }

    /// A scenario by catalogue name, or by path to a TOML file.
    pub fn resolve(&self, name_or_path: &str) -> Result<Scenario, ScenarioError> {
        let as_path = Path::new(name_or_path);
        if name_or_path.ends_with(".toml") || name_or_path.contains('/') {
            return Scenario::load(as_path);
        }
        let file = self.dir.join(format!("{name_or_path}.toml"));
        if file.is_file() {
            return Scenario::load(&file);
        }
        Err(ScenarioError::Unknown { name: name_or_path.into(), known: self.names() })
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
