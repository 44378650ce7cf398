//! What every workflow starts from: the config, the data folder (scenarios, prompts, the
//! network) and the scenario catalogue, with the policy options applied, the prompts, the
//! memory to retrieve from and the model server connected when a policy needs it.

use crosswalk_base::error::{BadInput, Context, Error, Result};
use crosswalk_base::prompt::PromptSet;
use crosswalk_batch::shard::{Manifest, MANIFEST};
use crosswalk_decision::config::Config;
use crosswalk_decision::policy;
use crosswalk_llm as llm;
use crosswalk_memory::jsonl::Provenance;
use crosswalk_memory::{Bank, MemoryConfig, Retriever};
use crosswalk_sim::scenario::{Catalog, Scenario};
use crosswalk_sim::SimError;
use std::path::{Path, PathBuf};

/// Where the parameters and the data come from.
#[derive(Debug, Clone, Default)]
pub struct SetupOptions {
    /// A TOML file over the default parameters.
    pub config: Option<PathBuf>,
    /// The folder holding scenarios/, prompts/ and net/ (default: `assets::data_dir`).
    pub data_dir: Option<PathBuf>,
    /// TraCI port for SUMO (default: a free one).
    pub sumo_port: Option<u16>,
    /// The SUMO backend (default: the config's, `auto`).
    pub sim: Option<crosswalk_decision::config::Backend>,
}

/// How policies run: the model server and its caches, pipelining, the decision limit, the
/// prompt layout.
#[derive(Debug, Clone, Default)]
pub struct PolicyOptions {
    pub llm: Option<String>,
    pub no_cache: bool,
    /// The server's prompt-prefix reuse, in place of the config's.
    pub prompt_cache: Option<bool>,
    pub pipeline: Option<bool>,
    pub max_decisions: Option<u32>,
    pub prompt_layout: Option<String>,
    /// The bank the examples come from (`--memory`), which `knn` needs.
    pub memory: Option<PathBuf>,
}

/// The config, data folder and scenario catalogue a workflow runs with.
pub struct Setup {
    pub config: Config,
    pub data: PathBuf,
    pub catalog: Catalog,
    /// The SUMO network of the OpenSCENARIO cases resolved (`resolve`), and the ego's edge
    /// in it; None: the repository's own road (net/).
    pub network: Option<(PathBuf, String)>,
    /// Route files of vehicles beside the ego, from a network scenario's `[network]
    /// vehicles` (one set per run).
    pub route_files: Vec<PathBuf>,
}

impl Setup {
    pub fn new(o: &SetupOptions) -> Result<Setup> {
        let mut config = match &o.config {
            Some(p) => Config::load(p)?,
            None => Config::default(),
        };
        if let Some(port) = o.sumo_port {
            config.sumo.port = port;
        }
        if let Some(b) = o.sim {
            config.sumo.backend = b;
        }
        if config.sumo.backend == crosswalk_decision::config::Backend::Libsumo {
            crosswalk_sim::libsumo::available().map_err(|e| Error::bad_input(format!("--sim libsumo: {e}")))?;
        }
        // A shim the user named is asked for: one that is not there is their mistake, not a
        // reason for `auto` to run TraCI in silence.
        if std::env::var_os("CROSSWALK_LIBSUMO").is_some() {
            crosswalk_sim::shim::libsumo_shim().map_err(Error::bad_input)?;
        }
        if config.sumo.backend == crosswalk_decision::config::Backend::Libsumo && config.sumo.port != 0 {
            return Err(Error::bad_input(format!(
                "the libsumo backend (--sim or [sumo] backend) with SUMO port {} (--sumo-port or [sumo] port): libsumo runs SUMO inside crosswalk, on no port; leave out the port, or use --sim traci",
                config.sumo.port
            )));
        }
        // What `auto` comes to here, so that every report names the backend that runs.
        config.sumo.backend = config.sumo.headless_backend();
        let data = o.data_dir.clone().unwrap_or_else(crosswalk_base::assets::data_dir);
        let catalog = Catalog::new(data.join("scenarios"));
        Ok(Setup { config, data, catalog, network: None, route_files: vec![] })
    }

