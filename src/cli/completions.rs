//! `crosswalk completions SHELL` and `crosswalk man`: the shell completion script and the
//! manual pages, both generated from the command line's own definition.

use clap::{Args, CommandFactory};
use crosswalk_base::error::{Context, Result};
use std::path::PathBuf;

#[derive(Args)]
pub struct CompletionsArgs {
    /// The shell to complete for.
    #[arg(value_enum)]
    shell: clap_complete::Shell,
}

#[derive(Args)]
pub struct ManArgs {
    /// Write crosswalk.1 and one page per subcommand (crosswalk-batch.1, …) into DIR
    /// instead of printing crosswalk.1 to stdout.
    #[arg(long, value_name = "DIR")]
    out_dir: Option<PathBuf>,
}

pub fn completions(a: &CompletionsArgs) -> Result<()> {
    let mut cmd = super::Cli::command();
    clap_complete::generate(a.shell, &mut cmd, "crosswalk", &mut std::io::stdout());
    Ok(())
}

pub fn man(a: &ManArgs) -> Result<()> {
    let cmd = super::Cli::command();
    match &a.out_dir {
        None => clap_mangen::Man::new(cmd).render(&mut std::io::stdout().lock())?,
        Some(dir) => {
            std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
            clap_mangen::generate_to(cmd, dir).with_context(|| format!("cannot write the manual pages into {}", dir.display()))?;
            eprintln!("manual pages in {} (read one with `man -l {}`)", dir.display(), dir.join("crosswalk.1").display());
        }
    }
    Ok(())
}
