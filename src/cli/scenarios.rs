//! `crosswalk scenarios`: the catalogue, one line per scenario; `scenarios check FILE`
//! (a scenario file read, with its network, route and crossings); `scenarios generate`
//! (a scenario per crossing a route through a network passes).

use super::common::{Common, DataArg};
use clap::{Args, Subcommand};
use crosswalk_base::error::Result;
use std::path::PathBuf;

#[derive(Args)]
#[command(after_help = "Examples:\n  crosswalk scenarios\n  crosswalk scenarios check my-junction.toml\n  \
netgenerate --grid --grid.number 3 --grid.length 100 --sidewalks.guess --crossings.guess -o grid.net.xml\n  \
crosswalk scenarios generate --net grid.net.xml --route A0B0,B0B1,B1C1 --out-dir grid\n  \
crosswalk batch --scenario grid/grid-B0-c0.toml --policy expert --seeds 50")]
pub struct ScenariosArgs {
    #[command(subcommand)]
    command: Option<ScenariosCommand>,
    /// One JSON object per scenario, a line each (name, description, valid, error).
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    pub env: DataArg,
}

#[derive(Subcommand)]
enum ScenariosCommand {
    /// Read a scenario file and say what it found: its network's edges and crossings, the
    /// ego's route, the crossings on it, and each pedestrian's conflict with the ego.
    #[command(
        after_help = "Examples:\n  crosswalk scenarios check grid/grid-B0-c0.toml\n  crosswalk scenarios check scenarios/kerb-dart.toml --json"
    )]
    Check {
        /// The scenario file (TOML).
        file: PathBuf,
        /// The report as one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Write one crossing scenario per crossing the ego's route through a SUMO network
    /// passes (a pedestrian from a random side, timed to meet the ego there).
    #[command(after_help = "Examples:\n  crosswalk scenarios generate --net grid.net.xml --route A0B0,B0B1,B1C1 --out-dir grid\n  \
crosswalk scenarios generate --net my-town.osm --route 4051,4052,-4060 --out-dir my-town")]
    Generate {
        /// The network: a SUMO .net.xml, or an OpenStreetMap .osm file (converted by
        /// netconvert with sidewalks and crossings, cached).
        #[arg(long)]
        net: PathBuf,
        /// The ego's route: its edges, in order, comma-separated.
        #[arg(long, value_delimiter = ',', required = true)]
        route: Vec<String>,
        /// Where to write the scenario files.
        #[arg(long, default_value = "scenarios/generated")]
        out_dir: PathBuf,
    },
}

pub fn exec(a: &ScenariosArgs, common: &Common) -> Result<()> {
    let cache = crosswalk_ops::ncap::default_network_cache();
    match &a.command {
        Some(ScenariosCommand::Check { file, json }) => {
            let c = crosswalk_ops::scenarios::check(file, &common.setup()?, &cache)?;
            if *json {
                println!("{}", serde_json::to_string(&c).unwrap_or_default());
                return Ok(());
            }
            println!("{}: {}", c.name, c.description);
            match &c.network {
                None => println!("road: the repository's straight road"),
                Some(n) => {
                    println!("network: {n} ({} road edges, {} crossings)", c.edges, c.crossings);
                    println!("route: {:.1} m", c.route_length);
                    for (edge, lane, s) in &c.route {
                        println!("  {s:7.1} m  edge {edge}, lane {lane}");
                    }
                    println!("crossings on the route: {}", c.on_route.len());
                    for x in &c.on_route {
                        println!(
                            "  {:7.1} m  {} over {} ({:.1} m across, from {:+.1} to {:+.1} m of the route)",
                            x.s,
                            x.id,
                            x.edge,
                            x.ends.1 - x.ends.0,
                            x.ends.0,
                            x.ends.1
                        );
                    }
                }
            }
            println!("conflicts: {}", c.conflicts.len());
            for line in &c.conflicts {
                println!("  {line}");
            }
            Ok(())
        }
        Some(ScenariosCommand::Generate { net, route, out_dir }) => {
            let (written, skipped) = crosswalk_ops::scenarios::generate(net, route, out_dir, &common.setup()?, &cache)?;
            for g in &written {
                println!("{}  (crossing {} at {:.1} m along the route)", g.file.display(), g.crossing, g.s);
            }
            for s in &skipped {
                println!("left out: {s}");
            }
            println!("{} scenarios in {}", written.len(), out_dir.display());
            Ok(())
        }
        None => {
            for (name, resolved) in crosswalk_ops::scenarios::list(&common.setup()?)? {
                match (a.json, resolved) {
                    (true, r) => {
                        let (description, error) = match &r {
                            Ok(s) => (s.description.clone(), None),
                            Err(e) => (String::new(), Some(e.to_string())),
                        };
                        println!("{}", serde_json::json!({ "name": name, "description": description, "valid": r.is_ok(), "error": error }));
                    }
                    (false, Ok(s)) => println!("{name:20} {}", s.description),
                    (false, Err(e)) => println!("{name:20} INVALID: {e}"),
                }
            }
            Ok(())
        }
    }
}
