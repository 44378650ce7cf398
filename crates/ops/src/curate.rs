//! The live curation session: a worker thread runs the episodes on the simulator and stops
//! at each decision step ([`runner`]); the front — the terminal screen, or a scripted
//! operator with no terminal — gives the verdicts; accepted entries are stored into the
//! bank, durably before the screen says so ([`Effector`]).

use super::setup::{curated_bank, PolicyOptions, Setup};
use crosswalk_base::error::{Error, Result};
use crosswalk_base::prompt::PromptSet;
use crosswalk_curation::effects::{Back, Effector, Reply};
use crosswalk_curation::{runner, AutoDriver, Curation, Event, PauseRule, Screen};
use crosswalk_decision::config::Config;
use crosswalk_decision::policy;
use crosswalk_llm::LlmClient;
use crosswalk_sim::scenario::Scenario;
use crosswalk_sim::Simulator;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

/// What a live session runs.
pub struct LiveOptions {
    pub config: Config,
    pub prompts: PromptSet,
    pub scenario: Scenario,
    pub seeds: Vec<u64>,
    /// The policy's spec, and the model server's client for `llm`.
    pub policy: String,
    pub client: Option<Arc<LlmClient>>,
    /// The bank to store into (created if missing).
    pub bank: PathBuf,
    /// Entries wanted, shown against the bank size.
    pub target: Option<usize>,
    pub pause: PauseRule,
    /// Where the sessions (decisions and verdicts) are written.
    pub sessions: PathBuf,
}

/// Who gives the verdicts.
pub enum Front {
    /// The operator's screen (the terminal's, handed in by the binary).
    Screen(Box<dyn Screen>),
    /// An operator who answers every pause alike, with no terminal; the session ends when
    /// the episodes do.
    Scripted(AutoDriver),
}

/// Opens the simulator, on the worker thread (which owns it, and stops it when done).
pub type Launch = Box<dyn FnOnce() -> Result<Box<dyn Simulator>> + Send>;

/// The bank after the session.
#[derive(Debug, Clone, PartialEq)]
pub struct LiveReport {
    pub bank_id: String,
    pub entries: usize,
    pub bank: PathBuf,
    /// The keys a scripted operator pressed (None: the terminal's operator).
    pub keys: Option<usize>,
    /// The episodes the session was given (a target may end it sooner).
    pub episodes: usize,
}

/// A curation session as the command gives it: what to drive, with what, and who answers.
pub struct CurateOptions {
    /// A catalogue name, a TOML file or an OpenSCENARIO case (`FILE.xosc#CASE`); None:
    /// single-crossing, or a replay's own.
    pub scenario: Option<String>,
    pub policy: String,
    /// None: seed 1 (with a target, seeds from 1 until it is met), or a replay's own.
    pub seeds: Option<Vec<u64>>,
    /// The model server and the bank the examples come from; the session is never
    /// pipelined (each pause shows the step's own proposal).
    pub policy_options: PolicyOptions,
    pub bank: PathBuf,
    pub target: Option<usize>,
    pub pause: PauseRule,
    pub sessions: PathBuf,
    /// Who answers: the operator's screen, or a scripted operator in its place.
    pub front: Front,
}

/// Set up and run a curation session on live episodes, each on a SUMO of its own.
pub fn run(mut setup: Setup, o: CurateOptions) -> Result<LiveReport> {
    let default_seeds = if o.target.is_some() { (1..=10_000).collect() } else { vec![1] };
    let (scenario, seeds) = setup.one_scenario(&o.policy, o.scenario.as_deref(), o.seeds.clone(), default_seeds)?;
    let policies = std::slice::from_ref(&o.policy);
    let options = PolicyOptions { pipeline: Some(false), ..o.policy_options.clone() };
    let connection = setup.policies(policies, &options)?;
    let (sim, net) = (setup.sim(), setup.net_dir());
    let launch: Launch = Box::new(move || Ok(crosswalk_sim::launch_apart(&sim, &net)?));
    let session = LiveOptions {
        prompts: setup.prompts()?,
        config: setup.config,
        scenario,
        seeds,
        policy: o.policy.clone(),
        client: connection.as_ref().map(|c| c.client.clone()),
        bank: o.bank,
        target: o.target,
        pause: o.pause,
        sessions: o.sessions,
    };
    let report = live(session, launch, o.front);
    drop(connection);
    report
}

/// How the worker ended: Ok, or the message it stopped with (and whether it was a bug).
type WorkerEnd = std::result::Result<(), (String, bool)>;

