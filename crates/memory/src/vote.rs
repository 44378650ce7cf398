//! The speed vote: how retrieved neighbours become one action. Each neighbour's action is
//! read as a bound on the speed wanted in its scene: accelerating at `u` says the speed
//! wanted there is at least `u + s/2`, slowing says at most `u − s/2`, holding says within
//! `s/2` of `u`, where `s` is what one action changes the target speed by (a_max ×
//! horizon). The wanted speed is where those bounds, weighted by nearness, are least
//! violated, taken as close to the ego's own speed as they allow; the action is the one
//! whose target lands nearest it. So an entry teaches every speed of its scene, not only
//! its own. `knn` decides with it, and `bank check` and `bank condense` judge entries by it.
//!
//! With a pedestrian ahead in both scenes, a neighbour's speed is carried over to the
//! query's distance from it at the same deceleration to stop short of it (`u·√(d'/d)`): a
//! speed right 25 m before a pedestrian is too fast 13 m before it. Behind a lead vehicle
//! in both (and no pedestrian), the closing speed carries over by the gap the same way.

use crosswalk_base::action::Action;
use crosswalk_base::observe::key::LaneGap;
use crosswalk_base::observe::Features;

/// The distance to the pedestrian ahead that speeds are carried over by (the conflict
/// key's first, `Features::approaches`), m (at least `MIN_GAP`); None without one.
pub fn conflict_gap(f: &Features) -> Option<f64> {
    f.approaches().0.filter(|w| w.dx > 0.0).map(|w| w.dx.max(MIN_GAP))
}

/// What a speed is carried over by: the pedestrian ahead, else the lead vehicle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Anchor {
    /// The distance to the pedestrian, m.
    Pedestrian(f64),
    /// The gap to the lead, m, and its speed, m/s.
    Lead { gap: f64, speed: f64 },
}

/// The anchor of a scene (`Anchor`).
pub fn anchor(f: &Features) -> Option<Anchor> {
    if let Some(g) = conflict_gap(f) {
        return Some(Anchor::Pedestrian(g));
    }
    f.lead.map(|l| Anchor::Lead { gap: l.gap.max(MIN_GAP), speed: (f.v_ego - l.closing).max(0.0) })
}

/// Closer than this, a speed carries over as if from this far, m.
pub const MIN_GAP: f64 = 1.0;

/// The room in the adjacent lanes, left and right, as the key holds it (free without a
/// lead).
pub fn lane_gaps(f: &Features) -> [LaneGap; 2] {
    f.lead.map_or([LaneGap::free(); 2], |l| [l.left, l.right])
}

/// The query of a vote: the ego's speed, what speeds carry over by, and the room beside.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Query {
    pub speed: f64,
    pub gap: Option<Anchor>,
    pub rooms: [LaneGap; 2],
    /// Behind a lead and not changing lanes (its heading within `STRAIGHT` of the road's).
    pub straight: bool,
    /// The ego's heading against the road, rad (positive: left; `heading`).
    pub heading: f64,
}

impl Query {
    pub fn of(f: &Features) -> Query {
        Query {
            speed: f.v_ego,
            gap: anchor(f),
            rooms: lane_gaps(f),
            straight: f.lead.is_some_and(|l| l.heading.abs() < STRAIGHT),
            heading: heading(f),
        }
    }

    /// A query with free adjacent lanes.
    pub fn new(speed: f64, gap: Option<Anchor>) -> Query {
        Query { speed, gap, rooms: [LaneGap::free(); 2], straight: false, heading: 0.0 }
    }
}

/// The ego's heading against the road as the key holds it: with a lead (0 without).
pub fn heading(f: &Features) -> f64 {
    f.lead.map_or(0.0, |l| l.heading)
}

/// A neighbour as the speed vote reads it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Voter {
    /// The ego's speed in the neighbour's scene, m/s.
    pub speed: f64,
    /// What its speed is carried over by (`anchor`).
    pub gap: Option<Anchor>,
    pub action: Action,
    /// Its distance from the query (weighted, normalised).
    pub distance: f64,
    /// The room beside in its scene, left and right (`rooms`).
    pub rooms: [LaneGap; 2],
    /// The ego's heading in its scene, rad (`heading`).
    pub heading: f64,
}

