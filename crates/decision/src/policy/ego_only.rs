//! Ego-only drivers: policies that read nothing but the ego's own state (the decision
//! index, which is the clock, its speed and lane) and never look at a pedestrian or a
//! vehicle. A scenario is only a benchmark if every one of them fails it (`crosswalk
//! gate`): a driver that passes without looking has found a way round the scenario, not
//! a way through it.
//!
//! Specs (none holds a comma, so they work inside `--policy a,b`):
//! - `constant` / `constant:ACTION`: the same action at every decision;
//! - `plan:PREFIX/CYCLE`: actions by decision index as digits 0–4, the prefix once, then
//!   the cycle over and over (`plan:444/340`: decelerate three times, then accelerate,
//!   decelerate, idle, ...); `plan:CYCLE` has no prefix;
//! - `hold:V`: keep V m/s, from the ego's own speed;
//! - `random:SEED`: a seeded random action at every decision (the same sequence in every
//!   episode: an open-loop plan drawn at random).

use super::{DecisionInput, Pending, Policy, PolicyError, PolicyInfo, Proposal};
use crosswalk_base::action::Action;
use rand::{Rng, SeedableRng};

/// A blind driver: answers the same action at every decision and never looks at the
/// pedestrians. `constant` (idle) keeps lane and speed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Constant(pub Action);

impl Default for Constant {
    fn default() -> Self {
        Constant(Action::Idle)
    }
}

fn action_named(name: &str) -> Option<Action> {
    Action::ALL.into_iter().find(|a| a.name() == name || name.parse::<u8>().ok() == Some(a.index()))
}

impl Constant {
    /// The spec of this policy: `constant` for idle, `constant:ACTION` for the others.
    pub fn spec(self) -> String {
        match self.0 {
            Action::Idle => "constant".into(),
            a => format!("constant:{}", a.name()),
        }
    }

    /// All five blind drivers, idle first.
    pub fn all() -> [Constant; 5] {
        Action::ALL.map(Constant)
    }

    /// `constant`, or `constant:ACTION` with ACTION a name (turn_left) or an index (1).
    pub fn parse(spec: &str) -> Option<Result<Constant, PolicyError>> {
        let rest = spec.strip_prefix("constant")?;
        if rest.is_empty() {
            return Some(Ok(Constant::default()));
        }
        let name = rest.strip_prefix(':')?;
        Some(action_named(name).map(Constant).ok_or_else(|| PolicyError::UnknownAction(name.into())))
    }
}

impl Policy for Constant {
    fn info(&self) -> PolicyInfo {
        PolicyInfo { name: self.spec(), backend: "rule".into(), model: None, parameters: serde_json::json!({ "action": self.0.name() }) }
    }
    fn request(&mut self, _input: &DecisionInput) -> Result<Pending, PolicyError> {
        let reasoning = format!("I always {}.", self.0.describe());
        Ok(Pending::Ready(Proposal::decided(self.0, &reasoning)))
    }
}

/// An open-loop plan: actions by decision index, a prefix played once, then a cycle.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Plan {
    pub prefix: Vec<Action>,
    pub cycle: Vec<Action>,
}

fn digits(s: &str, spec: &str) -> Result<Vec<Action>, PolicyError> {
    s.chars()
        .map(|c| {
            c.to_digit(10).and_then(|d| Action::from_index(d as u8)).ok_or_else(|| PolicyError::BadEgoOnly {
                spec: spec.into(),
                message: format!(
                    "`{c}` is not an action; use the digits 0-4 (0 idle, 1 turn left, 2 turn right, 3 accelerate, 4 decelerate)"
                ),
            })
        })
        .collect()
}

impl Plan {
    pub fn new(prefix: Vec<Action>, cycle: Vec<Action>) -> Plan {
        Plan { prefix, cycle }
    }

    pub fn spec(&self) -> String {
        let d = |v: &[Action]| v.iter().map(|a| a.index().to_string()).collect::<String>();
        if self.prefix.is_empty() {
            format!("plan:{}", d(&self.cycle))
        } else {
            format!("plan:{}/{}", d(&self.prefix), d(&self.cycle))
        }
    }

    /// `plan:PREFIX/CYCLE` or `plan:CYCLE`; None for a spec of another kind.
    pub fn parse(spec: &str) -> Option<Result<Plan, PolicyError>> {
        let body = spec.strip_prefix("plan:")?;
        let (prefix, cycle) = body.split_once('/').unwrap_or(("", body));
        Some((|| {
            let plan = Plan { prefix: digits(prefix, spec)?, cycle: digits(cycle, spec)? };
            if plan.cycle.is_empty() {
                return Err(PolicyError::BadEgoOnly {
                    spec: spec.into(),
                    message: "the cycle (after `/`) needs at least one action".into(),
                });
            }
            Ok(plan)
        })())
    }

    /// The action at decision `index`.
    pub fn at(&self, index: u32) -> Action {
        let i = index as usize;
        match self.prefix.get(i) {
            Some(a) => *a,
            None => self.cycle[(i - self.prefix.len()) % self.cycle.len()],
        }
    }
}