/// Run the live session until the operator quits (terminal) or the episodes end
/// (scripted). A worker that stops on an error says so on the screen; a scripted session
/// returns it. A panic in the worker ends the session with a message; the bank keeps every
/// entry stored before it.
pub fn live(o: LiveOptions, launch: Launch, front: Front) -> Result<LiveReport> {
    let episodes = o.seeds.len();
    let bank = curated_bank(&o.bank, &o.config.memory)?;
    let mut app = Curation::live(crosswalk_base::world::Road::reference(), o.pause, Some(bank.bank_id.clone()), bank.live_len(), o.target);
    // The screen stores and pauses under the key the bank retrieves with.
    app.memory = o.config.memory.clone();
    app.unsure_below = o.config.llm.unsure_below;
    let bank = Arc::new(Mutex::new(bank));
    let (wtx, wrx) = std::sync::mpsc::channel();
    let effector = Effector { worker: Some(wtx), bank: Some(bank.clone()), ..Effector::default() };
    let spec = runner::RunnerSpec { config: o.config, prompts: o.prompts, scenario: o.scenario, seeds: o.seeds, sessions_dir: o.sessions };
    let (policy_spec, client, worker_bank) = (o.policy, o.client, bank.clone());
    let work = move |back: Back| -> WorkerEnd {
        let send = |ev| back(Reply::Event(ev));
        let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| -> Result<()> {
            let mut policy = policy::from_spec(&policy_spec, client.as_ref())?;
            let mut sim = launch()?;
            Ok(runner::run(spec, sim.as_mut(), policy.as_mut(), Some(worker_bank), wrx, &send)?)
        }));
        let end = match result {
            Ok(Ok(())) => Ok(()),
            Ok(Err(e)) => Err((e.to_string(), false)),
            Err(panic) => {
                let what = panic.downcast_ref::<&str>().map(|s| s.to_string()).or_else(|| panic.downcast_ref::<String>().cloned());
                Err((format!("the curation worker stopped on a bug: {}", what.unwrap_or_else(|| "a panic".into())), true))
            }
        };
        if let Err((message, _)) = &end {
            send(Event::Failed(message.clone()));
        }
        end
    };
    let (end, keys) = match front {
        Front::Screen(screen) => (on_screen(app, effector, screen, work)?, None),
        Front::Scripted(auto) => {
            let (end, keys) = scripted(app, effector, auto, work);
            (end, Some(keys))
        }
    };
    // The bank's entries are on disk whatever the worker did; a lock a panic poisoned
    // still reads.
    let b = bank.lock().unwrap_or_else(|p| p.into_inner());
    let report = LiveReport { bank_id: b.bank_id.clone(), entries: b.live_len(), bank: b.path.clone(), keys, episodes };
    match end {
        Err((message, _)) => Err(Error::failure(message)),
        Ok(()) => Ok(report),
    }
}

/// The operator's screen; the worker's errors are shown there (only a bug ends the
/// command with an error).
fn on_screen(
    app: Curation,
    effector: Effector,
    screen: Box<dyn Screen>,
    work: impl FnOnce(Back) -> WorkerEnd + Send + 'static,
) -> Result<WorkerEnd> {
    let worker = std::thread::spawn({
        let back = screen.back();
        move || work(back)
    });
    screen.run(app, effector)?;
    let end = join(worker);
    Ok(end.or_else(|(m, bug)| if bug { Err((m, bug)) } else { Ok(()) }))
}

/// No terminal: every pause answered by `auto`, effects performed at once, until the
/// episodes end or the worker stops; with the keys it pressed.
fn scripted(
    mut app: Curation,
    mut effector: Effector,
    auto: AutoDriver,
    work: impl FnOnce(Back) -> WorkerEnd + Send + 'static,
) -> (WorkerEnd, usize) {
    let mut keys = 0;
    let (tx, rx) = std::sync::mpsc::channel::<Reply>();
    let back: Back = Arc::new(move |r| {
        let _ = tx.send(r);
    });
    let worker = std::thread::spawn({
        let back = back.clone();
        move || work(back)
    });
    let at_once = |job: Box<dyn FnOnce() + Send>| job();
    while let Ok(reply) = rx.recv() {
        match reply {
            Reply::Verdict(v) => effector.record(v, &back),
            Reply::Event(ev) => {
                let last = matches!(ev, Event::AllDone | Event::Failed(_));
                let mut fx = app.handle(ev);
                keys += auto.respond(&mut app, &mut fx) as usize;
                if app.paused {
                    // A verdict that only opens a mode (edit, label, help) never resumes.
                    effector.stop();
                    let _ = worker.join();
                    let message = format!("the scripted operator's {:?} leaves the step paused; use accept, reject or skip", auto.verdict);
                    return (Err((message, false)), keys);
                }
                if !effector.perform(fx, &app, &back, &at_once) || last {
                    break;
                }
            }
        }
    }
    effector.stop();
    (join(worker), keys)
}

/// The worker's end; a panic that escaped its own catch is a bug too.
fn join(worker: std::thread::JoinHandle<WorkerEnd>) -> WorkerEnd {
    worker.join().unwrap_or_else(|_| Err(("the curation worker stopped on a bug".into(), true)))
}
