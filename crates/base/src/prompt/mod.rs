//! The prompt: templates from `prompts/` (editable without rebuilding) rendered from an
//! observation, assembled by a layout. A layout (`prompts/NAME.toml`) names its templates
//! and says how the parts go together:
//!
//! - `inline` (the `reference` layout): a system message, and one user message holding the
//!   few-shot examples, the scene and the instruction (`system.j2`, `scene.j2`,
//!   `fewshot.j2`, `instruction.j2`).
//! - `chat`: the system message, each example as a user turn (its scene) and an assistant
//!   turn (its answer), in the layout's `example_order`, then the scene as the last user
//!   turn.
//! - `completion`: one text for base models without a chat template.
//!
//! Static text comes first and the scene last, so a server's prompt cache can reuse what
//! repeats between consecutive decisions. The answer form (`word`, `action` or
//! `reasoning+action`) travels with the prompt to the answer constraint.

mod scene;

use crate::action::Action;
use crate::error::BadInput;
use crate::observe::{Features, Lead, Observation, Phase};
use minijinja::{Environment, UndefinedBehavior};
use scene::*;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The layout the program uses unless told otherwise: `completion` for the local base
/// model gemma3-270m (no chat template of its own), `chat` for every other model.
pub fn default_layout(llm_spec: &str) -> &'static str {
    if llm_spec.trim() == "local:gemma3-270m" {
        "completion"
    } else {
        "chat"
    }
}

#[derive(Debug, thiserror::Error)]
pub enum PromptError {
    #[error("cannot read prompt template {path}: {source}")]
    Read { path: String, source: std::io::Error },
    #[error("prompt template {path}: {message}")]
    Template { path: String, message: String },
    #[error("prompt layout {path}: {message}")]
    Layout { path: String, message: String },
}

/// Templates and layouts are files the user may edit.
impl crate::error::Classify for PromptError {
    fn kind(&self) -> crate::error::Kind {
        crate::error::Kind::BadInput
    }
}

/// What the model answers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum AnswerForm {
    /// `{"action": "..."}`
    #[serde(rename = "action")]
    Action,
    /// The action's name alone, e.g. `decelerate` (SmolLM2-135M copies its examples'
    /// actions most faithfully this way; a grammar on llama.cpp, nothing elsewhere).
    #[serde(rename = "word")]
    Word,
    /// `{"reasoning": "...", "action": "..."}`
    #[default]
    #[serde(rename = "reasoning+action")]
    ReasoningAction,
}

impl AnswerForm {
    fn is_default(&self) -> bool {
        *self == AnswerForm::default()
    }
}

/// Where the nearest example goes among the examples.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ExampleOrder {
    #[default]
    NearestFirst,
    /// The nearest last, next to the query (small models copy the latest example most).
    NearestLast,
}

/// The speed a retrieved example is shown at.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ExampleSpeed {
    /// As stored, with its own action.
    #[default]
    Own,
    /// At the ego's speed now, answered with what the example's label says there (its speed
    /// bound carried over to this scene, as `knn` reads it: `memory::vote::label_at_query`).
    Query,
}

/// How the parts of a prompt are put together.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Form {
    Inline,
    Chat,
    Completion,
}

/// What a scene template is rendered from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SceneInput {
    /// The whole observation (ego, pedestrians, vehicles, parked cars); an example shows
    /// the scene text stored with its entry.
    #[default]
    Observation,
    /// The compact scene: one short line per object a driver acts on (each pedestrian
    /// ahead, rows of parked cars, the vehicle ahead in the lane) and the speed. An example
    /// is written the same way from its entry's key, so an example and the query read alike.
    Features,
}

/// An example shown when nothing is retrieved (no pedestrian crossing ahead, or no memory).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DefaultExample {
    /// The ego's speed, m/s (the scene has no pedestrian).
    pub speed: f64,
    pub action: Action,
    #[serde(default)]
    pub reasoning: String,
}

