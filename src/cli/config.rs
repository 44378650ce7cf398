//! `crosswalk config show`: the effective configuration, every key with its value and
//! where it came from (default, the `--config` file, a flag).

use super::common::SimEnv;
use super::model::{LimitArg, PipelineArg, ServerArgs};
use clap::{Args, Subcommand};
use crosswalk_base::error::Result;
use crosswalk_ops::config::Shown;
use crosswalk_ops::PolicyOptions;

#[derive(Args)]
pub struct ConfigArgs {
    #[command(subcommand)]
    command: ConfigCommand,
}

#[derive(Subcommand)]
enum ConfigCommand {
    /// Every key, its value and its source; the model and policy flags given here are
    /// applied as a run would apply them.
    #[command(after_help = "Examples:
  crosswalk config show
  crosswalk --config my.toml config show --llm ollama:qwen2.5:0.5b
  crosswalk config show --json | jq 'select(.source != \"default\")'")]
    Show {
        /// One JSON object per key, a line each (key, value, source).
        #[arg(long)]
        json: bool,
        #[command(flatten)]
        server: ServerArgs,
        #[command(flatten)]
        limit: LimitArg,
        #[command(flatten)]
        pipeline: PipelineArg,
        #[command(flatten)]
        env: SimEnv,
    },
}

/// `root`: the set-up options given before the subcommand.
pub fn exec(a: &ConfigArgs, root: &SimEnv) -> Result<()> {
    let ConfigCommand::Show { json, server, limit, pipeline, env } = &a.command;
    let common = &root.with(env);
    let flags = PolicyOptions { pipeline: pipeline.on(), max_decisions: limit.max_decisions, ..server.options() };
    let Shown { settings: all, data } = crosswalk_ops::config::show(common.setup()?, &flags, common.config.as_deref())?;
    let out = &mut std::io::stdout().lock();
    use std::io::Write;
    if *json {
        for s in &all {
            writeln!(out, "{}", serde_json::to_string(s)?)?;
        }
        return Ok(());
    }
    let from = common.config.as_ref().map_or("no --config file".to_string(), |p| format!("file {}", p.display()));
    writeln!(out, "# crosswalk configuration ({from}; data from {})", data.display())?;
    let width = all.iter().map(|s| s.key.len()).max().unwrap_or(0);
    for s in &all {
        let value = match &s.value {
            serde_json::Value::Null => "(unset)".to_string(),
            v => v.to_string(),
        };
        writeln!(out, "{:width$}  {value:24}  {}", s.key, s.source.name())?;
    }
    Ok(())
}
