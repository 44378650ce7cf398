//! The memory key: what a driver acts on at a decision step, as numbers.
//!
//! - the critical pedestrian ahead: dx, dy, the lateral speed toward the ego's path, TTC,
//!   and its phase (walking along the sidewalk, waiting at the kerb, crossing toward the
//!   ego's path, stopped in the road, walking back to the kerb it came from, leaving the
//!   ego's path on the far side);
//! - the nearest sight-blocking (parked or stopped) vehicle not yet passed: its distance
//!   ahead (negative while alongside) and the lateral gap between its side and the ego's;
//! - the lead vehicle in the ego's lane: the gap and the closing speed, and with it the
//!   room in each adjacent lane (the free gap ahead of the ego and behind it there), which
//!   says whether a lane change past it can be made;
//! - the next most critical pedestrian ahead (dx, dy, lateral speed, phase), and how many
//!   more are in view ahead.
//!
//! An absent object has defined values (`ABSENT_*`): as far away as the ranges reach, no
//! closing speed. The paper's key is the first five numbers (`Key::Paper`).
//!
//! `Key::Conflict` (the default) reads the same numbers another way, so that one entry
//! covers more scenes: the phase one-hot, the pedestrian by its distance from the ego's
//! path (either side alike) and its time to reach it, the lead by its own speed, and the
//! ego's speed apart, lightly weighted, because `knn` reads an entry's action as a bound
//! on the speed wanted in that scene (`policy::knn`). An empty road is a scene too.

use super::{PedestrianView, TTC_CAP};
use crate::world::Ego;
use serde::{Deserialize, Serialize};

/// What a pedestrian is doing, as a driver who has watched it for a moment can tell.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    /// On the sidewalk, walking along it.
    Along,
    /// Standing on the sidewalk (at the kerb).
    Waiting,
    /// On its way across, walking toward the ego's path (or in it).
    Crossing,
    /// Standing in the road.
    Stopped,
    /// Walking back to the kerb it came from.
    Back,
    /// Past the ego's path, walking away from it on the far side.
    Leaving,
}

impl Phase {
    pub const ALL: [Phase; 6] = [Phase::Along, Phase::Waiting, Phase::Crossing, Phase::Stopped, Phase::Back, Phase::Leaving];

    /// The number the key holds (0 is no pedestrian).
    pub fn code(self) -> f64 {
        match self {
            Phase::Along => 1.0,
            Phase::Waiting => 2.0,
            Phase::Crossing => 3.0,
            Phase::Stopped => 4.0,
            Phase::Back => 5.0,
            Phase::Leaving => 6.0,
        }
    }

    pub fn from_code(c: f64) -> Option<Phase> {
        Phase::ALL.into_iter().find(|p| (p.code() - c).abs() < 0.5)
    }

    pub fn name(self) -> &'static str {
        match self {
            Phase::Along => "along",
            Phase::Waiting => "waiting",
            Phase::Crossing => "crossing",
            Phase::Stopped => "stopped",
            Phase::Back => "back",
            Phase::Leaving => "leaving",
        }
    }

    /// The phase of a pedestrian seen from the ego.
    pub fn of(p: &PedestrianView, ego: &Ego) -> Phase {
        let moving = p.vx.hypot(p.vy) >= 0.05;
        if !p.crossing {
            return if moving { Phase::Along } else { Phase::Waiting };
        }
        if !moving {
            return Phase::Stopped;
        }
        let toward = toward_path(p);
        if toward > 0.05 || p.dy.abs() < ego.width / 2.0 {
            return Phase::Crossing;
        }
        // Moving away from the ego's path: back to its own kerb, or on past it.
        match p.from_y {
            Some(from) if (from - ego.y).signum() == p.dy.signum() => Phase::Back,
            _ => Phase::Leaving,
        }
    }
}

/// A pedestrian's lateral speed toward the ego's path (negative: away from it).
pub fn toward_path(p: &PedestrianView) -> f64 {
    if p.dy.abs() < 1e-9 {
        0.0
    } else {
        -p.dy.signum() * p.vy
    }
}

/// The nearest sight-blocking vehicle not yet passed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Occluder {
    /// From the ego's front to its rear end, m (negative while alongside).
    pub ahead: f64,
    /// Between its side and the ego's side, m.
    pub gap: f64,
}

