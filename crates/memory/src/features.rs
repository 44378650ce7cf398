//! Normalisation and weighting of the memory key (`observe::key`): each number mapped to
//! [0, 1] by its range, scaled by its weight, and the lateral weight raised when the query
//! is near conflict. Every feature's range and weight is here, in `[memory.features]`.

use crate::entry::Label;
use crosswalk_base::error::BadInput;
use crosswalk_base::observe::key::{
    ABSENT_LEAD_SPEED, CONFLICT_NAMES, FEATURE_NAMES, LANE_GAP_CAP, LEAD_GAP, OCCLUDER_AHEAD, OCCLUDER_GAP,
};
use crosswalk_base::observe::{Features, Key, Observation, TTC_CAP};
use serde::{Deserialize, Serialize};

/// One feature's range (mapped to [0, 1], values outside clamped) and weight.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FeatureSpec {
    pub range: [f64; 2],
    pub weight: f64,
}

const fn spec(lo: f64, hi: f64, weight: f64) -> FeatureSpec {
    FeatureSpec { range: [lo, hi], weight }
}

/// The range and weight of every feature of the scene key (the paper key uses the first
/// five). A table given in the config replaces that feature's defaults.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FeatureTable {
    /// The critical pedestrian's gap ahead of the ego's front, m.
    pub dx: FeatureSpec,
    /// Its lateral offset, m (positive: left).
    pub dy: FeatureSpec,
    pub v_ego: FeatureSpec,
    /// Its lateral speed toward the ego's path, m/s.
    pub v_ped: FeatureSpec,
    pub ttc: FeatureSpec,
    /// 0 none, 1 along, 2 waiting, 3 crossing, 4 stopped, 5 back, 6 leaving.
    pub phase: FeatureSpec,
    /// The nearest sight-blocking vehicle's rear end ahead of the ego's front, m.
    pub occluder_ahead: FeatureSpec,
    /// The gap between its side and the ego's, m.
    pub occluder_gap: FeatureSpec,
    /// Bumper-to-bumper gap to the lead vehicle, m.
    pub lead_gap: FeatureSpec,
    /// The ego's speed minus the lead's, m/s.
    pub lead_closing: FeatureSpec,
    /// The second pedestrian's dx, dy, lateral speed toward the ego's path and phase.
    pub dx2: FeatureSpec,
    pub dy2: FeatureSpec,
    pub v_ped2: FeatureSpec,
    pub phase2: FeatureSpec,
    /// Other pedestrians in view ahead.
    pub others: FeatureSpec,
}

impl Default for FeatureTable {
    fn default() -> Self {
        FeatureTable {
            dx: spec(-10.0, 60.0, 1.0),
            dy: spec(-8.0, 8.0, 1.5),
            v_ego: spec(0.0, 15.0, 0.8),
            v_ped: spec(-2.0, 2.0, 0.8),
            ttc: spec(0.0, 10.0, 1.2),
            phase: spec(0.0, 6.0, 1.2),
            occluder_ahead: spec(-10.0, OCCLUDER_AHEAD, 1.0),
            occluder_gap: spec(0.0, OCCLUDER_GAP, 0.6),
            lead_gap: spec(0.0, LEAD_GAP, 1.0),
            lead_closing: spec(-5.0, 10.0, 0.8),
            dx2: spec(-10.0, 60.0, 0.8),
            dy2: spec(-8.0, 8.0, 1.0),
            v_ped2: spec(-2.0, 2.0, 0.6),
            phase2: spec(0.0, 6.0, 0.8),
            others: spec(0.0, 3.0, 0.4),
        }
    }
}

impl FeatureTable {
    /// In vector order (`observe::key::FEATURE_NAMES`).
    pub fn all(&self) -> [&FeatureSpec; 15] {
        [
            &self.dx,
            &self.dy,
            &self.v_ego,
            &self.v_ped,
            &self.ttc,
            &self.phase,
            &self.occluder_ahead,
            &self.occluder_gap,
            &self.lead_gap,
            &self.lead_closing,
            &self.dx2,
            &self.dy2,
            &self.v_ped2,
            &self.phase2,
            &self.others,
        ]
    }
}

