//! `ParameterValueDistribution` files: a scenario file and the values its parameters take,
//! expanded into concrete test cases. Deterministic sets (`DistributionSet`), ranges
//! (`DistributionRange`: lower to upper by the step, both ends included) and value sets
//! (`ValueSetDistribution`) combine as the product of their values; a stochastic
//! distribution is refused (a test case is run as written, not drawn).

use crate::expr::Value;
use crate::xml::{child, children, elements, Source, XoscError};
use std::collections::BTreeMap;
use std::path::PathBuf;

/// The most values one range may give (a step too small for its range is a mistake).
const MAX_VALUES: usize = 100_000;

/// One concrete case: a value for each varied parameter, in the file's order.
pub type Case = Vec<(String, Value)>;

/// A variation file, read.
#[derive(Debug, Clone, PartialEq)]
pub struct Distribution {
    /// The scenario it varies, as a path from the current folder.
    pub scenario: PathBuf,
    pub cases: Vec<Case>,
}

impl Distribution {
    /// The case's parameters as the scenario's overrides.
    pub fn overrides(case: &Case) -> BTreeMap<String, Value> {
        case.iter().cloned().collect()
    }
}

/// Whether an OpenSCENARIO file is a variation file (its root holds a
/// `ParameterValueDistribution`).
pub fn is_distribution(doc: &roxmltree::Document) -> bool {
    child(doc.root_element(), "ParameterValueDistribution").is_some()
}

/// Read a variation file's scenario and cases.
pub fn read(src: &Source) -> Result<Distribution, XoscError> {
    let doc = src.parse()?;
    let root = doc.root_element();
    let pvd = child(root, "ParameterValueDistribution").ok_or_else(|| src.error(root, "no ParameterValueDistribution"))?;
    let file = child(pvd, "ScenarioFile").ok_or_else(|| src.error(pvd, "no ScenarioFile"))?;
    let scenario = src.beside(file.attribute("filepath").ok_or_else(|| src.error(file, "no `filepath` attribute"))?);
    let mut axes: Vec<Vec<Case>> = Vec::new();
    for d in elements(pvd).filter(|e| e.tag_name().name() != "ScenarioFile") {
        match d.tag_name().name() {
            "Deterministic" => {
                for dist in elements(d) {
                    axes.push(match dist.tag_name().name() {
                        "DeterministicSingleParameterDistribution" => single(src, dist)?,
                        "DeterministicMultiParameterDistribution" => multi(src, dist)?,
                        other => return Err(src.unsupported(dist, format!("the deterministic distribution {other}"))),
                    });
                }
            }
            "Stochastic" => return Err(src.unsupported(d, "a stochastic distribution (a test case runs as written, not drawn)")),
            other => return Err(src.unsupported(d, format!("{other} in a ParameterValueDistribution"))),
        }
    }
    let mut cases: Vec<Case> = vec![Vec::new()];
    for axis in axes {
        cases = cases.iter().flat_map(|c| axis.iter().map(move |a| c.iter().chain(a).cloned().collect())).collect();
    }
    Ok(Distribution { scenario, cases })
}

/// The values one parameter takes.
fn single(src: &Source, d: roxmltree::Node) -> Result<Vec<Case>, XoscError> {
    let name = d.attribute("parameterName").ok_or_else(|| src.error(d, "no `parameterName` attribute"))?;
    let one = |v: Value| vec![(name.to_string(), v)];
    if let Some(set) = child(d, "DistributionSet") {
        let values: Vec<Case> = children(set, "Element")
            .map(|e| e.attribute("value").map(|v| one(Value::Text(v.to_string()))).ok_or_else(|| src.error(e, "no `value` attribute")))
            .collect::<Result<_, _>>()?;
        if values.is_empty() {
            return Err(src.error(set, format!("`{name}`: an empty DistributionSet")));
        }
        return Ok(values);
    }
    if let Some(range) = child(d, "DistributionRange") {
        let num = |n: roxmltree::Node, a: &str| -> Result<f64, XoscError> {
            n.attribute(a)
                .and_then(|v| v.trim().parse::<f64>().ok())
                .ok_or_else(|| src.error(n, format!("`{a}` is missing or not a number")))
        };
        let step = num(range, "stepWidth")?;
        let limits = child(range, "Range").ok_or_else(|| src.error(range, "no Range"))?;
        let (lo, hi) = (num(limits, "lowerLimit")?, num(limits, "upperLimit")?);
        if !(lo.is_finite() && hi.is_finite() && step.is_finite()) || step <= 0.0 || hi < lo {
            return Err(src.error(range, format!("`{name}`: a range from {lo} to {hi} by {step} holds no value")));
        }
        let count = ((hi - lo) / step + 1e-9).floor() + 1.0;
        if count > MAX_VALUES as f64 {
            return Err(
                src.error(range, format!("`{name}`: a range from {lo} to {hi} by {step} holds {count} values, more than {MAX_VALUES}"))
            );
        }
        let n = count as usize;
        return Ok((0..n).map(|i| one(Value::Number(round(lo + i as f64 * step)))).collect());
    }
    Err(match elements(d).next() {
        Some(other) => src.unsupported(other, format!("the single-parameter distribution {}", other.tag_name().name())),
        None => src.error(d, format!("`{name}`: no values")),
    })
}

