//! The kNN index: kiddo k-d trees over the normalised vectors, one scaled by the base
//! weights and one with the lateral weight raised, so a query uses the tree its own
//! conflict rule selects and gets exact weighted distances. The trees' fixed dimension
//! follows the key (5 for the paper's; the scene and conflict keys' widths are their
//! names' counts, as `Key::dims` says).

use crate::features::MemoryConfig;
use crosswalk_base::observe::key::{CONFLICT_NAMES, FEATURE_NAMES};
use crosswalk_base::observe::{Features, Key};
use kiddo::{MutableKdTree, SquaredEuclidean};
use std::collections::HashMap;
use std::num::NonZero;

/// The two trees of one dimension.
struct Trees<const K: usize> {
    base: MutableKdTree<f64, K>,
    conflict: MutableKdTree<f64, K>,
}

/// A vector as a tree's point: exactly the tree's width (a longer vector is a bug, not
/// numbers to drop).
fn point<const K: usize>(v: &[f64]) -> [f64; K] {
    let mut p = [0.0; K];
    p.copy_from_slice(v);
    p
}

impl<const K: usize> Trees<K> {
    fn new() -> Self {
        Trees { base: MutableKdTree::default(), conflict: MutableKdTree::default() }
    }

    fn tree(&self, conflict: bool) -> &MutableKdTree<f64, K> {
        if conflict {
            &self.conflict
        } else {
            &self.base
        }
    }

    /// Add to both trees, or to neither (false: a tree refused it).
    fn add(&mut self, base: &[f64], conflict: &[f64], slot: u32) -> bool {
        let a = self.base.add(&point(base), slot);
        let b = self.conflict.add(&point(conflict), slot);
        if a.is_err() || b.is_err() {
            if a.is_ok() {
                self.base.remove(&point(base), slot);
            }
            if b.is_ok() {
                self.conflict.remove(&point(conflict), slot);
            }
            return false;
        }
        true
    }

    fn remove(&mut self, base: &[f64], conflict: &[f64], slot: u32) {
        self.base.remove(&point(base), slot);
        self.conflict.remove(&point(conflict), slot);
    }

    fn nearest(&self, q: &[f64], conflict: bool, k: NonZero<usize>) -> Vec<(u32, f64)> {
        let tree = self.tree(conflict);
        if tree.size() == 0 {
            return vec![];
        }
        tree.query(&point(q)).nearest_n::<SquaredEuclidean<f64>>(k).execute().into_iter().map(|r| (r.item, r.distance.sqrt())).collect()
    }
}

enum Forest {
    Paper(Trees<5>),
    Scene(Trees<{ FEATURE_NAMES.len() }>),
    Conflict(Trees<{ CONFLICT_NAMES.len() }>),
}

impl Forest {
    fn new(key: Key) -> Forest {
        match key {
            Key::Paper => Forest::Paper(Trees::new()),
            Key::Scene => Forest::Scene(Trees::new()),
            Key::Conflict => Forest::Conflict(Trees::new()),
        }
    }
}

/// One retrieved entry of `Index::query_sided`.
#[derive(Debug, Clone, PartialEq)]
pub struct Hit {
    pub id: String,
    pub distance: f64,
    /// Its mirror image is what lies near the query.
    pub mirrored: bool,
}

pub struct Index {
    cfg: MemoryConfig,
    trees: Forest,
    /// slot → (id, normalised vector); None when removed.
    slots: Vec<Option<(String, Vec<f64>)>>,
    by_id: HashMap<String, u32>,
    /// Points a tree refused (too many identical points for one leaf): scanned linearly.
    overflow: Vec<u32>,
}

impl Index {
    pub fn new(cfg: &MemoryConfig) -> Index {
        Index { cfg: cfg.clone(), trees: Forest::new(cfg.key), slots: Vec::new(), by_id: HashMap::new(), overflow: Vec::new() }
    }

    pub fn len(&self) -> usize {
        self.by_id.len()
    }

    pub fn is_empty(&self) -> bool {
        self.by_id.is_empty()
    }

    pub fn contains(&self, id: &str) -> bool {
        self.by_id.contains_key(id)
    }

