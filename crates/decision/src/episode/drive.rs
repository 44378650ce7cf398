//! The one episode driver: every closed loop — run, batch, bank build, experiments, the
//! curation worker and the benchmarks — drives its episodes through [`drive_episode`],
//! and says what it does beside the loop with a [`Hook`]: it sees each answered decision
//! and returns the action to apply, and sees each step. The learning environment, which
//! is handed one action at a time, steps the same [`Episode`] core with
//! [`Episode::advance_to_decision`].

use super::{header, Advanced, Episode, EpisodeError, EpisodeResult, RunContext};
use crate::decide::{Answered, Asked, DecisionStep};
use crate::policy::{Pending, Policy, PolicyError, Proposal};
use crate::session::{Record, Recorder, Summary, SummaryWall};
use crosswalk_base::action::Action;
use crosswalk_base::metrics::{Outcome, PolicyStats};
use crosswalk_base::observe::Observation;
use crosswalk_sim::scenario::{PedestrianActor, Scheduled, Timing};
use crosswalk_sim::Simulator;
use std::ops::ControlFlow;
use std::time::Instant;

/// What a driven episode does with an answered decision.
pub enum Flow {
    /// Apply this action (the policy's, or one put in its place), then write these records
    /// after the decision's own (a verdict).
    Apply { action: Action, then: Vec<Record> },
    /// End the episode here, as truncated, without recording the decision.
    Stop,
}

impl Flow {
    /// Apply the policy's own action.
    pub fn policy(d: &Answered) -> Flow {
        Flow::Apply { action: d.parsed.action, then: vec![] }
    }
}

/// What a driver does beside the loop. Every method has a default that leaves the loop as
/// it is, so a hook says only what it changes.
pub trait Hook {
    /// A decision is about to be asked.
    fn asking(&mut self, _ep: &Episode) {}
    /// A decision's answer is in, at the step it is applied: what to do with it. `recorder`
    /// is the episode's own, for records that do not wait for the decision's.
    fn decided(&mut self, _ep: &Episode, d: &Answered, _recorder: &mut dyn Recorder) -> Result<Flow, EpisodeError> {
        Ok(Flow::policy(d))
    }
    /// The episode advanced one step and goes on; `Break` ends it here, as truncated.
    fn stepped(&mut self, _ep: &Episode) -> ControlFlow<()> {
        ControlFlow::Continue(())
    }
}

/// Decisions in a row that could not reach the model server before the episode ends as an
/// error (the server is gone; a slow answer, a timeout, does not count).
pub const SERVER_GONE: u32 = 5;

/// The hook that changes nothing: the policy drives.
pub struct PolicyDrives;

impl Hook for PolicyDrives {}

/// How the crossings that are timed to the ego start.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Crossings {
    /// Timed beforehand, by driving the episode up to each crossing line with the same
    /// policy (`schedule_crossings`), so a driver that does not react to a pedestrian meets
    /// it: batches, runs, bank builds, experiments.
    #[default]
    Scheduled,
    /// Each pedestrian watches the ego as the episode runs: a session whose actions come
    /// from an operator, who could not be asked the passes' decisions.
    Live,
}

/// How an episode is driven, beside its policy and recorder.
pub struct Drive<'h> {
    pub hook: &'h mut dyn Hook,
    pub crossings: Crossings,
    /// Pipelining, in place of the config's and the policy's choice.
    pub pipelined: Option<bool>,
}

impl<'h> Drive<'h> {
    /// Crossings scheduled, pipelining as the config and the policy choose.
    pub fn new(hook: &'h mut dyn Hook) -> Drive<'h> {
        Drive { hook, crossings: Crossings::Scheduled, pipelined: None }
    }
}

/// Where one leg of driving goes: to the end, or (a scheduling pass) to a crossing line.
struct Leg<'r> {
    recorder: &'r mut dyn Recorder,
    stats: &'r mut PolicyStats,
    memo: Option<&'r mut Memo>,
    /// Stop once the ego's front reaches this x.
    until: Option<f64>,
    pipelined: bool,
}

