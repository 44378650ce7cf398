//! SUMO input files: the network built with netconvert from the node and edge files kept
//! in the repository, and the per-episode routes file (ego, background vehicles, persons).

use crate::config::EgoConfig;
use crate::simulator::{EpisodeStart, SimError};
use crosswalk_base::world::Road;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Build `road.net.xml` in `out_dir` from `net_dir/road.nod.xml` and `road.edg.xml`; a
/// `net_dir` that is a SUMO network file (`.net.xml`, made by netconvert) is that network.
pub fn build_network(net_dir: &Path, out_dir: &Path, netconvert: &str) -> Result<PathBuf, SimError> {
    if net_dir.is_file() {
        return Ok(net_dir.to_path_buf());
    }
    let out = out_dir.join("road.net.xml");
    let nodes = net_dir.join("road.nod.xml");
    let edges = net_dir.join("road.edg.xml");
    for f in [&nodes, &edges] {
        if !f.is_file() {
            return Err(SimError::Netconvert { context: f.display().to_string(), message: "file not found".into() });
        }
    }
    let output = Command::new(netconvert)
        .env("SUMO_HOME", sumo_home())
        .arg("--node-files")
        .arg(&nodes)
        .arg("--edge-files")
        .arg(&edges)
        .arg("--no-turnarounds")
        .arg("--output-file")
        .arg(&out)
        .output()
        .map_err(|e| match e.kind() {
            std::io::ErrorKind::NotFound => SimError::NotFound { binary: netconvert.into() },
            _ => SimError::Netconvert { context: netconvert.into(), message: e.to_string() },
        })?;
    if !output.status.success() {
        return Err(SimError::Netconvert {
            context: format!("{} {}", nodes.display(), edges.display()),
            message: String::from_utf8_lossy(&output.stderr).trim().to_string(),
        });
    }
    Ok(out)
}

/// netconvert beside the SUMO binary `sumo` names (or on the PATH, for a bare name).
pub fn netconvert_beside(sumo: &str) -> String {
    Path::new(sumo)
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .map_or("netconvert".to_string(), |p| p.join("netconvert").display().to_string())
}

