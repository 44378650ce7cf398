//! The scenarios: the catalogue listed, each scenario checked; a scenario on a SUMO
//! network resolved against it (its route, its crossing), checked, and a network's
//! crossings on a route generated into scenarios.

use super::setup::Setup;
use crosswalk_base::error::{Error, Result};
use crosswalk_sim::route::{CrossingOnRoute, Network, RouteGeometry};
use crosswalk_sim::scenario::{CrossingPlace, Dist, NetworkSpec, Scenario};
use std::path::{Path, PathBuf};

/// Every scenario in the catalogue by name, read and checked (Err says what is wrong with
/// it); an empty catalogue is an error that says where it looked.
pub fn list(setup: &Setup) -> Result<Vec<(String, Result<Scenario>)>> {
    let names = setup.catalog.names();
    if names.is_empty() {
        return Err(Error::bad_input(format!(
            "no scenario in {}: is --data-dir (or $CROSSWALK_HOME) the folder holding scenarios/, prompts/ and net/?",
            setup.catalog.dir.display()
        )));
    }
    Ok(names.into_iter().map(|name| (name.clone(), setup.catalog.resolve(&name).map_err(Error::from))).collect())
}

/// A scenario's network opened: the network file (an `.osm` or `.xodr` converted, cached),
/// the route through it, and the crossings the route passes.
pub struct OnNetwork {
    pub net: PathBuf,
    pub route: Vec<String>,
    pub network: Network,
    pub geometry: RouteGeometry,
    pub crossings: Vec<CrossingOnRoute>,
}

impl OnNetwork {
    /// The route as the simulator takes it: the ego's edge, then the edges on.
    pub fn route_spec(&self) -> String {
        self.route.join(" ")
    }
}

/// The SUMO network in `file`: a `.net.xml` as it is, an OpenStreetMap `.osm` or OpenDRIVE
/// `.xodr` file converted by netconvert (with sidewalks and crossings) into `cache` once.
pub fn network_file(file: &Path, cache: &Path, netconvert: &str) -> Result<PathBuf> {
    if !file.is_file() {
        return Err(Error::bad_input(format!("the network {} does not exist", file.display())));
    }
    let name = file.to_string_lossy().to_lowercase();
    let converted = if name.ends_with(".osm") || name.ends_with(".osm.xml") {
        crosswalk_sim::opendrive::osm_network(file, cache, netconvert)
    } else if name.ends_with(".xodr") {
        crosswalk_sim::opendrive::network(file, cache, netconvert)
    } else {
        return Ok(file.to_path_buf());
    };
    converted.map(|c| c.net).map_err(|e| Error::bad_input(format!("the network {} could not be converted: {e}", file.display())))
}

/// Open `spec`'s network and its route.
pub fn open_network(spec: &NetworkSpec, cache: &Path, netconvert: &str) -> Result<OnNetwork> {
    let net = network_file(&spec.file, cache, netconvert)?;
    let network = Network::read(&net).map_err(|e| Error::bad_input(e.to_string()))?;
    let geometry = network.route(&spec.route).map_err(|e| Error::bad_input(format!("{}: {e}", spec.file.display())))?;
    let crossings = network.crossings_on(&geometry);
    Ok(OnNetwork { net, route: spec.route.clone(), network, geometry, crossings })
}

/// Metres a scenario's episode runs on past its crossing.
const FINISH_PAST: f64 = 25.0;

