//! What the subcommands share: the set-up arguments (config, data folder, SUMO) and the
//! set-up they map to (`ops::setup`), and the terminal check. The model and policy
//! arguments are in `model.rs`, the seeds and shards in `seeds.rs`.

use clap::Args;
use crosswalk_base::error::Result;
use crosswalk_ops::{Setup, SetupOptions};
use std::path::PathBuf;

/// `--config FILE`: the parameters a command reads.
#[derive(Args, Clone, Default)]
#[command(next_help_heading = "Set-up")]
pub struct ConfigArg {
    /// TOML file over the built-in parameters ([episode], [ego], [sumo], [llm],
    /// [memory]; `crosswalk config show` prints them all with where each came from).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
}

/// `--data-dir DIR`: where scenarios, prompts and the road come from.
#[derive(Args, Clone, Default)]
#[command(next_help_heading = "Set-up")]
pub struct DataArg {
    /// Folder holding scenarios/, prompts/ and net/ [default: $CROSSWALK_HOME, the current
    /// folder, or the repository the binary was built in].
    #[arg(long, value_name = "DIR")]
    pub data_dir: Option<PathBuf>,
}

/// `--sumo-port PORT`: for the commands that launch SUMO.
#[derive(Args, Clone, Default)]
#[command(next_help_heading = "Set-up")]
pub struct SumoArg {
    /// TraCI port for SUMO [default: a free one].
    #[arg(long, value_name = "PORT")]
    pub sumo_port: Option<u16>,
    /// Which SUMO runs the episodes: libsumo (SUMO's library, no socket; in worker
    /// processes for batches), traci (a sumo process over a socket) or auto (libsumo where
    /// its shim is found and no --sumo-port is given, else traci; the shim is looked for at
    /// $CROSSWALK_LIBSUMO, beside the binary, then in the build); --gui always runs
    /// sumo-gui over TraCI [default: the config's `[sumo] backend`, auto].
    #[arg(long, value_enum, value_name = "BACKEND")]
    pub sim: Option<crosswalk_decision::config::Backend>,
}

/// The set-up options of a command that reads a data folder but runs no SUMO.
#[derive(Args, Clone, Default)]
pub struct FilesEnv {
    #[command(flatten)]
    pub config: ConfigArg,
    #[command(flatten)]
    pub data: DataArg,
}

/// The set-up options of a command that runs SUMO; also the options before a subcommand
/// (`crosswalk --data-dir X scenarios`).
#[derive(Args, Clone, Default)]
pub struct SimEnv {
    #[command(flatten)]
    pub files: FilesEnv,
    #[command(flatten)]
    pub sumo: SumoArg,
}

/// The set-up a command runs with: the options before the subcommand, overridden by the
/// ones after it. A command offers only the set-up options it uses.
#[derive(Clone, Default)]
pub struct Common {
    pub config: Option<PathBuf>,
    pub data_dir: Option<PathBuf>,
    pub sumo_port: Option<u16>,
    pub sim: Option<crosswalk_decision::config::Backend>,
}

/// Set-up options given after a subcommand, laid over those given before it.
pub trait Env {
    fn over(&self, c: &mut Common);
}

impl Env for ConfigArg {
    fn over(&self, c: &mut Common) {
        c.config = self.config.clone().or(c.config.take());
    }
}

impl Env for DataArg {
    fn over(&self, c: &mut Common) {
        c.data_dir = self.data_dir.clone().or(c.data_dir.take());
    }
}

impl Env for SumoArg {
    fn over(&self, c: &mut Common) {
        c.sumo_port = self.sumo_port.or(c.sumo_port);
        c.sim = self.sim.or(c.sim);
    }
}

impl Env for FilesEnv {
    fn over(&self, c: &mut Common) {
        self.config.over(c);
        self.data.over(c);
    }
}

impl Env for SimEnv {
    fn over(&self, c: &mut Common) {
        self.files.over(c);
        self.sumo.over(c);
    }
}

/// A command that uses no set-up option.
impl Env for () {
    fn over(&self, _: &mut Common) {}
}

impl SimEnv {
    /// The options before the subcommand, with `after` laid over them.
    pub fn with(&self, after: &dyn Env) -> Common {
        let mut c = Common::default();
        self.over(&mut c);
        after.over(&mut c);
        c
    }
}

impl Common {
    /// The set-up a command runs with.
    pub fn setup(&self) -> Result<Setup> {
        Setup::new(&SetupOptions { config: self.config.clone(), data_dir: self.data_dir.clone(), sumo_port: self.sumo_port, sim: self.sim })
    }
}

/// The screens read keys and draw: without a terminal on stdin and stdout they refuse,
/// before anything is started or written.
pub fn need_terminal(command: &str) -> Result<()> {
    use std::io::IsTerminal;
    if std::io::stdin().is_terminal() && std::io::stdout().is_terminal() {
        return Ok(());
    }
    Err(crosswalk_base::error::Error::bad_input(format!(
        "crosswalk {command} is a screen and needs a terminal (stdin and stdout are not one); run it in a terminal (or in tmux)"
    )))
}
