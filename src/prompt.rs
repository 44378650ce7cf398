//! The prompt: templates from `prompts/` (editable without rebuilding) rendered from an
//! observation. `system.j2` (role, rules, actions, answer format), `scene.j2` (ego and
//! agents), `instruction.j2`, and `fewshot.j2` (the slot the memory bank fills).

use crate::action::Action;
use crate::observe::{Observation, TTC_CAP};
use minijinja::{Environment, UndefinedBehavior};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

pub const TEMPLATES: [&str; 4] = ["system.j2", "scene.j2", "instruction.j2", "fewshot.j2"];

#[derive(Debug, thiserror::Error)]
pub enum PromptError {
    #[error("cannot read prompt template {path}: {source}")]
    Read { path: String, source: std::io::Error },
    #[error("prompt template {path}: {message}")]
    Template { path: String, message: String },
}

/// One few-shot example rendered into the prompt.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Example {
    pub scene: String,
    pub reasoning: String,
    pub action: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Prompt {
    pub system: String,
    pub user: String,
}

impl Prompt {
    /// The whole prompt as one text, as shown to an operator.
    pub fn full(&self) -> String {
        format!("{}\n\n{}", self.system, self.user)
    }
}

/// Compiled templates.
pub struct PromptSet {
    env: Environment<'static>,
    pub dir: PathBuf,
}

#[derive(Serialize)]
struct ActionCtx {
    index: u8,
    name: &'static str,
    describe: &'static str,
}

#[derive(Serialize)]
struct EgoCtx {
    x: String,
    y: String,
    speed: String,
    heading_deg: String,
    lane: i32,
    lane_name: &'static str,
}

#[derive(Serialize)]
struct PedCtx<'a> {
    id: &'a str,
    dx: String,
    dy: f64,
    dy_abs: String,
    motion: String,
    distance: String,
    ttc: String,
}

#[derive(Serialize)]
struct VehCtx<'a> {
    id: &'a str,
    lane: i32,
    dx: String,
    speed: String,
}

#[derive(Serialize)]
struct ParkedCtx<'a> {
    id: &'a str,
    /// "12.0 m ahead" or "alongside".
    position: String,
    side: &'static str,
    /// Gap between its side and the ego's side, m.
    gap: String,
}

fn f1(v: f64) -> String {
    // Avoid "-0.0" in prompts.
    let s = format!("{v:.1}");
    if s == "-0.0" {
        "0.0".into()
    } else {
        s
    }
}

impl PromptSet {
    /// Load and check the templates in `dir`.
    pub fn load(dir: &Path) -> Result<PromptSet, PromptError> {
        let mut env = Environment::new();
        env.set_undefined_behavior(UndefinedBehavior::Strict);
        env.set_trim_blocks(false);
        env.set_keep_trailing_newline(true);
        for name in TEMPLATES {
            let path = dir.join(name);
            let text = std::fs::read_to_string(&path)
                .map_err(|source| PromptError::Read { path: path.display().to_string(), source })?;
            env.add_template_owned(name.to_string(), text)
                .map_err(|e| template_error(&path, &e))?;
        }
        let set = PromptSet { env, dir: dir.to_path_buf() };
        // Render once with a sample so a template that refers to a missing value fails now,
        // not in the middle of a batch.
        set.render(&sample_observation(), (1, 3), "check", 0.5, &[sample_example()])?;
        Ok(set)
    }

    fn render_one(&self, name: &str, ctx: minijinja::Value) -> Result<String, PromptError> {
        let t = self.env.get_template(name).map_err(|e| template_error(&self.dir.join(name), &e))?;
        t.render(ctx).map_err(|e| template_error(&self.dir.join(name), &e))
    }