    /// Add (or replace) an entry's vector.
    pub fn insert(&mut self, id: &str, features: &Features) {
        self.remove(id);
        let n = self.cfg.normalize(features);
        let slot = self.slots.len() as u32;
        let (base, conflict) = (self.cfg.scale(&n, false), self.cfg.scale(&n, true));
        let added = match &mut self.trees {
            Forest::Paper(t) => t.add(&base, &conflict, slot),
            Forest::Scene(t) => t.add(&base, &conflict, slot),
            Forest::Conflict(t) => t.add(&base, &conflict, slot),
        };
        if !added {
            self.overflow.push(slot);
        }
        self.slots.push(Some((id.to_string(), n)));
        self.by_id.insert(id.to_string(), slot);
    }

    pub fn remove(&mut self, id: &str) {
        let Some(slot) = self.by_id.remove(id) else { return };
        if let Some((_, n)) = self.slots[slot as usize].take() {
            if let Some(i) = self.overflow.iter().position(|s| *s == slot) {
                self.overflow.swap_remove(i);
            } else {
                let (base, conflict) = (self.cfg.scale(&n, false), self.cfg.scale(&n, true));
                match &mut self.trees {
                    Forest::Paper(t) => t.remove(&base, &conflict, slot),
                    Forest::Scene(t) => t.remove(&base, &conflict, slot),
                    Forest::Conflict(t) => t.remove(&base, &conflict, slot),
                }
            }
        }
    }

    /// The k nearest as `query` finds them, and with `memory.mirror` (the conflict key)
    /// the entries whose mirror image lies near: each hit says which (`Hit::mirrored`).
    /// The mirror of an entry near the query is the entry near the query's mirror, as the
    /// left and right lanes' ranges and weights are alike. An entry is one neighbour: where
    /// both it and its mirror image lie among the nearest (an entry that is its own mirror
    /// image, with no lead or equal rooms, lies as near both ways), the nearer stands.
    pub fn query_sided(&self, features: &Features, k: usize) -> Vec<Hit> {
        let mut hits: Vec<Hit> = self.query(features, k).into_iter().map(|(id, distance)| Hit { id, distance, mirrored: false }).collect();
        if let Some(m) = features.mirrored().filter(|_| self.cfg.mirror && self.cfg.key == Key::Conflict) {
            hits.extend(self.query(&m, k).into_iter().map(|(id, distance)| Hit { id, distance, mirrored: true }));
            // Stable: at equal distance the entry itself ranks before a mirror image.
            hits.sort_by(|a, b| a.distance.total_cmp(&b.distance));
            let mut seen = std::collections::HashSet::new();
            hits.retain(|h| seen.insert(h.id.clone()));
            hits.truncate(k);
        }
        hits
    }

