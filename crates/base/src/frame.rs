//! The route frame: where the ego's route through a network runs, as a polyline of world
//! points, and the two ways between the world and the frame the episode works in — the
//! distance along the route (`s`, the frame's x) and the offset across it to the left
//! (`d`, the frame's y), with headings measured from the route's direction.
//!
//! A straight road along world x is its own frame: a road without a path is the world.

use serde::{Deserialize, Serialize};

/// A route's centre line in world coordinates, with the distance along it at each point.
/// It is written as its points, and read back through [`Path::new`] (a session's header
/// with fewer than two distinct points is refused, not a path that panics).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "Points", into = "Points")]
pub struct Path {
    points: Vec<(f64, f64)>,
    /// The distance along the route at each point, from the first (0).
    along: Vec<f64>,
}

/// A path as it is written: its points.
#[derive(Serialize, Deserialize)]
struct Points {
    points: Vec<(f64, f64)>,
}

impl TryFrom<Points> for Path {
    type Error = String;
    fn try_from(p: Points) -> Result<Path, String> {
        if p.points.iter().any(|q| !q.0.is_finite() || !q.1.is_finite()) {
            return Err("a route path with a point that is not a number".into());
        }
        Path::new(&p.points).ok_or_else(|| format!("a route path of {} points: it needs two apart", p.points.len()))
    }
}

impl From<Path> for Points {
    fn from(p: Path) -> Points {
        Points { points: p.points }
    }
}

/// Points closer than this are one (netconvert repeats a lane's last point as the next
/// one's first).
const SAME: f64 = 1e-6;

impl Path {
    /// The path through `points`, in order (repeated points dropped). None with fewer than
    /// two distinct points.
    pub fn new(points: &[(f64, f64)]) -> Option<Path> {
        let mut kept: Vec<(f64, f64)> = Vec::with_capacity(points.len());
        for &p in points {
            if kept.last().is_none_or(|q: &(f64, f64)| (p.0 - q.0).hypot(p.1 - q.1) > SAME) {
                kept.push(p);
            }
        }
        if kept.len() < 2 {
            return None;
        }
        let mut along = vec![0.0];
        for w in kept.windows(2) {
            along.push(along.last().copied().unwrap_or(0.0) + (w[1].0 - w[0].0).hypot(w[1].1 - w[0].1));
        }
        Some(Path { points: kept, along })
    }

    pub fn points(&self) -> &[(f64, f64)] {
        &self.points
    }

    /// The route's length, m.
    pub fn length(&self) -> f64 {
        self.along.last().copied().unwrap_or(0.0)
    }

    /// Whether the path runs straight along world +x (then the world is its frame, but for
    /// where x starts and y is zero).
    pub fn along_x(&self) -> bool {
        let y0 = self.points[0].1;
        self.points.iter().all(|p| (p.1 - y0).abs() < SAME) && self.points.windows(2).all(|w| w[1].0 > w[0].0)
    }

    /// The segment that `s` falls on (the first or last one beyond the ends).
    fn segment(&self, s: f64) -> usize {
        let n = self.points.len() - 1;
        self.along[1..n].partition_point(|&a| a <= s)
    }

    fn direction(&self, i: usize) -> (f64, f64) {
        let (a, b) = (self.points[i], self.points[i + 1]);
        let len = self.along[i + 1] - self.along[i];
        ((b.0 - a.0) / len, (b.1 - a.1) / len)
    }

    /// The route's direction at `s`, radians counter-clockwise from world east.
    pub fn heading_at(&self, s: f64) -> f64 {
        let (dx, dy) = self.direction(self.segment(s));
        dy.atan2(dx)
    }

    /// The world point `d` to the left of the route at `s` along it (the end segments go on
    /// straight beyond the ends).
    pub fn to_world(&self, s: f64, d: f64) -> (f64, f64) {
        let i = self.segment(s);
        let (ux, uy) = self.direction(i);
        let t = s - self.along[i];
        let (px, py) = self.points[i];
        (px + ux * t - uy * d, py + uy * t + ux * d)
    }

