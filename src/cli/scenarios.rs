//! `crosswalk scenarios`: the catalogue, one line per scenario.

use super::common::{Common, DataArg};
use clap::Args;
use crosswalk_base::error::{Error, Result};

#[derive(Args)]
pub struct ScenariosArgs {
    /// One JSON object per scenario, a line each (name, description, valid, error).
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    pub env: DataArg,
}

pub fn exec(a: &ScenariosArgs, common: &Common) -> Result<()> {
    let setup = common.setup()?;
    let names = setup.catalog.names();
    if names.is_empty() {
        return Err(Error::bad_input(format!(
            "no scenario in {}: is --data-dir (or $CROSSWALK_HOME) the folder holding scenarios/, prompts/ and net/?",
            setup.catalog.dir.display()
        )));
    }
    for name in names {
        let resolved = setup.catalog.resolve(&name);
        match (a.json, resolved) {
            (true, r) => {
                let (description, error) = match &r {
                    Ok(s) => (s.description.clone(), None),
                    Err(e) => (String::new(), Some(e.to_string())),
                };
                println!("{}", serde_json::json!({ "name": name, "description": description, "valid": r.is_ok(), "error": error }));
            }
            (false, Ok(s)) => println!("{name:20} {}", s.description),
            (false, Err(e)) => println!("{name:20} INVALID: {e}"),
        }
    }
    Ok(())
}
