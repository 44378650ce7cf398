//! The rule-based expert: yields by TTC and by a predicted lateral conflict with a margin,
//! and explains itself in a short reasoning text, as a model would, so its decisions can
//! teach memory banks.

use super::{DecisionInput, Pending, Policy, PolicyError, PolicyInfo, Proposal};
use crosswalk_base::action::Action;
use crosswalk_base::observe::{Observation, ParkedView, PedestrianView, VehicleView};
use crosswalk_base::world::Road;
use serde::{Deserialize, Serialize};

/// A pedestrian's radius as the kerb rule takes it, m.
const PED_RADIUS: f64 = 0.25;
/// The braking the kerb rule counts on, m/s², ...
const KERB_BRAKE: f64 = 3.0;
/// ... after this long to see a step out and act (a decision's horizon and the planner's
/// lag), s.
const KERB_REACT: f64 = 0.6;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Expert {
    /// Speed to hold when the road is clear, m/s.
    pub cruise_speed: f64,
    /// Extra lateral margin around the ego's corridor, m.
    pub lateral_margin: f64,
    /// Where to stop, in front of a pedestrian's crossing line, m.
    pub stop_gap: f64,
    /// Fastest a standing pedestrian may start walking, m/s.
    pub max_ped_speed: f64,
    /// Brake whenever the footprint TTC falls below this, s.
    pub ttc_brake: f64,
    /// Brake when stopping before a conflict needs more than this deceleration, m/s².
    pub brake_above: f64,
    /// Within `kerb_hold` of a pedestrian standing at the kerb ahead, hold this speed, m/s:
    /// slow enough to stop should it step out, and steady, so that it can judge the car.
    pub kerb_speed: f64,
    /// ... m (the line's distance from the front bumper, less the stop gap).
    pub kerb_hold: f64,
    /// Slow down toward `kerb_speed` with this deceleration, m/s².
    pub kerb_decel: f64,
    /// Beside parked vehicles that hide the kerb, drive no faster than this, m/s: a child
    /// stepping out from behind one must find the car able to stop.
    pub occluded_speed: f64,
    /// Slow down toward `occluded_speed` with this deceleration, m/s².
    pub occluded_decel: f64,
    /// Parked vehicles whose road-side edge is within this of the ego's side count, m.
    pub occluder_reach: f64,
    /// Gap to keep behind a vehicle ahead in the lane: this plus `time_headway` × its
    /// speed, m.
    pub follow_gap: f64,
    pub time_headway: f64,
    /// Braking assumed to close the difference to a slower vehicle ahead, m/s².
    pub follow_decel: f64,
    /// Overtake a vehicle ahead in the lane that is this much slower than the speed the
    /// expert would drive, m/s, once it is within `overtake_within` m (bumper to bumper).
    pub overtake_slower: f64,
    pub overtake_within: f64,
    /// The distance a lane change takes (the planner steers to the new lane's centre over
    /// about this much road), m: the time the gaps in the new lane must hold is this over
    /// the ego's speed.
    pub change_distance: f64,
    /// What one accelerate adds over a decision (a_max × horizon), m/s: it does not
    /// speed up past its target by more than the tolerance, so it holds a low target
    /// speed instead of see-sawing around it.
    pub speed_step: f64,
}

impl Default for Expert {
    fn default() -> Self {
        Expert {
            cruise_speed: 11.0,
            lateral_margin: 0.6,
            stop_gap: 2.0,
            max_ped_speed: 1.6,
            ttc_brake: 3.0,
            brake_above: 1.0,
            kerb_speed: 6.0,
            kerb_hold: 30.0,
            kerb_decel: 1.5,
            occluded_speed: 3.5,
            occluded_decel: 1.5,
            occluder_reach: 3.0,
            follow_gap: 3.0,
            time_headway: 1.2,
            follow_decel: 2.0,
            overtake_slower: 2.0,
            overtake_within: 35.0,
            change_distance: 25.0,
            speed_step: 1.5,
        }
    }
}

/// What `Expert::used` reports: indices into an observation's pedestrians, parked vehicles
/// and vehicles.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Used {
    pub pedestrians: Vec<usize>,
    pub parked: Vec<usize>,
    pub vehicles: Vec<usize>,
}

