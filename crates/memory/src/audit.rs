//! Checking a bank against itself, with no simulator: leave-one-out (what an entry's own
//! neighbours would decide in its place, with `knn`'s vote), near-duplicates, and Hart's
//! condensation (the subset that still decides every entry as the whole bank does).
//! `bank check` and `bank condense` print and write what this returns.

use crate::entry::Entry;
use crate::features::MemoryConfig;
use crate::index::Index;
use crate::retrieved::as_retrieved;
use crate::vote::{lane_gaps, no_more_room, side, speed_vote, wanted_range, Query, Voter};
use crosswalk_base::action::Action;
use crosswalk_base::observe::Features;
use serde::Serialize;

/// Why an entry is suspect.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "reason", rename_all = "snake_case")]
pub enum Reason {
    /// Its own neighbours, without it, decide otherwise, by more than one action's speed
    /// change (`violation`, m/s) away from its label.
    Contradicted { neighbours_say: Action, wanted_speed: f64, violation: f64 },
    /// The expert, in the scene the entry's key describes, acts otherwise.
    ExpertDisagrees { expert: Action },
    /// Another entry lies within the dedup distance with the same action.
    NearDuplicate { of: String, distance: f64 },
    /// The results folder's episodes never retrieved it.
    NeverRetrieved,
}

impl Reason {
    pub fn describe(&self) -> String {
        match self {
            Reason::Contradicted { neighbours_say, wanted_speed, violation } => {
                format!("its neighbours {} (they want {wanted_speed:.1} m/s; {violation:.1} m/s off its label)", neighbours_say.name())
            }
            Reason::ExpertDisagrees { expert } => format!("the expert would {} there", expert.name()),
            Reason::NearDuplicate { of, distance } => {
                format!("near-duplicate of {of} ({distance:.3} away; it alone decides this scene the same)")
            }
            Reason::NeverRetrieved => "never retrieved by the results' episodes".into(),
        }
    }
}

/// How far the speed `w` the neighbours want lies from what `action` at speed `v` says,
/// m/s (0: it agrees).
pub fn violation(action: Action, v: f64, w: f64, step: f64) -> f64 {
    let half = step / 2.0;
    match action {
        Action::Accelerate => ((v + half) - w).max(0.0),
        Action::Decelerate => (w - (v - half)).max(0.0),
        Action::Idle => ((w - v).abs() - half).max(0.0),
        // A turn is a choice of its own: contradicted by a speed vote at all.
        Action::TurnLeft | Action::TurnRight => f64::INFINITY,
    }
}

/// The `k` nearest entries of `index` to `f` as voters, leaving out the entry `skip`.
fn voters(
    index: &Index,
    entries: &[Entry],
    by_id: &std::collections::HashMap<&str, usize>,
    f: &Features,
    k: usize,
    skip: Option<&str>,
) -> Vec<Voter> {
    // Leaving an entry out leaves out its mirror image too: up to two hits to skip.
    index
        .query_sided(f, k + 2 * skip.is_some() as usize)
        .into_iter()
        .filter(|h| Some(h.id.as_str()) != skip)
        .take(k)
        .filter_map(|h| {
            by_id.get(h.id.as_str()).map(|&i| {
                let (f, action) = as_retrieved(&entries[i].features, entries[i].current().action, h.mirrored);
                Voter::new(&f, action, h.distance)
            })
        })
        .collect()
}

/// The vote of an entry's `k` nearest others, in its place: the action, the wanted speed
/// (None: no neighbour spoke of speed; a turn has no speed), and the voters.
fn vote_without(
    index: &Index,
    entries: &[Entry],
    by_id: &std::collections::HashMap<&str, usize>,
    e: &Entry,
    k: usize,
    step: f64,
) -> Option<(Action, Option<f64>, Vec<Voter>)> {
    let voters = voters(index, entries, by_id, &e.features, k, Some(&e.id));
    let (action, _) = speed_vote(&voters, Query::of(&e.features), step)?;
    let wanted = wanted_at(&voters, &e.features, step);
    Some((action, wanted, voters))
}

/// The speed `voters` want in the scene `f`, nearest to its ego's speed (None: none of them
/// spoke of speed).
fn wanted_at(voters: &[Voter], f: &Features, step: f64) -> Option<f64> {
    wanted_range(voters, Query::of(f).gap, step).map(|(lo, hi)| f.v_ego.clamp(lo, hi))
}