/// A layout file, `prompts/NAME.toml`. Template paths are relative to `prompts/`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Layout {
    #[serde(default)]
    pub description: String,
    pub form: Form,
    pub answer: AnswerForm,
    /// Longest reasoning the constraint allows (reasoning+action), characters; default: the
    /// `[llm.params]` value.
    #[serde(default)]
    pub reasoning_max_chars: Option<u32>,
    #[serde(default)]
    pub scene_input: SceneInput,
    /// `chat`/`completion`: the order of the retrieved examples.
    #[serde(default)]
    pub example_order: ExampleOrder,
    /// `chat`/`completion`: the speed the retrieved examples are shown at (`ExampleSpeed`).
    #[serde(default)]
    pub example_speed: ExampleSpeed,
    pub system: String,
    pub scene: String,
    /// The scene stored with memory entries and shown to operators: the whole
    /// observation, whatever the layout sends (default `scene.j2`).
    #[serde(default = "default_entry_scene")]
    pub entry_scene: String,
    /// `inline`: the few-shot block and the instruction.
    #[serde(default)]
    pub fewshot: Option<String>,
    #[serde(default)]
    pub instruction: Option<String>,
    /// `chat`/`completion`: how an answer is written (an example's, and the one asked for).
    #[serde(default)]
    pub example_answer: Option<String>,
    /// `completion`: the whole text from `system`, `examples` (scene, answer) and `scene`.
    #[serde(default)]
    pub completion: Option<String>,
    #[serde(default)]
    pub default_examples: Vec<DefaultExample>,
}

fn default_entry_scene() -> String {
    "scene.j2".into()
}

impl Layout {
    /// The reference layout: today's four templates, inline examples, reasoning+action —
    /// the shipped `prompts/reference.toml`, built in so that a folder of the four templates
    /// without it still loads.
    pub fn reference() -> Layout {
        toml::from_str(include_str!("../../../../prompts/reference.toml")).expect("prompts/reference.toml is a valid layout")
    }

    fn templates(&self) -> Vec<&str> {
        let mut v: Vec<&str> = [
            Some(&self.system),
            Some(&self.scene),
            Some(&self.entry_scene),
            self.fewshot.as_ref(),
            self.instruction.as_ref(),
            self.example_answer.as_ref(),
            self.completion.as_ref(),
        ]
        .into_iter()
        .flatten()
        .map(String::as_str)
        .collect();
        v.sort();
        v.dedup();
        v
    }

    fn check(&self) -> Result<(), BadInput> {
        let need = |what: &Option<String>, key: &str| {
            if what.is_none() {
                Err(BadInput(format!("a `{:?}` layout needs `{key}`", self.form).to_lowercase()))
            } else {
                Ok(())
            }
        };
        match self.form {
            Form::Inline => {
                need(&self.fewshot, "fewshot")?;
                need(&self.instruction, "instruction")
            }
            Form::Chat => need(&self.example_answer, "example_answer"),
            Form::Completion => {
                need(&self.example_answer, "example_answer")?;
                need(&self.completion, "completion")
            }
        }
    }
}

/// One few-shot example rendered into the prompt.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Example {
    /// The scene text stored with the entry.
    pub scene: String,
    pub reasoning: String,
    pub action: Action,
    /// The entry's features (layouts that render scenes from features need them).
    #[serde(default)]
    pub features: Option<Features>,
    /// Its weighted distance from the query (a retrieved neighbour's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub distance: Option<f64>,
}

/// A few-shot example as a pair of chat turns.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Turn {
    pub user: String,
    pub assistant: String,
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Prompt {
    pub system: String,
    /// The last user message (chat), or the user message (inline).
    pub user: String,
    /// Few-shot examples as chat turns, before `user`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub turns: Vec<Turn>,
    /// A completion layout's whole text (then `system` and `user` are only for display).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub completion: Option<String>,
    #[serde(default, skip_serializing_if = "AnswerForm::is_default")]
    pub answer: AnswerForm,
    /// Longest reasoning the layout allows, characters (None: the client's setting).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reasoning_max_chars: Option<u32>,
    /// The layout that made it (empty: reference, in records from before layouts).
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub layout: String,
}

