//! One OpenSCENARIO scenario with its parameters set: the road it names, its entities, where
//! and how fast each starts (init), the trajectories the VRU follows, and the story's
//! actions with what starts them. What a SUMO run of it cannot show (the weather, the
//! logging manoeuvre, the stop triggers, which crosswalk's own end conditions replace) is
//! kept as a note with its reason; what this reader does not support is refused by file,
//! line and element.

use crate::catalog::Catalogs;
use crate::entity::{self, Entity};
use crate::expr::Value;
use crate::odr::Network;
use crate::params::{self, Params};
use crate::xml::{child, children, elements, find, Source, XoscError};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A place on the road network, as the file gives it.
#[derive(Debug, Clone, PartialEq)]
pub enum Position {
    /// `LanePosition`: a lane of a road, `s` along the road, `offset` from the lane's centre.
    Lane { road: String, lane: i32, s: f64, offset: f64, heading: Option<f64> },
    /// `RoadPosition`: `s` along a road, `t` from its reference line.
    Road { road: String, s: f64, t: f64 },
    /// `RelativeLanePosition`: lanes and metres from another entity's position.
    RelativeLane { entity: String, dlane: i32, ds: f64, offset: f64 },
    /// `TrajectoryPosition`: `s` along the entity's own trajectory.
    OnTrajectory { s: f64 },
    /// `TrajectoryPosition` on a polyline it names: `s` along it and `t` to its left.
    Along { vertices: Vec<Position>, s: f64, t: f64 },
    /// `RelativeObjectPosition`: metres from another entity, in its own frame (`dx` ahead,
    /// `dy` to its left).
    RelativeObject { entity: String, dx: f64, dy: f64 },
    /// `RoutePosition`: `path_s` along a route (its waypoints), in `lane` (None: on the road's
    /// reference line, `offset` being `t`) with `offset` from the lane's centre.
    Route { waypoints: Vec<Position>, path_s: f64, lane: Option<i32>, offset: f64 },
}

/// A trajectory an entity follows.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    pub name: String,
    /// A polyline's vertices; a clothoid spline's start.
    pub vertices: Vec<Position>,
    /// A clothoid spline's segments, in order (none for a polyline).
    pub clothoids: Vec<Clothoid>,
}

/// One segment of a clothoid spline: its curvature from start to end (1/m, left
/// positive), over its length (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Clothoid {
    pub curvature_start: f64,
    pub curvature_end: f64,
    pub length: f64,
}

impl Trajectory {
    /// The heading a clothoid spline turns through, radians (left positive; 0 for a
    /// polyline).
    pub fn turn(&self) -> f64 {
        self.clothoids.iter().map(|c| 0.5 * (c.curvature_start + c.curvature_end) * c.length).sum()
    }
}

/// What starts a story action.
#[derive(Debug, Clone, PartialEq)]
pub enum Trigger {
    /// No start trigger: at the story's start.
    AtStart,
    /// `RelativeDistanceCondition`: `from` within `distance` of `to` (longitudinally, bumper
    /// to bumper when `freespace`).
    Near { from: String, to: String, distance: f64, freespace: bool },
    /// Another condition, described.
    Other(String),
}

/// A story action the VRU or another entity takes.
#[derive(Debug, Clone, PartialEq)]
pub enum StoryAction {
    /// `SynchronizeAction`: the actor is timed to reach `target` (on its trajectory or its
    /// route) when the master reaches `master_at`; it goes on at `final_speed` once within
    /// `steady_distance` of the target.
    Synchronize { actor: String, master: String, master_at: Position, target: Position, final_speed: f64, steady_distance: Option<f64> },
    /// `SpeedAction` to an absolute speed, in `seconds` (0: at once), when `trigger` holds.
    Speed { actor: String, speed: f64, seconds: f64, trigger: Trigger },
}

/// One entity's initial state.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Init {
    pub position: Option<Position>,
    pub speed: Option<f64>,
    pub trajectory: Option<Trajectory>,
    /// `AssignRouteAction`: the waypoints' positions.
    pub route: Option<Vec<Position>>,
}

