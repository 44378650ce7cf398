//! Sharded batches on real SUMO: the shards merged give the files of one unsharded run;
//! merge refuses what does not fit together, naming it.

use crate::support;

use std::path::Path;
use std::process::Output;
use support::results::assert_same_results;

fn run(args: &[&str], cwd: &Path, env: &[(&str, &str)]) -> Output {
    let mut c = support::bin::crosswalk();
    c.envs(env.iter().copied());
    c.args(args).current_dir(cwd).output().expect("binary runs")
}

fn ok(o: &Output) -> String {
    let (out, err) = (String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    assert!(o.status.success(), "{out}{err}");
    format!("{out}{err}")
}

fn fails(o: &Output) -> String {
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(!o.status.success(), "expected a failure: {}{err}", String::from_utf8_lossy(&o.stdout));
    err
}

const GRID: [&str; 6] = ["--scenario", "single-crossing,turn-back", "--seeds", "4", "--policy", "expert,constant"];

fn batch(out: &str, extra: &[&str]) -> Vec<String> {
    let mut v: Vec<String> = ["batch", "--out-dir", out].iter().chain(GRID.iter()).map(|s| s.to_string()).collect();
    v.extend(extra.iter().map(|s| s.to_string()));
    v
}

fn args(v: &[String]) -> Vec<&str> {
    v.iter().map(String::as_str).collect()
}

fn support_copy(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        if e.file_type().unwrap().is_dir() {
            support_copy(&e.path(), &to.join(e.file_name()));
        } else {
            std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
        }
    }
}

/// Needs SUMO; scripts/test runs it: ignored by a plain `cargo test`, run with
/// `cargo test -- --ignored needs_sumo::` or `scripts/test`.
mod needs_sumo {
    use super::*;

    #[test]
    #[ignore = "needs SUMO; scripts/test runs it"]
    fn shards_merge_into_the_unsharded_results_and_bad_sets_are_refused() {
        let dir = support::bin::scratch();
        let d = dir.path();
        ok(&run(&args(&batch("whole", &[])), d, &[]));
        // Shard 0 from --shard, 1 from Slurm's variables, 2 from Kubernetes' index.
        let out = ok(&run(&args(&batch("grid", &["--shard", "0/3"])), d, &[]));
        assert!(out.contains("shard 0/3 of the grid: 6 of 16 episodes"), "{out}");
        ok(&run(&args(&batch("grid", &[])), d, &[("SLURM_ARRAY_TASK_ID", "1"), ("SLURM_ARRAY_TASK_COUNT", "3")]));
        ok(&run(&args(&batch("grid", &[])), d, &[("JOB_COMPLETION_INDEX", "2"), ("CROSSWALK_SHARDS", "3")]));
        for i in 0..3 {
            assert!(d.join(format!("grid/shard-00{i}-of-003/manifest.json")).is_file());
        }
        let out = ok(&run(&["merge", "grid", "--out-dir", "merged"], d, &[]));
        assert!(out.contains("merged 3 shards (16 episodes, 16 session files"), "{out}");
        assert_same_results(&d.join("whole"), &d.join("merged"));
        // The shard folders may also be named one by one, in any order.
        ok(&run(&["merge", "grid/shard-002-of-003", "grid/shard-000-of-003", "grid/shard-001-of-003", "--out-dir", "merged2"], d, &[]));
        assert_same_results(&d.join("whole"), &d.join("merged2"));

        // Merging again into the same folder is fine; into another grid's results it is not.
        ok(&run(&["merge", "grid", "--out-dir", "merged"], d, &[]));
        assert_same_results(&d.join("whole"), &d.join("merged"));
        std::fs::create_dir_all(d.join("busy")).unwrap();
        std::fs::write(d.join("busy/notes.txt"), "mine").unwrap();
        let err = fails(&run(&["merge", "grid", "--out-dir", "busy"], d, &[]));
        assert!(err.contains("busy is not empty"), "{err}");
        assert_eq!(std::fs::read_to_string(d.join("busy/notes.txt")).unwrap(), "mine");

        incomplete_sets_are_named(d);
        foreign_or_broken_shards_are_refused(d);
        bad_shard_settings_are_usage_errors(d);
    }

