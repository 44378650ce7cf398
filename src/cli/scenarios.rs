//! `crosswalk scenarios`: the catalogue, one line per scenario.

use super::common::{Common, Setup};
use clap::Args;
use crosswalk::error::Result;

#[derive(Args)]
pub struct ScenariosArgs {
    #[command(flatten)]
    common: Common,
}

pub fn exec(a: &ScenariosArgs) -> Result<()> {
    let setup = Setup::new(&a.common)?;
    for name in setup.catalog.names() {
        match setup.catalog.resolve(&name) {
            Ok(s) => println!("{name:20} {}", s.description),
            Err(e) => println!("{name:20} INVALID: {e}"),
        }
    }
    Ok(())
}