/// The vehicle ahead in the ego's lane.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Lead {
    /// Bumper to bumper, m.
    pub gap: f64,
    /// The ego's speed minus its speed, m/s (positive: closing in).
    pub closing: f64,
    /// The room in the adjacent lanes (entries stored before it was keyed: unknown, read
    /// as free).
    #[serde(default = "LaneGap::free")]
    pub left: LaneGap,
    #[serde(default = "LaneGap::free")]
    pub right: LaneGap,
    /// The ego's heading against the road, rad (positive: toward the left), as it drives
    /// behind the lead: not 0 while a lane change is under way (entries stored before it
    /// was keyed: 0).
    #[serde(default)]
    pub heading: f64,
}

impl Lead {
    /// A lead with free adjacent lanes.
    pub fn new(gap: f64, closing: f64) -> Lead {
        Lead { gap, closing, left: LaneGap::free(), right: LaneGap::free(), heading: 0.0 }
    }
}

/// The free gap in an adjacent lane: bumper-to-bumper gaps from the ego to the nearest
/// vehicle there ahead and behind, capped at `LANE_GAP_CAP`; both 0 while one is alongside.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LaneGap {
    pub ahead: f64,
    pub behind: f64,
}

impl LaneGap {
    pub fn free() -> LaneGap {
        LaneGap { ahead: LANE_GAP_CAP, behind: LANE_GAP_CAP }
    }
}

/// The room in an adjacent lane counts up to this gap, m.
pub const LANE_GAP_CAP: f64 = 40.0;
/// The lane width the adjacent lanes are found at, m (the reference road's).
pub const LANE_WIDTH: f64 = 3.2;

/// The second most critical pedestrian ahead, as the key holds it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SecondPedestrian {
    pub dx: f64,
    pub dy: f64,
    /// Lateral speed toward the ego's path, m/s.
    pub v_ped: f64,
    pub phase: Phase,
}

/// Values of an absent pedestrian: beyond the range ahead, beyond the lateral range, still.
pub const ABSENT_DX: f64 = 60.0;
pub const ABSENT_DY: f64 = 8.0;
/// An absent lead's speed, m/s: as fast as the ranges reach.
pub const ABSENT_LEAD_SPEED: f64 = 15.0;
/// A sight-blocking vehicle counts up to this far ahead, m, and up to this lateral gap.
pub const OCCLUDER_AHEAD: f64 = 40.0;
pub const OCCLUDER_GAP: f64 = 4.0;
/// A lead vehicle counts up to this gap, m.
pub const LEAD_GAP: f64 = 60.0;
/// Vehicles whose centre is this close to the ego's lateral position are in its lane, m.
pub const SAME_LANE: f64 = 2.0;

/// The memory key of a decision step. The paper's five numbers come first; with no
/// pedestrian ahead (`phase` None) they hold the absent values.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Features {
    pub dx: f64,
    pub dy: f64,
    pub v_ego: f64,
    /// Lateral pedestrian speed, positive when moving toward the ego's path.
    pub v_ped: f64,
    /// TTC capped at TTC_CAP.
    pub ttc: f64,
    /// The critical pedestrian's phase; None: no pedestrian ahead. (Schema-1 entries were
    /// all stored while a pedestrian crossed; they are read as `crossing`.)
    #[serde(default)]
    pub phase: Option<Phase>,
    #[serde(default)]
    pub occluder: Option<Occluder>,
    #[serde(default)]
    pub lead: Option<Lead>,
    #[serde(default)]
    pub second: Option<SecondPedestrian>,
    /// Pedestrians in view ahead beyond these two.
    #[serde(default)]
    pub others: u32,
}

/// Which numbers memory keys on (`[memory] key`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Key {
    /// The reference's five numbers of one crossing pedestrian, retrieved only while it
    /// crosses.
    Paper,
    /// Everything a driver acts on (this module), retrieved whenever any of it is present.
    Scene,
    /// The scene around the conflict point, with nothing tied to one side of the road or
    /// to the ego's speed but the speed itself (`CONFLICT_NAMES`); retrieved at every step,
    /// the empty road included.
    #[default]
    Conflict,
}

/// The names of the conflict key's numbers, in vector order.
pub const CONFLICT_NAMES: [&str; 26] = [
    "no_pedestrian",
    "along",
    "waiting",
    "crossing",
    "stopped",
    "back",
    "leaving",
    "dx",
    "lateral",
    "v_ped",
    "t_ped",
    "v_ego",
    "occluder_ahead",
    "occluder_gap",
    "lead_gap",
    "lead_speed",
    "dx2",
    "lateral2",
    "v_ped2",
    "t_ped2",
    "others",
    "left_ahead",
    "left_behind",
    "right_ahead",
    "right_behind",
    "heading",
];

