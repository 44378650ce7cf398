//! An OpenSCENARIO test case as an episode's world: the ego where and as fast as the case
//! starts it, the VRU as a scripted pedestrian timed to the ego as the case's
//! `SynchronizeAction` times it, and the obstructing cars as parked vehicles. Coordinates
//! are the road's own (netconvert keeps them), a footprint's centre as crosswalk places it.
//!
//! The VRU's acceleration over its first metres (`TargetDistanceSteadyState`) is walked at
//! half its final speed: a uniform acceleration from standstill takes as long over that
//! distance, so the VRU reaches the impact point when the case says.

use crosswalk_base::geometry::{rect_disc_contact, Rect};
use crosswalk_base::observe::in_sight;
use crosswalk_base::world::{Ego, Parked};

use crosswalk_openscenario::entity::{Entity, Kind};
use crosswalk_openscenario::odr::Placed;
use crosswalk_openscenario::{Position, Scenario as Xosc, StoryAction, TestCase, Trigger};
use crosswalk_sim::scenario::script::{PedestrianPlan, PlanStart, PlanTarget, Step};
use crosswalk_sim::scenario::{Budget, Dist, EgoStart, Pass, PedestrianActor, Scenario, ScenarioInstance, StartRule};
use nalgebra::Vector2;

/// What a case puts on the road.
#[derive(Debug, Clone, PartialEq)]
pub struct CaseWorld {
    pub name: String,
    /// The ego at its start: footprint centre, heading, test speed.
    pub ego: Ego,
    /// The ego's braking bound, m/s² (`Performance maxDeceleration`).
    pub max_deceleration: Option<f64>,
    /// The VRU, and what it is.
    pub vru: PedestrianPlan,
    pub vru_kind: Kind,
    pub parked: Vec<Parked>,
    /// Where the ego's front meets the VRU if neither changes course: the x of the VRU's
    /// near edge, and the VRU's centre's lateral place then, from the ego's centre line.
    pub impact_x: f64,
    pub impact_lateral: f64,
    /// The VRU goes along the ego's lane ahead of it (CPLA, CBLA), not across it: the
    /// case ends once the ego follows it (see [`FOLLOW_GAP`]) or has passed it.
    pub along: bool,
    /// Where on the ego's front the case declares the VRU is met, from its centre line
    /// (left positive), m: Euro NCAP's `Overlap` share of the width, from the side the VRU
    /// comes from (None: the case declares none).
    pub declared_impact: Option<f64>,
    /// The ego's OpenDRIVE road and lane.
    pub road: String,
    pub lane: i32,
    /// The carriageway at the VRU's line (south and north kerb: both directions' driving
    /// lanes), where the road file says.
    pub carriageway: Option<(f64, f64)>,
    /// The OpenDRIVE roads and lanes the ego's route goes on to past its own (through a
    /// junction), in order.
    pub onward: Vec<(String, i32)>,
    /// The ego turns at a junction (CPTA): the SUMO edges of its route, and the world is
    /// in that route's frame (x along it, y across it).
    pub turn: Option<Turned>,
}

/// A case whose ego turns at a junction, put in its route's frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Turned {
    /// The ego's SUMO edges, its own first (as `sumo`'s `ego_edge`).
    pub edges: String,
}

/// Which way an ego's trajectory turns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Turn {
    Left,
    Right,
}

/// Where a turning case's ego route runs: given the ego's OpenDRIVE road and lane and the
/// way it turns, its SUMO edges and their route's centre line (or why not).
pub type FrameOf<'a> = &'a dyn Fn(&str, i32, Turn) -> Result<(String, crosswalk_base::frame::Path), String>;

/// How far past the VRU's line the ego's rear must get for the case to finish, m: the
/// ego goes on past the conflict, not just stops short of it.
pub const RUN_OUT: f64 = 20.0;

/// A case with the VRU going along the lane ends once the ego follows it: within this gap
/// plus two seconds of the VRU's speed behind it, m, no faster than it (as the protocol's
/// test ends at the VRU's speed); or when the ego has passed it by this gap.
pub const FOLLOW_GAP: f64 = 6.0;

/// The finish line of a case with the VRU along the lane: out of reach, m.
const ALONG_FINISH: f64 = 1.0e6;

/// The time a case allows, as for the catalogue: 1.5 × (the route at the test speed, or at
/// the catalogue's 10 m/s when the test is faster, plus the VRU's time on the carriageway).
const BUDGET_MARGIN: f64 = 1.5;

