//! The Euro NCAP suite read from OpenSCENARIO (crates/openscenario). These tests need the
//! suite at `../shared/ncap` beside the repository (a clone of vectorgrp/OSC-NCAP-scenarios
//! there works too); where it is absent they say so and skip.

use crate::support;

use crosswalk_openscenario::suite;
use crosswalk_openscenario::Position;
use std::path::{Path, PathBuf};

/// The suite beside the repository, if it is there.
fn suite_dir() -> Option<PathBuf> {
    let dir = Path::new(support::bin::ROOT).join("../shared/ncap");
    if dir.join("OpenSCENARIO/NCAP/AEB_VRU_2023").is_dir() {
        Some(dir)
    } else {
        eprintln!("skipped: no Euro NCAP suite at {} (clone vectorgrp/OSC-NCAP-scenarios there to run this test)", dir.display());
        None
    }
}

/// The cases a variation file declares, counted from its XML alone (not by the reader):
/// the product of each single distribution's values and each value-set distribution's sets.
fn declared_in(path: &Path) -> usize {
    let text = std::fs::read_to_string(path).unwrap();
    let doc = roxmltree::Document::parse(&text).unwrap();
    let mut n = 1;
    for d in doc.descendants().filter(|d| d.has_tag_name("DeterministicSingleParameterDistribution")) {
        let elements = d.descendants().filter(|e| e.has_tag_name("Element")).count();
        n *= if elements > 0 {
            elements
        } else {
            let range = d.descendants().find(|e| e.has_tag_name("DistributionRange")).unwrap();
            let limits = range.descendants().find(|e| e.has_tag_name("Range")).unwrap();
            let num = |n: roxmltree::Node, a: &str| n.attribute(a).unwrap().parse::<f64>().unwrap();
            ((num(limits, "upperLimit") - num(limits, "lowerLimit")) / num(range, "stepWidth")).round() as usize + 1
        };
    }
    for d in doc.descendants().filter(|d| d.has_tag_name("ValueSetDistribution")) {
        n *= d.children().filter(|s| s.has_tag_name("ParameterValueSet")).count();
    }
    n
}

