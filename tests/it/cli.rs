//! The real binary: bad input, one episode, a batch, replay.

use crate::support;

use support::bin::text;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn bin() -> Command {
    support::bin::crosswalk()
}

fn run(args: &[&str], cwd: &Path) -> Output {
    support::bin::run_in(cwd, args)
}

/// The screens need a terminal: without one they refuse with exit 2 before anything is
/// started or written.
#[test]
fn the_screens_refuse_without_a_terminal() {
    let dir = support::bin::scratch();
    for args in [vec!["audit", "some-session.jsonl"], vec!["curate", "--policy", "expert"]] {
        let o = bin().args(&args).current_dir(dir.path()).stdin(std::process::Stdio::null()).output().unwrap();
        let (_, err) = text(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains("is a screen and needs a terminal"), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{err}");
        assert!(std::fs::read_dir(dir.path()).unwrap().next().is_none(), "{args:?}: nothing written");
    }
}

/// Seeds: one of --seed, --seeds and --seed-range, the same on every command that runs
/// episodes, checked before anything starts (curate: before the screen).
#[test]
fn every_episode_command_names_seeds_one_way() {
    let dir = support::bin::scratch();
    let mut cases = vec![];
    for command in [
        &["run"][..],
        &["batch"],
        &["curate"],
        &["experiments"],
        &["gate"],
        &["bank", "build", "--scenario", "x", "--target", "1", "-o", "x.jsonl"],
    ] {
        let with = |extra: &[&'static str]| [command, extra].concat();
        cases.push((with(&["--seed", "3", "--seed-range", "5001-5002"]), "cannot be used with"));
        cases.push((with(&["--seeds", "3", "--seed-range", "5001-5002"]), "cannot be used with"));
        cases.push((with(&["--seed-range", "5009-5001"]), "5009 is above 5001"));
        cases.push((with(&["--seeds", "0"]), "--seeds must be at least 1"));
    }
    for (args, want) in cases {
        let o = run(&args, dir.path());
        let (_, err) = text(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(want), "{args:?}: {err}");
    }
}

/// What is given is checked: `--llm` whatever the policy, `knn` needs `--memory`.
#[test]
fn a_bad_llm_spec_and_knn_without_memory_are_usage_errors() {
    let dir = support::bin::scratch();
    for (args, want) in [
        (vec!["batch", "--policy", "expert", "--llm", "bogus:x", "--seeds", "1"], "--llm"),
        (vec!["batch", "--policy", "knn", "--seeds", "1"], "--policy knn decides from the --memory neighbours"),
        (vec!["run", "--policy", "knn"], "give --memory BANK"),
    ] {
        let o = run(&args, dir.path());
        let (_, err) = text(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(want), "{args:?}: {err}");
    }
}

/// The common options work before the subcommand too, and a data folder without
/// scenarios is said to be one.
#[test]
fn global_options_go_before_the_subcommand() {
    let dir = support::bin::scratch();
    let o = run(&["--data-dir", support::bin::ROOT, "scenarios"], dir.path());
    let (out, err) = text(&o);
    assert!(o.status.success() && out.contains("single-crossing"), "{out}{err}");
    let o = run(&["scenarios", "--data-dir", support::bin::ROOT], dir.path());
    assert!(o.status.success() && text(&o).0.contains("turn-back"));
    let o = run(&["--data-dir", dir.path().to_str().unwrap(), "scenarios"], dir.path());
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("no scenario in") && err.contains("--data-dir"), "{err}");
}

/// Completions for bash and zsh come from the command line's definition: every
/// subcommand and the shared flags are in them, and bash reads the script.
#[test]
fn completions_are_generated_for_bash_and_zsh() {
    let dir = support::bin::scratch();
    for shell in ["bash", "zsh"] {
        let o = run(&["completions", shell], dir.path());
        let (out, err) = text(&o);
        assert!(o.status.success(), "{shell}: {err}");
        for word in ["batch", "curate", "audit", "--seed-range", "--out-dir", "--concurrency", "completions"] {
            assert!(out.contains(word), "{shell} completions lack {word}");
        }
        std::fs::write(dir.path().join(format!("crosswalk.{shell}")), &out).unwrap();
    }
    assert!(std::fs::read_to_string(dir.path().join("crosswalk.zsh")).unwrap().starts_with("#compdef crosswalk"));
    let o = Command::new("bash").arg("-n").arg(dir.path().join("crosswalk.bash")).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = run(&["completions", "tcsh"], dir.path());
    assert_eq!(o.status.code(), Some(2));
}

/// `config show`: every key with its value and source; a flag beats the file, the file
/// beats the default.
#[test]
fn config_show_names_every_key_and_its_source() {
    let dir = support::bin::scratch();
    std::fs::write(dir.path().join("my.toml"), "[episode]\nmax_time = 25.0\n[llm]\nspec = \"ollama:qwen\"\n").unwrap();
    let o = run(&["--config", "my.toml", "config", "show", "--llm", "local", "--sumo-port", "9123", "--json"], dir.path());
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    let rows: Vec<serde_json::Value> = out.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    let get = |k: &str| rows.iter().find(|r| r["key"] == k).unwrap_or_else(|| panic!("no {k} in {out}")).clone();
    assert_eq!((get("episode.max_time")["value"].as_f64(), get("episode.max_time")["source"].as_str()), (Some(25.0), Some("file")));
    assert_eq!((get("llm.spec")["value"].as_str(), get("llm.spec")["source"].as_str()), (Some("local"), Some("flag")));
    assert_eq!((get("sumo.port")["value"].as_u64(), get("sumo.port")["source"].as_str()), (Some(9123), Some("flag")));
    assert_eq!(get("episode.step_length")["source"].as_str(), Some("default"));
    let o = run(&["config", "show"], dir.path());
    let (out, _) = text(&o);
    assert!(o.status.success());
    assert!(out.lines().any(|l| l.starts_with("llm.spec") && l.contains("\"local\"") && l.ends_with("default")), "{out}");
    let o = run(&["--config", "nowhere.toml", "config", "show"], dir.path());
    assert_eq!(o.status.code(), Some(2), "{}", text(&o).1);
}

/// `auto` is libsumo where the build has it, TraCI for a SUMO on a port; libsumo with a
/// port is refused before anything runs.
#[test]
fn the_default_backend_follows_the_build_and_the_port() {
    let dir = support::bin::scratch();
    let backend = |args: &[&str]| {
        let o = run(&[args, &["config", "show"]].concat(), dir.path());
        assert!(o.status.success(), "{}", text(&o).1);
        text(&o).0.lines().find(|l| l.starts_with("sumo.backend")).unwrap_or_default().to_string()
    };
    let built = crosswalk_sim::shim::libsumo_shim().is_ok();
    let auto = backend(&[]);
    assert!(auto.contains(if built { "\"libsumo\"" } else { "\"traci\"" }) && auto.ends_with("default"), "{auto}");
    let ported = backend(&["--sumo-port", "9999"]);
    assert!(ported.contains("\"traci\"") && ported.ends_with("flag"), "{ported}");
    assert!(backend(&["--sim", "traci"]).contains("\"traci\""));
    let o = run(&["batch", "--sim", "libsumo", "--sumo-port", "9999", "--seeds", "1", "--out-dir", "r"], dir.path());
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    let why = if built { "on no port" } else { "built without the libsumo backend" };
    assert!(err.contains(why) && err.contains("--sim traci"), "{err}");
    assert!(!dir.path().join("r").exists());
}

/// The libsumo shim is looked for where `CROSSWALK_LIBSUMO` names it, then beside the
/// binary, then where the build put it: a binary installed with its shim beside it runs
/// libsumo away from its build. Seen through shims that do not open (empty files), whose
/// errors name the one that was picked.
#[test]
fn the_shim_is_taken_from_crosswalk_libsumo_then_beside_the_binary() {
    let dir = tempfile::tempdir_in(env!("CARGO_TARGET_TMPDIR")).unwrap();
    let away = dir.path().join("crosswalk");
    if std::fs::hard_link(support::bin::BIN, &away).is_err() {
        std::fs::copy(support::bin::BIN, &away).unwrap();
    }
    let run_away = |args: &[&str], named: Option<&Path>| {
        let mut c = Command::new(&away);
        c.env("CROSSWALK_HOME", support::bin::ROOT).env_remove("CROSSWALK_LIBSUMO").args(args).current_dir(dir.path());
        if let Some(p) = named {
            c.env("CROSSWALK_LIBSUMO", p);
        }
        c.output().expect("binary runs")
    };
    let episode = ["run", "--sim", "libsumo", "--seed", "1", "--out-dir", "r"];
    // A name that is not a file is bad input, said as such.
    let o = run_away(&episode, Some(Path::new("/nowhere/shim.so")));
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("CROSSWALK_LIBSUMO names /nowhere/shim.so, which is not a file"), "{err}");
    // So it is with `auto`, which would otherwise run TraCI without a word.
    let o = run_away(&["batch", "--seeds", "1", "--out-dir", "r"], Some(Path::new("/nowhere/shim.so")));
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("CROSSWALK_LIBSUMO names /nowhere/shim.so"), "{err}");
    assert!(!dir.path().join("r").exists());
    // One beside the binary comes before the build's.
    let beside = dir.path().join("libcrosswalk_libsumo.so");
    std::fs::write(&beside, b"").unwrap();
    let o = run_away(&episode, None);
    let (_, err) = text(&o);
    assert!(!o.status.success());
    assert!(err.contains(&format!("cannot open the libsumo shim {}", beside.display())), "{err}");
    // A named one comes before both.
    let named = dir.path().join("named.so");
    std::fs::write(&named, b"").unwrap();
    let o = run_away(&episode, Some(&named));
    let (_, err) = text(&o);
    assert!(err.contains(&format!("cannot open the libsumo shim {}", named.display())), "{err}");
}