struct Conflict<'a> {
    ped: &'a PedestrianView,
    /// Deceleration needed to stop `stop_gap` before the pedestrian.
    needed: f64,
}

/// The crossing pedestrians ahead walking toward the ego's path (indices).
fn approaching(obs: &Observation) -> impl Iterator<Item = usize> + '_ {
    obs.pedestrians.iter().enumerate().filter(|(_, p)| p.crossing && p.dx > -0.25 && p.dx < 30.0 && p.dy * p.vy < 0.0).map(|(i, _)| i)
}

impl Expert {
    /// Earliest time for the ego to cover `d` metres, accelerating at most to cruise speed.
    fn arrival(&self, v: f64, d: f64) -> f64 {
        let d = d.max(0.0);
        let a = 3.0;
        let v_top = self.cruise_speed.max(v);
        let t_top = (v_top - v) / a;
        let d_top = v * t_top + 0.5 * a * t_top * t_top;
        if d <= d_top {
            (-v + (v * v + 2.0 * a * d).sqrt()) / a
        } else {
            t_top + (d - d_top) / v_top
        }
    }

    /// Whether pedestrian `p` can be in the ego's corridor while the ego passes its line.
    /// `kerbs` bound the carriageway: a pedestrian on it may stop or turn back at any
    /// moment, so it counts as able to walk either way at up to `max_ped_speed`.
    fn conflicts(&self, obs: &Observation, p: &PedestrianView, kerbs: (f64, f64)) -> bool {
        let ego = &obs.ego;
        let r = 0.25;
        if p.dx < -ego.length - r {
            return false; // already behind the ego
        }
        if !p.crossing && p.vy.abs() < 0.05 {
            return false; // waiting on the sidewalk
        }
        let half = ego.width / 2.0 + r + self.lateral_margin;
        let v = ego.speed;
        let t0 = (self.arrival(v, p.dx - r) - 0.3).max(0.0);
        let t1 = self.arrival(v, p.dx + ego.length + r) + 0.5;
        let on_carriageway = p.y > kerbs.0 && p.y < kerbs.1;
        let (lo, hi) = if on_carriageway {
            let reach = self.max_ped_speed.max(p.vy.abs()) * t1;
            (p.dy - reach, p.dy + reach)
        } else {
            let (a, b) = (p.dy + p.vy * t0, p.dy + p.vy * t1);
            let slack = 0.3 * t1;
            (a.min(b) - slack, a.max(b) + slack)
        };
        lo <= half && hi >= -half
    }

