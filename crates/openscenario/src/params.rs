//! Parameter declarations and their values: each declared in order (a value may be an
//! expression over those before it), overridden where a variation or a catalog reference
//! assigns it, and held to its value constraints.

use crate::expr::{self, Value};
use crate::xml::{child, children, Source, XoscError};
use std::collections::BTreeMap;

/// Parameters by name, as one scope resolves them (a catalog entry's scope sees its own
/// declarations only, with what the reference assigns).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Params {
    values: BTreeMap<String, Value>,
    /// Names in declaration order.
    order: Vec<String>,
}

impl Params {
    pub fn get(&self, name: &str) -> Option<Value> {
        self.values.get(name).cloned()
    }

    /// The declared names, in the file's order.
    pub fn names(&self) -> &[String] {
        &self.order
    }

    fn set(&mut self, name: &str, v: Value) {
        if self.values.insert(name.to_string(), v).is_none() {
            self.order.push(name.to_string());
        }
    }

    /// The value of attribute `attr` of `node`: `${…}`, `$name` or literal text.
    pub fn attr(&self, src: &Source, node: roxmltree::Node, attr: &str) -> Result<Option<Value>, XoscError> {
        let Some(text) = node.attribute(attr) else { return Ok(None) };
        expr::attribute(text, &|n| self.get(n)).map(Some).map_err(|e| src.error(node, format!("{attr}=\"{text}\": {e}")))
    }

    /// Attribute `attr` of `node` as a number; missing or not a number is an error.
    pub fn number(&self, src: &Source, node: roxmltree::Node, attr: &str) -> Result<f64, XoscError> {
        let v = self.attr(src, node, attr)?.ok_or_else(|| src.error(node, format!("no `{attr}` attribute")))?;
        v.number().ok_or_else(|| src.error(node, format!("{attr}=\"{}\" is not a number", v.text())))
    }

    /// Attribute `attr` of `node` as a number, if there.
    pub fn number_or(&self, src: &Source, node: roxmltree::Node, attr: &str, default: f64) -> Result<f64, XoscError> {
        match node.attribute(attr) {
            None => Ok(default),
            Some(_) => self.number(src, node, attr),
        }
    }

    /// Attribute `attr` of `node` as text; missing is an error.
    pub fn text(&self, src: &Source, node: roxmltree::Node, attr: &str) -> Result<String, XoscError> {
        Ok(self.attr(src, node, attr)?.ok_or_else(|| src.error(node, format!("no `{attr}` attribute")))?.text())
    }
}

/// The rule of one value constraint.
fn holds(rule: &str, value: f64, bound: f64) -> Option<bool> {
    Some(match rule {
        "equalTo" => (value - bound).abs() < 1e-9,
        "notEqualTo" => (value - bound).abs() >= 1e-9,
        "greaterThan" => value > bound,
        "lessThan" => value < bound,
        "greaterOrEqual" => value >= bound,
        "lessOrEqual" => value <= bound,
        _ => return None,
    })
}

/// Resolve a `ParameterDeclarations` element (absent: none) in the order declared, with
/// `overrides` (by name, already evaluated) in place of the declared values. An override
/// of a name not declared here is an error (a variation that names no parameter of its
/// scenario). Constraints: the value must satisfy every constraint of at least one group.
pub fn declare(src: &Source, decls: Option<roxmltree::Node>, overrides: &BTreeMap<String, Value>) -> Result<Params, XoscError> {
    let mut p = Params::default();
    let Some(decls) = decls else {
        return match overrides.keys().next() {
            Some(name) => Err(XoscError {
                file: src.path.clone(),
                line: 1,
                element: "ParameterDeclarations".into(),
                message: format!("no parameter `{name}` is declared to set"),
                unsupported: false,
            }),
            None => Ok(p),
        };
    };
    for d in children(decls, "ParameterDeclaration") {
        let name = d.attribute("name").ok_or_else(|| src.error(d, "no `name` attribute"))?;
        let kind = d.attribute("parameterType").unwrap_or("string");
        let v = match overrides.get(name) {
            // A variation may set a value as an expression too, over the parameters before it.
            Some(Value::Text(t)) => expr::attribute(t, &|n| p.get(n)).map_err(|e| src.error(d, format!("`{name}` set to \"{t}\": {e}")))?,
            Some(v) => v.clone(),
            None => p.attr(src, d, "value")?.ok_or_else(|| src.error(d, format!("parameter `{name}` has no value")))?,
        };
        let v = typed(src, d, name, kind, v)?;
        check_constraints(src, d, name, &v, &p)?;
        if p.get(name).is_some() {
            return Err(src.error(d, format!("parameter `{name}` is declared twice")));
        }
        p.set(name, v);
    }
    if let Some(name) = overrides.keys().find(|n| p.get(n).is_none()) {
        return Err(src.error(decls, format!("no parameter `{name}` is declared to set")));
    }
    Ok(p)
}

