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
}

/// A point placed on the network: x, y and the heading of the lane there (rad).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Placed {
    pub x: f64,
    pub y: f64,
    pub heading: f64,
}

impl Road {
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
                        let pieces = children(lane, "width").map(|w| cubic(w, "sOffset")).collect::<Result<Vec<_>, _>>()?;
                        widths.insert(lid, pieces);
                        if lane.attribute("type") == Some("driving") {
                            driving.push(lid);
                        }
                    }
                }
                sections.push(LaneSection { s: num(ls, "s")?, widths, driving });
            }
            if sections.is_empty() {
                return Err(src.error(lanes, format!("road {id} has no laneSection")));
            }
            let junction = r.attribute("junction").filter(|j| *j != "-1").map(String::from);
            roads.insert(id.clone(), Road { id, length: num(r, "length")?, junction, geometry, lane_offset, sections });
        }
        if roads.is_empty() {
            return Err(src.error(root, "no road"));
        }
        Ok(Network { roads })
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
