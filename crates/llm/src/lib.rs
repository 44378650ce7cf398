//! Language-model clients: Ollama's native API and the OpenAI-compatible API (llama.cpp
//! server, vLLM, LM Studio, hosted services), the local llama.cpp server the program
//! starts itself, the answer constraint (JSON schema or grammar), and the response cache.
//!
//! Requests run on a small tokio runtime owned by the client; callers outside it get a
//! handle to wait on, so the synchronous episode loop can keep a request in flight while
//! the current action executes.

pub mod cache;
pub mod confidence;
mod connect;
pub mod http;
pub mod local;
pub mod ollama;
pub mod openai;
pub mod schema;

use crosswalk_base::error::{BadInput, Classify, Kind};
use serde::{Deserialize, Serialize};
use std::sync::atomic::{AtomicU32, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

pub use cache::ResponseCache;
pub use connect::{connect, Connection, LlmConfig};

/// Which API a server speaks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ApiKind {
    Ollama,
    OpenAi,
}

/// What `--llm` selects.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub enum LlmSpec {
    Remote {
        kind: ApiKind,
        model: String,
        url: String,
    },
    /// Several servers of one model: requests go to the least-loaded healthy one.
    Pool {
        kind: ApiKind,
        model: String,
        urls: Vec<String>,
    },
    /// The local llama.cpp server with one of the installed models.
    Local {
        model: String,
    },
}

pub const OLLAMA_DEFAULT_URL: &str = "http://127.0.0.1:11434";
pub const OPENAI_DEFAULT_URL: &str = "http://localhost:8080";

/// The server of `ollama:MODEL` without a URL: `$OLLAMA_HOST` read as the ollama CLI reads
/// it (`host`, `host:port`, `http://host:port`, `https://host`; port 11434 unless a scheme
/// is given, then 80 or 443), else http://127.0.0.1:11434.
pub fn ollama_host_url(value: Option<&str>) -> String {
    let s = value.map(|v| v.trim().trim_matches(|c| c == '"' || c == '\'')).unwrap_or("");
    if s.is_empty() {
        return OLLAMA_DEFAULT_URL.to_string();
    }
    let (scheme, rest, default_port) = match s.split_once("://") {
        None => ("http", s, "11434"),
        Some(("https", r)) => ("https", r, "443"),
        Some((scheme, r)) => (scheme, r, if scheme == "http" { "80" } else { "11434" }),
    };
    let (hostport, path) = rest.split_once('/').map_or((rest, ""), |(h, p)| (h, p));
    let (host, port) = match hostport.rsplit_once(':') {
        Some((h, p)) if !h.is_empty() && !h.ends_with(':') && p.parse::<u16>().is_ok() => (h.to_string(), p.to_string()),
        Some(("", p)) if p.parse::<u16>().is_ok() => ("127.0.0.1".to_string(), p.to_string()),
        _ if hostport.is_empty() => ("127.0.0.1".to_string(), default_port.to_string()),
        _ => (hostport.to_string(), default_port.to_string()),
    };
    let path = path.trim_end_matches('/');
    if path.is_empty() {
        format!("{scheme}://{host}:{port}")
    } else {
        format!("{scheme}://{host}:{port}/{path}")
    }
}

/// The server of `openai:MODEL` without a URL: `$OPENAI_BASE_URL` (as the OpenAI SDKs read
/// it, e.g. https://api.example.com/v1; a trailing /v1 is dropped, the client adds it),
/// else http://localhost:8080 (the llama.cpp server).
pub fn openai_base_url(value: Option<&str>) -> String {
    match value.map(str::trim).filter(|v| !v.is_empty()) {
        Some(v) => v.trim_end_matches('/').trim_end_matches("/v1").trim_end_matches('/').to_string(),
        None => OPENAI_DEFAULT_URL.to_string(),
    }
}

impl LlmSpec {
    /// One spec, or a pool: comma-separated specs of one kind and model, where a part
    /// after the first may be a bare URL (`openai:m@http://a:8080,http://b:8080`). A spec
    /// without a URL takes `$OLLAMA_HOST` or `$OPENAI_BASE_URL`.
    pub fn parse(spec: &str) -> Result<LlmSpec, BadInput> {
        LlmSpec::parse_env(spec, &|k| std::env::var(k).ok())
    }