/// A missing file or folder the user named is bad input (2), said once, naming it.
#[test]
fn a_missing_weights_file_or_shard_folder_is_bad_input() {
    let dir = support::bin::scratch();
    let o = run(&["run", "--policy", "dqn:nowhere/w.safetensors"], dir.path());
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("weights nowhere/w.safetensors: no such file"), "{err}");
    for args in [
        &["run", "--config", "nowhere.toml"][..],
        &["bank", "import", "nowhere.jsonl", "--bank", "b"],
        &["run", "--scenario", "nowhere.toml"],
    ] {
        let o = run(args, dir.path());
        let (_, err) = text(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert_eq!(err.matches("No such file or directory").count(), 1, "{args:?}: the OS error once: {err}");
        assert!(err.contains("nowhere"), "{err}");
    }
    let o = run(&["merge", "nowhere", "--out-dir", "m"], dir.path());
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert_eq!(err.trim(), "error: nowhere: no such folder");
}

/// `scenarios --json`: one object a line.
#[test]
fn scenarios_list_as_json_lines() {
    let dir = support::bin::scratch();
    let o = run(&["scenarios", "--json"], dir.path());
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    let items: Vec<serde_json::Value> = out.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert!(items.len() >= 7, "{out}");
    assert!(items.iter().any(|v| v["name"] == "single-crossing" && v["valid"] == true && !v["description"].as_str().unwrap().is_empty()));
}

/// A grid's axes are sets: a repeated scenario, policy or driver is refused before any
/// episode runs (a condition would otherwise count its seeds twice).
#[test]
fn a_repeated_grid_entry_is_refused() {
    let dir = support::bin::scratch();
    for (args, want) in [
        (vec!["batch", "--policy", "expert,expert", "--seeds", "3"], "--policy: `expert` is given twice"),
        (vec!["batch", "--scenario", "turn-back,single-crossing,turn-back", "--seeds", "3"], "--scenario: `turn-back` is given twice"),
        (vec!["gate", "--drivers", "constant,hold:5,constant", "--seeds", "3"], "--drivers: `constant` is given twice"),
    ] {
        let o = run(&args, dir.path());
        let (_, err) = text(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(want), "{args:?}: {err}");
        assert!(!dir.path().join("results").exists(), "nothing written");
    }
}

#[test]
fn unknown_scenario_lists_the_known_ones() {
    let dir = support::bin::scratch();
    let o = run(&["run", "--scenario", "zebra"], dir.path());
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("unknown scenario `zebra`"), "{err}");
    for name in ["single-crossing", "three-pedestrians", "turn-back", "hesitation", "bidirectional"] {
        assert!(err.contains(name), "{err}");
    }
}

#[test]
fn malformed_and_out_of_range_scenarios_name_file_line_and_field() {
    let dir = support::bin::scratch();
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, "name = \"bad\"\n[[pedestrian]]\nspeed = { uniform = [1.2, 9.0] }\nscript = [{ walk = \"far\" }]\n").unwrap();
    let o = run(&["batch", "--scenario", bad.to_str().unwrap(), "--seeds", "1", "--out-dir", "out"], dir.path());
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains(&format!("{}:3:", bad.display())) && err.contains("pedestrian[0].speed"), "{err}");
    std::fs::write(&bad, "name = \"bad\"\n[[pedestrian]\nscript = []\n").unwrap();
    let o = run(&["run", "--scenario", bad.to_str().unwrap()], dir.path());
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains(&format!("{}:2:", bad.display())), "{err}");
}

