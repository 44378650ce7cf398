//! Sessions: the audit trail of a run, one JSONL file — a header, one record per decision
//! step, and an episode summary. Fields that depend on wall time live under `wall`, so the
//! same seed gives identical records once `wall` is set aside.

use crate::config::Config;
use crate::planner::Targets;
use crosswalk_base::metrics::{EpisodeMetrics, Outcome};
use crosswalk_base::observe::Observation;
use crosswalk_base::parser::Parsed;
use crosswalk_base::prompt::Prompt;
use crosswalk_base::record::{Failure, PolicyInfo};
use crosswalk_base::world::{Pedestrian, Road};
use crosswalk_sim::scenario::ScenarioInstance;
use serde::{Deserialize, Serialize};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

pub use crosswalk_base::record::{unix_ms, Neighbour, VerdictRecord};

/// 2: a decision holds its whole observation (`speed_limit` and `critical` added).
pub const SCHEMA_VERSION: u32 = 2;

/// A session file's name, the same for every command: `SCENARIO__POLICY__seedN.jsonl`,
/// with the policy made safe for a file name ([`slug`]). A command that writes into a
/// shared folder (`run`, `curate`) stamps it with the time it started, in ms since the
/// epoch (`…__seedN__MS.jsonl`), so that a later run keeps an earlier one; a batch owns
/// its folder and does not.
pub fn file_name(scenario: &str, policy: &str, seed: u64, stamp_ms: Option<u64>) -> String {
    let stamp = stamp_ms.map(|ms| format!("__{ms}")).unwrap_or_default();
    // A case read from OpenSCENARIO is named `CPNA-25 @ 40 km/h`: no slash in a file name.
    let scenario: String = scenario.chars().map(|c| if c.is_ascii_alphanumeric() || c == '-' || c == '.' { c } else { '_' }).collect();
    format!("{scenario}__{}__seed{seed}{stamp}.jsonl", slug(policy))
}

