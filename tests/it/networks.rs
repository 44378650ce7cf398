//! Scenarios on SUMO networks: a route through a junction, its crossings, the scenarios
//! `scenarios generate` writes for them, and bad networks and routes refused in words.
//! The hand-made networks and the small OpenStreetMap town (town.osm: a crossroads of
//! streets tagged with sidewalks) are tests/fixtures/networks/; the grid is made by
//! netgenerate at test time (needs_sumo).

use crate::support::bin::{self, run_in, scratch, text};
use std::path::{Path, PathBuf};

fn fixture(name: &str) -> PathBuf {
    Path::new(bin::ROOT).join("tests/fixtures/networks").join(name)
}

/// A scenario file on `net` with `route`, its pedestrian crossing at `crossing`.
fn scenario(dir: &Path, net: &Path, route: &[&str], crossing: &str) -> PathBuf {
    let path = dir.join("s.toml");
    let route: Vec<String> = route.iter().map(|e| format!("\"{e}\"")).collect();
    std::fs::write(
        &path,
        format!(
            "name = \"t\"\n[network]\nfile = \"{}\"\nroute = [{}]\n[crossing]\nid = \"{crossing}\"\n[[pedestrian]]\nside = \"random\"\nspeed = 1.4\nscript = [{{ walk = \"far\" }}]\n",
            net.display(),
            route.join(", ")
        ),
    )
    .unwrap();
    path
}

#[test]
fn check_finds_the_route_through_the_turn_and_its_crossing() {
    let dir = scratch();
    let s = scenario(dir.path(), &fixture("turn.net.xml"), &["in", "up"], ":J_c0");
    let out = run_in(dir.path(), &["scenarios", "check", s.to_str().unwrap(), "--json"]);
    let (o, e) = text(&out);
    assert!(out.status.success(), "{e}");
    let v: serde_json::Value = serde_json::from_str(&o).unwrap();
    assert_eq!(v["edges"], 4, "in, out, up, on: {o}");
    assert_eq!(v["route"][1][0], "up");
    let on = v["on_route"].as_array().unwrap();
    assert_eq!(on.len(), 1);
    // The crossing lies 2 m up the northbound edge, past the turn's internal lane.
    let s_up = v["route"][1][2].as_f64().unwrap();
    assert!((on[0]["s"].as_f64().unwrap() - (s_up + 2.0)).abs() < 1e-6, "{o}");
    assert!(v["conflicts"][0].as_str().unwrap().contains("crossing :J_c0"), "{o}");
}

#[test]
fn a_pedestrian_steps_off_a_sidewalk_of_the_route_away_from_the_crossings() {
    let dir = scratch();
    let s = scenario(dir.path(), &fixture("turn.net.xml"), &["in", "up"], ":J_c0");
    let with = |sidewalk: &str| {
        let toml = std::fs::read_to_string(&s).unwrap().replace("id = \":J_c0\"", &format!("sidewalk = \"{sidewalk}\"\nat = 40.0"));
        std::fs::write(&s, toml).unwrap();
        let out = run_in(dir.path(), &["scenarios", "check", s.to_str().unwrap(), "--json"]);
        let (o, e) = text(&out);
        (out.status.code(), o, e)
    };
    // 40 m up the northbound edge's sidewalk: the route's turn lies before it.
    let (code, o, e) = with("up_0");
    assert_eq!(code, Some(0), "{e}");
    let v: serde_json::Value = serde_json::from_str(&o).unwrap();
    let conflict = v["conflicts"][0].as_str().unwrap();
    assert!(conflict.contains("off the sidewalk up_0"), "{conflict}");
    let along: f64 = conflict.split(" m along").next().unwrap().rsplit(' ').next().unwrap().parse().unwrap();
    let up = v["route"][1][2].as_f64().unwrap();
    assert!((along + 5.0 - (up + 40.0)).abs() < 0.06, "{conflict}: the edge begins {up} m along the route");
    for (lane, want) in [("up_1", "is not a sidewalk"), ("up_9", "has no lane `up_9`")] {
        let s2 = scenario(dir.path(), &fixture("turn.net.xml"), &["in", "up"], ":J_c0");
        let toml = std::fs::read_to_string(&s2).unwrap().replace("id = \":J_c0\"", &format!("sidewalk = \"{lane}\""));
        std::fs::write(&s2, toml).unwrap();
        let out = run_in(dir.path(), &["scenarios", "check", s2.to_str().unwrap()]);
        assert_eq!(out.status.code(), Some(2));
        assert!(text(&out).1.contains(want), "{lane}: {}", text(&out).1);
    }
}

