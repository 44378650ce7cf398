//! The OpenAI-compatible chat API (`/v1/chat/completions`): llama.cpp server, vLLM,
//! LM Studio and hosted services.

use super::http::{get, post_json};
use super::HealthError;
use super::{AnswerLimits, ChatRequest, ChatResponse, Constraint, Endpoint, LlmError, LlmParams};
use serde_json::{json, Value};
use std::time::{Duration, Instant};

pub fn body(ep: &Endpoint, params: &LlmParams, req: &ChatRequest) -> Value {
    let mut b = json!({
        "model": ep.model,
        "temperature": params.temperature,
        "top_p": params.top_p,
        "max_tokens": params.max_tokens,
        "seed": params.seed,
        "stream": false,
    });
    match &req.completion {
        Some(text) => {
            b["prompt"] = json!(text);
            // A base model goes on to write the next scene: one answer is one line.
            b["stop"] = json!(["\n"]);
        }
        None => b["messages"] = req.messages(),
    }
    match (params.constraint, req.schema(params)) {
        (Constraint::Off, _) => {}
        (Constraint::JsonSchema, Some(schema)) if req.completion.is_none() => {
            b["response_format"] = json!({
                "type": "json_schema",
                "json_schema": { "name": "decision", "strict": true, "schema": schema },
            });
        }
        // A grammar asked for, or a JSON schema where none can go (the completion endpoint
        // takes no response_format; a `word` answer is not JSON): llama.cpp takes a grammar;
        // elsewhere the parser reads what comes.
        _ if ep.llama_cpp => b["grammar"] = json!(req.grammar(params)),
        _ => {}
    }
    if ep.llama_cpp {
        // The prompt prefix reused (the default) can make outputs differ between runs.
        b["cache_prompt"] = json!(params.prompt_cache);
    }
    if params.top_logprobs > 0 {
        // The chat API takes a flag and a count; the completions API a count.
        match &req.completion {
            None => {
                b["logprobs"] = json!(true);
                b["top_logprobs"] = json!(params.top_logprobs);
            }
            Some(_) => b["logprobs"] = json!(params.top_logprobs),
        }
    }
    b
}

/// The generated tokens' log-probabilities: the chat API's `logprobs.content` (also what
/// llama.cpp's server gives on both endpoints), or the completions API's parallel
/// `tokens`/`token_logprobs`/`top_logprobs` lists.
pub fn token_logprobs(logprobs: &Value) -> Option<Vec<super::confidence::TokenLogprob>> {
    use super::confidence::TokenLogprob;
    if let Some(content) = logprobs["content"].as_array() {
        return content
            .iter()
            .map(|t| {
                Some(TokenLogprob {
                    token: t["token"].as_str()?.to_string(),
                    logprob: t["logprob"].as_f64()?,
                    top: t["top_logprobs"]
                        .as_array()
                        .map(|a| a.iter().filter_map(|c| Some((c["token"].as_str()?.to_string(), c["logprob"].as_f64()?))).collect())
                        .unwrap_or_default(),
                })
            })
            .collect();
    }
    let tokens = logprobs["tokens"].as_array()?;
    let lps = logprobs["token_logprobs"].as_array()?;
    let tops = logprobs["top_logprobs"].as_array();
    tokens
        .iter()
        .zip(lps)
        .enumerate()
        .map(|(i, (t, lp))| {
            let top = tops
                .and_then(|a| a.get(i))
                .and_then(Value::as_object)
                .map(|o| o.iter().filter_map(|(k, v)| Some((k.clone(), v.as_f64()?))).collect::<Vec<_>>())
                .unwrap_or_default();
            Some(TokenLogprob { token: t.as_str()?.to_string(), logprob: lp.as_f64()?, top })
        })
        .collect()
}

pub fn parse_response(bytes: &[u8]) -> Result<ChatResponse, LlmError> {
    let v: Value = serde_json::from_slice(bytes).map_err(|e| LlmError::Invalid(format!("not JSON: {e}")))?;
    let choice = &v["choices"][0];
    let content = choice["message"]["content"]
        .as_str()
        .or_else(|| choice["text"].as_str())
        .ok_or_else(|| LlmError::Invalid("no choices[0].message.content (or .text)".into()))?;
    let tokens = |k: &str| v["usage"][k].as_u64().map(|n| n as u32);
    Ok(ChatResponse {
        content: content.to_string(),
        prompt_tokens: tokens("prompt_tokens"),
        completion_tokens: tokens("completion_tokens"),
        cached_tokens: v["usage"]["prompt_tokens_details"]["cached_tokens"].as_u64().map(|n| n as u32),
        logprobs: token_logprobs(&choice["logprobs"]),
    })
}