/// A scenario on a network, resolved: its crossing found on the route (its place along the
/// route and its kerbs), its finish past it; with the network it opened.
pub fn resolve_network(mut scenario: Scenario, cache: &Path, netconvert: &str) -> Result<(Scenario, OnNetwork)> {
    let Some(spec) = scenario.network.clone() else {
        return Err(Error::failure(format!("scenario {} names no network", scenario.name)));
    };
    let on = open_network(&spec, cache, netconvert).map_err(|e| e.context(format!("scenario {}", scenario.source)))?;
    let where_ = |m: String| Error::bad_input(format!("scenario {}: {m}", scenario.source));
    if let Some(v) = spec.vehicles.as_ref().filter(|v| !v.is_file()) {
        return Err(where_(format!("its vehicles' route file {} does not exist", v.display())));
    }
    if let Some(id) = &scenario.crossing_id {
        let Some(c) = on.crossings.iter().find(|c| &c.id == id) else {
            let passes: Vec<&str> = on.crossings.iter().map(|c| c.id.as_str()).collect();
            let passes = if passes.is_empty() { "none".to_string() } else { passes.join(", ") };
            return Err(where_(match on.network.edge(id).filter(|e| e.function == "crossing") {
                Some(_) => format!("the crossing `{id}` is not on the ego's route (the route passes: {passes})"),
                None if !on.network.has_sidewalks() => format!(
                    "the network {} has no crossing `{id}`: it has no sidewalks or crossings at all (make it with netconvert's --sidewalks.guess --crossings.guess, or give an .osm file)",
                    on.net.display()
                ),
                None => format!("the network {} has no crossing `{id}` (the route passes: {passes})", on.net.display()),
            }));
        };
        place(&mut scenario, &on, c.s, c.ends);
    } else if let Some((lane_id, at)) = &scenario.crossing_sidewalk {
        let Some(lane) = on.network.lane_of(lane_id) else {
            return Err(where_(format!("the network {} has no lane `{lane_id}` (a sidewalk's lane id: EDGE_INDEX)", on.net.display())));
        };
        if !lane.sidewalk {
            return Err(where_(format!("the lane `{lane_id}` is not a sidewalk (cars may use it)")));
        }
        let shape =
            crosswalk_base::frame::Path::new(&lane.shape).ok_or_else(|| where_(format!("the sidewalk `{lane_id}` has no length")))?;
        let at = at.unwrap_or(shape.length() / 2.0);
        if at > shape.length() {
            return Err(where_(format!("`at` = {at} m is past the end of the sidewalk `{lane_id}` ({:.1} m long)", shape.length())));
        }
        let (x, y) = shape.to_world(at, 0.0);
        let (s, d) = on.geometry.path.to_frame(x, y);
        if s <= 0.0 || s >= on.geometry.path.length() {
            return Err(where_(format!(
                "the sidewalk `{lane_id}` at {at} m lies beyond the ego's route (before its start or past its end)"
            )));
        }
        if d.abs() > 15.0 {
            return Err(where_(format!("the sidewalk `{lane_id}` at {at} m is not beside the ego's route ({:.1} m from it)", d.abs())));
        }
        // The carriageway there: the road lanes of the sidewalk's edge and of the way back.
        let edge = lane_id.rsplit_once('_').map_or(lane_id.as_str(), |(e, _)| e);
        let (mut right, mut left) = (f64::INFINITY, f64::NEG_INFINITY);
        let here = on.network.edge(edge).into_iter().flat_map(|e| std::iter::once(e).chain(on.network.way_back(e)));
        for l in here.flat_map(|e| e.lanes.iter()).filter(|l| !l.sidewalk) {
            let Some(p) = crosswalk_base::frame::Path::new(&l.shape) else { continue };
            let (sl, _) = p.to_frame(x, y);
            let (lx, ly) = p.to_world(sl, 0.0);
            let (_, dl) = on.geometry.path.to_frame(lx, ly);
            right = right.min(dl - l.width / 2.0);
            left = left.max(dl + l.width / 2.0);
        }
        if !right.is_finite() {
            return Err(where_(format!("the sidewalk `{lane_id}` lies beside no road lane")));
        }
        place(&mut scenario, &on, s, (right, left));
    } else if !scenario.pedestrians.is_empty() && !on.network.has_sidewalks() {
        return Err(where_(format!(
            "the network {} has no sidewalks for its pedestrians (make it with netconvert's --sidewalks.guess --crossings.guess)",
            on.net.display()
        )));
    }
    if scenario.finish_x.is_none() {
        scenario.finish_x = Some(on.geometry.episode_xy(on.geometry.path.length() - 1.0, 0.0).0);
    }
    Ok((scenario, on))
}