    /// The scene text alone (also stored with memory entries).
    pub fn scene(&self, obs: &Observation, road_lanes: (i32, i32)) -> Result<String, PromptError> {
        let lane_name = match obs.ego_lane {
            l if l == road_lanes.1 => "leftmost road lane",
            l if l == road_lanes.0 => "rightmost road lane",
            l if l > road_lanes.0 && l < road_lanes.1 => "middle road lane",
            _ => "off the road lanes",
        };
        let e = &obs.ego;
        let ego = EgoCtx {
            x: f1(e.x),
            y: f1(e.y),
            speed: f1(e.speed),
            heading_deg: f1(e.heading.to_degrees()),
            lane: obs.ego_lane,
            lane_name,
        };
        let pedestrians: Vec<PedCtx> = obs
            .pedestrians
            .iter()
            .map(|p| {
                let toward = -p.dy.signum() * p.vy;
                let motion = if p.vy.abs() < 0.05 {
                    if p.crossing { "standing in the crossing".to_string() } else { "standing".to_string() }
                } else if toward > 0.0 {
                    format!("walking toward the ego's lane at {} m/s", f1(p.vy.abs()))
                } else {
                    format!("walking away from the ego's lane at {} m/s", f1(p.vy.abs()))
                };
                PedCtx {
                    id: &p.id,
                    dx: f1(p.dx.abs()),
                    dy: p.dy,
                    dy_abs: f1(p.dy.abs()),
                    motion,
                    distance: f1(p.distance),
                    ttc: match p.ttc {
                        Some(t) if t < TTC_CAP => format!("{} s", f1(t)),
                        _ => "none (paths do not meet)".into(),
                    },
                }
            })
            .collect();
        let vehicles: Vec<VehCtx> = obs
            .vehicles
            .iter()
            .map(|v| VehCtx { id: &v.id, lane: v.lane, dx: f1(v.dx.abs()), speed: f1(v.speed) })
            .collect();
        let parked: Vec<ParkedCtx> = obs
            .parked
            .iter()
            .map(|v| ParkedCtx {
                id: &v.id,
                position: if v.dx > 0.0 { format!("{} m ahead", f1(v.dx)) } else { "alongside".into() },
                side: if v.dy >= 0.0 { "left" } else { "right" },
                gap: f1((v.dy.abs() - (v.width + obs.ego.width) / 2.0).max(0.0)),
            })
            .collect();
        self.render_one(
            "scene.j2",
            minijinja::context! {
                time => f1(obs.time),
                ego => ego,
                speed_limit => f1(obs.speed_limit),
                pedestrians => pedestrians,
                vehicles => vehicles,
                parked => parked,
            },
        )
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
        let system = self.render_one(
            "system.j2",
            minijinja::context! {
                horizon => horizon,
                speed_limit => f1(obs.speed_limit),
                speed_limit_kmh => format!("{:.0}", obs.speed_limit * 3.6),
                lanes => format!("{} to {}", road_lanes.0, road_lanes.1),
                actions => actions,
                action_names => names.join(", "),
            },
        )?;
        let fewshot = self.render_one("fewshot.j2", minijinja::context! { examples => examples })?;
        let scene = self.scene(obs, road_lanes)?;
        let instruction = self.render_one(
            "instruction.j2",
            minijinja::context! { instruction => instruction, horizon => horizon },
        )?;
        Ok(Prompt { system: system.trim_end().to_string(), user: format!("{fewshot}{scene}\n{instruction}").trim().to_string() })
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
    Example { scene: "sample".into(), reasoning: "sample".into(), action: "idle".into() }
}

fn sample_observation() -> Observation {
    use crate::world::{Ego, Pedestrian, Vehicle};
    let ego = Ego { x: 20.0, y: 0.0, heading: 0.0, speed: 8.0, accel: 0.0, length: 4.5, width: 1.8 };
    let peds = [Pedestrian { id: "ped0".into(), x: 50.0, y: -4.0, vx: 0.0, vy: 1.4, radius: 0.25, crossing: true }];
    let vehs = [Vehicle { id: "veh0".into(), x: 30.0, y: 3.2, heading: 0.0, speed: 8.0, lane: 3, length: 5.0, width: 1.8 }];
    crate::observe::snapshot(&ego, &peds, &vehs)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shipped() -> PromptSet {
        PromptSet::load(Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/prompts"))).unwrap()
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
        let with = shipped()
            .render(&sample_observation(), (1, 3), "Drive east.", 0.5, &[sample_example()])
            .unwrap();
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
        for name in TEMPLATES {
            std::fs::copy(Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/prompts")).join(name), dir.path().join(name)).unwrap();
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
