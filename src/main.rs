//! The `crosswalk` command line: a thin shell over the library, one file per subcommand
//! in `cli/`. The exit code comes from the error's kind: 2 for bad input, 1 for a failure.
//! A closed output pipe (`crosswalk bank list | head -1`) ends the program quietly with 0.

mod cli;

use std::process::ExitCode;

fn main() -> ExitCode {
    // A worker of another crosswalk (crates/ops/src/worker.rs), not a command.
    if let Some(code) = std::env::args_os().nth(1).and_then(|a| crosswalk_ops::worker::serve(&a)) {
        return ExitCode::from(code as u8);
    }
    quiet_on_closed_pipe();
    match cli::run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if e.is_broken_pipe() => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(e.kind().exit_code())
        }
    }
}

/// `println!` panics when stdout's reader has gone; that is the end of the output, not a
/// bug: leave quietly, as `grep` or `rg` would.
fn quiet_on_closed_pipe() {
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let payload = info.payload();
        let message = payload.downcast_ref::<String>().map(String::as_str).or_else(|| payload.downcast_ref::<&str>().copied());
        if message.is_some_and(|m| m.starts_with("failed printing to stdout") && m.contains("Broken pipe")) {
            std::process::exit(0);
        }
        default(info)
    }));
}
