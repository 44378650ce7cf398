//! Footprint geometry: the ego rectangle against pedestrian discs, and the
//! constant-velocity time to collision (TTC) between them.
//!
//! SUMO 1.15 never reports vehicle–pedestrian collisions, so contact is decided here.

use nalgebra::{Rotation2, Vector2};

/// A point of the route frame `path` in the world.
pub fn point_in_world(path: Option<&crate::frame::Path>, x: f64, y: f64) -> Vector2<f64> {
    let (x, y) = path.map_or((x, y), |p| p.to_world(x, y));
    Vector2::new(x, y)
}

/// An oriented rectangle: centre, heading (rad), length along the heading, width across.
#[derive(Debug, Clone, Copy)]
pub struct Rect {
    pub center: Vector2<f64>,
    pub heading: f64,
    pub length: f64,
    pub width: f64,
}

impl Rect {
    /// The footprint of a rectangle in the route frame `path`, in the world (a straight
    /// frame: itself). Collisions are decided there, where a turn does not bend it.
    pub fn in_world(&self, path: Option<&crate::frame::Path>) -> Rect {
        let (x, y, heading) = crate::frame::pose_to_world(path, self.center.x, self.center.y, self.heading);
        Rect { center: Vector2::new(x, y), heading, ..*self }
    }

    /// A world point expressed in the rectangle's frame (x along the heading).
    fn into_local(self, p: Vector2<f64>) -> Vector2<f64> {
        Rotation2::new(-self.heading) * (p - self.center)
    }
    fn half(&self) -> Vector2<f64> {
        Vector2::new(self.length / 2.0, self.width / 2.0)
    }
}

/// Distance between the rectangle and a disc (0 when they touch or overlap).
pub fn rect_disc_distance(rect: &Rect, center: Vector2<f64>, radius: f64) -> f64 {
    let local = rect.into_local(center);
    let h = rect.half();
    let dx = (local.x.abs() - h.x).max(0.0);
    let dy = (local.y.abs() - h.y).max(0.0);
    ((dx * dx + dy * dy).sqrt() - radius).max(0.0)
}

/// Whether the rectangle and the disc touch.
pub fn rect_disc_contact(rect: &Rect, center: Vector2<f64>, radius: f64) -> bool {
    let local = rect.into_local(center);
    let h = rect.half();
    let dx = (local.x.abs() - h.x).max(0.0);
    let dy = (local.y.abs() - h.y).max(0.0);
    dx * dx + dy * dy <= radius * radius
}

/// Earliest time t ≥ 0 at which the disc, moving with velocity `disc_vel`, touches the
/// rectangle moving with `rect_vel` (both constant, the rectangle does not rotate).
/// `None` when they never touch.
pub fn time_to_collision(rect: &Rect, rect_vel: Vector2<f64>, center: Vector2<f64>, disc_vel: Vector2<f64>, radius: f64) -> Option<f64> {
    let p = rect.into_local(center);
    let v = Rotation2::new(-rect.heading) * (disc_vel - rect_vel);
    let h = rect.half();
    if rect_disc_contact(rect, center, radius) {
        return Some(0.0);
    }
    // The rounded rectangle (rect ⊕ disc) is the union of two crossed boxes and four
    // corner circles; the first entry into the union is the first entry into any part.
    let mut best: Option<f64> = None;
    let mut take = |t: Option<f64>| {
        if let Some(t) = t {
            if best.is_none_or(|b| t < b) {
                best = Some(t);
            }
        }
    };
    take(ray_box_entry(p, v, Vector2::new(h.x + radius, h.y)));
    take(ray_box_entry(p, v, Vector2::new(h.x, h.y + radius)));
    for (sx, sy) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
        take(ray_circle_entry(p, v, Vector2::new(sx * h.x, sy * h.y), radius));
    }
    best
}

/// First t ≥ 0 at which p + v t enters the axis-aligned box |x| ≤ h.x, |y| ≤ h.y.
fn ray_box_entry(p: Vector2<f64>, v: Vector2<f64>, h: Vector2<f64>) -> Option<f64> {
    let mut t_in = 0.0_f64;
    let mut t_out = f64::INFINITY;
    for i in 0..2 {
        if v[i].abs() < 1e-12 {
            if p[i].abs() > h[i] {
                return None;
            }
        } else {
            let a = (-h[i] - p[i]) / v[i];
            let b = (h[i] - p[i]) / v[i];
            let (lo, hi) = if a < b { (a, b) } else { (b, a) };
            t_in = t_in.max(lo);
            t_out = t_out.min(hi);
        }
    }
    (t_in <= t_out).then_some(t_in)
}

