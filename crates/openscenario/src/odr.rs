//! The OpenDRIVE roads a scenario names, read far enough to place a lane position: each
//! road's reference line (lines and arcs of its plan view), its lane offset, and the widths
//! of its lanes (cubic in the distance along a lane section). netconvert keeps OpenDRIVE's
//! coordinates (a zero net offset on the suite's roads), so a point here is the point in
//! SUMO's network.

use crate::xml::{child, children, Source, XoscError};
use std::collections::BTreeMap;
use std::path::Path;

/// `a + b·ds + c·ds² + d·ds³` from `s0`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Cubic {
    s0: f64,
    a: f64,
    b: f64,
    c: f64,
    d: f64,
}

impl Cubic {
    fn at(&self, s: f64) -> f64 {
        let ds = s - self.s0;
        self.a + ds * (self.b + ds * (self.c + ds * self.d))
    }
}

/// The value of the piece that starts last at or before `s`.
fn piecewise(pieces: &[Cubic], s: f64) -> f64 {
    pieces.iter().rev().find(|p| p.s0 <= s + 1e-9).or(pieces.first()).map_or(0.0, |p| p.at(s))
}

/// One piece of a reference line.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Geometry {
    s: f64,
    x: f64,
    y: f64,
    hdg: f64,
    length: f64,
    /// 0 for a line.
    curvature: f64,
}

impl Geometry {
    /// The point `ds` along it, and the heading there.
    fn at(&self, ds: f64) -> (f64, f64, f64) {
        if self.curvature.abs() < 1e-12 {
            return (self.x + ds * self.hdg.cos(), self.y + ds * self.hdg.sin(), self.hdg);
        }
        let k = self.curvature;
        let h = self.hdg + k * ds;
        (self.x + (h.sin() - self.hdg.sin()) / k, self.y - (h.cos() - self.hdg.cos()) / k, h)
    }
}

#[derive(Debug, Clone, PartialEq)]
struct LaneSection {
    s: f64,
    /// Lane id → its width pieces (ids ≠ 0).
    widths: BTreeMap<i32, Vec<Cubic>>,
    /// The ids of its driving lanes (`type="driving"`).
    driving: Vec<i32>,
}

/// One road.
#[derive(Debug, Clone, PartialEq)]
pub struct Road {
    pub id: String,
    pub length: f64,
    /// The junction it belongs to (None: a road between junctions).
    pub junction: Option<String>,
    geometry: Vec<Geometry>,
    lane_offset: Vec<Cubic>,
    sections: Vec<LaneSection>,
    /// What its start and its end join (`<link>`).
    pub predecessor: Option<Link>,
    pub successor: Option<Link>,
}

/// What a road's end joins: another road (at its start or its end), or a junction.
#[derive(Debug, Clone, PartialEq)]
pub enum Link {
    Road { id: String, at_start: bool },
    Junction(String),
}

/// One road of a route, driven from `from` to `to` (s; `to` < `from` against s).
#[derive(Debug, Clone, PartialEq)]
pub struct Leg {
    pub road: String,
    pub from: f64,
    pub to: f64,
}

impl Leg {
    fn forward(&self) -> bool {
        self.to >= self.from
    }
    fn length(&self) -> f64 {
        (self.to - self.from).abs()
    }
}

/// A point placed on the network: x, y and the heading of the lane there (rad).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Placed {
    pub x: f64,
    pub y: f64,
    pub heading: f64,
}

impl Road {
    /// The point `t` to the left of the reference line at `s`, heading along the road.
    pub fn place_t(&self, s: f64, t: f64) -> Placed {
        let (x, y, h) = self.reference(s.clamp(0.0, self.length));
        Placed { x: x - t * h.sin(), y: y + t * h.cos(), heading: h }
    }