    fn assess<'a>(&self, obs: &'a Observation, kerbs: (f64, f64)) -> Option<Conflict<'a>> {
        let v = obs.ego.speed;
        obs.pedestrians
            .iter()
            .filter(|p| !self.goes_my_way(obs, p))
            .filter(|p| self.conflicts(obs, p, kerbs) || p.ttc.is_some_and(|t| t < self.ttc_brake))
            .map(|p| {
                let room = p.dx - 0.25 - self.stop_gap;
                let needed = if room <= 0.0 { f64::INFINITY } else { v * v / (2.0 * room) };
                Conflict { ped: p, needed }
            })
            .max_by(|a, b| a.needed.total_cmp(&b.needed))
    }

    /// A crossing pedestrian ahead walks toward the ego's path: not the moment to speed up
    /// (the prediction that it will pass first assumes the ego gets faster, and the
    /// pedestrian may be timed to exactly that).
    fn approaching(&self, obs: &Observation) -> bool {
        approaching(obs).next().is_some()
    }

    /// The speed to keep for pedestrians standing on a sidewalk ahead, with the nearest one:
    /// `kerb_speed` within `kerb_hold` of its line; but for one standing so near the ego's
    /// path that it could step into it before the ego stopped from that speed, the expert
    /// stops before its line and lets it cross (as at a zebra crossing beside its lane).
    fn kerb_cap<'a>(&self, obs: &'a Observation) -> Option<(f64, &'a PedestrianView)> {
        obs.pedestrians
            .iter()
            .filter(|p| !p.crossing && p.vy.abs() < 0.05 && p.dx > 0.0 && p.dx < 50.0)
            .map(|p| {
                let room = (p.dx - 0.25 - self.stop_gap).max(0.0);
                let gap = (p.dy.abs() - obs.ego.width / 2.0 - PED_RADIUS).max(0.0);
                let safe = 2.0 * KERB_BRAKE * (gap / self.max_ped_speed - KERB_REACT);
                // One that has crossed already (it came from the other kerb) does not step out again.
                let crossed = p.from_y.is_some_and(|y| (y - obs.ego.y).signum() != p.dy.signum());
                let still = p.vx.abs() < 0.05 && !crossed;
                let (hold, within) = if still && safe < self.kerb_speed { (0.0, 0.0) } else { (self.kerb_speed, self.kerb_hold) };
                ((hold * hold + 2.0 * self.kerb_decel * (room - within).max(0.0)).sqrt(), p)
            })
            .min_by(|a, b| a.0.total_cmp(&b.0))
    }

    /// The speed to keep for parked vehicles ahead that could hide a pedestrian, with the
    /// nearest such vehicle: `occluded_speed` beside them, reached at `occluded_decel`.
    fn occluder_cap<'a>(&self, obs: &'a Observation) -> Option<(f64, &'a ParkedView)> {
        let ego = &obs.ego;
        obs.parked
            .iter()
            .filter(|v| v.dx < 40.0 && v.dx + v.length > -ego.length && v.dy.abs() - v.width / 2.0 - ego.width / 2.0 < self.occluder_reach)
            .map(|v| {
                let cap = (self.occluded_speed.powi(2) + 2.0 * self.occluded_decel * v.dx.max(0.0)).sqrt();
                (cap, v)
            })
            .min_by(|a, b| a.0.total_cmp(&b.0))
    }

    /// A pedestrian or cyclist ahead in the ego's path going its way (along the lane, not
    /// across it): the expert follows it as it would a slow vehicle (`walker_cap`) rather
    /// than stop for it.
    fn goes_my_way(&self, obs: &Observation, p: &PedestrianView) -> bool {
        let half = obs.ego.width / 2.0 + 0.5 + self.lateral_margin;
        p.dx > 0.0 && p.vx > 0.3 && p.vy.abs() < 0.3 && p.dy.abs() < half
    }

    /// The speed that keeps a safe gap behind the nearest pedestrian or cyclist ahead going
    /// the ego's way (see `goes_my_way`), with it.
    fn walker_cap<'a>(&self, obs: &'a Observation) -> Option<(f64, &'a PedestrianView)> {
        obs.pedestrians
            .iter()
            .filter(|p| self.goes_my_way(obs, p))
            .map(|p| {
                let room = p.dx - 1.0 - self.follow_gap - self.time_headway * p.vx;
                ((p.vx * p.vx + 2.0 * self.follow_decel * room).max(0.0).sqrt(), p)
            })
            .min_by(|a, b| a.0.total_cmp(&b.0))
    }

    /// The speed that keeps a safe gap behind the nearest vehicle ahead in the ego's lane.
    fn follow_cap<'a>(&self, obs: &'a Observation) -> Option<(f64, &'a VehicleView)> {
        let ego = &obs.ego;
        obs.vehicles
            .iter()
            .filter(|v| v.dx > 0.0 && (v.y - ego.y).abs() < 2.0)
            .map(|v| {
                let gap = v.dx - (ego.length + v.length) / 2.0;
                let room = gap - self.follow_gap - self.time_headway * v.speed;
                ((v.speed * v.speed + 2.0 * self.follow_decel * room).max(0.0).sqrt(), v)
            })
            .min_by(|a, b| a.0.total_cmp(&b.0))
    }

    /// The slow vehicle ahead to overtake, when there is one: in the ego's lane, slower by
    /// `overtake_slower` than the speed the expert would drive (`target`), within
    /// `overtake_within`; and the ego in the middle of its lane, so that one change is under
    /// way at a time.
    fn slow_lead<'a>(&self, obs: &'a Observation, road: &Road, target: f64) -> Option<&'a VehicleView> {
        let ego = &obs.ego;
        let (_, slow) = self.follow_cap(obs)?;
        let gap = slow.dx - (ego.length + slow.length) / 2.0;
        let lane = road.nearest_road_lane(ego.y)?;
        let settled = (ego.y - lane.y_center).abs() <= 0.3 && ego.heading.abs() <= 0.03;
        (settled && slow.speed <= target - self.overtake_slower && gap <= self.overtake_within).then_some(slow)
    }

    /// A lane change past a slow vehicle ahead (`slow_lead`): to the adjacent road lane (the
    /// left one first) whose gaps ahead and behind hold while the change takes.
    fn overtake<'a>(&self, obs: &'a Observation, road: &Road, target: f64) -> Option<(Action, &'static str, &'a VehicleView)> {
        let ego = &obs.ego;
        let slow = self.slow_lead(obs, road, target)?;
        let lane = road.nearest_road_lane(ego.y)?;
        let (lo, hi) = road.road_lane_range();
        let t = self.change_distance / ego.speed.max(1.0);
        let holds = |l: &crosswalk_base::world::Lane| {
            obs.vehicles.iter().filter(|v| (v.y - l.y_center).abs() < l.width / 2.0).all(|v| {
                let bumper = v.dx.abs() - (ego.length + v.length) / 2.0;
                if v.dx > 0.0 {
                    bumper >= self.follow_gap + self.time_headway * ego.speed + (ego.speed - v.speed).max(0.0) * t
                } else {
                    bumper >= self.follow_gap + self.time_headway * v.speed + (v.speed - ego.speed).max(0.0) * t
                }
            })
        };
        [(Action::TurnLeft, lane.index + 1, "left"), (Action::TurnRight, lane.index - 1, "right")]
            .into_iter()
            .filter(|(_, i, _)| (lo..=hi).contains(i))
            .find(|(_, i, _)| road.lane(*i).is_some_and(holds))
            .map(|(a, _, side)| (a, side, slow))
    }

    /// The speed the expert would drive but for vehicles: its cruise, the limit, and the
    /// caps for pedestrians at the kerb and for sight-blocking vehicles (`kerb_cap`,
    /// `occluder_cap`).
    fn free_target(&self, obs: &Observation, kerb: Option<f64>, occluder: Option<f64>) -> f64 {
        [kerb, occluder].into_iter().flatten().fold(self.cruise_speed.min(obs.speed_limit), f64::min)
    }

    /// The objects the rules act on at this step (indices into the observation's lists):
    /// the pedestrian of the conflict it yields to, the crossing pedestrians walking into
    /// its path, the pedestrian at the kerb, the parked vehicle and the vehicle ahead that
    /// set its speed. The prompt must show each of them (tests/it/prompts.rs).
    pub fn used(&self, obs: &Observation, road: &Road) -> Used {
        let index_of = |p: &PedestrianView| obs.pedestrians.iter().position(|q| std::ptr::eq(q, p));
        let mut pedestrians: Vec<usize> = self.assess(obs, road.kerbs()).and_then(|c| index_of(c.ped)).into_iter().collect();
        pedestrians.extend(approaching(obs));
        pedestrians.extend(self.kerb_cap(obs).and_then(|(_, p)| index_of(p)));
        pedestrians.extend(self.walker_cap(obs).and_then(|(_, p)| index_of(p)));
        pedestrians.sort_unstable();
        pedestrians.dedup();
        let parked = self.occluder_cap(obs).and_then(|(_, v)| obs.parked.iter().position(|q| std::ptr::eq(q, v))).into_iter().collect();
        let mut vehicles: Vec<usize> =
            self.follow_cap(obs).and_then(|(_, v)| obs.vehicles.iter().position(|q| std::ptr::eq(q, v))).into_iter().collect();
        // Overtaking reads the room in the adjacent lanes: the vehicles that bound it.
        let free = self.free_target(obs, self.kerb_cap(obs).map(|c| c.0), self.occluder_cap(obs).map(|c| c.0));
        if self.slow_lead(obs, road, free).is_some() {
            use crosswalk_base::observe::key::LANE_GAP_CAP;
            use crosswalk_base::observe::measure::{bumper_gap, nearest_beside};
            for side in [1.0, -1.0] {
                let (ahead, behind) = nearest_beside(&obs.ego, &obs.vehicles, side);
                let bounding = [ahead, behind].into_iter().flatten().filter(|v| bumper_gap(&obs.ego, v) < LANE_GAP_CAP);
                vehicles.extend(bounding.filter_map(|v| obs.vehicles.iter().position(|q| std::ptr::eq(q, v))));
            }
        }
        vehicles.sort_unstable();
        vehicles.dedup();
        Used { pedestrians, parked, vehicles }
    }

    pub fn choose(&self, obs: &Observation, road: &Road) -> (Action, String) {
        match self.assess(obs, road.kerbs()) {
            Some(c) => self.yield_or_hold(obs, &c),
            None => self.cruise(obs, road),
        }
    }

    /// A pedestrian may be in the path: stay stopped, slow down and let it cross, keep the
    /// distance to a slower vehicle, or hold the speed while there is room to stop later.
    fn yield_or_hold(&self, obs: &Observation, c: &Conflict) -> (Action, String) {
        let v = obs.ego.speed;
        let p = c.ped;
        let side = if p.dy >= 0.0 { "left" } else { "right" };
        let motion = if p.vy.abs() < 0.05 {
            "standing in the road".to_string()
        } else if -p.dy.signum() * p.vy > 0.0 {
            "walking toward my lane".to_string()
        } else {
            "walking across".to_string()
        };
        let ttc = p.ttc.map(|t| format!(" (TTC {t:.1} s)")).unwrap_or_default();
        let urgent = p.ttc.is_some_and(|t| t < self.ttc_brake);
        let follow = self.follow_cap(obs).filter(|(c, _)| v > c + 0.3);
        if v < 0.05 {
            (
                Action::Decelerate,
                format!(
                    "I am stopped and {} is {:.1} m ahead, {:.1} m to my {side}, {motion}; it may still enter my path. I stay stopped.",
                    p.id,
                    p.dx.max(0.0),
                    p.dy.abs()
                ),
            )
        } else if urgent || c.needed >= self.brake_above {
            (Action::Decelerate, format!("{} is {:.1} m ahead, {:.1} m to my {side}, {motion}; it can be in my path when I get there{ttc}. I slow down and let it cross.", p.id, p.dx.max(0.0), p.dy.abs()))
        } else if let Some((_, veh)) = follow {
            (
                Action::Decelerate,
                format!("{} ahead in my lane is slower; I slow down to keep my distance while {} may cross.", veh.id, p.id),
            )
        } else {
            (
                Action::Idle,
                format!(
                    "{} is {:.1} m ahead and may cross my path, but there is room to stop later. I keep my speed and watch it.",
                    p.id,
                    p.dx.max(0.0)
                ),
            )
        }
    }

    /// No pedestrian can be in the path: keep the cruise, following a slower vehicle,
    /// slowing past a parked vehicle or a pedestrian at the kerb, or overtaking.
    fn cruise(&self, obs: &Observation, road: &Road) -> (Action, String) {
        let v = obs.ego.speed;
        let kerb = self.kerb_cap(obs);
        let occluder = self.occluder_cap(obs);
        let follow = self.follow_cap(obs);
        let walker = self.walker_cap(obs);
        let free = self.free_target(obs, kerb.map(|c| c.0), occluder.map(|c| c.0));
        let target = follow.map_or(free, |c| free.min(c.0));
        if let Some((cap, p)) = walker.filter(|(c, _)| *c < target) {
            let verb = if v > cap + 0.3 {
                (Action::Decelerate, "I slow down to keep a safe gap behind it")
            } else if v < cap - 0.5 && v + self.speed_step <= cap + 0.5 {
                (Action::Accelerate, "I close up to a safe gap behind it")
            } else {
                (Action::Idle, "I follow it at a safe gap")
            };
            return (verb.0, format!("{} is {:.1} m ahead in my path, going my way at {:.1} m/s; {}.", p.id, p.dx, p.vx, verb.1));
        }
        if let Some((action, side, slow)) = self.overtake(obs, road, free) {
            return (
                action,
                format!(
                    "{} ahead in my lane is slow ({:.1} m/s); the {side} lane is clear, so I change to it to pass.",
                    slow.id, slow.speed
                ),
            );
        }
        if v > target + 0.5 || follow.is_some_and(|(c, _)| v > c + 0.3) {
            let why = match (follow, occluder, kerb) {
                (Some((c, veh)), _, _) if c <= target + 1e-9 => {
                    format!("{} ahead in my lane is slower than me, {:.1} m away; I slow down to keep a safe gap.", veh.id, veh.dx)
                }
                (_, Some((c, pv)), _) if c <= target + 1e-9 => format!(
                    "{} is parked {:.1} m ahead and hides the kerb behind it; someone could step out, so I slow down.",
                    pv.id,
                    pv.dx.max(0.0)
                ),
                (_, _, Some((_, p))) => {
                    format!("{} stands at the kerb {:.1} m ahead and could step out; I slow down so that I can stop in time.", p.id, p.dx)
                }
                _ => "I am faster than is safe here; I slow down.".into(),
            };
            (Action::Decelerate, why)
        } else if v < target - 0.2
            && v + self.speed_step <= target + 0.5
            && follow.is_none_or(|(c, _)| v < c - 0.5)
            && !self.approaching(obs)
        {
            (Action::Accelerate, "No pedestrian can be in my path; I speed up toward my cruising speed.".into())
        } else if let Some((_, pv)) = occluder.filter(|(c, _)| *c <= target + 1e-9) {
            (Action::Idle, format!("{} is parked ahead and hides the kerb; I hold this low speed past it.", pv.id))
        } else if let Some((_, veh)) = follow.filter(|(c, _)| *c <= target + 1e-9) {
            (Action::Idle, format!("I follow {} at a safe distance.", veh.id))
        } else if let Some((_, p)) = kerb {
            (Action::Idle, format!("No pedestrian is crossing, but {} stands at the kerb {:.1} m ahead; I hold this speed.", p.id, p.dx))
        } else {
            (Action::Idle, "The road ahead is clear and I am at my cruising speed; I keep my lane and speed.".into())
        }
    }
}

