//! The `crosswalk` command line: a thin shell over the library, one file per subcommand
//! in `cli/`. The exit code comes from the error's kind: 2 for bad input, 1 for a failure.

mod cli;

use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    match cli::Cli::parse().exec() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(e.kind().exit_code())
        }
    }
}
