//! The bank commands: create, import, export, inspect, edit and build memory banks. Each
//! writes what it has to say to `out`. Reading commands open a bank to read only, so a
//! bank on a read-only mount or a full disk still lists, exports and shows.

use super::setup::{PolicyOptions, Setup};
use crosswalk_base::error::{Context, Error, Result};
use crosswalk_batch::batch::build::{build, BuildSpec};
use crosswalk_batch::review::{self, EntryUse};
use crosswalk_decision::policy;
use crosswalk_memory::jsonl::{self, Provenance};
use crosswalk_memory::{Bank, MemoryConfig};
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Who teaches `bank build`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Teacher {
    /// The rule-based expert.
    Expert,
    /// The model server (`--llm`, or the config's `[llm] spec`).
    Llm,
}

impl Teacher {
    /// Its policy spec.
    pub fn spec(self) -> &'static str {
        match self {
            Teacher::Expert => "expert",
            Teacher::Llm => "llm",
        }
    }
}

/// The order of `bank list`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum SortBy {
    /// By entry id.
    Id,
    /// Most retrieved in failed or near-miss episodes first (needs --results).
    Failures,
}

/// An empty bank in `dir`, with `id` (default: the folder's name).
pub fn create(dir: &Path, id: Option<&str>, cfg: &MemoryConfig, out: &mut dyn Write) -> Result<()> {
    let id = id.map_or_else(|| dir.file_name().map_or("bank".into(), |f| f.to_string_lossy().to_string()), str::to_string);
    let prov = Provenance {
        how: "new".into(),
        crosswalk_version: env!("CARGO_PKG_VERSION").into(),
        created_unix_ms: crosswalk_base::record::unix_ms(),
        ..Provenance::default()
    };
    Bank::create(dir, &id, &prov, cfg)?;
    writeln!(out, "created bank `{id}` in {}", dir.display())?;
    Ok(())
}

/// Every line of a JSONL bank file checked, then all entries stored at once or none (the
/// bank is created if missing).
pub fn import(file: &Path, bank: &Path, cfg: &MemoryConfig, out: &mut dyn Write) -> Result<()> {
    let (header, entries) = jsonl::read(file)?;
    let prov = Provenance { how: format!("import of {}", file.display()), ..header.provenance.clone() };
    let mut b = Bank::open_or_create(bank, &header.bank_id, &prov, cfg)?;
    b.import(&entries).with_context(|| format!("importing {} into {}", file.display(), bank.display()))?;
    writeln!(out, "imported {} entries from {} into {} (now {})", entries.len(), file.display(), bank.display(), b.len())?;
    Ok(())
}

/// The bank as JSONL: into `file`, or onto `out`.
/// Write a bank (a folder, with its removed entries' history; or a JSONL file) as JSONL,
/// without the entries recorded on the scenarios in `without`.
pub fn export(bank: &Path, file: Option<&Path>, without: &[String], cfg: &MemoryConfig, out: &mut dyn Write) -> Result<()> {
    let (mut header, mut entries) = if bank.is_file() {
        jsonl::read(bank)?
    } else {
        let b = Bank::open_read(bank, cfg)?;
        (b.header(), b.entries()?)
    };
    let how = header.provenance.how.clone();
    header.provenance.how = format!("export of {} ({how})", bank.display());
    if !without.is_empty() {
        let known: std::collections::BTreeSet<&str> = entries.iter().map(|e| e.scenario.as_str()).collect();
        if let Some(s) = without.iter().find(|s| !known.contains(s.as_str())) {
            let list = known.into_iter().collect::<Vec<_>>().join(", ");
            return Err(Error::bad_input(format!(
                "--without-scenario {s}: no entry of {} was recorded on it (its scenarios: {list})",
                bank.display()
            )));
        }
        let before = entries.len();
        entries.retain(|e| !without.contains(&e.scenario));
        header.provenance.how =
            format!("export of {} without {} ({} of {before} entries; {how})", bank.display(), without.join(", "), entries.len());
        header.bank_id = format!("{}-without-{}", header.bank_id, without.join("-"));
    }
    header.entries = Some(entries.len());
    match file {
        Some(path) => {
            jsonl::write(path, &header, &entries).with_context(|| format!("cannot write {}", path.display()))?;
            writeln!(out, "exported {} entries to {}", entries.len(), path.display())?;
        }
        None => {
            let tmp = tempfile::NamedTempFile::new()?;
            jsonl::write(tmp.path(), &header, &entries)?;
            out.write_all(&std::fs::read(tmp.path())?)?;
        }
    }
    Ok(())
}