#[test]
fn bad_usage_exits_2() {
    let dir = support::bin::scratch();
    let o = run(&["batch", "--seeds", "3", "--seed-range", "1-3"], dir.path());
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o).1.contains("cannot be used with"));
    let o = run(&["batch", "--seed-range", "9-3"], dir.path());
    assert_eq!(o.status.code(), Some(2));
    let o = run(&["run", "--policy", "genius"], dir.path());
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o).1.contains("unknown policy `genius`"));
    let cfg = dir.path().join("c.toml");
    std::fs::write(&cfg, "[ego]\nk_theta = 7\n").unwrap();
    let o = run(&["run", "--config", cfg.to_str().unwrap()], dir.path());
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o).1.contains("ego.k_theta"));
}

#[test]
fn missing_sumo_is_reported_with_the_install_command() {
    let dir = support::bin::scratch();
    let cfg = dir.path().join("c.toml");
    std::fs::write(&cfg, "[sumo]\nbinary = \"sumo-that-is-not-installed\"\n").unwrap();
    let o = run(&["run", "--sim", "traci", "--config", cfg.to_str().unwrap()], dir.path());
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("sumo-that-is-not-installed") && err.contains("apt-get install -y sumo"), "{err}");
}

fn session_in(dir: &Path) -> PathBuf {
    std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .find(|p| p.extension().is_some_and(|e| e == "jsonl"))
        .expect("a session file")
}

#[test]
fn an_unreachable_model_server_stops_the_run_before_any_episode() {
    let dir = support::bin::scratch();
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let spec = format!("openai:some-model@http://127.0.0.1:{port}");
    let o = run(&["batch", "--policy", "llm", "--llm", &spec, "--seeds", "2", "--out-dir", "res"], dir.path());
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains(&format!("http://127.0.0.1:{port}")) && err.contains("not reachable"), "{err}");
    assert!(!dir.path().join("res").exists(), "no episode ran");
    let o = run(&["run", "--policy", "llm", "--llm", "claude:opus"], dir.path());
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o).1.contains("unknown LLM spec"));
}

/// Needs man and zsh (scripts/setup installs them); scripts/test runs it: ignored by a
/// plain `cargo test`, run with `cargo test -- --ignored needs_man::`.
mod needs_man {
    use super::*;

    /// The man pages render with `man -l` without warnings, one per subcommand; zsh reads
    /// the zsh completions.
    #[test]
    #[ignore = "needs man and zsh; scripts/test runs it"]
    fn the_man_pages_render_and_zsh_reads_its_completions() {
        let dir = support::bin::scratch();
        let o = run(&["man"], dir.path());
        assert!(o.status.success(), "{}", text(&o).1);
        std::fs::write(dir.path().join("top.1"), &o.stdout).unwrap();
        let o = run(&["man", "--out-dir", "pages"], dir.path());
        assert!(o.status.success(), "{}", text(&o).1);
        let read = |page: &Path| {
            let o =
                Command::new("man").args(["--warnings", "-l"]).arg(page).env("MANPAGER", "cat").env("MANWIDTH", "100").output().unwrap();
            let (out, err) = text(&o);
            assert!(o.status.success() && err.trim().is_empty(), "{}: {err}", page.display());
            out
        };
        let top = read(&dir.path().join("top.1"));
        assert!(top.contains("SUBCOMMANDS") && top.contains("crosswalk-batch(1)") && top.contains("Exit status"), "{top}");
        let batch = read(&dir.path().join("pages/crosswalk-batch.1"));
        assert!(batch.contains("--seed-range") && batch.contains("--allow-errors") && batch.contains("Examples:"), "{batch}");
        let pages = std::fs::read_dir(dir.path().join("pages")).unwrap().count();
        assert!(pages >= 20, "{pages} pages");
        let o = run(&["completions", "zsh"], dir.path());
        std::fs::write(dir.path().join("_crosswalk"), &o.stdout).unwrap();
        let o = Command::new("zsh").arg("-n").arg(dir.path().join("_crosswalk")).output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
}

/// Needs SUMO; scripts/test runs it: ignored by a plain `cargo test`, run with
/// `cargo test -- --ignored needs_sumo::` or `scripts/test`.
mod needs_sumo {
    use super::*;

    /// A PNG's width and height, from its header.
    fn png_size(bytes: &[u8]) -> Option<(u32, u32)> {
        let be = |i: usize| bytes.get(i..i + 4).map(|b| u32::from_be_bytes([b[0], b[1], b[2], b[3]]));
        (bytes.starts_with(b"\x89PNG\r\n\x1a\n") && bytes.get(12..16) == Some(b"IHDR")).then(|| Some((be(16)?, be(20)?))).flatten()
    }

    /// sumo-gui under a virtual display opens a window wide enough for the road around
    /// the ego, follows it, and saves its view when the config asks (docs/images/sumo-gui.png
    /// is one).
    #[test]
    #[ignore = "needs SUMO and xvfb-run; scripts/test runs it"]
    fn sumo_gui_follows_the_ego_and_saves_its_view() {
        let dir = support::bin::scratch();
        let shot = dir.path().join("view.png");
        let config = dir.path().join("gui.toml");
        std::fs::write(&config, format!("[sumo]\ngui_screenshot = \"{}\"\ngui_screenshot_at = 7.5\n", shot.display())).unwrap();
        let o = std::process::Command::new("xvfb-run")
            .args(["-a", "-s", "-screen 0 1280x800x24", support::bin::BIN, "run", "--gui", "--gui-speed", "0"])
            .arg("--config")
            .arg(&config)
            .args(["--out-dir", "s"])
            .current_dir(dir.path())
            .env("CROSSWALK_HOME", support::bin::ROOT)
            .output()
            .expect("xvfb-run (scripts/setup installs it)");
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let out = String::from_utf8_lossy(&o.stdout);
        assert!(out.contains(", gui;") && out.contains("outcome: finished"), "{out}");
        let bytes = std::fs::read(&shot).unwrap_or_else(|e| panic!("{}: {e}", shot.display()));
        let (w, h) = png_size(&bytes).expect("a PNG");
        assert!(w >= 1000 && h >= 400, "the view is {w} x {h} pixels");
    }

