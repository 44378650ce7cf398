//! `crosswalk scenarios`: the catalogue, one line per scenario.

use super::common::Common;
use clap::Args;
use crosswalk::error::Result;

#[derive(Args)]
pub struct ScenariosArgs {
    #[command(flatten)]
    common: Common,
}

pub fn exec(a: &ScenariosArgs) -> Result<()> {
    let setup = a.common.setup()?;
    for name in setup.catalog.names() {
        match setup.catalog.resolve(&name) {
            Ok(s) => println!("{name:20} {}", s.description),
            Err(e) => println!("{name:20} INVALID: {e}"),
        }
    }
    Ok(())
}