    /// Where the world segment from `a` to `b` first crosses the route: the distance along
    /// the route there, and the angle between the two, radians in [0, π/2] (None: it does
    /// not cross it).
    pub fn crossing(&self, a: (f64, f64), b: (f64, f64)) -> Option<(f64, f64)> {
        let (ex, ey) = (b.0 - a.0, b.1 - a.1);
        let elen = ex.hypot(ey);
        if elen < SAME {
            return None;
        }
        let mut best: Option<(f64, f64, f64)> = None;
        for i in 0..self.points.len() - 1 {
            let p = self.points[i];
            let (ux, uy) = self.direction(i);
            let len = self.along[i + 1] - self.along[i];
            // p + u·t = a + e·k, with 0 ≤ t ≤ len and 0 ≤ k ≤ 1.
            let det = ux * (-ey) - uy * (-ex);
            if det.abs() < 1e-12 {
                continue;
            }
            let (rx, ry) = (a.0 - p.0, a.1 - p.1);
            let t = (rx * (-ey) - ry * (-ex)) / det;
            let k = (ux * ry - uy * rx) / det;
            if (-1e-9..=len + 1e-9).contains(&t) && (-1e-9..=1.0 + 1e-9).contains(&k) && best.is_none_or(|b| k < b.2) {
                let cos = ((ux * ex + uy * ey) / elen).abs().min(1.0);
                best = Some((self.along[i] + t, cos.acos(), k));
            }
        }
        best.map(|(s, angle, _)| (s, angle))
    }

    /// A world point in the frame: the distance along the route of its nearest point, and
    /// its offset to the left of it. Beyond the ends, the end segments go on straight.
    pub fn to_frame(&self, x: f64, y: f64) -> (f64, f64) {
        let n = self.points.len() - 1;
        let mut best = (f64::INFINITY, 0.0, 0.0);
        for i in 0..n {
            let (ux, uy) = self.direction(i);
            let (px, py) = self.points[i];
            let (rx, ry) = (x - px, y - py);
            let len = self.along[i + 1] - self.along[i];
            let raw = rx * ux + ry * uy;
            let t = match (i == 0, i == n - 1) {
                (true, true) => raw,
                (true, false) => raw.min(len),
                (false, true) => raw.max(0.0),
                (false, false) => raw.clamp(0.0, len),
            };
            let (cx, cy) = (rx - ux * t, ry - uy * t);
            let dist = cx.hypot(cy);
            if dist < best.0 - 1e-9 {
                best = (dist, self.along[i] + t, ux * ry - uy * rx);
            }
        }
        (best.1, best.2)
    }
}

/// A pose in the frame as a world pose: (x, y, heading).
pub fn pose_to_world(path: Option<&Path>, x: f64, y: f64, heading: f64) -> (f64, f64, f64) {
    match path {
        None => (x, y, heading),
        Some(p) => {
            let (wx, wy) = p.to_world(x, y);
            (wx, wy, heading + p.heading_at(x))
        }
    }
}

/// A world pose in the frame: (s, d, heading from the route's direction).
pub fn pose_to_frame(path: Option<&Path>, x: f64, y: f64, heading: f64) -> (f64, f64, f64) {
    match path {
        None => (x, y, heading),
        Some(p) => {
            let (s, d) = p.to_frame(x, y);
            (s, d, wrap(heading - p.heading_at(s)))
        }
    }
}

/// A velocity in the frame at `s` as a world velocity, or back (`sign` -1).
pub fn rotate_at(path: Option<&Path>, s: f64, v: (f64, f64), sign: f64) -> (f64, f64) {
    match path {
        None => v,
        Some(p) => {
            let (sin, cos) = (sign * p.heading_at(s)).sin_cos();
            (v.0 * cos - v.1 * sin, v.0 * sin + v.1 * cos)
        }
    }
}

