//! `crosswalk ncap --policy …`: every case of the suite that can be put on the road, driven
//! in SUMO by each driver on the case's own road (its OpenDRIVE file converted by
//! netconvert once, cached), scored as avoided or by its impact speed, with the physical
//! bound beside it; ncap.md, ncap.json and ncap.svg in the results folder.

use super::report;
use super::score::Band;
use super::{view, CaseView};
use crate::setup::{distinct, PolicyOptions, Setup};
use crosswalk_base::error::{Context, Error, Result};
use crosswalk_base::metrics::Outcome;
use crosswalk_batch::batch::{run_batch, BatchSpec};
use crosswalk_batch::report::EpisodeRow;
use crosswalk_batch::shard::Shard;
use crosswalk_decision::case::CaseWorld;
use crosswalk_decision::policy;
use crosswalk_openscenario::TestCase;
use crosswalk_sim::opendrive;
use crosswalk_sim::scenario::Scenario;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

pub struct NcapOptions {
    pub suite: PathBuf,
    pub policies: Vec<String>,
    pub policy: PolicyOptions,
    /// Few-shot examples (knn, llm) from this bank.
    pub memory: Option<PathBuf>,
    pub concurrency: usize,
    pub out: PathBuf,
    /// Only the cases whose name holds one of these (`CPNA-25`, `@ 40 km/h`); empty: all.
    pub only: Vec<String>,
    /// Where converted networks are kept (None: the user's cache folder).
    pub network_cache: Option<PathBuf>,
}

/// What the run tells as it goes.
pub enum NcapEvent<'r> {
    Start {
        cases: usize,
        drivers: usize,
        refused: usize,
        not_yet: usize,
    },
    /// A road converted (or read from the cache).
    Network {
        road: &'r Path,
        converted: bool,
        seconds: f64,
    },
    Row(&'r EpisodeRow),
}

/// One case driven by one driver, as the report gives it.
#[derive(Debug, Clone, Serialize)]
pub struct NcapRow {
    pub case: String,
    /// The test without its speed (`CPNA-25`), the row of the matrix.
    pub test: String,
    pub speed_kmh: f64,
    pub driver: String,
    pub outcome: String,
    /// No collision (the protocol's view; a driver that did not get on is `too_slow` too).
    pub avoided: bool,
    pub impact_kmh: Option<f64>,
    /// The test speed minus the impact speed, km/h (the whole test speed when avoided).
    pub reduction_kmh: f64,
    pub band: Band,
    pub points: f64,
    /// Short of the end of the test road when the case's budget ran out (or the episode's
    /// time): avoided in the protocol's view, a failure in crosswalk's.
    pub too_slow: bool,
    /// Where on the ego's front the VRU was hit, from its centre line (left positive), m;
    /// and where the case declares it.
    pub impact_offset: Option<f64>,
    pub declared_offset: Option<f64>,
    /// Whether braking at the ego's `maxDeceleration` from the first sight of the VRU stops
    /// short of it.
    pub avoidable: Option<bool>,
    /// How far the ego's front was from the impact line when the VRU came into sight, m.
    pub seen_m: Option<f64>,
    pub session: Option<String>,
}

pub struct NcapDone {
    pub rows: Vec<NcapRow>,
    pub markdown: String,
    pub seconds: f64,
    /// Of which in netconvert (0 when every road came from the cache).
    pub netconvert_s: f64,
    pub simulator: String,
}

/// The cache of converted networks: $XDG_CACHE_HOME/crosswalk/networks, or ~/.cache/….
pub fn default_network_cache() -> PathBuf {
    std::env::var_os("XDG_CACHE_HOME")
        .filter(|v| !v.is_empty())
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(std::env::var_os("HOME").unwrap_or_else(|| "/root".into())).join(".cache"))
        .join("crosswalk/networks")
}

/// A case that can be driven: its world, its bound, and it as a scenario.
struct Driven {
    case: TestCase,
    view: CaseView,
    scenario: Scenario,
}