    /// The curation screen's scripted front from an empty bank: `t` at every pause where
    /// knn disagrees with the expert (knn over an empty bank has no neighbour: it falls
    /// back, and that pauses too); each key stores one entry, and the keys are printed.
    #[test]
    #[ignore = "needs SUMO; scripts/test runs it"]
    fn a_scripted_operator_teaches_knn_from_an_empty_bank() {
        let dir = support::bin::scratch();
        let o = run(
            &[
                "curate",
                "--scenario",
                "hesitation",
                "--policy",
                "knn",
                "--memory",
                "b",
                "--bank",
                "b",
                "--pause",
                "disagrees",
                "--seed-range",
                "1-2",
                "--operator",
                "take-expert",
                "--out-dir",
                "s",
            ],
            dir.path(),
        );
        let (out, err) = text(&o);
        assert!(o.status.success(), "{out}{err}");
        let keys: usize = out
            .lines()
            .find_map(|l| l.strip_prefix("scripted operator: ")?.split(' ').next()?.parse().ok())
            .unwrap_or_else(|| panic!("no key count: {out}"));
        assert!(keys > 0 && out.contains(&format!("({keys} t) over 2 episodes")), "{out}");
        assert!(out.contains(&format!("bank b: {keys} entries")), "every t stored one entry: {out}");
        // The bank now drives: no fallback on a held-out seed.
        let o =
            run(&["run", "--scenario", "hesitation", "--policy", "knn", "--memory", "b", "--seed", "1001", "--out-dir", "r"], dir.path());
        let (out, err) = text(&o);
        assert!(o.status.success() && out.contains("(fallbacks 0,"), "{out}{err}");
    }

    /// Without a terminal a batch logs plain progress lines on stderr (the last at the end),
    /// its results on stdout and what the run was on stderr; `--quiet` drops the progress.
    #[test]
    #[ignore = "needs SUMO; scripts/test runs it"]
    fn a_batch_without_a_terminal_logs_progress_lines() {
        let dir = support::bin::scratch();
        let o = run(&["batch", "--policy", "expert", "--seeds", "2", "--out-dir", "res"], dir.path());
        let (out, err) = text(&o);
        assert!(o.status.success(), "{out}{err}");
        assert!(err.lines().any(|l| l.starts_with("batch: 2/2 episodes, ")), "{err}");
        assert!(err.contains("2 episodes in") && !out.contains("episodes in"), "the trailer on stderr: {out}");
        assert!(out.contains("| expert |") || out.contains("expert"), "the results on stdout: {out}");
        let o = run(&["batch", "--policy", "expert", "--seeds", "2", "--out-dir", "res", "-q"], dir.path());
        let (_, err) = text(&o);
        assert!(o.status.success() && !err.contains("batch: "), "{err}");
    }

    /// A batch run again into its folder replaces what it wrote there: the old grid's
    /// sessions do not stay to be counted or merged with the new.
    #[test]
    #[ignore = "needs SUMO; scripts/test runs it"]
    fn a_batch_into_a_used_folder_replaces_its_old_sessions() {
        let dir = support::bin::scratch();
        let sessions = |out: &str| std::fs::read_dir(dir.path().join(out).join("sessions")).map_or(0, |d| d.count());
        for (policies, seeds, want) in [("expert,constant", "2", 4), ("expert", "1", 1)] {
            let o = run(&["batch", "--policy", policies, "--seeds", seeds, "--out-dir", "res"], dir.path());
            let (out, err) = text(&o);
            assert!(o.status.success(), "{out}{err}");
            assert_eq!(sessions("res"), want, "{policies} x {seeds} seeds");
        }
        let o = run(&["merge", "res", "--out-dir", "merged"], dir.path());
        let (out, err) = text(&o);
        assert!(o.status.success(), "{out}{err}");
        assert_eq!(sessions("merged"), 1, "{out}");
    }

    #[test]
    #[ignore = "needs SUMO; scripts/test runs it"]
    fn blind_drivers_run_and_a_wrong_action_is_named() {
        let dir = support::bin::scratch();
        let o = run(&["run", "--policy", "constant:turn_left", "--seed", "3", "--out-dir", "s"], dir.path());
        let (out, err) = text(&o);
        assert_eq!(o.status.code(), Some(0), "{out}{err}");
        assert!(out.contains("outcome: collision"), "a blind driver meets the pedestrian: {out}");
        let session = std::fs::read_to_string(session_in(&dir.path().join("s"))).unwrap();
        let decisions: Vec<serde_json::Value> =
            session.lines().map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap()).filter(|r| r["type"] == "decision").collect();
        assert!(!decisions.is_empty() && decisions.iter().all(|d| d["action"] == "turn_left"), "every decision turns left");
        assert_eq!(session.lines().next().map(|h| h.contains(r#""name":"constant:turn_left""#)), Some(true));
        let o = run(&["run", "--policy", "constant:fly"], dir.path());
        let (_, err) = text(&o);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.contains("unknown action `fly`") && err.contains("turn_left"), "{err}");
    }

    /// Ego-only drivers run through `batch` beside each other, and the session records their
    /// plan; a malformed spec and a gate driver that is not ego-only are bad input.
    #[test]
    #[ignore = "needs SUMO; scripts/test runs it"]
    fn ego_only_drivers_run_and_bad_specs_are_named() {
        let dir = support::bin::scratch();
        let o = run(&["batch", "--seeds", "2", "--policy", "plan:444/340,hold:6,random:3", "--out-dir", "res"], dir.path());
        let (out, err) = text(&o);
        assert!(o.status.success(), "{out}{err}");
        assert!(
            out.contains("| single-crossing | plan:444/340 | 2 |") && out.contains("| hold:6 |") && out.contains("| random:3 |"),
            "{out}"
        );
        let session = std::fs::read_to_string(dir.path().join("res/sessions/single-crossing__plan_444_340__seed1.jsonl")).unwrap();
        let actions: Vec<String> = session
            .lines()
            .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap())
            .filter(|r| r["type"] == "decision")
            .map(|d| d["action"].as_str().unwrap().to_string())
            .collect();
        assert_eq!(&actions[..6], ["decelerate", "decelerate", "decelerate", "accelerate", "decelerate", "idle"], "the plan, by decision");
        for (spec, needle) in [("plan:449", "`9` is not an action"), ("hold:-1", "not a speed"), ("random:x", "not a seed")] {
            let o = run(&["run", "--policy", spec], dir.path());
            let (_, err) = text(&o);
            assert_eq!(o.status.code(), Some(2), "{spec}: {err}");
            assert!(err.contains(spec) && err.contains(needle), "{err}");
        }
        let o = run(&["gate", "--drivers", "expert", "--seeds", "2"], dir.path());
        let (_, err) = text(&o);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.contains("`expert` is not an ego-only driver"), "{err}");
    }