    /// `parse`, with the environment read through `env`.
    pub fn parse_env(spec: &str, env: &dyn Fn(&str) -> Option<String>) -> Result<LlmSpec, BadInput> {
        let parts: Vec<&str> = spec.split(',').map(str::trim).filter(|p| !p.is_empty()).collect();
        if parts.len() <= 1 {
            return LlmSpec::parse_one(spec, env);
        }
        let (kind, model, first) = match LlmSpec::parse_one(parts[0], env)? {
            LlmSpec::Remote { kind, model, url } => (kind, model, url),
            _ => {
                return Err(BadInput(format!(
                    "`{spec}`: a pool lists servers of one model as ollama:MODEL@URL or openai:MODEL@URL (a `local` server is one server; start more with scripts/llm_server.py and list their URLs)"
                )))
            }
        };
        let mut urls = vec![first];
        for p in &parts[1..] {
            let one = if p.starts_with("http://") || p.starts_with("https://") {
                LlmSpec::Remote { kind, model: model.clone(), url: p.trim_end_matches('/').to_string() }
            } else {
                LlmSpec::parse_one(p, env)?
            };
            match one {
                LlmSpec::Remote { kind: k, model: m, url } if k == kind && m == model => {
                    if urls.contains(&url) {
                        return Err(BadInput(format!("`{spec}`: {url} is listed twice")));
                    }
                    urls.push(url)
                }
                _ => return Err(BadInput(format!("`{spec}`: `{p}` is not the same model as `{}`: a pool serves one model", parts[0]))),
            }
        }
        Ok(LlmSpec::Pool { kind, model, urls })
    }

    /// `ollama:MODEL[@URL]`, `openai:MODEL[@URL]`, `local[:MODEL]`.
    fn parse_one(spec: &str, env: &dyn Fn(&str) -> Option<String>) -> Result<LlmSpec, BadInput> {
        let spec = spec.trim();
        let remote = |kind: ApiKind, rest: &str| -> Result<LlmSpec, BadInput> {
            let (model, url) = match rest.rsplit_once('@') {
                Some((m, u)) => (m, u.trim_end_matches('/').to_string()),
                None => (
                    rest,
                    match kind {
                        ApiKind::Ollama => ollama_host_url(env("OLLAMA_HOST").as_deref()),
                        ApiKind::OpenAi => openai_base_url(env("OPENAI_BASE_URL").as_deref()),
                    },
                ),
            };
            if model.is_empty() {
                return Err(BadInput(format!("`{spec}`: the model name is missing")));
            }
            if !(url.starts_with("http://") || url.starts_with("https://")) {
                return Err(BadInput(format!("`{spec}`: the URL `{url}` must start with http:// or https://")));
            }
            Ok(LlmSpec::Remote { kind, model: model.to_string(), url })
        };
        if spec == "local" {
            return Ok(LlmSpec::Local { model: "smollm2".into() });
        }
        if let Some(m) = spec.strip_prefix("local:") {
            return Ok(LlmSpec::Local { model: m.to_string() });
        }
        if let Some(rest) = spec.strip_prefix("ollama:") {
            return remote(ApiKind::Ollama, rest);
        }
        if let Some(rest) = spec.strip_prefix("openai:") {
            return remote(ApiKind::OpenAi, rest);
        }
        Err(BadInput(format!("unknown LLM spec `{spec}`; expected `local`, `local:MODEL`, `ollama:MODEL@URL` or `openai:MODEL@URL`")))
    }
}

/// How the answer format is enforced on the server.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Constraint {
    /// A strict JSON schema (`response_format` / Ollama `format`).
    JsonSchema,
    /// A GBNF grammar (llama.cpp only).
    Grammar,
    /// Free text: the prompt asks, nothing enforces.
    Off,
}