/// A file-name-safe form of a policy spec.
pub fn slug(s: &str) -> String {
    let base = Path::new(s.trim_start_matches("replay:")).file_stem().and_then(|f| f.to_str()).unwrap_or(s);
    let base = if s.starts_with("replay:") { format!("replay-{base}") } else { s.to_string() };
    base.chars().map(|c| if c.is_ascii_alphanumeric() || c == '-' || c == '.' { c } else { '_' }).collect()
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Header {
    pub schema_version: u32,
    pub crosswalk_version: String,
    pub scenario: String,
    pub scenario_source: String,
    pub seed: u64,
    pub policy: PolicyInfo,
    /// Each request went out while the previous action executed; its answer was applied
    /// at the next decision step.
    pub pipelined: bool,
    pub config: Config,
    pub instance: ScenarioInstance,
    pub road: Road,
    /// When each pedestrian (in plan order) was set to start, timed to the ego's own
    /// trajectory (None: not timed so, or the ego never reached its line).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub schedule: Vec<Option<crosswalk_sim::scenario::Scheduled>>,
    pub wall: HeaderWall,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HeaderWall {
    pub run_id: String,
    pub started_unix_ms: u64,
    pub simulator: String,
}

/// One decision step as recorded: the observation the policy saw, the prompt, the answer
/// as it came and as parsed. The observation's and the parse's fields sit at the top level
/// of the record (serde `flatten`), as schema 1 wrote them; schema 2 adds the
/// observation's `speed_limit` and `critical`, which a schema-1 session's reader works out
/// again (`upgrade_schema_1`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Decision {
    /// Request number in the episode.
    pub index: u32,
    /// Step at which the answer was applied (later than `obs.step` when pipelined).
    pub applied_step: u32,
    pub targets: Targets,
    /// What the policy saw, at step `obs.step`.
    #[serde(flatten)]
    pub obs: Observation,
    /// Pedestrians in range that the driver could not see (behind a parked vehicle): in
    /// the record for audits, never in the observation, prompt or features.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub unseen: Vec<Pedestrian>,
    pub neighbours: Vec<Neighbour>,
    pub prompt: Prompt,
    pub raw_output: String,
    /// Why there was no usable answer from the policy, if so.
    pub failure: Option<Failure>,
    pub prompt_tokens: Option<u32>,
    pub completion_tokens: Option<u32>,
    /// The answer as parsed: action, status, rule, reasoning.
    #[serde(flatten)]
    pub parsed: Parsed,
    /// The cause when the action is the fallback: the policy's failure, or no_action.
    pub fallback_cause: Option<crosswalk_base::record::Cause>,
    /// How sure the model was of the action (`llm::confidence`): absent where its server
    /// gave no log-probabilities, and for rule policies.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub confidence: Option<crosswalk_llm::confidence::Confidence>,
    pub wall: DecisionWall,
}

impl Decision {
    /// A decision answered with `raw` at the observation's step, with nothing else recorded
    /// (no neighbours, no tokens, no wall time): a step written by hand.
    pub fn of_answer(index: u32, obs: Observation, prompt: Prompt, raw: &str) -> Decision {
        Decision {
            index,
            applied_step: obs.step,
            targets: Targets { lane: obs.ego_lane, speed: obs.ego.speed },
            obs,
            unseen: vec![],
            neighbours: vec![],
            prompt,
            raw_output: raw.to_string(),
            failure: None,
            prompt_tokens: None,
            completion_tokens: None,
            parsed: crosswalk_base::parser::parse(raw),
            fallback_cause: None,
            confidence: None,
            wall: DecisionWall { latency_ms: 0.0, waited_ms: 0.0, cached: false, prompt_cached_tokens: None, unix_ms: 0 },
        }
    }

    /// Why there was no usable answer, in words ("timeout: ..."), if so.
    pub fn failure_text(&self) -> Option<String> {
        self.failure.as_ref().map(|f| format!("{}: {}", f.cause, f.message))
    }

    /// A schema-1 record has no speed limit and no critical pedestrian, and its memory key
    /// may predate the scene key: all three are worked out again from what it recorded,
    /// with the speed limit of its header's config.
    fn upgrade_schema_1(&mut self, speed_limit: f64) {
        let o = &mut self.obs;
        o.speed_limit = speed_limit;
        o.critical = crosswalk_base::observe::critical(&o.pedestrians, &o.ego);
        o.features = crosswalk_base::observe::measure::scene_key(&o.ego, &o.pedestrians, o.critical, &o.vehicles, &o.parked, None);
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DecisionWall {
    /// Duration of the policy call itself.
    pub latency_ms: f64,
    /// How long the loop waited for the answer (less than the latency when pipelined).
    pub waited_ms: f64,
    pub cached: bool,
    /// Prompt tokens the server's prompt cache reused (depends on what ran before).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub prompt_cached_tokens: Option<u32>,
    pub unix_ms: u64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub outcome: Outcome,
    pub metrics: EpisodeMetrics,
    pub wall: SummaryWall,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SummaryWall {
    pub elapsed_ms: f64,
    pub policy: crosswalk_base::metrics::PolicyStats,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum Record {
    Header(Box<Header>),
    Decision(Box<Decision>),
    /// An operator's verdict on a decision step (curate, audit).
    Verdict(Box<VerdictRecord>),
    Summary(Box<Summary>),
}

/// Where records go.
pub trait Recorder {
    fn record(&mut self, record: &Record) -> std::io::Result<()>;
}

/// Records kept in memory (tests, benchmarks).
#[derive(Default)]
pub struct MemoryRecorder {
    pub records: Vec<Record>,
}

impl Recorder for MemoryRecorder {
    fn record(&mut self, record: &Record) -> std::io::Result<()> {
        self.records.push(record.clone());
        Ok(())
    }
}

/// Discards records.
pub struct NullRecorder;

impl Recorder for NullRecorder {
    fn record(&mut self, _record: &Record) -> std::io::Result<()> {
        Ok(())
    }
}

/// One JSONL session file, flushed after each record so a crash loses at most the
/// record being written.
pub struct SessionWriter {
    pub path: PathBuf,
    out: BufWriter<std::fs::File>,
}

impl SessionWriter {
    pub fn create(path: &Path) -> std::io::Result<SessionWriter> {
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir)?;
        }
        let file = std::fs::File::create(path)?;
        Ok(SessionWriter { path: path.to_path_buf(), out: BufWriter::new(file) })
    }
}

impl Recorder for SessionWriter {
    fn record(&mut self, record: &Record) -> std::io::Result<()> {
        serde_json::to_writer(&mut self.out, record)?;
        self.out.write_all(b"\n")?;
        self.out.flush()
    }
}

#[derive(Debug, thiserror::Error)]
pub enum SessionError {
    #[error("cannot read session {path}: {source}")]
    Read { path: String, source: std::io::Error },
    #[error("{path}:{line}: {message}")]
    Invalid { path: String, line: usize, message: String },
}

/// A session file the user named.
impl crosswalk_base::error::Classify for SessionError {
    fn kind(&self) -> crosswalk_base::error::Kind {
        crosswalk_base::error::Kind::BadInput
    }
}

/// Read every record of a session file; an error names the line.
pub fn read_session(path: &Path) -> Result<Vec<Record>, SessionError> {
    let read = read_session_until_torn(path)?;
    match read.torn_line {
        Some(line) => Err(SessionError::Invalid { path: path.display().to_string(), line, message: read.torn_message }),
        None => Ok(read.records),
    }
}

/// What `read_session_until_torn` read.
#[derive(Debug, Clone, PartialEq)]
pub struct SessionRead {
    /// Every whole record.
    pub records: Vec<Record>,
    /// The line of a torn last record (a crash cut it mid-write), if the file ends in one.
    pub torn_line: Option<usize>,
    torn_message: String,
}

/// Read a session that may end in a torn line: a last line cut off mid-record is the
/// end of the session (every record before it is whole); anything else invalid is an
/// error naming the line.
pub fn read_session_until_torn(path: &Path) -> Result<SessionRead, SessionError> {
    let p = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| SessionError::Read { path: p.clone(), source })?;
    let lines: Vec<(usize, &str)> = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty()).collect();
    let mut out = SessionRead { records: Vec::with_capacity(lines.len()), torn_line: None, torn_message: String::new() };
    // (schema version, speed limit) of the episode being read.
    let mut episode = (SCHEMA_VERSION, f64::NAN);
    for (k, &(i, line)) in lines.iter().enumerate() {
        let mut record: Record = match serde_json::from_str(line) {
            Ok(r) => r,
            Err(e) if k + 1 == lines.len() && (e.is_eof() || !text.ends_with('\n')) => {
                out.torn_line = Some(i + 1);
                out.torn_message = e.to_string();
                break;
            }
            Err(e) => return Err(SessionError::Invalid { path: p, line: i + 1, message: e.to_string() }),
        };
        if let Record::Header(h) = &record {
            if h.schema_version > SCHEMA_VERSION {
                return Err(SessionError::Invalid {
                    path: p,
                    line: i + 1,
                    message: format!(
                        "schema version {} is newer than this crosswalk ({SCHEMA_VERSION}); upgrade crosswalk",
                        h.schema_version
                    ),
                });
            }
            episode = (h.schema_version, h.config.ego.speed_limit);
        }
        if let Record::Decision(d) = &mut record {
            if episode.0 < 2 {
                d.upgrade_schema_1(episode.1);
            }
        }
        out.records.push(record);
    }
    Ok(out)
}

/// A record as JSON with its wall-time fields removed, for comparing runs.
pub fn without_wall(record: &Record) -> serde_json::Value {
    let mut v = serde_json::to_value(record).unwrap_or_default();
    if let Some(obj) = v.as_object_mut() {
        obj.remove("wall");
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A real session (an expert episode in memory), as the lines of its file.
    fn session_lines() -> Vec<String> {
        let root = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."));
        let config = Config::default();
        let prompts = crosswalk_base::prompt::PromptSet::load(&root.join("prompts")).unwrap();
        let scenario = crosswalk_sim::scenario::Scenario::load(&root.join("scenarios/single-crossing.toml")).unwrap();
        let ctx = crate::episode::RunContext { config: &config, prompts: &prompts, scenario: &scenario, memory: None };
        let mut rec = MemoryRecorder::default();
        crate::episode::run_episode(&ctx, 1, &mut crosswalk_sim::FreeSim::new(0.1), &mut crate::policy::Expert::default(), &mut rec)
            .unwrap();
        rec.records.iter().map(|r| serde_json::to_string(r).unwrap()).collect()
    }

    #[test]
    fn a_torn_last_line_ends_the_session_and_a_torn_middle_is_an_error() {
        let lines = session_lines();
        let tmp = tempfile::tempdir().unwrap();
        let path = tmp.path().join("s.jsonl");
        // A crash mid-write: the last record cut in half, no newline after it.
        let last = &lines[lines.len() - 1];
        let text = format!("{}\n{}", lines[..lines.len() - 1].join("\n"), &last[..last.len() / 2]);
        std::fs::write(&path, &text).unwrap();
        let read = read_session_until_torn(&path).unwrap();
        assert_eq!(read.records.len(), lines.len() - 1, "every whole record");
        assert_eq!(read.torn_line, Some(lines.len()));
        let strict = read_session(&path).unwrap_err().to_string();
        assert!(strict.contains(&format!(":{}:", lines.len())) && strict.contains("EOF"), "{strict}");
        // Whole: nothing torn.
        std::fs::write(&path, lines.join("\n") + "\n").unwrap();
        assert_eq!(read_session_until_torn(&path).unwrap().torn_line, None);
        // A broken record before the end is not a tear: an error naming its line.
        let mut broken = lines.clone();
        broken[2] = broken[2][..10].to_string();
        std::fs::write(&path, broken.join("\n") + "\n").unwrap();
        let e = read_session_until_torn(&path).unwrap_err().to_string();
        assert!(e.contains(":3:"), "{e}");
    }

    /// A schema-1 session (decisions without `speed_limit` and `critical`, memory keys of
    /// the five reference numbers) reads as the same session recorded now.
    #[test]
    fn a_schema_1_session_reads_as_it_would_be_recorded_now() {
        let lines = session_lines();
        let old: Vec<String> = lines
            .iter()
            .map(|l| {
                let mut v: serde_json::Value = serde_json::from_str(l).unwrap();
                let o = v.as_object_mut().unwrap();
                match o["type"].as_str() {
                    Some("header") => {
                        o.insert("schema_version".into(), 1.into());
                    }
                    Some("decision") => {
                        o.remove("speed_limit");
                        o.remove("critical");
                        if let Some(f) = o.get_mut("features").and_then(|f| f.as_object_mut()) {
                            f.retain(|k, _| ["dx", "dy", "v_ego", "v_ped", "ttc"].contains(&k.as_str()));
                        }
                    }
                    _ => {}
                }
                v.to_string()
            })
            .collect();
        assert_ne!(old, lines);
        let tmp = tempfile::tempdir().unwrap();
        let (now, then) = (tmp.path().join("now.jsonl"), tmp.path().join("then.jsonl"));
        std::fs::write(&now, lines.join("\n") + "\n").unwrap();
        std::fs::write(&then, old.join("\n") + "\n").unwrap();
        let (now, mut then) = (read_session(&now).unwrap(), read_session(&then).unwrap());
        let decisions = now.iter().filter(|r| matches!(r, Record::Decision(d) if d.obs.critical.is_some())).count();
        assert!(decisions > 5, "decisions with a critical pedestrian: {decisions}");
        if let Some(Record::Header(h)) = then.first_mut() {
            assert_eq!(h.schema_version, 1);
            h.schema_version = SCHEMA_VERSION;
        }
        assert_eq!(then, now);
    }
}