impl Voter {
    pub fn new(f: &Features, action: Action, distance: f64) -> Voter {
        Voter { speed: f.v_ego, gap: anchor(f), action, distance, rooms: lane_gaps(f), heading: heading(f) }
    }

    /// Its speed carried over to a scene anchored at `gap`: at the same deceleration to
    /// stop short of the pedestrian, or to close on the lead.
    fn speed_at(&self, gap: Option<Anchor>) -> f64 {
        match (self.gap, gap) {
            (Some(Anchor::Pedestrian(from)), Some(Anchor::Pedestrian(to))) => self.speed * (to / from).sqrt(),
            (Some(Anchor::Lead { gap: from, speed: lead }), Some(Anchor::Lead { gap: to, speed: lead_here })) => {
                lead_here + closing_at(self.speed - lead, from, to)
            }
            _ => self.speed,
        }
    }
}

/// A closing speed `c` on a lead `from` m ahead, carried over to a gap of `to` m at one
/// relative deceleration `b`: `c'·|c'| = c·|c| − 2b·(from − to)`. Closing in, `b` is the
/// one that ends the closing at the bumper (`c²/2·from`), so `c' = c·√(to/from)`; holding
/// the lead's speed or falling back, it is `LEAD_DECEL`. So a gap held at the lead's speed
/// teaches that a shorter one is opened and a longer one closed.
pub fn closing_at(c: f64, from: f64, to: f64) -> f64 {
    let b = if c > 0.0 { (c * c / (2.0 * from)).max(LEAD_DECEL) } else { LEAD_DECEL };
    let s = c * c.abs() - 2.0 * b * (from - to);
    s.signum() * s.abs().sqrt()
}

/// The least relative deceleration a closing speed carries over at (`closing_at`), m/s².
pub const LEAD_DECEL: f64 = 0.5;

/// Nearness weight of a neighbour at weighted distance `d`: an exact match counts ten
/// times one at distance 1.
fn weight(d: f64) -> f64 {
    1.0 / (d.max(0.0) + 0.1)
}

/// The range of wanted speeds the voters' bounds violate least, `(lo, hi)` (either end may
/// be unbounded), and how much of the total weight agrees with it. None without a voter
/// that speaks of speed.
pub fn wanted_range(voters: &[Voter], gap: Option<Anchor>, step: f64) -> Option<(f64, f64)> {
    let half = step / 2.0;
    let speedy: Vec<(f64, Action, f64)> = voters
        .iter()
        .filter(|v| matches!(v.action, Action::Idle | Action::Accelerate | Action::Decelerate))
        .map(|v| (v.speed_at(gap), v.action, weight(v.distance)))
        .collect();
    if speedy.is_empty() {
        return None;
    }
    let cost = |w: f64| -> f64 {
        speedy
            .iter()
            .map(|&(u, a, c)| {
                c * match a {
                    Action::Accelerate => ((u + half) - w).max(0.0),
                    Action::Decelerate => (w - (u - half)).max(0.0),
                    _ => ((w - u).abs() - half).max(0.0),
                }
            })
            .sum()
    };
    let mut points: Vec<f64> = speedy
        .iter()
        .flat_map(|&(u, a, _)| match a {
            Action::Accelerate => vec![u + half],
            Action::Decelerate => vec![u - half],
            _ => vec![u - half, u + half],
        })
        .collect();
    points.sort_by(f64::total_cmp);
    let costs: Vec<f64> = points.iter().map(|&w| cost(w)).collect();
    let best = costs.iter().copied().fold(f64::INFINITY, f64::min);
    let tol = 1e-9 * (1.0 + best);
    let at_best: Vec<f64> = points.iter().zip(&costs).filter(|(_, &c)| c <= best + tol).map(|(&w, _)| w).collect();
    let (mut lo, mut hi) = (at_best[0], at_best[at_best.len() - 1]);
    // Beyond the outermost bound the cost stays flat when nothing bounds that side.
    if !speedy.iter().any(|&(_, a, _)| a != Action::Decelerate) {
        lo = f64::NEG_INFINITY;
    }
    if !speedy.iter().any(|&(_, a, _)| a != Action::Accelerate) {
        hi = f64::INFINITY;
    }
    Some((lo, hi))
}