impl CaseWorld {
    /// The case as a scenario of one episode (every seed the same): the ego where, as big
    /// and as fast as the case starts it, braking at its `maxDeceleration`; the VRU on its
    /// script; the obstructing cars parked; the finish `RUN_OUT` past the VRU's line.
    pub fn scenario(&self, source: &str) -> Scenario {
        let instance = ScenarioInstance {
            scenario: self.name.clone(),
            seed: 0,
            ego_start_speed: Some(self.ego.speed),
            pedestrians: vec![self.vru.clone()],
            traffic: vec![],
            parked: self.parked.clone(),
            budget: Some(Budget { speed: self.ego.speed.clamp(0.1, Budget::default().speed), margin: BUDGET_MARGIN }),
            ego: Some(EgoStart {
                x: self.ego.x,
                y: self.ego.y,
                length: self.ego.length,
                width: self.ego.width,
                brake: self.max_deceleration,
            }),
            // A VRU along the lane is never left behind by reaching a line: the case ends
            // when the ego follows it or has passed it (`finish_behind`).
            finish_x: Some(if self.along { ALONG_FINISH } else { self.impact_x.max(self.vru.x) + RUN_OUT }),
            finish_behind: self.along.then_some(FOLLOW_GAP),
            carriageway: self.carriageway,
        };
        Scenario {
            name: self.name.clone(),
            description: format!("{} ({})", self.name, self.vru_kind.name()),
            source: source.into(),
            ego_start_speed: None,
            crossing_x: Dist::Fixed(self.vru.x),
            start: StartRule::Impact { offset: Dist::Fixed(0.0), delay: Dist::Fixed(0.0), lane: None },
            pedestrians: vec![],
            traffic: vec![],
            parked: vec![],
            budget: Budget { speed: self.ego.speed.clamp(0.1, Budget::default().speed), margin: BUDGET_MARGIN },
            fixed: Some(Box::new(instance)),
            network: None,
            crossing_id: None,
            crossing_sidewalk: None,
            at_crossing: None,
            finish_x: None,
        }
    }
}

/// Why a case cannot be put on the road yet.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{case}: {why}")]
pub struct CaseError {
    pub case: String,
    pub why: String,
}

/// The world of a crossing case (the VRU on a trajectory across the ego's lane, timed by a
/// `SynchronizeAction`: CPNA, CPFA, CPNCO).
pub fn world(case: &TestCase) -> Result<CaseWorld, CaseError> {
    world_with(case, &|_, _, _| Err("the ego turns at a junction: its route needs the network".into()))
}

/// [`world`], with `frame` giving a turning ego's route (CPTA).
pub fn world_with(case: &TestCase, frame: FrameOf) -> Result<CaseWorld, CaseError> {
    let s = &case.scenario;
    let fail = |why: String| CaseError { case: case.name.clone(), why };
    let ego_e = s.entity("Ego").ok_or_else(|| fail("no entity `Ego`".into()))?;
    let vru_e = s.entities.iter().find(|e| e.kind.vulnerable()).ok_or_else(|| fail("no pedestrian, cyclist or motorcyclist".into()))?;
    let ego_init = s.init.get("Ego").ok_or_else(|| fail("the ego has no init".into()))?;
    // On a clothoid trajectory (a turn), the ego starts where it starts.
    let trajectory = ego_init.trajectory.as_ref().filter(|t| !t.clothoids.is_empty());
    let start_at = ego_init.position.as_ref().or(trajectory.and_then(|t| t.vertices.first()));
    let start = place(s, start_at.ok_or_else(|| fail("the ego has no start position".into()))?).map_err(&fail)?;
    let speed = ego_init.speed.ok_or_else(|| fail("the ego has no start speed".into()))?;
    let mut ego = footprint(ego_e, start, speed);
    let turn = match trajectory.map(|t| t.turn()) {
        Some(a) if a > 0.3 => Some(Turn::Left),
        Some(a) if a < -0.3 => Some(Turn::Right),
        _ => None,
    };
    let mut turned = None;
    let mut route_frame = None;
    if let Some(t) = turn {
        let Some(Position::Lane { road, lane, .. }) = start_at else {
            return Err(fail("a turning ego that does not start on a lane".into()));
        };
        let (edges, path) = frame(road, *lane, t).map_err(&fail)?;
        let (x, y, heading) = crosswalk_base::frame::pose_to_frame(Some(&path), ego.x, ego.y, ego.heading);
        ego = Ego { x, y, heading, ..ego };
        turned = Some(Turned { edges });
        route_frame = Some(path);
    }
    let along = !s.story.iter().any(|a| matches!(a, StoryAction::Synchronize { actor, .. } if *actor == vru_e.name));
    let c = if along { ahead(s, vru_e, &ego) } else { crossing(s, vru_e, ego_e, &ego, route_frame.as_ref()) }.map_err(&fail)?;
    let mut parked = parked_cars(s).map_err(&fail)?;
    if let Some(f) = &route_frame {
        for v in &mut parked {
            (v.x, v.y) = f.to_frame(v.x, v.y);
        }
    }
    let road = match start_at {
        Some(Position::Lane { road, lane, .. }) if turned.is_some() => {
            EgoRoad { road: road.clone(), lane: *lane, carriageway: None, onward: vec![] }
        }
        _ => ego_road(s, ego_init.position.as_ref(), &c.line_at).map_err(&fail)?,
    };
    let declared_impact = s.number("Overlap").map(|overlap| {
        let side = s.number("VRU_trajectoryOrientation").unwrap_or(1.0);
        side * (ego.width * overlap / 100.0 - ego.width / 2.0)
    });
    let mut w = CaseWorld {
        along,
        declared_impact,
        road: road.road,
        lane: road.lane,
        carriageway: road.carriageway,
        onward: road.onward,
        name: case.name.clone(),
        ego,
        max_deceleration: ego_e.max_deceleration,
        vru: c.vru,
        vru_kind: vru_e.kind,
        parked,
        impact_x: c.impact_x,
        impact_lateral: c.impact_lateral,
        turn: turned,
    };
    // A VRU going along the lane is met where the ego catches up with it.
    if along {
        let meet = meeting(&w, 0.01).ok_or_else(|| fail("the ego at its test speed never catches up with the VRU".into()))?;
        w.impact_x = meet;
    }
    Ok(w)
}