#[test]
fn every_file_of_the_suite_reads_with_the_cases_it_declares() {
    let Some(dir) = suite_dir() else { return };
    let files = suite::files(&dir).unwrap();
    assert!(files.len() >= 40, "{} files", files.len());
    let (mut read, mut refused) = (0, Vec::new());
    for path in &files {
        let f = suite::read_file(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let name = path.file_name().unwrap().to_string_lossy().to_string();
        if f.variation {
            assert_eq!(f.declared, declared_in(path), "{name}: the cases it declares");
        }
        // Reversing, and the motorcyclist's turn (whose scenario file the suite lacks), are
        // refused with their reason; every other file reads whole, the turns across the
        // junction (CPTA) too.
        let turns = ["CPRA", "CMFtap"].iter().find(|t| name.contains(*t));
        match (&f.refused, turns) {
            (Some(e), Some(t)) => {
                let why = e.to_string();
                let want = match *t {
                    "CPRA" => "reversing",
                    _ => "is not in the suite",
                };
                assert!(e.unsupported && why.contains(want), "{name}: {why}");
                refused.push(name);
            }
            (None, None) => {
                assert_eq!(f.cases.len(), f.declared, "{name}");
                read += f.cases.len();
            }
            (Some(e), None) => panic!("{name} is refused: {e}"),
            (None, Some(_)) => panic!("{name} reads, but reversing should be refused"),
        }
    }
    assert_eq!(refused.len(), 8, "{refused:?}");
    assert!(read >= 120, "{read} cases read");
}

#[test]
fn a_case_has_its_parameters_entities_and_timing() {
    let Some(dir) = suite_dir() else { return };
    let path = suite::folder(&dir).join("Variations/NCAP_AEB_VRU_CPNCO-50_Variation_2023.xosc");
    let f = suite::read_file(&path).unwrap();
    let names: Vec<&str> = f.cases.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(names.first(), Some(&"CPNCO-50 @ 10 km/h"));
    assert_eq!(names.last(), Some(&"CPNCO-50 @ 60 km/h"));
    let case = f.cases.iter().find(|c| c.name == "CPNCO-50 @ 40 km/h").expect("the 40 km/h case");
    let s = &case.scenario;
    // The ego's test speed, its box and its braking; the child; the two obstructing cars.
    assert!((s.number("_Ego_speed").unwrap() - 40.0 / 3.6).abs() < 1e-9);
    let ego = s.entity("Ego").unwrap();
    assert_eq!((ego.length, ego.width, ego.max_deceleration), (4.358, 1.815, Some(10.0)));
    assert_eq!(s.entity("VRU").unwrap().kind.name(), "child");
    assert_eq!(s.entities.iter().filter(|e| e.kind.name() == "car").count(), 3);
    assert!(s.road.ends_with("StraightRoad_NCAP_noRoadmarks.xodr") && s.road.is_file());
    // The child crosses on its trajectory, timed to the ego.
    let vru = &s.init["VRU"];
    let t = vru.trajectory.as_ref().expect("the child's trajectory");
    assert_eq!(t.vertices.len(), 2);
    let sync = s
        .story
        .iter()
        .find_map(|a| match a {
            crosswalk_openscenario::StoryAction::Synchronize { master, target, final_speed, .. } => Some((master, target, final_speed)),
            _ => None,
        })
        .expect("a synchronisation");
    assert_eq!(sync.0, "Ego");
    assert!(matches!(sync.1, Position::OnTrajectory { .. }));
    assert!(*sync.2 > 1.0 && *sync.2 < 2.0, "the child's speed {}", sync.2);
    assert!(s.notes.iter().any(|n| n.starts_with("EnvironmentAction")), "{:?}", s.notes);
}

/// A copy of the suite's CPNA file (and the catalogs and road beside it) with `edit` made.
fn broken(edit: impl Fn(&str) -> String) -> Option<(tempfile::TempDir, PathBuf)> {
    let dir = suite_dir()?;
    let tmp = support::bin::scratch();
    let root = tmp.path();
    // The suite's layout: OpenSCENARIO/NCAP/{AEB_VRU_2023,Catalogs} and OpenDRIVE/NCAP.
    let copy = |from: &Path, to: &Path| {
        std::fs::create_dir_all(to).unwrap();
        for e in std::fs::read_dir(from).unwrap() {
            let p = e.unwrap().path();
            if p.is_file() {
                std::fs::copy(&p, to.join(p.file_name().unwrap())).unwrap();
            }
        }
    };
    for sub in ["Vehicles", "Pedestrians", "Trajectories", "Maneuver", "Environments", "Routes"] {
        copy(&dir.join("OpenSCENARIO/NCAP/Catalogs").join(sub), &root.join("OpenSCENARIO/NCAP/Catalogs").join(sub));
    }
    copy(&dir.join("OpenDRIVE/NCAP"), &root.join("OpenDRIVE/NCAP"));
    let scenario_dir = root.join("OpenSCENARIO/NCAP/AEB_VRU_2023");
    std::fs::create_dir_all(&scenario_dir).unwrap();
    let text = std::fs::read_to_string(dir.join("OpenSCENARIO/NCAP/AEB_VRU_2023/NCAP_AEB_VRU_CPNA_2023.xosc")).unwrap();
    let edited = edit(&text);
    assert_ne!(edited, text, "the edit changed nothing");
    let path = scenario_dir.join("NCAP_AEB_VRU_CPNA_2023.xosc");
    std::fs::write(&path, edited).unwrap();
    Some((tmp, path))
}

#[test]
fn bad_input_is_named_by_file_and_line_and_nothing_panics() {
    if suite_dir().is_none() {
        return;
    }
    let line_of = |text: &str, needle: &str| text.lines().position(|l| l.contains(needle)).map(|i| i as u32 + 1).unwrap();
    // What is broken, the text replaced and its replacement, where the error must point
    // (a text on that line), and what it must say.
    let cases = [
        ("broken XML", "</Entities>", "</Entitie>", "</Entitie>", "not well-formed XML"),
        (
            "an undeclared parameter",
            "${$Ego_speed_kph/3.6}",
            "${$Ego_speed_kmh/3.6}",
            "$Ego_speed_kmh",
            "no parameter `Ego_speed_kmh` is declared",
        ),
        ("a division by zero", "${$Ego_speed_kph/3.6}", "${$Ego_speed_kph/(3.6-3.6)}", "(3.6-3.6)", "divides by zero"),
        (
            "a violated value constraint",
            "name=\"Ego_initTTC\" parameterType=\"double\" value=\"6\"",
            "name=\"Ego_initTTC\" parameterType=\"double\" value=\"2\"",
            "<ValueConstraint value=\"2.5\" rule=\"greaterThan\"",
            "violates its value constraints (greaterThan 2.5)",
        ),
        ("a missing catalog", "../Catalogs/Pedestrians", "../Catalogs/Walkers", "../Catalogs/Walkers", "Catalogs/Walkers"),
        ("a missing road file", "StraightRoad_NCAP_noRoadmarks.xodr", "NoSuchRoad.xodr", "NoSuchRoad.xodr", "NoSuchRoad.xodr is not there"),
        (
            "a lane the road does not have",
            "<LanePosition roadId=\"0\" laneId=\"-1\" s=\"$Ego_initS\">",
            "<LanePosition roadId=\"0\" laneId=\"-3\" s=\"$Ego_initS\">",
            "laneId=\"-3\"",
            "road 0 has no lane -3 at s = 50 (its lanes: -2, -1, 1, 2)",
        ),
    ];
    for (what, from, to, at, says) in cases {
        let Some((_tmp, path)) = broken(|t| t.replacen(from, to, 1)) else { return };
        let text = std::fs::read_to_string(&path).unwrap();
        let e = match std::panic::catch_unwind(|| suite::read_file(&path)) {
            Ok(Err(e)) => e,
            Ok(Ok(f)) => panic!("{what}: read ({} cases, refused {:?})", f.cases.len(), f.refused.map(|e| e.to_string())),
            Err(_) => panic!("{what}: the reader panicked"),
        };
        let shown = e.to_string();
        assert!(shown.starts_with(&format!("{}:{}:", path.display(), line_of(&text, at))), "{what}: {shown}");
        assert!(shown.contains(says), "{what}: {shown}");
        // The command says the same, as bad input.
        let o = support::bin::crosswalk().args(["ncap", "--suite", path.parent().unwrap().to_str().unwrap(), "--list"]).output().unwrap();
        assert_eq!(o.status.code(), Some(2), "{what}");
        assert!(String::from_utf8_lossy(&o.stderr).contains(says), "{what}: {}", String::from_utf8_lossy(&o.stderr));
    }
}

#[test]
fn the_command_lists_the_suite_and_a_missing_suite_is_named() {
    let o = support::bin::crosswalk().args(["ncap", "--suite", "/nonexistent/ncap", "--list"]).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("--suite /nonexistent/ncap: no such folder"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let Some(dir) = suite_dir() else { return };
    let o = support::bin::crosswalk().args(["ncap", "--suite", dir.to_str().unwrap(), "--list", "--json"]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rows: Vec<serde_json::Value> = String::from_utf8_lossy(&o.stdout).lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    let cpnco = rows.iter().find(|r| r["file"] == "Variations/NCAP_AEB_VRU_CPNCO-50_Variation_2023.xosc").expect("CPNCO's variation");
    assert_eq!(cpnco["declared"], 11);
    assert_eq!(cpnco["cases"].as_array().map(Vec::len), Some(11));
    assert!(rows.iter().any(|r| r["refused"].as_str().is_some_and(|w| w.contains("reversing"))));
}

mod needs_sumo {
    use super::*;
    use crosswalk_openscenario::odr::Network;
    use crosswalk_sim::opendrive;

    const ROAD: &str = r#"<OpenDRIVE><road id="0" junction="-1" length="300"><planView>
<geometry hdg="0" length="300" s="0" x="0" y="0"><line/></geometry></planView>
<lanes><laneSection s="0">
<left><lane id="1" type="driving"><width a="3.5" b="0" c="0" d="0" sOffset="0"/></lane></left>
<center><lane id="0" type="none"/></center>
<right><lane id="-1" type="driving"><width a="3.5" b="0" c="0" d="0" sOffset="0"/></lane><lane id="-2" type="driving"><width a="3.5" b="0" c="0" d="0" sOffset="0"/></lane></right>
</laneSection></lanes></road></OpenDRIVE>"#;

    /// The shape of the SUMO lane that OpenDRIVE lane `lane` of road `road` became (its
    /// `origId`; not the sidewalk netconvert guessed beside it), as points.
    fn lane_shape(net: &Path, road: &str, lane: i32) -> Vec<(f64, f64)> {
        let text = std::fs::read_to_string(net).unwrap();
        let doc = roxmltree::Document::parse(&text).unwrap();
        let orig = format!("{road}_{lane}");
        let found = doc
            .descendants()
            .filter(|n| n.has_tag_name("lane") && n.attribute("allow") != Some("pedestrian"))
            .find(|n| {
                n.children()
                    .any(|p| p.has_tag_name("param") && p.attribute("key") == Some("origId") && p.attribute("value") == Some(orig.as_str()))
            })
            .unwrap_or_else(|| panic!("no SUMO lane for {orig}"));
        found
            .attribute("shape")
            .unwrap()
            .split_whitespace()
            .map(|p| {
                let (x, y) = p.split_once(',').unwrap();
                (x.parse().unwrap(), y.parse().unwrap())
            })
            .collect()
    }

    #[test]
    #[ignore = "needs SUMO; scripts/test runs it"]
    fn an_opendrive_road_converts_once_and_its_lanes_lie_where_the_reader_places_them() {
        let tmp = support::bin::scratch();
        let xodr = tmp.path().join("road.xodr");
        std::fs::write(&xodr, ROAD).unwrap();
        let cache = tmp.path().join("cache");
        let first = opendrive::network(&xodr, &cache, "netconvert").unwrap_or_else(|e| panic!("{e}"));
        assert!(first.converted && first.net.is_file());
        let again = opendrive::network(&xodr, &cache, "netconvert").unwrap();
        assert_eq!(again, opendrive::Converted { net: first.net.clone(), converted: false }, "the second run reads the cache");
        // netconvert keeps OpenDRIVE's coordinates: each lane's centre where odr places it.
        let roads = Network::read(&xodr).unwrap();
        for lane in [-2, -1, 1] {
            let shape = lane_shape(&first.net, "0", lane);
            let (x0, y0) = shape[0];
            // A lane of positive id runs against s: its shape starts at the road's end.
            let at = roads.place("0", lane, x0.clamp(0.0, 300.0), 0.0).unwrap();
            assert!((at.y - y0).abs() < 0.05, "lane {lane}: SUMO's centre y {y0}, the reader's {}", at.y);
        }
        // Another road is another network; a broken one is netconvert's error, naming it.
        std::fs::write(&xodr, ROAD.replace("length=\"300\"", "length=\"320\"")).unwrap();
        let other = opendrive::network(&xodr, &cache, "netconvert").unwrap();
        assert!(other.converted && other.net != first.net);
        std::fs::write(&xodr, "<OpenDRIVE><road").unwrap();
        let e = opendrive::network(&xodr, &cache, "netconvert").unwrap_err().to_string();
        assert!(e.contains("road.xodr"), "{e}");
        assert_eq!(
            std::fs::read_dir(&cache).unwrap().filter(|e| e.as_ref().unwrap().path().to_string_lossy().contains("partial")).count(),
            0
        );
    }

    #[test]
    #[ignore = "needs SUMO; scripts/test runs it"]
    fn the_suite_s_roads_convert() {
        let Some(dir) = suite_dir() else { return };
        let tmp = support::bin::scratch();
        for road in ["StraightRoad_NCAP_noRoadmarks.xodr", "X-Intersection_NCAP_noRoadmarks.xodr"] {
            let xodr = dir.join("OpenDRIVE/NCAP").join(road);
            let c = opendrive::network(&xodr, tmp.path(), "netconvert").unwrap_or_else(|e| panic!("{road}: {e}"));
            let text = std::fs::read_to_string(&c.net).unwrap();
            assert!(text.contains("<edge id=\"-0\""), "{road}: no edge -0");
        }
    }

    /// The suite driven in SUMO by the constant driver and the expert: ncap.json's rows.
    fn driven(tmp: &Path, extra: &[&str]) -> (serde_json::Value, String) {
        let dir = suite_dir().unwrap();
        let out = tmp.join("ncap");
        let mut args =
            vec!["ncap", "--suite", dir.to_str().unwrap(), "--policy", "expert,constant", "-j", "2", "--out-dir", out.to_str().unwrap()];
        args.extend_from_slice(extra);
        let o = support::bin::crosswalk().env("XDG_CACHE_HOME", tmp.join("cache")).args(&args).output().unwrap();
        let (stdout, stderr) = support::bin::text(&o);
        assert!(o.status.success(), "{stderr}");
        assert_eq!(std::fs::read_to_string(out.join("ncap.md")).unwrap(), stdout, "ncap.md is what it printed");
        (serde_json::from_str(&std::fs::read_to_string(out.join("ncap.json")).unwrap()).unwrap(), stderr)
    }

    #[test]
    #[ignore = "needs SUMO; scripts/test runs it"]
    fn the_crossing_cases_drive_in_sumo_as_the_protocol_times_them() {
        if suite_dir().is_none() {
            return;
        }
        let tmp = support::bin::scratch();
        let (report, said) = driven(tmp.path(), &[]);
        assert!(said.contains("converted "), "{said}");
        let rows = report["cases"].as_array().unwrap();
        let of = |driver: &str| rows.iter().filter(|r| r["driver"] == driver).collect::<Vec<_>>();
        let (constant, expert) = (of("constant"), of("expert"));
        // The crossings on the straight road (CPNA-25, CPNA-75, CPFA-50, CPNCO-50) and the
        // cyclists crossing at the X-intersection (CBNA-50, CBNAO-50, CBFA-50) at 11 speeds
        // each, the VRUs along the lane (CPLA-25 and CBLA-25 at 7, CPLA-50 at 9, CBLA-50
        // at 8), and the ego turning across the junction's crossing (CPTA: farside with
        // the pedestrian walking the ego's way and the other way at 10, 15 and 20 km/h;
        // nearside at 10 km/h).
        let count = |test: &str| expert.iter().filter(|r| r["test"] == test).count();
        let families = [
            ("CPTAfs", 3),
            ("CPTAfo", 3),
            ("CPTAns", 1),
            ("CPTAno", 1),
            ("CBNA-50", 11),
            ("CBNAO-50", 11),
            ("CBFA-50", 11),
            ("CPNA-25", 11),
            ("CPNA-75", 11),
            ("CPFA-50", 11),
            ("CPNCO-50", 11),
            ("CPLA-25", 7),
            ("CPLA-50", 9),
            ("CBLA-25", 7),
            ("CBLA-50", 8),
        ];
        for (test, n) in families {
            assert_eq!(count(test), n, "{test}");
        }
        assert_eq!(constant.len(), expert.len());
        for r in &constant {
            // The blind driver hits the VRU where the case declares it: the timing and the
            // lane mapping are the protocol's.
            assert_eq!(r["outcome"], "collision", "{}", r["case"]);
            if let Some(want) = r["declared_offset"].as_f64() {
                let got = r["impact_offset"].as_f64().unwrap();
                assert!((got - want).abs() <= 0.15, "{}: met {got:.3} m from the centre line, declared {want:.3}", r["case"]);
            }
            assert_eq!(r["band"], "red", "{}", r["case"]);
        }
        // The expert avoids every case the bound calls avoidable, in the protocol's view (a
        // cyclist running into it at a standstill counts as avoided there), and on time.
        for r in &expert {
            if r["avoidable"] == true {
                assert!(r["band"] == "green" && r["too_slow"] == false, "{}: {}", r["case"], r["outcome"]);
            }
        }
        let declared = constant.iter().filter(|r| r["declared_offset"].is_number()).count();
        assert!(declared >= 75, "{declared} cases declare their impact point");
        let drivers = report["drivers"].as_array().unwrap();
        assert_eq!(drivers[1]["driver"], "constant");
        assert_eq!(drivers[1]["avoided"], 0);
        // The matrix: a panel per driver, a cell per case.
        let svg = std::fs::read_to_string(tmp.path().join("ncap/ncap.svg")).unwrap();
        roxmltree::Document::parse(&svg).unwrap();
        assert_eq!(svg.matches("<title>").count(), 2 * expert.len());
        assert!(svg.contains(">expert</text>") && svg.contains(">constant</text>"));
        // The second run reads the road from the cache; --case picks cases.
        let (again, said) = driven(tmp.path(), &["--case", "CPNCO-50 @ 40"]);
        assert!(said.contains("cached:") && !said.contains("converted "), "{said}");
        assert_eq!(again["cases"].as_array().unwrap().len(), 2);
    }

    #[test]
    #[ignore = "needs SUMO; scripts/test runs it"]
    fn an_openscenario_file_is_a_scenario_of_batch_and_run() {
        let Some(dir) = suite_dir() else { return };
        let tmp = support::bin::scratch();
        let variations = suite::folder(&dir).join("Variations");
        let file = variations.join("NCAP_AEB_VRU_CPNCO-50_Variation_2023.xosc");
        let file = file.to_str().unwrap();
        let run = |args: &[&str]| {
            let o = support::bin::crosswalk().env("XDG_CACHE_HOME", tmp.path().join("cache")).args(args).output().unwrap();
            let (out, err) = support::bin::text(&o);
            (o.status.code(), out, err)
        };
        // A variation is one condition per case, in a batch like any scenario's.
        let out = tmp.path().join("batch");
        let (code, _, err) = run(&[
            "batch",
            "--scenario",
            file,
            "--policy",
            "expert,constant",
            "--seeds",
            "1",
            "-j",
            "2",
            "--out-dir",
            out.to_str().unwrap(),
        ]);
        assert_eq!(code, Some(0), "{err}");
        let results: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("results.json")).unwrap()).unwrap();
        let conditions = results["conditions"].as_array().unwrap();
        assert_eq!(conditions.len(), 22);
        for c in conditions.iter().filter(|c| c["policy"] == "constant") {
            assert_eq!(c["success_rate"].as_f64(), Some(0.0), "{}", c["scenario"]);
        }
        assert!(conditions.iter().any(|c| c["scenario"] == "CPNCO-50 @ 40 km/h"));
        // `run` drives one case: a file of many says how to name one.
        let (code, _, err) = run(&["run", "--scenario", file, "--out-dir", tmp.path().to_str().unwrap()]);
        assert_eq!(code, Some(2));
        assert!(err.contains("11 cases; name one, as FILE.xosc#CASE"), "{err}");
        let one = format!("{file}#CPNCO-50 @ 40 km/h");
        let (code, said, err) = run(&["run", "--scenario", &one, "--policy", "expert", "--out-dir", tmp.path().to_str().unwrap()]);
        assert_eq!(code, Some(0), "{err}");
        assert!(said.contains("finished"), "{said}");
        let (code, _, err) = run(&["run", "--scenario", &format!("{file}#CPNCO-50 @ 41 km/h"), "--out-dir", tmp.path().to_str().unwrap()]);
        assert_eq!(code, Some(2));
        assert!(err.contains("has no case `CPNCO-50 @ 41 km/h`") && err.contains("CPNCO-50 @ 40 km/h"), "{err}");
        // One run drives one road; a refused file says why.
        let (code, _, err) =
            run(&["batch", "--scenario", &format!("single-crossing,{one}"), "--seeds", "1", "--out-dir", out.to_str().unwrap()]);
        assert_eq!(code, Some(2));
        assert!(err.contains("run them apart"), "{err}");
        let cpra = suite::folder(&dir).join("NCAP_AEB_VRU_CPRA_Cs_2023.xosc");
        let (code, _, err) = run(&["run", "--scenario", cpra.to_str().unwrap(), "--out-dir", tmp.path().to_str().unwrap()]);
        assert_eq!(code, Some(2));
        assert!(err.contains("reversing"), "{err}");
        // The turn across the junction drives in `run` too: the expert lets the pedestrian cross.
        let cpta = suite::folder(&dir).join("NCAP_AEB_VRU_CPTA_2023.xosc");
        let (code, said, err) = run(&["run", "--scenario", cpta.to_str().unwrap(), "--out-dir", tmp.path().to_str().unwrap()]);
        assert_eq!(code, Some(0), "{err}");
        assert!(said.contains("finished"), "{said}");
    }
}