/// The range and weight of every number of the conflict key (`observe::key::CONFLICT_NAMES`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ConflictTable {
    /// The critical pedestrian's phase, one-hot (no pedestrian is a phase of its own): two
    /// phases lie `√2 × weight` apart.
    pub no_pedestrian: FeatureSpec,
    pub along: FeatureSpec,
    pub waiting: FeatureSpec,
    pub crossing: FeatureSpec,
    pub stopped: FeatureSpec,
    pub back: FeatureSpec,
    pub leaving: FeatureSpec,
    /// Its gap ahead of the ego's front, m.
    pub dx: FeatureSpec,
    /// Its distance from the ego's centre line, either side, m.
    pub lateral: FeatureSpec,
    /// Its lateral speed toward the ego's path, m/s.
    pub v_ped: FeatureSpec,
    /// Its time to reach the ego's centre line at that speed, s.
    pub t_ped: FeatureSpec,
    /// The ego's speed: light, because `knn` reads the neighbours' actions as bounds on the
    /// speed wanted and compares them with the ego's own.
    pub v_ego: FeatureSpec,
    /// The nearest sight-blocking vehicle's rear end ahead of the ego's front, m, and the
    /// gap between its side and the ego's, m.
    pub occluder_ahead: FeatureSpec,
    pub occluder_gap: FeatureSpec,
    /// Bumper-to-bumper gap to the lead vehicle, m, and its speed, m/s.
    pub lead_gap: FeatureSpec,
    pub lead_speed: FeatureSpec,
    /// The second pedestrian's gap, distance from the path, speed toward it and time to it.
    pub dx2: FeatureSpec,
    pub lateral2: FeatureSpec,
    pub v_ped2: FeatureSpec,
    pub t_ped2: FeatureSpec,
    /// Other pedestrians in view ahead.
    pub others: FeatureSpec,
    /// With a lead, the room in the adjacent lanes: the free gap ahead of the ego and
    /// behind it in the lane to its left and to its right, m (free without a lead).
    pub left_ahead: FeatureSpec,
    pub left_behind: FeatureSpec,
    pub right_ahead: FeatureSpec,
    pub right_behind: FeatureSpec,
    /// With a lead, the ego's heading against the road, rad: a lane change under way.
    pub heading: FeatureSpec,
}

impl Default for ConflictTable {
    fn default() -> Self {
        let phase = spec(0.0, 1.0, 0.7);
        ConflictTable {
            no_pedestrian: phase,
            along: phase,
            waiting: phase,
            crossing: phase,
            stopped: phase,
            back: phase,
            leaving: phase,
            dx: spec(-10.0, 60.0, 1.0),
            lateral: spec(0.0, 8.0, 1.0),
            v_ped: spec(-2.0, 2.0, 0.8),
            t_ped: spec(0.0, TTC_CAP, 1.0),
            v_ego: spec(0.0, 15.0, 0.3),
            occluder_ahead: spec(-10.0, OCCLUDER_AHEAD, 1.0),
            occluder_gap: spec(0.0, OCCLUDER_GAP, 0.6),
            lead_gap: spec(0.0, LEAD_GAP, 1.0),
            lead_speed: spec(0.0, ABSENT_LEAD_SPEED, 0.6),
            dx2: spec(-10.0, 60.0, 0.6),
            lateral2: spec(0.0, 8.0, 0.6),
            v_ped2: spec(-2.0, 2.0, 0.4),
            t_ped2: spec(0.0, TTC_CAP, 0.6),
            others: spec(0.0, 3.0, 0.3),
            left_ahead: spec(0.0, LANE_GAP_CAP, 0.8),
            left_behind: spec(0.0, LANE_GAP_CAP, 0.8),
            right_ahead: spec(0.0, LANE_GAP_CAP, 0.8),
            right_behind: spec(0.0, LANE_GAP_CAP, 0.8),
            heading: spec(-0.3, 0.3, 1.0),
        }
    }
}

