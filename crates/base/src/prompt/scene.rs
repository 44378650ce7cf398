//! The template contexts of a scene: the observation as the templates see it (numbers
//! rounded to what a driver reads), the compact one-line-per-object sentences, and the
//! memory key's words.

use crate::observe::{key, measure, Features, Lead, Observation, ParkedView, Phase, TTC_CAP};
use serde::Serialize;

#[derive(Serialize)]
pub(super) struct ActionCtx {
    pub(super) index: u8,
    pub(super) name: &'static str,
    pub(super) describe: &'static str,
}

#[derive(Serialize)]
pub(super) struct EgoCtx {
    x: String,
    y: String,
    speed: String,
    heading_deg: String,
    lane: i32,
    lane_name: &'static str,
}

#[derive(Serialize)]
pub(super) struct PedCtx<'a> {
    id: &'a str,
    dx: String,
    dy: f64,
    dy_abs: String,
    motion: String,
    distance: String,
    ttc: String,
}

#[derive(Serialize)]
pub(super) struct VehCtx<'a> {
    id: &'a str,
    lane: i32,
    dx: String,
    speed: String,
}

#[derive(Serialize)]
pub(super) struct ParkedCtx<'a> {
    id: &'a str,
    /// "12.0 m ahead" or "alongside".
    position: String,
    side: &'static str,
    /// Gap between its side and the ego's side, m.
    gap: String,
}

/// `v` with `decimals` decimals, never "-0" or "-0.0" in a prompt.
pub(super) fn fixed(v: f64, decimals: usize) -> String {
    let s = format!("{v:.decimals$}");
    match s.strip_prefix('-') {
        Some(rest) if rest.bytes().all(|b| b == b'0' || b == b'.') => rest.to_string(),
        _ => s,
    }
}

pub(super) fn f1(v: f64) -> String {
    fixed(v, 1)
}

/// One pedestrian line of the compact scene.
#[derive(Serialize)]
pub(super) struct PedLine {
    dx: String,
    ahead: bool,
    dy: String,
    side: &'static str,
    /// `observe::Phase` name: along, waiting, crossing, stopped, back, leaving.
    phase: &'static str,
    /// What it does, in words ("crossing at 1.2 m/s").
    doing: String,
    /// Lateral speed, m/s.
    v: String,
    /// TTC in s, or empty when the paths do not meet.
    ttc: String,
}

/// Parked or stopped vehicles in a row on one side.
#[derive(Serialize)]
pub(super) struct RowLine {
    count: usize,
    /// "left", "right", or empty when not known (an example's key holds no side).
    side: &'static str,
    /// The row's rear end ahead of the ego's front, m (when not alongside).
    from: String,
    alongside: bool,
    /// Its front end ahead of the ego's front, m, or empty when not known.
    to: String,
    /// Between its side and the ego's, m.
    gap: String,
}

#[derive(Serialize)]
pub(super) struct LeadLine {
    gap: String,
    /// "3 m/s slower", "as fast", "2 m/s faster".
    relative: String,
    /// The room in the adjacent lanes, a sentence each (`room_line`).
    lanes: Vec<String>,
}

/// Whole numbers where a decimal is not worth its tokens (a digit is a token).
pub(super) fn f0(v: f64) -> String {
    fixed(v, 0)
}

pub(super) fn ped_line(dx: f64, dy: f64, toward: f64, ttc: f64, phase: Phase) -> PedLine {
    let v = f1(toward.abs());
    let doing = match phase {
        Phase::Along => "walking along the sidewalk".to_string(),
        Phase::Waiting => "waiting to cross".to_string(),
        Phase::Crossing => format!("crossing at {v} m/s"),
        Phase::Stopped => "standing in the road".to_string(),
        Phase::Back => format!("walking back at {v} m/s"),
        Phase::Leaving => format!("leaving my path at {v} m/s"),
    };
    PedLine {
        dx: f0(dx.abs()),
        ahead: dx >= 0.0,
        dy: f0(dy.abs()),
        side: if dy >= 0.0 { "left" } else { "right" },
        phase: phase.name(),
        doing,
        v,
        ttc: if ttc < TTC_CAP { f1(ttc) } else { String::new() },
    }
}

