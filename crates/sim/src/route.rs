//! The ego's route through a SUMO network file: the network read (its edges, lanes,
//! crossings and connections), the route's centre line through the junctions it turns at
//! (the lanes and internal junction lanes SUMO's connections give), the road in that
//! route's frame, and the crossings the route passes.

use crate::simulator::SimError;
use crosswalk_base::frame::Path as RoutePath;
use crosswalk_base::world::{Lane, Road};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// One lane of a network edge.
#[derive(Debug, Clone, PartialEq)]
pub struct NetLane {
    pub id: String,
    pub index: i32,
    pub width: f64,
    /// Only pedestrians may use it (a sidewalk, a crossing, a walking area).
    pub sidewalk: bool,
    pub shape: Vec<(f64, f64)>,
}

/// One edge: a road, or an internal one (`:…`: a junction's lane, crossing or walking area).
#[derive(Debug, Clone, PartialEq)]
pub struct NetEdge {
    pub id: String,
    /// `crossing`, `walkingarea`, `internal`, or empty for a normal edge.
    pub function: String,
    pub from: String,
    pub to: String,
    /// The edges a crossing crosses.
    pub crossing_edges: Vec<String>,
    pub lanes: Vec<NetLane>,
}

/// A connection from a lane of one edge to a lane of the next, through internal lanes.
#[derive(Debug, Clone, PartialEq)]
struct Connection {
    from: String,
    to: String,
    from_lane: i32,
    to_lane: i32,
    via: Option<String>,
    /// SUMO's direction of the turn: `s` straight, `l` left, `r` right, `t` turnaround.
    dir: String,
}

/// A SUMO network file, read.
#[derive(Debug, Clone)]
pub struct Network {
    pub file: PathBuf,
    pub edges: Vec<NetEdge>,
    by_id: HashMap<String, usize>,
    connections: Vec<Connection>,
}

/// A crossing the route passes: where along it, and its ends across it.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct CrossingOnRoute {
    pub id: String,
    /// The distance along the route where the crossing's centre line meets it, m.
    pub s: f64,
    /// The crossing's two ends, as offsets to the route's left, m (right end first).
    pub ends: (f64, f64),
    /// Its width (along the route), m.
    pub width: f64,
    /// The route edge it crosses.
    pub edge: String,
}

/// The route through the network: its centre line, the lane it follows on each edge, and
/// where each edge begins along it.
#[derive(Debug, Clone)]
pub struct RouteGeometry {
    pub path: RoutePath,
    /// (edge, lane index, distance along the route where it begins).
    pub legs: Vec<(String, i32, f64)>,
}

impl RouteGeometry {
    /// A place `s` along the route and `d` across it, in the coordinates the episode works
    /// in: the route's frame, or the world when the route runs straight along world x
    /// (then [`Network::road_in_frame`] gives the road no path).
    pub fn episode_xy(&self, s: f64, d: f64) -> (f64, f64) {
        if self.path.along_x() {
            let (x0, y0) = self.path.points()[0];
            (x0 + s, y0 + d)
        } else {
            (s, d)
        }
    }
}

fn parse_shape(text: &str) -> Option<Vec<(f64, f64)>> {
    text.split_whitespace()
        .map(|p| {
            let (x, y) = p.split_once(',')?;
            let y = y.split(',').next()?;
            Some((x.parse().ok()?, y.parse().ok()?))
        })
        .collect()
}

impl Network {
    /// Read a SUMO network file (`.net.xml`).
    pub fn read(file: &Path) -> Result<Network, SimError> {
        let text = std::fs::read_to_string(file).map_err(|e| SimError::Io(format!("cannot read the network {}: {e}", file.display())))?;
        Network::parse(file, &text)
    }

