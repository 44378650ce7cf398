//! Run parameters with the defaults of the design, overridable from a TOML file: the
//! episode's own part here, and each capability's part where that capability is (the
//! ego's in base, `[sumo]` in sim, `[llm]` in llm, `[memory]` in memory).

use serde::{Deserialize, Serialize};
use std::path::Path;

pub use crosswalk_base::config::{line_col, EgoConfig};
pub use crosswalk_sim::config::{Backend, SimConfig, SumoConfig};

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Config {
    pub episode: EpisodeConfig,
    pub ego: EgoConfig,
    pub sumo: crosswalk_sim::config::SumoConfig,
    pub llm: crosswalk_llm::LlmConfig,
    pub memory: crosswalk_memory::MemoryConfig,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EpisodeConfig {
    /// Simulation step length, seconds.
    pub step_length: f64,
    /// A decision every this many steps; the action holds over that horizon.
    pub decision_every: u32,
    /// Simulated time after which the episode ends unsuccessfully, seconds.
    pub max_time: f64,
    /// The episode finishes when the ego's rear passes this x, metres.
    pub finish_x: f64,
    /// Pedestrians and vehicles within this distance of the ego appear in the prompt, metres.
    pub perception_range: f64,
    /// The driving instruction given to the policy.
    pub instruction: String,
    /// Keep the next request in flight while the current action executes (its answer is
    /// applied one decision later, so it is asked from the scene foreseen for then, and
    /// again where the scene came otherwise). Unset: on for model policies, off for rules.
    pub pipeline: Option<bool>,
    /// Stop the episode after this many decisions (reported as truncated).
    pub max_decisions: Option<u32>,
    /// The prompt layout (`prompts/NAME.toml`): `chat`, `chat-reasoning`, `completion`,
    /// `reference`. Unset: `completion` for the local base model gemma3-270m, `chat`
    /// otherwise.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub prompt_layout: Option<String>,
}

impl EpisodeConfig {
    /// How long each decision's action is held: `decision_every` steps, s.
    pub fn horizon(&self) -> f64 {
        self.decision_every as f64 * self.step_length
    }
}

impl Default for EpisodeConfig {
    fn default() -> Self {
        EpisodeConfig {
            step_length: 0.1,
            decision_every: 5,
            max_time: 60.0,
            finish_x: 190.0,
            perception_range: 60.0,
            instruction: "Drive east along the road past x = 190 m. Keep to the speed limit, \
                          keep moving when it is safe, and never hit a pedestrian."
                .into(),
            pipeline: None,
            max_decisions: None,
            prompt_layout: None,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("cannot read config {path}: {source}")]
    Read { path: String, source: std::io::Error },
    #[error("{path}:{line}:{column}: {message}")]
    Parse { path: String, line: usize, column: usize, message: String },
    #[error("{path}: {field}: {message}")]
    Invalid { path: String, field: String, message: String },
}

/// A config file the user gave.
impl crosswalk_base::error::Classify for ConfigError {
    fn kind(&self) -> crosswalk_base::error::Kind {
        crosswalk_base::error::Kind::BadInput
    }
}

impl Config {
    /// What the simulator takes from it.
    pub fn sim(&self) -> SimConfig {
        SimConfig {
            sumo: self.sumo.clone(),
            ego: self.ego.clone(),
            step_length: self.episode.step_length,
            ego_edge: None,
            route_files: vec![],
        }
    }

    pub fn load(path: &Path) -> Result<Config, ConfigError> {
        let p = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read { path: p.clone(), source })?;
        Config::parse(&text, &p)
    }

    pub fn parse(text: &str, path: &str) -> Result<Config, ConfigError> {
        let cfg: Config = toml::from_str(text).map_err(|e| {
            let (line, column) = e.span().map_or((1, 1), |s| line_col(text, s.start));
            ConfigError::Parse { path: path.into(), line, column, message: e.message().to_string() }
        })?;
        cfg.validate(path)?;
        Ok(cfg)
    }

    pub fn validate(&self, path: &str) -> Result<(), ConfigError> {
        let bad =
            |field: &str, message: &str| Err(ConfigError::Invalid { path: path.into(), field: field.into(), message: message.into() });
        let e = &self.episode;
        if !(e.step_length > 0.0 && e.step_length <= 1.0) {
            return bad("episode.step_length", "must be in (0, 1] seconds");
        }
        if e.decision_every == 0 {
            return bad("episode.decision_every", "must be at least 1 step");
        }
        if e.max_time.is_nan() || e.max_time <= 0.0 {
            return bad("episode.max_time", "must be positive");
        }
        let g = &self.ego;
        if !(g.length > 0.0 && g.width > 0.0) {
            return bad("ego.length/ego.width", "must be positive");
        }
        if g.a_max.is_nan() || g.a_max <= 0.0 {
            return bad("ego.a_max", "must be positive");
        }
        if !(g.k_theta > 0.0 && g.k_theta <= 1.0) {
            return bad("ego.k_theta", "must be in (0, 1]");
        }
        if g.speed_limit.is_nan() || g.speed_limit <= 0.0 || !(0.0..=g.speed_limit).contains(&g.start_speed) {
            return bad("ego.start_speed", "must be within [0, speed_limit]");
        }
        if let Err(m) = self.memory.validate() {
            return Err(ConfigError::Invalid { path: path.into(), field: "memory".into(), message: m.0 });
        }
        if !(self.sumo.io_timeout > 0.0 && self.sumo.connect_timeout > 0.0) {
            return bad("sumo.io_timeout/connect_timeout", "must be positive");
        }
        Ok(())
    }
}

/// Where a setting's value came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Source {
    /// crosswalk's own default.
    Default,
    /// The `--config` file.
    File,
    /// A command-line flag (`--llm`, `--sumo-port`, …).
    Flag,
}