pub fn drive(mut setup: Setup, o: &NcapOptions, tell: &mut dyn FnMut(NcapEvent)) -> Result<NcapDone> {
    setup.check_concurrency(o.concurrency)?;
    distinct("--policy", &o.policies)?;
    let started = Instant::now();
    let suite = super::read(&o.suite, &mut |_, _, _| {})?;
    let converter = super::Converter::of(&setup, o.network_cache.clone());
    let (driven, not_yet) = drivable(&suite, &o.only, setup.config.episode.perception_range, &converter);
    if driven.is_empty() {
        return Err(Error::bad_input(format!(
            "no case of the suite at {} can be driven{}",
            o.suite.display(),
            if o.only.is_empty() { String::new() } else { format!(" among those named by --case {}", o.only.join(",")) }
        )));
    }
    let refused = suite.files.iter().filter(|f| f.refused.is_some()).count();
    tell(NcapEvent::Start { cases: driven.len(), drivers: o.policies.len(), refused, not_yet });
    setup.options(&o.policy);
    let prompts = setup.prompts()?;
    let connection = setup.policies(&o.policies, &o.policy)?;
    let client = connection.as_ref().map(|c| c.client.clone());
    let memory = setup.memory(&o.memory)?;
    std::fs::create_dir_all(&o.out).with_context(|| format!("cannot create the results folder {}", o.out.display()))?;
    // The cases by the road they are driven on: one network, one SUMO each.
    let mut by_road: BTreeMap<super::RoadKey, Vec<&Driven>> = BTreeMap::new();
    for d in &driven {
        by_road.entry(super::road_key(&d.case, world(d))).or_default().push(d);
    }
    let (cache, netconvert) = (converter.cache.clone(), converter.netconvert.clone());
    let (mut rows, mut simulator, mut netconvert_s) = (Vec::new(), String::new(), 0.0);
    let mut index = 0;
    for ((xodr, road, lane, onward, turn), cases) in &by_road {
        let t = Instant::now();
        let net = opendrive::network(xodr, &cache, &netconvert)?;
        let seconds = t.elapsed().as_secs_f64();
        if net.converted {
            netconvert_s += seconds;
        }
        tell(NcapEvent::Network { road: xodr, converted: net.converted, seconds });
        let edge = match turn {
            Some(edges) => edges.clone(),
            None => super::route_edges(&net.net, (road, *lane), onward)?,
        };
        let mut sim_config = setup.config.sim();
        sim_config.ego_edge = Some(edge);
        let scenarios: Vec<Scenario> = cases.iter().map(|d| d.scenario.clone()).collect();
        let spec = BatchSpec {
            scenarios: &scenarios,
            policies: &o.policies,
            seeds: &[1],
            sessions_dir: Some(o.out.join("sessions")),
            concurrency: o.concurrency,
            memory: memory.as_deref(),
            shard: Shard::WHOLE,
            first_index: index,
            processes: None,
        };
        index += scenarios.len() * o.policies.len();
        let concurrency = o.concurrency;
        let launch = |worker: usize| crosswalk_sim::launch_worker(&sim_config, &net.net, worker, concurrency > 1);
        let make_policy = |spec: &str| policy::from_spec(spec, client.as_ref());
        let mut progress = |row: &EpisodeRow| tell(NcapEvent::Row(row));
        let (episodes, sim) = run_batch(&spec, &setup.config, &prompts, &launch, &make_policy, &mut progress)?;
        simulator = sim;
        for e in &episodes {
            let d = cases.iter().find(|d| d.scenario.name == e.scenario).expect("a row of a case run");
            rows.push(row(d, e));
        }
    }
    drop(connection);
    rows.sort_by(|a, b| (&a.test, a.speed_kmh.to_bits(), &a.driver).cmp(&(&b.test, b.speed_kmh.to_bits(), &b.driver)));
    let markdown = report::markdown(&rows, &o.policies, &simulator);
    write_reports(&o.out, &rows, &o.policies, &markdown, &simulator)?;
    Ok(NcapDone { rows, markdown, seconds: started.elapsed().as_secs_f64(), netconvert_s, simulator })
}

