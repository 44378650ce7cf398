//! The local default: llama.cpp's HTTP server from the PyPI wheel `xllamacpp`, serving a
//! small model installed by `scripts/setup`. `--llm local` reuses a server that already
//! answers on the configured port, or starts one on a free port, waits for /health, and
//! stops it on exit (the same process guard as SUMO).

use super::{ApiKind, Endpoint, LlmSetupError};
use crosswalk_base::process::{free_port, ProcessGuard};
use serde::{Deserialize, Serialize};
use std::io::{Read, Write};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LocalConfig {
    /// Python of the virtual environment with xllamacpp (default:
    /// $CROSSWALK_LLM_HOME/llm-venv/bin/python, $CROSSWALK_LLM_HOME defaulting to
    /// ~/.local/share/crosswalk).
    pub python: String,
    /// Threads for the server (1 is faster while anything else runs on a 2-core machine).
    pub threads: u32,
    /// Parallel slots.
    pub parallel: u32,
    /// Context shared by all slots, tokens.
    pub ctx: u32,
    /// Reuse a server already answering on this port; 0: always start our own.
    pub port: u16,
    pub startup_timeout_s: f64,
}

impl Default for LocalConfig {
    fn default() -> Self {
        LocalConfig { python: String::new(), threads: 2, parallel: 2, ctx: 8192, port: 0, startup_timeout_s: 120.0 }
    }
}

pub fn llm_home() -> PathBuf {
    std::env::var_os("CROSSWALK_LLM_HOME")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(std::env::var_os("HOME").unwrap_or_else(|| "/root".into())).join(".local/share/crosswalk"))
}

/// A running local server (None when an existing one was reused).
pub struct LocalServer {
    pub guard: Option<ProcessGuard>,
    pub url: String,
    _dir: Option<tempfile::TempDir>,
}

/// GET `path` on 127.0.0.1:port: (status, body) if something answers HTTP there.
fn get(port: u16, path: &str, timeout: Duration) -> Option<(u16, String)> {
    let mut s = TcpStream::connect_timeout(&([127, 0, 0, 1], port).into(), timeout).ok()?;
    s.set_read_timeout(Some(timeout)).ok()?;
    s.set_write_timeout(Some(timeout)).ok()?;
    write!(s, "GET {path} HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n").ok()?;
    let mut buf = Vec::new();
    let _ = s.take(1 << 20).read_to_end(&mut buf);
    let text = String::from_utf8_lossy(&buf).to_string();
    let status = text.split_whitespace().nth(1)?.parse().ok()?;
    Some((status, text.split_once("\r\n\r\n").map_or(String::new(), |(_, b)| b.to_string())))
}

/// GET /health: Some(status) if something answers HTTP on the port (503 while loading).
pub fn health(port: u16, timeout: Duration) -> Option<u16> {
    get(port, "/health", timeout).map(|(status, _)| status)
}

/// A part of the model file name, to tell which model a running server has.
fn file_hint(model: &str) -> &str {
    match model {
        "smollm2" => "SmolLM2-135M",
        "gemma3-270m" => "gemma-3-270m",
        path => Path::new(path).file_name().and_then(|f| f.to_str()).unwrap_or(path),
    }
}

/// Built-in chat template for models without their own.
fn chat_template(model: &str) -> Option<&'static str> {
    (model == "gemma3-270m").then_some("gemma")
}

pub fn start(model: &str, cfg: &LocalConfig, data_dir: &Path) -> Result<(LocalServer, Endpoint), LlmSetupError> {
    let endpoint = |url: &str| Endpoint { kind: ApiKind::OpenAi, url: url.to_string(), model: model.to_string(), llama_cpp: true };
    let serves_model = |port| {
        health(port, Duration::from_millis(500)) == Some(200)
            && get(port, "/v1/models", Duration::from_secs(2)).is_some_and(|(_, body)| body.contains(file_hint(model)))
    };
    if cfg.port != 0 && serves_model(cfg.port) {
        let url = format!("http://127.0.0.1:{}", cfg.port);
        return Ok((LocalServer { guard: None, url: url.clone(), _dir: None }, endpoint(&url)));
    }
    let python = if cfg.python.is_empty() { llm_home().join("llm-venv/bin/python") } else { PathBuf::from(&cfg.python) };
    if !python.is_file() {
        return Err(LlmSetupError::Local(format!(
            "the local LLM server is not installed ({} is missing): run scripts/setup, or pass --llm ollama:MODEL@URL / openai:MODEL@URL",
            python.display()
        )));
    }
    let script = data_dir.join("scripts/llm_server.py");
    if !script.is_file() {
        return Err(LlmSetupError::Local(format!("{} is missing", script.display())));
    }
    let dir = tempfile::Builder::new()
        .prefix("crosswalk-llm-")
        .tempdir()
        .map_err(|e| LlmSetupError::Io(format!("cannot create a folder for the LLM server log: {e}")))?;
    let port = free_port().map_err(|e| LlmSetupError::Io(format!("no free port: {e}")))?;
    let mut cmd = Command::new(&python);
    cmd.arg(&script)
        .args(["--model", model, "--port", &port.to_string()])
        .args(["--threads", &cfg.threads.to_string(), "--parallel", &cfg.parallel.to_string(), "--ctx", &cfg.ctx.to_string()])
        .args(["--cache", &llm_home().join("models").display().to_string()]);
    if let Some(t) = chat_template(model) {
        cmd.args(["--chat-template", t]);
    }
    let log = dir.path().join("llm-server.log");
    let mut guard = ProcessGuard::spawn(cmd, "llm-server", &log, None)
        .map_err(|e| LlmSetupError::Local(format!("cannot start {}: {e}", python.display())))?;
    let deadline = Instant::now() + Duration::from_secs_f64(cfg.startup_timeout_s);
    loop {
        if let Some(status) = guard.exited() {
            return Err(LlmSetupError::Local(format!("the local LLM server exited ({status}) while starting:\n{}", guard.log_tail(2000))));
        }
        // 503 while the model loads.
        if health(port, Duration::from_millis(500)) == Some(200) {
            break;
        }
        if Instant::now() > deadline {
            return Err(LlmSetupError::Local(format!(
                "the local LLM server did not become healthy within {} s:\n{}",
                cfg.startup_timeout_s,
                guard.log_tail(2000)
            )));
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    let url = format!("http://127.0.0.1:{port}");
    Ok((LocalServer { guard: Some(guard), url: url.clone(), _dir: Some(dir) }, endpoint(&url)))
}
