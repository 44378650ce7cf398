//! The Euro NCAP suite (`crosswalk ncap`): every scenario and variation file of a suite's
//! folder read into its concrete test cases, and why a file is refused (here); the cases
//! driven in SUMO by each driver (`drive`), scored (`score`) and reported (`report`).

mod drive;
pub mod report;
pub mod score;

pub use drive::{default_network_cache, drive, NcapDone, NcapEvent, NcapOptions, NcapRow};

use crosswalk_base::error::{Error, Result};
use crosswalk_decision::case::{self, Bound, CaseError, CaseWorld};
use crosswalk_openscenario::suite::{self, SuiteFile, TestCase};
use crosswalk_sim::scenario::Scenario;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A suite, read.
pub struct Suite {
    /// The folder its files were found in.
    pub folder: PathBuf,
    pub files: Vec<SuiteFile>,
}

impl Suite {
    /// The cases read, over every file.
    pub fn cases(&self) -> usize {
        self.files.iter().map(|f| f.cases.len()).sum()
    }
}

/// Read every file of the suite at `dir` (the Euro NCAP repository, or a folder of
/// OpenSCENARIO files). A broken file ends the reading with its file and line; a file this
/// reader does not support is listed as refused, with why.
pub fn read(dir: &Path, progress: &mut dyn FnMut(usize, usize, &Path)) -> Result<Suite> {
    if !dir.is_dir() {
        return Err(Error::bad_input(format!(
            "--suite {}: no such folder (clone the Euro NCAP scenarios, vectorgrp/OSC-NCAP-scenarios, and name its folder)",
            dir.display()
        )));
    }
    let paths = suite::files(dir).map_err(|e| Error::bad_input(format!("--suite {}: {e}", dir.display())))?;
    let mut files = Vec::new();
    for (i, p) in paths.iter().enumerate() {
        progress(i, paths.len(), p);
        files.push(suite::read_file(p)?);
    }
    Ok(Suite { folder: suite::folder(dir), files })
}

/// A case as the road will hold it: its world (or why it cannot be put on the road yet),
/// and its physical bound.
pub struct CaseView {
    pub world: std::result::Result<CaseWorld, CaseError>,
    pub bound: Option<Bound>,
}

/// A turning ego's route (its SUMO edges and centre line), or why there is none.
type TurnRoute = std::result::Result<(String, crosswalk_base::frame::Path), String>;

/// Where the suite's roads are converted to SUMO networks (a cache folder), and by which
/// netconvert; with the turning routes found so far (every case of a turn shares one: its
/// road is hashed and its network read once, not once a case).
#[derive(Debug)]
pub struct Converter {
    pub cache: PathBuf,
    pub netconvert: String,
    routes: std::cell::RefCell<BTreeMap<(PathBuf, String, i32, bool), TurnRoute>>,
}

impl Converter {
    pub fn new(cache: PathBuf, netconvert: String) -> Converter {
        Converter { cache, netconvert, routes: Default::default() }
    }

    /// The netconvert beside the setup's SUMO, into `cache` (the default cache when none).
    pub fn of(setup: &crate::Setup, cache: Option<PathBuf>) -> Converter {
        Converter::new(cache.unwrap_or_else(default_network_cache), crosswalk_sim::network::netconvert_beside(&setup.config.sumo.binary))
    }

    /// A turning ego's route through the network of `xodr`: from the SUMO edge of its
    /// OpenDRIVE road and lane, the turn SUMO's junction makes that way; its edges (as
    /// `ego_edge`) and their centre line.
    pub fn turn_route(&self, xodr: &Path, road: &str, lane: i32, turn: case::Turn) -> TurnRoute {
        let key = (xodr.to_path_buf(), road.to_string(), lane, turn == case::Turn::Left);
        if let Some(found) = self.routes.borrow().get(&key) {
            return found.clone();
        }
        let found = self.find_turn_route(xodr, road, lane, turn);
        self.routes.borrow_mut().insert(key, found.clone());
        found
    }

    fn find_turn_route(&self, xodr: &Path, road: &str, lane: i32, turn: case::Turn) -> TurnRoute {
        let net = crosswalk_sim::opendrive::network(xodr, &self.cache, &self.netconvert).map_err(|e| e.to_string())?.net;
        let edge = crosswalk_sim::opendrive::edge_of(&net, road, lane).map_err(|e| e.to_string())?;
        let n = crosswalk_sim::route::Network::read(&net).map_err(|e| e.to_string())?;
        let (dir, way) = match turn {
            case::Turn::Left => ("l", "left"),
            case::Turn::Right => ("r", "right"),
        };
        let next = n.turn(&edge, dir).ok_or_else(|| format!("the junction past SUMO edge {edge} has no turn to the {way}"))?;
        let edges = vec![edge, next];
        let g = n.route(&edges).map_err(|e| e.to_string())?;
        Ok((edges.join(" "), g.path))
    }

    /// A case's world, a turning ego's route found in its road's network.
    pub fn world(&self, case: &TestCase) -> std::result::Result<CaseWorld, CaseError> {
        case::world_with(case, &|road, lane, t| self.turn_route(&case.scenario.road, road, lane, t))
    }
}

