//! On-disk response cache keyed by a hash of (server kind, model, parameters, full
//! prompt), so rerunning a batch or an audit costs nothing. One small JSON file per entry,
//! written atomically (temp file + rename); a corrupt entry is a miss.

use super::{AnswerLimits, ChatRequest, ChatResponse, Endpoint, LlmParams};
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

#[derive(Debug)]
pub struct ResponseCache {
    dir: PathBuf,
    /// Read when `dir` misses; never written.
    also: Option<PathBuf>,
    pub hits: AtomicU64,
    pub misses: AtomicU64,
}

pub fn key(endpoint: &Endpoint, params: &LlmParams, req: &ChatRequest) -> String {
    let mut h = Sha256::new();
    let mut material = serde_json::json!({
        "kind": endpoint.kind,
        "model": endpoint.model,
        "temperature": params.temperature,
        "top_p": params.top_p,
        "max_tokens": params.max_tokens,
        "seed": params.seed,
        "constraint": params.constraint,
        "reasoning_max_chars": params.reasoning_max_chars,
        "system": req.system,
        "user": req.user,
    });
    // Only what a layout adds, so the keys of reference prompts stay what they were.
    if !req.turns.is_empty() {
        material["turns"] = serde_json::json!(req.turns);
    }
    if let Some(text) = &req.completion {
        material["completion"] = serde_json::json!(text);
    }
    if req.answer != crosswalk_base::prompt::AnswerForm::default() || req.reasoning_max_chars.is_some() {
        material["answer"] = serde_json::json!(req.answer);
        material["reasoning_max"] = serde_json::json!(req.reasoning_max(params));
    }
    h.update(material.to_string().as_bytes());
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

fn entry_path(dir: &Path, key: &str) -> PathBuf {
    dir.join(&key[..2]).join(format!("{key}.json"))
}

impl ResponseCache {
    pub fn open(dir: &Path) -> std::io::Result<ResponseCache> {
        std::fs::create_dir_all(dir)?;
        Ok(ResponseCache { dir: dir.to_path_buf(), also: None, hits: AtomicU64::new(0), misses: AtomicU64::new(0) })
    }

    /// Also answer from `dir` (read-only) when this cache misses.
    pub fn also_read(mut self, dir: &Path) -> ResponseCache {
        self.also = Some(dir.to_path_buf());
        self
    }

    fn path(&self, key: &str) -> PathBuf {
        entry_path(&self.dir, key)
    }

    pub fn get(&self, key: &str) -> Option<ChatResponse> {
        let read = |dir: &Path| std::fs::read(entry_path(dir, key)).ok().and_then(|b| serde_json::from_slice(&b).ok());
        let hit = read(&self.dir).or_else(|| self.also.as_deref().and_then(read));
        match hit {
            Some(_) => self.hits.fetch_add(1, Ordering::Relaxed),
            None => self.misses.fetch_add(1, Ordering::Relaxed),
        };
        hit
    }

    pub fn put(&self, key: &str, resp: &ChatResponse) {
        let path = self.path(key);
        let Some(dir) = path.parent() else { return };
        if std::fs::create_dir_all(dir).is_err() {
            return;
        }
        let tmp = dir.join(format!(".{key}.{}.tmp", std::process::id()));
        if let Ok(bytes) = serde_json::to_vec(resp) {
            if std::fs::write(&tmp, bytes).is_ok() {
                let _ = std::fs::rename(&tmp, &path);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ApiKind;

    #[test]
    fn round_trip_and_keys_differ_by_prompt_and_model() {
        let dir = tempfile::tempdir().unwrap();
        let cache = ResponseCache::open(dir.path()).unwrap();
        let ep = Endpoint { kind: ApiKind::OpenAi, url: "http://x".into(), model: "m".into(), llama_cpp: true };
        let p = LlmParams::default();
        let req = ChatRequest { system: "s".into(), user: "u".into(), ..ChatRequest::default() };
        let k = key(&ep, &p, &req);
        assert!(cache.get(&k).is_none());
        let resp =
            ChatResponse { content: "{}".into(), prompt_tokens: Some(3), completion_tokens: Some(4), cached_tokens: None, logprobs: None };
        cache.put(&k, &resp);
        assert_eq!(cache.get(&k), Some(resp));
        assert_eq!(cache.hits.load(Ordering::Relaxed), 1);
        let other = ChatRequest { user: "u2".into(), ..req.clone() };
        assert_ne!(key(&ep, &p, &other), k);
        let ep2 = Endpoint { model: "m2".into(), ..ep.clone() };
        assert_ne!(key(&ep2, &p, &req), k);
        // The URL is not part of the key: the same model behind another server shares it.
        let ep3 = Endpoint { url: "http://y".into(), ..ep.clone() };
        assert_eq!(key(&ep3, &p, &req), k);
        // A shard's own cache reads the shared one but writes only its own.
        let own = tempfile::tempdir().unwrap();
        let shard = ResponseCache::open(own.path()).unwrap().also_read(dir.path());
        assert_eq!(shard.get(&k).map(|r| r.content), Some("{}".to_string()));
        shard.put(
            &key(&ep, &p, &other),
            &ChatResponse { content: "x".into(), prompt_tokens: None, completion_tokens: None, cached_tokens: None, logprobs: None },
        );
        assert!(cache.get(&key(&ep, &p, &other)).is_none(), "the shared cache is not written");
        std::fs::write(cache.path(&k), b"not json").unwrap();
        assert!(cache.get(&k).is_none(), "a corrupt entry is a miss");
    }
}
