//! Listing the scenario catalogue, each scenario checked.

use super::setup::Setup;
use crosswalk_base::error::{Error, Result};
use crosswalk_sim::scenario::Scenario;

/// Every scenario in the catalogue by name, read and checked (Err says what is wrong with
/// it); an empty catalogue is an error that says where it looked.
pub fn list(setup: &Setup) -> Result<Vec<(String, Result<Scenario>)>> {
    let names = setup.catalog.names();
    if names.is_empty() {
        return Err(Error::bad_input(format!(
            "no scenario in {}: is --data-dir (or $CROSSWALK_HOME) the folder holding scenarios/, prompts/ and net/?",
            setup.catalog.dir.display()
        )));
    }
    Ok(names.into_iter().map(|name| (name.clone(), setup.catalog.resolve(&name).map_err(Error::from))).collect())
}
