//! Training: replay buffer, target network, epsilon schedule; DQN and dueling DQN, and
//! RPF with bootstrap masks and one ensemble member sampled per episode (Thompson).

use super::env::LearnEnv;
use crosswalk_base::action::Action;
use crosswalk_base::metrics::Outcome;
use crosswalk_learn::encode::OBS_DIM;
use crosswalk_learn::mlp::Adam;
use crosswalk_learn::net::{batch, Algo, NetSpec, QNet};
use crosswalk_sim::{SimError, Simulator};

/// Training stops: SUMO failed.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    #[error(transparent)]
    Sim(#[from] SimError),
}

impl crosswalk_base::error::Classify for TrainError {
    fn kind(&self) -> crosswalk_base::error::Kind {
        match self {
            TrainError::Sim(e) => e.kind(),
        }
    }
}
use nalgebra::DMatrix;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

#[derive(Debug, Clone)]
pub struct TrainSpec {
    pub algo: Algo,
    pub steps: u64,
    pub hidden: usize,
    pub batch: usize,
    pub gamma: f64,
    pub lr: f64,
    pub buffer: usize,
    pub warmup: u64,
    pub target_every: u64,
    pub eps_start: f64,
    pub eps_end: f64,
    /// Fraction of the steps over which epsilon decays.
    pub eps_fraction: f64,
    pub seed: u64,
    /// Training episodes use seeds from here on (evaluation seeds stay unseen).
    pub first_episode_seed: u64,
    pub members: usize,
    pub prior_scale: f64,
}

impl TrainSpec {
    pub fn new(algo: Algo, steps: u64) -> TrainSpec {
        TrainSpec {
            algo,
            steps,
            hidden: 64,
            batch: 64,
            gamma: 0.99,
            lr: 1e-3,
            buffer: 50_000,
            warmup: 1_000.min(steps / 4).max(64),
            target_every: 1_000,
            eps_start: 1.0,
            eps_end: 0.05,
            eps_fraction: 0.5,
            seed: 1,
            first_episode_seed: 100_000,
            members: if algo == Algo::Rpf { 10 } else { 1 },
            prior_scale: if algo == Algo::Rpf { 50.0 } else { 0.0 },
        }
    }
}

struct Transition {
    s: [f32; OBS_DIM],
    a: u32,
    r: f32,
    s2: [f32; OBS_DIM],
    done: bool,
    mask: u16,
}

#[derive(Debug, Clone, Default)]
pub struct TrainReport {
    pub steps: u64,
    pub episodes: u64,
    pub collisions: u64,
    pub finished: u64,
    pub last_returns: Vec<f64>,
    pub seconds: f64,
}

fn greedy(net: &QNet, s: &[f32; OBS_DIM], member: Option<usize>) -> u32 {
    let x = batch(std::slice::from_ref(s));
    let q = match member {
        Some(k) => net.member_q(k, &x),
        None => net.q(&x),
    };
    q.column(0).argmax().0 as u32
}

/// The replay buffer: a ring of `capacity` transitions.
struct Replay {
    items: Vec<Transition>,
    capacity: usize,
    next_slot: usize,
}

impl Replay {
    fn new(capacity: usize) -> Replay {
        Replay { items: Vec::with_capacity(capacity.min(1 << 20)), capacity, next_slot: 0 }
    }

    fn push(&mut self, tr: Transition) {
        if self.items.len() < self.capacity {
            self.items.push(tr);
        } else {
            self.items[self.next_slot] = tr;
            self.next_slot = (self.next_slot + 1) % self.capacity;
        }
    }
}

impl TrainReport {
    /// An episode ended with `outcome` and return `ret` (the last 20 returns are kept).
    fn episode_ended(&mut self, outcome: Option<&Outcome>, ret: f64) {
        self.episodes += 1;
        match outcome {
            Some(Outcome::Collision { .. }) => self.collisions += 1,
            Some(Outcome::Finished) => self.finished += 1,
            _ => {}
        }
        self.last_returns.push(ret);
        if self.last_returns.len() > 20 {
            self.last_returns.remove(0);
        }
    }
}