impl Prompt {
    /// The whole prompt as one text, as shown to an operator.
    pub fn full(&self) -> String {
        if let Some(text) = &self.completion {
            return text.clone();
        }
        let mut out = self.system.clone();
        for t in &self.turns {
            out.push_str(&format!("\n\n[user] {}\n[assistant] {}", t.user, t.assistant));
        }
        if self.turns.is_empty() {
            out.push_str(&format!("\n\n{}", self.user));
        } else {
            out.push_str(&format!("\n\n[user] {}", self.user));
        }
        out
    }

    /// The chat messages, as both APIs take them: system, the example turns, the user.
    pub fn messages(&self) -> serde_json::Value {
        let mut m = vec![serde_json::json!({ "role": "system", "content": self.system })];
        for t in &self.turns {
            m.push(serde_json::json!({ "role": "user", "content": t.user }));
            m.push(serde_json::json!({ "role": "assistant", "content": t.assistant }));
        }
        m.push(serde_json::json!({ "role": "user", "content": self.user }));
        serde_json::Value::Array(m)
    }
}

/// Compiled templates of one layout.
pub struct PromptSet {
    env: Environment<'static>,
    /// The folder holding the layouts (`prompts/`).
    pub dir: PathBuf,
    /// The layout's name (`reference`, `chat`, ...).
    pub layout_name: String,
    pub layout: Layout,
}

impl PromptSet {
    /// Load the reference layout from `dir` (its four templates; `reference.toml` when
    /// there is one).
    pub fn load(dir: &Path) -> Result<PromptSet, PromptError> {
        PromptSet::load_layout(dir, "reference")
    }

    /// The layouts in `dir`: each `NAME.toml`, and `reference` (built in).
    pub fn layouts(dir: &Path) -> Vec<String> {
        let mut names: Vec<String> = std::fs::read_dir(dir)
            .into_iter()
            .flatten()
            .flatten()
            .filter_map(|e| e.file_name().to_str().and_then(|n| n.strip_suffix(".toml")).map(String::from))
            .collect();
        if !names.iter().any(|n| n == "reference") {
            names.push("reference".into());
        }
        names.sort();
        names
    }