    /// The prompt layout the config names, or the default for the model.
    pub fn prompts(&self) -> Result<PromptSet> {
        self.prompts_for(&self.config)
    }

    /// The prompt layout `config` names, or the default for its model.
    pub fn prompts_for(&self, config: &Config) -> Result<PromptSet> {
        let layout =
            config.episode.prompt_layout.clone().unwrap_or_else(|| crosswalk_base::prompt::default_layout(&config.llm.spec).into());
        Ok(PromptSet::load_layout(&self.data.join("prompts"), &layout)?)
    }

    /// The network the episodes run on: the OpenSCENARIO cases' (see `resolve`), or the
    /// repository's road (net/).
    pub fn net_dir(&self) -> PathBuf {
        self.network.as_ref().map_or_else(|| self.data.join("net"), |(net, _)| net.clone())
    }

    /// What the simulator takes from the config, with the ego's edge of the cases' network.
    pub fn sim(&self) -> crosswalk_sim::config::SimConfig {
        crosswalk_sim::config::SimConfig {
            ego_edge: self.network.as_ref().map(|(_, e)| e.clone()),
            route_files: self.route_files.clone(),
            ..self.config.sim()
        }
    }

    pub fn launch(&self, gui: bool) -> Result<Box<dyn crosswalk_sim::Simulator>, SimError> {
        crosswalk_sim::launch(&self.sim(), &self.net_dir(), gui)
    }

    /// The scenarios `specs` name: catalogue names, TOML files, and OpenSCENARIO files
    /// (`FILE.xosc`: each of its cases; `FILE.xosc#CASE`: that one), whose road becomes
    /// the run's network. One run drives one road: cases on different roads, or a case and
    /// a catalogue scenario, are refused together.
    pub fn resolve(&mut self, specs: &[String]) -> Result<Vec<Scenario>> {
        let mut out = Vec::new();
        let mut catalogue = None;
        let cache = crate::ncap::default_network_cache();
        let netconvert = crosswalk_sim::network::netconvert_beside(&self.config.sumo.binary);
        for spec in specs {
            if !spec.contains(".xosc") {
                let scenario = self.catalog.resolve(spec)?;
                if scenario.network.is_none() {
                    catalogue.get_or_insert(spec.clone());
                    out.push(scenario);
                    continue;
                }
                let (scenario, on) = crate::scenarios::resolve_network(scenario, &cache, &netconvert)?;
                self.adopt_network(spec, &scenario.name, on.net.clone(), on.route_spec())?;
                let vehicles: Vec<PathBuf> = scenario.network.iter().filter_map(|n| n.vehicles.clone()).collect();
                if !out.is_empty() && vehicles != self.route_files {
                    return Err(Error::bad_input(format!(
                        "--scenario {spec}: {} has other vehicles ([network] vehicles) than the scenarios before it; one run drives one set",
                        scenario.name
                    )));
                }
                self.route_files = vehicles;
                out.push(scenario);
                continue;
            }
            for (scenario, net, edge) in crate::ncap::scenarios_of(spec, &cache, &netconvert)? {
                self.adopt_network(spec, &scenario.name, net, edge)?;
                out.push(scenario);
            }
        }
        if let (Some(name), Some((net, _))) = (catalogue, &self.network) {
            return Err(Error::bad_input(format!(
                "--scenario {name} drives the repository's road, and the scenarios given with it {}; run them apart",
                net.display()
            )));
        }
        Ok(out)
    }

    /// Take `net` and the ego's route `edge` for the run, unless a scenario before drives
    /// another (one run drives one road).
    fn adopt_network(&mut self, spec: &str, name: &str, net: PathBuf, edge: String) -> Result<()> {
        match &self.network {
            Some((n, e)) if (n, e) != (&net, &edge) => Err(Error::bad_input(format!(
                "--scenario {spec}: {name} is on another road or route ({} `{edge}`) than the scenarios before it ({} `{e}`); one run drives one road (`crosswalk ncap` drives a whole suite)",
                net.display(),
                n.display()
            ))),
            _ => {
                self.network = Some((net, edge));
                Ok(())
            }
        }
    }