/// Entries by label, action and scenario; with `results`, how often each was retrieved in
/// that batch and in how many failed or near-miss episodes.
pub fn stats(bank: &Path, json: bool, results: Option<&Path>, cfg: &MemoryConfig, out: &mut dyn Write) -> Result<()> {
    let s = Bank::open_read(bank, cfg)?.stats()?;
    let uses = results.map(review::retrieval).transpose()?;
    if json {
        let mut v = serde_json::to_value(&s)?;
        if let (Some(uses), Some(dir)) = (&uses, results) {
            v["retrieval"] = serde_json::json!({ "results": dir.display().to_string(), "entries": uses });
        }
        writeln!(out, "{}", serde_json::to_string_pretty(&v)?)?;
        return Ok(());
    }
    writeln!(out, "bank {} ({}): {} entries, {} retrievable, {} removed", s.bank_id, bank.display(), s.entries, s.retrievable, s.removed)?;
    for (name, counts) in [("label", &s.by_label), ("action", &s.by_action), ("scenario", &s.by_scenario)] {
        let parts: Vec<String> = counts.iter().map(|(k, v)| format!("{k} {v}")).collect();
        writeln!(out, "  {name}: {}", parts.join(", "))?;
    }
    writeln!(out, "  content hash: {}", s.content_hash)?;
    if let (Some(uses), Some(dir)) = (&uses, results) {
        retrieval(uses, dir, out)?;
    }
    Ok(())
}

/// The retrieval accounting, most failed episodes first.
fn retrieval(uses: &[EntryUse], dir: &Path, out: &mut dyn Write) -> std::io::Result<()> {
    let flagged = uses.iter().filter(|u| u.flagged).count();
    writeln!(
        out,
        "  retrieval in {}: {} entries retrieved; {flagged} flagged (retrieved in two or more failed or near-miss episodes, and in more of those than good ones)",
        dir.display(),
        uses.len()
    )?;
    writeln!(out, "    {:<22} {:>9} {:>8} {:>15}", "entry", "retrieved", "episodes", "failed/near miss")?;
    for u in uses {
        let flag = if u.flagged { "  ! mostly in failures" } else { "" };
        writeln!(out, "    {:<22} {:>9} {:>8} {:>15}{flag}", u.id, u.retrieved, u.episodes, u.failed_episodes)?;
    }
    Ok(())
}

/// What `bank list` shows.
pub struct ListOptions<'a> {
    /// Include removed entries.
    pub all: bool,
    pub sort: SortBy,
    /// A batch's results folder: each entry's retrieval counts.
    pub results: Option<&'a Path>,
    /// One JSON object a line instead of a table row.
    pub json: bool,
}

