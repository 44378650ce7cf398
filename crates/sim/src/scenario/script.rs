//! Concrete episodes from a scenario and a seed, and the pedestrian scripts that run in
//! them. Pedestrians are moved by the program (SUMO's walking models do not jaywalk).
//!
//! A pedestrian's start may be timed to the ego's state at that moment (its lateral
//! position and the speed it has been holding), as Euro NCAP times its dummies; once it
//! walks, it follows its script and never reacts to the ego.
//!
//! Why the timing cannot be steered by the ego's own actions: it predicts the ego's
//! arrival from its speed trend over the last `SPEED_WINDOW` seconds (the mean speed, and
//! the mean acceleration from the window's first speed to its last), never from the
//! acceleration of the moment. The window is 3 s, six decisions: a whole number of
//! periods of every action cycle of up to three decisions, so a driver that see-saws
//! (accelerate, decelerate, ...) without looking shows no trend and arrives when its mean
//! speed says, whatever phase of its cycle the start falls on; one that speeds up steadily
//! shows it and is met too, and so is one that has sped up without a pause for the last
//! `RAMP_WINDOW` (a speed-up begun after slowing down, which the window's trend misses) or
//! held its speed for that long (after slowing down). The crossing starts as soon as any of
//! the three says the ego would arrive on time.
//! This is the live timing, for where an episode cannot be run twice (training, the
//! curation screen). Batches, runs and the gate time each crossing exactly instead
//! (`Timing::Scheduled`, worked out in `episode`): to the trajectory the ego drives while
//! the pedestrian waits at the kerb, found by running the episode once that way. A driver
//! that does not react to the pedestrian drives that very trajectory, whatever its actions,
//! and so meets it; only one that reacts to it can do otherwise.
//!
//! The driver that brakes after the start (the one that yields)
//! is the one that looked. Two earlier versions were gamed: extrapolating the acceleration
//! of the moment started a crossing early at every accelerate step, so a see-sawing blind
//! driver arrived after it was over; the mean speed alone lagged a driver that slowed down
//! and then accelerated to the limit, which arrived before the pedestrian.

use super::{Budget, ParkedLane, ParkedSide, Pass, PedestrianSpec, Scenario, Segment, Side, StartAt, StartRule, Target};
use crosswalk_base::world::{Ego, Parked, Pedestrian, Road};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Where a walk segment of a plan ends.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PlanTarget {
    /// A fixed y, m.
    Y(f64),
    /// This far before the ego's y at the start (on the pedestrian's side), m.
    ShortOfEgo(f64),
    /// This far beyond the ego's y at the start, m.
    PastEgo(f64),
    /// Along the sidewalk, this far in x, m.
    Along(f64),
}

/// One segment of a pedestrian's plan, with every value drawn.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", from = "StepRecord")]
pub enum Step {
    Walk { to: PlanTarget, speed: f64 },
    Wait { duration: f64 },
}

/// A step as sessions hold it: sessions recorded before relative targets wrote `to_y`.
#[derive(Deserialize)]
#[serde(rename_all = "snake_case")]
enum StepRecord {
    Walk { to: Option<PlanTarget>, to_y: Option<f64>, speed: f64 },
    Wait { duration: f64 },
}

impl From<StepRecord> for Step {
    fn from(r: StepRecord) -> Step {
        match r {
            StepRecord::Walk { to, to_y, speed } => Step::Walk { to: to.unwrap_or(PlanTarget::Y(to_y.unwrap_or(0.0))), speed },
            StepRecord::Wait { duration } => Step::Wait { duration },
        }
    }
}

/// A step whose target is resolved to a y.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Route {
    Walk { to_y: f64, speed: f64 },
    Along { to_x: f64, speed: f64 },
    Wait { duration: f64 },
}