    #[test]
    #[ignore = "needs SUMO; scripts/test runs it"]
    fn run_writes_a_session_that_replays() {
        let dir = support::bin::scratch();
        let o = run(&["run", "--scenario", "turn-back", "--seed", "4", "--out-dir", "s1"], dir.path());
        let (out, err) = text(&o);
        assert!(o.status.success(), "{out}{err}");
        assert!(out.contains("outcome: finished"), "{out}");
        assert!(out.contains("min lateral clearance:"), "{out}");
        let session = session_in(&dir.path().join("s1"));
        let lines = std::fs::read_to_string(&session).unwrap();
        assert!(lines.lines().next().unwrap().contains("\"type\":\"header\""));
        assert!(lines.lines().last().unwrap().contains("\"type\":\"summary\""));
        // replay: takes the scenario and seed from the session.
        let replay = format!("replay:{}", session.display());
        let o = run(&["run", "--policy", &replay, "--out-dir", "s2"], dir.path());
        let (out2, err2) = text(&o);
        assert!(o.status.success(), "{out2}{err2}");
        assert!(out2.contains("scenario: turn-back (seed 4)"), "{out2}");
        // The same outcome and metrics: everything after the policy line but the policy's
        // latency (wall time: shown only past 1 ms, which a loaded machine can reach).
        let wall = |l: &str| l.starts_with("scenario:") || l.starts_with("session:") || l.starts_with("policy latency:");
        let tail = |s: &str| s.lines().filter(|l| !wall(l)).collect::<Vec<_>>().join("\n");
        assert_eq!(tail(&out), tail(&out2));
        // --json: one object with the outcome, the metrics and where the data came from;
        // one line per seed.
        let o = run(&["run", "--scenario", "turn-back", "--seeds", "2", "--out-dir", "s3", "--json"], dir.path());
        let (out3, err3) = text(&o);
        assert!(o.status.success(), "{out3}{err3}");
        let lines: Vec<serde_json::Value> = out3.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
        assert_eq!(lines.iter().map(|v| v["seed"].as_u64()).collect::<Vec<_>>(), [Some(1), Some(2)], "{out3}");
        let v = &lines[0];
        assert_eq!((v["scenario"].as_str(), v["outcome"]["kind"].as_str()), (Some("turn-back"), Some("finished")), "{v}");
        assert!(v["metrics"]["steps"].as_u64().is_some() && v["data_dir"].as_str().is_some(), "{v}");
        assert_eq!(std::fs::read_dir(dir.path().join("s3")).unwrap().count(), 2);
        // A seed or scenario that contradicts the session is refused (2), naming what it
        // holds, before any file is written.
        for args in [&["--seed", "5"][..], &["--scenario", "single-crossing"]] {
            let o = run(&[&["run", "--policy", &replay, "--out-dir", "s4"][..], args].concat(), dir.path());
            assert_eq!(o.status.code(), Some(2), "{args:?}: {}", text(&o).1);
            assert!(text(&o).1.contains("turn-back seed 4"), "{}", text(&o).1);
            assert!(!dir.path().join("s4").exists());
        }
        let o = run(&["batch", "--seed-range", "3-5", "--policy", &replay, "--out-dir", "res0"], dir.path());
        assert_eq!(o.status.code(), Some(2), "{}", text(&o).1);
        assert!(!dir.path().join("res0").exists());
    }

    /// A replay's grid comes from the episodes every session holds (within a --scenario
    /// or seeds given); sessions that do not make one scenarios × seeds grid are refused,
    /// saying so, before anything is written.
    #[test]
    #[ignore = "needs SUMO; scripts/test runs it"]
    fn replay_grids_come_from_the_sessions() {
        let dir = support::bin::scratch();
        for (scenario, seed, out) in [("turn-back", "4", "a"), ("single-crossing", "5", "b")] {
            let o = run(&["run", "--scenario", scenario, "--seed", seed, "--out-dir", out], dir.path());
            assert!(o.status.success(), "{}", text(&o).1);
        }
        let (a, b) = (session_in(&dir.path().join("a")), session_in(&dir.path().join("b")));
        let both = dir.path().join("both.jsonl");
        std::fs::write(&both, std::fs::read_to_string(&a).unwrap() + &std::fs::read_to_string(&b).unwrap()).unwrap();
        let replay = |p: &Path| format!("replay:{}", p.display());
        // Two sessions with nothing in common; one session holding (turn-back, 4) and
        // (single-crossing, 5), which is no 2 × 2 grid.
        for policies in [format!("{},{}", replay(&a), replay(&b)), replay(&both)] {
            let o = run(&["batch", "--policy", &policies, "--out-dir", "r"], dir.path());
            let (_, err) = text(&o);
            assert_eq!(o.status.code(), Some(2), "{err}");
            assert!(err.contains("scenarios × seeds grid") && !err.contains("leave out"), "{err}");
            assert!(!dir.path().join("r").exists());
        }
        // Within a scenario given, the seeds are the session's for it.
        let o = run(&["batch", "--policy", &replay(&both), "--scenario", "single-crossing", "--out-dir", "r"], dir.path());
        let (out, err) = text(&o);
        assert!(o.status.success(), "{out}{err}");
        assert!(out.contains("| single-crossing | replay:") && err.contains("1 episodes"), "{out}{err}");
        let o = run(&["run", "--policy", &replay(&both), "--scenario", "turn-back", "--out-dir", "r2"], dir.path());
        let (out, err) = text(&o);
        assert!(o.status.success() && out.contains("scenario: turn-back (seed 4)"), "{out}{err}");
    }