/// The room in an adjacent lane as the compact scene says it: "Left lane clear", "Left
/// lane: a car beside me", "Right lane: a car 12 m behind, a car 30 m ahead".
pub(super) fn room_line(side: &str, r: &key::LaneGap) -> String {
    let car = |gap: f64, where_: &str| (gap < key::LANE_GAP_CAP).then(|| format!("a car {} m {where_}", f0(gap)));
    if r.ahead <= 0.0 && r.behind <= 0.0 {
        format!("{side} lane: a car beside me")
    } else {
        match (car(r.behind, "behind"), car(r.ahead, "ahead")) {
            (None, None) => format!("{side} lane clear"),
            (b, a) => format!("{side} lane: {}", b.into_iter().chain(a).collect::<Vec<_>>().join(", ")),
        }
    }
}

pub(super) fn lead_line(l: &Lead) -> LeadLine {
    let d = f0(l.closing.abs());
    let relative = if d == "0" {
        "as fast".to_string()
    } else if l.closing > 0.0 {
        format!("{d} m/s slower")
    } else {
        format!("{d} m/s faster")
    };
    LeadLine { gap: f0(l.gap.max(0.0)), relative, lanes: vec![room_line("Left", &l.left), room_line("Right", &l.right)] }
}

/// The compact scene's context.
pub(super) fn compact_ctx(
    peds: Vec<PedLine>,
    more: u32,
    parked: Vec<RowLine>,
    lead: Option<LeadLine>,
    speed: f64,
    limit: f64,
) -> minijinja::Value {
    let clear = peds.is_empty() && parked.is_empty() && lead.is_none() && more == 0;
    minijinja::context! { peds => peds, more => more, parked => parked, lead => lead, clear => clear, speed => f0(speed), limit => f1(limit) }
}

/// The compact scene of a memory key (an example's, or a default example's speed alone).
pub(super) fn key_ctx(features: Option<&Features>, speed: f64, limit: f64) -> minijinja::Value {
    let Some(f) = features else { return compact_ctx(vec![], 0, vec![], None, speed, limit) };
    let first = f.phase.map(|ph| ped_line(f.dx, f.dy, f.v_ped, f.ttc, ph));
    let second = f.second.map(|p| ped_line(p.dx, p.dy, p.v_ped, TTC_CAP, p.phase));
    let peds = first.into_iter().chain(second).collect();
    let parked = f
        .occluder
        .map(|o| RowLine { count: 1, side: "", from: f0(o.ahead.max(0.0)), alongside: o.ahead < 0.0, to: String::new(), gap: f0(o.gap) })
        .into_iter()
        .collect();
    compact_ctx(peds, f.others, parked, f.lead.as_ref().map(lead_line), f.v_ego, limit)
}

/// Consecutive vehicles of a row on one side stand less than this apart, m.
const ROW_GAP: f64 = 10.0;