pub async fn chat(
    client: &reqwest::Client,
    ep: &Endpoint,
    params: &LlmParams,
    api_key: Option<&str>,
    req: &ChatRequest,
    deadline: Instant,
) -> Result<ChatResponse, LlmError> {
    let path = if req.completion.is_some() { "completions" } else { "chat/completions" };
    let url = format!("{}/v1/{path}", ep.url);
    let bytes = post_json(client, &url, &body(ep, params, req), api_key, params, deadline).await?;
    parse_response(&bytes)
}

/// Check the server answers; Ok(true) when it is a llama.cpp server (its model list says
/// `"owned_by": "llamacpp"`), whose extensions (grammar, cache_prompt) then apply.
pub async fn check(client: &reqwest::Client, ep: &Endpoint, params: &LlmParams, api_key: Option<&str>) -> Result<bool, HealthError> {
    let url = format!("{}/v1/models", ep.url);
    let (status, text) = get(client, &url, api_key, Duration::from_secs_f64(params.connect_timeout_s.max(5.0)))
        .await
        .map_err(|e| HealthError(e.to_string()))?;
    match status {
        200..=299 => Ok(serde_json::from_str::<Value>(&text)
            .ok()
            .and_then(|v| v["data"].as_array().map(|d| d.iter().any(|m| m["owned_by"] == "llamacpp")))
            .unwrap_or(false)),
        401 | 403 => Err(HealthError(format!("{url} refused the API key (HTTP {status}); set ${}", params.api_key_env))),
        _ => Err(HealthError(format!("{url} answered HTTP {status}: {}", text.chars().take(200).collect::<String>()))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ApiKind;

    fn ep(llama_cpp: bool) -> Endpoint {
        Endpoint { kind: ApiKind::OpenAi, url: "http://h".into(), model: "m".into(), llama_cpp }
    }

    #[test]
    fn body_has_reference_parameters_and_constraint() {
        let req = ChatRequest { system: "sys".into(), user: "usr".into(), ..ChatRequest::default() };
        let b = body(&ep(true), &LlmParams::default(), &req);
        assert_eq!(b["temperature"], 0.0);
        assert_eq!(b["top_p"], 0.9);
        assert_eq!(b["max_tokens"], 2000);
        assert_eq!(b["messages"][1]["content"], "usr");
        assert_eq!(b["response_format"]["json_schema"]["strict"], true);
        // The prompt prefix is reused by default; off on request.
        assert_eq!(b["cache_prompt"], true);
        assert_eq!(body(&ep(true), &LlmParams { prompt_cache: false, ..LlmParams::default() }, &req)["cache_prompt"], false);
        // A hosted service gets no llama.cpp extensions.
        let b = body(&ep(false), &LlmParams { constraint: Constraint::Grammar, ..LlmParams::default() }, &req);
        assert!(b.get("cache_prompt").is_none() && b.get("grammar").is_none());
        let b = body(&ep(true), &LlmParams { constraint: Constraint::Grammar, ..LlmParams::default() }, &req);
        assert!(b["grammar"].as_str().unwrap().contains("root ::="));
        let b = body(&ep(true), &LlmParams { constraint: Constraint::Off, ..LlmParams::default() }, &req);
        assert!(b.get("response_format").is_none() && b.get("grammar").is_none());
    }

    #[test]
    fn a_word_answer_gets_a_grammar_on_llama_cpp_and_no_json_schema_anywhere() {
        let req = ChatRequest { answer: crosswalk_base::prompt::AnswerForm::Word, user: "usr".into(), ..ChatRequest::default() };
        let b = body(&ep(true), &LlmParams::default(), &req);
        assert!(b.get("response_format").is_none(), "{b}");
        let g = b["grammar"].as_str().unwrap();
        assert!(g.starts_with("root ::= \"idle\" | ") && g.contains("\"decelerate\"") && !g.contains("action"), "{g}");
        let b = body(&ep(false), &LlmParams::default(), &req);
        assert!(b.get("response_format").is_none() && b.get("grammar").is_none(), "{b}");
    }

    #[test]
    fn parses_llama_cpp_response() {
        let r = br#"{"choices":[{"finish_reason":"stop","index":0,"message":{"role":"assistant","content":"{\"reasoning\":\"x\",\"action\":\"idle\"}"}}],"created":1,"model":"m","object":"chat.completion","usage":{"completion_tokens":12,"prompt_tokens":430,"total_tokens":442}}"#;
        let c = parse_response(r).unwrap();
        assert_eq!(c.content, r#"{"reasoning":"x","action":"idle"}"#);
        assert_eq!((c.prompt_tokens, c.completion_tokens), (Some(430), Some(12)));
        assert_eq!(parse_response(b"{}").unwrap_err().cause(), crosswalk_base::record::Cause::InvalidResponse);
        assert_eq!(parse_response(b"<html>").unwrap_err().cause(), crosswalk_base::record::Cause::InvalidResponse);
    }
}