/// When the pedestrian starts, with every value drawn.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PlanStart {
    /// When the ego's time to arrival at the crossing line (current speed) falls below
    /// `tta` seconds.
    Trigger { tta: f64 },
    /// When the ego's front comes within `gap` metres of the pedestrian's line, whatever
    /// its speed (OpenSCENARIO's `RelativeDistanceCondition`).
    Within { gap: f64 },
    /// So as to reach the ego's y (or `lane_y`, a fixed lane's centre) + `offset` `delay`
    /// seconds after the ego's front would reach the line, holding its lane, speed and
    /// acceleration. Relative targets count from the same y.
    Impact {
        offset: f64,
        delay: f64,
        pass: Pass,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        lane_y: Option<f64>,
    },
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(from = "PlanRecord")]
pub struct PedestrianPlan {
    pub id: String,
    pub radius: f64,
    pub x: f64,
    pub start_y: f64,
    /// The carriageway (south and north kerb): relative targets stay on it.
    pub kerbs: (f64, f64),
    pub start: PlanStart,
    pub steps: Vec<Step>,
    /// False for a pedestrian who never crosses: it walks its script from the start and is
    /// never counted as crossing.
    pub crosses: bool,
    /// A scheduled start kept to within the step: the ego's arrival at the line taken
    /// between steps, and the walk begun mid-step (a test case read from OpenSCENARIO,
    /// which declares where on the ego's front the VRU is met). The catalogue's starts are
    /// on a step.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub exact: bool,
}

/// A plan as sessions hold it: sessions recorded before the impact timing wrote a bare
/// `trigger` and no kerbs (the reference road's).
#[derive(Deserialize)]
struct PlanRecord {
    id: String,
    radius: f64,
    x: f64,
    start_y: f64,
    kerbs: Option<(f64, f64)>,
    start: Option<PlanStart>,
    trigger: Option<f64>,
    steps: Vec<Step>,
    crosses: Option<bool>,
    #[serde(default)]
    exact: bool,
}

