//! The scene a memory key describes, rebuilt as a world, and what the expert does in it:
//! what `bank check` holds an entry's label against (all the expert can read of an entry
//! is what its key keeps).

/// What the expert does in the scene an entry's key describes: the ego in the middle lane
/// at the entry's speed, the key's pedestrians, sight-blocking vehicle and lead where the
/// key puts them (the others it only counts are left out, and a parked car on the side of
/// the pedestrian). What an entry keeps is all the expert can read of it.
pub fn expert_on(f: &crosswalk_base::observe::Features) -> crosswalk_base::action::Action {
    use crosswalk_base::observe::{Phase, TTC_CAP};
    use crosswalk_base::world::{Ego, Parked, Pedestrian, Road, Vehicle};
    let road = Road::reference();
    let heading = f.lead.map_or(0.0, |l| l.heading);
    let ego = Ego { x: 50.0, y: 0.0, heading, speed: f.v_ego, accel: 0.0, length: 4.5, width: 1.8 };
    let front = ego.x + ego.length / 2.0;
    let walker = |id: &str, phase: Phase, dx: f64, dy: f64, toward: f64| {
        let crossing = !matches!(phase, Phase::Along | Phase::Waiting);
        let vy = if dy.abs() < 1e-9 { toward } else { -dy.signum() * toward };
        let vx = if phase == Phase::Along { 1.2 } else { 0.0 };
        Pedestrian { id: id.into(), x: front + dx, y: ego.y + dy, vx, vy, radius: 0.25, crossing, from_y: None }
    };
    let mut pedestrians = Vec::new();
    if let Some(phase) = f.phase {
        pedestrians.push(walker("ped0", phase, f.dx, f.dy, f.v_ped));
    }
    if let Some(q) = f.second {
        pedestrians.push(walker("ped1", q.phase, q.dx, q.dy, q.v_ped));
    }
    let parked: Vec<Parked> = f
        .occluder
        .map(|o| {
            let side = if f.phase.is_some() && f.dy > 0.0 { 1.0 } else { -1.0 };
            Parked { id: "parked0".into(), x: front + o.ahead + 2.25, y: side * (o.gap + 1.8), length: 4.5, width: 1.8 }
        })
        .into_iter()
        .collect();
    let vehicle = |id: String, x: f64, y: f64, speed: f64| Vehicle { id, x, y, heading: 0.0, speed, lane: 2, length: 5.0, width: 1.8 };
    let reach = (ego.length + 5.0) / 2.0;
    let mut vehicles = Vec::new();
    if let Some(l) = f.lead {
        vehicles.push(vehicle("veh0".into(), ego.x + l.gap + reach, ego.y, (f.v_ego - l.closing).max(0.0)));
        // The room in the adjacent lanes, bounded by vehicles as fast as the ego (the key
        // holds their gaps, not their speeds).
        use crosswalk_base::observe::key::{LANE_GAP_CAP, LANE_WIDTH};
        for (side, r) in [(1.0, l.left), (-1.0, l.right)] {
            let y = ego.y + side * LANE_WIDTH;
            if r.ahead <= 0.0 && r.behind <= 0.0 {
                vehicles.push(vehicle(format!("beside{side}"), ego.x, y, f.v_ego));
                continue;
            }
            if r.ahead < LANE_GAP_CAP {
                vehicles.push(vehicle(format!("ahead{side}"), ego.x + r.ahead + reach, y, f.v_ego));
            }
            if r.behind < LANE_GAP_CAP {
                vehicles.push(vehicle(format!("behind{side}"), ego.x - r.behind - reach, y, f.v_ego));
            }
        }
    }
    let obs = crosswalk_base::observe::observe(&crosswalk_base::observe::ObserveInput {
        step: 0,
        time: 0.0,
        ego: &ego,
        ego_lane: 2,
        speed_limit: 13.89,
        perception_range: 60.0 + TTC_CAP,
        pedestrians: &pedestrians,
        vehicles: &vehicles,
        parked: &parked,
        carriageway: None,
    });
    crate::policy::Expert::default().choose(&obs, &road).0
}