    /// Load and check layout `name` of `dir`: `dir/NAME.toml` and the templates it names.
    pub fn load_layout(dir: &Path, name: &str) -> Result<PromptSet, PromptError> {
        let file = dir.join(format!("{name}.toml"));
        let layout = match std::fs::read_to_string(&file) {
            Ok(text) => toml::from_str::<Layout>(&text)
                .map_err(|e| PromptError::Layout { path: file.display().to_string(), message: e.to_string() })?,
            Err(_) if name == "reference" => Layout::reference(),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                return Err(PromptError::Layout {
                    path: file.display().to_string(),
                    message: format!("no such layout; the layouts here are {}", PromptSet::layouts(dir).join(", ")),
                })
            }
            Err(source) => return Err(PromptError::Read { path: file.display().to_string(), source }),
        };
        layout.check().map_err(|e| PromptError::Layout { path: file.display().to_string(), message: e.0 })?;
        let mut env = Environment::new();
        env.set_undefined_behavior(UndefinedBehavior::Strict);
        env.set_trim_blocks(false);
        env.set_keep_trailing_newline(true);
        for t in layout.templates() {
            let path = dir.join(t);
            let text = std::fs::read_to_string(&path).map_err(|source| PromptError::Read { path: path.display().to_string(), source })?;
            env.add_template_owned(t.to_string(), text).map_err(|e| template_error(&path, &e))?;
        }
        let set = PromptSet { env, dir: dir.to_path_buf(), layout_name: name.to_string(), layout };
        // Render once with a sample so a template that refers to a missing value fails now,
        // not in the middle of a batch.
        set.render(&sample_observation(), (1, 3), "check", 0.5, &[sample_example()])?;
        set.render(&sample_observation(), (1, 3), "check", 0.5, &[])?;
        Ok(set)
    }

    fn render_one(&self, name: &str, ctx: minijinja::Value) -> Result<String, PromptError> {
        let t = self.env.get_template(name).map_err(|e| template_error(&self.dir.join(name), &e))?;
        t.render(ctx).map_err(|e| template_error(&self.dir.join(name), &e))
    }

    /// The scene text of an observation as memory entries store it and operators read it:
    /// the whole observation (`entry_scene`, whatever the layout sends the model).
    pub fn scene(&self, obs: &Observation, road_lanes: (i32, i32)) -> Result<String, PromptError> {
        self.render_one(&self.layout.entry_scene, observation_ctx(obs, road_lanes))
    }

    /// The scene as this layout sends it to the model.
    fn query_scene(&self, obs: &Observation, road_lanes: (i32, i32)) -> Result<String, PromptError> {
        match self.layout.scene_input {
            SceneInput::Observation => self.render_one(&self.layout.scene, observation_ctx(obs, road_lanes)),
            SceneInput::Features => self.render_one(&self.layout.scene, scene_objects_ctx(obs)),
        }
    }

    /// An example's scene as this layout writes it.
    fn example_scene(&self, e: &Example, limit: f64) -> Result<String, PromptError> {
        match (self.layout.scene_input, &e.features) {
            (SceneInput::Features, Some(f)) => self.render_one(&self.layout.scene, key_ctx(Some(f), f.v_ego, limit)),
            _ => Ok(e.scene.clone()),
        }
    }

    fn answer_text(&self, reasoning: &str, action: Action) -> Result<String, PromptError> {
        let t = self.layout.example_answer.as_deref().unwrap_or_default();
        let clause = clause(reasoning, self.layout.reasoning_max_chars.unwrap_or(48) as usize);
        let clause_json = serde_json::to_string(&clause).unwrap_or_default();
        let text = self.render_one(
            t,
            minijinja::context! { reasoning => reasoning, clause => clause, clause_json => clause_json, action => action.name(), index => action.index() },
        )?;
        Ok(text.trim().to_string())
    }

    /// Render the whole prompt for a decision step.
    pub fn render(
        &self,
        obs: &Observation,
        road_lanes: (i32, i32),
        instruction: &str,
        horizon: f64,
        examples: &[Example],
    ) -> Result<Prompt, PromptError> {
        let actions: Vec<ActionCtx> =
            Action::ALL.iter().map(|a| ActionCtx { index: a.index(), name: a.name(), describe: a.describe() }).collect();
        let names: Vec<&str> = Action::ALL.iter().map(|a| a.name()).collect();
        let reasoning_max_chars = self.layout.reasoning_max_chars;
        let system = self
            .render_one(
                &self.layout.system,
                minijinja::context! {
                    horizon => horizon,
                    speed_limit => f1(obs.speed_limit),
                    speed_limit_kmh => format!("{:.0}", obs.speed_limit * 3.6),
                    lanes => format!("{} to {}", road_lanes.0, road_lanes.1),
                    actions => actions,
                    action_names => names.join(", "),
                    instruction => instruction,
                    reasoning_max_chars => reasoning_max_chars,
                },
            )?
            .trim_end()
            .to_string();
        let scene = self.query_scene(obs, road_lanes)?.trim().to_string();
        let base =
            Prompt { system, answer: self.layout.answer, reasoning_max_chars, layout: self.layout_name.clone(), ..Prompt::default() };
        match self.layout.form {
            Form::Inline => {
                let fewshot = self.render_one(self.layout.fewshot.as_deref().unwrap_or_default(), minijinja::context! { examples => examples.iter().map(|e| minijinja::context! { scene => e.scene, reasoning => e.reasoning, action => e.action.to_string() }).collect::<Vec<_>>() })?;
                let instruction = self.render_one(
                    self.layout.instruction.as_deref().unwrap_or_default(),
                    minijinja::context! { instruction => instruction, horizon => horizon },
                )?;
                // Records from before layouts have no layout name: keep it off the reference.
                let layout = if self.layout_name == "reference" { String::new() } else { base.layout.clone() };
                Ok(Prompt { user: format!("{fewshot}{scene}\n{instruction}").trim().to_string(), layout, ..base })
            }
            Form::Chat | Form::Completion => {
                // The retrieved examples in the layout's order; or, when nothing was
                // retrieved, the layout's defaults (no pedestrian crossing, at their speeds).
                // One question, one answer: an example worded as a nearer one is, with
                // another answer, is left out (two entries' lessons can read differently at
                // the ego's speed where the scene's words do not tell them apart).
                let mut turns: Vec<Turn> = Vec::new();
                // The action each turn answers, beside it.
                let mut answered: Vec<Action> = Vec::new();
                for e in examples {
                    let user = self.example_scene(e, obs.speed_limit)?.trim().to_string();
                    if turns.iter().zip(&answered).any(|(t, a)| t.user == user && *a != e.action) {
                        continue;
                    }
                    answered.push(e.action);
                    turns.push(Turn { user, assistant: self.answer_text(&e.reasoning, e.action)? });
                }
                if self.layout.example_order == ExampleOrder::NearestLast {
                    turns.reverse();
                }
                if examples.is_empty() {
                    for d in &self.layout.default_examples {
                        let user = self.render_one(&self.layout.scene, key_ctx(None, d.speed, obs.speed_limit))?.trim().to_string();
                        turns.push(Turn { user, assistant: self.answer_text(&d.reasoning, d.action)? });
                    }
                }
                if self.layout.form == Form::Chat {
                    return Ok(Prompt { user: scene, turns, ..base });
                }
                let text = self.render_one(
                    self.layout.completion.as_deref().unwrap_or_default(),
                    minijinja::context! {
                        system => base.system,
                        examples => turns.iter().map(|t| minijinja::context! { scene => t.user, answer => t.assistant }).collect::<Vec<_>>(),
                        scene => scene,
                    },
                )?;
                Ok(Prompt { user: scene, turns, completion: Some(text.trim_end().to_string()), ..base })
            }
        }
    }
}

