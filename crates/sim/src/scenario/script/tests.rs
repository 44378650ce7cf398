//! Tests of the pedestrian scripts and their timing.
use super::*;

fn scenario(crossing: &str, script: &str) -> Scenario {
    Scenario::parse(
        &format!("name = \"t\"\n[crossing]\n{crossing}\n[[pedestrian]]\nside = \"south\"\nspeed = 1.5\nscript = {script}\n"),
        "t.toml",
    )
    .unwrap()
}

const MEET: &str = "impact_offset = 0\nimpact_delay = 0";

fn ego_at(x: f64, y: f64, speed: f64) -> Ego {
    Ego { x, y, heading: 0.0, speed, accel: 0.0, length: 4.5, width: 1.8 }
}

/// Run the actor beside an ego that holds its lane and speed; the pedestrian's y when
/// the ego's front reaches the crossing line.
fn y_when_ego_arrives(plan: &PedestrianPlan, mut ego: Ego) -> f64 {
    let mut a = PedestrianActor::new(plan.clone(), 13.89);
    let mut t = 0.0;
    while ego.front_x() < plan.x {
        a.advance(0.1, t, &ego);
        ego.x += ego.speed * 0.1;
        t += 0.1;
    }
    a.state.y
}

#[test]
fn same_seed_same_episode_different_seed_differs() {
    let s = scenario("x = { uniform = [50, 100] }", "[{ walk = \"far\" }]");
    let road = Road::reference();
    assert_eq!(s.instantiate(3, &road), s.instantiate(3, &road));
    assert_ne!(s.instantiate(3, &road).pedestrians[0].x, s.instantiate(4, &road).pedestrians[0].x);
}

#[test]
fn reference_trigger_waits_then_walks_across() {
    let s = scenario("trigger = 4", "[{ walk = \"far\" }]");
    let plan = s.instantiate(1, &Road::reference()).pedestrians[0].clone();
    assert_eq!(plan.start, PlanStart::Trigger { tta: 4.0 });
    let mut a = PedestrianActor::new(plan.clone(), 13.89);
    assert_eq!(a.state.y, -5.8);
    assert!(!a.advance(0.1, 0.0, &ego_at(plan.x - 100.0, 0.0, 8.0)), "far away: nothing happens");
    let near = ego_at(plan.x - 2.25 - 8.0 * 3.9, 0.0, 8.0);
    assert!(a.advance(0.1, 1.0, &near));
    assert_eq!(a.started_at, Some(1.0));
    assert!(a.state.vy > 0.0);
    for _ in 0..200 {
        a.advance(0.1, 1.0, &near);
    }
    assert!(a.is_done());
    assert!((a.state.y - 5.8).abs() < 1e-9);
}

#[test]
fn impact_timing_meets_the_ego_in_whichever_lane_it_holds() {
    let s = scenario(MEET, "[{ walk = \"far\" }]");
    let plan = s.instantiate(1, &Road::reference()).pedestrians[0].clone();
    for (lane_y, speed) in [(0.0, 8.0), (3.2, 8.0), (-3.2, 8.0), (0.0, 13.89), (3.2, 5.0)] {
        let y = y_when_ego_arrives(&plan, ego_at(5.0, lane_y, speed));
        // Within two steps of walking (0.15 m each): the start is checked once a step.
        assert!((y - lane_y).abs() < 0.31, "ego at y {lane_y}, {speed} m/s: pedestrian at {y}");
    }
    // A delay of 0.5 s: the pedestrian is 0.75 m short of the lane when the ego arrives.
    let late = scenario("impact_offset = 0\nimpact_delay = 0.5", "[{ walk = \"far\" }]");
    let plan = late.instantiate(1, &Road::reference()).pedestrians[0].clone();
    let y = y_when_ego_arrives(&plan, ego_at(5.0, 0.0, 8.0));
    assert!((y + 0.75).abs() < 0.31, "{y}");
}

#[test]
fn an_impact_lane_is_aimed_at_wherever_the_ego_is() {
    let s = scenario("impact_offset = 0\nimpact_delay = 0\nimpact_lane = 2", "[{ walk = \"far\" }]");
    let plan = s.instantiate(1, &Road::reference()).pedestrians[0].clone();
    // The ego holds the left lane: the pedestrian still reaches the middle lane's centre
    // as the ego arrives.
    let y = y_when_ego_arrives(&plan, ego_at(5.0, 3.2, 8.0));
    assert!(y.abs() < 0.31, "{y}");
}