/// The cases of the suite that can be put on the road (each name once: a scenario file and
/// its variation both give its first speed), those `only` names; and how many cannot yet.
fn drivable(suite: &super::Suite, only: &[String], range: f64, converter: &super::Converter) -> (Vec<Driven>, usize) {
    let mut seen = std::collections::BTreeSet::new();
    let (mut driven, mut not_yet) = (Vec::new(), 0);
    for f in suite.files.iter().filter(|f| f.refused.is_none()) {
        for case in &f.cases {
            if !only.is_empty() && !only.iter().any(|w| case.name.contains(w.as_str())) {
                continue;
            }
            if !seen.insert(case.name.clone()) {
                continue;
            }
            let v = view(case, range, converter);
            let Ok(w) = &v.world else {
                not_yet += 1;
                continue;
            };
            let scenario = w.scenario(&format!("{}#{}", f.path.display(), case.name));
            driven.push(Driven { case: case.clone(), scenario, view: v });
        }
    }
    (driven, not_yet)
}

/// ncap.md, ncap.json and ncap.svg into `out`.
fn write_reports(out: &Path, rows: &[NcapRow], drivers: &[String], markdown: &str, simulator: &str) -> Result<()> {
    let write = |name: &str, text: &str| {
        let p = out.join(name);
        std::fs::write(&p, text).with_context(|| format!("cannot write {}", p.display()))
    };
    write("ncap.md", markdown)?;
    write("ncap.json", &serde_json::to_string_pretty(&report::json(rows, drivers, simulator))?)?;
    write("ncap.svg", &report::svg(rows, drivers))
}

fn world(d: &Driven) -> &CaseWorld {
    d.view.world.as_ref().expect("only cases with a world are driven")
}

/// A driven episode as the report gives it.
fn row(d: &Driven, e: &EpisodeRow) -> NcapRow {
    let w = world(d);
    let test_kmh = (w.ego.speed * 3.6 * 10.0).round() / 10.0;
    let collided = matches!(e.outcome, Outcome::Collision { .. });
    let impact = collided.then(|| e.metrics.as_ref().and_then(|m| m.impact_speed).unwrap_or(w.ego.speed));
    let errored = matches!(e.outcome, Outcome::Error { .. });
    // An episode that could not be run is scored as nothing avoided.
    let band = if errored { Band::Red } else { Band::of(w.ego.speed, impact) };
    let test = d.case.name.split(" @ ").next().unwrap_or(&d.case.name).to_string();
    let extra = d.case.name.split_once(" km/h").map(|(_, rest)| rest.trim_start_matches(',').trim()).unwrap_or("");
    NcapRow {
        case: d.case.name.clone(),
        test: if extra.is_empty() { test } else { format!("{test} {extra}") },
        speed_kmh: test_kmh,
        driver: e.policy.clone(),
        outcome: e.outcome.label().to_string(),
        avoided: !collided && !errored,
        impact_kmh: impact.map(|v| (v * 3.6 * 10.0).round() / 10.0),
        reduction_kmh: impact.map_or(test_kmh, |v| ((w.ego.speed - v) * 3.6 * 10.0).round() / 10.0),
        band,
        points: band.points(),
        too_slow: matches!(e.outcome, Outcome::TooSlow | Outcome::Timeout),
        impact_offset: e.metrics.as_ref().and_then(|m| m.impact_offset).map(|o| (o * 1000.0).round() / 1000.0),
        declared_offset: w.declared_impact.map(|o| (o * 1000.0).round() / 1000.0),
        avoidable: d.view.bound.map(|b| b.avoidable),
        seen_m: d.view.bound.and_then(|b| b.seen).map(|(_, m)| (m * 10.0).round() / 10.0),
        session: e.session.clone(),
    }
}