/// The lane a vote keeps or changes to: the nearest neighbour's turn, when that neighbour
/// lies within `LANE_NEAR` of the query; else a turn whose voters outweigh all the others.
/// Speeds combine across neighbours (each one bounds the speed wanted); lanes do not: a
/// change is taken at one place, where the gaps open, so a bank holds few turns among many
/// entries that keep the lane just before it, and a weighted majority of five would never
/// change lanes. Far from every entry, the nearest is no better a guide than the rest, and a
/// lone turn does not win. None: keep the lane.
///
/// A turn is read as a bound, as a speed is: it says that the room it had in the lane it
/// turned to was enough, and nothing of less. A turning neighbour with more room there,
/// ahead or behind, than the query has does not vote. A neighbour that kept its lane behind
/// a lead is read the same way when the query drives `straight` behind one: it says that its
/// room beside was not enough, and nothing of more; one with less room, ahead or behind, on
/// a side than the query has there does not vote on the lane. (Read so mid-change too, far
/// turns back became the nearest, and `knn` weaved.)
pub fn lane_vote(voters: &[Voter], q: &Query) -> Option<Action> {
    let voters: Vec<&Voter> =
        voters.iter().filter(|v| turn_fits(v, q.rooms, q.heading) && (!q.straight || keep_fits(v, q.rooms))).collect();
    let nearest = voters.iter().min_by(|a, b| a.distance.total_cmp(&b.distance))?;
    if nearest.action.is_turn() && nearest.distance <= LANE_NEAR {
        return Some(nearest.action);
    }
    let total: f64 = voters.iter().map(|n| weight(n.distance)).sum();
    [Action::TurnLeft, Action::TurnRight]
        .into_iter()
        .find(|&turn| voters.iter().filter(|n| n.action == turn).map(|n| weight(n.distance)).sum::<f64>() > total / 2.0)
}

/// Whether a neighbour may vote on the lane at a query with room `here` and `heading`: it
/// keeps its lane, or it turned with no more room on that side than the query has, and
/// steering no less toward that side (within `STRAIGHT`): a turn begun along the road says
/// nothing of one that reverses a change under way the other way.
fn turn_fits(v: &Voter, here: [LaneGap; 2], heading: f64) -> bool {
    side(v.action).is_none_or(|s| {
        let toward = |h: f64| if s == 0 { h } else { -h };
        no_more_room(v.rooms[s], here[s]) && toward(heading) >= toward(v.heading) - STRAIGHT
    })
}

/// Whether a neighbour that kept its lane may vote on it at a straight query with room
/// `here`: it turned, or it had on each side at least the room the query has (behind no
/// lead, every lane beside is free).
fn keep_fits(v: &Voter, here: [LaneGap; 2]) -> bool {
    v.action.is_turn() || (0..2).all(|s| no_more_room(here[s], v.rooms[s]))
}

/// The side a turn changes to, as `rooms` indexes it (0 left, 1 right); None: not a turn.
pub fn side(action: Action) -> Option<usize> {
    match action {
        Action::TurnLeft => Some(0),
        Action::TurnRight => Some(1),
        _ => None,
    }
}

/// Whether room `a` is no more than `b`, ahead and behind, within `ROOM_SLACK`.
pub fn no_more_room(a: LaneGap, b: LaneGap) -> bool {
    a.ahead <= b.ahead + ROOM_SLACK && a.behind <= b.behind + ROOM_SLACK
}

/// Heading within this of the road's counts as driving straight, rad.
pub const STRAIGHT: f64 = 0.02;