/// What each number of the conflict key measures, in `CONFLICT_NAMES` order: every one a
/// physical quantity of the scene (m, m/s, s, rad), a phase (one-hot) or a count; never a
/// scenario's name nor anything a policy's rules compute.
pub const CONFLICT_UNITS: [&str; 26] = [
    "phase", "phase", "phase", "phase", "phase", "phase", "phase", "m", "m", "m/s", "s", "m/s", "m", "m", "m", "m/s", "m", "m", "m/s", "s",
    "count", "m", "m", "m", "m", "rad",
];

/// Half the width of the ego's path as the conflict key reads it: the reference car's half
/// width (1.8 m / 2) plus an adult's radius, m.
pub const PATH_HALF_WIDTH: f64 = 0.9 + 0.25;

/// A pedestrian's time to reach the ego's path at its speed toward it, s: 0 inside it,
/// capped (the cap when it does not walk toward it).
pub fn time_to_path(dy: f64, toward: f64) -> f64 {
    let outside = dy.abs() - PATH_HALF_WIDTH;
    if outside <= 0.0 {
        0.0
    } else if toward > 0.05 {
        (outside / toward).min(TTC_CAP)
    } else {
        TTC_CAP
    }
}

/// How one pedestrian approaches the ego's path, as the conflict key reads it: its phase,
/// how far ahead and aside it is, and how soon it can reach the path.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Approach {
    pub phase: Phase,
    pub dx: f64,
    /// From the ego's centre line, either side, m.
    pub lateral: f64,
    /// Toward the ego's path, m/s.
    pub toward: f64,
    /// Its time to reach the ego's path, s (`time_to_path`).
    pub t_path: f64,
}

impl Approach {
    fn new(phase: Phase, dx: f64, dy: f64, toward: f64) -> Approach {
        Approach { phase, dx, lateral: dy.abs(), toward, t_path: time_to_path(dy, toward) }
    }
}

/// The names of the scene key's numbers, in vector order (the paper key is the first five).
pub const FEATURE_NAMES: [&str; 15] = [
    "dx",
    "dy",
    "v_ego",
    "v_ped",
    "ttc",
    "phase",
    "occluder_ahead",
    "occluder_gap",
    "lead_gap",
    "lead_closing",
    "dx2",
    "dy2",
    "v_ped2",
    "phase2",
    "others",
];

impl Key {
    pub fn dims(self) -> usize {
        match self {
            Key::Paper => 5,
            Key::Scene => FEATURE_NAMES.len(),
            Key::Conflict => CONFLICT_NAMES.len(),
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Key::Paper => "paper",
            Key::Scene => "scene",
            Key::Conflict => "conflict",
        }
    }

    /// The names of its numbers, in vector order.
    pub fn names(self) -> &'static [&'static str] {
        match self {
            Key::Paper => &FEATURE_NAMES[..5],
            Key::Scene => &FEATURE_NAMES,
            Key::Conflict => &CONFLICT_NAMES,
        }
    }
}

impl Features {
    /// A crossing pedestrian's key with nothing else present (the paper's five numbers).
    pub fn pedestrian(dx: f64, dy: f64, v_ego: f64, v_ped: f64, ttc: f64) -> Features {
        Features { dx, dy, v_ego, v_ped, ttc, phase: Some(Phase::Crossing), occluder: None, lead: None, second: None, others: 0 }
    }

    /// Nothing in view but the road: the ego's speed only.
    pub fn nothing(v_ego: f64) -> Features {
        Features {
            dx: ABSENT_DX,
            dy: ABSENT_DY,
            v_ego,
            v_ped: 0.0,
            ttc: TTC_CAP,
            phase: None,
            occluder: None,
            lead: None,
            second: None,
            others: 0,
        }
    }

    /// The same scene with the ego at speed `v`: the lead keeps its own speed (the closing
    /// speed changes with the ego's) and a TTC below the cap scales with the ego's speed.
    pub fn at_speed(&self, v: f64) -> Features {
        let ttc = if self.ttc < TTC_CAP && v > 0.05 { (self.ttc * self.v_ego / v).min(TTC_CAP) } else { self.ttc };
        let lead = self.lead.map(|l| Lead { closing: l.closing + v - self.v_ego, ..l });
        Features { v_ego: v, ttc, lead, ..*self }
    }

