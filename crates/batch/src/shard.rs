//! Sharding a grid over the workers of a cluster engine (Slurm job arrays, Kubernetes
//! Indexed Jobs) and merging the shards back into exactly the files one unsharded run
//! writes.
//!
//! A grid is the ordered list of its jobs ((scenario, policy, seed) for `batch`); shard
//! `I/N` owns the jobs whose index is `I` modulo `N`, so conditions spread evenly over the
//! shards. Each shard writes a `manifest.json` (what grid, which shard, from which build,
//! finished or not) beside its results; `merge` checks the manifests agree before it
//! combines anything.

use crosswalk_base::error::BadInput;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Shard `index` of `count` (0-based).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl Shard {
    /// The whole grid as one shard.
    pub const WHOLE: Shard = Shard { index: 0, count: 1 };

    /// `I/N`, 0 ≤ I < N.
    pub fn parse(s: &str) -> Result<Shard, BadInput> {
        let (i, n) = s.split_once('/').ok_or_else(|| BadInput(format!("--shard `{s}`: expected I/N, e.g. 0/3")))?;
        let index: usize = i.trim().parse().map_err(|_| BadInput(format!("--shard `{s}`: `{i}` is not a shard index")))?;
        let count: usize = n.trim().parse().map_err(|_| BadInput(format!("--shard `{s}`: `{n}` is not a shard count")))?;
        Shard::new(index, count).map_err(|e| BadInput(format!("--shard `{s}`: {e}")))
    }

    pub fn new(index: usize, count: usize) -> Result<Shard, BadInput> {
        if count == 0 {
            return Err(BadInput("the shard count must be at least 1".into()));
        }
        if index >= count {
            return Err(BadInput(format!("shard index {index} is not below the count {count} (indices are 0-based)")));
        }
        Ok(Shard { index, count })
    }

    /// The shard the cluster engine assigned, from the environment: `SLURM_ARRAY_TASK_ID`
    /// or Kubernetes' `JOB_COMPLETION_INDEX`, with the count from `CROSSWALK_SHARDS` (set
    /// it when resubmitting a single task: Slurm then reports a count of 1) or
    /// `SLURM_ARRAY_TASK_COUNT`. None when neither index is set.
    pub fn from_env(get: &dyn Fn(&str) -> Option<String>) -> Result<Option<Shard>, BadInput> {
        let (var, index) = match (get("SLURM_ARRAY_TASK_ID"), get("JOB_COMPLETION_INDEX")) {
            (Some(i), _) => ("SLURM_ARRAY_TASK_ID", i),
            (None, Some(i)) => ("JOB_COMPLETION_INDEX", i),
            (None, None) => return Ok(None),
        };
        let index: usize = index.trim().parse().map_err(|_| BadInput(format!("${var} `{index}` is not a shard index")))?;
        let (cvar, count) = match (get("CROSSWALK_SHARDS"), get("SLURM_ARRAY_TASK_COUNT")) {
            (Some(c), _) => ("CROSSWALK_SHARDS", c),
            (None, Some(c)) if var == "SLURM_ARRAY_TASK_ID" => ("SLURM_ARRAY_TASK_COUNT", c),
            _ => {
                return Err(BadInput(format!(
                    "${var} is {index} but the shard count is unknown: set $CROSSWALK_SHARDS or pass --shard I/N"
                )))
            }
        };
        let count: usize = count.trim().parse().map_err(|_| BadInput(format!("${cvar} `{count}` is not a shard count")))?;
        Shard::new(index, count).map(Some).map_err(|e| BadInput(format!("${var}={index}, ${cvar}={count}: {e}")))
    }

    /// Does this shard run job `i` of the grid?
    pub fn owns(&self, i: usize) -> bool {
        i % self.count == self.index
    }

    /// How many of the jobs in `range` this shard runs.
    pub fn owned_in(&self, range: std::ops::Range<usize>) -> usize {
        range.filter(|&i| self.owns(i)).count()
    }

    /// The folder a shard writes into, below the run's `--out-dir`.
    pub fn dir_name(&self) -> String {
        format!("shard-{:03}-of-{:03}", self.index, self.count)
    }

    pub fn label(&self) -> String {
        format!("{}/{}", self.index, self.count)
    }
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// Hex SHA-256 of bytes.
pub fn sha256_hex(bytes: &[u8]) -> String {
    hex(&Sha256::digest(bytes))
}

/// Hash of the files in a folder (names and contents, sorted by name), e.g. prompts/.
pub fn hash_dir(dir: &Path) -> std::io::Result<String> {
    let mut names: Vec<PathBuf> = std::fs::read_dir(dir)?.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.is_file()).collect();
    names.sort();
    let mut h = Sha256::new();
    for p in names {
        h.update(p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default().as_bytes());
        h.update([0]);
        h.update(std::fs::read(&p)?);
        h.update([0]);
    }
    Ok(hex(&h.finalize()))
}