impl From<PlanRecord> for PedestrianPlan {
    fn from(r: PlanRecord) -> PedestrianPlan {
        PedestrianPlan {
            id: r.id,
            radius: r.radius,
            x: r.x,
            start_y: r.start_y,
            kerbs: r.kerbs.unwrap_or((-4.8, 4.8)),
            start: r.start.unwrap_or(PlanStart::Trigger { tta: r.trigger.unwrap_or(0.0) }),
            steps: r.steps,
            crosses: r.crosses.unwrap_or(true),
            exact: r.exact,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VehicleSpawn {
    pub id: String,
    pub lane: i32,
    pub depart_pos: f64,
    pub speed: f64,
}

/// A scenario with every random value drawn for one seed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScenarioInstance {
    pub scenario: String,
    pub seed: u64,
    pub ego_start_speed: Option<f64>,
    pub pedestrians: Vec<PedestrianPlan>,
    pub traffic: Vec<VehicleSpawn>,
    #[serde(default)]
    pub parked: Vec<Parked>,
    /// The scenario's time budget rule (sessions recorded before it have none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub budget: Option<Budget>,
    /// Where the ego starts, its size and braking, when the scenario says (a test case
    /// read from OpenSCENARIO) rather than the config.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ego: Option<EgoStart>,
    /// Where the episode finishes (the ego's rear past this x), when the scenario says.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub finish_x: Option<f64>,
    /// The whole carriageway (south and north kerb), when the ego's edge holds one
    /// direction of a two-way road.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub carriageway: Option<(f64, f64)>,
    /// The episode also finishes when the ego follows a pedestrian going its way in its
    /// path: within this gap behind it, m, no faster than it (a test with a VRU along the
    /// lane ends so).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub finish_behind: Option<f64>,
}

/// The ego's start as a scenario gives it: its footprint centre (it starts in the road lane
/// nearest to `y`), its size, and the braking its vehicle is capable of (m/s²; None: the
/// config's `a_max`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EgoStart {
    pub x: f64,
    pub y: f64,
    pub length: f64,
    pub width: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub brake: Option<f64>,
}

impl ScenarioInstance {
    /// The time the ego may take to drive `route` metres to the finish, s (see `Budget`).
    /// Each crossing counts on its own: a crossing is timed to the ego's trajectory after
    /// it has yielded to the crossings before it, so they come one after the other.
    pub fn time_budget(&self, route: f64, road: &Road) -> Option<f64> {
        let b = self.budget?;
        let (s, n) = road.kerbs();
        let yielding: f64 = self
            .pedestrians
            .iter()
            .filter(|p| p.crosses)
            .filter_map(|p| p.steps.iter().find_map(|st| if let Step::Walk { speed, .. } = st { Some(*speed) } else { None }))
            .map(|speed| (n - s) / speed)
            .sum();
        Some(b.margin * (route / b.speed + yielding))
    }
}

/// Where and when a scenario's crossings are anchored, drawn once an episode: the
/// crossing line `x` (m), the trigger time or impact delay `timing` (s), the impact offset.
#[derive(Debug, Clone, Copy)]
struct Anchor {
    x: f64,
    timing: f64,
    offset: f64,
}

impl Scenario {
    /// Draw one episode. Same seed ⇒ same episode; draws happen in file order.
    pub fn instantiate(&self, seed: u64, road: &Road) -> ScenarioInstance {
        if let Some(fixed) = &self.fixed {
            return ScenarioInstance { seed, ..(**fixed).clone() };
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let ego_start_speed = self.ego_start_speed.as_ref().map(|d| d.sample(&mut rng));
        let x = self.crossing_x.sample(&mut rng);
        let anchor = match &self.start {
            StartRule::Trigger(t) => Anchor { x, timing: t.sample(&mut rng), offset: 0.0 },
            StartRule::Impact { offset, delay, .. } => {
                let offset = offset.sample(&mut rng);
                Anchor { x, timing: delay.sample(&mut rng), offset }
            }
        };
        let mut first_south = true;
        let mut pedestrians = Vec::new();
        for (i, p) in self.pedestrians.iter().enumerate() {
            let south = match p.side {
                Side::South => true,
                Side::North => false,
                Side::Random => rng.random_bool(0.5),
                Side::Opposite => !first_south,
            };
            if i == 0 {
                first_south = south;
            }
            pedestrians.push(self.draw_pedestrian(i, p, south, anchor, road, &mut rng));
        }
        let traffic = self
            .traffic
            .iter()
            .enumerate()
            .map(|(i, v)| VehicleSpawn {
                id: format!("veh{i}"),
                lane: v.lane,
                depart_pos: v.depart_pos.sample(&mut rng),
                speed: v.speed.sample(&mut rng),
            })
            .collect();
        let parked = self.draw_parked(&pedestrians, first_south, anchor.x, road, &mut rng);
        ScenarioInstance {
            scenario: self.name.clone(),
            seed,
            ego_start_speed,
            pedestrians,
            traffic,
            parked,
            budget: Some(self.budget),
            ego: None,
            finish_x: self.finish_x,
            carriageway: None,
            finish_behind: None,
        }
    }

    /// Draw pedestrian `i` (`p`), on the `south` side or not; the draws follow the file's order.
    fn draw_pedestrian(
        &self,
        i: usize,
        p: &PedestrianSpec,
        south: bool,
        anchor: Anchor,
        road: &Road,
        rng: &mut ChaCha8Rng,
    ) -> PedestrianPlan {
        // At a network's crossing, its ends are the kerbs, and a sidewalk's centre is a
        // metre beyond.
        let ((kerb_s, kerb_n), (walk_s, walk_n)) = match &self.at_crossing {
            Some(c) => (c.kerbs, (c.kerbs.0 - 1.0, c.kerbs.1 + 1.0)),
            None => (road.kerbs(), road.sidewalk_centers()),
        };
        let x = anchor.x + p.x_offset.sample(rng);
        let timing = anchor.timing + p.trigger_offset.sample(rng);
        let start = match self.start {
            StartRule::Trigger(_) => PlanStart::Trigger { tta: timing.max(0.0) },
            StartRule::Impact { lane, .. } => PlanStart::Impact {
                offset: anchor.offset,
                delay: timing,
                pass: p.impact_pass,
                lane_y: lane.and_then(|l| road.lane(l)).map(|l| l.y_center),
            },
        };
        let speed = p.speed.sample(rng);
        let (near_walk, far_walk, near_kerb, far_kerb) =
            if south { (walk_s, walk_n, kerb_s, kerb_n) } else { (walk_n, walk_s, kerb_n, kerb_s) };
        let steps = p
            .script
            .iter()
            .map(|seg| match seg {
                Segment::Walk { to, speed: seg_speed } => {
                    let to = match to {
                        Target::Near => PlanTarget::Y(near_walk),
                        Target::Far => PlanTarget::Y(far_walk),
                        Target::RoadFraction(f) => PlanTarget::Y(near_kerb + f.sample(rng) * (far_kerb - near_kerb)),
                        Target::ShortOfEgo(d) => PlanTarget::ShortOfEgo(d.sample(rng)),
                        Target::PastEgo(d) => PlanTarget::PastEgo(d.sample(rng)),
                        Target::Along(d) => PlanTarget::Along(d.sample(rng)),
                    };
                    let speed = seg_speed.as_ref().map_or(speed, |d| d.sample(rng));
                    Step::Walk { to, speed }
                }
                Segment::Wait { duration } => Step::Wait { duration: duration.sample(rng).max(0.0) },
            })
            .collect();
        PedestrianPlan {
            id: format!("ped{i}"),
            radius: p.radius,
            // On the repository's road, within it; on a network, where its crossing is.
            x: if self.network.is_some() { x } else { x.clamp(0.0, road.length) },
            start_y: match p.start_at {
                StartAt::Sidewalk => near_walk,
                StartAt::Kerb => near_kerb + 0.5 * (far_kerb - near_kerb).signum(),
                StartAt::KerbEdge => near_kerb - 0.3 * (far_kerb - near_kerb).signum(),
            },
            kerbs: (kerb_s, kerb_n),
            exact: false,
            start,
            steps,
            crosses: p.crosses,
        }
    }

    /// Draw the parked vehicles. Stopped vehicles stand on a lane's centre line, as SUMO
    /// stops them; every draw is made whether or not the vehicle is there, so one's chance
    /// leaves the others alone.
    fn draw_parked(
        &self,
        pedestrians: &[PedestrianPlan],
        first_south: bool,
        anchor_x: f64,
        road: &Road,
        rng: &mut ChaCha8Rng,
    ) -> Vec<Parked> {
        let (outer_s, outer_n) = road.road_lane_range();
        let mut parked = Vec::new();
        for (i, v) in self.parked.iter().enumerate() {
            let here = rng.random::<f64>() < v.chance;
            let outer_south = rng.random_bool(0.5);
            let x_offset = v.x_offset.sample(rng);
            let south = match v.side {
                ParkedSide::South => true,
                ParkedSide::North => false,
                ParkedSide::Pedestrian => first_south,
            };
            let lane = match v.lane {
                ParkedLane::Kerb => {
                    if south {
                        outer_s
                    } else {
                        outer_n
                    }
                }
                ParkedLane::Index(l) => l,
                ParkedLane::Outer => {
                    if outer_south {
                        outer_s
                    } else {
                        outer_n
                    }
                }
            };
            let Some(lane) = road.lane(lane) else { continue };
            let line = v.pedestrian.and_then(|n| pedestrians.get(n)).map_or(anchor_x, |p: &PedestrianPlan| p.x);
            if here {
                parked.push(Parked { id: format!("parked{i}"), x: line + x_offset, y: lane.y_center, length: v.length, width: v.width });
            }
        }
        parked
    }
}

/// A crossing timed to the ego's own trajectory: the pedestrian starts at `start` (s of
/// simulated time) and aims at the ego's lateral position `aim_y` (m), where the ego's
/// front reached the crossing line on the trajectory it drives while the pedestrian waits.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Scheduled {
    pub start: f64,
    pub aim_y: f64,
    /// When the ego's front reached the line on that trajectory, s.
    pub arrival: f64,
}

/// How an impact-timed crossing decides to start.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Timing {
    /// From the ego's state as it goes (`SPEED_WINDOW` trend, speed-up, steady speed):
    /// where no second run of the episode is possible (training, the curation screen).
    Live,
    /// At a time worked out from the trajectory the ego drives while it waits.
    Scheduled(Scheduled),
    /// Not yet: it waits at the kerb (while its time is worked out); with `yielding` it
    /// still crosses once the ego yields to it.
    Hold { yielding: bool },
}