    /// The scene seen in a mirror along the road: left and right swapped (the pedestrians'
    /// lateral offsets, the room beside, the heading). None when the conflict key cannot
    /// tell it from the scene itself: it keeps nothing of a side but the room beside and
    /// the heading, so only a lead with unequal rooms or a heading off the road's has a
    /// mirror image of its own.
    pub fn mirrored(&self) -> Option<Features> {
        let l = self.lead?;
        if l.left == l.right && l.heading == 0.0 {
            return None;
        }
        let flip = |dy: f64, present: bool| if present { -dy } else { dy };
        Some(Features {
            dy: flip(self.dy, self.phase.is_some()),
            lead: Some(Lead { left: l.right, right: l.left, heading: -l.heading, ..l }),
            second: self.second.map(|s| SecondPedestrian { dy: -s.dy, ..s }),
            ..*self
        })
    }

    /// Anything in the key present: a pedestrian ahead, a sight-blocking vehicle, a lead.
    pub fn present(&self) -> bool {
        self.phase.is_some() || self.occluder.is_some() || self.lead.is_some()
    }

    /// The paper's five numbers.
    pub fn as_array(&self) -> [f64; 5] {
        [self.dx, self.dy, self.v_ego, self.v_ped, self.ttc]
    }

    /// The raw vector of `key`, absent objects at their defined values.
    pub fn vector(&self, key: Key) -> Vec<f64> {
        if key == Key::Conflict {
            return self.conflict_vector();
        }
        let mut v = self.as_array().to_vec();
        if key == Key::Scene {
            let occ = self.occluder.unwrap_or(Occluder { ahead: OCCLUDER_AHEAD, gap: OCCLUDER_GAP });
            let lead = self.lead.unwrap_or(Lead::new(LEAD_GAP, 0.0));
            v.extend([self.phase.map_or(0.0, Phase::code), occ.ahead, occ.gap, lead.gap, lead.closing]);
            match self.second {
                Some(p) => v.extend([p.dx, p.dy, p.v_ped, p.phase.code()]),
                None => v.extend([ABSENT_DX, ABSENT_DY, 0.0, 0.0]),
            }
            v.push(self.others as f64);
        }
        v
    }

    /// The two pedestrians of the key, the one sooner in the ego's path first (then the
    /// nearer): the critical one by TTC may be the one walking out of the path while the
    /// other walks into it.
    pub fn approaches(&self) -> (Option<Approach>, Option<Approach>) {
        let a = self.phase.map(|p| Approach::new(p, self.dx, self.dy, self.v_ped));
        let b = self.second.filter(|_| a.is_some()).map(|q| Approach::new(q.phase, q.dx, q.dy, q.v_ped));
        match (a, b) {
            (Some(a), Some(b)) if (b.t_path, b.dx) < (a.t_path, a.dx) => (Some(b), Some(a)),
            other => other,
        }
    }

    /// The conflict key's numbers (`CONFLICT_NAMES`).
    fn conflict_vector(&self) -> Vec<f64> {
        let mut v = vec![0.0; CONFLICT_NAMES.len()];
        let (first, second) = self.approaches();
        v[first.map_or(0, |p| p.phase.code() as usize)] = 1.0;
        let absent = Approach { phase: Phase::Along, dx: ABSENT_DX, lateral: ABSENT_DY, toward: 0.0, t_path: TTC_CAP };
        let w = first.unwrap_or(absent);
        v[7] = w.dx;
        v[8] = w.lateral;
        v[9] = w.toward;
        v[10] = w.t_path;
        v[11] = self.v_ego;
        let occ = self.occluder.unwrap_or(Occluder { ahead: OCCLUDER_AHEAD, gap: OCCLUDER_GAP });
        v[12] = occ.ahead;
        v[13] = occ.gap;
        let lead = self.lead.map_or((LEAD_GAP, ABSENT_LEAD_SPEED), |l| (l.gap, (self.v_ego - l.closing).max(0.0)));
        v[14] = lead.0;
        v[15] = lead.1;
        let w = second.unwrap_or(absent);
        v[16] = w.dx;
        v[17] = w.lateral;
        v[18] = w.toward;
        v[19] = w.t_path;
        v[20] = self.others as f64;
        let (left, right) = self.lead.map_or((LaneGap::free(), LaneGap::free()), |l| (l.left, l.right));
        v[21] = left.ahead;
        v[22] = left.behind;
        v[23] = right.ahead;
        v[24] = right.behind;
        v[25] = self.lead.map_or(0.0, |l| l.heading);
        v
    }