/// What a shard says about itself.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// `batch`.
    pub kind: String,
    pub crosswalk_build: String,
    /// SHA-256 of `grid`.
    pub fingerprint: String,
    /// Everything the results depend on, by part (config, scenarios, policies, seeds,
    /// memory, prompts, ...): the parts are compared one by one so a refusal can say which
    /// differs.
    pub grid: BTreeMap<String, serde_json::Value>,
    pub shard: Shard,
    /// Jobs in the whole grid, and in this shard.
    pub grid_jobs: usize,
    pub jobs: usize,
    /// The simulator the shard ran on (filled in when it finishes).
    pub simulator: String,
    pub finished: bool,
    pub wall: serde_json::Value,
}

pub const MANIFEST: &str = "manifest.json";

impl Manifest {
    pub fn new(kind: &str, grid: BTreeMap<String, serde_json::Value>, shard: Shard, grid_jobs: usize) -> Manifest {
        let fingerprint = sha256_hex(serde_json::to_string(&grid).unwrap_or_default().as_bytes());
        let jobs = shard.owned_in(0..grid_jobs);
        Manifest {
            kind: kind.into(),
            crosswalk_build: crate::version::BUILD.into(),
            fingerprint,
            grid,
            shard,
            grid_jobs,
            jobs,
            simulator: String::new(),
            finished: false,
            wall: serde_json::json!({ "started_unix_ms": crosswalk_base::record::unix_ms() }),
        }
    }

    /// A run that ran to its end: on `simulator`, in `elapsed_s` seconds.
    pub fn finish(&mut self, simulator: String, elapsed_s: f64) {
        self.simulator = simulator;
        self.finished = true;
        self.wall["elapsed_s"] = elapsed_s.into();
    }

    /// The manifest of the merge of this manifest's grid: one whole, finished shard.
    pub fn merged(&self, wall: serde_json::Value) -> Manifest {
        Manifest { shard: Shard::WHOLE, jobs: self.grid_jobs, finished: true, wall, ..self.clone() }
    }

    /// Write atomically (temp file + rename), so a killed shard leaves the old or the
    /// new manifest, never half of one.
    pub fn write(&self, dir: &Path) -> std::io::Result<()> {
        std::fs::create_dir_all(dir)?;
        let tmp = dir.join(format!(".{MANIFEST}.{}.tmp", std::process::id()));
        std::fs::write(&tmp, serde_json::to_string_pretty(self)? + "\n")?;
        std::fs::rename(&tmp, dir.join(MANIFEST))
    }

    pub fn read(dir: &Path) -> Result<Manifest, MergeError> {
        let path = dir.join(MANIFEST);
        let text = std::fs::read_to_string(&path).map_err(|e| {
            if e.kind() == std::io::ErrorKind::NotFound {
                MergeError(format!("{}: no {MANIFEST}: not the output of `crosswalk batch` (or the shard never started)", dir.display()))
            } else {
                MergeError(format!("cannot read {}: {e}", path.display()))
            }
        })?;
        let de = &mut serde_json::Deserializer::from_str(&text);
        serde_path_to_error::deserialize(de).map_err(|e| MergeError(format!("{}: {}: {}", path.display(), e.path(), e.inner())))
    }
}