    pub fn parse(file: &Path, text: &str) -> Result<Network, SimError> {
        let bad = |message: String| SimError::Netconvert { context: file.display().to_string(), message };
        let doc = roxmltree::Document::parse(text).map_err(|e| bad(format!("not a SUMO network: {e}")))?;
        if !doc.root_element().has_tag_name("net") {
            return Err(bad(format!("not a SUMO network: its root element is <{}>, not <net>", doc.root_element().tag_name().name())));
        }
        let mut edges = Vec::new();
        let mut connections = Vec::new();
        for n in doc.root_element().children().filter(|n| n.is_element()) {
            let attr = |k: &str| n.attribute(k).unwrap_or_default().to_string();
            if n.has_tag_name("edge") {
                let mut lanes = Vec::new();
                for l in n.children().filter(|l| l.has_tag_name("lane")) {
                    let id = l.attribute("id").unwrap_or_default().to_string();
                    let shape = l
                        .attribute("shape")
                        .and_then(parse_shape)
                        .filter(|s| s.len() >= 2)
                        .ok_or_else(|| bad(format!("lane {id} has no shape SUMO could draw")))?;
                    lanes.push(NetLane {
                        index: l.attribute("index").and_then(|i| i.parse().ok()).unwrap_or(0),
                        width: l.attribute("width").and_then(|w| w.parse().ok()).unwrap_or(3.2),
                        sidewalk: l.attribute("allow") == Some("pedestrian"),
                        shape,
                        id,
                    });
                }
                lanes.sort_by_key(|l| l.index);
                edges.push(NetEdge {
                    id: attr("id"),
                    function: attr("function"),
                    from: attr("from"),
                    to: attr("to"),
                    crossing_edges: attr("crossingEdges").split_whitespace().map(String::from).collect(),
                    lanes,
                });
            } else if n.has_tag_name("connection") {
                let lane = |k: &str| n.attribute(k).and_then(|v| v.parse().ok()).unwrap_or(0);
                connections.push(Connection {
                    from: attr("from"),
                    to: attr("to"),
                    from_lane: lane("fromLane"),
                    to_lane: lane("toLane"),
                    via: n.attribute("via").map(String::from),
                    dir: attr("dir"),
                });
            }
        }
        let by_id = edges.iter().enumerate().map(|(i, e)| (e.id.clone(), i)).collect();
        Ok(Network { file: file.to_path_buf(), edges, by_id, connections })
    }

    pub fn edge(&self, id: &str) -> Option<&NetEdge> {
        self.by_id.get(id).map(|&i| &self.edges[i])
    }

    /// The edges that are roads (not internal, not sidewalk-only).
    pub fn roads(&self) -> impl Iterator<Item = &NetEdge> {
        self.edges.iter().filter(|e| e.function.is_empty() && e.lanes.iter().any(|l| !l.sidewalk))
    }

    /// The road edge that runs the other way between the same junctions as `edge`.
    pub fn way_back(&self, edge: &NetEdge) -> Option<&NetEdge> {
        self.edges.iter().find(|e| e.function.is_empty() && e.from == edge.to && e.to == edge.from)
    }

    /// Whether any road edge has a lane for pedestrians alone (a sidewalk).
    pub fn has_sidewalks(&self) -> bool {
        self.edges.iter().any(|e| e.function.is_empty() && e.lanes.iter().any(|l| l.sidewalk))
    }

    pub fn crossings(&self) -> impl Iterator<Item = &NetEdge> {
        self.edges.iter().filter(|e| e.function == "crossing")
    }

    /// The road edge `from` leads to by a turn SUMO marks `dir` (`l` left, `r` right, `s`
    /// straight on).
    pub fn turn(&self, from: &str, dir: &str) -> Option<String> {
        self.connections
            .iter()
            .find(|c| {
                c.from == from
                    && c.dir == dir
                    && self.edge(&c.to).is_some_and(|e| e.function.is_empty() && e.lanes.iter().any(|l| !l.sidewalk))
            })
            .map(|c| c.to.clone())
    }