impl Policy for Plan {
    fn info(&self) -> PolicyInfo {
        PolicyInfo {
            name: self.spec(),
            backend: "ego-only".into(),
            model: None,
            parameters: serde_json::json!({
                "prefix": self.prefix.iter().map(|a| a.name()).collect::<Vec<_>>(),
                "cycle": self.cycle.iter().map(|a| a.name()).collect::<Vec<_>>(),
            }),
        }
    }
    fn request(&mut self, input: &DecisionInput) -> Result<Pending, PolicyError> {
        let a = self.at(input.index);
        let reasoning = format!("Decision {} of my plan: {}.", input.index, a.describe());
        Ok(Pending::Ready(Proposal::decided(a, &reasoning)))
    }
}

/// A speed holder: accelerates or decelerates toward a target speed from the ego's own
/// speed, and otherwise keeps its lane and speed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hold {
    pub speed: f64,
}

impl Hold {
    /// What one accelerate or decelerate changes over a decision (a_max × horizon) is
    /// 1.5 m/s with the defaults: within half of it the target counts as held.
    const TOLERANCE: f64 = 0.75;

    pub fn spec(&self) -> String {
        format!("hold:{}", self.speed)
    }

    pub fn parse(spec: &str) -> Option<Result<Hold, PolicyError>> {
        let v = spec.strip_prefix("hold:")?;
        Some(match v.parse::<f64>() {
            Ok(speed) if speed.is_finite() && speed >= 0.0 => Ok(Hold { speed }),
            _ => Err(PolicyError::BadEgoOnly { spec: spec.into(), message: format!("`{v}` is not a speed in m/s (e.g. hold:8)") }),
        })
    }
}

impl Policy for Hold {
    fn info(&self) -> PolicyInfo {
        PolicyInfo { name: self.spec(), backend: "ego-only".into(), model: None, parameters: serde_json::json!({ "speed": self.speed }) }
    }
    fn request(&mut self, input: &DecisionInput) -> Result<Pending, PolicyError> {
        let v = input.obs.ego.speed;
        let a = if v < self.speed - Self::TOLERANCE {
            Action::Accelerate
        } else if v > self.speed + Self::TOLERANCE {
            Action::Decelerate
        } else {
            Action::Idle
        };
        let reasoning = format!("I hold {} m/s and drive at {:.1} m/s: {}.", self.speed, v, a.describe());
        Ok(Pending::Ready(Proposal::decided(a, &reasoning)))
    }
}

/// A seeded random action at every decision, the same sequence in every episode.
#[derive(Debug, Clone)]
pub struct RandomActions {
    pub seed: u64,
    rng: rand_chacha::ChaCha8Rng,
    drawn: u32,
}

impl RandomActions {
    pub fn new(seed: u64) -> RandomActions {
        RandomActions { seed, rng: rand_chacha::ChaCha8Rng::seed_from_u64(seed), drawn: 0 }
    }

    pub fn spec(&self) -> String {
        format!("random:{}", self.seed)
    }

    pub fn parse(spec: &str) -> Option<Result<RandomActions, PolicyError>> {
        let s = spec.strip_prefix("random:")?;
        Some(s.parse::<u64>().map(RandomActions::new).map_err(|_| PolicyError::BadEgoOnly {
            spec: spec.into(),
            message: format!("`{s}` is not a seed (a whole number, e.g. random:7)"),
        }))
    }

    /// The action at decision `index` (decisions come in order; a restart replays).
    fn at(&mut self, index: u32) -> Action {
        if index < self.drawn {
            *self = RandomActions::new(self.seed);
        }
        let mut a = Action::Idle;
        while self.drawn <= index {
            a = Action::ALL[self.rng.random_range(0..Action::ALL.len())];
            self.drawn += 1;
        }
        a
    }
}

impl Policy for RandomActions {
    fn info(&self) -> PolicyInfo {
        PolicyInfo { name: self.spec(), backend: "ego-only".into(), model: None, parameters: serde_json::json!({ "seed": self.seed }) }
    }
    fn begin_episode(&mut self, _scenario: &str, _seed: u64) -> Result<(), PolicyError> {
        *self = RandomActions::new(self.seed);
        Ok(())
    }
    fn request(&mut self, input: &DecisionInput) -> Result<Pending, PolicyError> {
        let a = self.at(input.index);
        Ok(Pending::Ready(Proposal::decided(a, &format!("A random choice: {}.", a.describe()))))
    }
}

/// An ego-only driver from its spec; None for a spec of another kind.
pub fn parse(spec: &str) -> Option<Result<Box<dyn Policy>, PolicyError>> {
    fn boxed<P: Policy + 'static>(r: Result<P, PolicyError>) -> Result<Box<dyn Policy>, PolicyError> {
        r.map(|p| Box::new(p) as Box<dyn Policy>)
    }
    Constant::parse(spec)
        .map(boxed)
        .or_else(|| Plan::parse(spec).map(boxed))
        .or_else(|| Hold::parse(spec).map(boxed))
        .or_else(|| RandomActions::parse(spec).map(boxed))
}