/// The driver's perception range the bound sees within, m (`episode.perception_range`).
pub fn view(case: &TestCase, perception_range: f64, converter: &Converter) -> CaseView {
    let world = converter.world(case);
    let bound = world.as_ref().ok().map(|w| case::physical_bound(w, perception_range, 0.01));
    CaseView { world, bound }
}

impl CaseView {
    /// One line of `ncap --list`.
    pub fn line(&self, name: &str) -> String {
        match (&self.world, self.bound) {
            (Ok(w), Some(b)) => format!(
                "{name}: {} crossing, meets the ego's front {:+.2} m from its centre line; {}",
                w.vru_kind.name(),
                w.impact_lateral,
                match b.seen {
                    Some((_, d)) if b.avoidable => format!("avoidable (in sight {d:.1} m before)"),
                    Some((_, d)) => format!("no driver could avoid it (in sight {d:.1} m before)"),
                    None => "never in sight before the impact".to_string(),
                }
            ),
            (Err(e), _) => format!("{name}: not on the road yet: {}", e.why),
            (Ok(_), None) => name.to_string(),
        }
    }

    /// As `ncap --list --json` gives it.
    pub fn json(&self, name: &str) -> serde_json::Value {
        match &self.world {
            Ok(w) => serde_json::json!({
                "name": name,
                "vru": w.vru_kind.name(),
                "impact_x": w.impact_x,
                "impact_lateral": w.impact_lateral,
                "avoidable": self.bound.map(|b| b.avoidable),
                "seen_m": self.bound.and_then(|b| b.seen).map(|(_, d)| d),
            }),
            Err(e) => serde_json::json!({ "name": name, "not_yet": e.why }),
        }
    }
}

/// The cases a `--scenario FILE.xosc` names (`FILE.xosc#CASE` names one of its cases), each
/// as a scenario, with the SUMO network it is driven on and the ego's edge there (its road
/// converted by netconvert into `cache` once). A case that cannot be put on the road yet is
/// refused with why.
pub fn scenarios_of(spec: &str, cache: &Path, netconvert: &str) -> Result<Vec<(Scenario, PathBuf, String)>> {
    let (file, only) = match spec.split_once(".xosc#") {
        Some((f, case)) => (format!("{f}.xosc"), Some(case)),
        None => (spec.to_string(), None),
    };
    let path = Path::new(&file);
    if !path.is_file() {
        return Err(Error::bad_input(format!("--scenario {spec}: no such file {file}")));
    }
    let f = suite::read_file(path)?;
    if let Some(e) = f.refused {
        return Err(Error::bad_input(format!("--scenario {spec}: {e}")));
    }
    let names: Vec<&str> = f.cases.iter().map(|c| c.name.as_str()).collect();
    let cases: Vec<&TestCase> = f.cases.iter().filter(|c| only.is_none_or(|n| c.name == n)).collect();
    if cases.is_empty() {
        return Err(Error::bad_input(format!(
            "--scenario {spec}: {file} has no case `{}` (its cases: {})",
            only.unwrap_or(""),
            names.join(", ")
        )));
    }
    // The cases of one file share their road: each road and route is looked up once.
    let mut networks: BTreeMap<RoadKey, (PathBuf, String)> = BTreeMap::new();
    let mut out = Vec::new();
    let converter = Converter::new(cache.to_path_buf(), netconvert.to_string());
    for case in cases {
        let w = converter.world(case).map_err(|e| Error::bad_input(format!("--scenario {spec}: {file}: {e}")))?;
        let key = road_key(case, &w);
        if !networks.contains_key(&key) {
            let net = crosswalk_sim::opendrive::network(&key.0, cache, netconvert)?;
            let edge = match &w.turn {
                Some(t) => t.edges.clone(),
                None => route_edges(&net.net, (&w.road, w.lane), &w.onward)?,
            };
            networks.insert(key.clone(), (net.net, edge));
        }
        let (net, edge) = networks[&key].clone();
        out.push((w.scenario(&format!("{file}#{}", case.name)), net, edge));
    }
    Ok(out)
}

/// What a case is driven on: its OpenDRIVE file (canonical), the ego's road and lane, and
/// the roads its route goes on to.
/// A turning ego's SUMO edges come last (none for one that goes straight on).
pub(crate) type RoadKey = (PathBuf, String, i32, Vec<(String, i32)>, Option<String>);

/// A case's [`RoadKey`].
pub(crate) fn road_key(case: &TestCase, w: &CaseWorld) -> RoadKey {
    let xodr = &case.scenario.road;
    (
        std::fs::canonicalize(xodr).unwrap_or_else(|_| xodr.clone()),
        w.road.clone(),
        w.lane,
        w.onward.clone(),
        w.turn.as_ref().map(|t| t.edges.clone()),
    )
}

/// The ego's SUMO edge for its OpenDRIVE road and lane, then those of the roads its route
/// goes on to, separated by spaces (`sumo`'s `ego_edge`).
pub fn route_edges(net: &Path, ego: (&str, i32), onward: &[(String, i32)]) -> Result<String> {
    let mut edges = vec![crosswalk_sim::opendrive::edge_of(net, ego.0, ego.1)?];
    for (road, lane) in onward {
        edges.push(crosswalk_sim::opendrive::edge_of(net, road, *lane)?);
    }
    Ok(edges.join(" "))
}