/// First t ≥ 0 at which p + v t is within `r` of `c`.
fn ray_circle_entry(p: Vector2<f64>, v: Vector2<f64>, c: Vector2<f64>, r: f64) -> Option<f64> {
    let d = p - c;
    let a = v.dot(&v);
    let b = 2.0 * d.dot(&v);
    let cc = d.dot(&d) - r * r;
    if cc <= 0.0 {
        return Some(0.0);
    }
    if a < 1e-12 {
        return None;
    }
    let disc = b * b - 4.0 * a * cc;
    if disc < 0.0 {
        return None;
    }
    let t = (-b - disc.sqrt()) / (2.0 * a);
    (t >= 0.0).then_some(t)
}

/// Whether the segment from `a` to `b` passes through the rectangle (Liang–Barsky
/// clipping in the rectangle's frame).
pub fn segment_hits_rect(rect: &Rect, a: Vector2<f64>, b: Vector2<f64>) -> bool {
    let (p, q) = (rect.into_local(a), rect.into_local(b));
    let d = q - p;
    let h = rect.half();
    let (mut t0, mut t1) = (0.0_f64, 1.0_f64);
    for (start, delta, half) in [(p.x, d.x, h.x), (p.y, d.y, h.y)] {
        if delta.abs() < 1e-12 {
            if start.abs() > half {
                return false;
            }
            continue;
        }
        let (mut ta, mut tb) = ((-half - start) / delta, (half - start) / delta);
        if ta > tb {
            std::mem::swap(&mut ta, &mut tb);
        }
        t0 = t0.max(ta);
        t1 = t1.min(tb);
        if t0 > t1 {
            return false;
        }
    }
    true
}