    /// The reference line's point at `s`, and its heading.
    fn reference(&self, s: f64) -> (f64, f64, f64) {
        let g = self.geometry.iter().rev().find(|g| g.s <= s + 1e-9).unwrap_or(&self.geometry[0]);
        g.at((s - g.s).min(g.length).max(0.0))
    }

    fn section(&self, s: f64) -> &LaneSection {
        self.sections.iter().rev().find(|l| l.s <= s + 1e-9).unwrap_or(&self.sections[0])
    }

    /// The lane ids of the section at `s`.
    pub fn lanes(&self, s: f64) -> Vec<i32> {
        self.section(s).widths.keys().copied().collect()
    }

    /// Lane `lane`'s centre at `s`, `offset` to its left (toward +t); Err names the lanes
    /// it has, or says `s` is off the road.
    pub fn place(&self, lane: i32, s: f64, offset: f64) -> Result<Placed, String> {
        if !(-1e-6..=self.length + 1e-6).contains(&s) {
            return Err(format!("s = {s} is off road {} (0 to {} m)", self.id, self.length));
        }
        let sec = self.section(s);
        if lane == 0 || !sec.widths.contains_key(&lane) {
            let ids: Vec<String> = sec.widths.keys().map(|i| i.to_string()).collect();
            return Err(format!("road {} has no lane {lane} at s = {s} (its lanes: {})", self.id, ids.join(", ")));
        }
        // From the centre line out to the lane, then half the lane.
        let side = lane.signum();
        let mut t = piecewise(&self.lane_offset, s);
        for id in (1..lane.abs()).map(|i| i * side) {
            t += side as f64 * width_at(sec, id, s);
        }
        t += side as f64 * width_at(sec, lane, s) / 2.0 + offset;
        let (x, y, h) = self.reference(s);
        // A lane of negative id runs along +s (right-hand traffic), a positive one against.
        let heading = if lane < 0 { h } else { h + std::f64::consts::PI };
        Ok(Placed { x: x - t * h.sin(), y: y + t * h.cos(), heading })
    }
}

impl Road {
    /// The outer edges of the carriageway at `s` (its driving lanes, both directions): the
    /// right one's and the left one's point (None: no driving lane there).
    pub fn carriageway(&self, s: f64) -> Option<(Placed, Placed)> {
        let sec = self.section(s);
        let (lo, hi) = (*sec.driving.iter().min()?, *sec.driving.iter().max()?);
        // An offset counts toward +t on either side of the centre line.
        let right = self.place(lo, s, -width_at(sec, lo, s) / 2.0).ok()?;
        let left = self.place(hi, s, width_at(sec, hi, s) / 2.0).ok()?;
        Some((right, left))
    }
}

/// Lane `id`'s width at `s` in section `sec` (its pieces measured from the section's start).
fn width_at(sec: &LaneSection, id: i32, s: f64) -> f64 {
    sec.widths.get(&id).map_or(0.0, |pieces| piecewise(pieces, s - sec.s))
}

/// What a road's `end` (`predecessor` or `successor`) joins, as its `<link>` says.
fn link(road: roxmltree::Node, end: &str) -> Option<Link> {
    let l = child(child(road, "link")?, end)?;
    let id = l.attribute("elementId")?.to_string();
    match l.attribute("elementType") {
        Some("junction") => Some(Link::Junction(id)),
        _ => Some(Link::Road { id, at_start: l.attribute("contactPoint") != Some("end") }),
    }
}

/// The roads of an OpenDRIVE file, by id.
#[derive(Debug, Clone, PartialEq)]
pub struct Network {
    pub roads: BTreeMap<String, Road>,
}