#[test]
fn a_stopped_or_stopping_ego_never_starts_an_impact_timed_crossing() {
    let s = scenario(MEET, "[{ walk = \"far\" }]");
    let plan = s.instantiate(1, &Road::reference()).pedestrians[0].clone();
    let mut a = PedestrianActor::new(plan.clone(), 13.89);
    for i in 0..100 {
        assert!(!a.advance(0.1, i as f64 * 0.1, &ego_at(plan.x - 100.0, 0.0, 0.0)));
    }
    // At 6 m/s the crossing would start 23 m before the line (a 3.9 s lead). Braking
    // at 3 m/s² from 30 m before it to a stop 24 m short: no start while it brakes
    // (once it stands, the pedestrian takes it as yielding).
    let mut b = PedestrianActor::new(plan.clone(), 13.89);
    let mut ego = ego_at(plan.x - 2.25 - 60.0, 0.0, 6.0);
    while ego.speed > 0.5 {
        assert!(!b.advance(0.1, 0.0, &ego), "started with the ego {} m before the line at {} m/s", plan.x - ego.front_x(), ego.speed);
        ego.x += ego.speed * 0.1;
        if plan.x - ego.front_x() < 30.0 {
            ego.speed -= 0.3;
        }
    }
}

#[test]
fn a_waiting_pedestrian_crosses_once_the_ego_has_yielded() {
    let s = scenario(MEET, "[{ walk = \"far\" }]");
    let plan = s.instantiate(1, &Road::reference()).pedestrians[0].clone();
    let mut a = PedestrianActor::new(plan.clone(), 13.89);
    // Stopped 10 m before the line: the pedestrian waits YIELD_ACCEPT, then goes.
    let stopped = ego_at(plan.x - 2.25 - 10.0, 0.0, 0.0);
    let mut t = 0.0;
    while a.started_at.is_none() && t < 10.0 {
        a.advance(0.1, t, &stopped);
        t += 0.1;
    }
    assert!((t - YIELD_ACCEPT).abs() < 0.15, "started after {t} s");
    assert!(a.started_by_yield && a.state.crossing);
    // Stopped far from it (beyond YIELD_RANGE), it does not take that as yielding.
    let mut far = PedestrianActor::new(plan.clone(), 13.89);
    for i in 0..100 {
        far.advance(0.1, i as f64 * 0.1, &ego_at(plan.x - 2.25 - YIELD_RANGE - 5.0, 0.0, 0.0));
    }
    assert!(far.started_at.is_none());
    // Creeping at 1 m/s is not standing: the impact timing decides, not the yield.
    let mut creep = PedestrianActor::new(plan, 13.89);
    for i in 0..5 {
        creep.advance(0.1, i as f64 * 0.1, &ego_at(creep.plan.x - 2.25 - 25.0, 0.0, 1.0));
    }
    assert!(creep.started_at.is_none());
}

#[test]
fn a_see_saw_does_not_move_the_start_and_a_speed_up_after_braking_is_met() {
    let s = scenario(MEET, "[{ walk = \"far\" }]");
    let plan = s.instantiate(1, &Road::reference()).pedestrians[0].clone();
    // Where the ego's front is when the crossing starts, for a speed profile by step.
    let start_gap = |speed: &dyn Fn(usize) -> f64| {
        let mut a = PedestrianActor::new(plan.clone(), 13.89);
        let mut ego = ego_at(5.0, 0.0, speed(0));
        for i in 0..2000 {
            ego.speed = speed(i);
            if a.advance(0.1, i as f64 * 0.1, &ego) {
                return plan.x - ego.front_x();
            }
            ego.x += ego.speed * 0.1;
        }
        panic!("never started");
    };
    let steady = start_gap(&|_| 8.0);
    // Accelerate, decelerate (1.5 m/s each over 0.5 s) around a mean of 8 m/s: the
    // start moves by less than a metre from where a steady 8 m/s puts it.
    let saw = |i: usize| {
        let p = (i % 10) as f64 / 10.0;
        8.0 + if p < 0.5 { 3.0 * (p - 0.25) } else { 3.0 * (0.75 - p) }
    };
    assert!((start_gap(&saw) - steady).abs() < 1.0, "{} vs {steady}", start_gap(&saw));
    // Braking to 3.5 m/s, then speeding up to the limit: the start comes no later than
    // a steady drive at the limit would put it, give or take the trend's lag.
    let v_shape = |i: usize| {
        let t = i as f64 * 0.1;
        if t < 1.5 {
            8.0 - 3.0 * t
        } else {
            (3.5 + 3.0 * (t - 1.5)).min(13.89)
        }
    };
    let limit = start_gap(&|_| 13.89);
    assert!(start_gap(&v_shape) > 0.7 * limit, "{} vs {limit}", start_gap(&v_shape));
}