    /// How a batch runs its episodes in worker processes: with the libsumo backend, always
    /// (one SUMO per process; a crash ends a worker, not the batch), over TraCI never.
    pub fn processes(&self, memory: Option<&Path>, first_worker: usize, spread: bool) -> Option<crosswalk_batch::batch::worker::Processes> {
        (self.config.sumo.headless_backend() == crosswalk_decision::config::Backend::Libsumo).then(|| {
            crosswalk_batch::batch::worker::Processes {
                net_dir: self.net_dir(),
                ego_edge: self.network.as_ref().map(|(_, e)| e.clone()),
                route_files: self.route_files.clone(),
                memory: memory.map(Path::to_path_buf),
                first_worker,
                spread,
            }
        })
    }

    /// The bank `--memory` names: a JSONL file (read-only, in memory) or a bank directory
    /// (opened to read: a read-only mount or a full disk still serves).
    pub fn memory(&self, path: &Option<PathBuf>) -> Result<Option<Box<dyn Retriever>>> {
        let Some(p) = path else { return Ok(None) };
        crosswalk_memory::open_retriever(p, &self.config.memory).map(Some)
    }

    /// Apply the policy options; connect the model server when a policy needs it (one clear
    /// error naming the URL before any episode runs).
    pub fn policies(&mut self, specs: &[String], options: &PolicyOptions) -> Result<Option<llm::Connection>> {
        // What was given is checked whether or not a policy uses it.
        if let Some(spec) = &options.llm {
            llm::LlmSpec::parse(spec).context("--llm")?;
        }
        if let Some(knn) = specs.iter().find(|s| *s == "knn" || *s == "knn-majority").filter(|_| options.memory.is_none()) {
            return Err(Error::bad_input(format!(
                "--policy {knn} decides from the --memory neighbours: give --memory BANK (a bank folder or a JSONL file)"
            )));
        }
        self.options(options);
        let connection = if specs.iter().any(|s| s == "llm") {
            eprintln!("connecting to the model server ({})…", self.config.llm.spec);
            Some(llm::connect(&self.config.llm, &self.data)?)
        } else {
            None
        };
        for p in specs {
            policy::from_spec(p, connection.as_ref().map(|c| &c.client))?;
        }
        Ok(connection)
    }

    /// Episodes at once, each with its own SUMO: at least one, and a fixed TraCI port
    /// (`--sumo-port`) serves only one.
    pub fn check_concurrency(&self, n: usize) -> Result<()> {
        if n == 0 {
            return Err(Error::bad_input("--concurrency must be at least 1"));
        }
        if n > 1 && self.config.sumo.port != 0 {
            return Err(Error::bad_input(format!(
                "--sumo-port {} with -j {n}: each episode at once runs its own SUMO on a port of its own; leave out --sumo-port or give -j 1",
                self.config.sumo.port
            )));
        }
        Ok(())
    }

    /// The one scenario and the seeds a command that drives one scenario (`run`,
    /// `curate`) runs `policy` on: as [`Setup::episodes`] finds them, single-crossing and
    /// `default_seeds` when nothing says otherwise; a replay of several scenarios needs
    /// `--scenario`.
    pub fn one_scenario(
        &mut self,
        policy: &str,
        scenario: Option<&str>,
        seeds: Option<Vec<u64>>,
        default_seeds: Vec<u64>,
    ) -> Result<(Scenario, Vec<u64>)> {
        let default = (vec!["single-crossing".to_string()], default_seeds);
        let (scenarios, seeds) = self.episodes(&[policy.to_string()], scenario.map(|s| vec![s.to_string()]), seeds, default)?;
        let [scenario] = &scenarios[..] else {
            return Err(Error::bad_input(format!("--policy {policy}: the session holds several scenarios; give --scenario")));
        };
        let mut resolved = self.resolve(std::slice::from_ref(scenario))?;
        if resolved.len() > 1 {
            let names: Vec<String> = resolved.iter().map(|s| s.source.clone()).collect();
            return Err(Error::bad_input(format!(
                "--scenario {scenario}: {} cases; name one, as FILE.xosc#CASE ({})",
                resolved.len(),
                names.join(", ")
            )));
        }
        Ok((resolved.remove(0), seeds))
    }

