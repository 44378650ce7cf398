//! Parsing and checking a scenario file, a section at a time: the crossing's timing, each
//! pedestrian and its script, the traffic, the parked vehicles, the time budget.

use super::raw::{Checker, RawCrossing, RawParked, RawPedestrian, RawScenario, RawSegment, RawVehicle};
use super::{
    Budget, Dist, NetworkSpec, ParkedLane, ParkedSide, ParkedSpec, Pass, PedestrianSpec, Scenario, ScenarioError, Segment, Side, StartAt,
    StartRule, Target, VehicleSpec,
};
use crosswalk_base::config::line_col;
use std::path::Path;
use toml::Spanned;

impl Scenario {
    /// Parse and validate a scenario file's text. `path` is used in error messages.
    pub fn parse(text: &str, path: &str) -> Result<Scenario, ScenarioError> {
        let raw: RawScenario = toml::from_str(text).map_err(|e| {
            let (line, column) = e.span().map_or((1, 1), |s| line_col(text, s.start));
            ScenarioError::Invalid { path: path.into(), line, column, field: "toml".into(), message: e.message().trim().to_string() }
        })?;
        let c = Checker { text, path };
        if raw.name.get_ref().trim().is_empty() {
            return Err(c.err(raw.name.span(), "name", "must not be empty"));
        }
        let ego_start_speed = match raw.ego.as_ref().and_then(|e| e.start_speed.as_ref()) {
            Some(v) => Some(c.dist(v, "ego.start_speed", 0.0, 13.89)?),
            None => None,
        };
        let (crossing_x, start) = crossing(&c, raw.crossing.as_ref())?;
        let mut pedestrians = Vec::new();
        for (i, p) in raw.pedestrian.iter().enumerate() {
            pedestrians.push(pedestrian(&c, i, p)?);
        }
        let traffic = raw.traffic.iter().enumerate().map(|(i, v)| vehicle(&c, i, v)).collect::<Result<_, _>>()?;
        let parked = raw.parked.iter().enumerate().map(|(i, v)| parked(&c, i, v, pedestrians.len())).collect::<Result<_, _>>()?;
        let budget = match &raw.budget {
            None => Budget::default(),
            Some(b) => {
                let pick = |v: &Option<Spanned<f64>>, name: &str, default: f64, lo: f64, hi: f64| match v {
                    None => Ok(default),
                    Some(x) if (lo..=hi).contains(x.get_ref()) => Ok(*x.get_ref()),
                    Some(x) => Err(c.err(x.span(), &format!("budget.{name}"), format!("{} is outside [{lo}, {hi}]", x.get_ref()))),
                };
                let d = Budget::default();
                Budget { speed: pick(&b.speed, "speed", d.speed, 1.0, 30.0)?, margin: pick(&b.margin, "margin", d.margin, 1.0, 10.0)? }
            }
        };
        let (network, crossing_id, crossing_sidewalk) = network_place(&c, &raw, path)?;
        Ok(Scenario {
            network,
            crossing_id,
            crossing_sidewalk,
            at_crossing: None,
            finish_x: None,
            name: raw.name.into_inner(),
            description: raw.description,
            source: path.into(),
            ego_start_speed,
            crossing_x,
            start,
            pedestrians,
            traffic,
            parked,
            budget,
            fixed: None,
        })
    }

    pub fn load(path: &Path) -> Result<Scenario, ScenarioError> {
        let p = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Read { path: p.clone(), source })?;
        Scenario::parse(&text, &p)
    }
}

/// `[network]` and where on it the pedestrians cross: a crossing's `id`, or a `sidewalk`
/// lane (and `at`, metres along it).
type NetworkPlace = (Option<NetworkSpec>, Option<String>, Option<(String, Option<f64>)>);