#[test]
fn arrival_holds_acceleration_up_to_the_limit() {
    let e = ego_at(0.0, 0.0, 8.0);
    assert!((ego_arrival(&e, 2.25 + 80.0, 8.0, 0.0, 13.89).unwrap() - 10.0).abs() < 1e-9);
    // 8 → 10 m/s in 2/3 s over 6 m, then 10 m/s.
    assert!((ego_arrival(&e, 2.25 + 6.0 + 10.0, 8.0, 3.0, 10.0).unwrap() - (2.0 / 3.0 + 1.0)).abs() < 1e-9);
    assert!(ego_arrival(&e, 2.25 + 17.0, 8.0, -2.0, 13.89).is_none(), "stops after 16 m");
    assert!(ego_arrival(&e, 1.0, 8.0, 0.0, 13.89).is_none(), "already past");
}

#[test]
fn turn_back_meets_the_ego_on_the_way_back() {
    let text = "name = \"t\"\n[crossing]\nimpact_offset = 0\nimpact_delay = 0\n[[pedestrian]]\nside = \"south\"\nspeed = 1.5\nimpact_pass = \"last\"\nscript = [{ walk = { past_ego = 2.0 } }, { wait = 1.0 }, { walk = \"near\" }]\n";
    let plan = Scenario::parse(text, "t.toml").unwrap().instantiate(2, &Road::reference()).pedestrians[0].clone();
    let mut a = PedestrianActor::new(plan.clone(), 13.89);
    let mut ego = ego_at(5.0, 0.0, 8.0);
    let (mut max_y, mut waited, mut t) = (f64::NEG_INFINITY, 0, 0.0);
    while ego.front_x() < plan.x {
        a.advance(0.1, t, &ego);
        max_y = max_y.max(a.state.y);
        waited += (a.state.crossing && a.state.vy == 0.0) as u32;
        ego.x += 0.8;
        t += 0.1;
    }
    assert!((max_y - 2.0).abs() < 1e-9, "turned 2 m past the ego's y: {max_y}");
    assert!(waited >= 9, "waited {waited} steps");
    // Within two steps of walking: the start is checked once a step.
    assert!(a.state.vy < 0.0 && a.state.y.abs() < 0.31, "walking back through the ego's y: {:?}", a.state);
    for _ in 0..100 {
        a.advance(0.1, t, &ego);
    }
    assert!((a.state.y + 5.8).abs() < 1e-9 && a.is_done());
}

#[test]
fn hesitation_stops_short_of_the_ego_and_relative_targets_stay_on_the_road() {
    let text = "name = \"t\"\n[[pedestrian]]\nside = \"south\"\nspeed = 1.5\nscript = [{ walk = { short_of_ego = 2.0 } }, { wait = 1.0 }, { walk = \"far\" }]\n";
    let plan = Scenario::parse(text, "t.toml").unwrap().instantiate(2, &Road::reference()).pedestrians[0].clone();
    assert_eq!(plan.route(0.0)[0], Route::Walk { to_y: -2.0, speed: 1.5 });
    match plan.route(-3.2)[0] {
        Route::Walk { to_y, .. } => assert!((to_y + 4.8).abs() < 1e-9, "clamped to the kerb: {to_y}"),
        other => panic!("{other:?}"),
    }
    // Lead time to the ego's y: 3.8 m, a 1 s wait, 2 m more.
    assert!((plan.pass_time(&plan.route(0.0), 0.0, Pass::First) - (3.8 / 1.5 + 1.0 + 2.0 / 1.5)).abs() < 1e-9);
}

#[test]
fn plans_round_trip_and_sessions_of_the_first_version_still_read() {
    let s = scenario(MEET, "[{ walk = { past_ego = 2.0 } }, { wait = 1.0 }, { walk = \"near\" }]");
    let plan = s.instantiate(5, &Road::reference()).pedestrians[0].clone();
    let text = serde_json::to_string(&plan).unwrap();
    assert_eq!(serde_json::from_str::<PedestrianPlan>(&text).unwrap(), plan);
    let old = r#"{"id":"ped0","radius":0.25,"x":71.5,"start_y":-5.8,"trigger":4.2,"steps":[{"walk":{"to_y":5.8,"speed":1.3}},{"wait":{"duration":2.0}}]}"#;
    let p: PedestrianPlan = serde_json::from_str(old).unwrap();
    assert_eq!(p.start, PlanStart::Trigger { tta: 4.2 });
    assert_eq!(p.steps, vec![Step::Walk { to: PlanTarget::Y(5.8), speed: 1.3 }, Step::Wait { duration: 2.0 }]);
    assert_eq!(p.kerbs, (-4.8, 4.8));
}