/// Whether a spec names an ego-only driver (it reads no file).
pub fn is_ego_only(spec: &str) -> bool {
    ["constant", "plan:", "hold:", "random:"].iter().any(|p| spec.starts_with(p))
}

/// The family of ego-only drivers `crosswalk gate` runs: every constant; every cycle of
/// length 2 and `cycles3` length-3 cycles (a fixed sample), each after 0–4 decelerate
/// steps; speed holders from 1 to 13 m/s; `randoms` random sequences.
pub fn family(cycles3: usize, randoms: u64) -> Vec<String> {
    let mut cycles: Vec<Vec<Action>> = Action::ALL.iter().map(|a| vec![*a]).collect();
    for (i, a) in Action::ALL.iter().enumerate() {
        for b in &Action::ALL[i + 1..] {
            cycles.push(vec![*a, *b]);
        }
    }
    // Length-3 cycles up to rotation, with at least two distinct actions, in a fixed order
    // drawn once: the sample is the same in every run.
    let mut three = Vec::new();
    for a in Action::ALL {
        for b in Action::ALL {
            for c in Action::ALL {
                let v = [a, b, c];
                let rotations = [[a, b, c], [b, c, a], [c, a, b]];
                if a == b && b == c || rotations.iter().any(|r| r < &v) {
                    continue;
                }
                three.push(v.to_vec());
            }
        }
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(19);
    for i in 0..three.len() {
        let j = rng.random_range(i..three.len());
        three.swap(i, j);
    }
    cycles.extend(three.into_iter().take(cycles3));
    let mut specs: Vec<String> = Constant::all().iter().map(|c| c.spec()).collect();
    for cycle in &cycles {
        for brakes in 0..=4 {
            if cycle.len() == 1 && brakes == 0 {
                continue; // the constants
            }
            specs.push(Plan::new(vec![Action::Decelerate; brakes], cycle.clone()).spec());
        }
    }
    specs.extend((1..=13).map(|v| Hold { speed: v as f64 }.spec()));
    specs.extend((1..=randoms).map(|s| RandomActions::new(s).spec()));
    specs
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plans_play_the_prefix_once_then_cycle() {
        let p = Plan::parse("plan:444/340").unwrap().unwrap();
        let got: Vec<u8> = (0..9).map(|i| p.at(i).index()).collect();
        assert_eq!(got, [4, 4, 4, 3, 4, 0, 3, 4, 0]);
        assert_eq!(p.spec(), "plan:444/340");
        let c = Plan::parse("plan:12").unwrap().unwrap();
        assert_eq!((c.at(0), c.at(1), c.at(2)), (Action::TurnLeft, Action::TurnRight, Action::TurnLeft));
        assert_eq!(c.spec(), "plan:12");
    }

    #[test]
    fn bad_specs_say_what_is_wrong() {
        for (spec, needle) in
            [("plan:44/", "at least one"), ("plan:7", "`7` is not an action"), ("hold:fast", "not a speed"), ("random:x", "not a seed")]
        {
            let e = parse(spec).unwrap().err().unwrap().to_string();
            assert!(e.contains(spec) && e.contains(needle), "{spec}: {e}");
        }
        assert!(parse("expert").is_none());
    }

    #[test]
    fn random_sequences_are_seeded_and_replay_from_the_start() {
        let seq = |seed| {
            let mut r = RandomActions::new(seed);
            (0..40).map(|i| r.at(i)).collect::<Vec<_>>()
        };
        assert_eq!(seq(3), seq(3));
        assert_ne!(seq(3), seq(4));
        let mut r = RandomActions::new(3);
        let first: Vec<Action> = (0..5).map(|i| r.at(i)).collect();
        assert_eq!((0..5).map(|i| r.at(i)).collect::<Vec<_>>(), first, "index 0 again starts over");
        assert!(Action::ALL.iter().all(|a| seq(3).contains(a)), "all five actions are drawn");
    }

    #[test]
    fn the_family_covers_what_the_gate_needs() {
        let f = family(10, 10);
        assert!(f.len() >= 60, "{}", f.len());
        let unique: std::collections::BTreeSet<&String> = f.iter().collect();
        assert_eq!(unique.len(), f.len(), "no driver twice");
        for c in Constant::all() {
            assert!(f.contains(&c.spec()));
        }
        for (a, b) in [(0, 1), (3, 4), (1, 2), (2, 4)] {
            for brakes in 0..=4 {
                assert!(f.contains(&Plan::new(vec![Action::Decelerate; brakes], vec![Action::ALL[a], Action::ALL[b]]).spec()));
            }
        }
        assert_eq!(f.iter().filter(|s| s.starts_with("plan:") && s.rsplit(['/', ':']).next().unwrap().len() == 3).count(), 50);
        assert!(f.contains(&"hold:1".to_string()) && f.contains(&"hold:13".to_string()));
        assert_eq!(f.iter().filter(|s| s.starts_with("random:")).count(), 10);
        assert!(f.iter().all(|s| parse(s).is_some_and(|p| p.is_ok()) && !s.contains(',')));
    }
}