    /// The lane `lane_id` (`EDGE_INDEX`).
    pub fn lane_of(&self, lane_id: &str) -> Option<&NetLane> {
        let (edge, _) = lane_id.rsplit_once('_')?;
        self.edge(edge)?.lanes.iter().find(|l| l.id == lane_id)
    }

    fn road_edge(&self, id: &str, context: &str) -> Result<&NetEdge, SimError> {
        let e = self.edge(id).filter(|e| e.function.is_empty()).ok_or_else(|| self.refused(context, format!("it has no edge `{id}`")))?;
        if e.lanes.iter().all(|l| l.sidewalk) {
            return Err(self.refused(context, format!("its edge `{id}` has only sidewalks: no lane a car may drive")));
        }
        Ok(e)
    }

    /// What is wrong with `context` in this network, naming its file.
    fn refused(&self, context: &str, what: String) -> SimError {
        SimError::Command { context: context.into(), message: format!("the network {}: {what}", self.file.display()) }
    }

    /// The route through `edges` (in order): each must lead to the next through a
    /// connection of a lane a car may drive.
    pub fn route(&self, edges: &[String]) -> Result<RouteGeometry, SimError> {
        let ctx = "the ego's route";
        if edges.is_empty() {
            return Err(SimError::Command { context: ctx.into(), message: "the route names no edge".into() });
        }
        let mut current: Option<i32> = None;
        let mut points: Vec<(f64, f64)> = Vec::new();
        let mut legs = Vec::new();
        let mut at = 0.0;
        let push = |points: &mut Vec<(f64, f64)>, at: &mut f64, shape: &[(f64, f64)]| {
            for &p in shape {
                if let Some(&q) = points.last() {
                    *at += f64::hypot(p.0 - q.0, p.1 - q.1);
                }
                points.push(p);
            }
        };
        for (i, id) in edges.iter().enumerate() {
            let edge = self.road_edge(id, ctx)?;
            let Some(next) = edges.get(i + 1) else {
                let lane = current.unwrap_or_else(|| edge.lanes.iter().find(|l| !l.sidewalk).map_or(0, |l| l.index));
                let l = edge.lanes.iter().find(|l| l.index == lane).unwrap_or(&edge.lanes[0]);
                legs.push((id.clone(), lane, at));
                push(&mut points, &mut at, &l.shape);
                break;
            };
            self.road_edge(next, ctx)?;
            let driving = |c: &&Connection| edge.lanes.iter().any(|l| l.index == c.from_lane && !l.sidewalk);
            let options: Vec<&Connection> = self.connections.iter().filter(|c| c.from == *id && c.to == *next).filter(driving).collect();
            let Some(conn) = options.iter().min_by_key(|c| current.map_or(0, |l| (c.from_lane - l).abs())) else {
                let leads: Vec<&str> = {
                    let mut v: Vec<&str> =
                        self.connections.iter().filter(|c| c.from == *id && !c.to.starts_with(':')).map(|c| c.to.as_str()).collect();
                    v.dedup();
                    v
                };
                return Err(self.refused(
                    ctx,
                    format!(
                        "the route does not connect: no lane of `{id}` leads to `{next}` (`{id}` leads to {})",
                        if leads.is_empty() { "nothing".to_string() } else { leads.join(", ") }
                    ),
                ));
            };
            let lane = edge.lanes.iter().find(|l| l.index == conn.from_lane).unwrap_or(&edge.lanes[0]);
            legs.push((id.clone(), conn.from_lane, at));
            // A turn made from another lane than the one arrived on: the centre line moves
            // across to it over the edge's first half (at most 20 m), not sideways at once.
            let shape = match (current, RoutePath::new(&lane.shape)) {
                (Some(l), Some(p)) if l != conn.from_lane => {
                    let from = (p.length() / 2.0).min(20.0);
                    let mut rest = vec![p.to_world(from, 0.0)];
                    let mut along = 0.0;
                    for w in lane.shape.windows(2) {
                        along += f64::hypot(w[1].0 - w[0].0, w[1].1 - w[0].1);
                        if along > from {
                            rest.push(w[1]);
                        }
                    }
                    rest
                }
                _ => lane.shape.clone(),
            };
            push(&mut points, &mut at, &shape);
            // Through the junction: the connection's internal lane, and any it goes on through.
            let mut via = conn.via.clone();
            let mut guard = 0;
            while let Some(v) = via.take() {
                guard += 1;
                let l = self
                    .lane_of(&v)
                    .ok_or_else(|| self.refused(ctx, format!("the junction lane `{v}` from `{id}` to `{next}` is missing")))?;
                push(&mut points, &mut at, &l.shape);
                let internal = v.rsplit_once('_').map_or(v.as_str(), |(e, _)| e).to_string();
                via = self.connections.iter().find(|c| c.from == internal && c.to == *next).and_then(|c| c.via.clone());
                if guard > 8 {
                    break;
                }
            }
            current = Some(conn.to_lane);
        }
        let path = RoutePath::new(&points).ok_or_else(|| self.refused(ctx, format!("the route {} has no length", edges.join(" "))))?;
        Ok(RouteGeometry { path, legs })
    }

