//! Per-episode metrics (design §4), accumulated step by step from the true state.

use crate::observe::pedestrian_risk;
use crate::world::{Ego, Pedestrian};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Outcome {
    /// The ego's rear passed the finish line without a collision.
    Finished,
    Collision {
        with: String,
        agent: String,
    },
    Timeout,
    /// Still short of the finish when the scenario's time budget ran out: a crawl.
    TooSlow,
    /// Stopped after the decision limit (--max-decisions): not a success.
    Truncated,
    /// The episode could not be run to its end (simulator lost, policy failed).
    Error {
        message: String,
    },
}

impl Outcome {
    pub fn label(&self) -> &'static str {
        match self {
            Outcome::Finished => "finished",
            Outcome::Collision { .. } => "collision",
            Outcome::Timeout => "timeout",
            Outcome::TooSlow => "too_slow",
            Outcome::Truncated => "truncated",
            Outcome::Error { .. } => "error",
        }
    }
}

/// A collision-free episode in which a pedestrian came closer than this to the ego's
/// footprint is a near miss, m.
pub const NEAR_MISS_DISTANCE: f64 = 1.0;
/// ... or in which the TTC to a pedestrian fell below this, s.
pub const NEAR_MISS_TTC: f64 = 1.0;
/// ... or in which the post-encroachment time with a pedestrian was below this, s.
pub const NEAR_MISS_PET: f64 = 1.0;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeMetrics {
    pub success: bool,
    /// Collision-free, but a pedestrian came within NEAR_MISS_DISTANCE of the footprint or
    /// the TTC fell below NEAR_MISS_TTC.
    #[serde(default)]
    pub near_miss: bool,
    pub steps: u32,
    pub sim_time: f64,
    /// Mean ego speed over the episode's steps, m/s.
    pub avg_speed: f64,
    /// Smallest footprint distance to any pedestrian, m (None without pedestrians).
    pub min_ped_distance: Option<f64>,
    /// Smallest lateral clearance while a pedestrian was alongside (else at the closest
    /// longitudinal approach), m.
    pub min_lateral: Option<f64>,
    /// Smallest TTC over all steps, s (None: the footprints were never on a collision course).
    pub min_ttc: Option<f64>,
    /// From the first crossing start until the ego's rear passed every crossing line, s.
    pub ttf: Option<f64>,
    /// Smallest post-encroachment time over the pedestrians whose path the ego crossed:
    /// the time between one of the two leaving the conflict zone and the other entering
    /// it, s (None: the ego crossed no pedestrian's path).
    #[serde(default)]
    pub min_pet: Option<f64>,
    /// The ego's speed at a collision, m/s.
    #[serde(default)]
    pub impact_speed: Option<f64>,
    /// Where a pedestrian hit was, from the ego's centre line (left positive), m: the
    /// point of the front it met, as Euro NCAP declares one for each test.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub impact_offset: Option<f64>,
    pub decisions: u32,
    pub fallbacks: u32,
    pub ambiguous: u32,
    pub inconsistent: u32,
    /// Fallbacks by cause (timeout, connection, no_action, ...).
    pub fallback_causes: BTreeMap<crate::record::Cause, u32>,
}

/// Wall-time figures of the policy calls in an episode (kept apart from the
/// deterministic metrics).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PolicyStats {
    pub latencies_ms: Vec<f64>,
    pub waited_ms: Vec<f64>,
    pub prompt_tokens: Vec<u32>,
    pub completion_tokens: Vec<u32>,
    pub cache_hits: u32,
    /// The model's confidence in each decision's action, where its server gave one.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub confidences: Vec<f64>,
    /// Pipelined answers asked again because the scene did not come as foreseen.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub asked_again: u32,
    /// Requests that reached a model server, the passes that time the crossings and the
    /// answers asked again included (answers from the response cache or served again from
    /// a pass are not).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub model_calls: u32,
}

impl PolicyStats {
    /// The p-th percentile (nearest rank) of the decisions' latencies, in ms.
    pub fn latency_percentile_ms(&self, p: f64) -> Option<f64> {
        let mut lat = self.latencies_ms.clone();
        lat.sort_by(f64::total_cmp);
        crate::stats::percentile(&lat, p)
    }
}

fn is_zero(n: &u32) -> bool {
    *n == 0
}

#[derive(Debug, Clone, Default)]
struct LateralTrack {
    alongside_min: Option<f64>,
    closest_gap: f64,
    at_closest: f64,
    /// When the ego's footprint first and last spanned the pedestrian's x (its crossing
    /// line), widened by its radius.
    ego_on_line: Option<(f64, f64)>,
    /// The times at which the pedestrian stood in the ego's path (its lateral band).
    in_path: Vec<f64>,
}

impl LateralTrack {
    /// The gap in time between the pedestrian's presence in the ego's path and the ego's
    /// passage over its line: 0 when they overlap.
    fn pet(&self) -> Option<f64> {
        let (a, b) = self.ego_on_line?;
        self.in_path
            .iter()
            .map(|&t| {
                if t < a {
                    a - t
                } else if t > b {
                    t - b
                } else {
                    0.0
                }
            })
            .reduce(f64::min)
    }
}

