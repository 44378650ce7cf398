//! Normalisation and weighting of the feature vector [dx, dy, v_ego, v_ped, TTC]
//! (design §5): fixed ranges to [0, 1], per-feature weights, and the lateral weight raised
//! when the query is near conflict.

use super::entry::Label;
use crate::error::BadInput;
use crate::observe::Features;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MemoryConfig {
    /// Neighbours per query.
    pub k: usize,
    /// [low, high] of dx, dy, v_ego, v_ped, TTC.
    pub ranges: [[f64; 2]; 5],
    pub weights: [f64; 5],
    /// The lateral (dy) weight is multiplied by this when the query is near conflict...
    pub conflict_lateral_factor: f64,
    /// ... that is, TTC below this (s) ...
    pub conflict_ttc: f64,
    /// ... or |dy| below this (m).
    pub conflict_dy: f64,
    /// Entries with these labels are never retrieved.
    pub excluded_labels: Vec<Label>,
    /// `bank build` drops a step closer than this (weighted distance) to a kept entry.
    pub dedup_distance: f64,
}

impl Default for MemoryConfig {
    fn default() -> Self {
        MemoryConfig {
            k: 3,
            ranges: [[-10.0, 60.0], [-8.0, 8.0], [0.0, 15.0], [-2.0, 2.0], [0.0, 10.0]],
            weights: [1.0, 1.5, 0.8, 0.8, 1.2],
            conflict_lateral_factor: 2.0,
            conflict_ttc: 3.0,
            conflict_dy: 2.0,
            excluded_labels: vec![Label::Unsafe],
            dedup_distance: 0.05,
        }
    }
}

impl MemoryConfig {
    pub fn validate(&self) -> Result<(), BadInput> {
        if self.k == 0 || self.k > 20 {
            return Err(BadInput("memory.k must be in 1..=20".into()));
        }
        for (i, [lo, hi]) in self.ranges.iter().enumerate() {
            if lo.is_nan() || hi.is_nan() || lo >= hi {
                return Err(BadInput(format!("memory.ranges[{i}]: low {lo} must be below high {hi}")));
            }
        }
        if self.weights.iter().chain([&self.conflict_lateral_factor]).any(|w| !(*w > 0.0 && w.is_finite())) {
            return Err(BadInput("memory.weights and memory.conflict_lateral_factor must be positive".into()));
        }
        Ok(())
    }

    /// Features mapped to [0, 1] by the fixed ranges (clamped).
    pub fn normalize(&self, f: &Features) -> [f64; 5] {
        let raw = f.as_array();
        let mut out = [0.0; 5];
        for i in 0..5 {
            let [lo, hi] = self.ranges[i];
            out[i] = ((raw[i] - lo) / (hi - lo)).clamp(0.0, 1.0);
        }
        out
    }

    pub fn near_conflict(&self, f: &Features) -> bool {
        f.ttc < self.conflict_ttc || f.dy.abs() < self.conflict_dy
    }

    /// A normalised vector scaled by the weights (lateral raised when `conflict`), so that
    /// Euclidean distance between scaled vectors is the weighted distance.
    pub fn scale(&self, normalized: &[f64; 5], conflict: bool) -> [f64; 5] {
        let mut out = [0.0; 5];
        for i in 0..5 {
            let w = if i == 1 && conflict { self.weights[i] * self.conflict_lateral_factor } else { self.weights[i] };
            out[i] = normalized[i] * w;
        }
        out
    }

    /// Weighted distance between two normalised vectors, with the query's conflict rule.
    pub fn distance(&self, query: &[f64; 5], other: &[f64; 5], conflict: bool) -> f64 {
        let (a, b) = (self.scale(query, conflict), self.scale(other, conflict));
        a.iter().zip(&b).map(|(x, y)| (x - y) * (x - y)).sum::<f64>().sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn f(dx: f64, dy: f64, ttc: f64) -> Features {
        Features { dx, dy, v_ego: 7.5, v_ped: 0.0, ttc }
    }

    #[test]
    fn normalizes_into_unit_range() {
        let c = MemoryConfig::default();
        let n = c.normalize(&f(25.0, 0.0, 5.0));
        assert!((n[0] - 0.5).abs() < 1e-12 && (n[1] - 0.5).abs() < 1e-12 && (n[2] - 0.5).abs() < 1e-12);
        assert!((n[4] - 0.5).abs() < 1e-12);
        let n = c.normalize(&f(500.0, -50.0, 99.0));
        assert_eq!((n[0], n[1], n[4]), (1.0, 0.0, 1.0));
    }

    #[test]
    fn lateral_weight_doubles_near_conflict() {
        let c = MemoryConfig::default();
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
    fn bad_config_is_refused() {
        let c = MemoryConfig { k: 0, ..MemoryConfig::default() };
        assert!(c.validate().is_err());
        let mut c = MemoryConfig::default();
        c.ranges[2] = [5.0, 5.0];
        assert!(c.validate().unwrap_err().0.contains("ranges[2]"));
    }
}
