//! Recorded sessions as steps for the curation screen (no simulator needed).

use super::Step;
use crate::config::Config;
use crate::memory::entry::{new_entry, Label, Source};
use crate::memory::{Bank, Retrieved};
use crate::metrics::Outcome;
use crate::observe::Features;
use crate::parser::parse;
use crate::policy::Expert;
use crate::prompt::PromptSet;
use crate::session::Record;
use crate::world::Road;

/// The decision steps of a session, with each episode's outcome, the expert's view, and
/// the neighbours' entries from `bank` where it has them.
pub fn steps(records: &[Record], prompts: &PromptSet, bank: Option<&Bank>) -> (Road, Vec<Step>) {
    let expert = Expert::default();
    let mut road = Road::reference();
    let mut config = Config::default();
    let mut out: Vec<Step> = Vec::new();
    let mut episode_start = 0;
    let (mut scenario, mut seed, mut policy, mut model) = (String::new(), 0, String::new(), None);
    let mut ego_trail: Vec<(f64, f64)> = Vec::new();
    for r in records {
        match r {
            Record::Header(h) => {
                road = h.road.clone();
                config = h.config.clone();
                scenario = h.scenario.clone();
                seed = h.seed;
                policy = h.policy.name.clone();
                model = h.policy.model.clone();
                episode_start = out.len();
                ego_trail.clear();
            }
            Record::Decision(d) => {
                let obs = d.observation(config.ego.speed_limit);
                let neighbours = d
                    .neighbours
                    .iter()
                    .map(|n| {
                        let entry = bank.and_then(|b| b.get(&n.id).ok()).unwrap_or_else(|| {
                            let f = Features::nothing(0.0);
                            new_entry(
                                n.id.clone(),
                                0,
                                "",
                                0,
                                0,
                                f,
                                vec![0.0; 5],
                                "(not in the open bank)".into(),
                                "(not in the open bank)".into(),
                                crate::action::Action::Idle,
                                Label::Good,
                                vec![],
                                Source::Operator,
                            )
                        });
                        Retrieved { entry, distance: n.distance, rank: n.rank }
                    })
                    .collect();
                let scene = prompts.scene(&obs, road.road_lane_range()).map(|s| s.trim().to_string()).unwrap_or_default();
                ego_trail.push((d.ego.x, d.ego.y));
                let (expert_action, expert_reasoning) = expert.choose(&obs, &road);
                out.push(Step {
                    scenario: scenario.clone(),
                    seed,
                    index: d.index,
                    expert: expert_action,
                    expert_reasoning,
                    obs,
                    prompt: d.prompt.clone(),
                    scene,
                    neighbours,
                    raw: d.raw_output.clone(),
                    parsed: parse(&d.raw_output),
                    failure: d.failure.as_ref().map(|f| format!("{}: {}", f.cause, f.message)),
                    latency_ms: d.wall.latency_ms,
                    policy: policy.clone(),
                    model: model.clone(),
                    ego_trail: ego_trail.iter().rev().take(10).rev().copied().collect(),
                    ped_trails: vec![],
                    unseen: d.unseen.clone(),
                    outcome: None,
                });
            }
            Record::Summary(s) => {
                for st in &mut out[episode_start..] {
                    st.outcome = Some(s.outcome.clone());
                }
            }
            Record::Verdict(_) => {}
        }
    }
    for st in &mut out {
        if st.outcome.is_none() {
            st.outcome = Some(Outcome::Truncated);
        }
    }
    (road, out)
}

/// The steps of a batch's audit queue (`audit --results DIR`): every queued episode's
/// decision steps, one after the other, and where each episode's are, opens and stands.
pub fn queue_steps(
    dir: &std::path::Path,
    queued: &[crate::review::Queued],
    reviewed: &crate::review::Reviewed,
    prompts: &PromptSet,
    bank: Option<&Bank>,
) -> Result<(Road, Vec<Step>, super::Queue), crate::review::ReviewError> {
    let mut road = Road::reference();
    let mut all = Vec::new();
    let mut queue = super::Queue::default();
    for q in queued {
        let records = crate::review::session_records(dir, &q.session)?;
        let (r, steps) = self::steps(&records, prompts, bank);
        if steps.is_empty() {
            continue;
        }
        road = r;
        let critical = crate::review::critical_decision(&records).unwrap_or(0).min(steps.len() - 1);
        queue.items.push(super::QueueItem {
            session: q.session.clone(),
            why: q.why(),
            first: all.len(),
            len: steps.len(),
            critical: all.len() + critical,
            reviewed: reviewed.contains(&q.session),
        });
        all.extend(steps);
    }
    Ok((road, all, queue))
}