/// Sampling and failure-handling parameters (design §7 defaults).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LlmParams {
    pub temperature: f64,
    pub top_p: f64,
    pub max_tokens: u32,
    pub seed: u64,
    pub constraint: Constraint,
    /// Longest reasoning the constraint allows, characters.
    pub reasoning_max_chars: u32,
    /// Whole-request deadline, seconds (a slow or dripping server counts as a timeout).
    pub timeout_s: f64,
    pub connect_timeout_s: f64,
    /// Retries on connection errors and 5xx, with exponential backoff.
    pub retries: u32,
    pub max_response_bytes: usize,
    /// Environment variable holding the API key for OpenAI-compatible services.
    pub api_key_env: String,
    /// Let llama.cpp reuse the KV cache of the prompt prefix it still holds
    /// (`cache_prompt`): on by default, about 13x faster a decision here. A prefix
    /// evaluated in another batch shape can give different logits, so outputs can differ
    /// between runs; off, a server run repeats exactly. (Ollama reuses prefixes itself.)
    pub prompt_cache: bool,
    /// Alternatives asked for at each generated token, for the decision's confidence (the
    /// probability of its action, `llm::confidence`); 0 asks for none.
    pub top_logprobs: u32,
}

impl Default for LlmParams {
    fn default() -> Self {
        LlmParams {
            temperature: 0.0,
            top_p: 0.9,
            max_tokens: 2000,
            seed: 42,
            constraint: Constraint::JsonSchema,
            reasoning_max_chars: 200,
            timeout_s: 60.0,
            connect_timeout_s: 3.0,
            retries: 2,
            max_response_bytes: 1 << 20,
            api_key_env: "OPENAI_API_KEY".into(),
            prompt_cache: true,
            top_logprobs: 10,
        }
    }
}

/// One request: the prompt as the layout assembled it (system, example turns, user or
/// completion text, answer form). The API clients read it; the response cache keys on it.
pub type ChatRequest = crosswalk_base::prompt::Prompt;

/// What the clients read off a request beside its text: the answer's length bound, its
/// JSON schema and its grammar, under the client's parameters.
pub trait AnswerLimits {
    /// The longest reasoning the constraint allows.
    fn reasoning_max(&self, params: &LlmParams) -> u32;
    /// The JSON schema of the answer; None for the `word` form, which is not JSON.
    fn schema(&self, params: &LlmParams) -> Option<serde_json::Value>;
    /// The GBNF grammar of the answer.
    fn grammar(&self, params: &LlmParams) -> String;
}

impl AnswerLimits for ChatRequest {
    fn reasoning_max(&self, params: &LlmParams) -> u32 {
        self.reasoning_max_chars.unwrap_or(params.reasoning_max_chars)
    }

    fn schema(&self, params: &LlmParams) -> Option<serde_json::Value> {
        schema::answer_schema(self.answer, self.reasoning_max(params))
    }