/// A reasoning bounded to a short clause: its last sentence (where the expert's and an
/// operator's reasoning say what they do), cut at a word to at most `max` characters.
pub fn clause(reasoning: &str, max: usize) -> String {
    let text = reasoning.trim().trim_end_matches('.');
    let last = text.rsplit(['.', ';']).map(str::trim).find(|s| !s.is_empty()).unwrap_or("");
    let mut out = String::new();
    for w in last.split_whitespace() {
        if out.len() + w.len() + usize::from(!out.is_empty()) > max {
            break;
        }
        if !out.is_empty() {
            out.push(' ');
        }
        out.push_str(w);
    }
    if out.is_empty() {
        last.chars().take(max).collect()
    } else {
        out
    }
}

fn template_error(path: &Path, e: &minijinja::Error) -> PromptError {
    let mut message = e.to_string();
    if let Some(line) = e.line() {
        message = format!("line {line}: {message}");
    }
    PromptError::Template { path: path.display().to_string(), message }
}

fn sample_example() -> Example {
    Example {
        scene: "sample".into(),
        reasoning: "sample".into(),
        action: Action::Idle,
        features: Some(Features {
            occluder: Some(crate::observe::Occluder { ahead: 12.0, gap: 0.5 }),
            lead: Some(Lead::new(18.0, 3.0)),
            second: Some(crate::observe::key::SecondPedestrian { dx: 30.0, dy: 5.0, v_ped: 0.0, phase: Phase::Waiting }),
            others: 1,
            ..Features::pedestrian(20.0, -4.0, 8.0, 1.2, 3.0)
        }),
        distance: None,
    }
}