#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct MergeError(pub String);

/// Shards that cannot be merged (unfinished, missing, from another grid) exit 1, as a
/// run that did not complete.
impl crosswalk_base::error::Classify for MergeError {
    fn kind(&self) -> crosswalk_base::error::Kind {
        crosswalk_base::error::Kind::Failure
    }
}

/// A shard folder found for merging.
#[derive(Debug, Clone)]
pub struct ShardDir {
    pub dir: PathBuf,
    pub manifest: Manifest,
}

/// The shard folders named on the command line: a folder with a manifest is one shard;
/// a folder without one (the `--out-dir` of a sharded run) stands for its `shard-*` folders.
pub fn collect(dirs: &[PathBuf]) -> Result<Vec<ShardDir>, MergeError> {
    let mut out = Vec::new();
    for d in dirs {
        if !d.is_dir() {
            return Err(MergeError(format!("{}: no such folder", d.display())));
        }
        if d.join(MANIFEST).is_file() {
            out.push(ShardDir { dir: d.clone(), manifest: Manifest::read(d)? });
            continue;
        }
        let mut subs: Vec<PathBuf> = std::fs::read_dir(d)
            .map_err(|e| MergeError(format!("cannot list {}: {e}", d.display())))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.is_dir() && p.file_name().is_some_and(|n| n.to_string_lossy().starts_with("shard-")))
            .collect();
        subs.sort();
        if subs.is_empty() {
            return Err(MergeError(format!("{}: neither a shard ({MANIFEST} is missing) nor a folder of shard-* folders", d.display())));
        }
        for s in subs {
            let manifest = Manifest::read(&s)?;
            out.push(ShardDir { dir: s, manifest });
        }
    }
    Ok(out)
}

/// Check that the shards are all of one grid, from one build, each finished, each index
/// present exactly once. Returns them sorted by index.
pub fn check(mut shards: Vec<ShardDir>) -> Result<Vec<ShardDir>, MergeError> {
    let Some(first) = shards.first().cloned() else { return Err(MergeError("no shards to merge".into())) };
    for s in &shards[1..] {
        same_grid(&first, s)?;
    }
    shards.sort_by_key(|s| s.manifest.shard.index);
    each_index_once(&shards)?;
    for s in &shards {
        // The backend (libsumo or TraCI) changes no result: the SUMO version must agree.
        let sumo = |m: &Manifest| crosswalk_sim::sumo_version(&m.simulator);
        if s.manifest.finished && shards[0].manifest.finished && sumo(&s.manifest) != sumo(&shards[0].manifest) {
            return Err(MergeError(format!(
                "{} ran on `{}` but {} on `{}`: shards must run on the same SUMO",
                s.dir.display(),
                s.manifest.simulator,
                shards[0].dir.display(),
                shards[0].manifest.simulator
            )));
        }
        if !s.manifest.finished {
            return Err(MergeError(format!(
                "shard {} in {} did not finish (killed, failed or still running); run task {} again",
                s.manifest.shard.label(),
                s.dir.display(),
                s.manifest.shard.index
            )));
        }
    }
    Ok(shards)
}

