//! The raw form of a scenario file: what the TOML says, with spans for the error
//! messages; and the checker that turns a value into a checked one or an error naming the
//! file, line, column and field.

use super::{Dist, ScenarioError};
use crosswalk_base::config::line_col;
use serde::Deserialize;
use toml::Spanned;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawScenario {
    pub(super) name: Spanned<String>,
    #[serde(default)]
    pub(super) description: String,
    pub(super) ego: Option<RawEgo>,
    pub(super) crossing: Option<RawCrossing>,
    #[serde(default)]
    pub(super) pedestrian: Vec<RawPedestrian>,
    #[serde(default)]
    pub(super) traffic: Vec<RawVehicle>,
    #[serde(default)]
    pub(super) parked: Vec<RawParked>,
    pub(super) budget: Option<RawBudget>,
    pub(super) network: Option<RawNetwork>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawNetwork {
    pub(super) file: Spanned<String>,
    pub(super) route: Spanned<Vec<String>>,
    pub(super) vehicles: Option<Spanned<String>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawBudget {
    pub(super) speed: Option<Spanned<f64>>,
    pub(super) margin: Option<Spanned<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawParked {
    pub(super) side: Option<Spanned<String>>,
    pub(super) x_offset: Spanned<toml::Value>,
    pub(super) length: Option<Spanned<f64>>,
    pub(super) width: Option<Spanned<f64>>,
    pub(super) lane: Option<Spanned<toml::Value>>,
    pub(super) pedestrian: Option<Spanned<i64>>,
    pub(super) chance: Option<Spanned<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawEgo {
    pub(super) start_speed: Option<Spanned<toml::Value>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawCrossing {
    pub(super) x: Option<Spanned<toml::Value>>,
    pub(super) id: Option<Spanned<String>>,
    pub(super) sidewalk: Option<Spanned<String>>,
    pub(super) at: Option<Spanned<f64>>,
    pub(super) trigger: Option<Spanned<toml::Value>>,
    pub(super) impact_offset: Option<Spanned<toml::Value>>,
    pub(super) impact_delay: Option<Spanned<toml::Value>>,
    pub(super) impact_lane: Option<Spanned<i64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawPedestrian {
    pub(super) side: Option<Spanned<String>>,
    pub(super) x_offset: Option<Spanned<toml::Value>>,
    pub(super) trigger_offset: Option<Spanned<toml::Value>>,
    pub(super) speed: Option<Spanned<toml::Value>>,
    pub(super) radius: Option<Spanned<f64>>,
    pub(super) impact_pass: Option<Spanned<String>>,
    pub(super) start_at: Option<Spanned<String>>,
    pub(super) crosses: Option<bool>,
    pub(super) script: Spanned<Vec<RawSegment>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawSegment {
    pub(super) walk: Option<Spanned<toml::Value>>,
    pub(super) wait: Option<Spanned<toml::Value>>,
    pub(super) speed: Option<Spanned<toml::Value>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawVehicle {
    pub(super) lane: Spanned<i64>,
    pub(super) depart_pos: Spanned<toml::Value>,
    pub(super) speed: Spanned<toml::Value>,
}

pub(super) struct Checker<'a> {
    pub(super) text: &'a str,
    pub(super) path: &'a str,
}

impl Checker<'_> {
    pub(super) fn err(&self, span: std::ops::Range<usize>, field: &str, message: impl Into<String>) -> ScenarioError {
        let (line, column) = line_col(self.text, span.start);
        ScenarioError::Invalid { path: self.path.into(), line, column, field: field.into(), message: message.into() }
    }

    /// A distribution whose every value lies in [lo, hi].
    pub(super) fn dist(&self, v: &Spanned<toml::Value>, field: &str, lo: f64, hi: f64) -> Result<Dist, ScenarioError> {
        let d = Dist::from_toml(v.get_ref()).map_err(|m| self.err(v.span(), field, m.0))?;
        let (a, b) = d.bounds();
        if a < lo || b > hi {
            let range = |x: f64| if x.is_infinite() { "∞".to_string() } else { format!("{x}") };
            return Err(self.err(
                v.span(),
                field,
                format!("values from {} to {} fall outside the allowed range [{lo}, {hi}]", range(a), range(b)),
            ));
        }
        Ok(d)
    }

    /// One of a fixed set of words (the default when absent).
    pub(super) fn word<T: Copy>(
        &self,
        v: &Option<Spanned<String>>,
        field: &str,
        choices: &[(&str, T)],
        default: T,
    ) -> Result<T, ScenarioError> {
        let Some(v) = v else { return Ok(default) };
        choices.iter().find(|(w, _)| w == v.get_ref()).map(|(_, t)| *t).ok_or_else(|| {
            let names: Vec<&str> = choices.iter().map(|(w, _)| *w).collect();
            self.err(v.span(), field, format!("`{}` is not one of {}", v.get_ref(), names.join(", ")))
        })
    }

    pub(super) fn opt_dist(
        &self,
        v: &Option<Spanned<toml::Value>>,
        field: &str,
        lo: f64,
        hi: f64,
        default: Dist,
    ) -> Result<Dist, ScenarioError> {
        v.as_ref().map_or(Ok(default), |v| self.dist(v, field, lo, hi))
    }
}