/// The ego's speed over this many seconds is what a crossing is timed to.
pub const SPEED_WINDOW: f64 = 3.0;
/// A speed-up this long without a slow-down counts as one that goes on, and a speed held
/// this long as one that is held (three decisions: every see-saw of up to three decisions
/// changes speed both ways within it).
pub const RAMP_WINDOW: f64 = 1.5;
/// Speeds within this band of each other count as held, m/s.
pub const STEADY_BAND: f64 = 0.2;
/// A waiting pedestrian takes the ego as yielding once it has stood (below this speed,
/// m/s) ...
pub const YIELD_SPEED: f64 = 0.5;
/// ... for this long, s, ...
pub const YIELD_ACCEPT: f64 = 2.0;
/// ... within this distance before its crossing line, m: then it crosses.
pub const YIELD_RANGE: f64 = 15.0;

/// When the ego's front reaches `line` starting at speed `v` with acceleration `a` (up to
/// `v_max`, down to a stop), seconds from now; None if it never does (stopped or stopping
/// short of it, or already past).
pub fn ego_arrival(ego: &Ego, line: f64, v: f64, a: f64, v_max: f64) -> Option<f64> {
    let gap = line - ego.front_x();
    if gap < 0.0 {
        return None;
    }
    let v = v.clamp(0.0, v_max);
    if a > 1e-9 && v < v_max {
        let t_top = (v_max - v) / a;
        let d_top = v * t_top + 0.5 * a * t_top * t_top;
        if gap <= d_top {
            return Some((-v + (v * v + 2.0 * a * gap).sqrt()) / a);
        }
        return Some(t_top + (gap - d_top) / v_max);
    }
    if a < -1e-9 {
        let disc = v * v + 2.0 * a * gap;
        return (disc >= 0.0).then(|| (v - disc.sqrt()) / -a);
    }
    (v > 0.05).then(|| gap / v)
}