/// Drive an episode from its current state: ask, apply, advance, until it ends (or, with
/// `until`, until the ego's front reaches that x: then `Ok(None)`; past the decision limit,
/// which ends an episode as truncated, the ego then holds its last action without asking
/// the policy, since a crossing's start may come before the limit even when the ego reaches
/// its line after it). Answers go to `memo` when given.
fn drive(
    ctx: &RunContext,
    ep: &mut Episode,
    sim: &mut dyn Simulator,
    policy: &mut dyn Policy,
    hook: &mut dyn Hook,
    leg: Leg,
) -> Result<Option<Outcome>, EpisodeError> {
    let Leg { recorder, stats, mut memo, until, pipelined } = leg;
    let road = ep.road.clone();
    let decide = DecisionStep::new(ctx.config, ctx.prompts, ctx.memory, &road);
    let mut in_flight: Option<Asked> = None;
    let (mut requests, mut unreachable) = (0u32, 0u32);
    // Each answer that comes back is counted if it called a model, and kept in the memo if
    // there is one. Answers come back in request order, so a memo's position is the
    // request index.
    let came_back = |memo: &mut Option<&mut Memo>, stats: &mut PolicyStats, d: &Answered| {
        stats.model_calls += d.proposal.called() as u32;
        if let Some(m) = memo.as_deref_mut() {
            debug_assert_eq!(m.answers.len(), d.index as usize);
            m.answers.push((d.prompt.clone(), d.obs.clone(), d.proposal.clone()));
        }
    };
    let reached = |ep: &Episode| until.is_some_and(|x| ep.planner.ego.front_x() >= x);
    loop {
        if reached(ep) {
            if let Some(asked) = in_flight.take() {
                came_back(&mut memo, stats, &asked.wait());
            }
            return Ok(None);
        }
        let limited = ctx.config.episode.max_decisions.is_some_and(|n| ep.decisions >= n);
        if ep.decision_due() && limited && until.is_none() {
            return Ok(Some(Outcome::Truncated));
        }
        if ep.decision_due() && !limited {
            hook.asking(ep);
            // Pipelined, the answer in flight is applied now, and then the next request
            // goes out, reading the scene foreseen for when its own answer lands (the next
            // decision step): no answer acts on a scene half a second old.
            let due = if pipelined {
                in_flight.take()
            } else {
                requests += 1;
                Some(decide.ask(policy, requests - 1, ep.observe(), ep.unseen())?)
            };
            if let Some(asked) = due {
                let mut d = asked.wait();
                came_back(&mut memo, stats, &d);
                // A pipelined answer read the scene foreseen for now; where the scene came
                // otherwise (a pedestrian started or turned, someone came into view), it is
                // asked again from the scene as it is.
                let came = if pipelined { Some(ep.observe()) } else { None };
                if let Some(came) = came.filter(|came| d.obs.unforeseen(came).is_some()) {
                    d = decide.ask(policy, requests, came, ep.unseen())?.wait();
                    requests += 1;
                    came_back(&mut memo, stats, &d);
                    stats.asked_again += 1;
                }
                let (action, then) = match hook.decided(ep, &d, recorder)? {
                    Flow::Apply { action, then } => (action, then),
                    Flow::Stop => return Ok(Some(Outcome::Truncated)),
                };
                count(stats, &d);
                recorder.record(&Record::Decision(Box::new(d.record(ep.step, ep.planner.targets))))?;
                for r in &then {
                    recorder.record(r)?;
                }
                ep.count(&d.parsed, d.fallback_cause);
                ep.apply(action);
                unreachable = if d.fallback_cause == Some(crosswalk_base::record::Cause::Connection) { unreachable + 1 } else { 0 };
                if unreachable >= SERVER_GONE {
                    let last = d.proposal.failure.as_ref().map_or(String::new(), |f| f.message.clone());
                    return Err(EpisodeError::ServerGone { decisions: unreachable, last });
                }
            }
            if pipelined {
                let (obs, unseen) = ep.foreseen(ctx.config.episode.decision_every);
                in_flight = Some(decide.ask(policy, requests, obs, unseen)?);
                requests += 1;
            }
        }
        let mut stopped = |ep: &Episode| if reached(ep) { ControlFlow::Break(()) } else { hook.stepped(ep) };
        match ep.advance_to_decision(sim, &mut stopped)? {
            Advanced::Ended(outcome) => return Ok(Some(outcome)),
            Advanced::Due => {}
            Advanced::Stopped if reached(ep) => {}
            Advanced::Stopped => return Ok(Some(Outcome::Truncated)),
        }
    }
}

