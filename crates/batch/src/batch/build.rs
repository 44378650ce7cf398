//! `bank build`: a bank made reproducibly from a teacher's own successful decisions on the
//! real simulator. Keeps the decision steps of episodes that finished without a collision
//! or a near miss that have something to remember under the memory key (the scene key:
//! a pedestrian, a sight-blocking vehicle or a lead ahead; the paper key: a pedestrian
//! crossing ahead), drops near-duplicate vectors, stops at the target.

use crosswalk_base::error::{Classify, Kind};
use crosswalk_base::metrics::Outcome;
use crosswalk_base::prompt::{PromptError, PromptSet};
use crosswalk_decision::config::Config;
use crosswalk_decision::episode::{run_episode, EpisodeError, RunContext};
use crosswalk_decision::policy::Policy;
use crosswalk_decision::session::{MemoryRecorder, Record};
use crosswalk_memory::entry::{Entry, Label, NewEntry, Source};
use crosswalk_memory::jsonl::{Header, Provenance, BANK_SCHEMA_VERSION};
use crosswalk_sim::scenario::Scenario;
use crosswalk_sim::Simulator;

pub struct BuildSpec<'a> {
    pub bank_id: &'a str,
    /// Each scenario gives `target` entries, from the same seeds.
    pub scenarios: &'a [Scenario],
    pub seeds: &'a [u64],
    pub target: usize,
    pub teacher: &'a str,
    pub command: &'a str,
    /// At most this many entries from one episode, so the bank covers many situations.
    pub per_episode: usize,
    /// After the teacher's own episodes: seeds of each scenario driven by the student
    /// (`knn` over the bank so far), where each step at which the expert would act
    /// otherwise is stored with the expert's decision. The student meets the situations
    /// its own mistakes lead to, which the expert's episodes never show (DAgger).
    pub student_seeds: &'a [u64],
    /// At most this many entries from the student's episodes, per scenario (None: no limit).
    pub corrections: Option<usize>,
    /// The entries' creation time.
    pub now_ms: u64,
}