impl ConflictTable {
    /// In vector order (`observe::key::CONFLICT_NAMES`).
    pub fn all(&self) -> [&FeatureSpec; 26] {
        [
            &self.no_pedestrian,
            &self.along,
            &self.waiting,
            &self.crossing,
            &self.stopped,
            &self.back,
            &self.leaving,
            &self.dx,
            &self.lateral,
            &self.v_ped,
            &self.t_ped,
            &self.v_ego,
            &self.occluder_ahead,
            &self.occluder_gap,
            &self.lead_gap,
            &self.lead_speed,
            &self.dx2,
            &self.lateral2,
            &self.v_ped2,
            &self.t_ped2,
            &self.others,
            &self.left_ahead,
            &self.left_behind,
            &self.right_ahead,
            &self.right_behind,
            &self.heading,
        ]
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MemoryConfig {
    /// `conflict` (default): the scene around the conflict point, side- and speed-free
    /// but for the ego's speed, retrieved at every step; `scene`: everything a driver acts
    /// on, retrieved whenever any of it is present; `paper`: the reference's five numbers,
    /// retrieved while a pedestrian crosses.
    pub key: Key,
    /// Neighbours per query: what `knn` votes over.
    pub k: usize,
    /// Of those, the nearest this many are the prompt's examples.
    pub prompt_examples: usize,
    /// The scene and paper keys' ranges and weights.
    pub features: FeatureTable,
    /// The conflict key's ranges and weights.
    pub conflict: ConflictTable,
    /// The lateral (dy) weight is multiplied by this when the query is near conflict...
    pub conflict_lateral_factor: f64,
    /// ... that is, TTC below this (s) ...
    pub conflict_ttc: f64,
    /// ... or |dy| below this (m).
    pub conflict_dy: f64,
    /// Entries with these labels are never retrieved.
    pub excluded_labels: Vec<Label>,
    /// `bank build` drops a step closer than this (weighted distance) to a kept entry with
    /// the same action; `bank check` calls such entries near-duplicates.
    pub dedup_distance: f64,
    /// The conflict key also retrieves each entry's mirror image (left and right swapped,
    /// a turn the other way; `Features::mirrored`): a lane change a bank holds to one side
    /// teaches the other side too. The other keys keep a pedestrian's side and never do.
    pub mirror: bool,
}

impl Default for MemoryConfig {
    fn default() -> Self {
        MemoryConfig {
            key: Key::Conflict,
            k: 5,
            prompt_examples: 3,
            features: FeatureTable::default(),
            conflict: ConflictTable::default(),
            conflict_lateral_factor: 2.0,
            conflict_ttc: 3.0,
            conflict_dy: 2.0,
            excluded_labels: vec![Label::Unsafe],
            dedup_distance: 0.05,
            mirror: true,
        }
    }
}

impl MemoryConfig {
    /// The reference's configuration: the paper key, default ranges and weights.
    pub fn paper() -> MemoryConfig {
        MemoryConfig { key: Key::Paper, k: 3, ..MemoryConfig::default() }
    }

    pub fn validate(&self) -> Result<(), BadInput> {
        if self.k == 0 || self.k > 20 {
            return Err(BadInput("memory.k must be in 1..=20".into()));
        }
        if self.prompt_examples > self.k {
            return Err(BadInput(format!("memory.prompt_examples ({}) cannot exceed memory.k ({})", self.prompt_examples, self.k)));
        }
        let tables = FEATURE_NAMES.iter().zip(self.features.all()).map(|(n, s)| ("features", *n, s));
        for (table, name, s) in tables.chain(CONFLICT_NAMES.iter().zip(self.conflict.all()).map(|(n, s)| ("conflict", *n, s))) {
            let [lo, hi] = s.range;
            if lo.is_nan() || hi.is_nan() || lo >= hi {
                return Err(BadInput(format!("memory.{table}.{name}.range: low {lo} must be below high {hi}")));
            }
            if !(s.weight > 0.0 && s.weight.is_finite()) {
                return Err(BadInput(format!("memory.{table}.{name}.weight must be positive, not {}", s.weight)));
            }
        }
        if !(self.conflict_lateral_factor > 0.0 && self.conflict_lateral_factor.is_finite()) {
            return Err(BadInput("memory.conflict_lateral_factor must be positive".into()));
        }
        Ok(())
    }

    /// Number of dimensions of the key in force.
    pub fn dims(&self) -> usize {
        self.key.dims()
    }

    /// The key this config retrieves with at a step (None: nothing to remember).
    pub fn query(&self, obs: &Observation) -> Option<Features> {
        obs.memory_features(self.key)
    }

    /// The ranges and weights of the key in force, in vector order.
    pub fn specs(&self) -> Vec<&FeatureSpec> {
        match self.key {
            Key::Conflict => self.conflict.all().to_vec(),
            Key::Scene | Key::Paper => self.features.all()[..self.key.dims()].to_vec(),
        }
    }

    /// Features mapped to [0, 1] by the fixed ranges (clamped), in the key's dimension.
    pub fn normalize(&self, f: &Features) -> Vec<f64> {
        let specs = self.specs();
        f.vector(self.key)
            .into_iter()
            .zip(specs)
            .map(|(v, s)| {
                let [lo, hi] = s.range;
                ((v - lo) / (hi - lo)).clamp(0.0, 1.0)
            })
            .collect()
    }

    /// The reference's rule for raising the lateral weight (the paper and scene keys; the
    /// conflict key holds the time to the path instead).
    pub fn near_conflict(&self, f: &Features) -> bool {
        self.key != Key::Conflict && f.phase.is_some() && (f.ttc < self.conflict_ttc || f.dy.abs() < self.conflict_dy)
    }

    /// A normalised vector scaled by the weights (lateral raised when `conflict`), so that
    /// Euclidean distance between scaled vectors is the weighted distance.
    pub fn scale(&self, normalized: &[f64], conflict: bool) -> Vec<f64> {
        let specs = self.specs();
        normalized
            .iter()
            .zip(specs)
            .enumerate()
            .map(|(i, (v, s))| v * if i == 1 && conflict { s.weight * self.conflict_lateral_factor } else { s.weight })
            .collect()
    }

    /// Weighted distance between two normalised vectors, with the query's conflict rule.
    pub fn distance(&self, query: &[f64], other: &[f64], conflict: bool) -> f64 {
        let (a, b) = (self.scale(query, conflict), self.scale(other, conflict));
        a.iter().zip(&b).map(|(x, y)| (x - y) * (x - y)).sum::<f64>().sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn f(dx: f64, dy: f64, ttc: f64) -> Features {
        Features::pedestrian(dx, dy, 7.5, 0.0, ttc)
    }

    #[test]
    fn normalizes_into_unit_range() {
        let c = MemoryConfig { key: Key::Scene, ..MemoryConfig::default() };
        let n = c.normalize(&f(25.0, 0.0, 5.0));
        assert!((n[0] - 0.5).abs() < 1e-12 && (n[1] - 0.5).abs() < 1e-12 && (n[2] - 0.5).abs() < 1e-12);
        assert!((n[4] - 0.5).abs() < 1e-12);
        let n = c.normalize(&f(500.0, -50.0, 99.0));
        assert_eq!((n[0], n[1], n[4]), (1.0, 0.0, 1.0));
    }

    #[test]
    fn lateral_weight_doubles_near_conflict() {
        let c = MemoryConfig { key: Key::Scene, ..MemoryConfig::default() };
        assert!(c.near_conflict(&f(30.0, 5.0, 2.0)));
        assert!(c.near_conflict(&f(30.0, 1.0, 9.0)));
        assert!(!c.near_conflict(&f(30.0, 5.0, 9.0)));
        let a = c.normalize(&f(20.0, 0.0, 5.0));
        let b = c.normalize(&f(20.0, 1.6, 5.0));
        let far = c.distance(&a, &b, false);
        let near = c.distance(&a, &b, true);
        assert!((near / far - 2.0).abs() < 1e-9, "{near} {far}");
        assert!((far - 0.1 * 1.5).abs() < 1e-9);
    }

    #[test]
    fn the_conflict_key_is_side_free_and_one_hot() {
        let c = MemoryConfig::default();
        assert_eq!(c.key, Key::Conflict);
        // The same pedestrian mirrored to the other side is the same scene.
        let left = Features::pedestrian(20.0, 3.0, 8.0, 1.0, 4.0);
        let right = Features::pedestrian(20.0, -3.0, 8.0, 1.0, 4.0);
        assert_eq!(c.normalize(&left), c.normalize(&right));
        // Phases are one-hot: any two lie equally far apart.
        let at = |p| c.normalize(&Features { phase: Some(p), ..left });
        let d = |a: &[f64], b: &[f64]| c.distance(a, b, false);
        let (w, x, s) = (
            at(crosswalk_base::observe::Phase::Waiting),
            at(crosswalk_base::observe::Phase::Crossing),
            at(crosswalk_base::observe::Phase::Back),
        );
        assert!((d(&w, &x) - d(&x, &s)).abs() < 1e-12 && d(&w, &x) > 0.9);
        // The time to reach the ego's path: 3 m less its half width at 1 m/s.
        assert!((c.normalize(&left)[10] - (3.0 - crosswalk_base::observe::key::PATH_HALF_WIDTH) / 10.0).abs() < 1e-12);
        // The empty road has a key of its own, apart from any pedestrian.
        let empty = c.normalize(&Features::nothing(8.0));
        assert_eq!(empty.len(), c.dims());
        assert!(d(&empty, &c.normalize(&left)) > 1.0);
    }

    #[test]
    fn bad_config_is_refused() {
        let c = MemoryConfig { k: 0, ..MemoryConfig::default() };
        assert!(c.validate().is_err());
        let mut c = MemoryConfig::default();
        c.features.v_ego.range = [5.0, 5.0];
        assert!(c.validate().unwrap_err().0.contains("features.v_ego.range"));
        let mut c = MemoryConfig::default();
        c.features.lead_gap.weight = 0.0;
        assert!(c.validate().unwrap_err().0.contains("features.lead_gap.weight"));
        let mut c = MemoryConfig::default();
        c.conflict.t_ped.range = [3.0, 1.0];
        assert!(c.validate().unwrap_err().0.contains("memory.conflict.t_ped.range"));
    }
}