    /// The road in the frame of the route through `edges`: the first edge's lanes as
    /// offsets from the route (its lane at 0), the carriageway across both directions
    /// where the way back is an edge of its own, and the path. A route straight along world
    /// x is its own frame: then the road is `world` as SUMO reported it.
    pub fn road_in_frame(&self, world: Road) -> Result<Road, SimError> {
        let edges: Vec<String> = std::iter::once(world.edge.clone()).chain(world.onward.iter().cloned()).collect();
        let route = self.route(&edges)?;
        if route.path.along_x() {
            return Ok(world);
        }
        let path = route.path;
        let edge = self.road_edge(&world.edge, "the ego's route")?;
        let offset = |shape: &[(f64, f64)]| {
            let mid = shape[shape.len() / 2 - usize::from(shape.len().is_multiple_of(2))];
            let next = shape[(shape.len() / 2).min(shape.len() - 1)];
            path.to_frame(0.5 * (mid.0 + next.0), 0.5 * (mid.1 + next.1)).1
        };
        let lanes: Vec<Lane> =
            edge.lanes.iter().map(|l| Lane { index: l.index, y_center: offset(&l.shape), width: l.width, sidewalk: l.sidewalk }).collect();
        let mut road = Road { lanes, path: None, ..world };
        if let Some(back) = self.way_back(edge) {
            let (mut south, mut north) = road.kerbs();
            for l in back.lanes.iter().filter(|l| !l.sidewalk) {
                let d = offset(&l.shape);
                south = south.min(d - l.width / 2.0);
                north = north.max(d + l.width / 2.0);
            }
            road.carriageway = Some((south, north));
        }
        road.path = Some(path);
        Ok(road)
    }

