//! `crosswalk scenarios`: the catalogue, one line per scenario.

use super::common::{Common, DataArg};
use clap::Args;
use crosswalk_base::error::Result;

#[derive(Args)]
pub struct ScenariosArgs {
    /// One JSON object per scenario, a line each (name, description, valid, error).
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    pub env: DataArg,
}

pub fn exec(a: &ScenariosArgs, common: &Common) -> Result<()> {
    for (name, resolved) in crosswalk_ops::scenarios::list(&common.setup()?)? {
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
