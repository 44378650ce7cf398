//! `bank build`: a bank from a teacher's episodes.

use super::*;
use crate::setup::{PolicyOptions, Setup};
use crosswalk_base::error::{Context, Error, Result};
use crosswalk_batch::batch::build::{build, BuildSpec};
use crosswalk_decision::policy;
use crosswalk_memory::jsonl::{self};
use std::io::Write;
use std::path::PathBuf;

/// Who teaches `bank build`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Teacher {
    /// The rule-based expert.
    Expert,
    /// The model server (`--llm`, or the config's `[llm] spec`).
    Llm,
}

impl Teacher {
    /// Its policy spec.
    pub fn spec(self) -> &'static str {
        match self {
            Teacher::Expert => "expert",
            Teacher::Llm => "llm",
        }
    }
}

/// What `bank build` collects.
pub struct BuildOptions {
    /// Scenario names or TOML paths, or `all`.
    pub scenario: String,
    pub target: usize,
    pub teacher: Teacher,
    /// The teacher's seeds.
    pub seeds: Vec<u64>,
    /// The JSONL file to write.
    pub out: PathBuf,
    pub id: Option<String>,
    /// Also import the result into this bank directory.
    pub bank: Option<PathBuf>,
    pub per_episode: usize,
    /// The student's seeds (none: no student round).
    pub student_seeds: Vec<u64>,
    pub corrections: Option<usize>,
    /// The model server of the llm teacher.
    pub model: PolicyOptions,
}

/// Build a bank from a teacher's successful decisions on real SUMO; `progress` hears
/// (entries so far, a note).
pub fn build_bank(mut setup: Setup, o: &BuildOptions, progress: &mut dyn FnMut(usize, &str), out: &mut dyn Write) -> Result<()> {
    let names: Vec<String> =
        if o.scenario == "all" { setup.catalog.names() } else { o.scenario.split(',').map(|s| s.trim().to_string()).collect() };
    let scenarios: Vec<crosswalk_sim::scenario::Scenario> = setup.resolve(&names)?;
    if scenarios.is_empty() {
        return Err(Error::bad_input(format!("--scenario {}: no scenario named", o.scenario)));
    }
    let (seeds, student) = (&o.seeds, &o.student_seeds);
    if seeds.is_empty() {
        return Err(Error::bad_input("bank build: give the teacher's seeds (--seed-range A-B, --seeds N or --seed N)"));
    }
    if !student.is_empty() && o.teacher != Teacher::Expert {
        return Err(Error::bad_input("--student-seeds: the student is corrected by the expert; not with --teacher llm"));
    }
    let prompts = setup.prompts()?;
    let teacher = o.teacher.spec().to_string();
    let connection = setup.policies(std::slice::from_ref(&teacher), &PolicyOptions { pipeline: Some(false), ..o.model.clone() })?;
    let mut policy = policy::from_spec(&teacher, connection.as_ref().map(|c| &c.client))?;
    let mut sim = setup.launch(false)?;
    let id = o.id.clone().unwrap_or_else(|| if scenarios.len() == 1 { scenarios[0].name.clone() } else { "scenes".into() });
    let student_arg = match (student.first(), student.last()) {
        (Some(a), Some(b)) => format!(" --student-seeds {a}-{b}"),
        _ => String::new(),
    } + &o.corrections.map(|c| format!(" --corrections {c}")).unwrap_or_default();
    let command = format!(
        "crosswalk bank build --scenario {} --target {} --teacher {teacher} --seed-range {}-{} --per-episode {}{student_arg} --output {}",
        o.scenario,
        o.target,
        seeds[0],
        seeds[seeds.len() - 1],
        o.per_episode,
        o.out.display()
    );
    let spec = BuildSpec {
        bank_id: &id,
        scenarios: &scenarios,
        seeds,
        target: o.target,
        teacher: &teacher,
        command: &command,
        per_episode: o.per_episode,
        student_seeds: student,
        corrections: o.corrections,
        now_ms: crosswalk_base::record::unix_ms(),
    };
    let (header, entries, rep) =
        build(&spec, &setup.config, &prompts, &mut sim, policy.as_mut(), &mut |n, s| progress(n, &format!("{s} seeds")))?;
    jsonl::write(&o.out, &header, &entries).with_context(|| format!("cannot write {}", o.out.display()))?;
    writeln!(
        out,
        "{} entries from {} seeds ({} successful episodes, {} candidate steps, {} near-duplicates dropped) -> {}",
        entries.len(),
        rep.seeds_used,
        rep.successful,
        rep.candidates,
        rep.duplicates,
        o.out.display()
    )?;
    if rep.corrections > 0 {
        writeln!(out, "  {} of them from the student's episodes, where the expert would have acted otherwise", rep.corrections)?;
    }
    if rep.per_scenario.len() > 1 {
        let parts: Vec<String> = rep.per_scenario.iter().map(|(n, k)| format!("{n} {k}")).collect();
        writeln!(out, "  per scenario: {}", parts.join(", "))?;
    }
    if let Some(dir) = &o.bank {
        import(&o.out, dir, &setup.config.memory, out)?;
    }
    Ok(())
}
