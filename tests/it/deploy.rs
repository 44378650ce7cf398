//! The Kubernetes recipe: valid against the API schemas (kubernetes-validate, strict),
//! an Indexed Job whose shard count matches its completions, and container commands the
//! binary accepts. (The Slurm recipe runs for real in tests/it/slurm.rs.)

use crate::support;

use std::path::PathBuf;
use std::process::Command;

use support::bin::ROOT;

fn venv_bin(name: &str) -> PathBuf {
    crosswalk_llm::local::llm_home().join("llm-venv/bin").join(name)
}

fn manifests() -> Vec<String> {
    ["grid-job.yaml", "merge-job.yaml"].iter().map(|f| format!("{ROOT}/deploy/kubernetes/{f}")).collect()
}

/// Needs the Kubernetes validator; scripts/test runs it: ignored by a plain `cargo test`, run with
/// `cargo test -- --ignored needs_kube::` or `scripts/test`.
mod needs_kube {
    use super::*;

    #[test]
    #[ignore = "needs the Kubernetes validator; scripts/test runs it"]
    fn the_kubernetes_manifests_validate_and_their_commands_parse() {
        let validator = venv_bin("kubernetes-validate");
        assert!(validator.is_file(), "{} is missing: run scripts/setup", validator.display());
        let o = Command::new(&validator).args(["--strict", "-k", "1.33.0"]).args(manifests()).output().unwrap();
        let text = format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
        assert!(o.status.success(), "{text}");
        assert_eq!(text.matches("passed").count(), 2, "{text}");
        // And it does reject a mistake (a misspelt field).
        let dir = support::bin::scratch();
        let bad = dir.path().join("bad.yaml");
        std::fs::write(&bad, std::fs::read_to_string(&manifests()[0]).unwrap().replace("completionMode:", "completionMod:")).unwrap();
        let o = Command::new(&validator).args(["--strict", "-k", "1.33.0"]).arg(&bad).output().unwrap();
        assert!(!o.status.success(), "a misspelt field passed: {}", String::from_utf8_lossy(&o.stdout));

        // The parts that must agree, read with PyYAML from the same venv.
        let script = r#"
import json, sys, yaml
out = []
for f in sys.argv[1:]:
    d = yaml.safe_load(open(f))
    c = d["spec"]["template"]["spec"]["containers"][0]
    env = {e["name"]: e.get("value") for e in c.get("env", [])}
    out.append({"spec": {k: v for k, v in d["spec"].items() if k != "template"}, "command": c["command"] + c.get("args", []), "env": env})
print(json.dumps(out))
"#;
        let o = Command::new(venv_bin("python")).arg("-c").arg(script).args(manifests()).output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let jobs: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        let (grid, merge) = (&jobs[0], &jobs[1]);
        assert_eq!(grid["spec"]["completionMode"], "Indexed");
        assert_eq!(
            grid["env"]["CROSSWALK_SHARDS"].as_str().unwrap(),
            grid["spec"]["completions"].to_string(),
            "one shard per completion index"
        );
        for job in [grid, merge] {
            let cmd: Vec<String> = job["command"].as_array().unwrap().iter().map(|v| v.as_str().unwrap().to_string()).collect();
            assert_eq!(cmd[0], "crosswalk");
            // clap reads every option before it prints the help: exit 0 means they all parse.
            let o = support::bin::crosswalk().args(&cmd[1..]).arg("--help").output().unwrap();
            assert!(o.status.success(), "{cmd:?} does not parse: {}", String::from_utf8_lossy(&o.stderr));
        }
        let merge_cmd = merge["command"].to_string();
        let out_arg =
            grid["command"].as_array().unwrap().iter().find_map(|a| a.as_str().unwrap().strip_prefix("--out-dir=")).unwrap().to_string();
        assert!(merge_cmd.contains(&format!("\"{out_arg}\"")), "the merge job reads the grid's --out-dir: {merge_cmd}");
    }
}