/// The compact scene of an observation: every pedestrian ahead (the critical one first),
/// the rows of sight-blocking vehicles not yet passed, the lead vehicle in the lane.
pub fn scene_objects_ctx(obs: &Observation) -> minijinja::Value {
    let ego = &obs.ego;
    let mut order: Vec<usize> = (0..obs.pedestrians.len()).filter(|&i| measure::ahead(&obs.pedestrians[i], ego)).collect();
    order.sort_by(|&a, &b| {
        (Some(b) == obs.critical).cmp(&(Some(a) == obs.critical)).then(obs.pedestrians[a].dx.total_cmp(&obs.pedestrians[b].dx))
    });
    let peds = order
        .into_iter()
        .map(|i| {
            let p = &obs.pedestrians[i];
            ped_line(p.dx, p.dy, key::toward_path(p), p.ttc.unwrap_or(TTC_CAP).min(TTC_CAP), Phase::of(p, ego))
        })
        .collect();
    let mut rows: Vec<(bool, Vec<&ParkedView>)> = Vec::new();
    for left in [false, true] {
        let mut side: Vec<&ParkedView> = obs.parked.iter().filter(|v| (v.dy >= 0.0) == left && measure::blocks_sight(ego, v)).collect();
        side.sort_by(|a, b| a.dx.total_cmp(&b.dx));
        for v in side {
            match rows.last_mut() {
                Some((l, row)) if *l == left && v.dx - row.iter().map(|r| r.dx + r.length).fold(f64::MIN, f64::max) < ROW_GAP => {
                    row.push(v)
                }
                _ => rows.push((left, vec![v])),
            }
        }
    }
    // Nearest row first (a stable sort: of two rows as near, the right one first).
    rows.sort_by(|a, b| a.1[0].dx.max(0.0).total_cmp(&b.1[0].dx.max(0.0)));
    let parked = rows
        .into_iter()
        .map(|(left, row)| {
            let from = row[0].dx;
            let to = row.iter().map(|r| r.dx + r.length).fold(f64::MIN, f64::max);
            let gap = row.iter().map(|r| measure::side_gap(ego, r)).fold(f64::MAX, f64::min);
            RowLine {
                count: row.len(),
                side: if left { "left" } else { "right" },
                from: f0(from.max(0.0)),
                alongside: from < 0.0,
                to: f0(to),
                gap: f0(gap),
            }
        })
        .collect();
    let lead = measure::lead(ego, &obs.vehicles, None).map(|(_, l)| lead_line(&l));
    compact_ctx(peds, 0, parked, lead, ego.speed, obs.speed_limit)
}

pub(super) fn observation_ctx(obs: &Observation, road_lanes: (i32, i32)) -> minijinja::Value {
    let lane_name = match obs.ego_lane {
        l if l == road_lanes.1 => "leftmost road lane",
        l if l == road_lanes.0 => "rightmost road lane",
        l if l > road_lanes.0 && l < road_lanes.1 => "middle road lane",
        _ => "off the road lanes",
    };
    let e = &obs.ego;
    let ego = EgoCtx { x: f1(e.x), y: f1(e.y), speed: f1(e.speed), heading_deg: f1(e.heading.to_degrees()), lane: obs.ego_lane, lane_name };
    let pedestrians: Vec<PedCtx> = obs
        .pedestrians
        .iter()
        .map(|p| {
            let toward = -p.dy.signum() * p.vy;
            let motion = if p.vy.abs() < 0.05 && p.crossing && p.vx.abs() > 0.3 {
                // In the road and going along it (a VRU ahead in the lane).
                let way = if p.vx > 0.0 { "going my way" } else { "coming toward me" };
                format!("in the road, {way} at {} m/s", f1(p.vx.abs()))
            } else if p.vy.abs() < 0.05 {
                if p.crossing {
                    "standing in the crossing".to_string()
                } else {
                    "standing".to_string()
                }
            } else if toward > 0.0 {
                format!("walking toward the ego's lane at {} m/s", f1(p.vy.abs()))
            } else {
                format!("walking away from the ego's lane at {} m/s", f1(p.vy.abs()))
            };
            PedCtx {
                id: &p.id,
                dx: f1(p.dx.abs()),
                dy: p.dy,
                dy_abs: f1(p.dy.abs()),
                motion,
                distance: f1(p.distance),
                ttc: match p.ttc {
                    Some(t) if t < TTC_CAP => format!("{} s", f1(t)),
                    _ => "none (paths do not meet)".into(),
                },
            }
        })
        .collect();
    let vehicles: Vec<VehCtx> =
        obs.vehicles.iter().map(|v| VehCtx { id: &v.id, lane: v.lane, dx: f1(v.dx.abs()), speed: f1(v.speed) }).collect();
    let parked: Vec<ParkedCtx> = obs
        .parked
        .iter()
        .map(|v| ParkedCtx {
            id: &v.id,
            position: if v.dx > 0.0 { format!("{} m ahead", f1(v.dx)) } else { "alongside".into() },
            side: if v.dy >= 0.0 { "left" } else { "right" },
            gap: f1((v.dy.abs() - (v.width + obs.ego.width) / 2.0).max(0.0)),
        })
        .collect();
    minijinja::context! {
        time => f1(obs.time),
        ego => ego,
        speed_limit => f1(obs.speed_limit),
        pedestrians => pedestrians,
        vehicles => vehicles,
        parked => parked,
    }
}