/// Whether two rectangles overlap (separating-axis test).
pub fn rects_overlap(a: &Rect, b: &Rect) -> bool {
    let corners = |r: &Rect| {
        let h = r.half();
        let rot = Rotation2::new(r.heading);
        [(1.0, 1.0), (1.0, -1.0), (-1.0, -1.0), (-1.0, 1.0)].map(|(sx, sy)| r.center + rot * Vector2::new(sx * h.x, sy * h.y))
    };
    let (ca, cb) = (corners(a), corners(b));
    for r in [a, b] {
        for axis in [Vector2::new(r.heading.cos(), r.heading.sin()), Vector2::new(-r.heading.sin(), r.heading.cos())] {
            let span = |cs: &[Vector2<f64>; 4]| {
                cs.iter().map(|c| c.dot(&axis)).fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| (lo.min(v), hi.max(v)))
            };
            let ((a0, a1), (b0, b1)) = (span(&ca), span(&cb));
            if a1 < b0 || b1 < a0 {
                return false;
            }
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ego_rect(x: f64, y: f64, heading: f64) -> Rect {
        Rect { center: Vector2::new(x, y), heading, length: 4.5, width: 1.8 }
    }

    #[test]
    fn distance_and_contact() {
        let r = ego_rect(0.0, 0.0, 0.0);
        // In front of the bumper by 1 m (centre at 2.25 + 1 + 0.25).
        let d = rect_disc_distance(&r, Vector2::new(3.5, 0.0), 0.25);
        assert!((d - 1.0).abs() < 1e-9, "{d}");
        assert!(!rect_disc_contact(&r, Vector2::new(3.5, 0.0), 0.25));
        assert!(rect_disc_contact(&r, Vector2::new(2.4, 0.0), 0.25));
        // Beside the body.
        let d = rect_disc_distance(&r, Vector2::new(0.0, 2.0), 0.25);
        assert!((d - (2.0 - 0.9 - 0.25)).abs() < 1e-9);
        // Corner: diagonal distance.
        let d = rect_disc_distance(&r, Vector2::new(2.25 + 3.0, 0.9 + 4.0), 0.0);
        assert!((d - 5.0).abs() < 1e-9);
    }

    #[test]
    fn rotated_rectangle() {
        let r = ego_rect(0.0, 0.0, std::f64::consts::FRAC_PI_2);
        // Now the long side points north: a point 2 m north touches, 2 m east does not.
        assert!(rect_disc_contact(&r, Vector2::new(0.0, 2.0), 0.25));
        assert!(!rect_disc_contact(&r, Vector2::new(2.0, 0.0), 0.25));
    }

    #[test]
    fn ttc_head_on() {
        let r = ego_rect(0.0, 0.0, 0.0);
        // Pedestrian standing 10 m ahead of the bumper; ego at 10 m/s.
        let p = Vector2::new(2.25 + 10.0 + 0.25, 0.0);
        let t = time_to_collision(&r, Vector2::new(10.0, 0.0), p, Vector2::zeros(), 0.25).unwrap();
        assert!((t - 1.0).abs() < 1e-9, "{t}");
    }

    #[test]
    fn ttc_crossing_pedestrian() {
        let r = ego_rect(0.0, 0.0, 0.0);
        // Pedestrian 20 m ahead, 3 m to the side, walking toward the lane at 1.5 m/s;
        // the ego at 10 m/s reaches x = 20 in about 1.8 s; by then the pedestrian is at
        // y = 0.3 — inside the footprint width.
        let p = Vector2::new(20.0, -3.0);
        let t = time_to_collision(&r, Vector2::new(10.0, 0.0), p, Vector2::new(0.0, 1.5), 0.25).expect("they meet");
        assert!(t > 1.0 && t < 2.0, "{t}");
        // The same pedestrian walking away never meets the car.
        assert!(time_to_collision(&r, Vector2::new(10.0, 0.0), p, Vector2::new(0.0, -1.5), 0.25).is_none());
    }

    #[test]
    fn ttc_diverging_and_parallel() {
        let r = ego_rect(0.0, 0.0, 0.0);
        // Behind the car and slower: never.
        let p = Vector2::new(-10.0, 0.0);
        assert!(time_to_collision(&r, Vector2::new(10.0, 0.0), p, Vector2::zeros(), 0.25).is_none());
        // Parallel in the next lane: never.
        let p = Vector2::new(30.0, 3.2);
        assert!(time_to_collision(&r, Vector2::new(10.0, 0.0), p, Vector2::zeros(), 0.25).is_none());
        // Touching now: zero.
        let p = Vector2::new(2.3, 0.0);
        assert_eq!(time_to_collision(&r, Vector2::new(10.0, 0.0), p, Vector2::zeros(), 0.25), Some(0.0));
    }

    #[test]
    fn ttc_corner_graze_matches_sampling() {
        // Compare the analytic answer with a fine time sampling of the distance.
        let r = ego_rect(0.0, 0.0, 0.1);
        let cases = [
            (Vector2::new(15.0, -4.0), Vector2::new(0.0, 1.3)),
            (Vector2::new(12.0, 2.5), Vector2::new(-0.5, -1.0)),
            (Vector2::new(8.0, -1.2), Vector2::new(0.3, 0.2)),
        ];
        let rv = Vector2::new(8.0 * 0.1f64.cos(), 8.0 * 0.1f64.sin());
        for (p, v) in cases {
            let analytic = time_to_collision(&r, rv, p, v, 0.25);
            let mut sampled = None;
            for i in 0..20000 {
                let t = i as f64 * 0.0005;
                let moved = Rect { center: r.center + rv * t, ..r };
                if rect_disc_contact(&moved, p + v * t, 0.25) {
                    sampled = Some(t);
                    break;
                }
            }
            match (analytic, sampled) {
                (Some(a), Some(s)) => assert!((a - s).abs() < 1e-3, "{a} vs {s}"),
                (None, None) => {}
                other => panic!("mismatch {other:?} for {p:?} {v:?}"),
            }
        }
    }

    #[test]
    fn segments_through_and_past_a_rectangle() {
        let r = Rect { center: Vector2::new(10.0, -3.7), heading: 0.0, length: 4.5, width: 1.8 };
        // Across it, into it, above it, parallel beside it.
        assert!(segment_hits_rect(&r, Vector2::new(0.0, 0.0), Vector2::new(14.0, -5.5)));
        assert!(segment_hits_rect(&r, Vector2::new(0.0, -3.7), Vector2::new(10.0, -3.7)));
        assert!(!segment_hits_rect(&r, Vector2::new(0.0, 0.0), Vector2::new(14.0, -2.0)));
        assert!(!segment_hits_rect(&r, Vector2::new(0.0, -2.7), Vector2::new(20.0, -2.7)));
        assert!(!segment_hits_rect(&r, Vector2::new(0.0, 0.0), Vector2::new(5.0, -5.0)), "stops short");
        let turned = Rect { heading: std::f64::consts::FRAC_PI_2, ..r };
        assert!(segment_hits_rect(&turned, Vector2::new(10.0, 0.0), Vector2::new(10.0, -1.6)), "reaches its end at y = -1.45");
    }

    #[test]
    fn rectangles_overlap_by_separating_axes() {
        let a = Rect { center: Vector2::new(0.0, 0.0), heading: 0.0, length: 4.5, width: 1.8 };
        let b = Rect { center: Vector2::new(4.0, 1.5), heading: 0.0, length: 4.5, width: 1.8 };
        assert!(rects_overlap(&a, &b));
        assert!(!rects_overlap(&a, &Rect { center: Vector2::new(4.0, 1.9), ..b }));
        assert!(!rects_overlap(&a, &Rect { center: Vector2::new(4.6, 0.0), ..b }));
        let rotated = Rect { center: Vector2::new(3.5, 0.0), heading: 0.7, ..b };
        assert!(rects_overlap(&a, &rotated));
    }
}