#[test]
fn bad_networks_and_routes_are_refused_in_words() {
    let dir = scratch();
    let check = |net: &Path, route: &[&str], crossing: &str| {
        let s = scenario(dir.path(), net, route, crossing);
        let out = run_in(dir.path(), &["scenarios", "check", s.to_str().unwrap()]);
        let (_, e) = text(&out);
        assert_eq!(out.status.code(), Some(2), "bad input: {e}");
        assert!(!e.contains("panicked"), "{e}");
        e
    };
    let turn = fixture("turn.net.xml");
    let e = check(&turn, &["up", "in"], ":J_c0");
    assert!(e.contains("the route does not connect: no lane of `up` leads to `in`"), "{e}");
    let e = check(&turn, &["in", "nowhere"], ":J_c0");
    assert!(e.contains("has no edge `nowhere`"), "{e}");
    let e = check(&turn, &["in", "up"], ":K_c9");
    assert!(e.contains("has no crossing `:K_c9` (the route passes: :J_c0)"), "{e}");
    let e = check(&turn, &["in", "on"], ":J_c0");
    assert!(e.contains("the crossing `:J_c0` is not on the ego's route (the route passes: none)"), "{e}");
    let e = check(&fixture("plain.net.xml"), &["a", "b"], ":J_c0");
    assert!(e.contains("no sidewalks or crossings at all"), "{e}");
    let e = check(&dir.path().join("missing.net.xml"), &["a"], ":J_c0");
    assert!(e.contains("missing.net.xml does not exist"), "{e}");
    std::fs::write(dir.path().join("garbage.net.xml"), "<routes/>").unwrap();
    let e = check(&dir.path().join("garbage.net.xml"), &["a"], ":J_c0");
    assert!(e.contains("not a SUMO network"), "{e}");
    // generate says the same of a network without sidewalks.
    let out = run_in(dir.path(), &["scenarios", "generate", "--net", fixture("plain.net.xml").to_str().unwrap(), "--route", "a,b"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out).1.contains("has no sidewalks"), "{}", text(&out).1);
}

mod needs_sumo {
    use super::*;