/// One line per entry.
pub fn list(bank: &Path, o: &ListOptions, cfg: &MemoryConfig, out: &mut dyn Write) -> Result<()> {
    let b = Bank::open_read(bank, cfg)?;
    let mut entries = b.entries()?;
    let uses: BTreeMap<String, EntryUse> = match (o.sort, o.results) {
        (SortBy::Failures, None) => return Err(Error::bad_input("--sort failures needs --results DIR (a batch's results folder)")),
        (_, Some(dir)) => review::retrieval(dir)?.into_iter().map(|u| (u.id.clone(), u)).collect(),
        (_, None) => BTreeMap::new(),
    };
    if o.sort == SortBy::Failures {
        let key = |id: &str| uses.get(id).map_or((0, 0), |u| (u.failed_episodes, u.retrieved));
        entries.sort_by(|a, b| key(&b.id).cmp(&key(&a.id)).then(a.id.cmp(&b.id)));
    }
    let never = EntryUse::default();
    for e in entries.iter().filter(|e| o.all || !e.is_deleted()) {
        let r = e.current();
        if o.json {
            let mut v = serde_json::json!({
                "id": e.id, "action": r.action.name(), "label": r.label.name(), "scenario": e.scenario, "seed": e.seed,
                "step": e.step, "removed": e.is_deleted(), "revision": r.rev, "reasoning": r.reasoning,
            });
            if let Some(u) = uses.get(&e.id).or(o.results.map(|_| &never)) {
                v["retrieval"] = serde_json::json!({ "retrieved": u.retrieved, "episodes": u.episodes, "failed_episodes": u.failed_episodes, "flagged": u.flagged });
            }
            writeln!(out, "{v}")?;
            continue;
        }
        let first: String = r.reasoning.lines().next().unwrap_or("").chars().filter(|c| !c.is_control()).take(70).collect();
        // With --results, every entry has the columns (never retrieved: zeros).
        let usage = match uses.get(&e.id).or(o.results.map(|_| &never)) {
            Some(u) => {
                let flag = if u.flagged { " !" } else { "  " };
                format!("{:>4}× {:>3}/{:<3} failed{flag} ", u.retrieved, u.failed_episodes, u.episodes)
            }
            None => String::new(),
        };
        let removed = if e.is_deleted() { " [removed]" } else { "" };
        writeln!(
            out,
            "{:<22} {usage}{:<10} {:<9} {:<17} seed {:<5} step {:<4} {first}{removed}",
            e.id,
            r.action.name(),
            r.label.name(),
            e.scenario,
            e.seed,
            e.step
        )?;
    }
    Ok(())
}

/// One entry in full, with its revisions.
/// One entry with its revisions: indented JSON, or one line with `json`.
pub fn show(bank: &Path, id: &str, json: bool, cfg: &MemoryConfig, out: &mut dyn Write) -> Result<()> {
    let e = Bank::open_read(bank, cfg)?.get(id)?;
    let text = if json { serde_json::to_string(&e)? } else { serde_json::to_string_pretty(&e)? };
    writeln!(out, "{text}")?;
    Ok(())
}

/// Remove an entry (a tombstone revision).
pub fn remove(bank: &Path, id: &str, cfg: &MemoryConfig, out: &mut dyn Write) -> Result<()> {
    match Bank::open(bank, cfg)?.remove(id)? {
        (_, true) => writeln!(out, "removed {id} (undo with `crosswalk bank undo {id} --bank {}`)", bank.display())?,
        (_, false) => writeln!(out, "{id} was already removed; nothing changed (`crosswalk bank undo {id}` restores it)")?,
    }
    Ok(())
}

/// Step an entry back one revision.
pub fn undo(bank: &Path, id: &str, cfg: &MemoryConfig, out: &mut dyn Write) -> Result<()> {
    let e = Bank::open(bank, cfg)?.undo(id)?;
    let removed = if e.is_deleted() { ", removed" } else { "" };
    writeln!(out, "{id}: now revision {} ({}){removed}", e.current().rev, e.current().change)?;
    Ok(())
}

/// Synthetic entries (benchmarks, durability tests).
pub struct SynthOptions {
    pub count: usize,
    /// Print each id once it is durable.
    pub ack: bool,
    /// One flush at the end instead of one per entry.
    pub bulk: bool,
    pub seed: u64,
}