#[derive(Debug, thiserror::Error)]
pub enum BuildError {
    #[error("seed {seed}: {source}")]
    Episode { seed: u64, source: EpisodeError },
    #[error(transparent)]
    Prompt(#[from] PromptError),
    #[error("{scenario}: the student's episodes gave only {added} of {want} corrections; give more --student-seeds")]
    TooFewCorrections { scenario: String, added: usize, want: usize },
    #[error("{scenario}: only {kept} entries from {seeds} seeds ({successful} successful episodes); give a wider --seed-range")]
    TooFew { scenario: String, kept: usize, seeds: usize, successful: usize },
}

impl Classify for BuildError {
    fn kind(&self) -> Kind {
        match self {
            BuildError::Episode { source, .. } => source.kind(),
            BuildError::Prompt(e) => e.kind(),
            BuildError::TooFew { .. } | BuildError::TooFewCorrections { .. } => Kind::BadInput,
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct BuildReport {
    pub episodes: usize,
    pub successful: usize,
    pub candidates: usize,
    pub duplicates: usize,
    pub seeds_used: usize,
    /// Entries kept from each scenario.
    pub per_scenario: Vec<(String, usize)>,
    /// Entries added from the student's episodes.
    pub corrections: usize,
}

pub fn build(
    spec: &BuildSpec,
    config: &Config,
    prompts: &PromptSet,
    sim: &mut dyn Simulator,
    teacher: &mut dyn Policy,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<(Header, Vec<Entry>, BuildReport), BuildError> {
    let report =
        BuildReport { episodes: 0, successful: 0, candidates: 0, duplicates: 0, seeds_used: 0, per_scenario: vec![], corrections: 0 };
    let mut k = Kept { entries: Vec::new(), by_id: Default::default(), index: Default::default(), report };
    let lanes = sim.road().road_lane_range();
    let keeper = |scenario| Keeper { spec, config, prompts, lanes, scenario };
    for scenario in spec.scenarios {
        let from = k.entries.len();
        let r = keeper(scenario).teach(sim, teacher, &mut k, progress)?;
        let Kept { entries: kept, report, .. } = &mut k;
        report.per_scenario.push((scenario.name.clone(), kept.len() - from));
        // One scenario must give the target; of several, each gives what it has up to the
        // target (a scenario with few distinct situations, such as following one vehicle,
        // has few steps to tell apart), but none may give nothing.
        let short = if spec.scenarios.len() == 1 { kept.len() - from < spec.target } else { kept.len() == from };
        if short {
            return Err(BuildError::TooFew { scenario: scenario.name.clone(), kept: kept.len() - from, seeds: r.0, successful: r.1 });
        }
    }
    for scenario in spec.scenarios.iter().filter(|_| !spec.student_seeds.is_empty()) {
        let added = keeper(scenario).correct(sim, &mut k, progress)?;
        let report = &mut k.report;
        if let Some(want) = spec.corrections.filter(|&w| spec.scenarios.len() == 1 && added < w) {
            return Err(BuildError::TooFewCorrections { scenario: scenario.name.clone(), added, want });
        }
        if let Some(row) = report.per_scenario.iter_mut().find(|(n, _)| *n == scenario.name) {
            row.1 += added;
        }
        report.corrections += added;
    }
    let Kept { entries: kept, report, .. } = k;
    let first = spec.seeds.first().copied().unwrap_or(0);
    let last = spec.seeds.get(report.seeds_used.saturating_sub(1)).copied().unwrap_or(first);
    let header = Header {
        schema_version: BANK_SCHEMA_VERSION,
        bank_id: spec.bank_id.to_string(),
        provenance: Provenance {
            how: "build".into(),
            command: spec.command.to_string(),
            teacher: Some(spec.teacher.to_string()),
            scenario: Some(spec.scenarios.iter().map(|s| s.name.as_str()).collect::<Vec<_>>().join(",")),
            scenario_sha256: spec
                .scenarios
                .iter()
                .map(|s| std::fs::read(&s.source).ok().map(|b| crate::shard::sha256_hex(&b)))
                .collect::<Option<Vec<_>>>()
                .map(|v| v.join(",")),
            seeds: Some(format!("{first}-{last}")),
            crosswalk_version: env!("CARGO_PKG_VERSION").into(),
            created_unix_ms: spec.now_ms,
        },
        entries: Some(kept.len()),
    };
    Ok((header, kept, report))
}

/// The entries kept so far, and what the build has counted.
struct Kept {
    entries: Vec<Entry>,
    /// id → index in `entries`.
    by_id: std::collections::HashMap<String, usize>,
    /// The kept entries' vectors, each scenario's apart (scenario → index), for the dedup
    /// check.
    index: std::collections::HashMap<String, crosswalk_memory::Index>,
    report: BuildReport,
}

impl Kept {
    fn action_of(&self, id: &str) -> Option<crosswalk_base::action::Action> {
        self.by_id.get(id).map(|&i| self.entries[i].current().action)
    }
}

/// What one scenario's candidate steps become entries with.
struct Keeper<'a> {
    spec: &'a BuildSpec<'a>,
    config: &'a Config,
    prompts: &'a PromptSet,
    lanes: (i32, i32),
    scenario: &'a Scenario,
}

impl Keeper<'_> {
    /// Collect `spec.target` entries of the scenario from the teacher's episodes; returns
    /// the seeds it ran and its successful episodes.
    fn teach(
        &self,
        sim: &mut dyn Simulator,
        teacher: &mut dyn Policy,
        k: &mut Kept,
        progress: &mut dyn FnMut(usize, usize),
    ) -> Result<(usize, usize), BuildError> {
        let (spec, memory) = (self.spec, &self.config.memory);
        let ctx = RunContext { config: self.config, prompts: self.prompts, scenario: self.scenario, memory: None };
        let (start, mut seeds_used, mut successful) = (k.entries.len(), 0, 0);
        for &seed in spec.seeds {
            if k.entries.len() - start >= spec.target {
                break;
            }
            seeds_used += 1;
            k.report.seeds_used = k.report.seeds_used.max(seeds_used);
            let mut rec = MemoryRecorder::default();
            let r = run_episode(&ctx, seed, sim, teacher, &mut rec).map_err(|source| BuildError::Episode { seed, source })?;
            k.report.episodes += 1;
            if r.outcome != Outcome::Finished || r.metrics.near_miss {
                continue;
            }
            k.report.successful += 1;
            successful += 1;
            let mut from_this = 0;
            for rec in &rec.records {
                if from_this >= spec.per_episode {
                    break;
                }
                let Record::Decision(d) = rec else { continue };
                let Some(features) = memory.query(&d.obs) else { continue };
                if d.fallback_cause.is_some() {
                    continue;
                }
                let source = Source::Auto { policy: spec.teacher.to_string(), model: teacher.info().model };
                if !self.offer(k, (seed, d.obs.step), &d.obs, &features, (d.parsed.reasoning.clone(), d.parsed.action), source)? {
                    continue;
                }
                from_this += 1;
                if k.entries.len() - start >= spec.target {
                    break;
                }
            }
            progress(k.entries.len(), seeds_used);
        }
        Ok((seeds_used, successful))
    }

    /// Keep a candidate step unless a kept entry lies within the dedup distance; true
    /// when kept.
    fn offer(
        &self,
        k: &mut Kept,
        (seed, step): (u64, u32),
        obs: &crosswalk_base::observe::Observation,
        features: &crosswalk_base::observe::Features,
        (reasoning, action): (String, crosswalk_base::action::Action),
        source: Source,
    ) -> Result<bool, BuildError> {
        let memory = &self.config.memory;
        k.report.candidates += 1;
        let n = memory.normalize(features);
        // A near-duplicate repeats a kept step's action close by (`bank check`'s rule); a
        // near step with another action marks where the choice changes, which knn needs.
        // Only the same scenario's entries count: a scene many scenarios show (the empty
        // road, a pedestrian waiting far ahead) stays in the bank as often as the
        // scenarios that show it, so a random subset holds it in proportion (deduplicated
        // across the bank, the empty road was 3 entries of 3,200, and a random 400 held
        // none).
        let index = k.index.entry(self.scenario.name.clone()).or_insert_with(|| crosswalk_memory::Index::new(memory));
        let near = index.query(features, 64);
        if near.iter().take_while(|(_, d)| *d < memory.dedup_distance).any(|(id, _)| k.action_of(id) == Some(action)) {
            k.report.duplicates += 1;
            return Ok(false);
        }
        let scene = self.prompts.scene(obs, self.lanes)?.trim().to_string();
        let id = format!("{}-{:04}", self.spec.bank_id, k.entries.len() + 1);
        k.index.get_mut(&self.scenario.name).expect("the scenario's index, made above").insert(&id, features);
        k.by_id.insert(id.clone(), k.entries.len());
        k.entries.push(
            NewEntry {
                id,
                now_ms: self.spec.now_ms,
                scenario: self.scenario.name.clone(),
                seed,
                step,
                features: *features,
                normalized: n,
                scene,
                reasoning,
                action,
                label: Label::Good,
                tags: vec![],
                source,
            }
            .entry(),
        );
        Ok(true)
    }

    /// The student rounds of the scenario: `knn` over the bank so far drives each student
    /// seed; the steps where the expert disagrees join the bank with the expert's
    /// decision. Returns the entries added.
    fn correct(&self, sim: &mut dyn Simulator, k: &mut Kept, progress: &mut dyn FnMut(usize, usize)) -> Result<usize, BuildError> {
        let (spec, memory) = (self.spec, &self.config.memory);
        let expert = crosswalk_decision::policy::Expert::default();
        let start = k.entries.len();
        let limit = spec.corrections.unwrap_or(usize::MAX);
        for (i, &seed) in spec.student_seeds.iter().enumerate() {
            if k.entries.len() - start >= limit {
                break;
            }
            let header = Header {
                schema_version: BANK_SCHEMA_VERSION,
                bank_id: spec.bank_id.to_string(),
                provenance: Provenance::default(),
                entries: None,
            };
            let bank = crosswalk_memory::JsonlBank::from_entries(header, k.entries.clone(), "the bank being built", memory);
            let ctx = RunContext { config: self.config, prompts: self.prompts, scenario: self.scenario, memory: Some(&bank) };
            let mut rec = MemoryRecorder::default();
            run_episode(&ctx, seed, sim, &mut crosswalk_decision::policy::Knn::default(), &mut rec)
                .map_err(|source| BuildError::Episode { seed, source })?;
            k.report.episodes += 1;
            let road = sim.road().clone();
            let mut from_this = 0;
            for rec in &rec.records {
                let Record::Decision(d) = rec else { continue };
                if from_this >= spec.per_episode || k.entries.len() - start >= limit {
                    break;
                }
                let Some(features) = memory.query(&d.obs) else { continue };
                let (action, reasoning) = expert.choose(&d.obs, &road);
                if action == d.parsed.action {
                    continue;
                }
                let source = Source::Auto { policy: format!("{} (correcting knn)", spec.teacher), model: None };
                if !self.offer(k, (seed, d.obs.step), &d.obs, &features, (reasoning, action), source)? {
                    continue;
                }
                from_this += 1;
            }
            progress(k.entries.len(), i + 1);
        }
        Ok(k.entries.len() - start)
    }
}
