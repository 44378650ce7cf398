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
                            let f = Features { dx: 0.0, dy: 0.0, v_ego: 0.0, v_ped: 0.0, ttc: 10.0 };
                            new_entry(
                                n.id.clone(),
                                0,
                                "",
                                0,
                                0,
                                f,
                                [0.0; 5],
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
                out.push(Step {
                    scenario: scenario.clone(),
                    seed,
                    index: d.index,
                    expert: expert.choose(&obs, &road).0,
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