/// Shard `s` is of `first`'s grid: the same kind, build, grid and shard count.
fn same_grid(first: &ShardDir, s: &ShardDir) -> Result<(), MergeError> {
    let m0 = &first.manifest;
    let m = &s.manifest;
    let name = |sd: &ShardDir| format!("{} (shard {})", sd.dir.display(), sd.manifest.shard.label());
    if m.kind != m0.kind {
        return Err(MergeError(format!("{} is a `{}` shard but {} is a `{}` shard", name(s), m.kind, name(first), m0.kind)));
    }
    if m.crosswalk_build != m0.crosswalk_build {
        return Err(MergeError(format!(
            "{} was written by crosswalk {} but {} by crosswalk {}: rerun all shards with one build",
            name(s),
            m.crosswalk_build,
            name(first),
            m0.crosswalk_build
        )));
    }
    if m.fingerprint != m0.fingerprint {
        let keys: std::collections::BTreeSet<&String> = m.grid.keys().chain(m0.grid.keys()).collect();
        let differ: Vec<&str> = keys.into_iter().filter(|k| m.grid.get(*k) != m0.grid.get(*k)).map(|k| k.as_str()).collect();
        return Err(MergeError(format!(
            "{} and {} are from different grids (they differ in: {}); shards must share scenarios, policies, seeds, config, memory and prompts",
            name(s),
            name(first),
            differ.join(", ")
        )));
    }
    if m.shard.count != m0.shard.count {
        return Err(MergeError(format!("{} is one of {} shards but {} is one of {}", name(s), m.shard.count, name(first), m0.shard.count)));
    }
    Ok(())
}

/// Every index of the shards (sorted by index) is there, and once.
fn each_index_once(shards: &[ShardDir]) -> Result<(), MergeError> {
    for w in shards.windows(2) {
        if w[0].manifest.shard.index == w[1].manifest.shard.index {
            return Err(MergeError(format!(
                "shard {} is given twice: {} and {}; keep one",
                w[0].manifest.shard.label(),
                w[0].dir.display(),
                w[1].dir.display()
            )));
        }
    }
    let count = shards[0].manifest.shard.count;
    let have: Vec<usize> = shards.iter().map(|s| s.manifest.shard.index).collect();
    let missing: Vec<String> =
        (0..count).filter(|i| !have.contains(i)).map(|i| format!("{i}/{count} ({})", Shard { index: i, count }.dir_name())).collect();
    if !missing.is_empty() {
        return Err(MergeError(format!(
            "shard{} {} missing (have {}); run the missing task{} again, e.g. `sbatch --array={} …`",
            if missing.len() > 1 { "s" } else { "" },
            missing.join(", "),
            if have.is_empty() { "none".into() } else { have.iter().map(|i| format!("{i}/{count}")).collect::<Vec<_>>().join(", ") },
            if missing.len() > 1 { "s" } else { "" },
            (0..count).filter(|i| !have.contains(i)).map(|i| i.to_string()).collect::<Vec<_>>().join(",")
        )));
    }
    Ok(())
}

/// Link (or copy, across file systems) every file below `from` into `to`, keeping the
/// relative paths; a file already there with the same name is replaced.
pub fn link_tree(from: &Path, to: &Path) -> std::io::Result<usize> {
    let mut n = 0;
    if !from.is_dir() {
        return Ok(0);
    }
    std::fs::create_dir_all(to)?;
    for e in std::fs::read_dir(from)? {
        let e = e?;
        let (src, dst) = (e.path(), to.join(e.file_name()));
        if e.file_type()?.is_dir() {
            n += link_tree(&src, &dst)?;
        } else {
            // A file from an earlier merge may be of a shard since rerun: replace it.
            if dst.exists() {
                std::fs::remove_file(&dst)?;
            }
            if std::fs::hard_link(&src, &dst).is_err() {
                std::fs::copy(&src, &dst)?;
            }
            n += 1;
        }
    }
    Ok(n)
}

