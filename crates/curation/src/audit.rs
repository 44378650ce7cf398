//! Recorded sessions as steps for the curation screen (no simulator needed).

use super::{Origin, Step, Trails};
use crosswalk_base::metrics::Outcome;
use crosswalk_base::observe::Features;
use crosswalk_base::prompt::PromptSet;
use crosswalk_base::world::Road;
use crosswalk_decision::session::Record;
use crosswalk_memory::entry::{Label, NewEntry, Source};
use crosswalk_memory::{Bank, Retrieved};

/// The decision steps of a session, with each episode's outcome, the expert's view, and
/// the neighbours' entries from `bank` where it has them.
pub fn steps(records: &[Record], prompts: &PromptSet, bank: Option<&Bank>) -> (Road, Vec<Step>) {
    let mut road = Road::reference();
    let mut out: Vec<Step> = Vec::new();
    let mut episode_start = 0;
    let (mut scenario, mut seed, mut policy, mut model) = (String::new(), 0, String::new(), None);
    let mut ego_trail: Vec<(f64, f64)> = Vec::new();
    for r in records {
        match r {
            Record::Header(h) => {
                road = h.road.clone();
                scenario = h.scenario.clone();
                seed = h.seed;
                policy = h.policy.name.clone();
                model = h.policy.model.clone();
                episode_start = out.len();
                ego_trail.clear();
            }
            Record::Decision(d) => {
                let neighbours = d
                    .neighbours
                    .iter()
                    .map(|n| {
                        let entry = bank.and_then(|b| b.get(&n.id).ok()).unwrap_or_else(|| {
                            let f = Features::nothing(0.0);
                            NewEntry {
                                id: n.id.clone(),
                                now_ms: 0,
                                scenario: "".into(),
                                seed: 0,
                                step: 0,
                                features: f,
                                normalized: vec![0.0; 5],
                                scene: "(not in the open bank)".into(),
                                reasoning: "(not in the open bank)".into(),
                                action: crosswalk_base::action::Action::Idle,
                                label: Label::Good,
                                tags: vec![],
                                source: Source::Operator,
                            }
                            .entry()
                        });
                        Retrieved { entry, distance: n.distance, rank: n.rank, mirrored: n.mirrored }
                    })
                    .collect();
                ego_trail.push((d.obs.ego.x, d.obs.ego.y));
                let origin = Origin { scenario: scenario.clone(), seed, policy: policy.clone(), model: model.clone() };
                let trails = Trails { ego: ego_trail.iter().rev().take(10).rev().copied().collect(), pedestrians: vec![] };
                // The templates were checked when they loaded; a scene that still fails to
                // render shows (and would be stored) empty.
                let scene = Step::scene(prompts, &d.obs, &road).unwrap_or_default();
                out.push(Step::new(origin, d.as_ref().clone(), neighbours, trails, scene, &road));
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
