//! SUMO input files: the network built with netconvert from the node and edge files kept
//! in the repository, and the per-episode routes file (ego, background vehicles, persons).

use crate::config::EgoConfig;
use crate::simulator::{EpisodeStart, SimError};
use crosswalk_base::world::Road;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Build `road.net.xml` in `out_dir` from `net_dir/road.nod.xml` and `road.edg.xml`.
pub fn build_network(net_dir: &Path, out_dir: &Path, netconvert: &str) -> Result<PathBuf, SimError> {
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

pub fn sumo_home() -> String {
    std::env::var("SUMO_HOME").unwrap_or_else(|_| "/usr/share/sumo".into())
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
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
    let _ = writeln!(
        s,
        "    <vType id=\"ego_type\" length=\"{}\" width=\"{}\" minGap=\"0\" maxSpeed=\"{}\" accel=\"{a}\" decel=\"{a}\" emergencyDecel=\"9\" sigma=\"0\" speedDev=\"0\" color=\"1,0,0\"/>",
        ego_cfg.length,
        ego_cfg.width,
        ego_cfg.speed_limit * 1.5,
        a = ego_cfg.a_max
    );
    let _ = writeln!(s, "    <vType id=\"ped_type\" vClass=\"pedestrian\" width=\"0.5\" length=\"0.5\" speedDev=\"0\"/>");
    let _ = writeln!(s, "    <route id=\"through\" edges=\"{edge}\"/>");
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
    // stop.
    for v in parked {
        let lane = road.nearest_road_lane(v.y).map_or(1, |l| l.index);
        let id = xml_escape(&v.id);
        let front = (v.x + v.length / 2.0).clamp(v.length, edge_length - 0.1);
        let _ = writeln!(
            s,
            "    <vType id=\"type_{id}\" length=\"{:.3}\" width=\"{:.3}\" minGap=\"0\" sigma=\"0\" speedDev=\"0\" color=\"0.2,0.4,0.9\"/>",
            v.length, v.width
        );
        let _ = writeln!(
            s,
            "    <vehicle id=\"{id}\" type=\"type_{id}\" route=\"through\" depart=\"0\" departLane=\"{lane}\" departPos=\"{front:.3}\" departSpeed=\"0\">\n        <stop lane=\"{edge}_{lane}\" endPos=\"{front:.3}\" duration=\"100000\" parking=\"false\"/>\n    </vehicle>"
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