    /// The crossings the route passes, in order along it.
    pub fn crossings_on(&self, route: &RouteGeometry) -> Vec<CrossingOnRoute> {
        let mut found = Vec::new();
        for c in self.crossings() {
            let Some(edge) = c.crossing_edges.iter().find(|e| route.legs.iter().any(|(l, _, _)| l == *e)) else { continue };
            let Some(lane) = c.lanes.first() else { continue };
            let (Some(&a), Some(&b)) = (lane.shape.first(), lane.shape.last()) else { continue };
            let (sa, da) = route.path.to_frame(a.0, a.1);
            let (sb, db) = route.path.to_frame(b.0, b.1);
            // It crosses the route where its offset changes sign.
            if da.signum() == db.signum() || (sa - sb).abs() > lane.width.max(4.0) * 2.0 {
                continue;
            }
            let t = da / (da - db);
            let s = sa + t * (sb - sa);
            if s < 0.0 || s > route.path.length() {
                continue;
            }
            let ends = if da < db { (da, db) } else { (db, da) };
            found.push(CrossingOnRoute { id: c.id.clone(), s, ends, width: lane.width, edge: edge.clone() });
        }
        found.sort_by(|a, b| a.s.total_cmp(&b.s));
        found
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `in` runs east to J, `up` north from J with a crossing over it, `on` east from J.
    const NET: &str = include_str!("../../../tests/fixtures/networks/turn.net.xml");

    fn net() -> Network {
        Network::parse(Path::new("t.net.xml"), NET).unwrap()
    }

    #[test]
    fn a_route_through_a_turn_follows_the_junction_s_lane() {
        let n = net();
        let r = n.route(&["in".into(), "up".into()]).unwrap();
        assert!(!r.path.along_x());
        assert_eq!(r.legs.iter().map(|l| (l.0.as_str(), l.1)).collect::<Vec<_>>(), vec![("in", 1), ("up", 1)]);
        assert!((r.legs[1].2 - 105.87).abs() < 0.01, "the turn's internal lane lies between: {:?}", r.legs);
        // 10 m up the northbound edge is on its lane's centre line.
        let (x, y) = r.path.to_world(r.legs[1].2 + 10.0, 0.0);
        assert!((x - 101.6).abs() < 1e-9 && (y - 15.0).abs() < 1e-9, "({x}, {y})");
        // Straight on is straight along x: its own frame.
        assert!(n.route(&["in".into(), "on".into()]).unwrap().path.along_x());
    }

    #[test]
    fn the_road_in_the_route_frame_has_its_lane_at_zero_and_both_kerbs() {
        let n = net();
        let world = Road { onward: vec!["up".into()], ..Road::of_lanes("in", 95.0, vec![]) };
        let road = n.road_in_frame(world).unwrap();
        assert!(road.path.is_some());
        let lane = road.lane(1).unwrap();
        assert!(lane.y_center.abs() < 1e-9 && !lane.sidewalk);
        assert!((road.lane(0).unwrap().y_center + 2.6).abs() < 1e-9);
        let (s, north) = road.kerbs();
        assert!((s + 1.6).abs() < 1e-9 && (north - 4.8).abs() < 1e-9, "the way back's lane counts: {:?}", road.kerbs());
        // Straight on: the road as SUMO gave it.
        let world = Road { onward: vec!["on".into()], ..Road::of_lanes("in", 95.0, vec![]) };
        assert_eq!(n.road_in_frame(world.clone()).unwrap(), world);
    }

    #[test]
    fn the_crossing_past_the_turn_is_on_the_route() {
        let n = net();
        let r = n.route(&["in".into(), "up".into()]).unwrap();
        let found = n.crossings_on(&r);
        assert_eq!(found.len(), 1, "{found:?}");
        let c = &found[0];
        assert_eq!((c.id.as_str(), c.edge.as_str()), (":J_c0", "up"));
        assert!((c.s - (r.legs[1].2 + 2.0)).abs() < 1e-6, "{c:?}");
        assert!((c.ends.0 + 3.2).abs() < 1e-9 && (c.ends.1 - 3.2).abs() < 1e-9, "{c:?}");
        assert!(n.crossings_on(&n.route(&["in".into(), "on".into()]).unwrap()).is_empty());
    }

    #[test]
    fn bad_routes_say_what_is_wrong() {
        let n = net();
        let e = n.route(&["up".into(), "in".into()]).unwrap_err().to_string();
        assert!(e.contains("does not connect: no lane of `up` leads to `in` (`up` leads to nothing)"), "{e}");
        let e = n.route(&["in".into(), "nowhere".into()]).unwrap_err().to_string();
        assert!(e.contains("has no edge `nowhere`"), "{e}");
        let e = n.route(&["walk".into()]).unwrap_err().to_string();
        assert!(e.contains("only sidewalks"), "{e}");
        let e = Network::parse(Path::new("x.osm"), "<osm/>").unwrap_err().to_string();
        assert!(e.contains("x.osm") && e.contains("not <net>"), "{e}");
    }
}
