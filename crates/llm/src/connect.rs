//! The `[llm]` config section and connecting to the server it names (starting the local
//! one when none listens).

use super::{local, Endpoint, LlmClient, LlmParams, LlmSetupError, LlmSpec, ResponseCache};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// The `[llm]` section of the config.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LlmConfig {
    /// `local`, `local:MODEL`, `ollama:MODEL@URL`, `openai:MODEL@URL`.
    pub spec: String,
    pub params: LlmParams,
    pub local: local::LocalConfig,
    /// Cache answers on disk.
    pub cache: bool,
    /// A decision whose confidence in its action (`llm::confidence`) is below this is
    /// unsure: where `curate --pause unsure` stops, and what the audit's `unsure` filter
    /// keeps.
    pub unsure_below: f64,
    /// Default: $XDG_CACHE_HOME/crosswalk/llm (or ~/.cache/crosswalk/llm).
    pub cache_dir: String,
    /// A shard's own cache: answers are written there, and read from there or from the
    /// shared cache (which is never written).
    #[serde(skip)]
    pub shard_cache: Option<std::path::PathBuf>,
}

impl Default for LlmConfig {
    fn default() -> Self {
        LlmConfig {
            spec: "local".into(),
            params: LlmParams::default(),
            local: local::LocalConfig::default(),
            cache: true,
            unsure_below: 0.6,
            cache_dir: String::new(),
            shard_cache: None,
        }
    }
}

impl LlmConfig {
    pub fn cache_path(&self) -> std::path::PathBuf {
        if !self.cache_dir.is_empty() {
            return self.cache_dir.clone().into();
        }
        let base = std::env::var_os("XDG_CACHE_HOME")
            .map(std::path::PathBuf::from)
            .unwrap_or_else(|| std::path::PathBuf::from(std::env::var_os("HOME").unwrap_or_else(|| "/root".into())).join(".cache"));
        base.join("crosswalk/llm")
    }
}

/// A connected client, and the local server it talks to when the program started one
/// (stopped when this is dropped).
pub struct Connection {
    pub client: Arc<LlmClient>,
    pub local: Option<local::LocalServer>,
}

/// Connect as the config says: start or reuse the local server, build the client, and
/// check that the server answers — one clear error naming the URL otherwise.
pub fn connect(cfg: &LlmConfig, data_dir: &std::path::Path) -> Result<Connection, LlmSetupError> {
    let spec = LlmSpec::parse(&cfg.spec).map_err(|e| LlmSetupError::Spec(e.0))?;
    let (endpoints, local) = match spec {
        LlmSpec::Remote { kind, model, url } => (vec![Endpoint { kind, url, model, llama_cpp: false }], None),
        LlmSpec::Pool { kind, model, urls } => {
            (urls.into_iter().map(|url| Endpoint { kind, url, model: model.clone(), llama_cpp: false }).collect(), None)
        }
        LlmSpec::Local { model } => {
            let (server, ep) = local::start(&model, &cfg.local, data_dir)?;
            (vec![ep], Some(server))
        }
    };
    let cache = if cfg.cache {
        let shared = cfg.cache_path();
        let dir = cfg.shard_cache.clone().unwrap_or_else(|| shared.clone());
        let cache =
            ResponseCache::open(&dir).map_err(|e| LlmSetupError::Io(format!("cannot open the response cache {}: {e}", dir.display())))?;
        Some(if dir != shared { cache.also_read(&shared) } else { cache })
    } else {
        None
    };
    let mut client = LlmClient::pool(endpoints, cfg.params.clone(), cache)?;
    client.check()?;
    Ok(Connection { client: Arc::new(client), local })
}
