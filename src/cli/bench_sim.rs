//! `crosswalk bench sim`: the decision's own work, and SUMO steps/s over TraCI (apart and
//! pinned to one core) and libsumo.

use super::common::Common;
use crosswalk_base::error::Result;
use crosswalk_batch::bench::StepPath;
use crosswalk_ops::bench::SimBenchEvent;
use std::path::Path;

pub fn exec(steps: u64, rounds: u32, trace: Option<&Path>, common: &Common) -> Result<()> {
    let mut traci_pinned = None;
    crosswalk_ops::bench::sim(common.setup()?, steps, rounds, trace, &mut |e| match e {
        SimBenchEvent::Decision(d) => println!(
            "decision (observe + features + prompt + parse + plan): {:.1} µs per decision over {} decisions",
            d.micros_per_decision, d.decisions
        ),
        SimBenchEvent::Steps { path, pin, figure } => {
            let (name, how) = match path {
                StepPath::Traci => ("traci", "one round trip per step"),
                StepPath::Libsumo => ("libsumo", "direct calls, in process"),
            };
            let f = match figure {
                Ok(f) => f,
                Err(why) => return println!("sumo ({name}): not available: {why}"),
            };
            let ratio = match (path, traci_pinned) {
                (StepPath::Libsumo, Some(t)) => format!("; {:.2}x TraCI pinned", f.per_second() / t),
                _ => String::new(),
            };
            if path == StepPath::Traci && pin {
                traci_pinned = Some(f.per_second());
            }
            println!(
                "sumo ({name}): {:.0} steps/s (ego + 3 pedestrians, {how}, state read every step; {} steps over {} episodes; {}{ratio})",
                f.per_second(),
                f.steps,
                f.episodes,
                f.placement
            );
        }
        SimBenchEvent::Trace { figure: f, dir } => println!(
            "trace of the libsumo run ({} steps over {} episodes) in {}: replay it with scripts/bench-peers {}",
            f.steps,
            f.episodes,
            dir.display(),
            dir.display()
        ),
    })
}
