//! The deploy/slurm recipe on a real single-node Slurm cluster (slurmctld + slurmd +
//! munge, started by scripts/slurm-local): a 3-task array and its dependent merge give
//! the files of one unsharded run; a shard killed mid-run is refused by merge, named, and
//! resubmitted alone; the merge then gives the same result again.

use crate::support;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};
use support::results::assert_same_results;

use support::bin::ROOT;

/// Starts the local cluster; stops it (and cancels our jobs) when dropped.
struct Cluster;

impl Cluster {
    fn start() -> Cluster {
        let o = Command::new(format!("{ROOT}/scripts/slurm-local")).arg("start").output().expect("scripts/slurm-local runs");
        assert!(
            o.status.success(),
            "the local Slurm cluster did not start:\n{}{}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        );
        Cluster
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        let _ = Command::new(format!("{ROOT}/scripts/slurm-local")).arg("stop").status();
    }
}

fn sh(cmd: &mut Command) -> String {
    let o = cmd.output().unwrap_or_else(|e| panic!("{cmd:?}: {e}"));
    let (out, err) = (String::from_utf8_lossy(&o.stdout).into_owned(), String::from_utf8_lossy(&o.stderr).into_owned());
    assert!(o.status.success(), "{cmd:?} failed:\n{out}{err}");
    out
}

fn env(c: &mut Command) -> &mut Command {
    c.env("CROSSWALK", support::bin::BIN).env("CROSSWALK_HOME", ROOT)
}

const GRID: &[&str] = &["--scenario", "single-crossing,turn-back", "--seeds", "90", "--policy", "expert"];

/// Submit the recipe; returns (array job, merge job).
fn submit(dir: &Path, out: &str, tasks: Option<&str>) -> (String, String) {
    let mut c = Command::new(format!("{ROOT}/deploy/slurm/submit"));
    env(&mut c).current_dir(dir).args(["-n", "3", "--out-dir", out]);
    if let Some(t) = tasks {
        c.args(["--tasks", t]);
    }
    let out = sh(c.arg("--").args(GRID));
    let id = |what: &str| out.lines().find_map(|l| l.strip_prefix(what)).unwrap_or_else(|| panic!("no {what}in {out}")).trim().to_string();
    (id("array "), id("merge "))
}

fn queued(job: &str) -> bool {
    let o = Command::new("squeue").args(["-h", "-j", job, "-o", "%i %T"]).output().expect("squeue runs");
    // A finished job is unknown to squeue after a while; either way, nothing is listed.
    !String::from_utf8_lossy(&o.stdout).trim().is_empty()
}

fn wait(job: &str, dir: &Path) {
    let started = Instant::now();
    while queued(job) {
        assert!(started.elapsed() < Duration::from_secs(300), "job {job} still queued after 300 s; logs in {}", dir.display());
        std::thread::sleep(Duration::from_millis(200));
    }
}

fn logs(dir: &Path) -> String {
    let mut s = String::new();
    for e in std::fs::read_dir(dir.join("logs")).into_iter().flatten().flatten() {
        s += &format!("--- {}\n{}", e.path().display(), std::fs::read_to_string(e.path()).unwrap_or_default());
    }
    s
}

fn merge(dir: &Path, args: &[&str]) -> (bool, String) {
    let o = env(&mut support::bin::crosswalk()).current_dir(dir).arg("merge").args(args).output().unwrap();
    (o.status.success(), format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr)))
}

/// Needs SUMO and a local Slurm cluster; scripts/test runs it: ignored by a plain `cargo test`, run with
/// `cargo test -- --ignored needs_slurm::` or `scripts/test`.
mod needs_slurm {
    use super::*;

    #[test]
    #[ignore = "needs SUMO and a local Slurm cluster; scripts/test runs it"]
    fn a_slurm_job_array_merged_equals_the_unsharded_run_and_a_killed_shard_is_resubmitted_alone() {
        let dir = support::bin::scratch();
        let d = dir.path();
        let _cluster = Cluster::start();
        sh(env(&mut support::bin::crosswalk()).current_dir(d).args(["batch", "--out-dir", "whole"]).args(GRID));

        // The array and its dependent merge, as the recipe queues them.
        let (array, merge_job) = submit(d, "grid", None);
        wait(&array, &d.join("grid"));
        wait(&merge_job, &d.join("grid"));
        let merged = d.join("grid/merged");
        assert!(merged.join("results.json").is_file(), "the merge job wrote nothing:\n{}", logs(&d.join("grid")));
        assert_same_results(&d.join("whole"), &merged);
        for i in 0..3 {
            let m: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(d.join(format!("grid/shard-00{i}-of-003/manifest.json"))).unwrap()).unwrap();
            assert_eq!((m["finished"].as_bool(), m["jobs"].as_u64()), (Some(true), Some(60)), "{m}");
        }

        // Again, and kill task 1 while it runs.
        let (array, merge_job) = submit(d, "again", None);
        let task1 = format!("{array}_1");
        let manifest1: PathBuf = d.join("again/shard-001-of-003/manifest.json");
        let started = Instant::now();
        while !manifest1.is_file() {
            assert!(started.elapsed() < Duration::from_secs(120), "task 1 never started:\n{}", logs(&d.join("again")));
            std::thread::sleep(Duration::from_millis(20));
        }
        sh(Command::new("scancel").arg(&task1));
        wait(&array, &d.join("again"));
        // The merge job depended on every task succeeding: it never runs.
        wait(&merge_job, &d.join("again"));
        assert!(!d.join("again/merged/results.json").exists(), "the merge ran although task 1 was cancelled");
        let (ok, out) = merge(d, &["again", "--out-dir", "again-merged"]);
        assert!(!ok && out.contains("shard 1/3") && out.contains("did not finish"), "{out}");
        // With its folder gone, the shard is named as missing.
        std::fs::rename(d.join("again/shard-001-of-003"), d.join("killed-shard-1")).unwrap();
        let (ok, out) = merge(d, &["again", "--out-dir", "again-merged"]);
        assert!(!ok && out.contains("shard 1/3 (shard-001-of-003) missing"), "{out}");

        // Resubmit only task 1; its merge job runs when it succeeds.
        let (array, merge_job) = submit(d, "again", Some("1"));
        wait(&array, &d.join("again"));
        wait(&merge_job, &d.join("again"));
        assert!(d.join("again/merged/results.json").is_file(), "no merge after the resubmission:\n{}", logs(&d.join("again")));
        assert_same_results(&d.join("whole"), &d.join("again/merged"));
    }
}