impl Network {
    pub fn read(path: &Path) -> Result<Network, XoscError> {
        let src = Source::read(path, None)?;
        let doc = src.parse()?;
        let root = doc.root_element();
        if root.tag_name().name() != "OpenDRIVE" {
            return Err(src.error(root, "not an OpenDRIVE file (its root is not <OpenDRIVE>)"));
        }
        let num = |n: roxmltree::Node, a: &str| -> Result<f64, XoscError> {
            n.attribute(a)
                .and_then(|v| v.trim().parse::<f64>().ok())
                .ok_or_else(|| src.error(n, format!("`{a}` is missing or not a number")))
        };
        let num_or = |n: roxmltree::Node, a: &str| if n.attribute(a).is_some() { num(n, a) } else { Ok(0.0) };
        let cubic = |n: roxmltree::Node, s_attr: &str| -> Result<Cubic, XoscError> {
            Ok(Cubic { s0: num_or(n, s_attr)?, a: num_or(n, "a")?, b: num_or(n, "b")?, c: num_or(n, "c")?, d: num_or(n, "d")? })
        };
        let mut roads = BTreeMap::new();
        for r in children(root, "road") {
            let id = r.attribute("id").ok_or_else(|| src.error(r, "a road with no id"))?.to_string();
            if r.attribute("rule") == Some("LHT") {
                return Err(src.unsupported(r, format!("road {id} drives on the left (rule=\"LHT\"); right-hand traffic is read")));
            }
            let plan = child(r, "planView").ok_or_else(|| src.error(r, format!("road {id} has no planView")))?;
            let mut geometry = Vec::new();
            for g in children(plan, "geometry") {
                let kind = crate::xml::elements(g).next().ok_or_else(|| src.error(g, "a geometry with no shape"))?;
                let curvature = match kind.tag_name().name() {
                    "line" => 0.0,
                    "arc" => num(kind, "curvature")?,
                    other => return Err(src.unsupported(kind, format!("road {id}: a {other} (lines and arcs are read)"))),
                };
                geometry.push(Geometry {
                    s: num(g, "s")?,
                    x: num(g, "x")?,
                    y: num(g, "y")?,
                    hdg: num(g, "hdg")?,
                    length: num(g, "length")?,
                    curvature,
                });
            }
            if geometry.is_empty() {
                return Err(src.error(plan, format!("road {id} has no geometry")));
            }
            let lanes = child(r, "lanes").ok_or_else(|| src.error(r, format!("road {id} has no lanes")))?;
            let lane_offset = children(lanes, "laneOffset").map(|o| cubic(o, "s")).collect::<Result<Vec<_>, _>>()?;
            let mut sections = Vec::new();
            for ls in children(lanes, "laneSection") {
                let mut widths = BTreeMap::new();
                let mut driving = Vec::new();
                for side in ["left", "right"] {
                    for lane in child(ls, side).into_iter().flat_map(|sd| children(sd, "lane")) {
                        let lid: i32 = match lane.attribute("id") {
                            None => return Err(src.error(lane, "a lane with no id")),
                            Some(v) => v.trim().parse().map_err(|_| src.error(lane, format!("lane id `{v}` is not a whole number")))?,
                        };
                        if child(lane, "border").is_some() {
                            return Err(
                                src.unsupported(lane, format!("road {id}: lane {lid}'s outline by <border> (lanes by <width> are read)"))
                            );
                        }
                        widths.insert(lid, children(lane, "width").map(|w| cubic(w, "sOffset")).collect::<Result<Vec<_>, _>>()?);
                        driving.extend((lane.attribute("type") == Some("driving")).then_some(lid));
                    }
                }
                sections.push(LaneSection { s: num(ls, "s")?, widths, driving });
            }
            if sections.is_empty() {
                return Err(src.error(lanes, format!("road {id} has no laneSection")));
            }
            let junction = r.attribute("junction").filter(|j| *j != "-1").map(String::from);
            let (predecessor, successor) = (link(r, "predecessor"), link(r, "successor"));
            roads.insert(
                id.clone(),
                Road { id, length: num(r, "length")?, junction, geometry, lane_offset, sections, predecessor, successor },
            );
        }
        if roads.is_empty() {
            return Err(src.error(root, "no road"));
        }
        Ok(Network { roads })
    }

