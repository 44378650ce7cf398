//! Replays the answers recorded in a session file, decision by decision.

use super::{DecisionInput, Pending, Policy, PolicyError, PolicyInfo, Proposal};
use crate::session::{read_session, Record};
use std::collections::HashMap;
use std::path::Path;

struct Recorded {
    step: u32,
    proposal: Proposal,
}

struct RecordedEpisode {
    /// Where the scenario was read from (a catalogue file or the user's TOML).
    source: String,
    pipelined: bool,
    schedule: Vec<Option<crosswalk_sim::scenario::Scheduled>>,
    decisions: Vec<Recorded>,
}

pub struct Replay {
    path: String,
    episodes: HashMap<(String, u64), RecordedEpisode>,
    current: Option<(String, u64)>,
}

impl Replay {
    pub fn load(path: &Path) -> Result<Replay, PolicyError> {
        let p = path.display().to_string();
        let records = read_session(path).map_err(|e| PolicyError::Replay { path: p.clone(), message: e.to_string() })?;
        let mut episodes: HashMap<(String, u64), RecordedEpisode> = HashMap::new();
        let mut key = None;
        for r in records {
            match r {
                Record::Header(h) => {
                    let k = (h.scenario.clone(), h.seed);
                    episodes.insert(
                        k.clone(),
                        RecordedEpisode {
                            source: h.scenario_source.clone(),
                            pipelined: h.pipelined,
                            schedule: h.schedule.clone(),
                            decisions: vec![],
                        },
                    );
                    key = Some(k);
                }
                Record::Decision(d) => {
                    let Some(ep) = key.as_ref().and_then(|k| episodes.get_mut(k)) else {
                        return Err(PolicyError::Replay { path: p, message: "decision before any header".into() });
                    };
                    ep.decisions.push(Recorded {
                        step: d.obs.step,
                        proposal: Proposal {
                            raw: d.raw_output.clone(),
                            decided: Some(d.parsed.clone()),
                            failure: d.failure.clone(),
                            prompt_tokens: d.prompt_tokens,
                            completion_tokens: d.completion_tokens,
                            cached_tokens: None,
                            cached: false,
                            latency_ms: None,
                            logprobs: None,
                            confidence: d.confidence.clone(),
                            served_again: false,
                        },
                    });
                }
                Record::Summary(_) | Record::Verdict(_) => {}
            }
        }
        if episodes.is_empty() {
            return Err(PolicyError::Replay { path: p, message: "no episode in the session".into() });
        }
        Ok(Replay { path: p, episodes, current: None })
    }

    /// The (scenario, seed) pairs the session holds.
    pub fn episodes(&self) -> Vec<(String, u64)> {
        let mut v: Vec<_> = self.episodes.keys().cloned().collect();
        v.sort();
        v
    }

    /// Where the session's scenario `name` was read from (its TOML file).
    pub fn source(&self, name: &str) -> Option<&str> {
        self.episodes.iter().find(|((n, _), _)| n == name).map(|(_, e)| e.source.as_str())
    }
}

impl Policy for Replay {
    fn info(&self) -> PolicyInfo {
        PolicyInfo {
            name: format!("replay:{}", self.path),
            backend: "replay".into(),
            model: None,
            parameters: serde_json::json!({ "session": self.path }),
        }
    }

    fn begin_episode(&mut self, scenario: &str, seed: u64) -> Result<(), PolicyError> {
        let key = (scenario.to_string(), seed);
        if !self.episodes.contains_key(&key) {
            let have: Vec<String> = self.episodes().iter().map(|(s, n)| format!("{s} seed {n}")).collect();
            return Err(PolicyError::Replay {
                path: self.path.clone(),
                message: format!("no recorded episode for {scenario} seed {seed}; the session has {}", have.join(", ")),
            });
        }
        self.current = Some(key);
        Ok(())
    }

    /// The recorded run's pipelining, so the replay applies answers at the same steps.
    fn pipelined(&self) -> bool {
        self.current.as_ref().and_then(|k| self.episodes.get(k)).is_some_and(|e| e.pipelined)
    }

    /// The recorded run's crossing starts: working them out again would replay the
    /// recorded reactions to the pedestrians in runs where they wait.
    fn recorded_schedule(&self) -> Option<Vec<Option<crosswalk_sim::scenario::Scheduled>>> {
        self.current.as_ref().and_then(|k| self.episodes.get(k)).map(|e| e.schedule.clone()).filter(|s| !s.is_empty())
    }

    fn request(&mut self, input: &DecisionInput) -> Result<Pending, PolicyError> {
        let path = self.path.clone();
        let Some(ep) = self.current.as_ref().and_then(|k| self.episodes.get(k)) else {
            return Err(PolicyError::Replay { path, message: "no episode started".into() });
        };
        match ep.decisions.get(input.index as usize) {
            Some(r) if r.step == input.obs.step => Ok(Pending::Ready(r.proposal.clone())),
            Some(r) => Err(PolicyError::Replay {
                path,
                message: format!(
                    "decision {} was recorded at step {} but the episode is at step {}: the run diverged",
                    input.index, r.step, input.obs.step
                ),
            }),
            // A pipelined run ends with one request in flight whose answer was never
            // applied, so never recorded.
            None if ep.pipelined && input.index as usize == ep.decisions.len() => {
                Ok(Pending::Ready(Proposal::failed(crosswalk_base::record::Cause::Unrecorded, "not applied in the recorded run")))
            }
            None => Err(PolicyError::Replay {
                path,
                message: format!("the session has {} decisions; the episode asks for decision {}", ep.decisions.len(), input.index + 1),
            }),
        }
    }
}