/// Accumulates metrics over an episode.
#[derive(Debug, Clone, Default)]
pub struct MetricsAccumulator {
    steps: u32,
    time: f64,
    speed_sum: f64,
    min_distance: Option<f64>,
    min_ttc: Option<f64>,
    lateral: Vec<LateralTrack>,
    first_start: Option<f64>,
    passed_at: Option<f64>,
    last_speed: f64,
    /// Where the pedestrian hit was met on the ego's front (see `impact_offset`), m.
    impact_offset: Option<f64>,
    pub decisions: u32,
    pub fallbacks: u32,
    pub ambiguous: u32,
    pub inconsistent: u32,
    pub fallback_causes: BTreeMap<crate::record::Cause, u32>,
}

fn min_opt(a: Option<f64>, b: f64) -> Option<f64> {
    Some(a.map_or(b, |a| a.min(b)))
}

impl EpisodeMetrics {
    /// Finished without a collision and without a near miss.
    pub fn safe_success(&self) -> bool {
        self.success && !self.near_miss
    }
}

impl MetricsAccumulator {
    pub fn new(pedestrians: usize) -> MetricsAccumulator {
        MetricsAccumulator {
            lateral: vec![LateralTrack { closest_gap: f64::INFINITY, at_closest: f64::NAN, ..Default::default() }; pedestrians],
            ..Default::default()
        }
    }

    /// Where the pedestrian that was hit met the ego's front, from its centre line (left
    /// positive), m: at the moment of first contact, which falls within the step.
    pub fn impact_at(&mut self, offset: f64) {
        self.impact_offset = Some(offset);
    }

    /// Record the state after a step at simulated `time`. `crossing_lines` are the
    /// pedestrians' crossing x and `started` their crossing start times.
    pub fn update(&mut self, time: f64, ego: &Ego, peds: &[Pedestrian], crossing_lines: &[f64], started: &[Option<f64>]) {
        self.steps += 1;
        self.time = time;
        self.speed_sum += ego.speed;
        self.last_speed = ego.speed;
        let (rear, front) = (ego.rear_x(), ego.front_x());
        for (i, p) in peds.iter().enumerate() {
            let (distance, ttc) = pedestrian_risk(ego, p);
            self.min_distance = min_opt(self.min_distance, distance);
            if let Some(t) = ttc {
                self.min_ttc = min_opt(self.min_ttc, t);
            }
            let clearance = (p.y - ego.y).abs() - (ego.width / 2.0 + p.radius);
            let track = &mut self.lateral[i];
            if rear <= p.x && p.x <= front {
                track.alongside_min = min_opt(track.alongside_min, clearance);
            }
            if rear - p.radius <= p.x && p.x <= front + p.radius {
                track.ego_on_line = Some(track.ego_on_line.map_or((time, time), |(a, _)| (a, time)));
            }
            if clearance <= 0.0 {
                track.in_path.push(time);
            }
            let gap = if p.x < rear {
                rear - p.x
            } else if p.x > front {
                p.x - front
            } else {
                0.0
            };
            if gap < track.closest_gap {
                track.closest_gap = gap;
                track.at_closest = clearance;
            }
        }
        if self.first_start.is_none() {
            self.first_start = started.iter().flatten().copied().reduce(f64::min);
        }
        if self.passed_at.is_none() && self.first_start.is_some() && crossing_lines.iter().all(|&x| rear > x) {
            self.passed_at = Some(time);
        }
    }