    fn grammar(&self, params: &LlmParams) -> String {
        schema::answer_grammar(self.answer, self.reasoning_max(params))
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ChatResponse {
    pub content: String,
    pub prompt_tokens: Option<u32>,
    pub completion_tokens: Option<u32>,
    /// Of the prompt tokens, those the server's prompt cache reused (llama.cpp reports it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cached_tokens: Option<u32>,
    /// The generated tokens with their log-probabilities, where the server gave them.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub logprobs: Option<Vec<confidence::TokenLogprob>>,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LlmError {
    #[error("no answer within {0:.1} s")]
    Timeout(f64),
    #[error("cannot connect to {url}: {message}")]
    Connect { url: String, message: String },
    #[error("{url} answered HTTP {status}: {body}")]
    Status { url: String, status: u16, body: String },
    #[error("response larger than {0} bytes")]
    TooLarge(usize),
    #[error("invalid response: {0}")]
    Invalid(String),
}

impl LlmError {
    /// The cause for records and counts.
    pub fn cause(&self) -> crosswalk_base::record::Cause {
        use crosswalk_base::record::Cause;
        match self {
            LlmError::Timeout(_) => Cause::Timeout,
            LlmError::Connect { .. } => Cause::Connection,
            LlmError::Status { .. } => Cause::HttpStatus,
            LlmError::TooLarge(_) => Cause::TooLarge,
            LlmError::Invalid(_) => Cause::InvalidResponse,
        }
    }
}

/// A server the client talks to.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Endpoint {
    pub kind: ApiKind,
    pub url: String,
    pub model: String,
    /// llama.cpp extensions (grammar, cache_prompt) are understood.
    pub llama_cpp: bool,
}

/// The outcome of one completion, as a policy sees it.
#[derive(Debug, Clone, PartialEq)]
pub struct Completion {
    pub result: Result<ChatResponse, LlmError>,
    pub latency: Duration,
    pub cached: bool,
}

/// One server of a pool, with its load and health.
#[derive(Debug)]
struct Member {
    endpoint: Endpoint,
    in_flight: AtomicUsize,
    served: AtomicU64,
    failures: AtomicU64,
    moved: AtomicU64,
    /// Out of the pool until then (None: healthy).
    down_until: Mutex<Option<Instant>>,
    /// Failures in a row, for the backoff.
    strikes: AtomicU32,
}

impl Member {
    fn new(endpoint: Endpoint) -> Member {
        Member {
            endpoint,
            in_flight: AtomicUsize::new(0),
            served: AtomicU64::new(0),
            failures: AtomicU64::new(0),
            moved: AtomicU64::new(0),
            down_until: Mutex::new(None),
            strikes: AtomicU32::new(0),
        }
    }

    fn down_until(&self) -> Option<Instant> {
        *self.down_until.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn healthy(&self, now: Instant) -> bool {
        self.down_until().is_none_or(|t| t <= now)
    }

    /// A request failed here: take the member out.
    fn fail(&self) {
        self.failures.fetch_add(1, Ordering::Relaxed);
        self.take_out();
    }

    /// Out of the pool for 2, 4, 8, ... up to 60 s.
    fn take_out(&self) {
        let strikes = self.strikes.fetch_add(1, Ordering::Relaxed).min(5);
        let out = Duration::from_secs((2u64 << strikes).min(60));
        *self.down_until.lock().unwrap_or_else(|e| e.into_inner()) = Some(Instant::now() + out);
    }

    fn recover(&self) {
        self.served.fetch_add(1, Ordering::Relaxed);
        if self.strikes.swap(0, Ordering::Relaxed) > 0 {
            *self.down_until.lock().unwrap_or_else(|e| e.into_inner()) = None;
        }
    }
}

/// What one server of the pool did, for results.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EndpointCount {
    pub url: String,
    /// Requests it answered.
    pub served: u64,
    /// Requests that failed there (connection, 5xx, timeout).
    pub failures: u64,
    /// Of those, requests then moved to another server.
    pub moved: u64,
}

/// Pick the least-loaded healthy member not tried yet (ties: fewer served, then list
/// order); when none is healthy, the untried one that comes back soonest.
fn pick(members: &[Member], tried: &[usize], now: Instant) -> Option<usize> {
    let untried = || (0..members.len()).filter(|i| !tried.contains(i));
    untried()
        .filter(|&i| members[i].healthy(now))
        .min_by_key(|&i| (members[i].in_flight.load(Ordering::Relaxed), members[i].served.load(Ordering::Relaxed), i))
        .or_else(|| untried().min_by_key(|&i| members[i].down_until()))
}

/// Is the server to blame (so the request may go elsewhere)?
fn server_failure(e: &LlmError) -> bool {
    match e {
        LlmError::Connect { .. } | LlmError::Timeout(_) => true,
        LlmError::Status { status, .. } => *status >= 500 || *status == 429,
        LlmError::TooLarge(_) | LlmError::Invalid(_) => false,
    }
}

/// A client for one endpoint or a pool of them, with its own runtime.
pub struct LlmClient {
    /// The first server (the model and API kind of all of them).
    pub endpoint: Endpoint,
    members: Vec<Member>,
    pub params: LlmParams,
    http: reqwest::Client,
    runtime: Arc<tokio::runtime::Runtime>,
    api_key: Option<String>,
    cache: Option<ResponseCache>,
}

/// A server that answers but not as it should (wrong kind, model not pulled, key refused).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct HealthError(pub String);

#[derive(Debug, thiserror::Error)]
pub enum LlmSetupError {
    #[error("{0}")]
    Spec(String),
    #[error("LLM server {url} is not reachable: {message}")]
    Unreachable { url: String, message: String },
    #[error("{0}")]
    Local(String),
    #[error("{0}")]
    Io(String),
}

impl Classify for LlmSetupError {
    fn kind(&self) -> Kind {
        match self {
            LlmSetupError::Spec(_) => Kind::BadInput,
            _ => Kind::Failure,
        }
    }
}

/// A model call that failed: the server's doing, not the user's input.
impl Classify for LlmError {
    fn kind(&self) -> Kind {
        Kind::Failure
    }
}

impl LlmClient {
    pub fn new(endpoint: Endpoint, params: LlmParams, cache: Option<ResponseCache>) -> Result<LlmClient, LlmSetupError> {
        LlmClient::pool(vec![endpoint], params, cache)
    }