impl PedestrianPlan {
    /// +1 when the pedestrian walks north (from the south side), -1 when south.
    fn direction(&self) -> f64 {
        if self.start_y < 0.5 * (self.kerbs.0 + self.kerbs.1) {
            1.0
        } else {
            -1.0
        }
    }

    /// The steps with their targets resolved against the ego's y.
    fn route(&self, ego_y: f64) -> Vec<Route> {
        let dir = self.direction();
        let (lo, hi) = self.kerbs;
        let mut x = self.x;
        self.steps
            .iter()
            .map(|s| match *s {
                Step::Walk { to: PlanTarget::Y(to_y), speed } => Route::Walk { to_y, speed },
                Step::Walk { to: PlanTarget::ShortOfEgo(d), speed } => Route::Walk { to_y: (ego_y - dir * d).clamp(lo, hi), speed },
                Step::Walk { to: PlanTarget::PastEgo(d), speed } => Route::Walk { to_y: (ego_y + dir * d).clamp(lo, hi), speed },
                Step::Walk { to: PlanTarget::Along(dx), speed } => {
                    x += dx;
                    Route::Along { to_x: x, speed }
                }
                Step::Wait { duration } => Route::Wait { duration },
            })
            .collect()
    }

    /// Seconds after its start at which the route passes `y` (the first or the last pass);
    /// a route that never gets there counts its closest approach.
    fn pass_time(&self, route: &[Route], y: f64, pass: Pass) -> f64 {
        let (mut t, mut at, mut x) = (0.0, self.start_y, self.x);
        let mut passes = Vec::new();
        let mut closest = ((at - y).abs(), 0.0);
        for r in route {
            match *r {
                Route::Walk { to_y, speed } => {
                    let d = (to_y - at).abs();
                    if (at.min(to_y)..=at.max(to_y)).contains(&y) {
                        passes.push(t + (y - at).abs() / speed);
                    }
                    t += d / speed;
                    at = to_y;
                    if (at - y).abs() < closest.0 {
                        closest = ((at - y).abs(), t);
                    }
                }
                Route::Along { to_x, speed } => {
                    t += (to_x - x).abs() / speed;
                    x = to_x;
                }
                Route::Wait { duration } => t += duration,
            }
        }
        match pass {
            Pass::First => passes.first().copied(),
            Pass::Last => passes.last().copied(),
        }
        .unwrap_or(closest.1)
    }
}

