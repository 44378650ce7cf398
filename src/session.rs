//! Sessions: the audit trail of a run, one JSONL file — a header, one record per decision
//! step, and an episode summary. Fields that depend on wall time live under `wall`, so the
//! same seed gives identical records once `wall` is set aside.

use crate::action::Action;
use crate::config::Config;
use crate::metrics::{EpisodeMetrics, Outcome};
use crate::observe::{Features, ParkedView, PedestrianView, VehicleView};
use crate::parser::{ParseRule, ParseStatus};
use crate::planner::Targets;
use crate::prompt::Prompt;
use crate::record::{Failure, PolicyInfo};
use crate::scenario::ScenarioInstance;
use crate::world::{Ego, Pedestrian, Road};
use serde::{Deserialize, Serialize};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

pub use crate::record::{unix_ms, Neighbour, VerdictRecord};

pub const SCHEMA_VERSION: u32 = 1;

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
    pub schedule: Vec<Option<crate::scenario::Scheduled>>,
    pub wall: HeaderWall,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HeaderWall {
    pub run_id: String,
    pub started_unix_ms: u64,
    pub simulator: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Decision {
    /// Request number in the episode.
    pub index: u32,
    /// Step of the observation the request was made from.
    pub step: u32,
    /// Step at which the answer was applied (later than `step` when pipelined).
    pub applied_step: u32,
    pub time: f64,
    pub ego: Ego,
    pub ego_lane: i32,
    pub targets: Targets,
    pub pedestrians: Vec<PedestrianView>,
    pub vehicles: Vec<VehicleView>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub parked: Vec<ParkedView>,
    /// Pedestrians in range that the driver could not see (behind a parked vehicle): in
    /// the record for audits, never in the observation, prompt or features.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub unseen: Vec<Pedestrian>,
    pub features: Option<Features>,
    pub neighbours: Vec<Neighbour>,
    pub prompt: Prompt,
    pub raw_output: String,
    /// Why there was no usable answer from the policy, if so.
    pub failure: Option<Failure>,
    pub prompt_tokens: Option<u32>,
    pub completion_tokens: Option<u32>,
    pub action: Action,
    pub parse_status: ParseStatus,
    pub parse_rule: ParseRule,
    pub reasoning: String,
    pub inconsistent: bool,
    /// The cause when the action is the fallback: the policy's failure, or no_action.
    pub fallback_cause: Option<String>,
    pub wall: DecisionWall,
}

impl Decision {
    /// The observation the decision was made from.
    /// The observation this decision saw, its critical pedestrian and memory key worked out
    /// again from what it recorded (so sessions recorded before the scene key have one).
    pub fn observation(&self, speed_limit: f64) -> crate::observe::Observation {
        let critical = crate::observe::critical(&self.pedestrians, &self.ego);
        let features = crate::observe::key::scene_key(&self.ego, &self.pedestrians, critical, &self.vehicles, &self.parked);
        crate::observe::Observation {
            step: self.step,
            time: self.time,
            ego: self.ego,
            ego_lane: self.ego_lane,
            speed_limit,
            pedestrians: self.pedestrians.clone(),
            vehicles: self.vehicles.clone(),
            parked: self.parked.clone(),
            critical,
            features,
        }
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
    pub policy: crate::metrics::PolicyStats,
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
impl crate::error::Classify for SessionError {
    fn kind(&self) -> crate::error::Kind {
        crate::error::Kind::BadInput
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
    for (k, &(i, line)) in lines.iter().enumerate() {
        let record: Record = match serde_json::from_str(line) {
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
        let root = Path::new(env!("CARGO_MANIFEST_DIR"));
        let config = Config::default();
        let prompts = crate::prompt::PromptSet::load(&root.join("prompts")).unwrap();
        let scenario = crate::scenario::Scenario::load(&root.join("scenarios/single-crossing.toml")).unwrap();
        let ctx = crate::episode::RunContext { config: &config, prompts: &prompts, scenario: &scenario, memory: None };
        let mut rec = MemoryRecorder::default();
        crate::episode::run_episode(&ctx, 1, &mut crate::sim::FreeSim::new(0.1), &mut crate::policy::Expert::default(), &mut rec).unwrap();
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
}