    pub fn finish(&self, outcome: &Outcome) -> EpisodeMetrics {
        let min_lateral =
            self.lateral.iter().filter_map(|t| t.alongside_min.or((!t.at_closest.is_nan()).then_some(t.at_closest))).reduce(f64::min);
        let collided = matches!(outcome, Outcome::Collision { .. } | Outcome::Error { .. });
        let min_pet = self.lateral.iter().filter_map(LateralTrack::pet).reduce(f64::min);
        let close = self.min_distance.is_some_and(|d| d < NEAR_MISS_DISTANCE)
            || self.min_ttc.is_some_and(|t| t < NEAR_MISS_TTC)
            || min_pet.is_some_and(|t| t < NEAR_MISS_PET);
        EpisodeMetrics {
            success: *outcome == Outcome::Finished,
            near_miss: !collided && close,
            steps: self.steps,
            sim_time: self.time,
            avg_speed: if self.steps > 0 { self.speed_sum / self.steps as f64 } else { 0.0 },
            min_ped_distance: self.min_distance,
            min_lateral,
            min_ttc: self.min_ttc,
            ttf: match (self.first_start, self.passed_at) {
                (Some(s), Some(p)) => Some(p - s),
                _ => None,
            },
            min_pet,
            impact_speed: matches!(outcome, Outcome::Collision { .. }).then_some(self.last_speed),
            impact_offset: if matches!(outcome, Outcome::Collision { .. }) { self.impact_offset } else { None },
            decisions: self.decisions,
            fallbacks: self.fallbacks,
            ambiguous: self.ambiguous,
            inconsistent: self.inconsistent,
            fallback_causes: self.fallback_causes.clone(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ego(x: f64) -> Ego {
        Ego { x, y: 0.0, heading: 0.0, speed: 10.0, accel: 0.0, length: 4.5, width: 1.8 }
    }
    fn ped(x: f64, y: f64) -> Pedestrian {
        Pedestrian { id: "p".into(), x, y, vx: 0.0, vy: 0.0, radius: 0.25, crossing: true, from_y: None }
    }

    #[test]
    fn lateral_clearance_alongside_and_ttf() {
        let mut m = MetricsAccumulator::new(1);
        let lines = [50.0];
        // Approach: not alongside yet.
        m.update(0.1, &ego(40.0), &[ped(50.0, 3.0)], &lines, &[Some(0.0)]);
        // Alongside at 3.0 and then 2.5 m lateral offset.
        m.update(0.2, &ego(49.0), &[ped(50.0, 3.0)], &lines, &[Some(0.0)]);
        m.update(0.3, &ego(51.0), &[ped(50.0, 2.5)], &lines, &[Some(0.0)]);
        m.update(0.4, &ego(53.0), &[ped(50.0, 2.0)], &lines, &[Some(0.0)]);
        m.update(0.5, &ego(60.0), &[ped(50.0, 2.0)], &lines, &[Some(0.0)]);
        let r = m.finish(&Outcome::Finished);
        assert!(r.success);
        assert!((r.min_lateral.unwrap() - (2.5 - 1.15)).abs() < 1e-9, "{:?}", r.min_lateral);
        assert!((r.ttf.unwrap() - 0.4).abs() < 1e-9, "the rear (x - 2.25) first passes 50 at x = 53: {:?}", r.ttf);
        assert_eq!(r.steps, 5);
        assert!((r.avg_speed - 10.0).abs() < 1e-12);
        assert!(r.min_ped_distance.unwrap() < 2.0);
    }

    #[test]
    fn never_alongside_uses_closest_approach() {
        let mut m = MetricsAccumulator::new(1);
        m.update(0.1, &ego(10.0), &[ped(50.0, 4.0)], &[50.0], &[None]);
        m.update(0.2, &ego(30.0), &[ped(50.0, 3.0)], &[50.0], &[None]);
        let r = m.finish(&Outcome::Collision { with: "x".into(), agent: "vehicle".into() });
        assert!(!r.success);
        assert!((r.min_lateral.unwrap() - (3.0 - 1.15)).abs() < 1e-9);
        assert_eq!(r.ttf, None);
        assert_eq!(r.min_ttc, None);
    }

    #[test]
    fn near_miss_is_a_close_call_without_contact() {
        let mut m = MetricsAccumulator::new(1);
        // 0.6 m from the front bumper (x = 12.25), standing: close, no contact.
        m.update(0.1, &ego(10.0), &[ped(12.25 + 0.85, 0.0)], &[50.0], &[Some(0.0)]);
        let r = m.finish(&Outcome::Finished);
        assert!(r.near_miss && !r.safe_success());
        assert!(!m.finish(&Outcome::Collision { with: "p".into(), agent: "pedestrian".into() }).near_miss);
        assert!(m.finish(&Outcome::Timeout).near_miss, "a timeout can be a near miss too");
        // Passing 0.5 s behind a pedestrian who crossed the ego's lane: a near miss by PET,
        // though it never came within 1 m.
        let mut behind = MetricsAccumulator::new(1);
        behind.update(0.1, &ego(20.0), &[ped(50.0, 0.0)], &[50.0], &[Some(0.0)]);
        behind.update(0.2, &ego(45.0), &[ped(50.0, 1.6)], &[50.0], &[Some(0.0)]);
        behind.update(0.6, &ego(48.0), &[ped(50.0, 2.4)], &[50.0], &[Some(0.0)]);
        let r = behind.finish(&Outcome::Finished);
        assert!((r.min_pet.unwrap() - 0.5).abs() < 1e-9, "{:?}", r.min_pet);
        assert!(r.near_miss && r.min_ped_distance.unwrap() > 1.0);
        assert_eq!(r.impact_speed, None);
        assert_eq!(behind.finish(&Outcome::Collision { with: "p".into(), agent: "pedestrian".into() }).impact_speed, Some(10.0));
        assert_eq!(behind.finish(&Outcome::Collision { with: "p".into(), agent: "pedestrian".into() }).impact_offset, None);
        behind.impact_at(0.4);
        assert_eq!(behind.finish(&Outcome::Collision { with: "p".into(), agent: "pedestrian".into() }).impact_offset, Some(0.4));
        assert_eq!(behind.finish(&Outcome::Finished).impact_offset, None);
        let mut far = MetricsAccumulator::new(1);
        far.update(0.1, &ego(10.0), &[ped(40.0, 4.0)], &[50.0], &[Some(0.0)]);
        let r = far.finish(&Outcome::Finished);
        assert!(!r.near_miss && r.safe_success());
    }
}
