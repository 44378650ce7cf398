//! A suite of test cases on disk: every scenario and variation file of a folder (the Euro
//! NCAP suite's `AEB_VRU_2023`, or a folder of a user's own), each variation expanded into
//! its concrete cases and each case read; a file this reader refuses says why.

use crate::distribution::{self, Case, Distribution};
use crate::expr::Value;
use crate::scenario::{self, Scenario};
use crate::xml::{Source, XoscError};
use std::path::{Path, PathBuf};

/// One concrete test case, read.
#[derive(Debug, Clone)]
pub struct TestCase {
    /// `CPNA-25 @ 40 km/h`: the test's id, the ego's test speed, and any other parameter
    /// its file varies.
    pub name: String,
    /// The values its variation gives.
    pub params: Case,
    pub scenario: Scenario,
}

/// One file of the suite, read.
#[derive(Debug, Clone)]
pub struct SuiteFile {
    pub path: PathBuf,
    /// A variation file (cases from its distribution) or a scenario (one case, as written).
    pub variation: bool,
    /// The cases it declares: a variation's distribution counts them, a scenario is one.
    pub declared: usize,
    pub cases: Vec<TestCase>,
    /// Why it is not run: an element this reader does not support, or a file it names
    /// that is not there.
    pub refused: Option<XoscError>,
}

/// The folder of the suite's files: `dir` itself, or the Euro NCAP repository's
/// `OpenSCENARIO/NCAP/AEB_VRU_2023` under it.
pub fn folder(dir: &Path) -> PathBuf {
    let ncap = dir.join("OpenSCENARIO/NCAP/AEB_VRU_2023");
    if ncap.is_dir() {
        ncap
    } else {
        dir.to_path_buf()
    }
}

/// Every `.xosc` file of the suite's folder and its `Variations/`, sorted: scenarios first.
pub fn files(dir: &Path) -> std::io::Result<Vec<PathBuf>> {
    let root = folder(dir);
    let mut out = Vec::new();
    for d in [root.clone(), root.join("Variations")] {
        if !d.is_dir() {
            continue;
        }
        let mut here: Vec<PathBuf> = std::fs::read_dir(&d)?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "xosc"))
            .collect();
        here.sort();
        out.extend(here);
    }
    if out.is_empty() {
        return Err(std::io::Error::new(
            std::io::ErrorKind::NotFound,
            format!("no .xosc files in {} (give the Euro NCAP repository's folder, or a folder of OpenSCENARIO files)", root.display()),
        ));
    }
    Ok(out)
}

/// Read one file: a scenario as one case, a variation as its cases. A broken file is an
/// error; one this reader does not support is read as refused, with why.
pub fn read_file(path: &Path) -> Result<SuiteFile, XoscError> {
    let src = Source::read(path, None)?;
    let doc = src.parse()?;
    if distribution::is_distribution(&doc) {
        let Distribution { scenario, cases } = distribution::read(&src)?;
        let declared = cases.len();
        let mut out = SuiteFile { path: path.to_path_buf(), variation: true, declared, cases: Vec::new(), refused: None };
        let varied = varied(&cases);
        if !scenario.is_file() {
            let file = doc.descendants().find(|n| n.has_tag_name("ScenarioFile")).unwrap_or(doc.root_element());
            out.refused = Some(src.unsupported(file, format!("its scenario {} is not in the suite", scenario.display())));
            return Ok(out);
        }
        let base = Source::read(&scenario, None)?;
        for case in cases {
            match scenario::read_source(&base, &Distribution::overrides(&case)) {
                Ok(s) => out.cases.push(TestCase { name: case_name(&s, &case, &varied), params: case, scenario: s }),
                Err(e) if e.unsupported => {
                    out.refused = Some(e);
                    out.cases.clear();
                    break;
                }
                Err(e) => return Err(e),
            }
        }
        return Ok(out);
    }
    let mut out = SuiteFile { path: path.to_path_buf(), variation: false, declared: 1, cases: Vec::new(), refused: None };
    match scenario::read_source(&src, &Default::default()) {
        Ok(s) => out.cases.push(TestCase { name: case_name(&s, &[], &[]), params: Vec::new(), scenario: s }),
        Err(e) if e.unsupported => out.refused = Some(e),
        Err(e) => return Err(e),
    }
    Ok(out)
}

/// The parameters that take more than one value over the cases, but for the id, the
/// speed (which every name shows), and those the speed sets (a value set pairing each
/// speed with its own trajectory, as CPTA's does).
fn varied(cases: &[Case]) -> Vec<String> {
    let mut out = Vec::new();
    let speed = |c: &Case| c.iter().find(|(k, _)| k == "Ego_speed_kph").map(|(_, v)| v.text());
    if let Some(first) = cases.first() {
        for (i, (name, v)) in first.iter().enumerate() {
            if name == "Scenario_ID" || name == "Ego_speed_kph" || cases.iter().all(|c| c.get(i).map(|x| &x.1) == Some(v)) {
                continue;
            }
            let by_speed = speed(first).is_some()
                && cases.iter().all(|c| {
                    cases.iter().filter(|d| speed(d) == speed(c)).all(|d| d.get(i).map(|x| x.1.text()) == c.get(i).map(|x| x.1.text()))
                });
            if !by_speed {
                out.push(name.clone());
            }
        }
    }
    out
}

/// `CPNA-25 @ 40 km/h`, with `name=value` for each other varied parameter.
fn case_name(s: &Scenario, case: &[(String, Value)], varied: &[String]) -> String {
    let id = s
        .params
        .get("Scenario_ID")
        .map(|v| v.text())
        .unwrap_or_else(|| s.file.file_stem().map_or("case".into(), |f| f.to_string_lossy().to_string()));
    let mut name = match s.number("Ego_speed_kph") {
        Some(v) => format!("{id} @ {} km/h", Value::Number(v).text()),
        None => id,
    };
    for (k, v) in case.iter().filter(|(k, _)| varied.contains(k)) {
        name.push_str(&format!(", {k} = {}", v.text()));
    }
    name
}