impl Source {
    pub fn name(self) -> &'static str {
        match self {
            Source::Default => "default",
            Source::File => "file",
            Source::Flag => "flag",
        }
    }
}

/// One key of the effective configuration.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Setting {
    /// Dotted, as in the TOML file: `episode.step_length`.
    pub key: String,
    pub value: serde_json::Value,
    pub source: Source,
}

/// Every key of the configuration, by name, with its value in `effective` and where that
/// came from: a flag when it differs from `from_file` (what the file, or the defaults,
/// gave), the file when `file_text` sets it, the default otherwise. (A flag that gives the
/// value the file or the default already had reads as that source.)
pub fn settings(effective: &Config, from_file: &Config, file_text: Option<&str>) -> Vec<Setting> {
    let set_in_file: Vec<String> = file_text
        .and_then(|t| toml::from_str::<toml::Table>(t).ok())
        .map(|t| {
            let mut keys = vec![];
            toml_keys("", &t, &mut keys);
            keys
        })
        .unwrap_or_default();
    let (mut now, mut before, mut every) = (vec![], vec![], vec![]);
    leaves("", &serde_json::to_value(effective).unwrap_or_default(), &mut now);
    leaves("", &serde_json::to_value(from_file).unwrap_or_default(), &mut before);
    // Keys written only when set (`skip_serializing_if`) are listed unset too.
    let mut all_set = Config::default();
    all_set.episode.prompt_layout = Some(String::new());
    leaves("", &serde_json::to_value(&all_set).unwrap_or_default(), &mut every);
    for (k, v) in &now {
        if !every.iter().any(|(e, _)| e == k) {
            every.push((k.clone(), v.clone()));
        }
    }
    let value_in = |list: &[(String, serde_json::Value)], key: &str| {
        list.iter().find(|(k, _)| k == key).map_or(serde_json::Value::Null, |(_, v)| v.clone())
    };
    // Keys kept out of a session's recorded config are listed too.
    now.push(("sumo.backend".into(), serde_json::json!(effective.sumo.backend.name())));
    before.push(("sumo.backend".into(), serde_json::json!(from_file.sumo.headless_backend().name())));
    every.push(("sumo.backend".into(), serde_json::Value::Null));
    every.sort_by(|a, b| a.0.cmp(&b.0));
    every
        .into_iter()
        .map(|(key, _)| {
            let value = value_in(&now, &key);
            let source = if value_in(&before, &key) != value {
                Source::Flag
            } else if set_in_file.contains(&key) {
                Source::File
            } else {
                Source::Default
            };
            Setting { key, value, source }
        })
        .collect()
}

