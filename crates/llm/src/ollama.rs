//! Ollama's native chat API (`/api/chat`, non-streaming).

use super::http::{get, post_json};
use super::HealthError;
use super::{AnswerLimits, ChatRequest, ChatResponse, Constraint, Endpoint, LlmError, LlmParams};
use serde_json::{json, Value};
use std::time::{Duration, Instant};

pub fn body(ep: &Endpoint, params: &LlmParams, req: &ChatRequest) -> Value {
    let mut b = json!({
        "model": ep.model,
        "stream": false,
        "options": {
            "temperature": params.temperature,
            "top_p": params.top_p,
            "num_predict": params.max_tokens,
            "seed": params.seed,
        },
    });
    match &req.completion {
        // A completion layout: the text as it is, no chat template (`raw`).
        Some(text) => {
            b["prompt"] = json!(text);
            b["raw"] = json!(true);
            b["options"]["stop"] = json!(["\n"]);
        }
        None => b["messages"] = req.messages(),
    }
    // Ollama takes a JSON schema in `format`; it has no grammar field (a `word` answer goes
    // unconstrained, and the parser reads it).
    if let Some(schema) = req.schema(params).filter(|_| params.constraint != Constraint::Off) {
        b["format"] = schema;
    }
    if params.top_logprobs > 0 {
        b["logprobs"] = json!(true);
        b["top_logprobs"] = json!(params.top_logprobs);
    }
    b
}

pub fn parse_response(bytes: &[u8]) -> Result<ChatResponse, LlmError> {
    let v: Value = serde_json::from_slice(bytes).map_err(|e| LlmError::Invalid(format!("not JSON: {e}")))?;
    if let Some(err) = v["error"].as_str() {
        return Err(LlmError::Invalid(format!("Ollama error: {err}")));
    }
    let content = v["message"]["content"]
        .as_str()
        .or_else(|| v["response"].as_str())
        .ok_or_else(|| LlmError::Invalid("no message.content (or response)".into()))?;
    let tokens = |k: &str| v[k].as_u64().map(|n| n as u32);
    Ok(ChatResponse {
        content: content.to_string(),
        prompt_tokens: tokens("prompt_eval_count"),
        completion_tokens: tokens("eval_count"),
        cached_tokens: None,
        // Ollama lists them at the top level, each as the chat API's `logprobs.content`.
        logprobs: super::openai::token_logprobs(&json!({ "content": v["logprobs"] })),
    })
}

pub async fn chat(
    client: &reqwest::Client,
    ep: &Endpoint,
    params: &LlmParams,
    req: &ChatRequest,
    deadline: Instant,
) -> Result<ChatResponse, LlmError> {
    let url = format!("{}/api/{}", ep.url, if req.completion.is_some() { "generate" } else { "chat" });
    let bytes = post_json(client, &url, &body(ep, params, req), None, params, deadline).await?;
    parse_response(&bytes)
}

/// The server answers and has the model pulled.
pub async fn check(client: &reqwest::Client, ep: &Endpoint, params: &LlmParams) -> Result<(), HealthError> {
    let url = format!("{}/api/tags", ep.url);
    let (status, text) = get(client, &url, None, Duration::from_secs_f64(params.connect_timeout_s.max(5.0)))
        .await
        .map_err(|e| HealthError(e.to_string()))?;
    if !(200..300).contains(&status) {
        return Err(HealthError(format!("{url} answered HTTP {status}")));
    }
    let v: Value = serde_json::from_str(&text).map_err(|e| HealthError(format!("{url}: not an Ollama answer ({e})")))?;
    let models: Vec<&str> = v["models"].as_array().into_iter().flatten().filter_map(|m| m["name"].as_str()).collect();
    let wanted = &ep.model;
    let has = models.iter().any(|m| m == wanted || (!wanted.contains(':') && *m == format!("{wanted}:latest")));
    if has {
        Ok(())
    } else {
        Err(HealthError(format!("model `{wanted}` is not pulled there (it has: {}); run `ollama pull {wanted}`", models.join(", "))))
    }
}