pub fn sumo_home() -> String {
    std::env::var("SUMO_HOME").unwrap_or_else(|_| "/usr/share/sumo".into())
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// The ego's edge among a network's `edges` (internal ones, `:…`, left out), and the edges
/// its route goes on to: as `named` gives them (the ego's edge, then its route's, separated
/// by spaces; each checked against the network's), or the network's one edge.
pub fn ego_route(edges: &[String], named: Option<&str>) -> Result<(String, Vec<String>), SimError> {
    let outer: Vec<&String> = edges.iter().filter(|e| !e.starts_with(':')).collect();
    let list = |v: &[&String]| v.iter().map(|e| e.as_str()).collect::<Vec<_>>().join(", ");
    let missing = |context: &str, message: String| SimError::Command { context: context.into(), message };
    let mut names = named.into_iter().flat_map(str::split_whitespace);
    let edge = match (names.next(), outer.as_slice()) {
        (Some(name), _) => outer
            .iter()
            .find(|e| **e == name)
            .map(|e| e.to_string())
            .ok_or_else(|| missing("the ego's edge", format!("the network has no edge `{name}` (its edges: {})", list(&outer))))?,
        (None, [one]) => one.to_string(),
        (None, many) => {
            return Err(missing("the ego's edge", format!("the network has {} edges ({}); name the ego's", many.len(), list(many))))
        }
    };
    let onward = names
        .map(|e| match edges.iter().any(|n| n == e) {
            true => Ok(e.to_string()),
            false => Err(missing("the ego's route", format!("the network has no edge `{e}`"))),
        })
        .collect::<Result<_, _>>()?;
    Ok((edge, onward))
}

/// Write an episode's routes file (`episode.rou.xml` in `dir`, replacing the last
/// episode's) and return its path.
pub fn write_routes(dir: &Path, road: &Road, ego_cfg: &EgoConfig, start: &EpisodeStart) -> Result<PathBuf, SimError> {
    let routes = dir.join("episode.rou.xml");
    std::fs::write(&routes, routes_xml(road, ego_cfg, start))
        .map_err(|e| SimError::Io(format!("cannot write {}: {e}", routes.display())))?;
    Ok(routes)
}

/// The routes file for one episode. The ego departs with its front at the planner's start;
/// persons get a walking stage on the sidewalk to the far end of the edge (moveToXY on
/// persons needs a walking stage; a long one keeps SUMO from ending it) and are then
/// moved by the program every step.
pub fn routes_xml(road: &Road, ego_cfg: &EgoConfig, start: &EpisodeStart) -> String {
    let EpisodeStart { ego, ego_lane, pedestrians, traffic, parked, .. } = *start;
    let edge_length = road.length;
    let edge = xml_escape(&road.edge);
    let mut s = String::new();
    let _ = writeln!(s, "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<routes>");
    // The ego is moved by the program; its speed factor lets it depart at a test speed
    // above the lane's limit (SUMO refuses a departure faster than its type may drive).
    let _ = writeln!(
        s,
        "    <vType id=\"ego_type\" length=\"{}\" width=\"{}\" minGap=\"0\" maxSpeed=\"{}\" accel=\"{a}\" decel=\"{a}\" emergencyDecel=\"9\" sigma=\"0\" speedFactor=\"2\" speedDev=\"0\" color=\"1,0,0\"/>",
        ego.length,
        ego.width,
        ego_cfg.speed_limit.max(ego.speed) * 1.5,
        a = ego_cfg.a_max
    );
    let _ = writeln!(s, "    <vType id=\"ped_type\" vClass=\"pedestrian\" width=\"0.5\" length=\"0.5\" speedDev=\"0\"/>");
    let onward: String = road.onward.iter().map(|e| format!(" {}", xml_escape(e))).collect();
    let _ = writeln!(s, "    <route id=\"through\" edges=\"{edge}{onward}\"/>");
    let front = ego.front_x();
    let _ = writeln!(
        s,
        "    <vehicle id=\"ego\" type=\"ego_type\" route=\"through\" depart=\"0\" departLane=\"{ego_lane}\" departPos=\"{front:.3}\" departSpeed=\"{:.3}\"/>",
        ego.speed
    );
    // Each background vehicle has its own type so that it keeps its drawn speed (SUMO's
    // default type would speed up to the lane's limit) and its lane (no keep-right,
    // speed-gain or cooperative changes: a scenario places it where it matters).
    for v in traffic {
        let id = xml_escape(&v.id);
        let _ = writeln!(s, "    <vType id=\"type_{id}\" sigma=\"0\" speedDev=\"0\" maxSpeed=\"{:.3}\" lcStrategic=\"-1\" lcKeepRight=\"0\" lcSpeedGain=\"0\" lcCooperative=\"0\" color=\"0.6,0.6,0.6\"/>", v.speed.max(0.1));
        let _ = writeln!(
            s,
            "    <vehicle id=\"{id}\" type=\"type_{id}\" route=\"through\" depart=\"0\" departLane=\"{}\" departPos=\"{:.3}\" departSpeed=\"{:.3}\"/>",
            v.lane,
            v.depart_pos,
            v.speed
        );
    }
    // Stopped vehicles: each departs standing at its place (departPos is the front
    // bumper) with a stop there for longer than any episode, on the lane (parking="false"),
    // so that SUMO's traffic queues behind it or changes lane as it would for a bus at a
    // stop. One that stands off the road lanes (at the kerb, beside the ego's lane) is
    // parked off its lane (parking="true"): SUMO draws it at the lane's side and does not
    // take it for a vehicle on the lane, which the ego passing it beside would collide with.
    for v in parked {
        let near = road.nearest_road_lane(v.y);
        let lane = near.map_or(1, |l| l.index);
        let off_lane = near.is_some_and(|l| (v.y - l.y_center).abs() > l.width / 2.0);
        // Off the lane's centre but on it: where it stands across the lane (SUMO's sublane
        // model places it so; without it SUMO keeps it on the centre line).
        let lat = near.map_or(0.0, |l| v.y - l.y_center);
        let lat = if !off_lane && lat.abs() > 0.01 { format!(" departPosLat=\"{lat:.3}\"") } else { String::new() };
        let id = xml_escape(&v.id);
        let front = (v.x + v.length / 2.0).clamp(v.length, edge_length - 0.1);
        let _ = writeln!(
            s,
            "    <vType id=\"type_{id}\" length=\"{:.3}\" width=\"{:.3}\" minGap=\"0\" sigma=\"0\" speedDev=\"0\" color=\"0.2,0.4,0.9\"/>",
            v.length, v.width
        );
        let _ = writeln!(
            s,
            "    <vehicle id=\"{id}\" type=\"type_{id}\" route=\"through\" depart=\"0\" departLane=\"{lane}\" departPos=\"{front:.3}\" departSpeed=\"0\"{lat}>\n        <stop lane=\"{edge}_{lane}\" endPos=\"{front:.3}\" duration=\"100000\" parking=\"{off_lane}\"/>\n    </vehicle>"
        );
    }
    for p in pedestrians {
        let _ = writeln!(
            s,
            "    <person id=\"{}\" type=\"ped_type\" depart=\"0\" departPos=\"{:.3}\">\n        <walk edges=\"{edge}\" arrivalPos=\"{:.3}\"/>\n    </person>",
            xml_escape(&p.id),
            p.x.min(edge_length - 1.0),
            edge_length - 0.1
        );
    }
    let _ = writeln!(s, "</routes>");
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crosswalk_base::world::{Ego, Parked};

    #[test]
    fn the_ego_s_edge_is_the_one_named_or_the_only_one() {
        let edges: Vec<String> = ["-0", "0", ":0.begin_w0"].iter().map(|s| s.to_string()).collect();
        assert_eq!(ego_route(&edges, Some("-0")).unwrap(), ("-0".to_string(), vec![]));
        let e = ego_route(&edges, None).unwrap_err().to_string();
        assert!(e.contains("2 edges (-0, 0); name the ego's"), "{e}");
        let e = ego_route(&edges, Some("7")).unwrap_err().to_string();
        assert!(e.contains("no edge `7` (its edges: -0, 0)"), "{e}");
        assert_eq!(ego_route(&edges[1..], None).unwrap().0, "0");
        // Its route on: each edge the network's.
        assert_eq!(ego_route(&edges, Some("-0 0")).unwrap(), ("-0".to_string(), vec!["0".to_string()]));
        let e = ego_route(&edges, Some("-0 9")).unwrap_err().to_string();
        assert!(e.contains("the ego's route") && e.contains("no edge `9`"), "{e}");
    }

    #[test]
    fn a_car_parked_beside_the_lane_is_parked_off_it_in_sumo() {
        let road = Road::reference();
        let ego = Ego { x: 5.0, y: 0.0, heading: 0.0, speed: 8.0, accel: 0.0, length: 4.4, width: 1.8 };
        let parked = |id: &str, y: f64| Parked { id: id.into(), x: 60.0, y, length: 4.0, width: 1.8 };
        let cars = [parked("parked0", -3.2), parked("parked1", -5.5)];
        let start = EpisodeStart { seed: 1, ego: &ego, ego_lane: 2, pedestrians: &[], traffic: &[], parked: &cars };
        let xml = routes_xml(&road, &EgoConfig::default(), &start);
        let stop =
            |id: &str| xml.split(&format!("id=\"{id}\" type")).nth(1).and_then(|r| r.split("</vehicle>").next()).unwrap().to_string();
        assert!(stop("parked0").contains("parking=\"false\""), "{xml}");
        assert!(stop("parked1").contains("parking=\"true\""), "{xml}");
        // The ego's type has the episode's size.
        assert!(xml.contains("id=\"ego_type\" length=\"4.4\" width=\"1.8\""), "{xml}");
    }
}