/// The rows of all shards in grid order, checked: each shard has all its rows, only its
/// own, none twice, and together they cover the grid.
pub fn collect_rows(shards: &[ShardDir]) -> Result<Vec<crate::report::EpisodeRow>, MergeError> {
    use crate::report::read_rows;
    let Some(first) = shards.first().map(|s| &s.manifest) else { return Err(MergeError("no shards to merge".into())) };
    let mut rows = Vec::with_capacity(first.grid_jobs);
    for s in shards {
        let mine = read_rows(&s.dir).map_err(|e| MergeError(e.0))?;
        if mine.len() != s.manifest.jobs {
            return Err(MergeError(format!(
                "{}: {} rows but shard {} has {} episodes; run task {} again",
                s.dir.join(crate::report::ROWS).display(),
                mine.len(),
                s.manifest.shard.label(),
                s.manifest.jobs,
                s.manifest.shard.index
            )));
        }
        if let Some(r) = mine.iter().find(|r| !s.manifest.shard.owns(r.index) || r.index >= first.grid_jobs) {
            return Err(MergeError(format!(
                "{}: row {} ({} {} seed {}) does not belong to shard {}",
                s.dir.join(crate::report::ROWS).display(),
                r.index,
                r.scenario,
                r.policy,
                r.seed,
                s.manifest.shard.label()
            )));
        }
        if let Some((r, rel)) = mine.iter().find_map(|r| r.session.as_ref().filter(|rel| !s.dir.join(rel).is_file()).map(|rel| (r, rel))) {
            return Err(MergeError(format!(
                "{}: the session of {} {} seed {} is missing ({}); run task {} again",
                s.dir.display(),
                r.scenario,
                r.policy,
                r.seed,
                rel,
                s.manifest.shard.index
            )));
        }
        rows.extend(mine);
    }
    rows.sort_by_key(|r| r.index);
    if let Some(w) = rows.windows(2).find(|w| w[0].index == w[1].index) {
        return Err(MergeError(format!("episode {} ({} {} seed {}) appears twice", w[0].index, w[0].scenario, w[0].policy, w[0].seed)));
    }
    if rows.len() != first.grid_jobs {
        return Err(MergeError(format!("the shards hold {} of the grid's {} episodes", rows.len(), first.grid_jobs)));
    }
    Ok(rows)
}

/// Make `out` ready for a merge: a new or empty folder, or the earlier merge of the same
/// grid (whose sessions are cleared, as shards may have been rerun since). Anything else
/// is refused rather than mixed in.
pub fn prepare_out(out: &Path, first: &ShardDir) -> Result<(), MergeError> {
    if out.join(MANIFEST).is_file() {
        let old = Manifest::read(out)?;
        if old.fingerprint != first.manifest.fingerprint || old.kind != first.manifest.kind {
            return Err(MergeError(format!(
                "--out-dir {} holds the results of another grid; merge into a new folder (or remove it)",
                out.display()
            )));
        }
        let _ = std::fs::remove_dir_all(out.join("sessions"));
        return Ok(());
    }
    let non_empty = std::fs::read_dir(out).map(|mut d| d.next().is_some()).unwrap_or(false);
    if non_empty {
        return Err(MergeError(format!("--out-dir {} is not empty and holds no merged results; merge into a new folder", out.display())));
    }
    Ok(())
}

/// What `merge_batch` wrote.
pub struct Merged {
    pub conditions: Vec<crate::report::Condition>,
    pub episodes: usize,
    pub sessions: usize,
    pub cached: usize,
}