    /// The scenarios and seeds to run `policies` on: as given, else, when a policy is a
    /// replay, the episodes every replay session holds (within what was given), else
    /// `default`. Every scenario × seed must be held by every replay session; what is not
    /// is refused, naming it, before anything is written.
    pub fn episodes(
        &self,
        policies: &[String],
        scenarios: Option<Vec<String>>,
        seeds: Option<Vec<u64>>,
        default: (Vec<String>, Vec<u64>),
    ) -> Result<(Vec<String>, Vec<u64>)> {
        let mut recorded = Vec::new();
        for spec in policies {
            if let Some(file) = spec.strip_prefix("replay:") {
                recorded.push((spec, policy::Replay::load(Path::new(file))?));
            }
        }
        if recorded.is_empty() {
            return Ok((scenarios.unwrap_or(default.0), seeds.unwrap_or(default.1)));
        }
        let given = scenarios.is_some() || seeds.is_some();
        let names: Option<Vec<String>> =
            scenarios.as_ref().map(|v| v.iter().map(|s| Ok(self.catalog.resolve(s)?.name)).collect::<Result<_>>()).transpose()?;
        // The episodes every session holds, within what was given.
        let held_by_all = |(n, s): &(String, u64)| recorded.iter().all(|(_, r)| r.episodes().contains(&(n.clone(), *s)));
        let shared: Vec<(String, u64)> = recorded[0]
            .1
            .episodes()
            .into_iter()
            .filter(held_by_all)
            .filter(|(n, _)| names.as_ref().is_none_or(|g| g.contains(n)))
            .filter(|(_, s)| seeds.as_ref().is_none_or(|g| g.contains(s)))
            .collect();
        let mut axes: (Vec<String>, Vec<u64>) = (names.clone().unwrap_or_default(), seeds.clone().unwrap_or_default());
        for (n, s) in &shared {
            if names.is_none() && !axes.0.contains(n) {
                axes.0.push(n.clone());
            }
            if seeds.is_none() && !axes.1.contains(s) {
                axes.1.push(*s);
            }
        }
        for (spec, replay) in &recorded {
            let holds: Vec<String> = replay.episodes().iter().map(|(n, s)| format!("{n} seed {s}")).collect();
            let hint = if given {
                "leave out --scenario and the seeds to replay what it holds"
            } else {
                "the replay sessions do not hold one scenarios × seeds grid between them: give a --scenario and seeds they all hold"
            };
            if axes.0.is_empty() || axes.1.is_empty() {
                return Err(Error::bad_input(format!(
                    "--policy {spec}: no episode to replay (the session holds {}); {hint}",
                    holds.join(", ")
                )));
            }
            for (name, seed) in axes.0.iter().flat_map(|n| axes.1.iter().map(move |s| (n, s))) {
                if !replay.episodes().contains(&(name.clone(), *seed)) {
                    return Err(Error::bad_input(format!(
                        "--policy {spec}: the session holds no episode of {name} seed {seed} (it holds {}); {hint}",
                        holds.join(", ")
                    )));
                }
            }
        }
        // A scenario the catalogue does not have is named by the file it was read from.
        let specs = match scenarios {
            Some(given) => given,
            None => axes
                .0
                .iter()
                .map(|n| match self.catalog.resolve(n) {
                    Ok(_) => n.clone(),
                    Err(_) => recorded.iter().find_map(|(_, r)| r.source(n)).map_or_else(|| n.clone(), String::from),
                })
                .collect(),
        };
        Ok((specs, axes.1))
    }