/// Where the ego's front is when, driving straight on at its test speed, it first touches
/// the VRU walking its script (None: it never does within a minute), m.
pub fn meeting(w: &CaseWorld, dt: f64) -> Option<f64> {
    let mut ego = w.ego;
    let mut actor = PedestrianActor::new(w.vru.clone(), ego.speed);
    for step in 0..((60.0 / dt) as usize) {
        actor.advance(dt, step as f64 * dt, &ego);
        let rect = Rect { center: Vector2::new(ego.x, ego.y), heading: ego.heading, length: ego.length, width: ego.width };
        let p = &actor.state;
        if rect_disc_contact(&rect, Vector2::new(p.x, p.y), p.radius) {
            return Some(ego.front_x());
        }
        ego.x += ego.speed * dt;
    }
    None
}

/// A VRU ahead in the ego's lane, going its way (CPLA, CBLA): placed relative to the ego,
/// it sets off when the ego's front comes within the trigger distance of its back
/// (`RelativeDistanceCondition`, freespace), reaches its final speed over the
/// acceleration's time (walked at half that speed), and goes on along the road.
fn ahead(s: &Xosc, vru_e: &Entity, ego: &Ego) -> Result<Crossing, String> {
    let vru_name = &vru_e.name;
    let speed = s.story.iter().find_map(|a| match a {
        StoryAction::Speed { actor, speed, seconds, trigger: Trigger::Near { from, to, distance, freespace } }
            if actor == vru_name && from == "Ego" && to == vru_name =>
        {
            Some((*speed, *seconds, *distance, *freespace))
        }
        _ => None,
    });
    let Some((v, seconds, trigger, freespace)) = speed else {
        return Err(format!("`{vru_name}` is neither timed to the ego by a SynchronizeAction nor set off by its approach"));
    };
    let init = s.init.get(vru_name).and_then(|i| i.position.as_ref()).ok_or_else(|| format!("`{vru_name}` has no start position"))?;
    let at = place(s, init)?;
    if v.is_nan() || v <= 0.0 || seconds.is_nan() || seconds < 0.0 || trigger.is_nan() || (at.heading - ego.heading).abs() > 0.1 {
        return Err(format!("`{vru_name}` does not go along the ego's lane: final speed {v} m/s over {seconds} s, trigger {trigger} m"));
    }
    let half = vru_e.length / 2.0;
    let x = at.x + vru_e.center_x;
    // The trigger is the ego's front that far from the VRU's back (freespace), or centre.
    let gap = trigger + if freespace { half } else { 0.0 };
    let accel = v * seconds / 2.0;
    let mut steps = Vec::new();
    if accel > 1e-6 {
        steps.push(Step::Walk { to: PlanTarget::Along(accel), speed: v / 2.0 });
    }
    steps.push(Step::Walk { to: PlanTarget::Along(s.network.roads.values().map(|r| r.length).fold(0.0, f64::max)), speed: v });
    let vru = PedestrianPlan {
        id: vru_id(vru_e.kind),
        radius: vru_e.width.max(vru_e.length) / 2.0,
        x,
        start_y: at.y,
        kerbs: (at.y - 0.01, at.y + 0.01),
        start: PlanStart::Within { gap },
        steps,
        crosses: true,
        exact: true,
    };
    Ok(Crossing { vru, impact_x: x - half, impact_lateral: at.y - ego.y, line_at: init.clone() })
}