/// A value as its declared type holds it.
fn typed(src: &Source, d: roxmltree::Node, name: &str, kind: &str, v: Value) -> Result<Value, XoscError> {
    let bad = |what: &str| src.error(d, format!("parameter `{name}` ({kind}) = `{}`: {what}", v.text()));
    Ok(match kind {
        "double" => Value::Number(v.number().ok_or_else(|| bad("not a number"))?),
        "int" | "unsignedInt" | "unsignedShort" => {
            let x = v.number().ok_or_else(|| bad("not a number"))?;
            if x.fract() != 0.0 {
                return Err(bad("not a whole number"));
            }
            let (lo, hi) = match kind {
                "int" => (i32::MIN as f64, i32::MAX as f64),
                "unsignedInt" => (0.0, u32::MAX as f64),
                _ => (0.0, u16::MAX as f64),
            };
            if !(lo..=hi).contains(&x) {
                return Err(bad(&format!("outside {lo} to {hi}")));
            }
            Value::Number(x)
        }
        "boolean" => match &v {
            Value::Bool(_) => v,
            Value::Text(t) if t == "true" || t == "false" => Value::Bool(t == "true"),
            _ => return Err(bad("not true or false")),
        },
        _ => Value::Text(v.text()),
    })
}

fn check_constraints(src: &Source, d: roxmltree::Node, name: &str, v: &Value, scope: &Params) -> Result<(), XoscError> {
    let groups: Vec<roxmltree::Node> = children(d, "ConstraintGroup").collect();
    if groups.is_empty() {
        return Ok(());
    }
    let (mut said, mut first_failed) = (Vec::new(), None);
    for g in &groups {
        let mut all = true;
        let mut words = Vec::new();
        for c in children(*g, "ValueConstraint") {
            let rule = c.attribute("rule").unwrap_or("");
            let written = c.attribute("value").unwrap_or("");
            // A bound may be a parameter or an expression too.
            let bound = expr::attribute(written, &|n| scope.get(n)).map_err(|e| src.error(c, format!("value=\"{written}\": {e}")))?;
            words.push(format!("{rule} {}", bound.text()));
            let ok = match (v.number(), bound.number()) {
                (Some(x), Some(b)) => holds(rule, x, b).ok_or_else(|| src.error(c, format!("no constraint rule `{rule}`")))?,
                (x, _) => match rule {
                    "equalTo" => v.text() == bound.text(),
                    "notEqualTo" => v.text() != bound.text(),
                    _ => {
                        let which = if x.is_none() { format!("the value `{}`", v.text()) } else { format!("the bound `{}`", bound.text()) };
                        return Err(src.error(c, format!("`{rule}` needs numbers, and {which} is not one")));
                    }
                },
            };
            if !ok && first_failed.is_none() {
                first_failed = Some(c);
            }
            all &= ok;
        }
        if all {
            return Ok(());
        }
        said.push(words.join(" and "));
    }
    // The line of the first constraint the value fails.
    let line = first_failed.or(groups.first().copied()).map(|c| src.line(c)).unwrap_or(0);
    Err(XoscError {
        line,
        ..src.error(d, format!("parameter `{name}` = {} violates its value constraints ({})", v.text(), said.join("; or ")))
    })
}

