//! The simulator's part of the configuration (`[sumo]`), and what a simulator takes from
//! the whole: its own part, the ego's and the step length.

pub use crosswalk_base::config::EgoConfig;
use serde::{Deserialize, Serialize};

/// What a simulator takes from the run's configuration.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SimConfig {
    pub sumo: SumoConfig,
    pub ego: EgoConfig,
    /// Simulation step length, seconds (`episode.step_length`).
    pub step_length: f64,
    /// The ego's edge in a network of many (None: the network's one edge), and the edges
    /// its route goes on to past it, separated by spaces.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ego_edge: Option<String>,
    /// SUMO route files whose vehicles drive the network beside the ego (a scenario's
    /// `[network] vehicles`), loaded with each episode's own.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub route_files: Vec<std::path::PathBuf>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SumoConfig {
    /// The SUMO binary (`sumo`, or `sumo-gui` with --gui).
    pub binary: String,
    pub gui_binary: String,
    /// Port for TraCI; 0 picks a free one.
    pub port: u16,
    /// Deadline for SUMO to accept the TraCI connection, seconds.
    pub connect_timeout: f64,
    /// Read/write timeout of one TraCI exchange, seconds.
    pub io_timeout: f64,
    /// Pin SUMO and the client thread to one core (a loopback round trip across cores
    /// costs ~10x one on the same core). Ignored with --gui.
    pub pin_same_core: bool,
    /// The core to pin to (default: the one the client runs on).
    pub pin_core: Option<usize>,
    /// Extra delay between steps in sumo-gui, milliseconds (sumo-gui's own `--delay`).
    pub gui_delay_ms: u32,
    /// With --gui, simulated seconds per wall-clock second: 1 is real time, 2 twice as
    /// fast, 0 as fast as SUMO can go.
    pub gui_speed: f64,
    /// With --gui, the view follows the ego at this zoom (sumo-gui's percent; 100 shows
    /// the whole road, 600 some 35 m around the ego, where a pedestrian is a few dozen
    /// pixels); 0 leaves sumo-gui's own view.
    pub gui_zoom: f64,
    /// With --gui, sumo-gui saves its view as this image (PNG) when the simulated time
    /// reaches `gui_screenshot_at`, in each episode; empty: none.
    pub gui_screenshot: String,
    /// The simulated time of that screenshot, seconds.
    pub gui_screenshot_at: f64,
    /// Which SUMO runs headless episodes: `traci` (a sumo process over a socket),
    /// `libsumo` (SUMO's library, in this process or in worker processes) or `auto`
    /// (libsumo where its shim is found and no `port` is set, else traci). sumo-gui always
    /// runs over TraCI. Not in a session's recorded config: the results do not depend on
    /// it (the header's simulator names it).
    #[serde(skip_serializing)]
    pub backend: Backend,
}

impl SumoConfig {
    /// The backend headless episodes run on: `auto` resolved.
    pub fn headless_backend(&self) -> Backend {
        match self.backend {
            // A build without the shim, or a binary copied away from it alone, has none.
            Backend::Auto if self.port != 0 || crate::shim::libsumo_shim().is_err() => Backend::Traci,
            Backend::Auto => Backend::Libsumo,
            b => b,
        }
    }
}

/// The SUMO backends.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Backend {
    /// libsumo where its shim is found and no port is set, else traci.
    #[default]
    Auto,
    /// A sumo process, driven over TraCI on a local port.
    Traci,
    /// SUMO's C++ library, no socket: one simulation per process (parallel episodes run
    /// in worker processes).
    Libsumo,
}

impl Backend {
    pub fn name(self) -> &'static str {
        match self {
            Backend::Auto => "auto",
            Backend::Traci => "traci",
            Backend::Libsumo => "libsumo",
        }
    }
}

impl Default for SumoConfig {
    fn default() -> Self {
        SumoConfig {
            binary: "sumo".into(),
            gui_binary: "sumo-gui".into(),
            port: 0,
            connect_timeout: 10.0,
            io_timeout: 10.0,
            pin_same_core: true,
            pin_core: None,
            gui_delay_ms: 0,
            gui_speed: 1.0,
            gui_zoom: 600.0,
            gui_screenshot: String::new(),
            gui_screenshot_at: 0.0,
            backend: Backend::Auto,
        }
    }
}