/// A VRU's crossing of the ego's road, as its script and where it meets the ego.
struct Crossing {
    vru: PedestrianPlan,
    impact_x: f64,
    impact_lateral: f64,
    /// Where its trajectory starts.
    line_at: Position,
}

/// The VRU's crossing: its trajectory across the lane, its target on it, and the ego at
/// that moment (the `SynchronizeAction` that times it to the ego).
fn crossing(s: &Xosc, vru_e: &Entity, ego_e: &Entity, ego: &Ego, frame: Option<&crosswalk_base::frame::Path>) -> Result<Crossing, String> {
    let vru_name = &vru_e.name;
    let sync = s.story.iter().find_map(|a| match a {
        StoryAction::Synchronize { actor, master, master_at, target, final_speed, steady_distance }
            if actor == vru_name && master == "Ego" =>
        {
            Some((master_at, target, *final_speed, *steady_distance))
        }
        _ => None,
    });
    let Some((master_at, target, v, steady)) = sync else {
        return Err(format!("`{vru_name}` is not timed to the ego by a SynchronizeAction (only the crossing cases are driven yet)"));
    };
    let (a, b, target_s, line_at) = vru_path(s, vru_name, target)?;
    // In a turning ego's frame, the VRU's line crosses its route where its offset changes
    // sign: it is taken across the route there, its lengths (and so its speeds) scaled by
    // how much of its line lies across the route, so that it keeps its times.
    let (a, b, scale) = match frame {
        None => (a, b, 1.0),
        Some(f) => across_route(f, a, b, vru_name)?,
    };
    let (target_s, v, steady) = (target_s * scale, v * scale, steady.map(|d| d * scale));
    let across = (b.y - a.y).abs();
    if (a.x - b.x).abs() > 0.01 || across < 0.1 {
        return Err(format!(
            "`{vru_name}`'s path is not a straight crossing of the road: from ({:.2}, {:.2}) to ({:.2}, {:.2})",
            a.x, a.y, b.x, b.y
        ));
    }
    if v.is_nan() || v <= 0.0 || steady.is_some_and(|d| d.is_nan() || d < 0.0) || !(0.0..=across).contains(&target_s) {
        return Err(format!(
            "the VRU's synchronisation does not hold: final speed {v} m/s, steady over {steady:?} m, target {target_s} m along a crossing of {across:.2} m"
        ));
    }
    let dir = (b.y - a.y).signum();
    // A turning case's synchronisation corrects for its clothoid's offset from the lane
    // centre and its side slip at the impact; on the route's centre line the VRU is met
    // where the case names it, at the centre of the ego's front (the `-50` of CPTA).
    let target_y = if frame.is_some() { ego.y } else { a.y + dir * target_s };
    let target_s = (target_y - a.y).abs();
    // The ego's reference point (its rear axle) is at `master` when the VRU is at its
    // target: its front is then `center_x + length / 2` ahead of it. A turning ego's front
    // then touches the VRU's near side where its line crosses the route.
    let impact_front = match frame {
        Some(_) => a.x - vru_e.width / 2.0,
        None => place(s, master_at)?.x + ego_e.center_x + ego_e.length / 2.0,
    };
    let accel_to = target_s - steady.unwrap_or(target_s).min(target_s);
    // Its approach at half its final speed, unless that is too slow to be at its target
    // when the ego at its test speed is at the impact: a SynchronizeAction then speeds it up.
    let available = (impact_front - ego.front_x()) / ego.speed.max(0.1);
    let steady_time = (target_s - accel_to) / v;
    let approach = if accel_to > 1e-6 && accel_to / (v / 2.0) + steady_time > available && available > steady_time + 1e-6 {
        accel_to / (available - steady_time)
    } else {
        v / 2.0
    };
    let mut steps = Vec::new();
    if accel_to > 1e-6 {
        steps.push(Step::Walk { to: PlanTarget::Y(a.y + dir * accel_to), speed: approach });
    }
    steps.push(Step::Walk { to: PlanTarget::Y(b.y), speed: v });
    // On its trajectory's own line. The actor times the ego's front reaching that line;
    // the case times the moment the front is at `impact_front`, that much before.
    let vru = PedestrianPlan {
        id: vru_id(vru_e.kind),
        // A cyclist is a disc as long as its bicycle: its front wheel reaches the ego first.
        radius: if vru_e.kind.vulnerable() && !matches!(vru_e.kind, Kind::Pedestrian { .. }) {
            vru_e.width.max(vru_e.length) / 2.0
        } else {
            vru_e.width / 2.0
        },
        x: a.x,
        start_y: a.y,
        kerbs: (a.y.min(b.y), a.y.max(b.y)),
        start: PlanStart::Impact {
            offset: target_y - ego.y,
            delay: (impact_front - a.x) / ego.speed.max(0.1),
            pass: Pass::First,
            lane_y: None,
        },
        steps,
        crosses: true,
        exact: true,
    };
    Ok(Crossing { vru, impact_x: impact_front, impact_lateral: target_y - ego.y, line_at })
}