    /// A batch of the expert and the constant driver over 3 seeds ran, and in `out`'s
    /// results the constant driver meets the pedestrian in every episode, the expert in none.
    fn constant_hits_and_expert_yields(batch: &std::process::Output, out: &Path) {
        assert!(batch.status.success(), "{}", text(batch).1);
        let results: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("results.json")).unwrap()).unwrap();
        for c in results["conditions"].as_array().unwrap() {
            let want = if c["policy"] == "constant" { 3.0 } else { 0.0 };
            assert_eq!(c["collisions"].as_f64(), Some(want), "{c}");
        }
    }

    /// A 3 × 3 grid of 100 m blocks with sidewalks and crossings, made by netgenerate.
    fn grid(dir: &Path) -> PathBuf {
        let net = dir.join("grid.net.xml");
        let out = std::process::Command::new("netgenerate")
            .env("SUMO_HOME", "/usr/share/sumo")
            .args(["--grid", "--grid.number", "3", "--grid.length", "100", "--sidewalks.guess", "--crossings.guess", "-o"])
            .arg(&net)
            .output()
            .expect("netgenerate runs (scripts/setup installs sumo)");
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        net
    }

    #[test]
    #[ignore = "needs SUMO; scripts/test runs it"]
    fn a_grid_s_crossings_become_scenarios_the_ego_drives_through_its_turns() {
        let dir = scratch();
        let net = grid(dir.path());
        let out =
            run_in(dir.path(), &["scenarios", "generate", "--net", net.to_str().unwrap(), "--route", "A0B0,B0B1,B1C1", "--out-dir", "gen"]);
        let (o, e) = text(&out);
        assert!(out.status.success(), "{e}");
        // Left at B0, right at B1: the crossing before and after each turn.
        let files: Vec<PathBuf> =
            o.lines().filter(|l| l.contains(".toml")).map(|l| PathBuf::from(l.split_whitespace().next().unwrap())).collect();
        assert_eq!(files.len(), 4, "{o}");
        for c in [":B0_c2", ":B0_c0", ":B1_c2", ":B1_c1"] {
            assert!(o.contains(&format!("crossing {c} at")), "{c}: {o}");
        }
        let list: Vec<String> = files.iter().map(|f| dir.path().join(f).display().to_string()).collect();
        let out = run_in(
            dir.path(),
            &["batch", "--scenario", &list.join(","), "--policy", "expert,constant", "--seeds", "4", "-j", "2", "--out-dir", "b"],
        );
        let (_, e) = text(&out);
        assert!(out.status.success(), "SUMO held the ego on its route through both turns: {e}");
        let results: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.path().join("b/results.json")).unwrap()).unwrap();
        let rows = results["conditions"].as_array().unwrap_or_else(|| panic!("{results}"));
        let rate = |policy: &str, what: &str| -> Vec<f64> {
            rows.iter().filter(|r| r["policy"] == policy).map(|r| r[what].as_f64().unwrap_or_else(|| panic!("{what} in {r}"))).collect()
        };
        assert!(rate("constant", "collisions").iter().all(|&c| c == 4.0), "the constant driver meets every pedestrian: {results}");
        // A route straight on through the grid (along world x, its own frame) meets its
        // pedestrians where its crossings are too.
        let out =
            run_in(dir.path(), &["scenarios", "generate", "--net", net.to_str().unwrap(), "--route", "A0B0,B0C0", "--out-dir", "straight"]);
        let (o, e) = text(&out);
        assert!(out.status.success(), "{e}");
        let straight: Vec<String> = o
            .lines()
            .filter(|l| l.contains(".toml"))
            .map(|l| dir.path().join(l.split_whitespace().next().unwrap()).display().to_string())
            .collect();
        constant_hits_and_expert_yields(
            &run_in(
                dir.path(),
                &["batch", "--scenario", &straight.join(","), "--policy", "expert,constant", "--seeds", "3", "--out-dir", "bs"],
            ),
            &dir.path().join("bs"),
        );
        // Vehicles from a route file drive beside the ego: one oncoming on the road it
        // turns into is seen in the route's frame, in the lane to its left, coming at it.
        let cars = dir.path().join("cars.rou.xml");
        std::fs::write(
            &cars,
            r#"<routes><vType id="car" maxSpeed="11"/><vehicle id="car0" type="car" depart="0" departSpeed="max"><route edges="A1B1 B1B0 B0A0"/></vehicle></routes>"#,
        )
        .unwrap();
        let with_cars = dir.path().join("cars.toml");
        let toml = std::fs::read_to_string(dir.path().join(&files[1])).unwrap();
        std::fs::write(&with_cars, toml.replace("\n[crossing]", &format!("vehicles = \"{}\"\n\n[crossing]", cars.display()))).unwrap();
        let out = run_in(dir.path(), &["run", "--scenario", with_cars.to_str().unwrap(), "--policy", "expert", "--out-dir", "cars"]);
        assert!(out.status.success(), "{}", text(&out).1);
        let session = std::fs::read_dir(dir.path().join("cars")).unwrap().flatten().next().unwrap().path();
        let seen: Vec<(f64, f64)> = std::fs::read_to_string(&session)
            .unwrap()
            .lines()
            .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
            .filter(|r| r["type"] == "decision")
            .flat_map(|r| r["vehicles"].as_array().cloned().unwrap_or_default())
            .map(|v| (v["x"].as_f64().unwrap(), v["y"].as_f64().unwrap()))
            .collect();
        assert!(seen.len() >= 3, "the oncoming car is seen: {seen:?}");
        assert!(seen.iter().all(|&(_, y)| (y - 3.2).abs() < 0.5), "in the lane to the ego's left: {seen:?}");
        assert!(seen.windows(2).any(|w| w[1].0 < w[0].0), "coming at the ego: {seen:?}");
        let missing = dir.path().join("missing.toml");
        std::fs::write(&missing, std::fs::read_to_string(&with_cars).unwrap().replace("cars.rou.xml", "nowhere.rou.xml")).unwrap();
        let out = run_in(dir.path(), &["run", "--scenario", missing.to_str().unwrap()]);
        assert_eq!(out.status.code(), Some(2));
        assert!(text(&out).1.contains("nowhere.rou.xml does not exist"), "{}", text(&out).1);
        // The expert stops for a pedestrian waiting beside its lane and lets it cross,
        // before and after each turn.
        assert!(rate("expert", "collisions").iter().all(|&c| c == 0.0), "the expert yields at every crossing: {results}");
        assert!(rate("expert", "success_rate").iter().all(|&r| r == 1.0), "and drives on past it in time: {results}");
    }

    /// `scenarios generate` over the shipped OpenStreetMap town, into `dir/town`: the files.
    pub(super) fn town_files(dir: &Path) -> Vec<String> {
        town(dir)
    }

    fn town(dir: &Path) -> Vec<String> {
        let osm = fixture("town.osm");
        let out = crosswalk()
            .env("XDG_CACHE_HOME", dir.join("cache"))
            .args(["scenarios", "generate", "--net", osm.to_str().unwrap(), "--route", "101#0,102#1", "--out-dir"])
            .arg(dir.join("town"))
            .output()
            .unwrap();
        let (o, e) = text(&out);
        assert!(out.status.success(), "{e}");
        // The left turn at the crossroads passes the crossing before it and the one after.
        assert!(o.contains("crossing :2_c2 at") && o.contains("crossing :2_c3 at"), "{o}");
        o.lines().filter(|l| l.contains(".toml")).map(|l| l.split_whitespace().next().unwrap().to_string()).collect()
    }

    fn crosswalk() -> std::process::Command {
        bin::crosswalk()
    }

    #[test]
    #[ignore = "needs SUMO; scripts/test runs it"]
    fn an_openstreetmap_town_is_imported_its_crossings_generated_and_driven() {
        let dir = scratch();
        let files = town(dir.path());
        assert_eq!(files.len(), 2, "{files:?}");
        let cache = dir.path().join("cache");
        let run = |args: &[&str]| crosswalk().env("XDG_CACHE_HOME", &cache).current_dir(dir.path()).args(args).output().unwrap();
        let out = run(&["scenarios", "check", &files[1]]);
        let (o, e) = text(&out);
        assert!(out.status.success(), "{e}");
        assert!(o.contains("crossings on the route: 2") && o.contains("edge 102#1"), "{o}");
        let out = run(&["run", "--scenario", &files[1], "--policy", "expert", "--out-dir", "s"]);
        let (o, e) = text(&out);
        assert!(out.status.success(), "{e}");
        assert!(o.contains("outcome: finished"), "{o}");
        let out = run(&["batch", "--scenario", &files.join(","), "--policy", "expert,constant", "--seeds", "3", "--out-dir", "b"]);
        constant_hits_and_expert_yields(&out, &dir.path().join("b"));
    }

    #[test]
    #[ignore = "needs SUMO; scripts/test runs it"]
    fn an_openstreetmap_file_netconvert_rejects_is_named() {
        let dir = scratch();
        let bad = dir.path().join("broken.osm");
        std::fs::write(&bad, "<osm version=\"0.6\"><way id=\"1\"><nd ref=\"7\"/>").unwrap();
        let out = crosswalk()
            .env("XDG_CACHE_HOME", dir.path().join("cache"))
            .args(["scenarios", "generate", "--net", bad.to_str().unwrap(), "--route", "1"])
            .output()
            .unwrap();
        let (_, e) = text(&out);
        assert_eq!(out.status.code(), Some(2), "{e}");
        assert!(e.contains("broken.osm could not be converted") && e.contains("netconvert"), "{e}");
        assert!(!e.contains("panicked"), "{e}");
        // Nothing half-made is left in the cache.
        let cached: Vec<_> =
            std::fs::read_dir(dir.path().join("cache/crosswalk/networks")).map(|d| d.flatten().collect()).unwrap_or_default();
        assert!(cached.is_empty(), "{cached:?}");
    }
}

