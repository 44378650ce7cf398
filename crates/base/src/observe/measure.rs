//! The scene's geometry the memory key is measured from: whether a pedestrian is still
//! ahead, what blocks the driver's sight, the lead in the ego's lane, the gaps in the lanes
//! beside, and the key of a whole scene (`key` holds what the numbers are).

use super::key::{
    toward_path, Features, LaneGap, Lead, Occluder, Phase, SecondPedestrian, LANE_GAP_CAP, LANE_WIDTH, LEAD_GAP, OCCLUDER_AHEAD,
    OCCLUDER_GAP, SAME_LANE,
};
use super::{ParkedView, PedestrianView, VehicleView, TTC_CAP};
use crate::world::Ego;

/// Whether a pedestrian is still ahead of the ego's rear.
pub fn ahead(p: &PedestrianView, ego: &Ego) -> bool {
    p.dx > -ego.length - 0.25
}

/// The gap between a parked vehicle's side and the ego's, m.
pub fn side_gap(ego: &Ego, v: &ParkedView) -> f64 {
    (v.dy.abs() - (v.width + ego.width) / 2.0).max(0.0)
}

/// A parked vehicle not yet passed, close enough ahead and to the ego's path to hide the
/// road behind it (the key's occluder, and the compact scene's parked rows).
pub fn blocks_sight(ego: &Ego, v: &ParkedView) -> bool {
    v.dx < OCCLUDER_AHEAD && v.dx + v.length > -ego.length && side_gap(ego, v) < OCCLUDER_GAP
}

/// The sight-blocking vehicle the key holds: the nearest not yet passed, within reach.
pub fn occluder(ego: &Ego, parked: &[ParkedView]) -> Option<Occluder> {
    parked
        .iter()
        .filter(|v| blocks_sight(ego, v))
        .map(|v| Occluder { ahead: v.dx, gap: side_gap(ego, v) })
        .min_by(|a, b| a.ahead.total_cmp(&b.ahead))
}

/// The vehicle ahead in the ego's lane, with its index in `vehicles`; `carriageway`, the
/// road's south and north edges where known, tells which adjacent lanes exist (`room`).
pub fn lead(ego: &Ego, vehicles: &[VehicleView], carriageway: Option<(f64, f64)>) -> Option<(usize, Lead)> {
    vehicles
        .iter()
        .enumerate()
        .filter(|(_, v)| v.dx > 0.0 && (v.y - ego.y).abs() < SAME_LANE)
        .map(|(i, v)| (i, Lead::new(v.dx - (ego.length + v.length) / 2.0, ego.speed - v.speed)))
        .filter(|(_, l)| l.gap < LEAD_GAP)
        .min_by(|a, b| a.1.gap.total_cmp(&b.1.gap))
        .map(|(i, l)| {
            let (left, right) = (room(ego, vehicles, 1.0, carriageway), room(ego, vehicles, -1.0, carriageway));
            (i, Lead { left, right, heading: ego.heading, ..l })
        })
}

/// The vehicles in the adjacent lane on `side` (1 left, -1 right of the ego's lateral
/// position).
pub fn beside<'v>(ego: &Ego, vehicles: &'v [VehicleView], side: f64) -> impl Iterator<Item = &'v VehicleView> + 'v {
    let y = ego.y + side * LANE_WIDTH;
    vehicles.iter().filter(move |v| (v.y - y).abs() < LANE_WIDTH / 2.0)
}

/// Bumper to bumper along the road, from the ego to a vehicle ahead or behind it, m; 0
/// while they overlap.
pub fn bumper_gap(ego: &Ego, v: &VehicleView) -> f64 {
    (v.dx.abs() - (ego.length + v.length) / 2.0).max(0.0)
}

/// The nearest vehicle (by `bumper_gap`) ahead of the ego and behind it in the adjacent
/// lane on `side` (1 left, -1 right): the two that bound its room.
pub fn nearest_beside<'v>(ego: &Ego, vehicles: &'v [VehicleView], side: f64) -> (Option<&'v VehicleView>, Option<&'v VehicleView>) {
    let nearest = |ahead: bool| {
        beside(ego, vehicles, side).filter(|v| (v.dx > 0.0) == ahead).min_by(|a, b| bumper_gap(ego, a).total_cmp(&bumper_gap(ego, b)))
    };
    (nearest(true), nearest(false))
}

/// The room in the adjacent lane on `side` (1 left, -1 right): none where the road has no
/// lane there, the adjacent lane's centre lying beyond the `carriageway`'s edges (south,
/// north; unknown: every lane exists).
pub fn room(ego: &Ego, vehicles: &[VehicleView], side: f64, carriageway: Option<(f64, f64)>) -> LaneGap {
    let centre = ego.y + side * LANE_WIDTH;
    if carriageway.is_some_and(|(south, north)| centre < south || centre > north) {
        return LaneGap { ahead: 0.0, behind: 0.0 };
    }
    let (ahead, behind) = nearest_beside(ego, vehicles, side);
    let gap = |v: Option<&VehicleView>| v.map_or(LANE_GAP_CAP, |v| bumper_gap(ego, v).min(LANE_GAP_CAP));
    let r = LaneGap { ahead: gap(ahead), behind: gap(behind) };
    if r.ahead == 0.0 || r.behind == 0.0 {
        LaneGap { ahead: 0.0, behind: 0.0 }
    } else {
        r
    }
}

/// The key of a step; None when nothing in it is present.
pub fn scene_key(
    ego: &Ego,
    pedestrians: &[PedestrianView],
    critical: Option<usize>,
    vehicles: &[VehicleView],
    parked: &[ParkedView],
    carriageway: Option<(f64, f64)>,
) -> Option<Features> {
    let mut f = Features::nothing(ego.speed);
    let ahead_count = pedestrians.iter().filter(|p| ahead(p, ego)).count() as u32;
    if let Some(c) = critical.filter(|&i| ahead(&pedestrians[i], ego)) {
        let p = &pedestrians[c];
        f.dx = p.dx;
        f.dy = p.dy;
        f.v_ped = toward_path(p);
        f.ttc = p.ttc.unwrap_or(TTC_CAP).min(TTC_CAP);
        f.phase = Some(Phase::of(p, ego));
        let rest: Vec<PedestrianView> =
            pedestrians.iter().enumerate().filter(|&(i, q)| i != c && ahead(q, ego)).map(|(_, q)| q.clone()).collect();
        f.second = super::critical(&rest, ego).map(|i| {
            let q = &rest[i];
            SecondPedestrian { dx: q.dx, dy: q.dy, v_ped: toward_path(q), phase: Phase::of(q, ego) }
        });
        f.others = ahead_count.saturating_sub(1 + f.second.is_some() as u32);
    } else {
        f.others = ahead_count;
    }
    f.occluder = occluder(ego, parked);
    f.lead = lead(ego, vehicles, carriageway).map(|(_, l)| l);
    f.present().then_some(f)
}