pub fn synth(bank: &Path, o: &SynthOptions, cfg: &MemoryConfig, out: &mut dyn Write) -> Result<()> {
    let mut b = Bank::open_or_create(bank, "synthetic", &Provenance { how: "synthetic".into(), ..Provenance::default() }, cfg)?;
    let ids = b.len() as u64..b.len() as u64 + o.count as u64;
    if o.bulk {
        // Made and written 10 000 at a time: a million entries never sit in memory at once.
        let mut chunk = Vec::with_capacity(10_000);
        for i in ids {
            chunk.push(crosswalk_memory::synthetic(i, o.seed, cfg));
            if chunk.len() == 10_000 {
                b.insert_unsynced_batch(&chunk)?;
                chunk.clear();
            }
        }
        b.insert_unsynced_batch(&chunk)?;
        b.flush()?;
        writeln!(out, "{} entries in {}", b.len(), bank.display())?;
        return Ok(());
    }
    for i in ids {
        let e = crosswalk_memory::synthetic(i, o.seed, cfg);
        b.insert(&e)?;
        if o.ack {
            writeln!(out, "ok {}", e.id)?;
            out.flush()?;
        }
    }
    Ok(())
}

/// What `bank build` collects.
pub struct BuildOptions {
    /// Scenario names or TOML paths, or `all`.
    pub scenario: String,
    pub target: usize,
    pub teacher: Teacher,
    /// The teacher's seeds.
    pub seeds: Vec<u64>,
    /// The JSONL file to write.
    pub out: PathBuf,
    pub id: Option<String>,
    /// Also import the result into this bank directory.
    pub bank: Option<PathBuf>,
    pub per_episode: usize,
    /// The student's seeds (none: no student round).
    pub student_seeds: Vec<u64>,
    pub corrections: Option<usize>,
    /// The model server of the llm teacher.
    pub model: PolicyOptions,
}

/// Build a bank from a teacher's successful decisions on real SUMO; `progress` hears
/// (entries so far, a note).
pub fn build_bank(mut setup: Setup, o: &BuildOptions, progress: &mut dyn FnMut(usize, &str), out: &mut dyn Write) -> Result<()> {
    let names: Vec<String> =
        if o.scenario == "all" { setup.catalog.names() } else { o.scenario.split(',').map(|s| s.trim().to_string()).collect() };
    let scenarios: Vec<crosswalk_sim::scenario::Scenario> = names.iter().map(|n| setup.catalog.resolve(n)).collect::<Result<_, _>>()?;
    if scenarios.is_empty() {
        return Err(Error::bad_input(format!("--scenario {}: no scenario named", o.scenario)));
    }
    let (seeds, student) = (&o.seeds, &o.student_seeds);
    if seeds.is_empty() {
        return Err(Error::bad_input("bank build: give the teacher's seeds (--seed-range A-B, --seeds N or --seed N)"));
    }
    if !student.is_empty() && o.teacher != Teacher::Expert {
        return Err(Error::bad_input("--student-seeds: the student is corrected by the expert; not with --teacher llm"));
    }
    let prompts = setup.prompts()?;
    let teacher = o.teacher.spec().to_string();
    let connection = setup.policies(std::slice::from_ref(&teacher), &PolicyOptions { pipeline: Some(false), ..o.model.clone() })?;
    let mut policy = policy::from_spec(&teacher, connection.as_ref().map(|c| &c.client))?;
    let mut sim = setup.launch(false)?;
    let id = o.id.clone().unwrap_or_else(|| if scenarios.len() == 1 { scenarios[0].name.clone() } else { "scenes".into() });
    let student_arg = match (student.first(), student.last()) {
        (Some(a), Some(b)) => format!(" --student-seeds {a}-{b}"),
        _ => String::new(),
    } + &o.corrections.map(|c| format!(" --corrections {c}")).unwrap_or_default();
    let command = format!(
        "crosswalk bank build --scenario {} --target {} --teacher {teacher} --seed-range {}-{} --per-episode {}{student_arg} --output {}",
        o.scenario,
        o.target,
        seeds[0],
        seeds[seeds.len() - 1],
        o.per_episode,
        o.out.display()
    );
    let spec = BuildSpec {
        bank_id: &id,
        scenarios: &scenarios,
        seeds,
        target: o.target,
        teacher: &teacher,
        command: &command,
        per_episode: o.per_episode,
        student_seeds: student,
        corrections: o.corrections,
        now_ms: crosswalk_base::record::unix_ms(),
    };
    let (header, entries, rep) =
        build(&spec, &setup.config, &prompts, &mut sim, policy.as_mut(), &mut |n, s| progress(n, &format!("{s} seeds")))?;
    jsonl::write(&o.out, &header, &entries).with_context(|| format!("cannot write {}", o.out.display()))?;
    writeln!(
        out,
        "{} entries from {} seeds ({} successful episodes, {} candidate steps, {} near-duplicates dropped) -> {}",
        entries.len(),
        rep.seeds_used,
        rep.successful,
        rep.candidates,
        rep.duplicates,
        o.out.display()
    )?;
    if rep.corrections > 0 {
        writeln!(out, "  {} of them from the student's episodes, where the expert would have acted otherwise", rep.corrections)?;
    }
    if rep.per_scenario.len() > 1 {
        let parts: Vec<String> = rep.per_scenario.iter().map(|(n, k)| format!("{n} {k}")).collect();
        writeln!(out, "  per scenario: {}", parts.join(", "))?;
    }
    if let Some(dir) = &o.bank {
        import(&o.out, dir, &setup.config.memory, out)?;
    }
    Ok(())
}