/// Combine checked `batch` shards into `out`: the rows of all shards in grid order,
/// written by the same code as an unsharded run, so the files are the same bytes apart
/// from the `wall` fields; sessions and response caches are linked in beside them.
pub fn merge_batch(shards: &[ShardDir], out: &Path) -> Result<Merged, MergeError> {
    use crate::report::{write_all, RunWall};
    let first = &shards.first().ok_or_else(|| MergeError("no shards to merge".into()))?.manifest;
    if first.kind != "batch" {
        return Err(MergeError(format!("{}: `{}` shards cannot be merged by this version", shards[0].dir.display(), first.kind)));
    }
    let out_abs = std::fs::canonicalize(out).ok();
    for s in shards {
        if out_abs.is_some() && std::fs::canonicalize(&s.dir).ok() == out_abs {
            return Err(MergeError(format!("--out-dir {} is one of the shards; merge into another folder", out.display())));
        }
    }
    let rows = collect_rows(shards)?;
    prepare_out(out, &shards[0])?;
    let seeds: Vec<u64> = first.grid.get("seeds").and_then(|v| serde_json::from_value(v.clone()).ok()).unwrap_or_default();
    let bank: Option<crosswalk_memory::BankInfo> = first.grid.get("memory").and_then(|v| serde_json::from_value(v.clone()).ok()).flatten();
    // Wall time: the longest shard (they run side by side), and each shard's figures.
    let elapsed = |m: &Manifest| m.wall.get("elapsed_s").and_then(|v| v.as_f64()).unwrap_or(0.0);
    let mut wall = RunWall { elapsed_s: shards.iter().map(|s| elapsed(&s.manifest)).fold(0.0, f64::max), ..Default::default() };
    let mut endpoints: Vec<crosswalk_llm::EndpointCount> = Vec::new();
    for s in shards {
        let counts: Vec<crosswalk_llm::EndpointCount> =
            s.manifest.wall.get("endpoints").and_then(|v| serde_json::from_value(v.clone()).ok()).unwrap_or_default();
        for c in counts {
            match endpoints.iter_mut().find(|e| e.url == c.url) {
                Some(e) => {
                    e.served += c.served;
                    e.failures += c.failures;
                    e.moved += c.moved;
                }
                None => endpoints.push(c),
            }
        }
    }
    if !endpoints.is_empty() {
        wall.extra.insert("endpoints".into(), serde_json::to_value(&endpoints).unwrap_or_default());
    }
    wall.extra.insert(
        "shards".into(),
        serde_json::Value::Array(
            shards
                .iter()
                .map(|s| serde_json::json!({ "shard": s.manifest.shard.label(), "dir": s.dir.display().to_string(), "elapsed_s": elapsed(&s.manifest) }))
                .collect(),
        ),
    );
    let io = |e: std::io::Error| MergeError(format!("cannot write into {}: {e}", out.display()));
    let conditions = write_all(out, &rows, &seeds, &first.simulator, bank.as_ref(), &wall).map_err(io)?;
    let (mut sessions, mut cached) = (0, 0);
    for s in shards {
        sessions += link_tree(&s.dir.join("sessions"), &out.join("sessions")).map_err(io)?;
        cached += link_tree(&s.dir.join("cache"), &out.join("cache")).map_err(io)?;
    }
    first.merged(serde_json::json!({ "merged_from": shards.len(), "elapsed_s": wall.elapsed_s })).write(out).map_err(io)?;
    Ok(Merged { conditions, episodes: rows.len(), sessions, cached })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_partition_the_grid() {
        for count in 1..6 {
            let shards: Vec<Shard> = (0..count).map(|i| Shard::new(i, count).unwrap()).collect();
            for job in 0..37 {
                assert_eq!(shards.iter().filter(|s| s.owns(job)).count(), 1, "job {job} of {count} shards");
            }
        }
        assert_eq!(Shard::parse("2/3").unwrap(), Shard { index: 2, count: 3 });
        assert!(Shard::parse("3/3").unwrap_err().0.contains("0-based"));
        assert!(Shard::parse("1").unwrap_err().0.contains("I/N"));
        assert!(Shard::parse("a/3").unwrap_err().0.contains("`a`"));
        assert!(Shard::parse("0/0").unwrap_err().0.contains("at least 1"));
    }

    #[test]
    fn the_environment_names_the_shard() {
        let env =
            |pairs: &'static [(&'static str, &'static str)]| move |k: &str| pairs.iter().find(|(n, _)| *n == k).map(|(_, v)| v.to_string());
        assert_eq!(Shard::from_env(&env(&[])).unwrap(), None);
        let slurm = env(&[("SLURM_ARRAY_TASK_ID", "1"), ("SLURM_ARRAY_TASK_COUNT", "3")]);
        assert_eq!(Shard::from_env(&slurm).unwrap(), Some(Shard { index: 1, count: 3 }));
        // A resubmitted single task: Slurm says count 1, CROSSWALK_SHARDS says 3.
        let resubmitted = env(&[("SLURM_ARRAY_TASK_ID", "2"), ("SLURM_ARRAY_TASK_COUNT", "1"), ("CROSSWALK_SHARDS", "3")]);
        assert_eq!(Shard::from_env(&resubmitted).unwrap(), Some(Shard { index: 2, count: 3 }));
        let bad = env(&[("SLURM_ARRAY_TASK_ID", "2"), ("SLURM_ARRAY_TASK_COUNT", "1")]);
        assert!(Shard::from_env(&bad).unwrap_err().0.contains("not below the count 1"));
        let k8s = env(&[("JOB_COMPLETION_INDEX", "4"), ("CROSSWALK_SHARDS", "5")]);
        assert_eq!(Shard::from_env(&k8s).unwrap(), Some(Shard { index: 4, count: 5 }));
        assert!(Shard::from_env(&env(&[("JOB_COMPLETION_INDEX", "4")])).unwrap_err().0.contains("CROSSWALK_SHARDS"));
    }

    fn shard_dir(root: &Path, index: usize, count: usize, grid: &str, finished: bool) -> ShardDir {
        let mut m = Manifest::new("batch", [("seeds".to_string(), serde_json::json!(grid))].into(), Shard { index, count }, 9);
        m.finished = finished;
        let dir = root.join(Shard { index, count }.dir_name());
        m.write(&dir).unwrap();
        ShardDir { dir: dir.clone(), manifest: Manifest::read(&dir).unwrap() }
    }

    #[test]
    fn merging_refuses_missing_duplicated_unfinished_and_foreign_shards() {
        let root = tempfile::tempdir().unwrap();
        let a = shard_dir(root.path(), 0, 3, "1-9", true);
        let b = shard_dir(root.path(), 1, 3, "1-9", true);
        let c = shard_dir(root.path(), 2, 3, "1-9", true);
        assert_eq!(a.manifest.jobs, 3);
        let ok = check(vec![c.clone(), a.clone(), b.clone()]).unwrap();
        assert_eq!(ok.iter().map(|s| s.manifest.shard.index).collect::<Vec<_>>(), [0, 1, 2]);
        let e = check(vec![a.clone(), c.clone()]).unwrap_err().0;
        assert!(e.contains("shard 1/3 (shard-001-of-003) missing"), "{e}");
        let e = check(vec![a.clone(), b.clone(), b.clone(), c.clone()]).unwrap_err().0;
        assert!(e.contains("shard 1/3 is given twice"), "{e}");
        let other = tempfile::tempdir().unwrap();
        let foreign = shard_dir(other.path(), 1, 3, "1-10", true);
        let e = check(vec![a.clone(), foreign, c.clone()]).unwrap_err().0;
        assert!(e.contains("different grids") && e.contains("seeds"), "{e}");
        let killed = shard_dir(other.path(), 1, 3, "1-9", false);
        let e = check(vec![a.clone(), killed, c.clone()]).unwrap_err().0;
        assert!(e.contains("did not finish") && e.contains("task 1"), "{e}");
        let mut old = b.clone();
        old.manifest.crosswalk_build = "0.0.1+abc".into();
        let e = check(vec![a.clone(), old, c.clone()]).unwrap_err().0;
        assert!(e.contains("0.0.1+abc") && e.contains("one build"), "{e}");
        // Shards of one SUMO through different backends merge: the backend changes no result.
        let (mut t, mut l, mut t2) = (a.clone(), b.clone(), c.clone());
        t.manifest.simulator = "SUMO 1.15.0 (TraCI API 20)".into();
        l.manifest.simulator = "SUMO 1.15.0 (libsumo, API 20)".into();
        t2.manifest.simulator = t.manifest.simulator.clone();
        assert!(check(vec![t, l, t2]).is_ok(), "traci and libsumo shards of SUMO 1.15.0");
        let mut elsewhere = b.clone();
        elsewhere.manifest.simulator = "SUMO 1.19.0".into();
        let e = check(vec![a, elsewhere, c]).unwrap_err().0;
        assert!(e.contains("SUMO 1.19.0") && e.contains("same SUMO"), "{e}");
        // The parent folder stands for its shards.
        assert_eq!(collect(&[root.path().to_path_buf()]).unwrap().len(), 3);
        assert!(collect(&[root.path().join("nope")]).unwrap_err().0.contains("no such folder"));
    }
}
