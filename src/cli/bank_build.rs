//! `crosswalk bank build`: a bank from a teacher's successful decisions on real SUMO.

use super::common::{Common, DataArg, Env, SumoArg};
use super::model::ServerArgs;
use super::progress::Progress;
use super::seeds::SeedArgs;
use clap::Args;
use crosswalk_base::error::{Error, Result};
use crosswalk_ops::bank::{build_bank, BuildOptions, Teacher};
use crosswalk_ops::setup::seed_range;
use std::path::PathBuf;

#[derive(Args)]
#[command(after_help = "Seeds: the teacher's seeds, required; keep the evaluation's 1-50 unseen.

Examples:
  crosswalk bank build --scenario single-crossing --target 82 --seed-range 1001-1400 -o my.jsonl
  crosswalk bank build --scenario all --target 150 --seed-range 3001-3600 --per-episode 40 \\
      --student-seeds 5001-5120 -o scenes.jsonl --bank banks/scenes")]
pub struct BuildArgs {
    /// Comma-separated scenario names or TOML paths, or `all` (every scenario of the
    /// catalogue); each gives --target entries.
    #[arg(long)]
    pub scenario: String,
    /// Entries to collect (with several scenarios: at most this many from each; a
    /// scenario with fewer distinct steps gives what it has).
    #[arg(long)]
    pub target: usize,
    /// No progress lines (errors and the result still show).
    #[arg(long, short)]
    pub quiet: bool,
    /// Whose successful decisions are stored.
    #[arg(long, value_enum, default_value_t = Teacher::Expert)]
    pub teacher: Teacher,
    /// The JSONL file to write.
    #[arg(long, short = 'o', value_name = "FILE", alias = "out")]
    pub output: PathBuf,
    /// Bank id [default: the scenario name; `scenes` for several].
    #[arg(long)]
    pub id: Option<String>,
    /// Also import the result into this bank directory.
    #[arg(long)]
    pub bank: Option<PathBuf>,
    /// At most this many entries from one episode.
    #[arg(long, default_value_t = 8, value_name = "N")]
    pub per_episode: usize,
    /// Then drive these seeds of each scenario with `knn` over the bank so far, and
    /// store the expert's decision at each step where it would act otherwise (e.g.
    /// 5001-5100; expert teacher only). The bank then also covers the situations the
    /// student's own mistakes lead to.
    #[arg(long, value_name = "A-B")]
    pub student_seeds: Option<String>,
    /// At most this many entries from the student's episodes per scenario (with one
    /// scenario: exactly this many, or an error) [default: no limit].
    #[arg(long, requires = "student_seeds", value_name = "N")]
    pub corrections: Option<usize>,
    #[command(flatten)]
    pub seeds: SeedArgs,
    #[command(flatten)]
    pub server: ServerArgs,
    #[command(flatten)]
    pub data: DataArg,
    #[command(flatten)]
    pub sumo: SumoArg,
}

pub fn exec(a: &BuildArgs, common: &Common) -> Result<()> {
    let setup = common.setup()?;
    let seeds = a.seeds.given()?.ok_or_else(|| Error::bad_input("bank build: give the teacher's seeds, e.g. --seed-range 1001-1400"))?;
    let o = BuildOptions {
        scenario: a.scenario.clone(),
        target: a.target,
        teacher: a.teacher,
        seeds,
        out: a.output.clone(),
        id: a.id.clone(),
        bank: a.bank.clone(),
        per_episode: a.per_episode,
        student_seeds: a.student_seeds.as_deref().map(|r| seed_range("--student-seeds", r)).transpose()?.unwrap_or_default(),
        corrections: a.corrections,
        model: a.server.options(),
    };
    let scenarios = if a.scenario == "all" { setup.catalog.names().len() } else { a.scenario.split(',').count() };
    let mut progress = Progress::new("bank build", "entries", (a.target * scenarios) as u64, "{pos}/{len} entries  {msg}", a.quiet);
    // What the build says is printed once the bar is gone.
    let mut said = Vec::new();
    let result = build_bank(setup, &o, &mut |n, note| progress.set(n as u64, note.to_string()), &mut said);
    progress.finish();
    std::io::Write::write_all(&mut std::io::stdout(), &said)?;
    result
}

impl Env for BuildArgs {
    fn over(&self, c: &mut Common) {
        self.data.over(c);
        self.sumo.over(c);
    }
}