/// Put `scenario`'s crossing `s` along the route, its kerbs `kerbs` across it, and its
/// finish past it, in the coordinates the episode works in (the route's frame, or the
/// world for a route straight along world x).
fn place(scenario: &mut Scenario, on: &OnNetwork, s: f64, kerbs: (f64, f64)) {
    let g = &on.geometry;
    let (x, right) = g.episode_xy(s, kerbs.0);
    let (_, left) = g.episode_xy(s, kerbs.1);
    scenario.crossing_x = Dist::Fixed(x);
    scenario.at_crossing = Some(CrossingPlace { s: x, kerbs: (right, left) });
    scenario.finish_x = Some(g.episode_xy((s + FINISH_PAST).min(g.path.length() - 1.0), 0.0).0);
}

/// What `scenarios check` found in a scenario file.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Checked {
    pub name: String,
    pub description: String,
    /// The network file driven (after conversion), and its counts.
    pub network: Option<String>,
    pub edges: usize,
    pub crossings: usize,
    /// The route: each edge, its lane, and where it begins along the route (m).
    pub route: Vec<(String, i32, f64)>,
    pub route_length: f64,
    /// The crossings the route passes.
    pub on_route: Vec<CrossingOnRoute>,
    /// Each pedestrian's conflict with the ego: where it crosses the ego's path along the
    /// route, and when the ego, holding its start speed, gets there.
    pub conflicts: Vec<String>,
}

/// Read and check a scenario file, with its network and route when it names one.
pub fn check(file: &Path, setup: &Setup, cache: &Path) -> Result<Checked> {
    let scenario = Scenario::load(file)?;
    let netconvert = crosswalk_sim::network::netconvert_beside(&setup.config.sumo.binary);
    let ego = &setup.config.ego;
    let v = scenario.ego_start_speed.as_ref().map_or(setup.config.ego.start_speed, |d| d.mean());
    let mut out = Checked {
        name: scenario.name.clone(),
        description: scenario.description.clone(),
        network: None,
        edges: 0,
        crossings: 0,
        route: vec![],
        route_length: 0.0,
        on_route: vec![],
        conflicts: vec![],
    };
    let (scenario, line) = match scenario.network.is_some() {
        true => {
            let (scenario, on) = resolve_network(scenario, cache, &netconvert)?;
            out.network = Some(on.net.display().to_string());
            out.edges = on.network.roads().count();
            out.crossings = on.network.crossings().count();
            out.route = on.geometry.legs.clone();
            out.route_length = on.geometry.path.length();
            out.on_route = on.crossings.clone();
            let line = scenario.at_crossing.map(|c| c.s);
            (scenario, line)
        }
        false => (scenario, None),
    };
    let at = line.unwrap_or_else(|| scenario.crossing_x.mean());
    for (i, p) in scenario.pedestrians.iter().enumerate() {
        let x = at + p.x_offset.mean();
        let eta = if v > 0.0 { format!("{:.1} s", (x - ego.start_x - ego.length / 2.0) / v) } else { "never (it starts standing)".into() };
        out.conflicts.push(format!(
            "ped{i} crosses the ego's path {:.1} m along its route{}; the ego's front reaches it at {v:.1} m/s in {eta}",
            x - ego.start_x,
            match (&scenario.crossing_id, &scenario.crossing_sidewalk) {
                (Some(id), _) => format!(" (crossing {id})"),
                (None, Some((lane, _))) => format!(" (off the sidewalk {lane})"),
                _ => String::new(),
            },
        ));
    }
    Ok(out)
}

/// One generated scenario: its file, the crossing it is at.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Generated {
    pub file: PathBuf,
    pub crossing: String,
    pub s: f64,
}

/// A crossing nearer than this to the ego's start is left out: no driver could stop for it.
const MIN_RUN_UP: f64 = 25.0;