/// Whether neighbours that changed lanes the other way contradict a lane change `own` at
/// `f`: one of them had at least the entry's room on the entry's side, so it could have
/// changed that way too. With less, it may have been blocked there, and says nothing.
fn other_way(voters: &[Voter], said: Action, own: Action, f: &Features) -> bool {
    let Some(s) = side(own) else { return false };
    let has = lane_gaps(f)[s];
    voters.iter().filter(|v| v.action == said).any(|v| no_more_room(has, v.rooms[s]))
}

/// What leave-one-out found over a bank.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LeaveOneOut {
    /// Entries whose neighbours' vote, without them, gives their own action.
    pub agree: usize,
    pub entries: usize,
    /// id → the contradiction, for those off by more than the threshold.
    pub contradicted: Vec<(String, Reason)>,
}

impl LeaveOneOut {
    pub fn agreement(&self) -> f64 {
        if self.entries == 0 {
            return f64::NAN;
        }
        self.agree as f64 / self.entries as f64
    }
}

fn index_of(entries: &[Entry], cfg: &MemoryConfig) -> Index {
    let mut index = Index::new(cfg);
    for e in entries {
        index.insert(&e.id, &e.features);
    }
    index
}

/// Leave-one-out over `entries` with `cfg`'s key and k; an entry is contradicted when the
/// speed its neighbours want is more than `threshold` m/s off its own label.
pub fn leave_one_out(entries: &[Entry], cfg: &MemoryConfig, step: f64, threshold: f64) -> LeaveOneOut {
    let index = index_of(entries, cfg);
    let by_id = entries.iter().enumerate().map(|(i, e)| (e.id.as_str(), i)).collect();
    let mut out = LeaveOneOut { agree: 0, entries: entries.len(), contradicted: Vec::new() };
    for e in entries {
        let Some((said, wanted, voters)) = vote_without(&index, entries, &by_id, e, cfg.k, step) else { continue };
        let own = e.current().action;
        out.agree += (said == own) as usize;
        let off = match (own, wanted) {
            // A turn among neighbours that keep the lane is what a lane change looks like in
            // a bank (it is taken at one place; `vote::lane_vote`): only the other turn
            // contradicts it, taken with room on this side (`other_way`). The expert check
            // judges turns.
            (Action::TurnLeft | Action::TurnRight, _) => {
                if said.is_turn() && said != own && other_way(&voters, said, own, &e.features) {
                    f64::INFINITY
                } else {
                    0.0
                }
            }
            (_, Some(w)) => violation(own, e.features.v_ego, w, step),
            (_, None) => f64::INFINITY,
        };
        if off > threshold {
            let wanted_speed = wanted.unwrap_or(f64::NAN);
            out.contradicted.push((e.id.clone(), Reason::Contradicted { neighbours_say: said, wanted_speed, violation: off.min(99.0) }));
        }
    }
    out
}

/// Pairs closer than `cfg.dedup_distance` with the same action, where the earlier entry,
/// voting alone in the later one's scene (its label read at the later one's speed, as
/// `knn` reads it), gives the later one's action: the later entry of each, with the
/// earlier it repeats. "Accelerate" at 9.5 m/s beside "accelerate" at 8.0 on the same
/// empty road is no repeat: read at 9.5 the earlier wants about 8.75 and says hold, so the
/// later one teaches a speed the bank would otherwise lack.
pub fn near_duplicates(entries: &[Entry], cfg: &MemoryConfig, step: f64) -> Vec<(String, Reason)> {
    let mut index = Index::new(cfg);
    let by_id: std::collections::HashMap<&str, &Entry> = entries.iter().map(|e| (e.id.as_str(), e)).collect();
    let mut out = Vec::new();
    for e in entries {
        let own = e.current().action;
        let near = index.query(&e.features, 1).into_iter().next();
        let repeats = |of: &Entry, distance: f64| {
            if of.current().action != own {
                return false;
            }
            // A lane change is taken at one place (`vote::lane_vote`): the same turn is the
            // same lesson.
            own.is_turn() || {
                let alone = [Voter::new(&of.features, own, distance)];
                wanted_at(&alone, &e.features, step).is_some_and(|w| violation(own, e.features.v_ego, w, step) < step / 2.0 - 1e-9)
            }
        };
        if let Some((of, distance)) =
            near.filter(|(id, d)| *d < cfg.dedup_distance && by_id.get(id.as_str()).is_some_and(|o| repeats(o, *d)))
        {
            out.push((e.id.clone(), Reason::NearDuplicate { of, distance }));
        }
        index.insert(&e.id, &e.features);
    }
    out
}