fn network_place(c: &Checker, raw: &RawScenario, path: &str) -> Result<NetworkPlace, ScenarioError> {
    let network = match &raw.network {
        None => None,
        Some(n) => {
            if n.file.get_ref().trim().is_empty() {
                return Err(c.err(n.file.span(), "network.file", "must name a .net.xml or .osm file"));
            }
            if n.route.get_ref().is_empty() {
                return Err(c.err(n.route.span(), "network.route", "must name the ego's edges, in order"));
            }
            let dir = Path::new(path).parent().unwrap_or(Path::new(""));
            let vehicles = n.vehicles.as_ref().map(|v| dir.join(v.get_ref()));
            Some(NetworkSpec { file: dir.join(n.file.get_ref()), route: n.route.get_ref().clone(), vehicles })
        }
    };
    let crossing_id = raw.crossing.as_ref().and_then(|c| c.id.as_ref());
    match (crossing_id, &network, raw.crossing.as_ref().and_then(|c| c.x.as_ref())) {
        (Some(id), None, _) => return Err(c.err(id.span(), "crossing.id", "a crossing id needs a [network] to find it in")),
        (Some(_), _, Some(x)) => {
            return Err(c.err(x.span(), "crossing.x", "give either `x` or `id` (a crossing of the network), not both"))
        }
        _ => {}
    }
    let crossing_id = crossing_id.map(|i| i.get_ref().clone());
    let sidewalk = raw.crossing.as_ref().and_then(|c| c.sidewalk.as_ref());
    match (sidewalk, &network, &crossing_id, raw.crossing.as_ref().and_then(|c| c.x.as_ref())) {
        (Some(w), None, _, _) => return Err(c.err(w.span(), "crossing.sidewalk", "a sidewalk needs a [network] to find it in")),
        (Some(w), _, Some(_), _) => {
            return Err(c.err(w.span(), "crossing.sidewalk", "give either `id` (a crossing) or `sidewalk`, not both"))
        }
        (Some(_), _, _, Some(x)) => return Err(c.err(x.span(), "crossing.x", "give either `x` or `sidewalk` (and `at`), not both")),
        _ => {}
    }
    if let Some(at) = raw.crossing.as_ref().and_then(|c| c.at.as_ref()).filter(|a| *a.get_ref() < 0.0 || sidewalk.is_none()) {
        return Err(c.err(at.span(), "crossing.at", "metres along the `sidewalk` lane (0 or more), with a `sidewalk`"));
    }
    let crossing_sidewalk =
        sidewalk.map(|w| (w.get_ref().clone(), raw.crossing.as_ref().and_then(|c| c.at.as_ref()).map(|a| *a.get_ref())));
    Ok((network, crossing_id, crossing_sidewalk))
}

/// `[crossing]`: where the crossing is, and when the pedestrians start: the reference's
/// trigger distance, or timed to the ego's arrival.
fn crossing(c: &Checker, crossing: Option<&RawCrossing>) -> Result<(Dist, StartRule), ScenarioError> {
    let crossing_x =
        c.opt_dist(&crossing.and_then(|c| c.x.clone()), "crossing.x", 10.0, 185.0, Dist::Uniform { low: 50.0, high: 100.0 })?;
    let impact_lane = match crossing.and_then(|c| c.impact_lane.as_ref()) {
        None => None,
        Some(l) if (0..=16).contains(l.get_ref()) => Some(*l.get_ref() as i32),
        Some(l) => return Err(c.err(l.span(), "crossing.impact_lane", format!("{} is not a lane index", l.get_ref()))),
    };
    let start =
        match crossing.map(|c| (&c.trigger, &c.impact_offset, &c.impact_delay, &c.impact_lane)) {
            Some((Some(t), None, None, None)) => StartRule::Trigger(c.dist(t, "crossing.trigger", 0.0, 30.0)?),
            Some((Some(t), _, _, _)) => return Err(c.err(
                t.span(),
                "crossing.trigger",
                "give either `trigger` (the reference rule) or `impact_offset`/`impact_delay`/`impact_lane` (timed to the ego), not both",
            )),
            other => {
                let (offset, delay) = other.map_or((None, None), |(_, o, d, _)| (o.clone(), d.clone()));
                StartRule::Impact {
                    offset: c.opt_dist(&offset, "crossing.impact_offset", -3.0, 3.0, Dist::Uniform { low: -0.5, high: 0.5 })?,
                    delay: c.opt_dist(&delay, "crossing.impact_delay", -5.0, 5.0, Dist::Uniform { low: -0.3, high: 0.6 })?,
                    lane: impact_lane,
                }
            }
        };
    Ok((crossing_x, start))
}