/// Write one crossing scenario per crossing the route through `net` passes, into `out`:
/// a pedestrian from a random side timed to meet the ego there, as single-crossing does on
/// the repository's road. Returns what it wrote and the crossings it left out (and why).
pub fn generate(net: &Path, route: &[String], out: &Path, setup: &Setup, cache: &Path) -> Result<(Vec<Generated>, Vec<String>)> {
    let netconvert = crosswalk_sim::network::netconvert_beside(&setup.config.sumo.binary);
    let file = std::path::absolute(net).map_err(|e| Error::bad_input(format!("{}: {e}", net.display())))?;
    let on = open_network(&NetworkSpec { file: file.clone(), route: route.to_vec(), vehicles: None }, cache, &netconvert)?;
    if !on.network.has_sidewalks() {
        return Err(Error::bad_input(format!(
            "the network {} has no sidewalks: nobody can walk its crossings (make it with netconvert's --sidewalks.guess --crossings.guess, or give an .osm file)",
            net.display()
        )));
    }
    if on.crossings.is_empty() {
        return Err(Error::bad_input(format!("the route {} passes no crossing of {}", route.join(","), net.display())));
    }
    std::fs::create_dir_all(out).map_err(|e| Error::failure(format!("cannot create {}: {e}", out.display())))?;
    let stem = net.file_name().map_or("net".to_string(), |s| s.to_string_lossy().split('.').next().unwrap_or("net").to_string());
    let (mut written, mut skipped) = (vec![], vec![]);
    let start = setup.config.ego.start_x;
    for c in &on.crossings {
        if c.s < start + MIN_RUN_UP {
            skipped.push(format!("{}: {:.1} m from the ego's start, nearer than {MIN_RUN_UP} m", c.id, c.s - start));
            continue;
        }
        let tag: String = c.id.chars().map(|ch| if ch.is_ascii_alphanumeric() { ch } else { '-' }).collect();
        let name = format!("{stem}{}", tag.trim_end_matches('-'));
        let name = name.replace("--", "-");
        let path = out.join(format!("{name}.toml"));
        let text = format!(
            "# Generated by `crosswalk scenarios generate --net {net} --route {route}`: a pedestrian\n\
             # crosses at {id}, {s:.1} m along the route, timed to meet the ego there.\n\
             name = {name_q}\n\
             description = {description}\n\n\
             [network]\nfile = {file}\nroute = [{edges}]\n\n\
             [crossing]\nid = {id_q}\nimpact_offset = {{ uniform = [-0.5, 0.5] }}\nimpact_delay = {{ uniform = [-0.3, 0.6] }}\n\n\
             [[pedestrian]]\nside = \"random\"\nspeed = {{ uniform = [1.2, 1.6] }}\nradius = 0.25\nscript = [{{ walk = \"far\" }}]\n",
            net = net.display(),
            route = route.join(","),
            id = c.id,
            s = c.s,
            name_q = quoted(&name),
            description =
                quoted(&format!("A pedestrian crosses at {} of {stem}, {:.0} m along the route, timed to meet the ego.", c.id, c.s)),
            file = quoted(&file.display().to_string()),
            id_q = quoted(&c.id),
            edges = route.iter().map(|e| quoted(e)).collect::<Vec<_>>().join(", "),
        );
        Scenario::parse(&text, &path.display().to_string())
            .map_err(|e| Error::failure(format!("a generated scenario does not read back: {e}")))?;
        std::fs::write(&path, text).map_err(|e| Error::failure(format!("cannot write {}: {e}", path.display())))?;
        written.push(Generated { file: path, crossing: c.id.clone(), s: c.s });
    }
    Ok((written, skipped))
}

/// `text` as a TOML basic string, quoted and escaped.
fn quoted(text: &str) -> String {
    let mut out = String::from("\"");
    for ch in text.chars() {
        match ch {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            c if c.is_control() => out.push_str(&format!("\\u{:04X}", c as u32)),
            c => out.push(c),
        }
    }
    out.push('"');
    out
}