/// A catalog reference's parameter assignments, evaluated in the referencing scope.
pub fn assignments(src: &Source, reference: roxmltree::Node, scope: &Params) -> Result<BTreeMap<String, Value>, XoscError> {
    let mut out = BTreeMap::new();
    if let Some(list) = child(reference, "ParameterAssignments") {
        for a in children(list, "ParameterAssignment") {
            let name = a.attribute("parameterRef").ok_or_else(|| src.error(a, "no `parameterRef` attribute"))?;
            let v = scope.attr(src, a, "value")?.ok_or_else(|| src.error(a, "no `value` attribute"))?;
            out.insert(name.to_string(), v);
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn src(text: &str) -> Source {
        Source { path: "t.xosc".into(), text: text.into() }
    }

    fn params(text: &str, overrides: &[(&str, &str)]) -> Result<Params, XoscError> {
        let s = src(text);
        let doc = s.parse()?;
        let o = overrides.iter().map(|(k, v)| (k.to_string(), Value::Text(v.to_string()))).collect();
        declare(&s, crate::xml::find(doc.root(), "ParameterDeclarations"), &o)
    }

    const DECLS: &str = r#"<OpenSCENARIO><ParameterDeclarations>
<ParameterDeclaration name="Ego_speed_kph" parameterType="double" value="30"/>
<ParameterDeclaration name="Ego_initTTC" parameterType="double" value="6">
  <ConstraintGroup><ValueConstraint value="2.5" rule="greaterThan"/></ConstraintGroup>
</ParameterDeclaration>
<ParameterDeclaration name="Side" parameterType="int" value="1">
  <ConstraintGroup><ValueConstraint value="-1" rule="equalTo"/></ConstraintGroup>
  <ConstraintGroup><ValueConstraint value="1" rule="equalTo"/></ConstraintGroup>
</ParameterDeclaration>
<ParameterDeclaration name="_Ego_speed" parameterType="double" value="${$Ego_speed_kph/3.6}"/>
</ParameterDeclarations></OpenSCENARIO>"#;

    #[test]
    fn declarations_resolve_in_order_with_overrides_and_constraints() {
        let p = params(DECLS, &[]).unwrap();
        assert!((p.get("_Ego_speed").unwrap().number().unwrap() - 30.0 / 3.6).abs() < 1e-12);
        assert_eq!(p.names(), ["Ego_speed_kph", "Ego_initTTC", "Side", "_Ego_speed"]);
        let p = params(DECLS, &[("Ego_speed_kph", "50"), ("Side", "-1")]).unwrap();
        assert!((p.get("_Ego_speed").unwrap().number().unwrap() - 50.0 / 3.6).abs() < 1e-12);
        assert_eq!(p.get("Side"), Some(Value::Number(-1.0)));
    }

    #[test]
    fn a_violated_constraint_an_unknown_override_and_a_bad_type_are_named_with_their_line() {
        let e = params(DECLS, &[("Ego_initTTC", "2")]).unwrap_err();
        assert_eq!(e.line, 4, "{e}"); // the ValueConstraint it fails
        assert!(e.to_string().contains("`Ego_initTTC` = 2 violates its value constraints (greaterThan 2.5)"), "{e}");
        let e = params(DECLS, &[("Side", "0")]).unwrap_err();
        assert!(e.to_string().contains("(equalTo -1; or equalTo 1)"), "{e}");
        let e = params(DECLS, &[("Nowhere", "1")]).unwrap_err();
        assert!(e.to_string().contains("no parameter `Nowhere` is declared to set"), "{e}");
        let e = params(DECLS, &[("Side", "0.5")]).unwrap_err();
        assert!(e.to_string().contains("not a whole number"), "{e}");
        let e = params(r#"<a><ParameterDeclarations><ParameterDeclaration name="x" parameterType="double" value="${$y+1}"/></ParameterDeclarations></a>"#, &[]).unwrap_err();
        assert!(
            e.to_string().starts_with("t.xosc:1: <ParameterDeclaration>: value=\"${$y+1}\": `${$y+1}`: no parameter `y` is declared"),
            "{e}"
        );
    }

    #[test]
    fn a_bound_may_be_a_parameter_and_names_and_ranges_are_checked() {
        let decls = |body: &str| format!("<a><ParameterDeclarations>{body}</ParameterDeclarations></a>");
        let bound = r#"<ParameterDeclaration name="Min" parameterType="double" value="3"/>
<ParameterDeclaration name="x" parameterType="double" value="6"><ConstraintGroup><ValueConstraint value="$Min" rule="greaterThan"/></ConstraintGroup></ParameterDeclaration>"#;
        assert!(params(&decls(bound), &[]).is_ok());
        let e = params(&decls(bound), &[("x", "2")]).unwrap_err();
        assert!(e.to_string().contains("(greaterThan 3)"), "{e}");
        let twice = r#"<ParameterDeclaration name="x" parameterType="double" value="1"/><ParameterDeclaration name="x" parameterType="double" value="2"/>"#;
        assert!(params(&decls(twice), &[]).unwrap_err().to_string().contains("declared twice"));
        let short = r#"<ParameterDeclaration name="n" parameterType="unsignedShort" value="70000"/>"#;
        assert!(params(&decls(short), &[]).unwrap_err().to_string().contains("outside 0 to 65535"));
        let int = r#"<ParameterDeclaration name="n" parameterType="int" value="3e9"/>"#;
        assert!(params(&decls(int), &[]).unwrap_err().to_string().contains("outside"));
    }
}