    /// Read back a stored vector: five numbers (a schema-1 entry: a crossing pedestrian) or
    /// the scene key's fifteen, where NaN marks an absent occluder, lead or second
    /// pedestrian, then with a lead the room in its adjacent lanes (four more; none in
    /// entries stored before it was keyed) and the ego's heading (one more; none before).
    pub fn from_stored(v: &[f64]) -> Option<Features> {
        match v.len() {
            5 => Some(Features::pedestrian(v[0], v[1], v[2], v[3], v[4])),
            15 | 19 | 20 => Some(Features {
                dx: v[0],
                dy: v[1],
                v_ego: v[2],
                v_ped: v[3],
                ttc: v[4],
                phase: Phase::from_code(v[5]),
                occluder: (!v[6].is_nan()).then_some(Occluder { ahead: v[6], gap: v[7] }),
                lead: (!v[8].is_nan()).then(|| match v.get(15..19) {
                    Some(r) => Lead {
                        gap: v[8],
                        closing: v[9],
                        left: LaneGap { ahead: r[0], behind: r[1] },
                        right: LaneGap { ahead: r[2], behind: r[3] },
                        heading: v.get(19).copied().unwrap_or(0.0),
                    },
                    None => Lead::new(v[8], v[9]),
                }),
                second: Phase::from_code(v[13]).filter(|_| !v[10].is_nan()).map(|phase| SecondPedestrian {
                    dx: v[10],
                    dy: v[11],
                    v_ped: v[12],
                    phase,
                }),
                others: v[14].max(0.0) as u32,
            }),
            _ => None,
        }
    }

    /// The vector `from_stored` reads (absent objects as NaN).
    pub fn to_stored(&self) -> Vec<f64> {
        let mut v = self.as_array().to_vec();
        v.push(self.phase.map_or(0.0, Phase::code));
        match self.occluder {
            Some(o) => v.extend([o.ahead, o.gap]),
            None => v.extend([f64::NAN, f64::NAN]),
        }
        match self.lead {
            Some(l) => v.extend([l.gap, l.closing]),
            None => v.extend([f64::NAN, f64::NAN]),
        }
        match self.second {
            Some(p) => v.extend([p.dx, p.dy, p.v_ped, p.phase.code()]),
            None => v.extend([f64::NAN; 4]),
        }
        v.push(self.others as f64);
        if let Some(l) = self.lead {
            v.extend([l.left.ahead, l.left.behind, l.right.ahead, l.right.behind, l.heading]);
        }
        v
    }

    /// A short summary for narrow panes: "ped 20 m 4 m R crossing · parked 12 m · lead 18 m +3 m/s · +1 ped".
    pub fn brief(&self) -> String {
        let mut parts = Vec::new();
        if let Some(ph) = self.phase {
            let side = if self.dy >= 0.0 { "L" } else { "R" };
            parts.push(format!("ped {:.0} m {:.0} m {side} {}", self.dx, self.dy.abs(), ph.name()));
        }
        if let Some(o) = self.occluder {
            parts.push(if o.ahead < 0.0 { "parked beside".to_string() } else { format!("parked {:.0} m", o.ahead) });
        }
        if let Some(l) = self.lead {
            parts.push(format!("lead {:.0} m {:+.0} m/s", l.gap, l.closing));
        }
        if let Some(p) = self.second {
            parts.push(format!("2nd ped {:.0} m {}", p.dx, p.phase.name()));
        }
        if self.others > 0 {
            parts.push(format!("+{} ped", self.others));
        }
        if parts.is_empty() {
            parts.push("nothing ahead".into());
        }
        parts.push(format!("v {:.0}", self.v_ego));
        parts.join(" · ")
    }