/// A VRU's line from `a` to `b` (world) in a turning ego's route frame `f`: across the
/// route where it crosses it, its ends' offsets kept; and the share of its length that lies
/// across the route (its lengths and speeds are scaled by it, so that it keeps its times).
fn across_route(f: &crosswalk_base::frame::Path, a: Placed, b: Placed, vru_name: &str) -> Result<(Placed, Placed, f64), String> {
    let Some((at, angle)) = f.crossing((a.x, a.y), (b.x, b.y)) else {
        return Err(format!("`{vru_name}`'s path does not cross the ego's route through the junction"));
    };
    if angle < CROSSING_ANGLE {
        return Err(format!(
            "`{vru_name}`'s path meets the ego's turn at {:.0}°: it comes along the road (an oncoming vehicle, as in CMFtap), not across it, and a VRU on such a line is not put on the road yet",
            angle.to_degrees()
        ));
    }
    let (sa, da) = f.to_frame(a.x, a.y);
    let (sb, db) = f.to_frame(b.x, b.y);
    // Seen from the route, the line must run across it, not along it (an oncoming
    // vehicle's line projects onto the route far before and past the crossing).
    if (sa - at).abs() + (sb - at).abs() > 0.5 * (db - da).abs() {
        return Err(format!(
            "`{vru_name}`'s path runs along the ego's route through the turn, not across it (an oncoming vehicle, as in CMFtap): a VRU on such a line is not put on the road yet"
        ));
    }
    let k = (db - da).abs() / (b.x - a.x).hypot(b.y - a.y).max(1e-9);
    Ok((Placed { x: at, y: da, heading: 0.0 }, Placed { x: at, y: db, heading: 0.0 }, k))
}

/// A turning ego's VRU crosses its route at this angle or more (radians, 50°); one on a line
/// nearer the route's own direction comes along the road.
const CROSSING_ANGLE: f64 = 0.8727;

/// How far past its start on its route a VRU's crossing is drawn to, m.
const ROUTE_CROSSING: f64 = 40.0;

/// The VRU's path across the road: its trajectory's two vertices, or its route from where it
/// starts on it to `ROUTE_CROSSING` on; how far along it its synchronisation target is; and
/// where the path starts, as the file gives it.
fn vru_path(s: &Xosc, vru_name: &str, target: &Position) -> Result<(Placed, Placed, f64, Position), String> {
    let init = s.init.get(vru_name).ok_or_else(|| format!("`{vru_name}` has no init"))?;
    if let Some(trajectory) = &init.trajectory {
        let ends: Vec<Placed> = trajectory.vertices.iter().map(|p| place(s, p)).collect::<Result<_, _>>()?;
        let [a, b] = ends[..] else {
            return Err(format!("the trajectory `{}` has {} vertices, not the two of a crossing", trajectory.name, ends.len()));
        };
        let &Position::OnTrajectory { s: target_s } = target else {
            return Err("the VRU's target is not a place on its trajectory".into());
        };
        return Ok((a, b, target_s, trajectory.vertices[0].clone()));
    }
    let Some(start @ Position::Route { waypoints, path_s, lane, offset }) = &init.position else {
        return Err(format!("`{vru_name}` follows no trajectory and starts on no route"));
    };
    let a = place(s, start)?;
    let on = Position::Route { waypoints: waypoints.clone(), path_s: path_s + ROUTE_CROSSING, lane: *lane, offset: *offset };
    let b = place(s, &on)?;
    let Position::Route { path_s: target_path, .. } = target else {
        return Err("the VRU's target is not a place on its route".into());
    };
    Ok((a, b, target_path - path_s, start.clone()))
}

/// The VRU's id, as the prompt and the screen name it: what it is (`adult0`, `child0`,
/// `cyclist0`, `motorcyclist0`).
fn vru_id(kind: Kind) -> String {
    format!("{}0", kind.name())
}