/// `[[pedestrian]]` number `i`: where it starts, how fast, and its script.
fn pedestrian(c: &Checker, i: usize, p: &RawPedestrian) -> Result<PedestrianSpec, ScenarioError> {
    let f = |name: &str| format!("pedestrian[{i}].{name}");
    let side = c.word(
        &p.side,
        &f("side"),
        &[("south", Side::South), ("north", Side::North), ("random", Side::Random), ("opposite", Side::Opposite)],
        Side::Random,
    )?;
    if let (Side::Opposite, 0, Some(s)) = (side, i, &p.side) {
        return Err(c.err(s.span(), &f("side"), "`opposite` needs an earlier pedestrian"));
    }
    let radius = match &p.radius {
        None => 0.25,
        Some(r) if *r.get_ref() > 0.0 && *r.get_ref() <= 1.0 => *r.get_ref(),
        Some(r) => return Err(c.err(r.span(), &f("radius"), format!("{} is outside (0, 1] m", r.get_ref()))),
    };
    let speed = c.opt_dist(&p.speed, &f("speed"), 0.1, 5.0, Dist::Uniform { low: 1.2, high: 1.6 })?;
    let x_offset = c.opt_dist(&p.x_offset, &f("x_offset"), -80.0, 80.0, Dist::Fixed(0.0))?;
    let trigger_offset = c.opt_dist(&p.trigger_offset, &f("trigger_offset"), -20.0, 20.0, Dist::Fixed(0.0))?;
    let impact_pass = c.word(&p.impact_pass, &f("impact_pass"), &[("first", Pass::First), ("last", Pass::Last)], Pass::First)?;
    let start_at = c.word(
        &p.start_at,
        &f("start_at"),
        &[("sidewalk", StartAt::Sidewalk), ("kerb", StartAt::Kerb), ("kerb_edge", StartAt::KerbEdge)],
        StartAt::Sidewalk,
    )?;
    if p.script.get_ref().is_empty() {
        return Err(c.err(p.script.span(), &f("script"), "needs at least one segment"));
    }
    let script = p.script.get_ref().iter().enumerate().map(|(j, s)| segment(c, p, i, j, s)).collect::<Result<_, _>>()?;
    let crosses = p.crosses.unwrap_or(true);
    Ok(PedestrianSpec { side, x_offset, trigger_offset, speed, radius, impact_pass, start_at, crosses, script })
}

/// Segment `j` of pedestrian `i`'s script: a walk to a target (at a speed) or a wait.
fn segment(c: &Checker, p: &RawPedestrian, i: usize, j: usize, s: &RawSegment) -> Result<Segment, ScenarioError> {
    let g = |name: &str| format!("pedestrian[{i}].script[{j}].{name}");
    match (&s.walk, &s.wait) {
        (Some(w), None) => {
            let to = walk_target(c, w, &g)?;
            let speed = match &s.speed {
                Some(v) => Some(c.dist(v, &g("speed"), 0.1, 5.0)?),
                None => None,
            };
            Ok(Segment::Walk { to, speed })
        }
        (None, Some(w)) => {
            if s.speed.is_some() {
                return Err(c.err(w.span(), &g("speed"), "a wait segment has no speed"));
            }
            Ok(Segment::Wait { duration: c.dist(w, &g("wait"), 0.0, 60.0)? })
        }
        _ => Err(c.err(p.script.span(), &g("walk|wait"), "each segment has exactly one of `walk` or `wait`")),
    }
}

/// Where a walk goes: `"far"`, `"near"`, or one of the tables with a distance.
fn walk_target(c: &Checker, w: &Spanned<toml::Value>, g: &dyn Fn(&str) -> String) -> Result<Target, ScenarioError> {
    let inner = |t: &toml::Table, key: &str| Spanned::new(w.span(), t[key].clone());
    match w.get_ref() {
        toml::Value::String(t) if t == "far" => Ok(Target::Far),
        toml::Value::String(t) if t == "near" => Ok(Target::Near),
        toml::Value::Table(t) if t.len() == 1 && t.contains_key("road_fraction") => {
            Ok(Target::RoadFraction(c.dist(&inner(t, "road_fraction"), &g("walk.road_fraction"), 0.0, 1.0)?))
        }
        toml::Value::Table(t) if t.len() == 1 && t.contains_key("short_of_ego") => {
            Ok(Target::ShortOfEgo(c.dist(&inner(t, "short_of_ego"), &g("walk.short_of_ego"), 0.0, 12.0)?))
        }
        toml::Value::Table(t) if t.len() == 1 && t.contains_key("past_ego") => {
            Ok(Target::PastEgo(c.dist(&inner(t, "past_ego"), &g("walk.past_ego"), 0.0, 12.0)?))
        }
        toml::Value::Table(t) if t.len() == 1 && t.contains_key("along") => {
            Ok(Target::Along(c.dist(&inner(t, "along"), &g("walk.along"), -200.0, 200.0)?))
        }
        _ => Err(c.err(
            w.span(),
            &g("walk"),
            "expected \"far\", \"near\", { road_fraction = <0..1> }, { short_of_ego = <m> }, { past_ego = <m> } or { along = <m> }",
        )),
    }
}