    /// The libsumo backend (SUMO's library in worker processes, two at once) gives the
    /// TraCI backend's results and session records, apart from wall time and the
    /// simulator's name: rule policies, knn, a replay; 5 scenarios × 4 seeds, background
    /// traffic and stopped vehicles among them (the 5 × 20 check in docs/results.md is this grid on
    /// the release build).
    #[test]
    #[ignore = "needs SUMO; scripts/test runs it"]
    fn the_libsumo_backend_gives_the_traci_backends_results() {
        let dir = support::bin::scratch();
        let d = dir.path();
        let bank = format!("{}/memory_store/scenes.jsonl", support::bin::ROOT);
        let grid = [
            "batch",
            "--scenario",
            "occluded-child,vehicle-traffic,three-pedestrians,turn-back,kerb-dart",
            "--seeds",
            "4",
            "--policy",
            "expert,knn,plan:23,random:7",
            "--memory",
            &bank,
            "-j",
            "2",
            "-q",
        ];
        for (sim, out) in [("traci", "t"), ("libsumo", "l")] {
            let o = run(&[&grid[..], &["--sim", sim, "--out-dir", out]].concat(), d);
            let (_, err) = text(&o);
            assert!(o.status.success(), "{sim}: {err}");
            assert!(err.contains(if sim == "libsumo" { "(libsumo, API" } else { "(TraCI API" }), "the trailer names the backend: {err}");
        }
        let replay = format!("replay:{}", d.join("t/sessions/occluded-child__knn__seed2.jsonl").display());
        for (sim, out) in [("traci", "t/replay"), ("libsumo", "l/replay")] {
            let o = run(&["batch", "--policy", &replay, "--sim", sim, "--out-dir", out, "-q"], d);
            assert!(o.status.success(), "{sim}: {}", text(&o).1);
        }
        for (a, b) in [("t", "l"), ("t/replay", "l/replay")] {
            let (a, b) = (d.join(a), d.join(b));
            for f in ["episodes.csv", "summary.md"] {
                assert_eq!(std::fs::read_to_string(a.join(f)).unwrap(), std::fs::read_to_string(b.join(f)).unwrap(), "{f}");
            }
            let results = |p: &Path| {
                let mut v = support::results::without_wall(
                    serde_json::from_str(&std::fs::read_to_string(p.join("results.json")).unwrap()).unwrap(),
                );
                let sim = v["simulator"].take();
                (v, sim)
            };
            let ((ra, sa), (rb, sb)) = (results(&a), results(&b));
            assert_eq!(ra, rb);
            assert!(sa.as_str().unwrap().contains("TraCI") && sb.as_str().unwrap().contains("libsumo"), "{sa} {sb}");
            let mut names: Vec<_> = std::fs::read_dir(a.join("sessions")).unwrap().map(|e| e.unwrap().file_name()).collect();
            names.sort();
            assert!(!names.is_empty());
            for n in names {
                let lines = |p: PathBuf| -> Vec<serde_json::Value> {
                    std::fs::read_to_string(&p)
                        .unwrap()
                        .lines()
                        .map(|l| support::results::without_wall(serde_json::from_str(l).unwrap()))
                        .collect()
                };
                assert_eq!(lines(a.join("sessions").join(&n)), lines(b.join("sessions").join(&n)), "{n:?}");
            }
        }
    }

    /// The batch process's children whose command line holds `arg`.
    fn children_with(parent: u32, arg: &str) -> Vec<u32> {
        let mut found = vec![];
        for e in std::fs::read_dir("/proc").unwrap().flatten() {
            let Ok(pid) = e.file_name().to_string_lossy().parse::<u32>() else { continue };
            let (Ok(stat), Ok(cmd)) = (std::fs::read_to_string(e.path().join("stat")), std::fs::read(e.path().join("cmdline"))) else {
                continue;
            };
            // pid (comm) state ppid ...: the comm may hold spaces, so read after the last ')'.
            let ppid = stat.rsplit_once(')').and_then(|(_, rest)| rest.split_whitespace().nth(1)).and_then(|p| p.parse::<u32>().ok());
            if ppid == Some(parent) && cmd.split(|b| *b == 0).any(|a| a == arg.as_bytes()) {
                found.push(pid);
            }
        }
        found
    }

    /// `--gui` runs sumo-gui over TraCI whatever the backend: here a stand-in for
    /// sumo-gui (sumo itself, without the GUI's own options) named by `[sumo] gui_binary`.
    #[test]
    #[ignore = "needs SUMO; scripts/test runs it"]
    fn the_gui_runs_over_traci_whatever_the_backend() {
        let dir = support::bin::scratch();
        let gui = dir.path().join("fake-sumo-gui");
        std::fs::write(
            &gui,
            "#!/bin/sh\n# sumo-gui's own options are not sumo's (nor is its view: sumo declines the view's commands)\nfor a in \"$@\"; do shift; case \"$a\" in --start|--quit-on-end) ;; --delay|--window-size) skip=1 ;; *) if [ -n \"$skip\" ]; then skip=; else set -- \"$@\" \"$a\"; fi ;; esac; done\nexec sumo \"$@\"\n",
        )
        .unwrap();
        std::fs::set_permissions(&gui, std::os::unix::fs::PermissionsExt::from_mode(0o755)).unwrap();
        // netconvert is looked for beside the SUMO binary in use.
        let netconvert = std::env::split_paths(&std::env::var_os("PATH").unwrap_or_default())
            .map(|d| d.join("netconvert"))
            .find(|p| p.is_file())
            .expect("netconvert on PATH");
        std::os::unix::fs::symlink(netconvert, dir.path().join("netconvert")).unwrap();
        let cfg = dir.path().join("c.toml");
        std::fs::write(&cfg, format!("[sumo]\ngui_binary = \"{}\"\nbackend = \"libsumo\"\n", gui.display())).unwrap();
        let o = run(&["run", "--config", cfg.to_str().unwrap(), "--gui", "--gui-speed", "0", "--seed", "2", "--out-dir", "s"], dir.path());
        let (out, err) = text(&o);
        assert!(o.status.success(), "{out}{err}");
        let header = out.lines().next().unwrap_or_default();
        assert!(header.contains("(TraCI API") && header.contains("gui"), "{header}");
        assert!(out.contains("outcome: finished"), "{out}");
    }