/// One step of walking along one axis toward `to` at `speed`; true once there.
fn walk_toward(pos: &mut f64, vel: &mut f64, to: f64, speed: f64, dt: f64) -> bool {
    let remaining = to - *pos;
    if remaining.abs() <= speed * dt {
        *pos = to;
        *vel = 0.0;
        true
    } else {
        *vel = speed * remaining.signum();
        *pos += *vel * dt;
        false
    }
}

#[derive(Debug, Clone, PartialEq)]
enum Phase {
    Waiting,
    Running { route: Vec<Route>, step: usize, elapsed: f64 },
    Done,
}

/// A pedestrian executing its plan.
#[derive(Debug, Clone)]
pub struct PedestrianActor {
    pub plan: PedestrianPlan,
    pub state: Pedestrian,
    phase: Phase,
    /// Simulated time at which the crossing started.
    pub started_at: Option<f64>,
    /// The ego's speed at each of the last steps (SPEED_WINDOW), newest last.
    ego_speeds: std::collections::VecDeque<f64>,
    /// How long the ego has stood yielding before the line, s.
    yielded_for: f64,
    /// The crossing started because the ego yielded.
    pub started_by_yield: bool,
    /// The fastest the ego is predicted to go (the speed limit), m/s.
    ego_v_max: f64,
    /// The step length, s (known from the first step).
    dt: f64,
    /// How an impact-timed crossing starts.
    pub timing: Timing,
}

impl PedestrianActor {
    pub fn new(plan: PedestrianPlan, ego_v_max: f64) -> PedestrianActor {
        let state = Pedestrian {
            id: plan.id.clone(),
            x: plan.x,
            y: plan.start_y,
            vx: 0.0,
            vy: 0.0,
            radius: plan.radius,
            crossing: false,
            from_y: Some(plan.start_y),
        };
        PedestrianActor {
            plan,
            state,
            phase: Phase::Waiting,
            started_at: None,
            ego_speeds: Default::default(),
            yielded_for: 0.0,
            started_by_yield: false,
            ego_v_max,
            dt: 0.1,
            timing: Timing::Live,
        }
    }

    /// The ego's speed trend over the window: the speed of the trend line now, and its
    /// slope (mean speed and mean acceleration over the window).
    fn ego_trend(&self, dt: f64) -> (f64, f64) {
        let n = self.ego_speeds.len().max(1) as f64;
        let mean = self.ego_speeds.iter().sum::<f64>() / n;
        let (first, last) = (self.ego_speeds.front().copied().unwrap_or(0.0), self.ego_speeds.back().copied().unwrap_or(0.0));
        let span = (n - 1.0) * dt;
        let accel = if span > 0.0 { (last - first) / span } else { 0.0 };
        (mean + accel * span / 2.0, accel)
    }

    /// A steady speed-up under way: over the last RAMP_WINDOW seconds the ego's speed never
    /// fell and rose in all; its speed now and that acceleration. (A see-saw has a fall in
    /// every such stretch; the trend over the whole window would miss a speed-up that
    /// began less than a window ago, after the ego had slowed down.)
    fn ego_ramp(&self, dt: f64) -> Option<(f64, f64)> {
        let n = (RAMP_WINDOW / dt).round() as usize + 1;
        if self.ego_speeds.len() < n {
            return None;
        }
        let recent: Vec<f64> = self.ego_speeds.iter().skip(self.ego_speeds.len() - n).copied().collect();
        let rising = recent.windows(2).all(|w| w[1] >= w[0] - 1e-9);
        let accel = (recent[n - 1] - recent[0]) / RAMP_WINDOW;
        (rising && accel > 1e-6).then_some((recent[n - 1], accel))
    }