/// A bank's header and live entries, from a JSONL file or a bank folder.
pub fn load_entries(path: &Path, cfg: &MemoryConfig) -> Result<(jsonl::Header, Vec<crosswalk_memory::Entry>)> {
    if path.is_file() {
        return Ok(jsonl::read(path)?);
    }
    if path.is_dir() {
        let b = Bank::open_read(path, cfg)?;
        let entries = b.entries()?.into_iter().filter(|e| !e.is_deleted()).collect();
        return Ok((b.header(), entries));
    }
    Err(Error::bad_input(format!("--bank {}: no such bank folder or JSONL file", path.display())))
}

/// What `bank check` weighs entries with.
pub struct CheckOptions<'a> {
    /// A batch's results folder: entries its episodes never retrieved are listed.
    pub results: Option<&'a Path>,
    pub json: bool,
    /// An entry is contradicted when its neighbours want a speed this far off its label, m/s.
    pub threshold: f64,
    /// What one action changes the target speed by, m/s.
    pub step: f64,
}

/// The suspect entries of a bank, with their reasons; a summary line on stderr's behalf
/// goes to `out` after them (not with --json).
pub fn check(bank: &Path, o: &CheckOptions, cfg: &MemoryConfig, out: &mut dyn Write) -> Result<usize> {
    use crosswalk_memory::audit::{leave_one_out, near_duplicates, Reason};
    let (_, entries) = load_entries(bank, cfg)?;
    let loo = leave_one_out(&entries, cfg, o.step, o.threshold);
    let mut reasons: BTreeMap<String, Vec<Reason>> = BTreeMap::new();
    let (contradicted, duplicates) = (loo.contradicted.len(), near_duplicates(&entries, cfg, o.step));
    for (id, r) in loo.contradicted.iter().cloned().chain(duplicates.iter().cloned()) {
        reasons.entry(id).or_default().push(r);
    }
    let mut against_expert = 0;
    for e in &entries {
        let expert = expert_on(&e.features);
        // Past a lead, the room the key holds is gaps without the speeds of the vehicles
        // that bound them, and those speeds decide whether a gap holds while a change takes.
        // So where the expert would change lanes but the entry keeps its lane or changes to
        // the other side (the expert takes the left lane when both hold as far as the key
        // says), or where the entry changes into a lane with a vehicle in it and the expert
        // would not, the key cannot tell them apart. Whether the lane exists, and whether a
        // change is under way (the heading), it holds.
        use crosswalk_base::observe::key::ROOM;
        use crosswalk_memory::vote::{rooms, side};
        let bounded = |a| {
            side(a).is_some_and(|s| {
                let r = rooms(&e.features)[s];
                r.ahead > 0.0 && (r.ahead < ROOM || r.behind < ROOM)
            })
        };
        let undecidable = e.features.lead.is_some() && (expert.is_turn() || bounded(e.current().action));
        if expert != e.current().action && !undecidable {
            reasons.entry(e.id.clone()).or_default().push(Reason::ExpertDisagrees { expert });
            against_expert += 1;
        }
    }
    let mut unused = 0;
    if let Some(dir) = o.results {
        let uses = review::retrieval(dir)?;
        let seen: std::collections::HashSet<&str> = uses.iter().filter(|u| u.retrieved > 0).map(|u| u.id.as_str()).collect();
        for e in entries.iter().filter(|e| !seen.contains(e.id.as_str())) {
            reasons.entry(e.id.clone()).or_default().push(Reason::NeverRetrieved);
            unused += 1;
        }
    }
    // In the bank's order.
    for e in entries.iter().filter(|e| reasons.contains_key(&e.id)) {
        let rs = &reasons[&e.id];
        if o.json {
            writeln!(out, "{}", serde_json::json!({ "id": e.id, "action": e.current().action.name(), "reasons": rs }))?;
        } else {
            let said: Vec<String> = rs.iter().map(Reason::describe).collect();
            writeln!(out, "{}  {} at {:.1} m/s: {}", e.id, e.current().action.name(), e.features.v_ego, said.join("; "))?;
        }
    }
    if !o.json {
        writeln!(
            out,
            "{} of {} entries suspect: {contradicted} contradicted by their neighbours, {against_expert} by the expert, {} near-duplicates{}; leave-one-out agreement {:.1} % ({} key, k = {})",
            reasons.len(),
            entries.len(),
            duplicates.len(),
            if o.results.is_some() { format!(", {unused} never retrieved") } else { String::new() },
            100.0 * loo.agreement(),
            cfg.key.name(),
            cfg.k
        )?;
    }
    Ok(reasons.len())
}