/// LaneGap within this of a neighbour's counts as the same, m.
pub const ROOM_SLACK: f64 = 0.5;

/// Within this weighted distance the nearest neighbour's turn is taken (`lane_vote`): half
/// of what one number of weight 1 differing across its whole range puts between two scenes.
pub const LANE_NEAR: f64 = 0.5;

/// The speed vote at the query: the lane (`lane_vote`), else the action that reaches the
/// speed the neighbours want; and why.
pub fn speed_vote(voters: &[Voter], q: Query, step: f64) -> Option<(Action, String)> {
    let v = q.speed;
    if let Some(turn) = lane_vote(voters, &q) {
        let n = voters.iter().filter(|n| n.action == turn).count();
        return Some((turn, format!("{n} of {} neighbours {}, the nearest among them.", voters.len(), turn.name())));
    }
    let (lo, hi) = wanted_range(voters, q.gap, step)?;
    let wanted = v.clamp(lo, hi);
    let half = step / 2.0;
    let action = if wanted >= v + half - 1e-9 {
        Action::Accelerate
    } else if wanted <= v - half + 1e-9 {
        Action::Decelerate
    } else {
        Action::Idle
    };
    let why = format!(
        "My {} neighbours want {:.1} m/s here; I am at {v:.1} m/s, so I {}.",
        voters.len(),
        wanted,
        match action {
            Action::Accelerate => "speed up",
            Action::Decelerate => "slow down",
            _ => "hold my speed",
        }
    );
    Some((action, why))
}