/// The ego's OpenDRIVE road and lane, and the carriageway there.
struct EgoRoad {
    road: String,
    lane: i32,
    carriageway: Option<(f64, f64)>,
    /// The roads (and lanes) its route goes on to, past junctions.
    onward: Vec<(String, i32)>,
}

/// The ego's road and lane, and the carriageway (both directions' driving lanes) where the
/// VRU's path starts (`at`, a place on the ego's road).
fn ego_road(s: &Xosc, ego: Option<&Position>, at: &Position) -> Result<EgoRoad, String> {
    // On a route: its first road, and the roads past it (through junctions).
    if let Some(Position::Route { waypoints, lane, .. }) = ego {
        let (from, to) = route_ends(waypoints)?;
        let legs = s.network.route(from, to)?;
        let lane = lane.unwrap_or(from.1);
        let onward = legs
            .iter()
            .skip(1)
            .filter(|l| s.network.roads.get(&l.road).is_some_and(|r| r.junction.is_none()))
            .map(|l| (l.road.clone(), if l.to >= l.from { -lane.abs() } else { lane.abs() }))
            .collect();
        let carriageway = s.network.roads.get(from.0).and_then(|r| r.carriageway(from.2)).map(|(r, l)| (r.y.min(l.y), r.y.max(l.y)));
        return Ok(EgoRoad { road: from.0.to_string(), lane, carriageway, onward });
    }
    let Some(Position::Lane { road, lane, .. }) = ego else {
        return Err("the ego does not start on a lane".into());
    };
    let line_s = match at {
        Position::Lane { s: along, .. } => Some(*along),
        _ => None,
    };
    let carriageway = line_s.and_then(|along| s.network.roads.get(road)?.carriageway(along)).map(|(r, l)| (r.y.min(l.y), r.y.max(l.y)));
    Ok(EgoRoad { road: road.clone(), lane: *lane, carriageway, onward: vec![] })
}

/// The physical bound of a case: whether a driver that brakes at the ego's
/// `maxDeceleration` from the first moment it can see the VRU (in its line of sight past the
/// parked cars, within `range`) stops short of it, the VRU walking its script as it would
/// for the constant driver. A red cell this calls unavoidable is "no driver could", not
/// "this driver did not".
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bound {
    /// When the VRU is first in sight, s, and how far the ego's front is then from the
    /// impact line, m (None: never in sight before the impact).
    pub seen: Option<(f64, f64)>,
    pub avoidable: bool,
}

/// The case's physical bound (see [`Bound`]); `dt` is the step of the check, s.
pub fn physical_bound(w: &CaseWorld, range: f64, dt: f64) -> Bound {
    let decel = w.max_deceleration.unwrap_or(crosswalk_base::config::EgoConfig::default().a_max);
    // The VRU's places over time, as the constant driver meets them.
    let mut ego = w.ego;
    let mut actor = PedestrianActor::new(w.vru.clone(), ego.speed);
    let mut track = Vec::new();
    let mut seen = None;
    for step in 0..((60.0 / dt) as usize) {
        let time = step as f64 * dt;
        actor.advance(dt, time, &ego);
        let p = actor.state.clone();
        let near = (p.x - ego.x).hypot(p.y - ego.y) <= range;
        if seen.is_none() && near && in_sight(&ego, &p, &w.parked) && ego.front_x() < w.impact_x {
            seen = Some((time, w.impact_x - ego.front_x()));
        }
        track.push(p);
        if ego.front_x() > w.impact_x + w.ego.length {
            break;
        }
        ego.x += ego.speed * dt;
    }
    let Some((t_seen, _)) = seen else { return Bound { seen, avoidable: false } };
    // Brake from then on: does the ego touch the VRU where it walks?
    let mut ego = w.ego;
    for (step, p) in track.iter().enumerate() {
        let time = step as f64 * dt;
        let rect = Rect { center: Vector2::new(ego.x, ego.y), heading: ego.heading, length: ego.length, width: ego.width };
        if rect_disc_contact(&rect, Vector2::new(p.x, p.y), p.radius) {
            return Bound { seen, avoidable: false };
        }
        if time >= t_seen {
            ego.speed = (ego.speed - decel * dt).max(0.0);
        }
        ego.x += ego.speed * dt;
    }
    Bound { seen, avoidable: true }
}

/// The cars of a case other than the ego, standing where its init puts them.
fn parked_cars(s: &Xosc) -> Result<Vec<Parked>, String> {
    s.entities
        .iter()
        .filter(|e| e.kind == Kind::Car && e.name != "Ego")
        .map(|e| {
            let pos = s.init.get(&e.name).and_then(|i| i.position.as_ref()).ok_or_else(|| format!("`{}` has no start position", e.name))?;
            let f = footprint(e, place(s, pos)?, 0.0);
            Ok(Parked { id: format!("parked{}", e.name), x: f.x, y: f.y, length: e.length, width: e.width })
        })
        .collect()
}