/// The leaves of a JSON object, by dotted key.
fn leaves(prefix: &str, v: &serde_json::Value, out: &mut Vec<(String, serde_json::Value)>) {
    match v {
        serde_json::Value::Object(m) => {
            for (k, v) in m {
                leaves(&dotted(prefix, k), v, out);
            }
        }
        leaf => out.push((prefix.to_string(), leaf.clone())),
    }
}

/// The keys a TOML table sets, dotted.
fn toml_keys(prefix: &str, t: &toml::Table, out: &mut Vec<String>) {
    for (k, v) in t {
        match v {
            toml::Value::Table(inner) => toml_keys(&dotted(prefix, k), inner, out),
            _ => out.push(dotted(prefix, k)),
        }
    }
}

fn dotted(prefix: &str, key: &str) -> String {
    if prefix.is_empty() {
        key.to_string()
    } else {
        format!("{prefix}.{key}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_parse_from_empty_file() {
        assert_eq!(Config::parse("", "x.toml").unwrap(), Config::default());
    }

    #[test]
    fn unknown_field_names_line() {
        let err = Config::parse("[episode]\nstep_length = 0.1\nstepz = 3\n", "c.toml").unwrap_err();
        let msg = err.to_string();
        assert!(msg.starts_with("c.toml:3:"), "{msg}");
        assert!(msg.contains("stepz"), "{msg}");
    }

    #[test]
    fn out_of_range_names_field() {
        let err = Config::parse("[ego]\nk_theta = 3.0\n", "c.toml").unwrap_err();
        assert!(err.to_string().contains("ego.k_theta"), "{err}");
    }

    #[test]
    fn settings_name_every_key_and_where_it_came_from() {
        let text = "[episode]\nmax_time = 30.0\n[llm]\nspec = \"ollama:qwen\"\n";
        let from_file = Config::parse(text, "x.toml").unwrap();
        let mut effective = from_file.clone();
        effective.llm.spec = "local".into();
        effective.sumo.port = 9999;
        let s = settings(&effective, &from_file, Some(text));
        let find = |k: &str| s.iter().find(|x| x.key == k).unwrap_or_else(|| panic!("no key {k}"));
        assert_eq!(find("episode.max_time").source, Source::File);
        assert_eq!(find("episode.max_time").value, serde_json::json!(30.0));
        assert_eq!(find("llm.spec").source, Source::Flag);
        assert_eq!(find("llm.spec").value, serde_json::json!("local"));
        assert_eq!(find("sumo.port").source, Source::Flag);
        assert_eq!(find("episode.step_length").source, Source::Default);
        // A key written only when set is listed unset; set by a flag, it says so.
        assert_eq!(
            (find("episode.prompt_layout").value.clone(), find("episode.prompt_layout").source),
            (serde_json::Value::Null, Source::Default)
        );
        effective.episode.prompt_layout = Some("chat".into());
        effective.episode.max_decisions = Some(4);
        let s2 = settings(&effective, &from_file, Some(text));
        let find2 = |k: &str| s2.iter().find(|x| x.key == k).unwrap_or_else(|| panic!("no key {k}")).clone();
        assert_eq!(
            (find2("episode.prompt_layout").value, find2("episode.prompt_layout").source),
            (serde_json::json!("chat"), Source::Flag)
        );
        assert_eq!((find2("episode.max_decisions").value, find2("episode.max_decisions").source), (serde_json::json!(4), Source::Flag));
        // Every leaf of the configuration is listed once.
        let mut keys: Vec<&str> = s.iter().map(|x| x.key.as_str()).collect();
        let n = keys.len();
        keys.dedup();
        assert_eq!(keys.len(), n);
        assert!(n > 30, "only {n} keys");
        assert!(s.iter().all(|x| !x.value.is_object()));
    }
}