fn sample_observation() -> Observation {
    use crate::world::{Ego, Pedestrian, Vehicle};
    let ego = Ego { x: 20.0, y: 0.0, heading: 0.0, speed: 8.0, accel: 0.0, length: 4.5, width: 1.8 };
    let peds = [Pedestrian { id: "ped0".into(), x: 50.0, y: -4.0, vx: 0.0, vy: 1.4, radius: 0.25, crossing: true, from_y: None }];
    let vehs = [Vehicle { id: "veh0".into(), x: 30.0, y: 3.2, heading: 0.0, speed: 8.0, lane: 3, length: 5.0, width: 1.8 }];
    crate::observe::snapshot(&ego, &peds, &vehs)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shipped() -> PromptSet {
        PromptSet::load(Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../prompts"))).unwrap()
    }

    #[test]
    fn renders_every_part() {
        let p = shipped().render(&sample_observation(), (1, 3), "Drive east.", 0.5, &[]).unwrap();
        assert!(p.system.contains("13.9 m/s"), "{}", p.system);
        for a in Action::ALL {
            assert!(p.system.contains(a.name()));
        }
        assert!(p.user.contains("Ego at x = 20.0 m"), "{}", p.user);
        assert!(p.user.contains("ped0: 27.8 m ahead of the front bumper, 4.0 m to the right, walking toward"), "{}", p.user);
        assert!(p.user.contains("veh0: lane 3"), "{}", p.user);
        assert!(p.user.contains("Instruction: Drive east."));
        assert!(!p.user.contains("Past decisions"));
        let with = shipped().render(&sample_observation(), (1, 3), "Drive east.", 0.5, &[sample_example()]).unwrap();
        assert!(with.user.starts_with("Past decisions"), "{}", with.user);
    }

    #[test]
    fn names_parked_vehicles_and_what_they_hide() {
        let mut obs = sample_observation();
        obs.parked.push(crate::observe::ParkedView { id: "parked0".into(), x: 40.0, y: -3.7, length: 4.5, width: 1.8, dx: 15.5, dy: -3.7 });
        let p = shipped().render(&obs, (1, 3), "Drive east.", 0.5, &[]).unwrap();
        assert!(p.user.contains("parked0: 15.5 m ahead, 1.9 m to my right; it blocks the view behind it."), "{}", p.user);
        let plain = shipped().render(&sample_observation(), (1, 3), "Drive east.", 0.5, &[]).unwrap();
        assert!(!plain.user.contains("parked"), "{}", plain.user);
    }

    #[test]
    fn broken_template_is_a_clear_error() {
        let dir = tempfile::tempdir().unwrap();
        for name in Layout::reference().templates() {
            std::fs::copy(Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../prompts")).join(name), dir.path().join(name)).unwrap();
        }
        std::fs::write(dir.path().join("scene.j2"), "Ego {{ ego.x }\n").unwrap();
        let e = PromptSet::load(dir.path()).err().unwrap().to_string();
        assert!(e.contains("scene.j2") && e.contains("line 1"), "{e}");
        std::fs::write(dir.path().join("scene.j2"), "line\nEgo {{ ego.nonsense }}\n").unwrap();
        let e = PromptSet::load(dir.path()).err().unwrap().to_string();
        assert!(e.contains("scene.j2") && e.contains("line 2"), "{e}");
        std::fs::remove_file(dir.path().join("fewshot.j2")).unwrap();
        let e = PromptSet::load(dir.path()).err().unwrap().to_string();
        assert!(e.contains("fewshot.j2"), "{e}");
    }
}