    /// libsumo runs each batch worker's episodes in a process of its own: one killed in
    /// the middle of the grid costs that episode only, reported as errored (naming the
    /// worker and how it ended), and the batch runs every other episode to its end with a
    /// fresh worker.
    #[test]
    #[ignore = "needs SUMO; scripts/test runs it"]
    fn a_killed_libsumo_worker_errs_its_episode_and_the_batch_goes_on() {
        let dir = support::bin::scratch();
        let d = dir.path();
        let args = [
            "batch",
            "--sim",
            "libsumo",
            "-j",
            "2",
            "--scenario",
            "three-pedestrians",
            "--policy",
            "expert",
            "--seeds",
            "40",
            "--allow-errors",
        ];
        let child = bin()
            .args(args)
            .args(["--out-dir", "res", "-q"])
            .current_dir(d)
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(60);
        // Mid-grid: some sessions written, both workers up.
        let workers_at_kill = loop {
            assert!(std::time::Instant::now() < deadline, "the batch's workers did not show");
            let written = std::fs::read_dir(d.join("res/sessions")).map(|r| r.count()).unwrap_or(0);
            let workers = children_with(child.id(), "__episode-worker");
            if written >= 4 && workers.len() == 2 {
                break workers;
            }
            std::thread::sleep(std::time::Duration::from_millis(20));
        };
        let (victim, other) = (workers_at_kill[0], workers_at_kill[1]);
        // SAFETY: a signal to a process of this test's own batch.
        assert_eq!(unsafe { libc::kill(victim as i32, libc::SIGKILL) }, 0);
        let o = child.wait_with_output().unwrap();
        let (out, err) = text(&o);
        assert_eq!(o.status.code(), Some(0), "--allow-errors: {out}{err}");
        let results: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(d.join("res/results.json")).unwrap()).unwrap();
        let c = &results["conditions"][0];
        assert_eq!((c["episodes"].as_u64(), c["errors"].as_u64()), (Some(40), Some(1)), "{c}");
        let csv = std::fs::read_to_string(d.join("res/episodes.csv")).unwrap();
        let errored: Vec<&str> = csv.lines().filter(|l| l.contains("SUMO worker process")).collect();
        assert_eq!(errored.len(), 1, "{csv}");
        assert!(errored[0].contains(&format!("process {victim}")) && errored[0].contains("SIGKILL"), "{}", errored[0]);
        assert_eq!(csv.lines().filter(|l| l.contains(",finished,")).count(), 39, "{csv}");
        assert!(!Path::new(&format!("/proc/{other}")).exists(), "the batch's workers end with it");
    }

    /// Errored episodes count in the denominator, the summary names them, and the batch
    /// exits 1 unless --allow-errors. The error: a replay whose session lost the end of one
    /// of its two episodes.
    #[test]
    #[ignore = "needs SUMO; scripts/test runs it"]
    fn errored_episodes_count_and_fail_the_batch() {
        let dir = support::bin::scratch();
        let o = run(&["run", "--scenario", "turn-back", "--seed-range", "4-5", "--out-dir", "s"], dir.path());
        assert!(o.status.success(), "{}", text(&o).1);
        let mut sessions: Vec<PathBuf> = std::fs::read_dir(dir.path().join("s")).unwrap().map(|e| e.unwrap().path()).collect();
        sessions.sort_by_key(|p| p.display().to_string().contains("seed5"));
        let whole = std::fs::read_to_string(&sessions[0]).unwrap();
        let cut: Vec<String> = std::fs::read_to_string(&sessions[1]).unwrap().lines().take(4).map(String::from).collect();
        let both = dir.path().join("both.jsonl");
        std::fs::write(&both, format!("{whole}{}\n", cut.join("\n"))).unwrap();
        let replay = format!("replay:{}", both.display());
        let args = ["batch", "--policy", &replay, "--out-dir", "res"];
        let o = run(&args, dir.path());
        let (out, err) = text(&o);
        assert_eq!(o.status.code(), Some(1), "{out}{err}");
        assert!(err.contains("1 episode(s) ended in an error") && err.contains("--allow-errors"), "{err}");
        let results: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.path().join("res/results.json")).unwrap()).unwrap();
        let c = &results["conditions"][0];
        assert_eq!((c["episodes"].as_u64(), c["errors"].as_u64()), (Some(2), Some(1)), "{c}");
        assert!(c["success_rate"].as_f64().unwrap() <= 0.5 + 1e-9, "errored episodes are in the denominator: {c}");
        assert!(out.contains("| timeouts | too slow | truncated | errors |"), "{out}");
        let o = run(&[&args[..], &["--allow-errors"]].concat(), dir.path());
        assert_eq!(o.status.code(), Some(0), "{}", text(&o).1);
    }

    #[test]
    #[ignore = "needs SUMO; scripts/test runs it"]
    fn batch_writes_results_csv_and_summary() {
        let dir = support::bin::scratch();
        let o = run(
            &["batch", "--scenario", "single-crossing,bidirectional", "--seeds", "3", "--policy", "expert,constant", "--out-dir", "res"],
            dir.path(),
        );
        let (out, err) = text(&o);
        assert!(o.status.success(), "{out}{err}");
        let res = dir.path().join("res");
        let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(res.join("results.json")).unwrap()).unwrap();
        let conds = json["conditions"].as_array().unwrap();
        assert_eq!(conds.len(), 4);
        for c in conds {
            for key in [
                "scenario",
                "policy",
                "episodes",
                "success_rate",
                "success_ci_low",
                "success_ci_high",
                "avg_speed_mean",
                "steps_mean",
                "min_ped_distance_mean",
                "min_lateral_mean",
                "min_ttc_mean",
                "ttf_mean",
                "errors",
                "min_ped_distance_ci_low",
                "min_ped_distance_ci_high",
            ] {
                assert!(c.get(key).is_some(), "{key} missing in {c}");
            }
            assert_eq!(c["episodes"], 3);
        }
        let expert = conds.iter().find(|c| c["scenario"] == "single-crossing" && c["policy"] == "expert").unwrap();
        assert_eq!(expert["success_rate"], 1.0);
        let csv = std::fs::read_to_string(res.join("episodes.csv")).unwrap();
        assert_eq!(csv.lines().count(), 1 + 12);
        assert!(std::fs::read_to_string(res.join("summary.md")).unwrap().contains("| single-crossing | expert | 3 |"));
        assert_eq!(std::fs::read_dir(res.join("sessions")).unwrap().count(), 12);
    }

    #[test]
    #[ignore = "needs SUMO; scripts/test runs it"]
    fn sumo_dies_with_the_program() {
        // TraCI's sumo process, and libsumo's worker process.
        for (sim, program) in [("traci", "sumo"), ("libsumo", "__episode-worker")] {
            sumo_dies_with_the_program_on(sim, program);
        }
    }

    fn sumo_dies_with_the_program_on(sim: &str, program: &str) {
        let dir = support::bin::scratch();
        let mut child = bin()
            .args(["batch", "--sim", sim, "--scenario", "three-pedestrians", "--seeds", "5000", "--no-sessions", "--out-dir", "res"])
            .current_dir(dir.path())
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        let pid = child.id();
        // Wait for the SUMO child to appear.
        let mut sumo = None;
        for _ in 0..200 {
            // SUMO is started by a batch worker thread: look at every thread's children.
            let children: String = std::fs::read_dir(format!("/proc/{pid}/task"))
                .into_iter()
                .flatten()
                .flatten()
                .filter_map(|t| std::fs::read_to_string(t.path().join("children")).ok())
                .collect::<Vec<_>>()
                .join(" ");
            // A child caught between fork and exec still shows our own command line: wait for SUMO's.
            let started = children.split_whitespace().filter_map(|c| c.parse::<u32>().ok()).find(|c| {
                let cmd = std::fs::read_to_string(format!("/proc/{c}/cmdline")).unwrap_or_default();
                let mut args = cmd.split('\0');
                match program {
                    "sumo" => args.next().is_some_and(|a| a.ends_with("sumo")),
                    arg => args.nth(1) == Some(arg),
                }
            });
            if started.is_some() {
                sumo = started;
                break;
            }
            std::thread::sleep(std::time::Duration::from_millis(25));
        }
        let Some(sumo) = sumo else {
            let _ = child.kill();
            panic!("crosswalk --sim {sim} started no {program}");
        };
        let cmdline = std::fs::read_to_string(format!("/proc/{sumo}/cmdline")).unwrap_or_default();
        assert!(cmdline.contains(program), "{cmdline}");
        // SAFETY: signalling the child we spawned.
        unsafe { libc::kill(pid as i32, libc::SIGTERM) };
        child.wait().unwrap();
        let mut gone = false;
        for _ in 0..100 {
            let stat = std::fs::read_to_string(format!("/proc/{sumo}/stat")).unwrap_or_default();
            if stat.is_empty() || stat.split(' ').nth(2) == Some("Z") {
                gone = true;
                break;
            }
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        assert!(gone, "{program} {sumo} outlived crosswalk --sim {sim}");
    }

    #[test]
    #[ignore = "needs SUMO; scripts/test runs it"]
    fn batch_with_memory_records_the_bank_and_neighbours() {
        let dir = support::bin::scratch();
        let bank = concat!(env!("CARGO_MANIFEST_DIR"), "/memory_store/turn-back.jsonl");
        let o = run(
            &["batch", "--scenario", "turn-back", "--seeds", "2", "--policy", "expert", "--memory", bank, "--out-dir", "res"],
            dir.path(),
        );
        let (out, err) = text(&o);
        assert!(o.status.success(), "{out}{err}");
        let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.path().join("res/results.json")).unwrap()).unwrap();
        let b = &json["conditions"][0]["bank"];
        assert_eq!(b["id"], "turn-back");
        assert_eq!(b["entries"], 114);
        assert_eq!(b["content_hash"].as_str().unwrap().len(), 16);
        let session = session_in(&dir.path().join("res/sessions"));
        let text = std::fs::read_to_string(session).unwrap();
        assert!(text.contains("\"neighbours\":[{\"id\":\"turn-back-"), "sessions record neighbour ids");
        let o = run(&["run", "--memory", "no/such/bank"], dir.path());
        assert_eq!(o.status.code(), Some(2));
    }
}