    /// Every number finite (absent objects are None, not NaN).
    pub fn is_finite(&self) -> bool {
        self.vector(Key::Scene).iter().all(|v| v.is_finite())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::observe::{observe, ObserveInput};
    use crate::world::{Parked, Pedestrian, Vehicle};

    #[test]
    fn a_mirror_swaps_the_sides_and_only_a_sided_scene_has_one() {
        let lead = Lead {
            left: LaneGap { ahead: 5.0, behind: 40.0 },
            right: LaneGap { ahead: 30.0, behind: 12.0 },
            heading: 0.1,
            ..Lead::new(8.0, 0.5)
        };
        let f = Features { lead: Some(lead), dy: 2.5, ..Features::pedestrian(20.0, 2.5, 6.0, 0.4, 5.0) };
        let m = f.mirrored().expect("unequal rooms: a mirror image of its own");
        let ml = m.lead.unwrap();
        assert_eq!((ml.left, ml.right, ml.heading), (lead.right, lead.left, -0.1));
        assert_eq!((m.dy, m.dx, m.v_ped, m.v_ego), (-2.5, 20.0, 0.4, 6.0), "the pedestrian crosses to the other side");
        assert_eq!(m.mirrored(), Some(f), "twice is the scene itself");
        // The conflict key cannot tell these from their mirror images.
        assert_eq!(Features::nothing(8.0).mirrored(), None);
        assert_eq!(Features::pedestrian(20.0, 2.5, 6.0, 0.4, 5.0).mirrored(), None);
        assert_eq!(Features { lead: Some(Lead::new(8.0, 0.5)), ..Features::nothing(3.0) }.mirrored(), None);
        // Nor anything else of a mirror image but the rooms and the heading.
        let cv = |f: &Features| f.vector(Key::Conflict);
        let (a, b) = (cv(&f), cv(&m));
        let sided = [21, 22, 23, 24, 25];
        for i in (0..a.len()).filter(|i| !sided.contains(i)) {
            assert_eq!(a[i], b[i], "{}", CONFLICT_NAMES[i]);
        }
        assert_eq!((b[21], b[22], b[23], b[24], b[25]), (a[23], a[24], a[21], a[22], -a[25]));
    }

    fn ego(speed: f64) -> Ego {
        Ego { x: 20.0, y: 0.0, heading: 0.0, speed, accel: 0.0, length: 4.5, width: 1.8 }
    }

    fn ped(id: &str, x: f64, y: f64, vy: f64, crossing: bool, from_y: f64) -> Pedestrian {
        Pedestrian { id: id.into(), x, y, vx: 0.0, vy, radius: 0.25, crossing, from_y: Some(from_y) }
    }

    fn key(e: &Ego, peds: &[Pedestrian], vehicles: &[Vehicle], parked: &[Parked]) -> Option<Features> {
        observe(&ObserveInput {
            step: 0,
            time: 0.0,
            ego: e,
            ego_lane: 2,
            speed_limit: 13.89,
            perception_range: 60.0,
            pedestrians: peds,
            vehicles,
            parked,
            carriageway: None,
        })
        .features
    }

    #[test]
    fn phases_as_a_driver_tells_them() {
        let e = ego(8.0);
        let phase = |p: Pedestrian| key(&e, &[p], &[], &[]).and_then(|f| f.phase);
        assert_eq!(phase(ped("p", 50.0, -5.8, 0.0, false, -5.8)), Some(Phase::Waiting));
        assert_eq!(phase(Pedestrian { vx: 1.2, ..ped("p", 50.0, -5.8, 0.0, false, -5.8) }), Some(Phase::Along));
        assert_eq!(phase(ped("p", 50.0, -3.0, 1.4, true, -5.8)), Some(Phase::Crossing));
        assert_eq!(phase(ped("p", 50.0, -3.0, 0.0, true, -5.8)), Some(Phase::Stopped));
        // Turned back: walking away from the path toward the kerb it came from.
        assert_eq!(phase(ped("p", 50.0, -3.0, -1.4, true, -5.8)), Some(Phase::Back));
        // Past the path on the far side, walking on.
        assert_eq!(phase(ped("p", 50.0, 3.0, 1.4, true, -5.8)), Some(Phase::Leaving));
        // Behind the ego: not in the key.
        assert_eq!(key(&e, &[ped("p", 5.0, 5.8, 0.0, false, -5.8)], &[], &[]), None);
    }

    #[test]
    fn a_lead_brings_the_room_in_the_adjacent_lanes() {
        let e = ego(9.0); // x 20, front at 22.25
        let v = |id: &str, x: f64, y: f64| Vehicle { id: id.into(), x, y, heading: 0.0, speed: 5.0, lane: 2, length: 5.0, width: 1.8 };
        // Left: one 30.25 m ahead (bumper 30.25 - 4.75 = 25.5 from centre gap), one further; right: one behind.
        let f = key(&e, &[], &[v("lead", 45.0, 0.0), v("l1", 50.25, 3.2), v("l2", 70.0, 3.3), v("r1", 2.0, -3.2)], &[]).unwrap();
        let l = f.lead.unwrap();
        assert!((l.left.ahead - 25.5).abs() < 1e-9 && l.left.behind == LANE_GAP_CAP, "{l:?}");
        assert!(l.right.ahead == LANE_GAP_CAP && (l.right.behind - 13.25).abs() < 1e-9, "{l:?}");
        // One alongside closes the lane both ways.
        let f = key(&e, &[], &[v("lead", 45.0, 0.0), v("r1", 21.0, -3.2)], &[]).unwrap();
        assert_eq!(f.lead.unwrap().right, LaneGap { ahead: 0.0, behind: 0.0 });
        // In the conflict key, after the count; without a lead, free.
        let at = |f: &Features, name: &str| f.vector(Key::Conflict)[CONFLICT_NAMES.iter().position(|n| *n == name).unwrap()];
        assert_eq!((at(&f, "right_ahead"), at(&f, "right_behind"), at(&f, "left_ahead")), (0.0, 0.0, LANE_GAP_CAP));
        assert_eq!(at(&Features::nothing(5.0), "right_behind"), LANE_GAP_CAP);
        // Stored and read back with it; a vector stored before it was keyed reads as free.
        assert_eq!(Features::from_stored(&f.to_stored()), Some(f));
        let old = f.to_stored()[..15].to_vec();
        assert_eq!(Features::from_stored(&old).unwrap().lead.unwrap().right, LaneGap::free());
        // The ego's heading comes with the lead: a lane change under way is not a settled
        // follow. Stored before it was keyed (19 numbers): 0.
        assert_eq!(at(&f, "heading"), 0.0);
        let turning = Ego { heading: 0.2, ..e };
        let g = key(&turning, &[], &[v("lead", 45.0, 0.0)], &[]).unwrap();
        assert_eq!((g.lead.unwrap().heading, at(&g, "heading")), (0.2, 0.2));
        assert_eq!(Features::from_stored(&g.to_stored()), Some(g));
        assert_eq!(Features::from_stored(&g.to_stored()[..19]).unwrap().lead.unwrap().heading, 0.0);
        assert_eq!(at(&Features::nothing(5.0), "heading"), 0.0);
    }

    #[test]
    fn occluder_lead_and_a_second_pedestrian() {
        let e = ego(9.0);
        let parked = [Parked { id: "parked0".into(), x: 40.0, y: -3.7, length: 4.5, width: 1.8 }];
        let lead = [Vehicle { id: "veh0".into(), x: 45.0, y: 0.1, heading: 0.0, speed: 5.0, lane: 2, length: 5.0, width: 1.8 }];
        let beside = [Vehicle { id: "veh1".into(), x: 30.0, y: 3.2, heading: 0.0, speed: 9.0, lane: 3, length: 5.0, width: 1.8 }];
        let f = key(&e, &[], &lead, &parked).unwrap();
        assert_eq!(f.phase, None);
        let o = f.occluder.unwrap();
        assert!((o.ahead - (37.75 - 22.25)).abs() < 1e-9 && (o.gap - 1.9).abs() < 1e-9, "{o:?}");
        let l = f.lead.unwrap();
        assert!((l.gap - (25.0 - 4.75)).abs() < 1e-9 && (l.closing - 4.0).abs() < 1e-9, "{l:?}");
        // A vehicle in the next lane is no lead; nothing else present: no key.
        assert_eq!(key(&e, &[], &beside, &[]), None);
        let peds = [ped("a", 50.0, -3.0, 1.4, true, -5.8), ped("b", 60.0, 5.8, 0.0, false, 5.8), ped("c", 70.0, 5.8, 0.0, false, 5.8)];
        let f = key(&e, &peds, &[], &[]).unwrap();
        assert_eq!(f.phase, Some(Phase::Crossing));
        let s = f.second.unwrap();
        assert_eq!((s.phase, s.dx), (Phase::Waiting, 60.0 - 22.25));
        assert_eq!(f.others, 1);
    }

    #[test]
    fn a_lane_the_road_does_not_have_has_no_room() {
        // The reference road's carriageway: three lanes 3.2 m wide, centres at -3.2, 0, 3.2.
        let road = Some((-4.8, 4.8));
        let lead_at = |y: f64, carriageway: Option<(f64, f64)>| {
            let e = Ego { y, ..ego(6.0) };
            let lead = [Vehicle { id: "veh0".into(), x: 40.0, y, heading: 0.0, speed: 3.0, lane: 2, length: 5.0, width: 1.8 }];
            let input = ObserveInput {
                step: 0,
                time: 0.0,
                ego: &e,
                ego_lane: 2,
                speed_limit: 13.89,
                perception_range: 60.0,
                pedestrians: &[],
                vehicles: &lead,
                parked: &[],
                carriageway,
            };
            let l = observe(&input).features.and_then(|f| f.lead).unwrap();
            (l.left, l.right)
        };
        let none = LaneGap { ahead: 0.0, behind: 0.0 };
        // In the middle lane both lanes beside are free.
        assert_eq!(lead_at(0.0, road), (LaneGap::free(), LaneGap::free()));
        // In the left lane there is no lane further left: no room there; the right is free.
        assert_eq!(lead_at(3.2, road), (none, LaneGap::free()));
        assert_eq!(lead_at(-3.2, road), (LaneGap::free(), none));
        // Without the road's edges every lane beside counts as there.
        assert_eq!(lead_at(3.2, None), (LaneGap::free(), LaneGap::free()));
    }

    #[test]
    fn the_conflict_key_is_the_scene_measured() {
        assert!(CONFLICT_UNITS.iter().all(|u| ["phase", "m", "m/s", "s", "rad", "count"].contains(u)));
        assert_eq!(CONFLICT_UNITS.len(), CONFLICT_NAMES.len());
        // Recomputed from the positions and speeds alone: a pedestrian 30 m ahead, 4 m to the
        // right, walking toward the path at 1.5 m/s; a lead 20 m ahead at 6 m/s.
        let e = ego(9.0);
        let p = ped("p", 20.0 + 2.25 + 30.0, -4.0, 1.5, true, -5.8);
        let lead =
            [Vehicle { id: "v".into(), x: 20.0 + 2.25 + 20.0 + 2.5, y: 0.0, heading: 0.0, speed: 6.0, lane: 2, length: 5.0, width: 1.8 }];
        let v = key(&e, &[p], &lead, &[]).unwrap().vector(Key::Conflict);
        let at = |name: &str| v[CONFLICT_NAMES.iter().position(|n| *n == name).unwrap()];
        assert_eq!(at("crossing"), 1.0);
        assert_eq!(at("no_pedestrian") + at("waiting") + at("back"), 0.0);
        assert!((at("dx") - 30.0).abs() < 1e-9 && (at("lateral") - 4.0).abs() < 1e-9 && (at("v_ped") - 1.5).abs() < 1e-9);
        assert!((at("t_ped") - (4.0 - PATH_HALF_WIDTH) / 1.5).abs() < 1e-9);
        assert!((at("lead_gap") - 20.0).abs() < 1e-9 && (at("lead_speed") - 6.0).abs() < 1e-9);
        assert_eq!((at("v_ego"), at("others")), (9.0, 0.0));
    }

    #[test]
    fn the_pedestrian_sooner_in_the_path_comes_first() {
        // The critical one by TTC walks out of the path; the other walks into it.
        let f = Features {
            second: Some(SecondPedestrian { dx: 6.0, dy: 2.0, v_ped: 1.3, phase: Phase::Crossing }),
            ..Features { phase: Some(Phase::Leaving), ..Features::pedestrian(4.0, -3.0, 2.0, -1.4, 1.0) }
        };
        let (first, second) = f.approaches();
        assert_eq!(first.map(|w| (w.phase, w.dx)), Some((Phase::Crossing, 6.0)));
        assert_eq!(second.map(|w| w.phase), Some(Phase::Leaving));
        let v = f.vector(Key::Conflict);
        assert_eq!((v[3], v[6], v[7], v[16]), (1.0, 0.0, 6.0, 4.0));
        // Inside the path a pedestrian is there already, walking or not.
        assert_eq!(time_to_path(0.5, -1.0), 0.0);
        assert_eq!(time_to_path(5.0, -1.0), TTC_CAP);
    }

    #[test]
    fn stored_vectors_round_trip_and_schema_one_reads_as_a_crossing() {
        let e = ego(9.0);
        let parked = [Parked { id: "parked0".into(), x: 40.0, y: -3.7, length: 4.5, width: 1.8 }];
        let peds = [ped("a", 50.0, -3.0, 1.4, true, -5.8), ped("b", 60.0, 5.8, 0.0, false, 5.8)];
        for f in [key(&e, &peds, &[], &parked).unwrap(), key(&e, &[], &[], &parked).unwrap(), Features::nothing(3.0)] {
            assert_eq!(Features::from_stored(&f.to_stored()), Some(f));
            assert_eq!(f.vector(Key::Scene).len(), FEATURE_NAMES.len());
            assert!(f.vector(Key::Scene).iter().all(|v| v.is_finite()));
        }
        let old = Features::from_stored(&[20.0, -3.0, 8.0, 1.2, 3.0]).unwrap();
        assert_eq!(old, Features::pedestrian(20.0, -3.0, 8.0, 1.2, 3.0));
        assert_eq!(old.vector(Key::Paper), vec![20.0, -3.0, 8.0, 1.2, 3.0]);
        assert_eq!(Features::from_stored(&[1.0; 7]), None);
    }
}