/// What the expert does in the scene an entry's key describes: the ego in the middle lane
/// at the entry's speed, the key's pedestrians, sight-blocking vehicle and lead where the
/// key puts them (the others it only counts are left out, and a parked car on the side of
/// the pedestrian). What an entry keeps is all the expert can read of it.
pub fn expert_on(f: &crosswalk_base::observe::Features) -> crosswalk_base::action::Action {
    use crosswalk_base::observe::{Phase, TTC_CAP};
    use crosswalk_base::world::{Ego, Parked, Pedestrian, Road, Vehicle};
    let road = Road::reference();
    let heading = f.lead.map_or(0.0, |l| l.heading);
    let ego = Ego { x: 50.0, y: 0.0, heading, speed: f.v_ego, accel: 0.0, length: 4.5, width: 1.8 };
    let front = ego.x + ego.length / 2.0;
    let walker = |id: &str, phase: Phase, dx: f64, dy: f64, toward: f64| {
        let crossing = !matches!(phase, Phase::Along | Phase::Waiting);
        let vy = if dy.abs() < 1e-9 { toward } else { -dy.signum() * toward };
        let vx = if phase == Phase::Along { 1.2 } else { 0.0 };
        Pedestrian { id: id.into(), x: front + dx, y: ego.y + dy, vx, vy, radius: 0.25, crossing, from_y: None }
    };
    let mut pedestrians = Vec::new();
    if let Some(phase) = f.phase {
        pedestrians.push(walker("ped0", phase, f.dx, f.dy, f.v_ped));
    }
    if let Some(q) = f.second {
        pedestrians.push(walker("ped1", q.phase, q.dx, q.dy, q.v_ped));
    }
    let parked: Vec<Parked> = f
        .occluder
        .map(|o| {
            let side = if f.phase.is_some() && f.dy > 0.0 { 1.0 } else { -1.0 };
            Parked { id: "parked0".into(), x: front + o.ahead + 2.25, y: side * (o.gap + 1.8), length: 4.5, width: 1.8 }
        })
        .into_iter()
        .collect();
    let vehicle = |id: String, x: f64, y: f64, speed: f64| Vehicle { id, x, y, heading: 0.0, speed, lane: 2, length: 5.0, width: 1.8 };
    let reach = (ego.length + 5.0) / 2.0;
    let mut vehicles = Vec::new();
    if let Some(l) = f.lead {
        vehicles.push(vehicle("veh0".into(), ego.x + l.gap + reach, ego.y, (f.v_ego - l.closing).max(0.0)));
        // The room in the adjacent lanes, bounded by vehicles as fast as the ego (the key
        // holds their gaps, not their speeds).
        use crosswalk_base::observe::key::{LANE_WIDTH, ROOM};
        for (side, r) in [(1.0, l.left), (-1.0, l.right)] {
            let y = ego.y + side * LANE_WIDTH;
            if r.ahead <= 0.0 && r.behind <= 0.0 {
                vehicles.push(vehicle(format!("beside{side}"), ego.x, y, f.v_ego));
                continue;
            }
            if r.ahead < ROOM {
                vehicles.push(vehicle(format!("ahead{side}"), ego.x + r.ahead + reach, y, f.v_ego));
            }
            if r.behind < ROOM {
                vehicles.push(vehicle(format!("behind{side}"), ego.x - r.behind - reach, y, f.v_ego));
            }
        }
    }
    let obs = crosswalk_base::observe::observe(&crosswalk_base::observe::ObserveInput {
        step: 0,
        time: 0.0,
        ego: &ego,
        ego_lane: 2,
        speed_limit: 13.89,
        perception_range: 60.0 + TTC_CAP,
        pedestrians: &pedestrians,
        vehicles: &vehicles,
        parked: &parked,
        carriageway: None,
    });
    crosswalk_decision::policy::Expert::default().choose(&obs, &road).0
}