/// An angle in (−π, π].
pub fn wrap(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    let r = a.rem_euclid(t);
    if r > std::f64::consts::PI {
        r - t
    } else {
        r
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// East 20 m, then a quarter turn left (a polyline arc of radius 10), then north 20 m.
    fn left_turn() -> Path {
        let mut pts = vec![(0.0, 0.0), (20.0, 0.0)];
        for k in 1..=8 {
            let a = std::f64::consts::FRAC_PI_2 * f64::from(k) / 8.0;
            pts.push((20.0 + 10.0 * a.sin(), 10.0 - 10.0 * a.cos()));
        }
        pts.push((30.0, 30.0));
        Path::new(&pts).unwrap()
    }

    #[test]
    fn a_straight_path_along_x_is_the_world_shifted() {
        let p = Path::new(&[(0.0, 0.0), (100.0, 0.0), (100.0, 0.0), (200.0, 0.0)]).unwrap();
        assert!(p.along_x());
        assert_eq!(p.points().len(), 3, "the repeated point is dropped");
        assert_eq!(p.to_world(42.5, -3.2), (42.5, -3.2));
        assert_eq!(p.to_frame(42.5, -3.2), (42.5, -3.2));
        assert_eq!(p.to_frame(-5.0, 1.0), (-5.0, 1.0), "before the start the first segment goes on");
        assert_eq!(p.to_frame(230.0, 1.0), (230.0, 1.0), "past the end the last one goes on");
        assert!(!left_turn().along_x());
    }

    #[test]
    fn the_frame_and_the_world_agree_both_ways_through_a_turn() {
        let p = left_turn();
        let arc = p.length() - 40.0;
        assert!((arc - 15.67).abs() < 0.05, "a polyline arc of a quarter circle of 10 m: {arc}");
        for &(s, d) in &[(5.0, 1.5), (19.0, -1.0), (25.0, 0.0), (30.0, 1.0), (40.0, -2.0), (p.length() - 1.0, 2.5)] {
            let (x, y) = p.to_world(s, d);
            let (s2, d2) = p.to_frame(x, y);
            assert!((s - s2).abs() < 1e-6 && (d - d2).abs() < 1e-6, "({s}, {d}) -> ({x}, {y}) -> ({s2}, {d2})");
        }
        // 5 m up the northbound leg, 2 m to its left (west): x = 28, y = 15.
        let s = p.length() - 20.0 + 5.0;
        let (x, y) = p.to_world(s, 2.0);
        assert!((x - 28.0).abs() < 1e-9 && (y - 15.0).abs() < 1e-9, "({x}, {y})");
        assert!((p.heading_at(s) - std::f64::consts::FRAC_PI_2).abs() < 1e-9);
    }

    #[test]
    fn a_line_across_the_turn_is_found_where_it_crosses_and_at_its_angle() {
        let p = left_turn();
        // Across the northbound leg, 5 m up it: square to it.
        let (s, angle) = p.crossing((25.0, 15.0), (35.0, 15.0)).unwrap();
        assert!((s - (p.length() - 15.0)).abs() < 1e-9 && (angle - std::f64::consts::FRAC_PI_2).abs() < 1e-9, "{s} {angle}");
        // Along the eastbound leg's other lane, then on through the turn: at a shallow angle
        // where it meets the curve (an oncoming vehicle's line).
        let (s, angle) = p.crossing((40.0, 3.0), (-10.0, 3.0)).unwrap();
        assert!(s > 20.0 && s < p.length() - 20.0 && angle < 1.0, "{s} {angle}");
        assert!(p.crossing((0.0, 5.0), (10.0, 5.0)).is_none());
    }

    #[test]
    fn a_path_is_written_as_its_points_and_read_back_only_when_it_is_one() {
        let p = left_turn();
        let text = serde_json::to_string(&p).unwrap();
        assert!(text.starts_with("{\"points\":[") && !text.contains("along"), "{text}");
        assert_eq!(serde_json::from_str::<Path>(&text).unwrap(), p);
        let e = serde_json::from_str::<Path>("{\"points\":[[1.0,2.0]]}").unwrap_err().to_string();
        assert!(e.contains("needs two apart"), "{e}");
    }

    #[test]
    fn poses_and_velocities_turn_with_the_route() {
        let p = left_turn();
        let s = p.length() - 10.0;
        let (x, y, h) = pose_to_world(Some(&p), s, 0.0, 0.1);
        assert!((x - 30.0).abs() < 1e-9 && (y - 20.0).abs() < 1e-9);
        assert!((h - (std::f64::consts::FRAC_PI_2 + 0.1)).abs() < 1e-9);
        let (s2, d2, h2) = pose_to_frame(Some(&p), x, y, h);
        assert!((s2 - s).abs() < 1e-9 && d2.abs() < 1e-9 && (h2 - 0.1).abs() < 1e-9);
        // Walking west across the northbound leg is walking to the route's left.
        let (vx, vy) = rotate_at(Some(&p), s, (-1.2, 0.0), -1.0);
        assert!(vx.abs() < 1e-9 && (vy - 1.2).abs() < 1e-9, "({vx}, {vy})");
        let back = rotate_at(Some(&p), s, (vx, vy), 1.0);
        assert!((back.0 + 1.2).abs() < 1e-9 && back.1.abs() < 1e-9);
        assert_eq!(pose_to_world(None, 1.0, 2.0, 0.3), (1.0, 2.0, 0.3));
        assert!((wrap(3.0 * std::f64::consts::PI) - std::f64::consts::PI).abs() < 1e-9);
    }
}