/// Sets of values assigned together.
fn multi(src: &Source, d: roxmltree::Node) -> Result<Vec<Case>, XoscError> {
    let sets = child(d, "ValueSetDistribution").ok_or_else(|| match elements(d).next() {
        Some(other) => src.unsupported(other, format!("the multi-parameter distribution {}", other.tag_name().name())),
        None => src.error(d, "no ValueSetDistribution"),
    })?;
    let mut out = Vec::new();
    for set in children(sets, "ParameterValueSet") {
        let mut case = Vec::new();
        for a in children(set, "ParameterAssignment") {
            let name = a.attribute("parameterRef").ok_or_else(|| src.error(a, "no `parameterRef` attribute"))?;
            let value = a.attribute("value").ok_or_else(|| src.error(a, "no `value` attribute"))?;
            case.push((name.to_string(), Value::Text(value.to_string())));
        }
        out.push(case);
    }
    if out.is_empty() {
        return Err(src.error(sets, "no ParameterValueSet"));
    }
    Ok(out)
}

/// A range's value without the float steps' dust (10 + 3 × 0.1 is 10.3, not 10.299…).
fn round(x: f64) -> f64 {
    (x * 1e9).round() / 1e9
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dist(body: &str) -> Result<Distribution, XoscError> {
        let text = format!("<OpenSCENARIO><ParameterValueDistribution><ScenarioFile filepath=\"base.xosc\"/>{body}</ParameterValueDistribution></OpenSCENARIO>");
        read(&Source { path: "v/var.xosc".into(), text })
    }

    #[test]
    fn sets_ranges_and_value_sets_multiply_into_cases() {
        let d = dist(
            r#"<Deterministic>
<DeterministicSingleParameterDistribution parameterName="Ego_speed_kph"><DistributionRange stepWidth="5"><Range lowerLimit="10" upperLimit="60"/></DistributionRange></DeterministicSingleParameterDistribution>
<DeterministicSingleParameterDistribution parameterName="Overlap"><DistributionSet><Element value="25"/><Element value="75"/></DistributionSet></DeterministicSingleParameterDistribution>
<DeterministicMultiParameterDistribution><ValueSetDistribution>
  <ParameterValueSet><ParameterAssignment parameterRef="a" value="1"/><ParameterAssignment parameterRef="b" value="2"/></ParameterValueSet>
  <ParameterValueSet><ParameterAssignment parameterRef="a" value="3"/><ParameterAssignment parameterRef="b" value="4"/></ParameterValueSet>
</ValueSetDistribution></DeterministicMultiParameterDistribution>
</Deterministic>"#,
        )
        .unwrap();
        assert_eq!(d.scenario, PathBuf::from("v/base.xosc"));
        assert_eq!(d.cases.len(), 11 * 2 * 2);
        let first: Vec<String> = d.cases[0].iter().map(|(k, v)| format!("{k}={}", v.text())).collect();
        assert_eq!(first, ["Ego_speed_kph=10", "Overlap=25", "a=1", "b=2"]);
        let last: Vec<String> = d.cases.last().unwrap().iter().map(|(k, v)| format!("{k}={}", v.text())).collect();
        assert_eq!(last, ["Ego_speed_kph=60", "Overlap=75", "a=3", "b=4"]);
        let steps = dist(r#"<Deterministic><DeterministicSingleParameterDistribution parameterName="x"><DistributionRange stepWidth="0.1"><Range lowerLimit="1" upperLimit="1.3"/></DistributionRange></DeterministicSingleParameterDistribution></Deterministic>"#).unwrap();
        assert_eq!(steps.cases.iter().map(|c| c[0].1.text()).collect::<Vec<_>>(), ["1", "1.1", "1.2", "1.3"]);
    }

    #[test]
    fn a_stochastic_distribution_and_an_empty_range_are_refused_by_line() {
        let e = dist("\n<Stochastic numberOfTestRuns=\"3\"/>").unwrap_err();
        assert!(e.unsupported && e.line == 2 && e.element == "Stochastic", "{e}");
        let e = dist(r#"<Deterministic><DeterministicSingleParameterDistribution parameterName="x"><DistributionRange stepWidth="5"><Range lowerLimit="10" upperLimit="5"/></DistributionRange></DeterministicSingleParameterDistribution></Deterministic>"#).unwrap_err();
        assert!(e.to_string().contains("holds no value"), "{e}");
        let range = |lo: &str, hi: &str, step: &str| {
            dist(&format!(
                r#"<Deterministic><DeterministicSingleParameterDistribution parameterName="x"><DistributionRange stepWidth="{step}"><Range lowerLimit="{lo}" upperLimit="{hi}"/></DistributionRange></DeterministicSingleParameterDistribution></Deterministic>"#
            ))
        };
        assert!(range("0", "inf", "1").unwrap_err().to_string().contains("holds no value"));
        assert!(range("0", "10", "1e-12").unwrap_err().to_string().contains("more than 100000"));
    }
}