impl Policy for Expert {
    fn info(&self) -> PolicyInfo {
        PolicyInfo {
            name: "expert".into(),
            backend: "rule".into(),
            model: None,
            parameters: serde_json::to_value(self).unwrap_or_default(),
        }
    }
    fn request(&mut self, input: &DecisionInput) -> Result<Pending, PolicyError> {
        let (action, reasoning) = self.choose(input.obs, input.road);
        Ok(Pending::Ready(Proposal::decided(action, &reasoning)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crosswalk_base::observe::snapshot;
    use crosswalk_base::world::{Ego, Pedestrian, Road};

    fn decide(ego_speed: f64, ped: Pedestrian) -> Action {
        let ego = Ego { x: 20.0, y: 0.0, heading: 0.0, speed: ego_speed, accel: 0.0, length: 4.5, width: 1.8 };
        let obs = snapshot(&ego, &[ped], &[]);
        Expert::default().choose(&obs, &Road::reference()).0
    }

    fn ped(x: f64, y: f64, vy: f64, crossing: bool) -> Pedestrian {
        Pedestrian { id: "ped0".into(), x, y, vx: 0.0, vy, radius: 0.25, crossing, from_y: None }
    }

    #[test]
    fn follows_a_pedestrian_going_its_way_in_its_path() {
        let walker = |x: f64, vx: f64| Pedestrian { vx, ..ped(x, 0.3, 0.0, true) };
        // Fast and closing: slow down; at its pace a few metres behind: follow, not stop.
        assert_eq!(decide(10.0, walker(45.0, 1.4)), Action::Decelerate);
        let (action, why) = {
            let ego = Ego { x: 20.0, y: 0.0, heading: 0.0, speed: 1.4, accel: 0.0, length: 4.5, width: 1.8 };
            Expert::default().choose(&snapshot(&ego, &[walker(33.0, 1.4)], &[]), &Road::reference())
        };
        assert_ne!(action, Action::Decelerate, "{why}");
        assert!(why.contains("going my way"), "{why}");
        // Standing in the road, it is yielded to as before.
        assert_eq!(decide(10.0, walker(45.0, 0.0)), Action::Decelerate);
    }

    #[test]
    fn yields_to_a_crossing_pedestrian() {
        assert_eq!(decide(10.0, ped(45.0, -5.0, 1.4, true)), Action::Decelerate);
        // Stopped before a pedestrian standing in the road: stay.
        assert_eq!(decide(0.0, ped(26.0, -2.0, 0.0, true)), Action::Decelerate);
    }

    #[test]
    fn slows_near_a_pedestrian_at_the_kerb() {
        // 10 m ahead of the bumper at 11 m/s: too fast to stop if it steps out.
        assert_eq!(decide(11.0, ped(22.25 + 10.0, -5.8, 0.0, false)), Action::Decelerate);
        // Within 30 m it holds the kerb speed, steady, and does not crawl further.
        assert_eq!(decide(6.0, ped(22.25 + 3.0, -5.8, 0.0, false)), Action::Idle);
        assert_eq!(decide(6.0, ped(22.25 + 25.0, -5.8, 0.0, false)), Action::Idle);
        // Further out it may go faster, down to the kerb speed at 1.5 m/s².
        assert_eq!(decide(6.0, ped(22.25 + 60.0, -5.8, 0.0, false)), Action::Accelerate);
    }

    #[test]
    fn stops_for_a_pedestrian_waiting_beside_its_lane_and_lets_it_cross() {
        // Waiting 2.3 m from the ego's centre (a sidewalk beside its lane): it could step in
        // before the ego stopped from the kerb speed, so the ego stops before its line.
        let (action, why) = {
            let ego = Ego { x: 20.0, y: 0.0, heading: 0.0, speed: 5.0, accel: 0.0, length: 4.5, width: 1.8 };
            Expert::default().choose(&snapshot(&ego, &[ped(22.25 + 8.0, -2.3, 0.0, false)], &[]), &Road::reference())
        };
        assert_eq!(action, Action::Decelerate, "{why}");
        assert!(why.contains("stands at the kerb"), "{why}");
        // Stopped there, it stays until the pedestrian has crossed.
        assert_ne!(decide(0.0, ped(22.25 + 2.5, -2.3, 0.0, false)), Action::Accelerate);
        // Across the road already (it came from the other kerb): no longer waited for.
        let crossed = Pedestrian { from_y: Some(2.3), ..ped(22.25 + 2.5, -2.3, 0.0, false) };
        assert_eq!(decide(0.0, crossed), Action::Accelerate);
        // A lane's width further away, the kerb speed holds as before.
        assert_eq!(decide(6.0, ped(22.25 + 3.0, -5.8, 0.0, false)), Action::Idle);
    }

    #[test]
    fn goes_when_clear() {
        // On the sidewalk, not crossing, far ahead.
        assert_eq!(decide(8.0, ped(70.0, -5.8, 0.0, false)), Action::Accelerate);
        // Walking away on the far sidewalk.
        assert_eq!(decide(8.0, ped(40.0, 5.3, 1.4, true)), Action::Accelerate);
        // Still on the carriageway, walking away: it may turn back, so no speeding up.
        assert_eq!(decide(8.0, ped(40.0, 3.5, 1.4, true)), Action::Decelerate);
        // Behind the ego.
        assert_eq!(decide(11.0, ped(5.0, 0.0, 1.4, true)), Action::Idle);
    }

    #[test]
    fn slows_beside_parked_cars_and_holds_the_low_speed() {
        let parked = [crosswalk_base::world::Parked { id: "parked0".into(), x: 30.0, y: -3.7, length: 4.5, width: 1.8 }];
        let at = |speed: f64| {
            let ego = Ego { x: 25.0, y: 0.0, heading: 0.0, speed, accel: 0.0, length: 4.5, width: 1.8 };
            let obs = crosswalk_base::observe::observe(&crosswalk_base::observe::ObserveInput {
                step: 0,
                time: 0.0,
                ego: &ego,
                ego_lane: 2,
                speed_limit: 13.89,
                perception_range: 60.0,
                pedestrians: &[],
                vehicles: &[],
                parked: &parked,
                carriageway: None,
            });
            Expert::default().choose(&obs, &Road::reference())
        };
        let (a, why) = at(8.0);
        assert_eq!(a, Action::Decelerate);
        assert!(why.contains("parked0") && why.contains("hides the kerb"), "{why}");
        // 3.5 m/s under a 4 m/s cap: one more accelerate would overshoot to 5, so it holds.
        assert_eq!(at(3.5).0, Action::Idle);
    }

    #[test]
    fn keeps_a_gap_behind_a_slower_vehicle() {
        let ego = Ego { x: 20.0, y: 0.0, heading: 0.0, speed: 8.0, accel: 0.0, length: 4.5, width: 1.8 };
        let slow = crosswalk_base::world::Vehicle {
            id: "veh0".into(),
            x: 32.0,
            y: 0.0,
            heading: 0.0,
            speed: 5.0,
            lane: 2,
            length: 5.0,
            width: 1.8,
        };
        // Cars beside the ego in both adjacent lanes: no way past, so it slows down.
        let beside = |id: &str, y: f64| crosswalk_base::world::Vehicle {
            id: id.into(),
            y,
            lane: if y > 0.0 { 3 } else { 1 },
            x: 21.0,
            speed: 8.0,
            ..slow.clone()
        };
        let obs = snapshot(&ego, &[], &[slow.clone(), beside("veh1", 3.2), beside("veh2", -3.2)]);
        let (a, why) = Expert::default().choose(&obs, &Road::reference());
        assert_eq!(a, Action::Decelerate, "{why}");
        assert!(why.contains("veh0"), "{why}");
        // The same vehicle in the next lane is no reason to slow down.
        let next = crosswalk_base::world::Vehicle { y: 3.2, lane: 3, ..slow };
        assert_eq!(Expert::default().choose(&snapshot(&ego, &[], &[next]), &Road::reference()).0, Action::Accelerate);
    }

    /// A car at (x, y) in the reference road's lane there.
    fn car(id: &str, x: f64, y: f64, speed: f64) -> crosswalk_base::world::Vehicle {
        let lane = Road::reference().nearest_road_lane(y).map_or(2, |l| l.index);
        crosswalk_base::world::Vehicle { id: id.into(), x, y, heading: 0.0, speed, lane, length: 5.0, width: 1.8 }
    }

    #[test]
    fn overtakes_a_slow_vehicle_where_the_next_lane_has_room_and_only_then() {
        let ego = Ego { x: 20.0, y: 0.0, heading: 0.0, speed: 6.0, accel: 0.0, length: 4.5, width: 1.8 };
        let v = car;
        let road = Road::reference();
        let choose = |vehicles: &[crosswalk_base::world::Vehicle]| Expert::default().choose(&snapshot(&ego, &[], vehicles), &road);
        let slow = v("veh0", 35.0, 0.0, 3.0);
        // Both lanes free: the left one first.
        let (a, why) = choose(std::slice::from_ref(&slow));
        assert_eq!(a, Action::TurnLeft, "{why}");
        assert!(why.contains("veh0") && why.contains("left"), "{why}");
        // A car beside on the left: the right lane.
        assert_eq!(choose(&[slow.clone(), v("veh1", 19.0, 3.2, 6.0)]).0, Action::TurnRight);
        // A faster car coming up behind on the left, too close for the change to take, and
        // a slower one ahead on the right, too close to drive up to: it stays and follows.
        let (a, why) = choose(&[slow.clone(), v("veh1", 5.0, 3.2, 9.0), v("veh2", 32.0, -3.2, 3.0)]);
        assert_eq!(a, Action::Decelerate, "{why}");
        // The same car behind, far enough: it goes.
        assert_eq!(choose(&[slow.clone(), v("veh1", -40.0, 3.2, 9.0), v("veh2", 32.0, -3.2, 3.0)]).0, Action::TurnLeft);
        // A vehicle ahead that is not much slower than the cruise is followed, not passed.
        assert_ne!(choose(&[v("veh0", 35.0, 0.0, 10.0)]).0, Action::TurnLeft);
        // Mid-change (off the lane's centre) it does not start another.
        let off = Ego { y: 1.2, heading: 0.05, ..ego };
        let o = snapshot(&off, &[], &[v("veh0", 35.0, 1.2, 3.0)]);
        assert!(!Expert::default().choose(&o, &road).0.is_turn());
    }

    #[test]
    fn the_vehicles_it_overtakes_by_are_the_ones_it_reports_using() {
        let ego = Ego { x: 20.0, y: 0.0, heading: 0.0, speed: 6.0, accel: 0.0, length: 4.5, width: 1.8 };
        let v = car;
        let vehicles = [v("veh0", 35.0, 0.0, 3.0), v("veh1", 50.0, 3.2, 7.0), v("veh2", 80.0, 3.2, 7.0), v("veh3", 5.0, -3.2, 7.0)];
        let obs = snapshot(&ego, &[], &vehicles);
        let used = Expert::default().used(&obs, &Road::reference());
        let ids: Vec<&str> = used.vehicles.iter().map(|&i| obs.vehicles[i].id.as_str()).collect();
        // The slow one, the nearest ahead on the left (not the one behind it) and the one
        // behind on the right.
        assert_eq!(ids, ["veh0", "veh1", "veh3"]);
    }
}
