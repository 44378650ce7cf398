//! The kinematic planner that executes a tactical action over the decision horizon:
//! x += v cos θ Δt, y += v sin θ Δt, θ += kθ(θtarget − θ), v += aΔt,
//! a = clamp((vtarget − v)/Δt, ±amax).

use crate::config::EgoConfig;
use crosswalk_base::action::Action;
use crosswalk_base::world::{Ego, Road};
use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

/// The planner's targets: the road lane to drive in and the speed to hold.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Targets {
    pub lane: i32,
    pub speed: f64,
}

#[derive(Debug, Clone)]
pub struct Planner {
    pub ego: Ego,
    pub targets: Targets,
    lane_y: Vec<(i32, f64)>,
    lane_range: (i32, i32),
    speed_limit: f64,
    a_max: f64,
    /// The hardest braking, m/s² (`a_max` unless the vehicle's is given).
    brake: f64,
    k_theta: f64,
    lookahead: f64,
}

impl Planner {
    pub fn new(cfg: &EgoConfig, road: &Road, start_speed: f64) -> Planner {
        let lane_range = road.road_lane_range();
        let start_lane = cfg.start_lane.clamp(lane_range.0, lane_range.1);
        let y = road.lane(start_lane).map_or(0.0, |l| l.y_center);
        Planner {
            ego: Ego { x: cfg.start_x, y, heading: 0.0, speed: start_speed, accel: 0.0, length: cfg.length, width: cfg.width },
            targets: Targets { lane: start_lane, speed: start_speed },
            lane_y: road.road_lanes().map(|l| (l.index, l.y_center)).collect(),
            lane_range,
            speed_limit: cfg.speed_limit,
            a_max: cfg.a_max,
            brake: cfg.a_max,
            k_theta: cfg.k_theta,
            lookahead: cfg.lane_change_lookahead,
        }
    }

    /// The same planner, braking at up to `brake` m/s² (a test vehicle's own bound).
    pub fn with_brake(mut self, brake: f64) -> Planner {
        self.brake = brake;
        self
    }

    /// Set the targets for a new action held over `horizon` seconds. A lane change goes to
    /// the adjacent road lane (clamped to the road); speed changes are what a_max allows
    /// over the horizon, within [0, speed limit].
    pub fn apply(&mut self, action: Action, horizon: f64) {
        let v = self.ego.speed;
        let dv = self.a_max * horizon;
        let (lo, hi) = self.lane_range;
        match action {
            Action::Idle => self.targets.speed = v,
            Action::Accelerate => self.targets.speed = (v + dv).min(self.speed_limit),
            Action::Decelerate => self.targets.speed = (v - self.brake * horizon).max(0.0),
            Action::TurnLeft => {
                self.targets.lane = (self.targets.lane + 1).clamp(lo, hi);
                self.targets.speed = v;
            }
            Action::TurnRight => {
                self.targets.lane = (self.targets.lane - 1).clamp(lo, hi);
                self.targets.speed = v;
            }
        }
    }

    fn target_y(&self) -> f64 {
        self.lane_y.iter().find(|(i, _)| *i == self.targets.lane).map_or(self.ego.y, |(_, y)| *y)
    }

    /// Advance the ego by one step of `dt` seconds.
    pub fn step(&mut self, dt: f64) {
        let target_y = self.target_y();
        let e = &mut self.ego;
        let pos = Vector2::new(e.x, e.y) + Vector2::new(e.heading.cos(), e.heading.sin()) * (e.speed * dt);
        e.x = pos.x;
        e.y = pos.y;
        let theta_target = (target_y - e.y).atan2(self.lookahead);
        e.heading += self.k_theta * (theta_target - e.heading);
        let a = ((self.targets.speed - e.speed) / dt).clamp(-self.brake, self.a_max);
        e.accel = a;
        e.speed = (e.speed + a * dt).max(0.0);
    }

    /// Lateral distance still to go to the target lane centre.
    pub fn lateral_error(&self) -> f64 {
        self.target_y() - self.ego.y
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn planner() -> Planner {
        Planner::new(&EgoConfig::default(), &Road::reference(), 8.0)
    }

    #[test]
    fn idle_keeps_speed_and_lane() {
        let mut p = planner();
        p.apply(Action::Idle, 0.5);
        for _ in 0..5 {
            p.step(0.1);
        }
        assert!((p.ego.speed - 8.0).abs() < 1e-12);
        assert!((p.ego.x - (5.0 + 8.0 * 0.5)).abs() < 1e-9);
        assert_eq!(p.ego.y, 0.0);
    }

    #[test]
    fn accelerate_is_bounded_by_a_max_and_limit() {
        let mut p = planner();
        p.apply(Action::Accelerate, 0.5);
        p.step(0.1);
        assert!((p.ego.accel - 3.0).abs() < 1e-12);
        for _ in 0..4 {
            p.step(0.1);
        }
        assert!((p.ego.speed - 9.5).abs() < 1e-9, "{}", p.ego.speed);
        for _ in 0..40 {
            p.apply(Action::Accelerate, 0.5);
            for _ in 0..5 {
                p.step(0.1);
            }
        }
        assert!((p.ego.speed - 13.89).abs() < 1e-9);
    }

    #[test]
    fn decelerate_stops_at_zero() {
        let mut p = planner();
        for _ in 0..20 {
            p.apply(Action::Decelerate, 0.5);
            for _ in 0..5 {
                p.step(0.1);
            }
        }
        assert_eq!(p.ego.speed, 0.0);
        assert!(p.ego.accel >= -3.0);
    }

    #[test]
    fn a_vehicle_s_own_braking_bounds_a_deceleration() {
        let mut p = planner().with_brake(8.0);
        p.apply(Action::Decelerate, 0.5);
        p.step(0.1);
        assert!((p.ego.accel + 8.0).abs() < 1e-12, "{}", p.ego.accel);
        for _ in 0..4 {
            p.step(0.1);
        }
        assert!((p.ego.speed - 4.0).abs() < 1e-9, "{}", p.ego.speed);
        // Speeding up keeps the engine's bound.
        p.apply(Action::Accelerate, 0.5);
        p.step(0.1);
        assert!((p.ego.accel - 3.0).abs() < 1e-12);
    }

    #[test]
    fn lane_change_reaches_adjacent_lane_and_clamps() {
        let mut p = planner();
        p.apply(Action::TurnLeft, 0.5);
        assert_eq!(p.targets.lane, 3);
        for _ in 0..60 {
            p.step(0.1);
        }
        assert!((p.ego.y - 3.2).abs() < 0.1, "y = {}", p.ego.y);
        assert!(p.ego.heading.abs() < 0.02);
        p.apply(Action::TurnLeft, 0.5);
        assert_eq!(p.targets.lane, 3, "no road lane left of lane 3");
        p.apply(Action::TurnRight, 0.5);
        p.apply(Action::TurnRight, 0.5);
        p.apply(Action::TurnRight, 0.5);
        assert_eq!(p.targets.lane, 1);
    }
}