/// `[[traffic]]` number `i`: a vehicle's lane, where it departs and its speed.
fn vehicle(c: &Checker, i: usize, v: &RawVehicle) -> Result<VehicleSpec, ScenarioError> {
    let f = |name: &str| format!("traffic[{i}].{name}");
    let lane = *v.lane.get_ref();
    if !(0..=16).contains(&lane) {
        return Err(c.err(v.lane.span(), &f("lane"), format!("{lane} is not a lane index")));
    }
    Ok(VehicleSpec {
        lane: lane as i32,
        depart_pos: c.dist(&v.depart_pos, &f("depart_pos"), 0.0, 195.0)?,
        speed: c.dist(&v.speed, &f("speed"), 0.0, 40.0)?,
    })
}

/// `[[parked]]` number `i`: a stopped vehicle by a pedestrian or the kerb, or in a lane.
fn parked(c: &Checker, i: usize, v: &RawParked, pedestrians: usize) -> Result<ParkedSpec, ScenarioError> {
    let f = |name: &str| format!("parked[{i}].{name}");
    let side = c.word(
        &v.side,
        &f("side"),
        &[("south", ParkedSide::South), ("north", ParkedSide::North), ("pedestrian", ParkedSide::Pedestrian)],
        ParkedSide::Pedestrian,
    )?;
    if let (ParkedSide::Pedestrian, 0, Some(s)) = (side, pedestrians, &v.side) {
        return Err(c.err(s.span(), &f("side"), "`pedestrian` needs a [[pedestrian]]"));
    }
    let size = |v: &Option<Spanned<f64>>, name: &str, default: f64, lo: f64, hi: f64| match v {
        None => Ok(default),
        Some(x) if (lo..=hi).contains(x.get_ref()) => Ok(*x.get_ref()),
        Some(x) => Err(c.err(x.span(), &f(name), format!("{} is outside [{lo}, {hi}] m", x.get_ref()))),
    };
    let lane = match v.lane.as_ref().map(|l| (l, l.get_ref())) {
        None => ParkedLane::Kerb,
        Some((l, _)) if v.side.is_some() => return Err(c.err(l.span(), &f("lane"), "a vehicle stopped in a given lane has no `side`")),
        Some((_, toml::Value::Integer(n))) if (0..=16).contains(n) => ParkedLane::Index(*n as i32),
        Some((_, toml::Value::String(w))) if w == "outer" => ParkedLane::Outer,
        Some((l, other)) => {
            return Err(c.err(
                l.span(),
                &f("lane"),
                format!("{other} is not a lane index or \"outer\" (either outer lane, drawn per seed)"),
            ))
        }
    };
    let chance = match &v.chance {
        None => 1.0,
        Some(x) if (0.0..=1.0).contains(x.get_ref()) => *x.get_ref(),
        Some(x) => return Err(c.err(x.span(), &f("chance"), format!("{} is outside [0, 1]", x.get_ref()))),
    };
    let pedestrian = match &v.pedestrian {
        None => None,
        Some(n) if (0..pedestrians as i64).contains(n.get_ref()) => Some(*n.get_ref() as usize),
        Some(n) => {
            return Err(c.err(n.span(), &f("pedestrian"), format!("there is no pedestrian {} (the file has {pedestrians})", n.get_ref())))
        }
    };
    Ok(ParkedSpec {
        pedestrian,
        lane,
        side,
        x_offset: c.dist(&v.x_offset, &f("x_offset"), -150.0, 150.0)?,
        length: size(&v.length, "length", 4.5, 1.0, 20.0)?,
        width: size(&v.width, "width", 1.8, 0.5, 3.0)?,
        chance,
    })
}