    /// Apply the policy options to the config (before the prompts load: the layout and
    /// the model choose the prompts).
    pub fn options(&mut self, o: &PolicyOptions) {
        if let Some(spec) = &o.llm {
            self.config.llm.spec = spec.clone();
        }
        if o.no_cache {
            self.config.llm.cache = false;
        }
        if let Some(on) = o.prompt_cache {
            self.config.llm.params.prompt_cache = on;
        }
        if let Some(p) = o.pipeline {
            self.config.episode.pipeline = Some(p);
        }
        if let Some(n) = o.max_decisions {
            self.config.episode.max_decisions = Some(n);
        }
        if let Some(l) = &o.prompt_layout {
            self.config.episode.prompt_layout = Some(l.clone());
        }
    }
}

/// Start a run in `out`: files a killed earlier run left there (`stale`, and the folders
/// in `stale_dirs`) go, so nothing old is merged with the new; the response cache stays.
/// Then the manifest, unfinished, says what runs there.
pub fn start_run(out: &Path, manifest: &Manifest, stale: &[&str], stale_dirs: &[&str]) -> Result<()> {
    for f in stale {
        let _ = std::fs::remove_file(out.join(f));
    }
    for d in stale_dirs {
        let _ = std::fs::remove_dir_all(out.join(d));
    }
    save_manifest(manifest, out)
}

/// Write a shard's manifest into its folder.
pub fn save_manifest(m: &Manifest, out: &Path) -> Result<()> {
    m.write(out).with_context(|| format!("cannot write {}", out.join(MANIFEST).display()))
}

/// Open the bank in `dir`, or create an empty one there (curation stores into it).
pub fn curated_bank(dir: &Path, cfg: &MemoryConfig) -> Result<Bank> {
    let id = dir.file_name().map_or("curated".into(), |f| f.to_string_lossy().to_string());
    let prov = Provenance {
        how: "curate".into(),
        crosswalk_version: env!("CARGO_PKG_VERSION").into(),
        created_unix_ms: crosswalk_base::record::unix_ms(),
        ..Default::default()
    };
    Ok(Bank::open_or_create(dir, &id, &prov, cfg)?)
}

/// A grid's axis is a set: the first value given twice is refused, named (a condition's
/// episodes must be distinct seeds; the second run would overwrite the first's sessions).
pub fn distinct<T: PartialEq + std::fmt::Display>(flag: &str, values: &[T]) -> Result<()> {
    for (i, v) in values.iter().enumerate() {
        if values[..i].contains(v) {
            return Err(Error::bad_input(format!("{flag}: `{v}` is given twice; give each once")));
        }
    }
    Ok(())
}

/// Parse `--seed N`, `--seeds N` (1..=N) or `--seed-range A-B`; None when none is given.
pub fn seeds(one: Option<u64>, count: Option<u64>, range: Option<&str>) -> Result<Option<Vec<u64>>, BadInput> {
    match (one, count, range) {
        (None, None, None) => Ok(None),
        (Some(s), None, None) => Ok(Some(vec![s])),
        (None, Some(0), None) => Err(BadInput("--seeds must be at least 1".into())),
        (None, Some(n), None) => Ok(Some((1..=n).collect())),
        (None, None, Some(r)) => seed_range("--seed-range", r).map(Some),
        _ => Err(BadInput("give one of --seed, --seeds and --seed-range".into())),
    }
}

/// `A-B`, given as `flag`, as the seeds A..=B.
pub fn seed_range(flag: &str, r: &str) -> Result<Vec<u64>, BadInput> {
    let (a, b) = r.split_once('-').ok_or_else(|| BadInput(format!("{flag} `{r}`: expected A-B, e.g. 1001-1100")))?;
    let a: u64 = a.trim().parse().map_err(|_| BadInput(format!("{flag} `{r}`: `{a}` is not a seed")))?;
    let b: u64 = b.trim().parse().map_err(|_| BadInput(format!("{flag} `{r}`: `{b}` is not a seed")))?;
    if a > b {
        return Err(BadInput(format!("{flag} `{r}`: {a} is above {b}")));
    }
    Ok((a..=b).collect())
}