/// Hart's condensation of a bank into `output`: the entries that still decide the whole
/// bank's as labelled, with provenance; prints the sizes and the agreements.
pub fn condense(bank: &Path, output: &Path, step: f64, command: &str, cfg: &MemoryConfig, out: &mut dyn Write) -> Result<()> {
    use crosswalk_memory::audit;
    let (mut header, entries) = load_entries(bank, cfg)?;
    if entries.is_empty() {
        return Err(Error::bad_input(format!("--bank {}: holds no entry to condense", bank.display())));
    }
    let kept: Vec<crosswalk_memory::Entry> = audit::condense(&entries, cfg, step).into_iter().map(|i| entries[i].clone()).collect();
    let whole = audit::leave_one_out(&entries, cfg, step, f64::INFINITY);
    let by_kept = audit::agreement_with(&kept, &entries, cfg, step);
    header.bank_id = format!("{}-condensed", header.bank_id);
    header.entries = Some(kept.len());
    header.provenance = Provenance {
        how: format!("condense (Hart, {} key, k = {}) of {} ({})", cfg.key.name(), cfg.k, bank.display(), header.provenance.how),
        command: command.to_string(),
        crosswalk_version: env!("CARGO_PKG_VERSION").into(),
        created_unix_ms: crosswalk_base::record::unix_ms(),
        ..header.provenance
    };
    jsonl::write(output, &header, &kept).with_context(|| format!("cannot write {}", output.display()))?;
    let pct = |k: usize| 100.0 * k as f64 / entries.len() as f64;
    writeln!(out, "kept {} of {} entries into {}", kept.len(), entries.len(), output.display())?;
    writeln!(
        out,
        "decided as labelled: by the whole bank without each entry (leave-one-out) {:.1} %; by the kept entries, all {} {:.1} %",
        pct(whole.agree),
        entries.len(),
        pct(by_kept)
    )?;
    Ok(())
}