/// An entity's footprint at `at` (its reference point), moving at `speed`.
fn footprint(e: &Entity, at: Placed, speed: f64) -> Ego {
    Ego {
        x: at.x + e.center_x * at.heading.cos(),
        y: at.y + e.center_x * at.heading.sin(),
        heading: at.heading,
        speed,
        accel: 0.0,
        length: e.length,
        width: e.width,
    }
}

/// A position of the case on its road; a relative one from the entity it names.
fn place(s: &Xosc, p: &Position) -> Result<Placed, String> {
    match p {
        Position::Lane { road, lane, s: along, offset, .. } => s.network.place(road, *lane, *along, *offset),
        Position::RelativeLane { entity, dlane, ds, offset } => {
            let Some(Position::Lane { road, lane, s: along, .. }) = s.init.get(entity).and_then(|i| i.position.as_ref()) else {
                return Err(format!("a position relative to `{entity}`, which has no lane position"));
            };
            // Lanes are numbered from the centre out, with no lane 0: step over it.
            let mut to = lane + dlane;
            if to == 0 || (*lane < 0) != (to < 0) {
                to += dlane.signum();
            }
            let lane = to;
            s.network.place(road, lane, along + ds, *offset)
        }
        Position::RelativeObject { entity, dx, dy } => {
            let at = s
                .init
                .get(entity)
                .and_then(|i| i.position.as_ref())
                .ok_or_else(|| format!("a position relative to `{entity}`, which has no start position"))?;
            let base = place(s, at)?;
            let (sin, cos) = base.heading.sin_cos();
            Ok(Placed { x: base.x + dx * cos - dy * sin, y: base.y + dx * sin + dy * cos, heading: base.heading })
        }
        Position::Route { waypoints, path_s, lane, offset } => {
            let (from, to) = route_ends(waypoints)?;
            s.network.place_on_route(from, to, *path_s, lane.unwrap_or(0), *offset)
        }
        Position::Road { road, s: along, t } => {
            let r = s.network.roads.get(road).ok_or_else(|| format!("no road `{road}` in the road file"))?;
            Ok(r.place_t(*along, *t))
        }
        Position::Along { vertices, s: along, t } => {
            let pts: Vec<Placed> = vertices.iter().map(|v| place(s, v)).collect::<Result<_, _>>()?;
            let path = crosswalk_base::frame::Path::new(&pts.iter().map(|p| (p.x, p.y)).collect::<Vec<_>>())
                .ok_or_else(|| "a trajectory of no length".to_string())?;
            let (x, y) = path.to_world(*along, *t);
            Ok(Placed { x, y, heading: path.heading_at(*along) })
        }
        other => Err(format!("a position this driver does not place yet: {other:?}")),
    }
}