    /// The k nearest (id, weighted distance), nearest first.
    pub fn query(&self, features: &Features, k: usize) -> Vec<(String, f64)> {
        if self.is_empty() || k == 0 {
            return vec![];
        }
        let conflict = self.cfg.near_conflict(features);
        let q = self.cfg.normalize(features);
        let scaled = self.cfg.scale(&q, conflict);
        let k = NonZero::new(k).expect("k > 0");
        let mut hits = match &self.trees {
            Forest::Paper(t) => t.nearest(&scaled, conflict, k),
            Forest::Scene(t) => t.nearest(&scaled, conflict, k),
            Forest::Conflict(t) => t.nearest(&scaled, conflict, k),
        };
        for &slot in &self.overflow {
            if let Some((_, n)) = &self.slots[slot as usize] {
                hits.push((slot, self.cfg.distance(&q, n, conflict)));
            }
        }
        // Ties broken by insertion order, so results are deterministic.
        hits.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
        hits.truncate(k.get());
        hits.into_iter().filter_map(|(slot, d)| self.slots[slot as usize].as_ref().map(|(id, _)| (id.clone(), d))).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn f(dx: f64, dy: f64, v: f64, vp: f64, ttc: f64) -> Features {
        Features::pedestrian(dx, dy, v, vp, ttc)
    }

    /// Brute force over the same vectors.
    fn brute(cfg: &MemoryConfig, items: &[(String, Features)], q: &Features, k: usize) -> Vec<(String, f64)> {
        let conflict = cfg.near_conflict(q);
        let qn = cfg.normalize(q);
        let mut v: Vec<(String, f64)> = items.iter().map(|(id, f)| (id.clone(), cfg.distance(&qn, &cfg.normalize(f), conflict))).collect();
        v.sort_by(|a, b| a.1.total_cmp(&b.1));
        v.truncate(k);
        v
    }

    /// Every number of each key reaches its tree: the adjacent lanes' room, the conflict
    /// key's last four, once fell off a tree of 21, and knn could not tell a free lane
    /// beside a slow lead from a blocked one.
    #[test]
    fn the_trees_hold_every_number_of_the_key() {
        use crosswalk_base::observe::key::{LaneGap, Lead};
        let cfg = MemoryConfig::default();
        assert_eq!(cfg.dims(), 26);
        let behind_lead = |left: f64, right: f64| Features {
            lead: Some(Lead {
                gap: 8.0,
                closing: 0.7,
                left: LaneGap { ahead: left, behind: 40.0 },
                right: LaneGap { ahead: right, behind: 40.0 },
                heading: 0.0,
            }),
            ..Features::nothing(3.5)
        };
        let items: Vec<(String, Features)> = [(0.0, 12.0), (5.0, 0.0), (20.0, 0.0), (0.0, 0.0), (40.0, 40.0)]
            .iter()
            .map(|&(l, r)| (format!("l{l}-r{r}"), behind_lead(l, r)))
            .collect();
        let mut idx = Index::new(&cfg);
        for (id, f) in &items {
            idx.insert(id, f);
        }
        let q = behind_lead(4.8, 0.0);
        let got = idx.query(&q, 5);
        let want = brute(&cfg, &items, &q, 5);
        assert_eq!(got.iter().map(|(id, _)| id.clone()).collect::<Vec<_>>(), want.iter().map(|(id, _)| id.clone()).collect::<Vec<_>>());
        for ((_, a), (_, b)) in got.iter().zip(&want) {
            assert!((a - b).abs() < 1e-9, "index {a} against brute force {b}");
        }
        assert_eq!(got[0].0, "l5-r0", "the free lane on the same side is nearest");
        assert!(got.iter().find(|(id, _)| id == "l0-r12").unwrap().1 > 0.2, "a mirror image is far: {got:?}");
    }

    /// A lane change the bank holds to one side is found, mirrored, for the other side; the
    /// mirror image's distance is the entry's own distance from the query's mirror image.
    #[test]
    fn a_sided_query_also_finds_the_mirror_images() {
        use crosswalk_base::observe::key::{LaneGap, Lead};
        let behind_lead = |left: f64, right: f64, heading: f64| Features {
            lead: Some(Lead {
                left: LaneGap { ahead: left, behind: 40.0 },
                right: LaneGap { ahead: right, behind: 40.0 },
                heading,
                ..Lead::new(8.0, 0.7)
            }),
            ..Features::nothing(3.5)
        };
        let cfg = MemoryConfig::default();
        assert!(cfg.mirror, "on by default");
        let mut idx = Index::new(&cfg);
        // Turned right from the leftmost lane; kept the lane with both sides blocked.
        idx.insert("right-from-left", &behind_lead(0.0, 30.0, 0.0));
        idx.insert("blocked", &behind_lead(3.0, 3.0, 0.0));
        // In the rightmost lane with the left one free: the mirror image of the first.
        let q = behind_lead(30.0, 0.0, 0.0);
        let hits = idx.query_sided(&q, 2);
        assert_eq!(hits[0], Hit { id: "right-from-left".into(), distance: 0.0, mirrored: true });
        assert!(!hits[1].mirrored && hits[1].id == "blocked", "{hits:?}");
        assert!(idx.query(&q, 2).iter().all(|(_, d)| *d > 0.5), "unmirrored, nothing is near: {:?}", idx.query(&q, 2));
        // Mid-change to the left, the heading mirrors too.
        let changing = behind_lead(0.0, 30.0, 0.1);
        idx.insert("changing", &changing);
        let m = changing.mirrored().unwrap();
        let hit = idx.query_sided(&m, 1).remove(0);
        assert_eq!((hit.id.as_str(), hit.distance, hit.mirrored), ("changing", 0.0, true));
        let want = cfg.distance(&cfg.normalize(&q), &cfg.normalize(&behind_lead(30.0, 0.0, -0.1)), false);
        let got = idx.query_sided(&q, 3).into_iter().find(|h| h.id == "changing" && h.mirrored).unwrap().distance;
        assert!((got - want).abs() < 1e-12, "{got} against {want}");
        // An entry is one neighbour: "blocked", its own mirror image, lies as near the
        // query as its mirror; it comes once, as itself.
        let all = idx.query_sided(&q, 6);
        assert_eq!(all.len(), 3, "{all:?}");
        assert_eq!(all.iter().filter(|h| h.id == "blocked").map(|h| h.mirrored).collect::<Vec<_>>(), [false]);
        // A symmetric query has no mirror image of its own: each entry once. Off, none.
        let sym = idx.query_sided(&behind_lead(3.0, 3.0, 0.0), 3);
        assert!(sym.iter().all(|h| !h.mirrored), "{sym:?}");
        let off = Index { cfg: MemoryConfig { mirror: false, ..cfg.clone() }, ..idx };
        assert!(off.query_sided(&q, 3).iter().all(|h| !h.mirrored));
    }

    #[test]
    fn matches_brute_force_with_and_without_conflict() {
        for cfg in [MemoryConfig::default(), MemoryConfig::paper(), MemoryConfig { key: Key::Scene, ..MemoryConfig::default() }] {
            brute_force_agrees(&cfg);
        }
    }

    #[test]
    fn the_scene_key_tells_apart_what_the_paper_key_cannot() {
        // The same pedestrian numbers, once waiting at the kerb and once crossing; once
        // with a parked car ahead.
        let crossing = f(25.0, -5.0, 8.0, 0.0, 10.0);
        let waiting = Features { phase: Some(crosswalk_base::observe::Phase::Waiting), ..crossing };
        let occluded = Features { occluder: Some(crosswalk_base::observe::Occluder { ahead: 5.0, gap: 0.5 }), ..crossing };
        for (cfg, apart) in [
            (MemoryConfig::default(), true),
            (MemoryConfig { key: Key::Scene, ..MemoryConfig::default() }, true),
            (MemoryConfig::paper(), false),
        ] {
            let mut idx = Index::new(&cfg);
            idx.insert("crossing", &crossing);
            idx.insert("waiting", &waiting);
            idx.insert("occluded", &occluded);
            let d = |q: &Features| idx.query(q, 3).into_iter().map(|(_, d)| d).collect::<Vec<_>>();
            assert_eq!(d(&waiting)[0], 0.0);
            assert_eq!(d(&waiting)[1] > 0.1, apart, "{:?} under {:?}", d(&waiting), cfg.key);
            assert_eq!(d(&occluded)[1] > 0.1, apart, "{:?} under {:?}", d(&occluded), cfg.key);
        }
    }

    fn brute_force_agrees(cfg: &MemoryConfig) {
        let cfg = cfg.clone();
        let mut idx = Index::new(&cfg);
        let mut items = Vec::new();
        let mut x = 7u64;
        let mut rnd = || {
            x = x.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (x >> 11) as f64 / (1u64 << 53) as f64
        };
        for i in 0..500 {
            let feat = f(rnd() * 70.0 - 10.0, rnd() * 16.0 - 8.0, rnd() * 15.0, rnd() * 4.0 - 2.0, rnd() * 10.0);
            idx.insert(&format!("e{i}"), &feat);
            items.push((format!("e{i}"), feat));
        }
        for q in [f(20.0, 0.5, 8.0, 1.0, 2.0), f(40.0, 6.0, 10.0, 0.0, 9.0), f(-5.0, -7.0, 1.0, -1.0, 10.0)] {
            let got = idx.query(&q, 3);
            let want = brute(&cfg, &items, &q, 3);
            assert_eq!(got.len(), 3);
            for (g, w) in got.iter().zip(&want) {
                assert!((g.1 - w.1).abs() < 1e-9, "{got:?} vs {want:?}");
            }
        }
    }

    #[test]
    fn remove_replace_and_identical_points() {
        let cfg = MemoryConfig::default();
        let mut idx = Index::new(&cfg);
        let same = f(10.0, 1.0, 5.0, 0.5, 3.0);
        for i in 0..200 {
            idx.insert(&format!("dup{i}"), &same);
        }
        assert_eq!(idx.len(), 200);
        let got = idx.query(&same, 3);
        assert_eq!(got.iter().map(|g| g.0.as_str()).collect::<Vec<_>>(), ["dup0", "dup1", "dup2"]);
        idx.remove("dup0");
        idx.remove("dup1");
        assert_eq!(idx.query(&same, 1)[0].0, "dup2");
        idx.insert("dup2", &f(50.0, -7.0, 14.0, -2.0, 10.0));
        assert_eq!(idx.len(), 198);
        assert_ne!(idx.query(&same, 1)[0].0, "dup2", "replaced vector moved away");
    }
}