    /// A missing or a duplicated shard is named; `--check` says so and writes nothing.
    fn incomplete_sets_are_named(d: &Path) {
        // A missing shard is named.
        let err = fails(&run(&["merge", "grid/shard-000-of-003", "grid/shard-002-of-003", "--out-dir", "m3"], d, &[]));
        assert!(err.contains("shard 1/3 (shard-001-of-003) missing"), "{err}");
        assert!(!d.join("m3").exists(), "nothing is written");
        // --check reports the shards and writes nothing.
        let out = ok(&run(&["merge", "--check", "grid"], d, &[]));
        assert!(out.contains("shard     1/3  batch         5 episodes  finished") && out.contains("ready to merge"), "{out}");
        let o = run(&["merge", "--check", "grid/shard-000-of-003"], d, &[]);
        let (out, err) = (String::from_utf8_lossy(&o.stdout).into_owned(), fails(&o));
        assert!(
            out.contains("shard     0/3") && err.contains("shards 1/3 (shard-001-of-003), 2/3 (shard-002-of-003) missing"),
            "{out}{err}"
        );
        // --check --json: one object, the same verdict, the same exit status.
        let out = ok(&run(&["merge", "--check", "--json", "grid"], d, &[]));
        let v: serde_json::Value = serde_json::from_str(out.lines().next().unwrap()).unwrap();
        assert_eq!((v["ready"].as_bool(), v["shards"].as_array().map(Vec::len)), (Some(true), Some(3)), "{v}");
        assert_eq!((v["shards"][1]["shard"].as_str(), v["shards"][1]["finished"].as_bool()), (Some("1/3"), Some(true)), "{v}");
        let o = run(&["merge", "--check", "--json", "grid/shard-000-of-003"], d, &[]);
        fails(&o);
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        assert_eq!(v["ready"].as_bool(), Some(false), "{v}");
        assert!(v["problem"].as_str().unwrap().contains("shard-001-of-003"), "{v}");
        // A duplicated one too.
        std::fs::create_dir_all(d.join("copy")).unwrap();
        support_copy(&d.join("grid/shard-001-of-003"), &d.join("copy/shard-001-of-003"));
        let err = fails(&run(&["merge", "grid", "copy/shard-001-of-003", "--out-dir", "m4"], d, &[]));
        assert!(err.contains("shard 1/3 is given twice"), "{err}");
    }

    /// Shards of another grid, another build, unfinished, or with lost files are refused.
    fn foreign_or_broken_shards_are_refused(d: &Path) {
        // A shard of another grid (other seeds) is refused, saying what differs.
        ok(&run(
            &[
                "batch",
                "--out-dir",
                "other",
                "--scenario",
                "single-crossing,turn-back",
                "--seeds",
                "5",
                "--policy",
                "expert,constant",
                "--shard",
                "1/3",
            ],
            d,
            &[],
        ));
        let err =
            fails(&run(&["merge", "grid/shard-000-of-003", "other/shard-001-of-003", "grid/shard-002-of-003", "--out-dir", "m5"], d, &[]));
        assert!(err.contains("different grids") && err.contains("seeds"), "{err}");
        // Nor does merge write over another grid's results.
        let err = fails(&run(&["merge", "grid", "--out-dir", "other/shard-001-of-003"], d, &[]));
        assert!(err.contains("holds the results of another grid"), "{err}");
        // A shard from another build is refused.
        let m = d.join("copy/shard-001-of-003/manifest.json");
        let text = std::fs::read_to_string(&m).unwrap();
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        let build = v["crosswalk_build"].as_str().unwrap().to_string();
        std::fs::write(&m, text.replace(&build, "0.0.9+0123456789ab")).unwrap();
        let err =
            fails(&run(&["merge", "grid/shard-000-of-003", "copy/shard-001-of-003", "grid/shard-002-of-003", "--out-dir", "m6"], d, &[]));
        assert!(err.contains("0.0.9+0123456789ab") && err.contains("one build"), "{err}");
        // A shard killed before it finished: its manifest says so.
        std::fs::write(&m, text.replace("\"finished\": true", "\"finished\": false")).unwrap();
        let err =
            fails(&run(&["merge", "grid/shard-000-of-003", "copy/shard-001-of-003", "grid/shard-002-of-003", "--out-dir", "m7"], d, &[]));
        assert!(err.contains("shard 1/3") && err.contains("did not finish") && err.contains("task 1 again"), "{err}");
        // A truncated rows file is caught even when the manifest claims success.
        std::fs::write(&m, &text).unwrap();
        let rows = d.join("copy/shard-001-of-003/rows.jsonl");
        let kept: Vec<String> = std::fs::read_to_string(&rows).unwrap().lines().take(2).map(String::from).collect();
        std::fs::write(&rows, kept.join("\n") + "\n").unwrap();
        let err =
            fails(&run(&["merge", "grid/shard-000-of-003", "copy/shard-001-of-003", "grid/shard-002-of-003", "--out-dir", "m8"], d, &[]));
        assert!(err.contains("2 rows but shard 1/3 has 5 episodes"), "{err}");
        // So is a lost session file.
        support_copy(&d.join("grid/shard-001-of-003"), &d.join("copy2/shard-001-of-003"));
        let lost = std::fs::read_dir(d.join("copy2/shard-001-of-003/sessions")).unwrap().next().unwrap().unwrap();
        std::fs::remove_file(lost.path()).unwrap();
        let err =
            fails(&run(&["merge", "grid/shard-000-of-003", "copy2/shard-001-of-003", "grid/shard-002-of-003", "--out-dir", "m9"], d, &[]));
        assert!(err.contains("is missing") && err.contains(&lost.file_name().to_string_lossy().into_owned()), "{err}");
    }

    /// Bad shard settings are usage errors.
    fn bad_shard_settings_are_usage_errors(d: &Path) {
        let err = fails(&run(&args(&batch("x", &["--shard", "3/3"])), d, &[]));
        assert!(err.contains("0-based"), "{err}");
        let err = fails(&run(&args(&batch("x", &[])), d, &[("JOB_COMPLETION_INDEX", "1")]));
        assert!(err.contains("CROSSWALK_SHARDS"), "{err}");
    }
}