    /// The roads a route drives from `(road, lane, s)` to `(road, s)`: along s on a lane of
    /// negative id, against it on a positive one, through a junction by its connecting road
    /// to the next road. Err says where no way goes on.
    pub fn route(&self, from: (&str, i32, f64), to: (&str, f64)) -> Result<Vec<Leg>, String> {
        self.legs(from, to).map_err(|e| format!("no route from road {} to road {}: {e}", from.0, to.0))
    }

    fn legs(&self, from: (&str, i32, f64), to: (&str, f64)) -> Result<Vec<Leg>, String> {
        let road = |id: &str| self.roads.get(id).ok_or_else(|| format!("a route through road `{id}`, which the network lacks"));
        let (mut id, mut forward, mut s) = (from.0.to_string(), from.1 < 0, from.2);
        let mut legs = Vec::new();
        for _ in 0..16 {
            let r = road(&id)?;
            if id == to.0 && (to.1 - s) * if forward { 1.0 } else { -1.0 } >= -1e-9 {
                legs.push(Leg { road: id, from: s, to: to.1 });
                return Ok(legs);
            }
            legs.push(Leg { road: id.clone(), from: s, to: if forward { r.length } else { 0.0 } });
            let link = if forward { &r.successor } else { &r.predecessor };
            let (next, at_start) = match link {
                Some(Link::Road { id: n, at_start }) => (n.clone(), *at_start),
                Some(Link::Junction(j)) => self.through(j, &id, forward, to.0)?,
                None => return Err(format!("road {id} ends with no road or junction beyond it")),
            };
            forward = at_start;
            s = if forward { 0.0 } else { road(&next)?.length };
            id = next;
        }
        Err("it is more than 16 roads long".into())
    }

    /// The connecting road of junction `junction` that leaves road `from` (at its end when
    /// `forward`), preferring the one that leads to road `toward`; and whether it is entered
    /// at its start.
    fn through(&self, junction: &str, from: &str, forward: bool, toward: &str) -> Result<(String, bool), String> {
        let joins = |l: &Option<Link>| matches!(l, Some(Link::Road { id, at_start }) if id == from && *at_start != forward);
        let leads = |l: &Option<Link>| matches!(l, Some(Link::Road { id, .. }) if id == toward);
        let mut ways: Vec<(String, bool, bool)> = self
            .roads
            .values()
            .filter(|r| r.junction.as_deref() == Some(junction))
            .filter_map(|r| {
                if joins(&r.predecessor) {
                    Some((r.id.clone(), true, leads(&r.successor)))
                } else if joins(&r.successor) {
                    Some((r.id.clone(), false, leads(&r.predecessor)))
                } else {
                    None
                }
            })
            .collect();
        ways.sort_by_key(|w| !w.2);
        ways.into_iter()
            .next()
            .map(|(id, at_start, _)| (id, at_start))
            .ok_or_else(|| format!("junction {junction} has no connecting road from road {from}"))
    }

    /// The place `path_s` along a route from `from` to `to`, in the lane `lane` steps from
    /// the centre (its sign taken from each road's direction; 0: on the reference line),
    /// `offset` to the left as the route drives.
    pub fn place_on_route(&self, from: (&str, i32, f64), to: (&str, f64), path_s: f64, lane: i32, offset: f64) -> Result<Placed, String> {
        let legs = self.route(from, to)?;
        let mut left = path_s.max(0.0);
        for (i, leg) in legs.iter().enumerate() {
            if left <= leg.length() + 1e-9 || i + 1 == legs.len() {
                let s = if leg.forward() { leg.from + left } else { leg.from - left };
                let r = &self.roads[&leg.road];
                let s = s.clamp(0.0, r.length);
                if lane == 0 {
                    // On the reference line, `offset` being t (as the route drives).
                    let mut p = r.place_t(s, if leg.forward() { offset } else { -offset });
                    if !leg.forward() {
                        p.heading += std::f64::consts::PI;
                    }
                    return Ok(p);
                }
                let lane = if leg.forward() { -lane.abs() } else { lane.abs() };
                // A route's offset is to the left as the route drives: toward +t along s, toward
                // -t against it.
                return r.place(lane, s, if leg.forward() { offset } else { -offset });
            }
            left -= leg.length();
        }
        Err("an empty route".into())
    }