/// What one neighbour's label says to do at the query: its speed bound alone, carried over
/// to the query's scene and read at the ego's speed (a turn stays a turn). The prompt's
/// examples can be shown this way (`example_speed = "query"`): "accelerate" said at
/// 5 m/s says nothing of 14 m/s, its bound does.
pub fn label_at_query(f: &Features, action: Action, here: &Features, step: f64) -> Action {
    match action {
        Action::TurnLeft | Action::TurnRight => action,
        _ => speed_vote(&[Voter::new(f, action, 0.0)], Query::of(here), step).map_or(action, |(a, _)| a),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crosswalk_base::observe::key::Lead;
    use Action::*;

    fn n(speed: f64, action: Action, distance: f64) -> Voter {
        Voter { speed, gap: None, action, distance, rooms: [LaneGap::free(); 2], heading: 0.0 }
    }

    /// A neighbour at `speed` `gap` m behind a lead at `lead` m/s, 0.2 away.
    fn behind_lead(speed: f64, gap: f64, lead: f64, action: Action) -> Voter {
        Voter { gap: Some(Anchor::Lead { gap, speed: lead }), ..n(speed, action, 0.2) }
    }

    /// The lane vote at a query with room `rooms`, `straight` or not, along the road.
    fn lanes(voters: &[Voter], rooms: [LaneGap; 2], straight: bool) -> Option<Action> {
        lane_vote(voters, &Query { rooms, straight, ..Query::new(3.0, None) })
    }

    fn act(voters: &[Voter], v: f64) -> Action {
        speed_vote(voters, Query::new(v, None), 1.5).unwrap().0
    }

    #[test]
    fn one_entry_teaches_every_speed_of_its_scene() {
        // Slowing at 8 m/s: slow down at 8 and above, and nothing says to brake below.
        let slow = [n(8.0, Decelerate, 0.1)];
        assert_eq!(act(&slow, 8.0), Decelerate);
        assert_eq!(act(&slow, 12.0), Decelerate);
        assert_eq!(act(&slow, 5.0), Idle);
        // Speeding up at 6: speed up at 6 and below; nothing says so above.
        let fast = [n(6.0, Accelerate, 0.1)];
        assert_eq!(act(&fast, 6.0), Accelerate);
        assert_eq!(act(&fast, 2.0), Accelerate);
        assert_eq!(act(&fast, 9.0), Idle);
        // Holding 11: hold near it, reach it from either side.
        let cruise = [n(11.0, Idle, 0.1)];
        assert_eq!(act(&cruise, 11.0), Idle);
        assert_eq!(act(&cruise, 13.9), Decelerate);
        assert_eq!(act(&cruise, 8.0), Accelerate);
    }

    #[test]
    fn the_nearer_neighbours_outweigh_the_far() {
        // Two far ones held 11, one near one slowed at 7: at 9 the near one wins.
        let mixed = [n(7.0, Decelerate, 0.05), n(11.0, Idle, 1.5), n(11.0, Idle, 1.6)];
        assert_eq!(act(&mixed, 9.0), Decelerate);
        // Bounds that agree: the speed lies between them and is held there.
        let (lo, hi) = wanted_range(&[n(4.0, Accelerate, 0.2), n(9.0, Decelerate, 0.2)], None, 1.5).unwrap();
        assert_eq!((lo, hi), (4.75, 8.25));
        assert_eq!(act(&[n(4.0, Accelerate, 0.2), n(9.0, Decelerate, 0.2)], 6.0), Idle);
    }

    #[test]
    fn a_turn_is_the_nearest_neighbour_s_or_the_weight_s_and_nothing_retrieved_is_no_vote() {
        assert_eq!(act(&[n(8.0, TurnLeft, 0.1), n(8.0, Idle, 0.9)], 8.0), TurnLeft);
        assert_eq!(act(&[n(8.0, TurnLeft, 0.9), n(8.0, Idle, 0.1)], 8.0), Idle);
        // The nearest turned, and it is near: change lanes though the four that kept the lane
        // outweigh it.
        let boundary = [n(3.5, Idle, 0.3), n(3.5, TurnRight, 0.05), n(3.5, Idle, 0.2), n(3.5, Decelerate, 0.25), n(3.5, Idle, 0.3)];
        assert_eq!(act(&boundary, 3.5), TurnRight);
        // Far from every entry, a lone nearest turn does not win.
        let far = [n(8.0, TurnLeft, 0.76), n(8.0, Idle, 0.81), n(8.0, Accelerate, 0.85), n(8.0, Decelerate, 0.86), n(8.0, Idle, 0.87)];
        assert_eq!(lanes(&far, [LaneGap::free(); 2], false), None);
        // Two turns that together outweigh the nearest, which kept the lane.
        assert_eq!(act(&[n(8.0, Idle, 0.1), n(8.0, TurnLeft, 0.12), n(8.0, TurnLeft, 0.12)], 8.0), TurnLeft);
        assert_eq!(lanes(&[n(8.0, Idle, 0.1), n(8.0, TurnLeft, 0.12)], [LaneGap::free(); 2], false), None);
        assert_eq!(speed_vote(&[], Query::new(8.0, None), 1.5), None);
    }

    #[test]
    fn a_turn_says_its_room_is_enough_and_nothing_of_less() {
        let room = |ahead, behind| LaneGap { ahead, behind };
        // Turned left with a car 15 m ahead in the left lane; the right lane was blocked.
        let turned = Voter { rooms: [room(15.0, 40.0), room(0.0, 0.0)], ..n(8.0, TurnLeft, 0.1) };
        let voters = [turned, n(8.0, Decelerate, 0.2)];
        let free = [LaneGap::free(); 2];
        // More room on the left, or the same: turn. The right lane's room does not matter.
        assert_eq!(lanes(&voters, free, false), Some(TurnLeft));
        assert_eq!(lanes(&voters, [room(15.2, 40.0), room(0.0, 0.0)], false), Some(TurnLeft));
        // A car 2 m ahead in the left lane, or one 5 m behind there: keep the lane, and the
        // speed vote decides.
        assert_eq!(lanes(&voters, [room(2.0, 40.0), LaneGap::free()], false), None);
        assert_eq!(lanes(&voters, [room(40.0, 5.0), LaneGap::free()], false), None);
        let q = Query { rooms: [room(2.0, 40.0), LaneGap::free()], ..Query::new(8.0, None) };
        assert_eq!(speed_vote(&voters, q, 1.5).unwrap().0, Decelerate);
    }

    #[test]
    fn a_kept_lane_says_its_room_was_too_little_and_nothing_of_more_while_driving_straight() {
        let room = |ahead, behind| LaneGap { ahead, behind };
        // Kept its lane behind a lead with a car 5 m ahead in the left lane; further off, a
        // neighbour turned left with 20 m there.
        let kept = Voter { rooms: [room(5.0, 40.0), room(0.0, 0.0)], ..n(3.0, Idle, 0.1) };
        let turned = Voter { rooms: [room(20.0, 40.0), room(0.0, 0.0)], ..n(3.0, TurnLeft, 0.3) };
        let voters = [kept, turned];
        let open = [room(25.0, 40.0), room(0.0, 0.0)];
        // Driving straight with 25 m on the left: the keeper had less, so only the turn votes.
        assert_eq!(lanes(&voters, open, true), Some(TurnLeft));
        // Mid-change, or with no more room than the keeper had: the keeper votes, and the lane
        // is kept.
        assert_eq!(lanes(&voters, open, false), None);
        assert_eq!(lanes(&voters, [room(5.0, 40.0), room(0.0, 0.0)], true), None);
        // A query reads straight only behind a lead with its heading along the road.
        let behind = |heading| Features {
            lead: Some(Lead { heading, left: open[0], right: open[1], ..Lead::new(8.0, 0.5) }),
            ..Features::nothing(3.0)
        };
        assert!(Query::of(&behind(0.0)).straight);
        assert!(!Query::of(&behind(0.1)).straight);
        assert!(!Query::of(&Features::nothing(3.0)).straight);
        assert_eq!(speed_vote(&voters, Query::of(&behind(0.0)), 1.5).unwrap().0, TurnLeft);
    }

    #[test]
    fn a_turn_begun_along_the_road_says_nothing_of_reversing_a_change() {
        let room = |ahead, behind| LaneGap { ahead, behind };
        // Turned right from the leftmost lane, along the road, with 7.4 m free there.
        let turned = Voter { rooms: [room(0.0, 0.0), room(7.4, 40.0)], ..n(3.5, TurnRight, 0.2) };
        let keeper = n(3.5, Idle, 0.3);
        let here = [room(0.0, 0.0), room(7.0, 40.0)];
        let at = |heading: f64| lane_vote(&[turned, keeper], &Query { rooms: here, heading, ..Query::new(3.5, None) });
        // Along the road, or already steering right: the turn votes.
        assert_eq!(at(0.0), Some(TurnRight));
        assert_eq!(at(-0.1), Some(TurnRight));
        // Halfway through a change to the left: it does not, and the change goes on.
        assert_eq!(at(0.12), None);
        // A neighbour that turned back mid-change does speak of it.
        let back = Voter { heading: 0.12, ..turned };
        assert_eq!(lane_vote(&[back, keeper], &Query { rooms: here, heading: 0.12, ..Query::new(3.5, None) }), Some(TurnRight));
    }

    #[test]
    fn a_speed_carries_over_to_a_nearer_pedestrian_at_the_same_deceleration() {
        // Holding 6.5 m/s 24 m before a stopped pedestrian: 13.5 m before it, that is
        // 6.5·√(13.5/24) ≈ 4.9 m/s, so at 6.5 slow down, at 4.9 hold.
        let held = [Voter { speed: 6.5, gap: Some(Anchor::Pedestrian(24.0)), ..n(6.5, Idle, 0.2) }];
        let at = |v| speed_vote(&held, Query::new(v, Some(Anchor::Pedestrian(13.5))), 1.5).unwrap().0;
        assert_eq!(at(6.5), Decelerate);
        assert_eq!(at(4.9), Idle);
        // Behind a lead the closing speed carries over by the gap: closing at 4 m/s 30 m
        // behind a lead at 5 m/s, and braking at 1 m/s² to end it at the bumper, is closing
        // at 2 m/s 7.5 m behind it.
        let follow = [behind_lead(9.0, 30.0, 5.0, Idle)];
        let behind = |v| speed_vote(&follow, Query::new(v, Some(Anchor::Lead { gap: 7.5, speed: 5.0 })), 1.5).unwrap().0;
        let fast = [behind_lead(13.0, 32.0, 5.0, Idle)];
        assert!((closing_at(8.0, 32.0, 8.0) - 4.0).abs() < 1e-9);
        let fast_behind = |v| speed_vote(&fast, Query::new(v, Some(Anchor::Lead { gap: 8.0, speed: 5.0 })), 1.5).unwrap().0;
        assert_eq!(fast_behind(11.0), Decelerate);
        assert_eq!(fast_behind(9.0), Idle);
        // Closing at 4 m/s 30 m behind takes braking at less than LEAD_DECEL to end at the
        // bumper: carried over at LEAD_DECEL, 7.5 m behind it the gap is opened.
        assert!(closing_at(4.0, 30.0, 7.5) < 0.0);
        assert_eq!(behind(9.0), Decelerate);
        assert_eq!(behind(5.0), Decelerate);
        assert_eq!(behind(3.0), Idle);
        // Without a pedestrian in the query, the speed carries over as it is.
        assert_eq!(speed_vote(&held, Query::new(6.5, None), 1.5).unwrap().0, Idle);
    }

    #[test]
    fn a_gap_held_at_the_lead_s_speed_teaches_to_open_a_shorter_one_and_close_a_longer_one() {
        // Holding a 3 m/s lead's speed 9 m behind it.
        let held = [Voter { distance: 0.1, ..behind_lead(3.0, 9.0, 3.0, Idle) }];
        let at = |gap, v| speed_vote(&held, Query::new(v, Some(Anchor::Lead { gap, speed: 3.0 })), 1.5).unwrap().0;
        // At the same gap: hold the lead's speed.
        assert_eq!(at(9.0, 3.0), Idle);
        // 1 m behind it, at its speed or a little faster: fall back (the creep into the
        // bumper that carrying the closing speed by the gap alone allowed).
        assert_eq!(at(1.0, 3.0), Decelerate);
        assert_eq!(at(1.0, 3.6), Decelerate);
        // 25 m behind it: close in.
        assert_eq!(at(25.0, 3.0), Accelerate);
        // The carry-over is continuous through a closing speed of 0, and odd in it.
        assert!((closing_at(1e-6, 9.0, 1.0) - closing_at(0.0, 9.0, 1.0)).abs() < 1e-3);
        assert!((closing_at(0.0, 9.0, 1.0) + 8f64.sqrt()).abs() < 1e-9);
        assert!((closing_at(0.0, 9.0, 17.0) - 8f64.sqrt()).abs() < 1e-9);
    }

    #[test]
    fn a_lesson_is_the_bound_read_at_the_ego_s_speed() {
        let ahead = Features::pedestrian(20.0, -3.0, 5.0, 1.4, 3.0);
        // Speeding up at 5 m/s 20 m before a crossing pedestrian bounds the speed from
        // below only: at 14 m/s it asks for no more speed, so hold.
        assert_eq!(label_at_query(&ahead, Accelerate, &ahead, 1.5), Accelerate);
        assert_eq!(label_at_query(&ahead, Accelerate, &ahead.at_speed(14.0), 1.5), Idle);
        // Holding 5 m/s there: at 14 slow down, at 2 speed up.
        assert_eq!(label_at_query(&ahead, Idle, &ahead.at_speed(14.0), 1.5), Decelerate);
        assert_eq!(label_at_query(&ahead, Idle, &ahead.at_speed(2.0), 1.5), Accelerate);
        // Carried over: holding 5 m/s 20 m before it is too fast 5 m before it.
        let near = Features { dx: 5.0, ..ahead };
        assert_eq!(label_at_query(&ahead, Idle, &near, 1.5), Decelerate);
        assert_eq!(label_at_query(&ahead, TurnLeft, &near, 1.5), TurnLeft);
    }
}
