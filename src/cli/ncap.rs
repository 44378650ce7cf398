//! `crosswalk ncap`: the Euro NCAP suite's test cases, read from OpenSCENARIO.

use clap::Args;
use crosswalk_base::error::{Error, Result};
use std::path::PathBuf;

#[derive(Args)]
#[command(after_help = "The suite is the Euro NCAP scenarios in OpenSCENARIO XML (the public repository \
vectorgrp/OSC-NCAP-scenarios, cloned), or a folder of OpenSCENARIO files: every scenario and \
variation file is read, each variation expanded into its concrete cases (named by the test, its \
speed and any other parameter it varies: `CPNA-25 @ 40 km/h`). A file whose elements this reader \
does not support is listed as refused, with the element, its line and why.

Examples:
  crosswalk ncap --suite OSC-NCAP-scenarios --list
  crosswalk ncap --suite OSC-NCAP-scenarios --list --json")]
pub struct NcapArgs {
    /// The suite's folder.
    #[arg(long, value_name = "DIR")]
    pub suite: PathBuf,
    /// Read every file and list its cases (driving them on SUMO is not built yet).
    #[arg(long)]
    pub list: bool,
    /// With --list, one JSON object a file.
    #[arg(long, requires = "list")]
    pub json: bool,
}

/// The range the physical bound sees within, m (the default `episode.perception_range`).
const PERCEPTION_RANGE: f64 = 60.0;

pub fn exec(a: &NcapArgs) -> Result<()> {
    if !a.list {
        return Err(Error::bad_input(
            "driving the suite's cases on SUMO is not built yet; `crosswalk ncap --suite DIR --list` reads and lists them",
        ));
    }
    let suite = crosswalk_ops::ncap::read(&a.suite, &mut |_, _, _| {})?;
    for f in &suite.files {
        let file = f.path.strip_prefix(&suite.folder).unwrap_or(&f.path).display().to_string();
        let views: Vec<(&str, crosswalk_ops::ncap::CaseView)> =
            f.cases.iter().map(|c| (c.name.as_str(), crosswalk_ops::ncap::view(c, PERCEPTION_RANGE))).collect();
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