/// One gradient step on a minibatch `idx` of the buffer: the Huber loss of every member
/// against the target network (RPF: each member on its bootstrap mask), summed over the
/// members, each the mean over the batch.
fn learn_step(online: &mut QNet, target: &QNet, opt: &mut Adam, buffer: &[Transition], idx: &[usize], gamma: f64) {
    let n = idx.len();
    let xs = batch(&idx.iter().map(|&i| buffer[i].s).collect::<Vec<_>>());
    let xs2 = batch(&idx.iter().map(|&i| buffer[i].s2).collect::<Vec<_>>());
    let masked = online.members() > 1;
    let mut grads = Vec::with_capacity(online.members());
    for k in 0..online.members() {
        let next = target.member_q(k, &xs2);
        let (mut q, trace) = online.members[k].forward_traced(&xs);
        if let Some(p) = online.prior_q(k, &xs) {
            q += p;
        }
        let mut dq = DMatrix::zeros(q.nrows(), n);
        for (j, &i) in idx.iter().enumerate() {
            let t = &buffer[i];
            let best_next = next.column(j).max() as f64;
            let y = t.r as f64 + if t.done { 0.0 } else { gamma * best_next };
            let d = q[(t.a as usize, j)] as f64 - y;
            let mask = if masked { ((t.mask >> (k % 16)) & 1) as f64 } else { 1.0 };
            // The Huber loss's derivative: d within ±1, its sign beyond.
            dq[(t.a as usize, j)] = (d.clamp(-1.0, 1.0) * mask / n as f64) as f32;
        }
        grads.push(online.members[k].backward(&trace, &dq));
    }
    let mut nets: Vec<&mut crosswalk_learn::mlp::Mlp> = online.members.iter_mut().collect();
    opt.step(&mut nets, &grads);
}

pub fn train(
    spec: &TrainSpec,
    env: &mut LearnEnv,
    sim: &mut dyn Simulator,
    progress: &mut dyn FnMut(u64, &TrainReport),
) -> Result<(QNet, TrainReport), TrainError> {
    let net_spec = NetSpec {
        algo: spec.algo,
        obs_dim: OBS_DIM,
        hidden: spec.hidden,
        actions: 5,
        members: spec.members,
        prior_scale: spec.prior_scale,
        scenario: env.scenario.name.clone(),
        steps: spec.steps,
        crosswalk_version: env!("CARGO_PKG_VERSION").into(),
    };
    // The weights' draws apart from the exploration's (both from `spec.seed`).
    let mut online = QNet::new(net_spec.clone(), spec.seed ^ 0x9e37_79b9_7f4a_7c15);
    let mut target = online.clone();
    let mut opt = Adam::new(spec.lr);
    let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
    let mut buffer = Replay::new(spec.buffer);
    let mut report = TrainReport::default();
    let started = std::time::Instant::now();
    let mut episode_seed = spec.first_episode_seed;
    let mut s = env.reset(sim, episode_seed)?;
    let mut member = rng.random_range(0..spec.members);
    let mut ret = 0.0;
    for t in 0..spec.steps {
        let frac = (t as f64 / (spec.steps as f64 * spec.eps_fraction)).min(1.0);
        let eps = spec.eps_start + (spec.eps_end - spec.eps_start) * frac;
        let a = if rng.random_bool(eps.clamp(0.0, 1.0)) {
            rng.random_range(0..5u32)
        } else {
            greedy(&online, &s, (spec.algo == Algo::Rpf).then_some(member))
        };
        let r = env.step(sim, Action::from_index(a as u8).unwrap_or(Action::Idle))?;
        ret += r.reward as f64;
        let mask: u16 = if spec.members > 1 { rng.random::<u16>() | 1 } else { 1 };
        buffer.push(Transition { s, a, r: r.reward, s2: r.obs, done: r.done, mask });
        s = r.obs;
        if r.done {
            report.episode_ended(r.outcome.as_ref(), ret);
            ret = 0.0;
            episode_seed += 1;
            s = env.reset(sim, episode_seed)?;
            member = rng.random_range(0..spec.members);
        }
        if t >= spec.warmup && buffer.items.len() >= spec.batch {
            let idx: Vec<usize> = (0..spec.batch).map(|_| rng.random_range(0..buffer.items.len())).collect();
            learn_step(&mut online, &target, &mut opt, &buffer.items, &idx, spec.gamma);
        }
        if t % spec.target_every == 0 {
            target.copy_from(&online);
        }
        report.steps = t + 1;
        if t % 500 == 0 || t + 1 == spec.steps {
            report.seconds = started.elapsed().as_secs_f64();
            progress(t + 1, &report);
        }
    }
    report.seconds = started.elapsed().as_secs_f64();
    Ok((online, report))
}
