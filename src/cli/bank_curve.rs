//! `crosswalk bank curve`: success against bank size, from random subsets of a bank and any
//! whole banks beside them.

use super::common::{Common, DataArg, Env, SumoArg};
use super::model::ServerArgs;
use super::progress::Progress;
use super::seeds::SeedArgs;
use clap::Args;
use crosswalk_base::error::{Error, Result};
use crosswalk_ops::curve::{self, CurveOptions};
use std::path::PathBuf;

/// Every scenario of the catalogue, the default of the curve.
const ALL: &str = "all";

#[derive(Args)]
#[command(after_help = "Each size is drawn --draws times (a seeded random subset: the same command draws the same \
subsets); every subset and every --also bank drives the same scenarios and seeds with --policy. \
Writes curve.md (the table), curve.csv (every draw) and curve.svg (the plot) into --out-dir, \
with the subsets under banks/ and each batch's results under runs/.

Measure a bank on seeds its entries never came from: the shipped banks were built on seeds \
below 1001, hence the default.

Examples:
  crosswalk bank curve --bank memory_store/scenes.jsonl --sizes 25,50,100,200,400,800,1600,5000 --draws 3 -j 2
  crosswalk bank curve --bank memory_store/scenes.jsonl --sizes 400 --also curated=memory_store/curated.jsonl --scenario hesitation,turn-back
  crosswalk bank curve --replot docs/curve-after.csv --out-dir curve   # redraw a run's plot")]
pub struct CurveArgs {
    /// The bank to draw subsets from: a JSONL file or a bank folder.
    #[arg(long, required_unless_present = "replot")]
    pub bank: Option<PathBuf>,
    /// Redraw curve.md and curve.svg from an earlier run's curve.csv into --out-dir; no
    /// episode runs (give the run's --title to keep it).
    #[arg(long, value_name = "CSV", conflicts_with_all = ["bank", "also", "sizes", "draws"])]
    pub replot: Option<PathBuf>,
    /// Subset sizes (a size at or above the bank's is the whole bank, run once).
    #[arg(long, value_delimiter = ',', default_value = "25,50,100,200,400,800,1600,100000")]
    pub sizes: Vec<usize>,
    /// Random subsets a size.
    #[arg(long, default_value_t = 3, value_name = "N")]
    pub draws: usize,
    /// A whole bank to put beside the subsets, as NAME=BANK (repeatable).
    #[arg(long, value_name = "NAME=BANK")]
    pub also: Vec<String>,
    /// Comma-separated scenarios [default: every scenario in the catalogue].
    #[arg(long, value_delimiter = ',')]
    pub scenario: Vec<String>,
    /// The policy that drives with each bank: knn, knn-majority or llm.
    #[arg(long, default_value = "knn")]
    pub policy: String,
    /// Episodes at once.
    #[arg(long, short = 'j', value_name = "N", default_value_t = 1)]
    pub concurrency: usize,
    /// The folder for curve.md, curve.csv, curve.svg, banks/ and runs/.
    #[arg(long, value_name = "DIR", default_value = "curve")]
    pub out_dir: PathBuf,
    /// The title of the table and the plot [default: the bank, the key and the policy].
    #[arg(long)]
    pub title: Option<String>,
    /// No progress lines.
    #[arg(long, short)]
    pub quiet: bool,
    #[command(flatten)]
    pub seeds: SeedArgs,
    #[command(flatten)]
    pub server: ServerArgs,
    #[command(flatten)]
    pub data: DataArg,
    #[command(flatten)]
    pub sumo: SumoArg,
}

impl Env for CurveArgs {
    fn over(&self, c: &mut Common) {
        self.data.over(c);
        self.sumo.over(c);
    }
}

pub fn exec(a: &CurveArgs, common: &Common) -> Result<()> {
    if let Some(csv) = &a.replot {
        let title = a.title.clone().unwrap_or_else(|| format!("the curve of {}", csv.display()));
        let done = curve::replot(csv, &title, &a.out_dir)?;
        print!("{}", done.table);
        eprintln!("wrote {}", done.files.iter().map(|f| f.display().to_string()).collect::<Vec<_>>().join(", "));
        return Ok(());
    }
    let Some(bank) = a.bank.clone() else { return Err(Error::bad_input("give --bank (or --replot CSV)")) };
    let setup = common.setup()?;
    let scenarios = if a.scenario.is_empty() || a.scenario.iter().any(|s| s == ALL) {
        setup.catalog.names().iter().map(|s| s.to_string()).collect()
    } else {
        a.scenario.clone()
    };
    let also = a
        .also
        .iter()
        .map(|s| match s.split_once('=') {
            Some((name, path)) if !name.is_empty() && !path.is_empty() => Ok((name.to_string(), PathBuf::from(path))),
            _ => Err(Error::bad_input(format!("--also {s}: write NAME=BANK, e.g. curated=memory_store/curated.jsonl"))),
        })
        .collect::<Result<Vec<_>>>()?;
    let title = a.title.clone().unwrap_or_else(|| {
        format!("{} over {} ({} key), {} seeds a scenario", a.policy, bank.display(), setup.config.memory.key.name(), "{n}")
    });
    let seeds = a.seeds.or(|| (1001..=1030).collect())?;
    let title = title.replace("{n}", &seeds.len().to_string());
    let o = CurveOptions {
        bank,
        sizes: a.sizes.clone(),
        draws: a.draws,
        also,
        scenarios,
        seeds,
        policy: a.policy.clone(),
        policy_options: a.server.options(),
        concurrency: a.concurrency,
        out: a.out_dir.clone(),
        title,
    };
    let mut progress = Progress::new("bank curve", "banks", 0, "{pos}/{len} banks  {elapsed} elapsed, ETA {eta}  {msg}", a.quiet);
    let done = curve::run(&|| common.setup(), &o, &mut |i, n, label| {
        progress.bar.set_length(n as u64);
        progress.set(i as u64, label.to_string());
    });
    progress.finish();
    let done = done?;
    print!("{}", done.table);
    eprintln!("wrote {}", done.files.iter().map(|f| f.display().to_string()).collect::<Vec<_>>().join(", "));
    Ok(())
}