/// Hart's condensation with `knn`'s vote: entries join the kept set, pass after pass, while
/// the kept set decides them otherwise. Returns the kept entries' indices, in bank order.
pub fn condense(entries: &[Entry], cfg: &MemoryConfig, step: f64) -> Vec<usize> {
    let mut kept = vec![false; entries.len()];
    let mut index = Index::new(cfg);
    let by_id: std::collections::HashMap<&str, usize> = entries.iter().enumerate().map(|(i, e)| (e.id.as_str(), i)).collect();
    for _pass in 0..10 {
        let mut added = 0;
        for (i, e) in entries.iter().enumerate() {
            if kept[i] {
                continue;
            }
            let voters = voters(&index, entries, &by_id, &e.features, cfg.k, None);
            let said = speed_vote(&voters, Query::of(&e.features), step).map(|(a, _)| a);
            if said != Some(e.current().action) {
                kept[i] = true;
                index.insert(&e.id, &e.features);
                added += 1;
            }
        }
        if added == 0 {
            break;
        }
    }
    (0..entries.len()).filter(|&i| kept[i]).collect()
}

/// How many of `entries` a bank of `kept` decides as they are labelled (Hart's measure:
/// a kept entry votes in its own place too).
pub fn agreement_with(kept: &[Entry], entries: &[Entry], cfg: &MemoryConfig, step: f64) -> usize {
    let index = index_of(kept, cfg);
    let by_id: std::collections::HashMap<&str, usize> = kept.iter().enumerate().map(|(i, e)| (e.id.as_str(), i)).collect();
    entries
        .iter()
        .filter(|e| {
            let voters = voters(&index, kept, &by_id, &e.features, cfg.k, None);
            speed_vote(&voters, Query::of(&e.features), step).map(|(a, _)| a) == Some(e.current().action)
        })
        .count()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::entry::{Label, NewEntry, Source};
    use crosswalk_base::observe::Features;

    fn entry(id: &str, dx: f64, v: f64, action: Action) -> Entry {
        let features = Features { v_ego: v, ..Features::pedestrian(dx, -3.0, v, 1.2, 5.0) };
        NewEntry {
            id: id.into(),
            now_ms: 0,
            scenario: "t".into(),
            seed: 1,
            step: 0,
            features,
            normalized: vec![],
            scene: String::new(),
            reasoning: String::new(),
            action,
            label: Label::Good,
            tags: vec![],
            source: Source::Operator,
        }
        .entry()
    }

    /// A bank that slows near the pedestrian and speeds up far from it, at every speed.
    fn bank() -> Vec<Entry> {
        let mut v = Vec::new();
        for (i, dx) in (0..12).map(|i| (i, 5.0 + 4.0 * i as f64)) {
            for (j, speed) in [4.0, 7.0, 10.0].into_iter().enumerate() {
                let a = if dx < 25.0 { Action::Decelerate } else { Action::Accelerate };
                v.push(entry(&format!("e{i}-{j}"), dx, speed, a));
            }
        }
        v
    }

    #[test]
    fn a_flipped_action_is_contradicted_and_the_rest_agree() {
        let cfg = MemoryConfig { k: 5, ..MemoryConfig::default() };
        let mut b = bank();
        let clean = leave_one_out(&b, &cfg, 1.5, 1.5);
        assert!(clean.contradicted.len() <= 2, "{:?}", clean.contradicted);
        // Poison one deep inside the slowing region.
        b[4].revisions[0].action = Action::Accelerate;
        let poisoned = leave_one_out(&b, &cfg, 1.5, 1.5);
        assert!(poisoned.contradicted.iter().any(|(id, _)| *id == b[4].id), "{:?}", poisoned.contradicted);
        assert!(poisoned.agreement() < clean.agreement());
    }

    #[test]
    fn a_lone_turn_among_lane_keepers_is_not_contradicted_but_the_other_turn_is() {
        let cfg = MemoryConfig { k: 5, ..MemoryConfig::default() };
        let mut b = bank();
        b[20].revisions[0].action = Action::TurnLeft;
        let loo = leave_one_out(&b, &cfg, 1.5, 1.5);
        assert!(!loo.contradicted.iter().any(|(id, _)| *id == b[20].id), "{:?}", loo.contradicted);
        // Turns left all round it, and one right among them: the right one is.
        for i in [17, 22, 26] {
            b[i].revisions[0].action = Action::TurnLeft;
        }
        b[23].revisions[0].action = Action::TurnRight;
        let loo = leave_one_out(&b, &cfg, 1.5, 1.5);
        assert!(loo.contradicted.iter().any(|(id, _)| *id == b[23].id), "{:?}", loo.contradicted);
    }

    #[test]
    fn the_other_turn_contradicts_only_where_it_could_have_turned_this_way() {
        use crosswalk_base::observe::key::{LaneGap, Lead};
        // Turned right behind a lead with the right lane free.
        let here = Features { lead: Some(Lead::new(10.0, 2.0)), ..Features::nothing(5.0) };
        let with = |right: LaneGap| {
            let f = Features { lead: Some(Lead { right, ..Lead::new(10.0, 2.0) }), ..Features::nothing(5.0) };
            Voter::new(&f, Action::TurnLeft, 0.1)
        };
        // Neighbours that turned left with as much room on the right: they could have turned
        // right, and did not.
        assert!(other_way(&[with(LaneGap::free())], Action::TurnLeft, Action::TurnRight, &here));
        // With a car beside them on the right, they could not: they say nothing of it.
        assert!(!other_way(&[with(LaneGap { ahead: 0.0, behind: 0.0 })], Action::TurnLeft, Action::TurnRight, &here));
        assert!(!other_way(&[with(LaneGap { ahead: 40.0, behind: 6.0 })], Action::TurnLeft, Action::TurnRight, &here));
    }

    /// On the empty road, "accelerate" at 9.5 m/s after "accelerate" at 8.0 is kept: read
    /// at 9.5 the earlier wants about 8.75 and would hold, so the later teaches the cruise
    /// above it. "Accelerate" at 7.9, which the earlier already teaches, is a repeat; so is
    /// "decelerate" at 9.5 after "decelerate" at 8.0 (the earlier slows there too).
    #[test]
    fn a_near_duplicate_is_one_its_twin_already_teaches() {
        let cfg = MemoryConfig::default();
        let empty = |id: &str, v: f64, action: Action| Entry { features: Features::nothing(v), ..entry(id, 5.0, v, action) };
        let ids = |b: &[Entry]| near_duplicates(b, &cfg, 1.5).into_iter().map(|(id, _)| id).collect::<Vec<_>>();
        let up = [empty("a8", 8.0, Action::Accelerate), empty("a9.5", 9.5, Action::Accelerate), empty("a7.9", 7.9, Action::Accelerate)];
        assert_eq!(ids(&up), ["a7.9"]);
        let down = [empty("d8", 8.0, Action::Decelerate), empty("d9.5", 9.5, Action::Decelerate)];
        assert_eq!(ids(&down), ["d9.5"]);
        // The other action is never a repeat.
        assert!(ids(&[empty("a8", 8.0, Action::Accelerate), empty("i8", 8.0, Action::Idle)]).is_empty());
    }

    #[test]
    fn duplicates_and_condensation() {
        let cfg = MemoryConfig { k: 3, ..MemoryConfig::default() };
        let mut b = bank();
        b.push(entry("copy", 5.0, 4.0, Action::Decelerate));
        let d = near_duplicates(&b, &cfg, 1.5);
        assert_eq!(d.len(), 1, "{d:?}");
        assert!(matches!(&d[0].1, Reason::NearDuplicate { of, .. } if of == "e0-0"));
        let kept = condense(&b, &cfg, 1.5);
        assert!(kept.len() < b.len() / 2, "kept {} of {}", kept.len(), b.len());
        let kept: Vec<Entry> = kept.into_iter().map(|i| b[i].clone()).collect();
        // The condensed bank still decides the whole bank's entries as labelled.
        assert!(agreement_with(&kept, &b, &cfg, 1.5) as f64 >= 0.9 * b.len() as f64);
    }
}