/// Answers a first pass gave, served again to the next pass as long as its prompts and
/// observations are the same: the passes that time the crossings and the episode itself
/// ask a model once for the decisions they share.
#[derive(Default)]
struct Memo {
    /// By request index: what the policy answered from — the prompt and the observation
    /// (a rule reads the latter; a chat layout's prompt need not name every pedestrian) —
    /// and its answer.
    answers: Vec<(crosswalk_base::prompt::Prompt, Observation, Proposal)>,
    /// Serving from `answers` (false once a prompt or an observation differed).
    serving: bool,
    /// Requests the passes sent to a model server.
    calls: u32,
}

struct Memoised<'p> {
    inner: &'p mut dyn Policy,
    memo: &'p mut Memo,
}

impl Policy for Memoised<'_> {
    fn info(&self) -> crate::policy::PolicyInfo {
        self.inner.info()
    }
    fn begin_episode(&mut self, scenario: &str, seed: u64) -> Result<(), PolicyError> {
        self.inner.begin_episode(scenario, seed)
    }
    fn request(&mut self, input: &crate::policy::DecisionInput) -> Result<Pending, PolicyError> {
        if self.memo.serving {
            match self.memo.answers.get(input.index as usize) {
                Some((prompt, obs, p)) if prompt == input.prompt && obs == input.obs => {
                    return Ok(Pending::Ready(Proposal { served_again: true, ..p.clone() }))
                }
                _ => self.memo.serving = false,
            }
        }
        self.inner.request(input)
    }
    fn pipelined(&self) -> bool {
        self.inner.pipelined()
    }
}

/// Time each crossing that is timed to the ego to the trajectory the ego drives while that
/// pedestrian waits at the kerb: in crossing order, run the episode with the earlier
/// crossings at their starts and this one and the later ones waiting, up to this one's
/// line; the ego's arrival there and its lateral position set the start. A driver that does
/// not react to a pedestrian drives the same trajectory when it does cross, so it meets it;
/// only reacting to it makes a difference. Yielding still starts a waiting crossing in the
/// episode itself, never in these passes.
fn schedule_crossings(
    ctx: &RunContext,
    seed: u64,
    actors: &[PedestrianActor],
    sim: &mut dyn Simulator,
    policy: &mut dyn Policy,
    memo: &mut Memo,
    pipeline: Option<bool>,
) -> Result<Vec<Option<Scheduled>>, EpisodeError> {
    let road = sim.road().clone();
    let mut order: Vec<usize> = (0..actors.len()).filter(|&i| actors[i].impact_timed()).collect();
    order.sort_by(|&a, &b| actors[a].plan.x.total_cmp(&actors[b].plan.x));
    let mut schedule: Vec<Option<Scheduled>> = vec![None; actors.len()];
    let mut pending: Vec<usize> = order.clone();
    for &i in &order {
        let mut ep = Episode::new(ctx.config, ctx.scenario, seed, &road);
        for (j, a) in ep.actors.iter_mut().enumerate() {
            if let Some(s) = schedule[j] {
                a.timing = Timing::Scheduled(s);
            } else if pending.contains(&j) {
                a.timing = Timing::Hold { yielding: false };
            }
        }
        memo.answers.clear();
        policy.begin_episode(&ctx.scenario.name, seed)?;
        ep.start(sim)?;
        let line = ep.actors[i].plan.x;
        let pipelined = pipelining(pipeline, ctx, policy);
        let mut stats = PolicyStats::default();
        let leg =
            Leg { recorder: &mut crate::session::NullRecorder, stats: &mut stats, memo: Some(&mut *memo), until: Some(line), pipelined };
        let ended = drive(ctx, &mut ep, sim, policy, &mut PolicyDrives, leg)?;
        memo.calls += stats.model_calls;
        // The front crossed the line this long before the step that found it there.
        let ego = ep.planner.ego;
        let late = if ego.speed > 0.05 { (ego.front_x() - line) / ego.speed } else { 0.0 };
        schedule[i] = if ended.is_none() { ep.actors[i].schedule_for(ep.time, late, ego.y) } else { None };
        pending.retain(|&j| j != i);
    }
    Ok(schedule)
}

/// Whether decisions are pipelined: the driver's override, else the config's, else the
/// policy's own default. The scheduling passes and the episode decide alike, so the
/// passes' answers can be served again.
fn pipelining(over: Option<bool>, ctx: &RunContext, policy: &dyn Policy) -> bool {
    over.or(ctx.config.episode.pipeline).unwrap_or_else(|| policy.pipelined())
}