    /// A client over several servers of one model.
    pub fn pool(endpoints: Vec<Endpoint>, params: LlmParams, cache: Option<ResponseCache>) -> Result<LlmClient, LlmSetupError> {
        let Some(endpoint) = endpoints.first().cloned() else { return Err(LlmSetupError::Spec("no LLM server given".into())) };
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .thread_name("crosswalk-llm")
            .enable_all()
            .build()
            .map_err(|e| LlmSetupError::Io(format!("cannot start the HTTP runtime: {e}")))?;
        // The process's TLS provider: ring, a short build where aws-lc-rs is a long C one.
        // rustls deprecates it for lacking post-quantum key exchange, which a client of
        // model servers does not need. Err when a provider is installed already.
        #[allow(deprecated)]
        let _ = rustls::crypto::ring::default_provider().install_default();
        let http = reqwest::Client::builder()
            .connect_timeout(Duration::from_secs_f64(params.connect_timeout_s))
            .pool_idle_timeout(Duration::from_secs(30))
            .build()
            .map_err(|e| LlmSetupError::Io(format!("cannot build the HTTP client: {e}")))?;
        let api_key = match endpoint.kind {
            ApiKind::OpenAi => std::env::var(&params.api_key_env).ok().filter(|k| !k.is_empty()),
            ApiKind::Ollama => None,
        };
        let members = endpoints.into_iter().map(Member::new).collect();
        Ok(LlmClient { endpoint, members, params, http, runtime: Arc::new(runtime), api_key, cache })
    }

    pub fn runtime(&self) -> &tokio::runtime::Runtime {
        &self.runtime
    }

    /// Check that the servers answer, before any episode runs. In a pool, a server that
    /// does not is taken out (and tried again later) with a warning; an error only when
    /// none answers.
    pub fn check(&mut self) -> Result<(), LlmSetupError> {
        let mut failed = Vec::new();
        for m in &mut self.members {
            let ep = &m.endpoint;
            let fut = async {
                match ep.kind {
                    ApiKind::Ollama => ollama::check(&self.http, ep, &self.params).await.map(|()| false),
                    ApiKind::OpenAi => openai::check(&self.http, ep, &self.params, self.api_key.as_deref()).await,
                }
            };
            match self.runtime.block_on(fut) {
                Ok(llama_cpp) => m.endpoint.llama_cpp |= llama_cpp,
                Err(HealthError(message)) => {
                    failed.push(LlmSetupError::Unreachable { url: ep.url.clone(), message });
                    m.take_out();
                }
            }
        }
        // One model behind every server: what one says of its kind holds for all.
        let llama_cpp = self.members.iter().any(|m| m.endpoint.llama_cpp);
        self.endpoint.llama_cpp |= llama_cpp;
        self.members.iter_mut().for_each(|m| m.endpoint.llama_cpp |= llama_cpp);
        if failed.len() == self.members.len() {
            return Err(if failed.len() == 1 {
                failed.remove(0)
            } else {
                LlmSetupError::Unreachable {
                    url: self.urls().join(", "),
                    message: failed.iter().map(|e| e.to_string()).collect::<Vec<_>>().join("; "),
                }
            });
        }
        for e in &failed {
            eprintln!("warning: {e}; it is left out of the pool and tried again later");
        }
        Ok(())
    }

