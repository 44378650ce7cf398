//! `crosswalk ncap`: the Euro NCAP suite's test cases, read from OpenSCENARIO.

use super::common::{Common, SimEnv};
use super::model::PolicyArgs;
use super::progress::Progress;
use clap::Args;
use crosswalk_base::error::{Error, Result};
use crosswalk_ops::ncap::{NcapEvent, NcapOptions};
use std::path::PathBuf;

#[derive(Args)]
#[command(after_help = "The suite is the Euro NCAP scenarios in OpenSCENARIO XML (the public repository \
vectorgrp/OSC-NCAP-scenarios, cloned), or a folder of OpenSCENARIO files: every scenario and \
variation file is read, each variation expanded into its concrete cases (named by the test, its \
speed and any other parameter it varies: `CPNA-25 @ 40 km/h`). A file whose elements this reader \
does not support is listed as refused, with the element, its line and why.

Without --list, every case that can be put on the road is driven in SUMO by each --policy, on \
its own OpenDRIVE road (converted by netconvert once, and kept in ~/.cache/crosswalk/networks), \
and scored: avoided, or the impact speed and its colour band; beside each case, the physical \
bound (could a driver braking at the ego's maxDeceleration from the first sight of the VRU \
avoid it). A case in which the ego does not reach the end of the test road in time is \
`too_slow`, shown apart. ncap.md, ncap.json, ncap.svg and the sessions go into --out-dir.

Exit status: 0 when every case ran (collisions are results); 1 when an episode ended in an \
error; 2 for bad input.

Examples:
  crosswalk ncap --suite OSC-NCAP-scenarios --list
  crosswalk ncap --suite OSC-NCAP-scenarios --list --json
  crosswalk ncap --suite OSC-NCAP-scenarios --policy expert,constant
  crosswalk ncap --suite OSC-NCAP-scenarios --policy knn --memory memory_store/scenes.jsonl --case CPNCO -j 2")]
pub struct NcapArgs {
    /// The suite's folder.
    #[arg(long, value_name = "DIR")]
    pub suite: PathBuf,
    /// Read every file and list its cases, without driving them.
    #[arg(long)]
    pub list: bool,
    /// With --list, one JSON object a file.
    #[arg(long, requires = "list")]
    pub json: bool,
    /// Comma-separated drivers (as `batch --policy`): expert, constant, knn, llm, an ego-only
    /// driver (plan:PREFIX/CYCLE, hold:SPEED, ...).
    #[arg(long, value_delimiter = ',', default_value = "expert,constant")]
    policy: Vec<String>,
    /// Only the cases whose name holds one of these (comma-separated: `CPNA-25`, `CPNCO`,
    /// `@ 40 km/h`).
    #[arg(long = "case", value_delimiter = ',', value_name = "TEXT")]
    only: Vec<String>,
    /// Episodes at once, each with its own SUMO.
    #[arg(long, short = 'j', value_name = "N", default_value_t = 1, alias = "jobs")]
    concurrency: usize,
    /// The results folder.
    #[arg(long, value_name = "DIR", default_value = "results/ncap", alias = "out")]
    out_dir: PathBuf,
    /// No progress lines (errors and results still show).
    #[arg(long, short)]
    quiet: bool,
    #[command(flatten)]
    policy_args: PolicyArgs,
    #[command(flatten)]
    pub env: SimEnv,
}

/// The range the physical bound sees within, m (the default `episode.perception_range`).
const PERCEPTION_RANGE: f64 = 60.0;

pub fn exec(a: &NcapArgs, common: &Common) -> Result<()> {
    if !a.list {
        return drive(a, common);
    }
    let suite = crosswalk_ops::ncap::read(&a.suite, &mut |_, _, _| {})?;
    let converter = crosswalk_ops::ncap::Converter::of(&common.setup()?, None);
    for f in &suite.files {
        let file = f.path.strip_prefix(&suite.folder).unwrap_or(&f.path).display().to_string();
        let views: Vec<(&str, crosswalk_ops::ncap::CaseView)> =
            f.cases.iter().map(|c| (c.name.as_str(), crosswalk_ops::ncap::view(c, PERCEPTION_RANGE, &converter))).collect();
        if a.json {
            let cases: Vec<serde_json::Value> = views.iter().map(|(name, v)| v.json(name)).collect();
            let refused = f.refused.as_ref().map(|e| e.to_string());
            println!(
                "{}",
                serde_json::json!({ "file": file, "variation": f.variation, "declared": f.declared, "cases": cases, "refused": refused })
            );
            continue;
        }
        match &f.refused {
            Some(e) => println!("{file}: {} declared, refused: {e}", f.declared),
            None => {
                println!("{file}: {} of {} cases", f.cases.len(), f.declared);
                for (name, v) in &views {
                    println!("  {}", v.line(name));
                }
            }
        }
    }
    if !a.json {
        let refused = suite.files.iter().filter(|f| f.refused.is_some()).count();
        println!("{} files in {}: {} cases read; {refused} files refused", suite.files.len(), suite.folder.display(), suite.cases());
    }
    Ok(())
}

fn drive(a: &NcapArgs, common: &Common) -> Result<()> {
    let o = NcapOptions {
        suite: a.suite.clone(),
        policies: a.policy.clone(),
        policy: a.policy_args.options(),
        memory: a.policy_args.model.memory.clone(),
        concurrency: a.concurrency,
        out: a.out_dir.clone(),
        only: a.only.clone(),
        network_cache: None,
    };
    let mut progress = Progress::new("ncap", "episodes", 0, "{pos}/{len} episodes  {elapsed} elapsed, ETA {eta}  {msg}", a.quiet);
    let done = crosswalk_ops::ncap::drive(common.setup()?, &o, &mut |e| match e {
        NcapEvent::Start { cases, drivers, refused, not_yet } => {
            progress.note(format!(
                "ncap: {cases} cases × {drivers} drivers ({refused} files refused, {not_yet} cases not on the road yet: see --list)"
            ));
            progress.bar.set_length((cases * drivers) as u64);
        }
        NcapEvent::Network { road, converted, seconds } => {
            progress.note(format!("{} {} ({seconds:.2} s)", if converted { "converted" } else { "cached:" }, road.display()))
        }
        NcapEvent::Row(row) => progress.row(row, format!("{} {}: {}", row.scenario, row.policy, row.outcome.label())),
    });
    progress.finish();
    let done = done?;
    print!("{}", done.markdown);
    eprintln!(
        "{} episodes in {:.1} s ({:.2} s in netconvert; {}); ncap.md, ncap.json and ncap.svg in {}",
        done.rows.len(),
        done.seconds,
        done.netconvert_s,
        done.simulator,
        a.out_dir.display()
    );
    let errors = done.rows.iter().filter(|r| r.outcome == "error").count();
    if errors > 0 {
        return Err(Error::failure(format!("{errors} episode(s) ended in an error; see the sessions in {}", a.out_dir.display())));
    }
    Ok(())
}