    /// Lane `lane` of road `road` at `s`, `offset` to the lane's left; Err says what the
    /// network lacks.
    pub fn place(&self, road: &str, lane: i32, s: f64, offset: f64) -> Result<Placed, String> {
        let r = self.roads.get(road).ok_or_else(|| {
            let ids: Vec<&str> = self.roads.keys().map(String::as_str).collect();
            format!("no road `{road}` (the network's roads: {})", ids.join(", "))
        })?;
        r.place(lane, s, offset)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn network(text: &str) -> Network {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("r.xodr");
        std::fs::write(&p, text).unwrap();
        Network::read(&p).unwrap()
    }

    const STRAIGHT: &str = r#"<OpenDRIVE><road id="0" junction="-1" length="1500"><planView>
<geometry hdg="0" length="1500" s="0" x="0" y="0"><line/></geometry></planView>
<lanes><laneSection s="0">
<left><lane id="2" type="border"><width a="2" b="0" c="0" d="0" sOffset="0"/></lane><lane id="1" type="driving"><width a="28" b="0" c="0" d="0" sOffset="0"/></lane></left>
<center><lane id="0" type="none"/></center>
<right><lane id="-1" type="driving"><width a="28" b="0" c="0" d="0" sOffset="0"/></lane><lane id="-2" type="border"><width a="2" b="0" c="0" d="0" sOffset="0"/></lane></right>
</laneSection></lanes></road></OpenDRIVE>"#;

    #[test]
    fn a_lane_position_is_the_lane_centre_with_its_offset() {
        let n = network(STRAIGHT);
        let p = n.place("0", -1, 50.0, 0.0).unwrap();
        assert!((p.x - 50.0).abs() < 1e-9 && (p.y + 14.0).abs() < 1e-9 && p.heading.abs() < 1e-12, "{p:?}");
        let p = n.place("0", -1, 200.0, 4.0).unwrap();
        assert!((p.y + 10.0).abs() < 1e-9, "an offset is to the lane's left: {p:?}");
        let p = n.place("0", -2, 10.0, 0.0).unwrap();
        assert!((p.y + 29.0).abs() < 1e-9, "{p:?}");
        let p = n.place("0", 1, 10.0, 0.0).unwrap();
        assert!((p.y - 14.0).abs() < 1e-9 && (p.heading - std::f64::consts::PI).abs() < 1e-12, "{p:?}");
        let e = n.place("0", -3, 10.0, 0.0).unwrap_err();
        assert!(e.contains("road 0 has no lane -3") && e.contains("-2, -1, 1, 2"), "{e}");
        assert!(n.place("0", -1, 1600.0, 0.0).unwrap_err().contains("off road 0"));
        assert!(n.place("9", -1, 1.0, 0.0).unwrap_err().contains("no road `9`"));
    }

    #[test]
    fn a_route_goes_through_a_junction_by_its_connecting_road() {
        let lanes = r#"<lanes><laneSection s="0"><left><lane id="1" type="driving"><width a="3.5" sOffset="0"/></lane></left>
<right><lane id="-1" type="driving"><width a="3.5" sOffset="0"/></lane></right></laneSection></lanes>"#;
        let road = |id: &str, junction: &str, link: &str, x: f64, length: f64| {
            format!(
                r#"<road id="{id}" junction="{junction}" length="{length}"><link>{link}</link><planView><geometry hdg="0" length="{length}" s="0" x="{x}" y="0"><line/></geometry></planView>{lanes}</road>"#
            )
        };
        let text = format!(
            "<OpenDRIVE>{}{}{}{}</OpenDRIVE>",
            road("A", "-1", r#"<successor elementType="junction" elementId="J"/>"#, 0.0, 100.0),
            road(
                "C",
                "J",
                r#"<predecessor elementType="road" elementId="A" contactPoint="end"/><successor elementType="road" elementId="B" contactPoint="start"/>"#,
                100.0,
                10.0
            ),
            road(
                "D",
                "J",
                r#"<predecessor elementType="road" elementId="A" contactPoint="end"/><successor elementType="road" elementId="E" contactPoint="start"/>"#,
                100.0,
                10.0
            ),
            road("B", "-1", r#"<predecessor elementType="junction" elementId="J"/>"#, 110.0, 100.0),
        );
        let n = network(&text);
        let legs = n.route(("A", -1, 20.0), ("B", 50.0)).unwrap();
        let roads: Vec<&str> = legs.iter().map(|l| l.road.as_str()).collect();
        assert_eq!(roads, ["A", "C", "B"], "the connecting road that leads to B, not to E");
        let p = n.place_on_route(("A", -1, 20.0), ("B", 50.0), 85.0, -1, 0.0).unwrap();
        assert!((p.x - 105.0).abs() < 1e-9 && (p.y + 1.75).abs() < 1e-9, "{p:?}");
        let p = n.place_on_route(("A", -1, 20.0), ("B", 50.0), 100.0, -1, 0.5).unwrap();
        assert!((p.x - 120.0).abs() < 1e-9 && (p.y + 1.25).abs() < 1e-9, "{p:?}");
        // Against s on the way back: the lane of positive id, the offset to the driver's left.
        let p = n.place_on_route(("B", 1, 50.0), ("A", 0.0), 60.0, 1, 0.5).unwrap();
        assert!((p.x - 100.0).abs() < 1e-9 && (p.y - 1.25).abs() < 1e-9, "{p:?}");
        assert!(n.route(("A", -1, 0.0), ("Z", 1.0)).unwrap_err().contains("Z"));
    }

    #[test]
    fn the_carriageway_spans_the_driving_lanes_of_both_directions() {
        let n = network(STRAIGHT);
        let (right, left) = n.roads["0"].carriageway(100.0).unwrap();
        assert!((right.y + 28.0).abs() < 1e-9 && (left.y - 28.0).abs() < 1e-9, "{right:?} {left:?}");
        let one_way = STRAIGHT.replace(r#"<lane id="1" type="driving">"#, r#"<lane id="1" type="sidewalk">"#);
        let (right, left) = network(&one_way).roads["0"].carriageway(100.0).unwrap();
        assert!((right.y + 28.0).abs() < 1e-9 && left.y.abs() < 1e-9, "{right:?} {left:?}");
        let none = STRAIGHT.replace(r#"type="driving""#, r#"type="border""#);
        assert_eq!(network(&none).roads["0"].carriageway(100.0), None);
    }

    #[test]
    fn an_arc_turns_its_reference_line() {
        let n = network(
            r#"<OpenDRIVE><road id="4" junction="1" length="15.707963"><planView>
<geometry s="0" x="0" y="0" hdg="0" length="15.707963"><arc curvature="0.1"/></geometry></planView>
<lanes><laneSection s="0"><right><lane id="-1"><width a="3" sOffset="0"/></lane></right></laneSection></lanes></road></OpenDRIVE>"#,
        );
        // A quarter circle of radius 10 to the left: it ends at (10, 10) heading north.
        let p = n.place("4", -1, 15.707963, 1.5).unwrap();
        assert!((p.x - 10.0).abs() < 1e-5 && (p.y - 10.0).abs() < 1e-5, "{p:?}");
        assert!((p.heading - std::f64::consts::FRAC_PI_2).abs() < 1e-6);
        assert_eq!(n.roads["4"].junction.as_deref(), Some("1"));
    }
}