/// A route's start `(road, lane, s)` and end `(road, s)`.
type RouteEnds<'a> = ((&'a str, i32, f64), (&'a str, f64));

/// A route's first and last waypoints, as the network routes them: `(road, lane, s)` and
/// `(road, s)`.
fn route_ends(waypoints: &[Position]) -> Result<RouteEnds<'_>, String> {
    match (waypoints.first(), waypoints.last()) {
        (Some(Position::Lane { road: r0, lane, s: s0, .. }), Some(Position::Lane { road: r1, s: s1, .. })) => {
            Ok(((r0.as_str(), *lane, *s0), (r1.as_str(), *s1)))
        }
        _ => Err("a route whose waypoints are not lane positions".into()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Drive the case's ego straight at its test speed (the constant driver) with the VRU
    /// on its script, until they touch: where on the ego's front the VRU is then, from the
    /// ego's centre line, m (None: they never touch).
    pub(crate) fn contact_lateral(w: &CaseWorld) -> Option<f64> {
        let dt = 0.01;
        let mut ego = w.ego;
        let mut actor = PedestrianActor::new(w.vru.clone(), ego.speed);
        for step in 0..20_000 {
            let time = step as f64 * dt;
            actor.advance(dt, time, &ego);
            let rect = Rect { center: Vector2::new(ego.x, ego.y), heading: ego.heading, length: ego.length, width: ego.width };
            let p = &actor.state;
            if rect_disc_contact(&rect, Vector2::new(p.x, p.y), p.radius) {
                return Some(p.y - ego.y);
            }
            ego.x += ego.speed * dt;
        }
        None
    }

    /// The cases of a variation file of the suite beside the repository, if it is there.
    pub(crate) fn suite_cases(file: &str) -> Option<Vec<TestCase>> {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/ncap");
        let path = crosswalk_openscenario::suite::folder(&dir).join("Variations").join(file);
        if !path.is_file() {
            eprintln!("skipped: no Euro NCAP suite at {} (clone vectorgrp/OSC-NCAP-scenarios there)", dir.display());
            return None;
        }
        Some(crosswalk_openscenario::suite::read_file(&path).unwrap().cases)
    }

    #[test]
    fn the_constant_driver_meets_the_vru_where_the_case_says() {
        for file in [
            "NCAP_AEB_VRU_CPNA-25_Variation_2023.xosc",
            "NCAP_AEB_VRU_CPNA-75_Variation_2023.xosc",
            "NCAP_AEB_VRU_CPFA-50_Variation_2023.xosc",
            "NCAP_AEB_VRU_CPNCO-50_Variation_2023.xosc",
        ] {
            let Some(cases) = suite_cases(file) else { return };
            assert!(cases.len() >= 11, "{file}");
            for case in &cases {
                let w = world(case).unwrap_or_else(|e| panic!("{e}"));
                // The declared point: H = width × overlap − width / 2, on the VRU's side.
                let overlap = case.scenario.number("Overlap").unwrap() / 100.0;
                let h = w.ego.width * overlap - w.ego.width / 2.0;
                let side = case.scenario.number("VRU_trajectoryOrientation").unwrap_or(1.0);
                let want = side * h;
                assert!((w.declared_impact.unwrap() - want).abs() < 1e-9);
                let got = contact_lateral(&w).unwrap_or_else(|| panic!("{}: the constant driver never touches the VRU", case.name));
                assert!(
                    (got - want).abs() <= 0.15,
                    "{}: contact {got:.3} m from the ego's centre line, the case says {want:.3}",
                    case.name
                );
            }
        }
    }

    #[test]
    fn the_obstructing_cars_stand_beside_the_ego_s_lane_ahead_of_the_child() {
        let Some(cases) = suite_cases("NCAP_AEB_VRU_CPNCO-50_50kph_2023.xosc") else { return };
        let w = world(&cases[0]).unwrap();
        assert_eq!(w.vru_kind, Kind::Pedestrian { child: true });
        assert_eq!(w.parked.len(), 2, "{:?}", w.parked);
        for p in &w.parked {
            assert!(p.x < w.vru.x, "{} stands past the child, not before it", p.id);
            assert!((p.y - w.ego.y).abs() > w.ego.width, "{} in the ego's path", p.id);
            assert_eq!((p.y - w.ego.y).signum(), (w.vru.start_y - w.ego.y).signum(), "{} on the other side from the child", p.id);
        }
        assert_eq!(w.max_deceleration, Some(10.0));
    }

    #[test]
    fn the_physical_bound_tells_a_visible_crossing_from_a_hidden_child() {
        // The adult in plain view is seen from the start, or from the edge of the range:
        // with 10 m/s² of braking it can be avoided at every test speed.
        let range = 60.0;
        let Some(open) = suite_cases("NCAP_AEB_VRU_CPNA-25_Variation_2023.xosc") else { return };
        for case in &open {
            let w = world(case).unwrap();
            let b = physical_bound(&w, range, 0.01);
            let from = (w.impact_x - w.ego.front_x()).min(range - w.ego.length);
            assert!(b.avoidable && b.seen.is_some_and(|(_, d)| d >= from - 0.5), "{}: {b:?}, in sight from {from:.1} m", case.name);
        }
        // The child behind the parked cars comes into sight late, under 2 s before the
        // impact at every speed, and not at the start; once a speed cannot be avoided, no
        // faster one can.
        let Some(hidden) = suite_cases("NCAP_AEB_VRU_CPNCO-50_Variation_2023.xosc") else { return };
        let bounds: Vec<(String, f64, Bound)> = hidden
            .iter()
            .map(|c| {
                let w = world(c).unwrap();
                (c.name.clone(), w.ego.speed, physical_bound(&w, range, 0.01))
            })
            .collect();
        for (name, v, b) in &bounds {
            let (t, d) = b.seen.unwrap_or_else(|| panic!("{name}: never in sight"));
            assert!(t > 0.0 && d / v < 2.0, "{name}: in sight at {t:.2} s, {d:.1} m ({:.2} s) before the impact", d / v);
        }
        assert!(bounds[0].2.avoidable, "{bounds:?}");
        let first_red = bounds.iter().position(|(_, _, b)| !b.avoidable).unwrap_or(bounds.len());
        assert!(bounds[first_red..].iter().all(|(_, _, b)| !b.avoidable), "{bounds:?}");
    }
}
