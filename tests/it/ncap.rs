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
        // The turns across a junction, reversing, and the motorcyclist's turn are refused,
        // with their reason; every other file reads whole.
        let turns = ["CPTA", "CPRA", "CMFtap"].iter().find(|t| name.contains(*t));
        match (&f.refused, turns) {
            (Some(e), Some(t)) => {
                let why = e.to_string();
                let want = match *t {
                    "CPTA" => "a turn across a junction",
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
            (None, Some(_)) => panic!("{name} reads, but a turn or reversing should be refused"),
        }
    }
    assert_eq!(refused.len(), 15, "{refused:?}");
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
