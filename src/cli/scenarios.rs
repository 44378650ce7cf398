//! `crosswalk scenarios`: the catalogue, one line per scenario.

use super::common::Common;
use clap::Args;
use crosswalk::error::{Error, Result};

#[derive(Args)]
pub struct ScenariosArgs {}

pub fn exec(_: &ScenariosArgs, common: &Common) -> Result<()> {
    let setup = common.setup()?;
    let names = setup.catalog.names();
    if names.is_empty() {
        return Err(Error::bad_input(format!(
            "no scenario in {}: is --data-dir (or $CROSSWALK_HOME) the folder holding scenarios/, prompts/ and net/?",
            setup.catalog.dir.display()
        )));
    }
    for name in names {
        match setup.catalog.resolve(&name) {
            Ok(s) => println!("{name:20} {}", s.description),
            Err(e) => println!("{name:20} INVALID: {e}"),
        }
    }
    Ok(())
}