#[test]
fn parked_vehicles_stand_in_the_outer_lane_at_the_first_pedestrians_kerb() {
    let text =
        "name = \"t\"\n[crossing]\nx = 80\n[[pedestrian]]\nside = \"north\"\nscript = [{ walk = \"far\" }]\n[[parked]]\nx_offset = -3\n";
    let inst = Scenario::parse(text, "t.toml").unwrap().instantiate(1, &Road::reference());
    let p = &inst.parked[0];
    assert_eq!((p.x, p.y, p.length, p.width), (77.0, 3.2, 4.5, 1.8), "on the north outer lane's centre line");
    let bus = text.replace("x_offset = -3", "x_offset = 9\nlane = 1\nlength = 12.0");
    let inst = Scenario::parse(&bus, "t.toml").unwrap().instantiate(1, &Road::reference());
    assert_eq!((inst.parked[0].x, inst.parked[0].y, inst.parked[0].length), (89.0, -3.2, 12.0));
    let e = Scenario::parse(&bus.replace("lane = 1", "lane = 1\npedestrian = 1"), "t.toml").unwrap_err().to_string();
    assert!(e.contains("parked[0].pedestrian") && e.contains("has 1"), "{e}");
    let both = bus.replace("lane = 1", "lane = 1\nside = \"south\"");
    let e = Scenario::parse(&both, "t.toml").unwrap_err().to_string();
    assert!(e.contains("parked[0].lane") && e.contains("no `side`"), "{e}");
    let e = Scenario::parse(&bus.replace("lane = 1", "lane = \"inner\""), "t.toml").unwrap_err().to_string();
    assert!(e.contains("parked[0].lane") && e.contains("\"outer\""), "{e}");
}

#[test]
fn an_outer_lane_is_drawn_per_seed_and_chance_leaves_the_others_alone() {
    let text =
        "name = \"t\"\n[crossing]\nx = 80\n[[parked]]\nlane = \"outer\"\nx_offset = 9\nchance = 0.5\n[[parked]]\nlane = 2\nx_offset = 40\n";
    let s = Scenario::parse(text, "t.toml").unwrap();
    let road = Road::reference();
    let (mut south, mut north, mut absent) = (0, 0, 0);
    for seed in 1..=200 {
        let inst = s.instantiate(seed, &road);
        match inst.parked.iter().find(|p| p.id == "parked0").map(|p| p.y) {
            Some(y) if y < 0.0 => south += 1,
            Some(_) => north += 1,
            None => absent += 1,
        }
        let second = inst.parked.iter().find(|p| p.id == "parked1").unwrap();
        assert_eq!((second.x, second.y), (120.0, 0.0));
    }
    assert!(south > 30 && north > 30 && absent > 70, "south {south}, north {north}, absent {absent}");
}

#[test]
fn distractors_walk_along_the_sidewalk_and_never_count_as_crossing() {
    let text = "name = \"t\"\n[crossing]\nx = 80\n[[pedestrian]]\nside = \"south\"\ncrosses = false\nspeed = 1.0\nscript = [{ walk = { along = -10 } }, { wait = 5 }]\n";
    let inst = Scenario::parse(text, "t.toml").unwrap().instantiate(1, &Road::reference());
    let mut a = PedestrianActor::new(inst.pedestrians[0].clone(), 13.89);
    let far = ego_at(5.0, 0.0, 8.0);
    for i in 0..50 {
        a.advance(0.1, i as f64 * 0.1, &far);
        assert!(!a.state.crossing && a.state.y == -5.8);
    }
    assert!((a.state.x - 75.0).abs() < 1e-9 && a.state.vx < 0.0, "{:?}", a.state);
    for i in 50..200 {
        a.advance(0.1, i as f64 * 0.1, &far);
    }
    assert!((a.state.x - 70.0).abs() < 1e-9 && a.state.vx == 0.0 && a.started_at.is_none());
    assert_eq!(inst.time_budget(187.0, &Road::reference()), Some(1.5 * 18.7), "nobody crosses: the route alone");
}
