//! Running episodes one after another on one simulator (sumo-gui to watch, if asked), a
//! session file each in a shared folder.

use super::setup::{PolicyOptions, Setup};
use crosswalk_base::error::{Context, Error, Result};
use crosswalk_base::record::unix_ms;
use crosswalk_decision::episode::{run_episode, EpisodeResult, RunContext};
use crosswalk_decision::policy;
use crosswalk_decision::session::{self, SessionWriter};
use std::path::PathBuf;

pub struct RunOptions {
    /// A catalogue name or a TOML file; None: single-crossing, or a replay's own.
    pub scenario: Option<String>,
    pub policy: String,
    /// None: seed 1, or a replay's own.
    pub seeds: Option<Vec<u64>>,
    pub gui: bool,
    /// With `gui`: simulated seconds per real second, in place of the config's.
    pub gui_speed: Option<f64>,
    /// The folder the session files go into.
    pub out_dir: PathBuf,
    pub policy_options: PolicyOptions,
}

/// One episode's start and end, as `run` tells them.
pub enum RunEvent<'r> {
    Start { scenario: &'r str, seed: u64, policy: &'r str, simulator: String, data: &'r std::path::Path, session: &'r std::path::Path },
    Done { scenario: &'r str, seed: u64, simulator: String, result: &'r EpisodeResult },
}

pub fn run(mut setup: Setup, o: &RunOptions, tell: &mut dyn FnMut(RunEvent)) -> Result<()> {
    let policies = std::slice::from_ref(&o.policy);
    let (scenario, seeds) = setup.one_scenario(&o.policy, o.scenario.as_deref(), o.seeds.clone(), vec![1])?;
    setup.options(&o.policy_options);
    let prompts = setup.prompts()?;
    let connection = setup.policies(policies, &o.policy_options)?;
    let mut policy = policy::from_spec(&o.policy, connection.as_ref().map(|c| &c.client))?;
    if let Some(f) = o.gui_speed {
        if !f.is_finite() || f < 0.0 {
            return Err(Error::bad_input(format!("--gui-speed {f}: give a factor of 0 or more (1 is real time)")));
        }
        setup.config.sumo.gui_speed = f;
    }
    let memory = setup.memory(&o.policy_options.memory)?;
    let mut sim = setup.launch(o.gui)?;
    let ctx = RunContext { config: &setup.config, prompts: &prompts, scenario: &scenario, memory: memory.as_deref() };
    for seed in seeds {
        let path = o.out_dir.join(session::file_name(&scenario.name, &o.policy, seed, Some(unix_ms())));
        let mut writer = SessionWriter::create(&path).with_context(|| format!("cannot create session file {}", path.display()))?;
        let (name, policy_spec) = (scenario.name.as_str(), o.policy.as_str());
        tell(RunEvent::Start { scenario: name, seed, policy: policy_spec, simulator: sim.describe(), data: &setup.data, session: &path });
        let result = run_episode(&ctx, seed, &mut sim, policy.as_mut(), &mut writer)?;
        tell(RunEvent::Done { scenario: name, seed, simulator: sim.version(), result: &result });
    }
    drop(connection);
    Ok(())
}