/// Run one episode to its end with the policy driving; see [`drive_episode`].
pub fn run_episode(
    ctx: &RunContext,
    seed: u64,
    sim: &mut dyn Simulator,
    policy: &mut dyn Policy,
    recorder: &mut dyn Recorder,
) -> Result<EpisodeResult, EpisodeError> {
    drive_episode(ctx, seed, sim, policy, recorder, Drive::new(&mut PolicyDrives))
}

/// Run one episode to its end, recording header, decisions and summary. A simulator or
/// policy failure ends the episode with an `Error` outcome in the session and is returned
/// as the error, so the caller can restart what failed. A model that gives no usable
/// answer is not a failure: the decision falls back, with its cause recorded.
///
/// Crossings timed to the ego are scheduled first (`schedule_crossings`; a replayed
/// session brings its recorded schedule), by running the episode up to each crossing line
/// with the same policy; the answers those runs got are served again while the episode's
/// prompts match theirs. With [`Crossings::Live`] they are not: each starts as the episode
/// runs.
///
/// Pipelined, the request made at decision step k goes out at once and its answer is
/// applied at step k+1, while the answer to step k-1 is applied now: the model works while
/// the current action executes (and two requests can share a server's parallel slots).
pub fn drive_episode(
    ctx: &RunContext,
    seed: u64,
    sim: &mut dyn Simulator,
    policy: &mut dyn Policy,
    recorder: &mut dyn Recorder,
    how: Drive,
) -> Result<EpisodeResult, EpisodeError> {
    let started = Instant::now();
    let road = sim.road().clone();
    let mut ep = Episode::new(ctx.config, ctx.scenario, seed, &road);
    let mut stats = PolicyStats::default();
    let result = (|| -> Result<Outcome, EpisodeError> {
        let mut memo = Memo::default();
        if how.crossings == Crossings::Scheduled && ep.has_timed_crossings() {
            policy.begin_episode(&ctx.scenario.name, seed)?;
            let schedule = match policy.recorded_schedule() {
                Some(s) => s,
                None => schedule_crossings(ctx, seed, &ep.actors, sim, policy, &mut memo, how.pipelined)?,
            };
            for (a, s) in ep.actors.iter_mut().zip(schedule) {
                if a.impact_timed() {
                    a.timing = match s {
                        Some(s) => Timing::Scheduled(s),
                        None => Timing::Hold { yielding: true },
                    };
                }
            }
        }
        memo.serving = !memo.answers.is_empty();
        stats.model_calls += memo.calls;
        let mut policy = Memoised { inner: policy, memo: &mut memo };
        policy.begin_episode(&ctx.scenario.name, seed)?;
        let pipelined = pipelining(how.pipelined, ctx, &policy);
        recorder.record(&Record::Header(Box::new(header(ctx, &ep, &policy, pipelined, sim))))?;
        ep.start(sim)?;
        let leg = Leg { recorder: &mut *recorder, stats: &mut stats, memo: None, until: None, pipelined };
        let outcome = drive(ctx, &mut ep, sim, &mut policy, how.hook, leg)?;
        Ok(outcome.expect("an episode driven without a line ends with an outcome"))
    })();
    let elapsed_ms = started.elapsed().as_secs_f64() * 1e3;
    let (outcome, err) = match result {
        Ok(o) => (o, None),
        Err(e) => (Outcome::Error { message: e.to_string() }, Some(e)),
    };
    ep.stop(outcome.clone());
    let metrics = ep.metrics(&outcome);
    recorder.record(&Record::Summary(Box::new(Summary {
        outcome: outcome.clone(),
        metrics: metrics.clone(),
        wall: SummaryWall { elapsed_ms, policy: stats.clone() },
    })))?;
    match err {
        Some(e) => Err(e),
        None => Ok(EpisodeResult { outcome, metrics, policy: stats, elapsed_ms }),
    }
}

/// Count one answered decision.
fn count(stats: &mut PolicyStats, d: &Answered) {
    stats.latencies_ms.push(d.latency_ms());
    stats.waited_ms.push(d.waited_ms);
    stats.prompt_tokens.extend(d.proposal.prompt_tokens);
    stats.completion_tokens.extend(d.proposal.completion_tokens);
    stats.cache_hits += d.proposal.cached as u32;
    stats.confidences.extend(d.confidence.as_ref().map(|c| c.chosen));
}