    /// The servers' addresses.
    pub fn urls(&self) -> Vec<String> {
        self.members.iter().map(|m| m.endpoint.url.clone()).collect()
    }

    /// What each server did so far.
    pub fn endpoint_counts(&self) -> Vec<EndpointCount> {
        self.members
            .iter()
            .map(|m| EndpointCount {
                url: m.endpoint.url.clone(),
                served: m.served.load(Ordering::Relaxed),
                failures: m.failures.load(Ordering::Relaxed),
                moved: m.moved.load(Ordering::Relaxed),
            })
            .collect()
    }

    /// The key under which an answer to `req` is cached.
    pub fn cache_key(&self, req: &ChatRequest) -> String {
        cache::key(&self.endpoint, &self.params, req)
    }

    /// Ask for one completion (cache first).
    pub async fn complete(&self, req: &ChatRequest) -> Completion {
        let started = Instant::now();
        let key = self.cache.as_ref().map(|_| self.cache_key(req));
        if let (Some(cache), Some(key)) = (&self.cache, &key) {
            if let Some(hit) = cache.get(key) {
                return Completion { result: Ok(hit), latency: started.elapsed(), cached: true };
            }
        }
        let result = self.ask_pool(req).await;
        if let (Some(cache), Some(key), Ok(resp)) = (&self.cache, &key, &result) {
            cache.put(key, resp);
        }
        Completion { result, latency: started.elapsed(), cached: false }
    }

    /// Ask the least-loaded healthy server; when it fails (connection, 5xx, timeout),
    /// take it out of the pool and move the request to the next one. Each attempt has
    /// the whole timeout.
    async fn ask_pool(&self, req: &ChatRequest) -> Result<ChatResponse, LlmError> {
        let mut tried = Vec::new();
        loop {
            let i = pick(&self.members, &tried, Instant::now()).expect("the pool has a member not tried yet");
            let m = &self.members[i];
            let deadline = Instant::now() + Duration::from_secs_f64(self.params.timeout_s);
            m.in_flight.fetch_add(1, Ordering::Relaxed);
            let result = match m.endpoint.kind {
                ApiKind::Ollama => ollama::chat(&self.http, &m.endpoint, &self.params, req, deadline).await,
                ApiKind::OpenAi => openai::chat(&self.http, &m.endpoint, &self.params, self.api_key.as_deref(), req, deadline).await,
            };
            m.in_flight.fetch_sub(1, Ordering::Relaxed);
            match result {
                Ok(r) => {
                    m.recover();
                    return Ok(r);
                }
                Err(e) if server_failure(&e) => {
                    m.fail();
                    tried.push(i);
                    if tried.len() == self.members.len() {
                        return Err(e);
                    }
                    m.moved.fetch_add(1, Ordering::Relaxed);
                    eprintln!("warning: {} failed ({e}); request moved to another server", m.endpoint.url);
                }
                Err(e) => return Err(e),
            }
        }
    }

    /// Parameters as recorded in sessions (never the API key).
    pub fn describe_parameters(&self) -> serde_json::Value {
        serde_json::json!({
            "url": if self.members.len() == 1 { serde_json::json!(self.endpoint.url) } else { serde_json::json!(self.urls()) },
            "temperature": self.params.temperature,
            "top_p": self.params.top_p,
            "max_tokens": self.params.max_tokens,
            "seed": self.params.seed,
            "constraint": self.params.constraint,
            "reasoning_max_chars": self.params.reasoning_max_chars,
            "timeout_s": self.params.timeout_s,
            "cache": self.cache.is_some(),
            "prompt_cache": self.params.prompt_cache,
            "top_logprobs": self.params.top_logprobs,
            "api_key": self.api_key.as_ref().map(|_| format!("from ${}", self.params.api_key_env)),
        })
    }
}

#[cfg(test)]
mod tests;