    /// A steady speed: over the last RAMP_WINDOW seconds the ego's speed stayed within
    /// STEADY_BAND; that speed. (The window's trend lags a driver that slowed down and
    /// now holds a lower speed.)
    fn ego_steady(&self, dt: f64) -> Option<f64> {
        let n = (RAMP_WINDOW / dt).round() as usize + 1;
        if self.ego_speeds.len() < n {
            return None;
        }
        let recent = self.ego_speeds.iter().skip(self.ego_speeds.len() - n);
        let (lo, hi) = recent.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| (lo.min(v), hi.max(v)));
        (hi - lo <= STEADY_BAND).then_some(0.5 * (lo + hi))
    }

    /// Track the ego (once a step): its recent speeds, and how long it has yielded.
    fn watch(&mut self, dt: f64, ego: &Ego) {
        self.dt = dt;
        self.ego_speeds.push_back(ego.speed.max(0.0));
        while self.ego_speeds.len() as f64 * dt > SPEED_WINDOW + 1e-9 {
            self.ego_speeds.pop_front();
        }
        let gap = self.plan.x - ego.front_x();
        if ego.speed < YIELD_SPEED && (0.0..=YIELD_RANGE).contains(&gap) {
            self.yielded_for += dt;
        } else {
            self.yielded_for = 0.0;
        }
    }

    /// The ego's time to arrival at this pedestrian's crossing line at its current speed.
    fn ego_time_to_arrival(&self, ego: &Ego) -> f64 {
        let gap = self.plan.x - ego.front_x();
        if gap < 0.0 {
            return f64::NEG_INFINITY;
        }
        if ego.speed < 0.05 {
            return f64::INFINITY;
        }
        gap / ego.speed
    }

    /// Whether the crossing is timed to the ego (and so can be scheduled).
    pub fn impact_timed(&self) -> bool {
        self.plan.crosses && matches!(self.plan.start, PlanStart::Impact { .. })
    }

    /// The start that makes this pedestrian reach the ego's lateral position (plus its
    /// offset) `delay` after the ego's front reaches its line at `arrival` with its
    /// lateral position `y` (None for a crossing not timed to the ego).
    /// `late` is how long before `arrival` the front crossed the line, between steps: an
    /// exact plan counts from then.
    pub fn schedule_for(&self, arrival: f64, late: f64, y: f64) -> Option<Scheduled> {
        let PlanStart::Impact { offset, delay, pass, lane_y } = self.plan.start else { return None };
        let arrival = if self.plan.exact { arrival - late.clamp(0.0, self.dt) } else { arrival };
        let aim = lane_y.unwrap_or(y);
        let lead = self.plan.pass_time(&self.plan.route(aim), aim + offset, pass);
        Some(Scheduled { start: (arrival + delay - lead).max(0.0), aim_y: aim, arrival })
    }

    /// The route to walk if the crossing starts now, or None if it does not start yet.
    fn start_now(&self, time: f64, ego: &Ego) -> Option<Vec<Route>> {
        if !self.plan.crosses {
            return Some(self.plan.route(ego.y));
        }
        if self.impact_timed() {
            match self.timing {
                // An exact plan starts in the step its start falls in, for the rest of it.
                Timing::Scheduled(s) if self.plan.exact => return (time + self.dt > s.start + 1e-9).then(|| self.plan.route(s.aim_y)),
                Timing::Scheduled(s) => return (time >= s.start - 1e-9).then(|| self.plan.route(s.aim_y)),
                Timing::Hold { .. } => return None,
                Timing::Live => {}
            }
        }
        match self.plan.start {
            PlanStart::Trigger { tta } => {
                let t = self.ego_time_to_arrival(ego);
                (t >= 0.0 && t <= tta).then(|| self.plan.route(ego.y))
            }
            PlanStart::Within { gap } => {
                let d = self.plan.x - ego.front_x();
                (d <= gap).then(|| self.plan.route(ego.y))
            }
            PlanStart::Impact { offset, delay, pass, lane_y } => {
                let v_max = self.ego_v_max.max(ego.speed);
                let (v, a) = self.ego_trend(self.dt);
                let trend = ego_arrival(ego, self.plan.x, v, a, v_max);
                let ramp = self.ego_ramp(self.dt).and_then(|(v, a)| ego_arrival(ego, self.plan.x, v, a, v_max));
                let steady = self.ego_steady(self.dt).and_then(|v| ego_arrival(ego, self.plan.x, v, 0.0, v_max));
                let arrival = [trend, ramp, steady].into_iter().flatten().reduce(f64::min)?;
                let aim = lane_y.unwrap_or(ego.y);
                let route = self.plan.route(aim);
                let lead = self.plan.pass_time(&route, aim + offset, pass);
                (arrival <= lead - delay).then_some(route)
            }
        }
    }

    /// Advance by `dt`; `time` is the simulated time at the start of the step.
    /// Returns true when the pedestrian moved.
    pub fn advance(&mut self, dt: f64, time: f64, ego: &Ego) -> bool {
        if self.phase == Phase::Waiting {
            self.watch(dt, ego);
            // People accept the gap a stopped car leaves them: yielding is never a timeout.
            let yielding = !matches!(self.timing, Timing::Hold { yielding: false });
            let yielded = yielding && self.plan.crosses && self.yielded_for >= YIELD_ACCEPT - 1e-9;
            let route = match self.start_now(time, ego) {
                Some(route) => route,
                None if yielded => {
                    self.started_by_yield = true;
                    self.plan.route(ego.y)
                }
                None => return false,
            };
            self.phase = Phase::Running { route, step: 0, elapsed: 0.0 };
            let start = match self.timing {
                Timing::Scheduled(s) if self.plan.exact => s.start.max(time),
                _ => time,
            };
            if self.plan.crosses {
                self.started_at = Some(start);
                self.state.crossing = true;
            }
            // Begun mid-step: this step walks the rest of it.
            return self.walk(dt - (start - time));
        }
        self.walk(dt)
    }

    /// Walk the plan's current segment for `dt`.
    fn walk(&mut self, dt: f64) -> bool {
        let Phase::Running { route, step, elapsed } = &mut self.phase else {
            return false;
        };
        let Some(current) = route.get(*step).copied() else {
            self.finish();
            return false;
        };
        let s = &mut self.state;
        let mut next = false;
        // What of the step is left once a walk reaches its end (an exact plan goes on with
        // the next segment for it).
        let left = |remaining: f64, speed: f64| if speed > 0.0 { (dt - remaining.abs() / speed).max(0.0) } else { 0.0 };
        let mut rest = 0.0;
        match current {
            Route::Walk { to_y, speed } => {
                rest = left(to_y - s.y, speed);
                next = walk_toward(&mut s.y, &mut s.vy, to_y, speed, dt);
            }
            Route::Along { to_x, speed } => {
                rest = left(to_x - s.x, speed);
                next = walk_toward(&mut s.x, &mut s.vx, to_x, speed, dt);
            }
            Route::Wait { duration } => {
                s.vy = 0.0;
                if *elapsed + dt >= duration {
                    next = true;
                } else {
                    *elapsed += dt;
                }
            }
        }
        if next {
            if *step + 1 < route.len() {
                *step += 1;
                *elapsed = 0.0;
                if self.plan.exact && rest > 1e-9 && matches!(current, Route::Walk { .. } | Route::Along { .. }) {
                    self.walk(rest);
                }
            } else {
                self.finish();
            }
        }
        true
    }

    fn finish(&mut self) {
        self.phase = Phase::Done;
        self.state.crossing = false;
        self.state.vx = 0.0;
        self.state.vy = 0.0;
    }

    pub fn is_done(&self) -> bool {
        self.phase == Phase::Done
    }
}

#[cfg(test)]
mod tests;
