//! The bank commands: create, import, export, inspect, edit and build memory banks. Each
//! writes what it has to say to `out`. Reading commands open a bank to read only, so a
//! bank on a read-only mount or a full disk still lists, exports and shows.

mod build;
mod check;
mod edit;
mod read;

pub use build::*;
pub use check::*;
pub use edit::*;
pub use read::*;