/// A scenario read with its parameters set.
#[derive(Debug, Clone)]
pub struct Scenario {
    pub file: PathBuf,
    pub params: Params,
    /// The OpenDRIVE file its `RoadNetwork` names, and its roads.
    pub road: PathBuf,
    pub network: Network,
    pub entities: Vec<Entity>,
    pub init: BTreeMap<String, Init>,
    pub story: Vec<StoryAction>,
    /// What was read and has no part in a SUMO run, each with why.
    pub notes: Vec<String>,
}

impl Scenario {
    /// The entity named `name`.
    pub fn entity(&self, name: &str) -> Option<&Entity> {
        self.entities.iter().find(|e| e.name == name)
    }

    /// The parameter `name` as a number.
    pub fn number(&self, name: &str) -> Option<f64> {
        self.params.get(name).and_then(|v| v.number())
    }
}

/// Read the scenario at `path` with `overrides` for its parameters.
pub fn read(path: &Path, overrides: &BTreeMap<String, Value>) -> Result<Scenario, XoscError> {
    let src = Source::read(path, None)?;
    read_source(&src, overrides)
}

/// As [`read`], for a file already read.
pub fn read_source(src: &Source, overrides: &BTreeMap<String, Value>) -> Result<Scenario, XoscError> {
    let doc = src.parse()?;
    let root = doc.root_element();
    if root.tag_name().name() != "OpenSCENARIO" {
        return Err(src.error(root, "not an OpenSCENARIO file (its root is not <OpenSCENARIO>)"));
    }
    if child(root, "ParameterValueDistribution").is_some() {
        return Err(src.error(root, "a variation file (ParameterValueDistribution), not a scenario: read it with its cases"));
    }
    if child(root, "Catalog").is_some() {
        return Err(src.error(root, "a catalog, not a scenario"));
    }
    let params = params::declare(src, child(root, "ParameterDeclarations"), overrides)?;
    let catalogs = Catalogs::locate(src, child(root, "CatalogLocations"), &params)?;
    let network = child(root, "RoadNetwork").ok_or_else(|| src.error(root, "no RoadNetwork"))?;
    let logic = child(network, "LogicFile").ok_or_else(|| src.error(network, "no LogicFile (an OpenDRIVE road)"))?;
    let road = src.beside(&params.text(src, logic, "filepath")?);
    if !road.is_file() {
        return Err(src.error(logic, format!("the road file {} is not there", road.display())));
    }
    let network = Network::read(&road)?;
    let entities_node = child(root, "Entities").ok_or_else(|| src.error(root, "no Entities"))?;
    let entities = entity::read(src, entities_node, &params, &catalogs)?;
    let board = child(root, "Storyboard").ok_or_else(|| src.error(root, "no Storyboard"))?;
    let mut s =
        Scenario { file: src.path.clone(), params, road, network, entities, init: BTreeMap::new(), story: Vec::new(), notes: Vec::new() };
    let network = s.network.clone();
    let reader = Reader { src, catalogs: &catalogs, network: &network };
    if let Some(init) = child(board, "Init") {
        reader.init(init, &mut s)?;
    }
    for story in children(board, "Story") {
        reader.story(story, &mut s)?;
    }
    if child(board, "StopTrigger").is_some() {
        s.notes.push("StopTrigger: crosswalk ends a run itself (a collision, the ego past the end of the road, its time budget)".into());
    }
    Ok(s)
}

struct Reader<'a> {
    src: &'a Source,
    catalogs: &'a Catalogs,
    /// Where lane positions must lie.
    network: &'a Network,
}

