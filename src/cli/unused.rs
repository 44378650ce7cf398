//! A set-up option given before a subcommand that does not use it is refused, not
//! dropped without a word.

use super::Cli;
use crosswalk_base::error::Result;

/// A set-up option given before a subcommand that does not use it (`crosswalk
/// --sumo-port 9 scenarios`) would be dropped without a word: refuse it.
pub fn refuse_unused_setup(cli: &Cli, matches: &clap::ArgMatches) -> Result<()> {
    use clap::CommandFactory;
    let mut root = Cli::command();
    root.build();
    let (mut command, mut m, mut path) = (&root, matches, vec![]);
    while let Some((name, sub)) = m.subcommand() {
        let Some(c) = command.find_subcommand(name) else { break };
        (command, m) = (c, sub);
        path.push(name);
    }
    let offered: Vec<&str> = command.get_arguments().filter_map(|a| a.get_long()).collect();
    let files = &cli.env.files;
    let given = [
        ("config", files.config.config.is_some()),
        ("data-dir", files.data.data_dir.is_some()),
        ("sumo-port", cli.env.sumo.sumo_port.is_some()),
        ("sim", cli.env.sumo.sim.is_some()),
    ];
    match given.iter().find(|(flag, given)| *given && !offered.contains(flag)) {
        Some((flag, _)) => Err(crosswalk_base::error::Error::bad_input(format!(
            "--{flag}: `crosswalk {}` does not use it (see `crosswalk {} --help`)",
            path.join(" "),
            path.join(" ")
        ))),
        None => Ok(()),
    }
}