mod needs_tmux {
    use super::*;
    use crate::support::tmux::{curate_command, Tmux};

    /// The curation screen on a scenario generated from the OpenStreetMap town: the ego's
    /// decisions at the turn are stored into a bank.
    #[test]
    #[ignore = "needs SUMO and tmux; scripts/test runs it"]
    fn curate_runs_on_a_scenario_of_an_openstreetmap_town() {
        let dir = scratch();
        let files = needs_sumo::town_files(dir.path());
        let tmux = Tmux::new("osm");
        let command = curate_command(dir.path(), &format!("--scenario {} --seed 1 --policy expert --pause every", files[1]));
        tmux.start("t1", &format!("export XDG_CACHE_HOME={}; {command}", dir.path().join("cache").display()));
        tmux.wait("t1", "the screen paused at a decision", |s| s.contains("Prompt") && s.contains("PAUSED"));
        tmux.keys("t1", "a");
        tmux.wait("t1", "an entry stored", |s| s.contains("bank bank 1"));
        tmux.keys("t1", "q");
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(20);
        while !tmux.cmd(&["list-sessions"]).is_empty() && std::time::Instant::now() < deadline {
            std::thread::sleep(std::time::Duration::from_millis(100));
        }
        let bank = crosswalk_memory::Bank::open(&dir.path().join("bank"), &crosswalk_memory::MemoryConfig::default()).unwrap();
        assert_eq!(bank.live_len(), 1);
    }
}