impl Reader<'_> {
    fn init(&self, init: roxmltree::Node, s: &mut Scenario) -> Result<(), XoscError> {
        let src = self.src;
        let actions = child(init, "Actions").ok_or_else(|| src.error(init, "no Actions"))?;
        for a in elements(actions) {
            match a.tag_name().name() {
                "GlobalAction" => self.global(a, s)?,
                "Private" => {
                    let who = s.params.text(src, a, "entityRef")?;
                    if s.entity(&who).is_none() {
                        return Err(src.error(a, format!("no entity `{who}`")));
                    }
                    for pa in children(a, "PrivateAction") {
                        let state = self.private_init(pa, &s.params, &who)?;
                        let e = s.init.entry(who.clone()).or_default();
                        e.position = state.position.or(e.position.take());
                        e.speed = state.speed.or(e.speed);
                        e.trajectory = state.trajectory.or(e.trajectory.take());
                        e.route = state.route.or(e.route.take());
                    }
                }
                other => return Err(src.unsupported(a, format!("<{other}> in Init"))),
            }
        }
        Ok(())
    }

    fn global(&self, a: roxmltree::Node, s: &mut Scenario) -> Result<(), XoscError> {
        match elements(a).next().map(|e| e.tag_name().name()) {
            Some("EnvironmentAction") => {
                s.notes.push("EnvironmentAction: the weather and the light are not simulated (the sensors see as on a clear day)".into());
                Ok(())
            }
            Some(other) => Err(self.src.unsupported(a, format!("the global action {other}"))),
            None => Err(self.src.error(a, "an empty GlobalAction")),
        }
    }

    /// One private action of the init: a teleport, a speed, a trajectory or a route.
    fn private_init(&self, pa: roxmltree::Node, p: &Params, who: &str) -> Result<Init, XoscError> {
        let src = self.src;
        let Some(action) = elements(pa).next() else { return Err(src.error(pa, "an empty PrivateAction")) };
        let mut out = Init::default();
        match action.tag_name().name() {
            "TeleportAction" => {
                let pos = child(action, "Position").ok_or_else(|| src.error(action, "no Position"))?;
                out.position = Some(self.position(pos, p)?);
            }
            "LongitudinalAction" => out.speed = Some(self.absolute_speed(action, p)?.0),
            "RoutingAction" => {
                let Some(r) = elements(action).next() else { return Err(src.error(action, "an empty RoutingAction")) };
                match r.tag_name().name() {
                    "FollowTrajectoryAction" => out.trajectory = Some(self.trajectory_of(r, p, who)?),
                    "AssignRouteAction" => out.route = Some(self.route_of(r, p)?),
                    other => return Err(src.unsupported(r, format!("the routing action {other}"))),
                }
            }
            other => return Err(src.unsupported(action, format!("the init action {other}"))),
        }
        Ok(out)
    }

    /// A `SpeedAction` to an `AbsoluteTargetSpeed` under `action` (a LongitudinalAction):
    /// the speed, and the seconds it takes (0 for a step).
    fn absolute_speed(&self, action: roxmltree::Node, p: &Params) -> Result<(f64, f64), XoscError> {
        let src = self.src;
        let speed = child(action, "SpeedAction").ok_or_else(|| match elements(action).next() {
            Some(o) => src.unsupported(o, format!("the longitudinal action {}", o.tag_name().name())),
            None => src.error(action, "no SpeedAction"),
        })?;
        let target = find(speed, "SpeedActionTarget").ok_or_else(|| src.error(speed, "no SpeedActionTarget"))?;
        let abs = child(target, "AbsoluteTargetSpeed").ok_or_else(|| match elements(target).next() {
            Some(o) => src.unsupported(o, format!("a {} (an absolute target speed is read)", o.tag_name().name())),
            None => src.error(target, "no target speed"),
        })?;
        let v = p.number(src, abs, "value")?;
        let seconds = match child(speed, "SpeedActionDynamics") {
            Some(d) => match d.attribute("dynamicsDimension") {
                Some("time") => p.number(src, d, "value")?,
                Some(other) => return Err(src.unsupported(d, format!("speed dynamics over {other} (over time is read)"))),
                None => 0.0,
            },
            None => 0.0,
        };
        Ok((v, seconds))
    }

    fn position(&self, pos: roxmltree::Node, p: &Params) -> Result<Position, XoscError> {
        let src = self.src;
        let Some(kind) = elements(pos).next() else { return Err(src.error(pos, "an empty Position")) };
        let int = |n: roxmltree::Node, a: &str| -> Result<i32, XoscError> {
            let x = p.number(src, n, a)?;
            if x.fract() != 0.0 {
                return Err(src.error(n, format!("{a} = {x} is not a whole number")));
            }
            Ok(x as i32)
        };
        Ok(match kind.tag_name().name() {
            "LanePosition" => {
                let (road, lane, s, offset) =
                    (p.text(src, kind, "roadId")?, int(kind, "laneId")?, p.number(src, kind, "s")?, p.number_or(src, kind, "offset", 0.0)?);
                // The lane must be on the road, and `s` within it.
                self.network.place(&road, lane, s, offset).map_err(|m| src.error(kind, m))?;
                let heading = child(kind, "Orientation").map(|o| p.number_or(src, o, "h", 0.0)).transpose()?;
                Position::Lane { road, lane, s, offset, heading }
            }
            "RoadPosition" => {
                Position::Road { road: p.text(src, kind, "roadId")?, s: p.number(src, kind, "s")?, t: p.number_or(src, kind, "t", 0.0)? }
            }
            "RelativeLanePosition" => Position::RelativeLane {
                entity: p.text(src, kind, "entityRef")?,
                dlane: int(kind, "dLane")?,
                ds: p.number(src, kind, "ds")?,
                offset: p.number_or(src, kind, "offset", 0.0)?,
            },
            "RelativeObjectPosition" => Position::RelativeObject {
                entity: p.text(src, kind, "entityRef")?,
                dx: p.number(src, kind, "dx")?,
                dy: p.number_or(src, kind, "dy", 0.0)?,
            },
            "RoutePosition" => {
                let r = child(kind, "RouteRef").ok_or_else(|| src.error(kind, "no RouteRef"))?;
                let waypoints = self.route_of(r, p)?;
                let inr = child(kind, "InRoutePosition").ok_or_else(|| src.error(kind, "no InRoutePosition"))?;
                let Some(at) = elements(inr).next() else { return Err(src.error(inr, "an empty InRoutePosition")) };
                match at.tag_name().name() {
                    "FromLaneCoordinates" => Position::Route {
                        waypoints,
                        path_s: p.number(src, at, "pathS")?,
                        lane: Some(int(at, "laneId")?),
                        offset: p.number_or(src, at, "laneOffset", 0.0)?,
                    },
                    "FromRoadCoordinates" => Position::Route {
                        waypoints,
                        path_s: p.number(src, at, "pathS")?,
                        lane: None,
                        offset: p.number_or(src, at, "t", 0.0)?,
                    },
                    other => {
                        return Err(src.unsupported(at, format!("a position in a route {other} (from lane or road coordinates is read)")))
                    }
                }
            }
            "TrajectoryPosition" => {
                let (along, t) = (p.number(src, kind, "s")?, p.number_or(src, kind, "t", 0.0)?);
                match child(kind, "TrajectoryRef").map(|_| self.trajectory_of(kind, p, "a position")).transpose()? {
                    Some(tr) if tr.clothoids.is_empty() => Position::Along { vertices: tr.vertices, s: along, t },
                    _ if t.abs() > 1e-9 => return Err(src.unsupported(kind, "a place beside a clothoid trajectory (`t` other than 0)")),
                    _ => Position::OnTrajectory { s: along },
                }
            }
            other => {
                return Err(src.unsupported(
                    kind,
                    format!("a {other} (lane, road, relative-lane, relative-object, route and trajectory positions are read)"),
                ))
            }
        })
    }

    /// The waypoints of a route: inline (`Route`) or a catalog's (`CatalogReference`).
    fn route_of(&self, holder: roxmltree::Node, p: &Params) -> Result<Vec<Position>, XoscError> {
        let src = self.src;
        if let Some(route) = child(holder, "Route") {
            return self.waypoints(src, route, p);
        }
        let reference = child(holder, "CatalogReference").ok_or_else(|| src.error(holder, "no Route or CatalogReference"))?;
        self.catalogs.with_entry(src, reference, p, |file, node, own| {
            Reader { src: file, catalogs: self.catalogs, network: self.network }.waypoints(file, node, own)
        })
    }

    fn waypoints(&self, file: &Source, route: roxmltree::Node, p: &Params) -> Result<Vec<Position>, XoscError> {
        let out: Vec<Position> = children(route, "Waypoint")
            .map(|w| child(w, "Position").ok_or_else(|| file.error(w, "no Position")).and_then(|pos| self.position(pos, p)))
            .collect::<Result<_, _>>()?;
        if out.len() < 2 {
            return Err(file.error(route, format!("a route of {} waypoints", out.len())));
        }
        Ok(out)
    }

    /// The trajectory a `FollowTrajectoryAction` (or a `TrajectoryPosition`) names.
    fn trajectory_of(&self, action: roxmltree::Node, p: &Params, who: &str) -> Result<Trajectory, XoscError> {
        let src = self.src;
        if let Some(inline) = child(action, "Trajectory") {
            return self.shape(src, inline, p, who);
        }
        let r = child(action, "TrajectoryRef").ok_or_else(|| src.error(action, "no Trajectory or TrajectoryRef"))?;
        if let Some(inline) = child(r, "Trajectory") {
            return self.shape(src, inline, p, who);
        }
        let reference = child(r, "CatalogReference").ok_or_else(|| src.error(r, "no Trajectory or CatalogReference"))?;
        self.catalogs.with_entry(src, reference, p, |file, node, own| self.shape(file, node, own, who))
    }

    fn shape(&self, file: &Source, t: roxmltree::Node, p: &Params, who: &str) -> Result<Trajectory, XoscError> {
        let name = p.text(file, t, "name")?;
        let shape = child(t, "Shape").ok_or_else(|| file.error(t, "no Shape"))?;
        let Some(kind) = elements(shape).next() else { return Err(file.error(shape, "an empty Shape")) };
        let reader = Reader { src: file, catalogs: self.catalogs, network: self.network };
        match kind.tag_name().name() {
            "Polyline" => {}
            "ClothoidSpline" => {
                let mut clothoids = Vec::new();
                let mut start = None;
                for seg in children(kind, "ClothoidSplineSegment") {
                    if start.is_none() {
                        let at = child(seg, "PositionStart")
                            .and_then(|ps| elements(ps).next().map(|_| ps))
                            .ok_or_else(|| file.error(seg, "the spline's first segment has no PositionStart"))?;
                        start = Some(reader.position(at, p)?);
                    }
                    clothoids.push(Clothoid {
                        curvature_start: p.number(file, seg, "curvatureStart")?,
                        curvature_end: p.number(file, seg, "curvatureEnd")?,
                        length: p.number(file, seg, "length")?,
                    });
                }
                let Some(start) = start else { return Err(file.error(kind, format!("the clothoid spline `{name}` has no segment"))) };
                return Ok(Trajectory { name, vertices: vec![start], clothoids });
            }
            other => return Err(file.unsupported(kind, format!("a {other} trajectory (a polyline or a clothoid spline is read)"))),
        }
        let vertices = children(kind, "Vertex")
            .map(|v| child(v, "Position").ok_or_else(|| file.error(v, "no Position")).and_then(|pos| reader.position(pos, p)))
            .collect::<Result<Vec<_>, _>>()?;
        if vertices.len() < 2 {
            return Err(file.error(kind, format!("the trajectory `{name}` has {} vertices", vertices.len())));
        }
        if who == "Ego" {
            if let (Some(a), Some(b)) = (along(&vertices[0]), along(&vertices[vertices.len() - 1])) {
                if b < a {
                    return Err(file.unsupported(kind, format!("the ego follows `{name}` backwards along the road: reversing (CPRA)")));
                }
            }
        }
        Ok(Trajectory { name, vertices, clothoids: vec![] })
    }

    fn story(&self, story: roxmltree::Node, s: &mut Scenario) -> Result<(), XoscError> {
        let src = self.src;
        for act in children(story, "Act") {
            for group in children(act, "ManeuverGroup") {
                let actors: Vec<String> = child(group, "Actors")
                    .into_iter()
                    .flat_map(|a| children(a, "EntityRef"))
                    .map(|e| s.params.text(src, e, "entityRef"))
                    .collect::<Result<_, _>>()?;
                for r in children(group, "CatalogReference") {
                    let entry = s.params.text(src, r, "entryName")?;
                    s.notes.push(format!("the manoeuvre `{entry}` from a catalog: it logs and sets the scenario's variables, which crosswalk's own records replace"));
                }
                for m in children(group, "Maneuver") {
                    for ev in children(m, "Event") {
                        let trigger = self.trigger(child(ev, "StartTrigger"), &s.params)?;
                        for a in children(ev, "Action") {
                            self.story_action(a, &actors, &trigger, s)?;
                        }
                    }
                }
            }
        }
        Ok(())
    }

    fn story_action(&self, a: roxmltree::Node, actors: &[String], trigger: &Trigger, s: &mut Scenario) -> Result<(), XoscError> {
        let src = self.src;
        let Some(pa) = child(a, "PrivateAction") else {
            let what = elements(a).next().map_or("nothing".into(), |e| e.tag_name().name().to_string());
            return Err(src.unsupported(a, format!("the story action {what}")));
        };
        let Some(kind) = elements(pa).next() else { return Err(src.error(pa, "an empty PrivateAction")) };
        let actor = actors.first().cloned().ok_or_else(|| src.error(a, "an action with no actor"))?;
        let p = s.params.clone();
        match kind.tag_name().name() {
            "SynchronizeAction" => {
                let master = p.text(src, kind, "masterEntityRef")?;
                let master_pos = child(kind, "TargetPositionMaster").ok_or_else(|| src.error(kind, "no TargetPositionMaster"))?;
                let target = child(kind, "TargetPosition").ok_or_else(|| src.error(kind, "no TargetPosition"))?;
                let target = match child(target, "TrajectoryPosition") {
                    Some(tp) if p.number_or(src, tp, "t", 0.0)?.abs() > 1e-9 => {
                        return Err(src.unsupported(tp, "a place beside a trajectory (`t` other than 0)"))
                    }
                    Some(tp) => Position::OnTrajectory { s: p.number(src, tp, "s")? },
                    None => self.position(target, &p)?,
                };
                let final_speed = find(kind, "FinalSpeed").and_then(|f| child(f, "AbsoluteSpeed"));
                let (speed, steady) = match final_speed {
                    Some(fs) => (
                        p.number(src, fs, "value")?,
                        child(fs, "TargetDistanceSteadyState").map(|d| p.number(src, d, "distance")).transpose()?,
                    ),
                    None => return Err(src.unsupported(kind, "a synchronisation without an absolute final speed")),
                };
                s.story.push(StoryAction::Synchronize {
                    actor,
                    master,
                    master_at: self.position(master_pos, &p)?,
                    target,
                    final_speed: speed,
                    steady_distance: steady,
                });
            }
            "LongitudinalAction" => {
                let (speed, seconds) = self.absolute_speed(kind, &p)?;
                s.story.push(StoryAction::Speed { actor, speed, seconds, trigger: trigger.clone() });
            }
            other => return Err(src.unsupported(kind, format!("the story action {other}"))),
        }
        Ok(())
    }

    fn trigger(&self, t: Option<roxmltree::Node>, p: &Params) -> Result<Trigger, XoscError> {
        let src = self.src;
        let Some(t) = t else { return Ok(Trigger::AtStart) };
        let conds: Vec<roxmltree::Node> = children(t, "ConditionGroup").flat_map(|g| children(g, "Condition")).collect();
        if let [c] = conds[..] {
            if let Some(rd) = find(c, "RelativeDistanceCondition") {
                // Only "within this longitudinal distance" is a `Near`; another rule or
                // measure is kept as described, not read as one.
                let rule = p.text(src, rd, "rule")?;
                let measure = rd.attribute("relativeDistanceType").map(|_| p.text(src, rd, "relativeDistanceType")).transpose()?;
                if matches!(rule.as_str(), "lessThan" | "lessOrEqual") && measure.as_deref().is_none_or(|m| m == "longitudinal") {
                    let from = find(c, "TriggeringEntities")
                        .and_then(|te| child(te, "EntityRef"))
                        .ok_or_else(|| src.error(c, "no triggering entity"))?;
                    let freespace = rd.attribute("freespace").map(|_| p.text(src, rd, "freespace")).transpose()?;
                    return Ok(Trigger::Near {
                        from: p.text(src, from, "entityRef")?,
                        to: p.text(src, rd, "entityRef")?,
                        distance: p.number(src, rd, "value")?,
                        freespace: matches!(freespace.as_deref(), Some("true" | "1")),
                    });
                }
            }
        }
        let names: Vec<&str> = conds.iter().map(|c| c.attribute("name").unwrap_or("?")).collect();
        Ok(Trigger::Other(names.join(", ")))
    }
}

/// How far along its road a position is, where the file says so.
fn along(p: &Position) -> Option<f64> {
    match p {
        Position::Lane { s, .. } | Position::Road { s, .. } => Some(*s),
        Position::RelativeLane { .. }
        | Position::RelativeObject { .. }
        | Position::Route { .. }
        | Position::OnTrajectory { .. }
        | Position::Along { .. } => None,
    }
}