/// Needs SUMO and the local model server; scripts/test runs it: ignored by a plain `cargo test`, run with
/// `cargo test -- --ignored needs_model::` or `scripts/test`.
mod needs_model {
    use super::*;

    #[test]
    #[ignore = "needs SUMO and the local model server; scripts/test runs it"]
    fn experiments_quick_writes_the_table_and_plots() {
        let dir = support::bin::scratch();
        let cache = dir.path().join("cache");
        let cfg = dir.path().join("c.toml");
        std::fs::write(&cfg, format!("[llm]\ncache_dir = \"{}\"\n", cache.display())).unwrap();
        // One small grid, run whole here and in two shards below.
        let grid =
            ["experiments", "--quick", "--seeds", "3", "--llm-seeds", "1", "--llm-decisions", "2", "--config", cfg.to_str().unwrap()];
        let o = run(&[&grid[..], &["--train-steps", "300", "--out-dir", "ex"]].concat(), dir.path());
        let (out, err) = text(&o);
        assert!(o.status.success(), "{out}{err}");
        let ex = dir.path().join("ex");
        let table = std::fs::read_to_string(ex.join("table.md")).unwrap();
        for want in [
            "| paper model | paper % |",
            "Dueling DQN",
            "RPF",
            "DQN (trained on single crossing)",
            "LLM, no memory",
            "LLM, memory (single-crossing bank)",
            "| 96.0 |",
        ] {
            assert!(table.contains(want), "{want} missing from\n{table}");
        }
        assert!(std::fs::read_to_string(ex.join("latency.md")).unwrap().contains("Latency per decision"));
        let csv = std::fs::read_to_string(ex.join("table.csv")).unwrap();
        assert_eq!(
            csv.lines().count(),
            1 + 6 + 13,
            "the gate (expert + 5 blind), then one row per reference cell (3 + 4 + 2 + 4, with the two knn rows)"
        );
        assert!(table.contains("| kNN vote of the single-crossing bank (no model) | single-crossing | knn |"), "{table}");
        assert!(err.contains("expected wall time ≈"), "the grid says what it will cost before it starts: {err}");
        assert!(err.contains("ETA"), "progress with an ETA: {err}");
        for want in [
            "| 0 gate | rule-based expert (yields) | single-crossing | expert |",
            "| 0 gate | blind: always turn_left | single-crossing | constant:turn_left |",
        ] {
            assert!(table.contains(want), "{want} missing from\n{table}");
        }
        assert!(csv.lines().next().unwrap().contains("safe_success,safe_ci_low,safe_ci_high,near_miss"), "{csv}");
        for svg in ["min_distance.svg", "min_lateral.svg", "trajectories.svg"] {
            let s = std::fs::read_to_string(ex.join(svg)).unwrap();
            assert!(s.starts_with("<svg") && s.contains("</svg>"), "{svg}");
        }
        for w in ["dqn-single-crossing", "dueling-vehicle-traffic", "rpf-vehicle-traffic"] {
            assert!(ex.join("weights").join(format!("{w}.safetensors")).is_file(), "{w}");
        }

        // The same grid in two shards (sharing the trained weights and, read-only, the
        // response cache), merged: the same table, CSV and plots.
        for i in 0..2 {
            let shard = format!("{i}/2");
            let o = run(&[&grid[..], &["--weights", "ex/weights", "--out-dir", "exs", "--shard", &shard]].concat(), dir.path());
            let (out, err) = text(&o);
            assert!(o.status.success(), "{out}{err}");
            assert!(out.contains(&format!("shard {shard} written to")), "{out}");
        }
        let o = run(&["merge", "exs", "--out-dir", "exm"], dir.path());
        let (out, err) = text(&o);
        assert!(o.status.success(), "{out}{err}");
        for f in ["table.md", "table.csv", "min_distance.svg", "min_lateral.svg", "trajectories.svg"] {
            let (a, b) = (std::fs::read(ex.join(f)).unwrap(), std::fs::read(dir.path().join("exm").join(f)).unwrap());
            assert!(
                a == b,
                "{f} differs between the unsharded and the merged run:\n{}\n---\n{}",
                String::from_utf8_lossy(&a),
                String::from_utf8_lossy(&b)
            );
        }
        // A shard without the trained weights is told how to get them.
        let o = run(&["experiments", "--quick", "--weights", "nowhere", "--out-dir", "x", "--shard", "0/2"], dir.path());
        let (_, err) = text(&o);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.contains("--train-only --weights nowhere"), "{err}");
    }
}
