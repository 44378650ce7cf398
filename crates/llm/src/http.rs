//! One JSON POST with a whole-request deadline, a response size cap, and bounded retries
//! with exponential backoff on connection errors and 5xx.

use super::{LlmError, LlmParams};
use std::time::{Duration, Instant};

fn classify(url: &str, e: &reqwest::Error) -> LlmError {
    if e.is_timeout() {
        LlmError::Timeout(0.0)
    } else {
        // The innermost cause says the most ("Connection refused").
        let mut source: &dyn std::error::Error = e;
        while let Some(s) = source.source() {
            source = s;
        }
        LlmError::Connect { url: url.to_string(), message: source.to_string() }
    }
}

async fn once(
    client: &reqwest::Client,
    url: &str,
    body: &serde_json::Value,
    bearer: Option<&str>,
    cap: usize,
) -> Result<(u16, Vec<u8>), LlmError> {
    let mut req = client.post(url).json(body);
    if let Some(key) = bearer {
        req = req.bearer_auth(key);
    }
    let mut resp = req.send().await.map_err(|e| classify(url, &e))?;
    let status = resp.status().as_u16();
    if resp.content_length().is_some_and(|n| n as usize > cap) {
        return Err(LlmError::TooLarge(cap));
    }
    let mut buf = Vec::new();
    while let Some(chunk) = resp.chunk().await.map_err(|e| classify(url, &e))? {
        buf.extend_from_slice(&chunk);
        if buf.len() > cap {
            return Err(LlmError::TooLarge(cap));
        }
    }
    Ok((status, buf))
}

/// POST `body` to `url` and return the 2xx body; gives up at `deadline`.
pub async fn post_json(
    client: &reqwest::Client,
    url: &str,
    body: &serde_json::Value,
    bearer: Option<&str>,
    params: &LlmParams,
    deadline: Instant,
) -> Result<Vec<u8>, LlmError> {
    let total = params.timeout_s;
    let mut attempt = 0u32;
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        if left.is_zero() {
            return Err(LlmError::Timeout(total));
        }
        let result = match tokio::time::timeout(left, once(client, url, body, bearer, params.max_response_bytes)).await {
            Err(_) => Err(LlmError::Timeout(total)),
            Ok(Err(LlmError::Timeout(_))) => Err(LlmError::Timeout(total)),
            Ok(r) => r,
        };
        let retryable = match &result {
            Ok((status, _)) => *status >= 500,
            Err(LlmError::Connect { .. }) => true,
            Err(_) => false,
        };
        if retryable && attempt < params.retries {
            let backoff = Duration::from_millis(200 * 2u64.pow(attempt));
            if Instant::now() + backoff < deadline {
                attempt += 1;
                tokio::time::sleep(backoff).await;
                continue;
            }
        }
        let (status, bytes) = result?;
        if !(200..300).contains(&status) {
            let text = String::from_utf8_lossy(&bytes);
            let body: String = text.chars().take(300).collect();
            return Err(LlmError::Status { url: url.to_string(), status, body });
        }
        return Ok(bytes);
    }
}

/// GET `url` within `timeout`, returning (status, body) for health checks.
pub async fn get(client: &reqwest::Client, url: &str, bearer: Option<&str>, timeout: Duration) -> Result<(u16, String), LlmError> {
    let mut req = client.get(url).timeout(timeout);
    if let Some(key) = bearer {
        req = req.bearer_auth(key);
    }
    let resp = req.send().await.map_err(|e| classify(url, &e))?;
    let status = resp.status().as_u16();
    let text = resp.text().await.map_err(|e| classify(url, &e))?;
    Ok((status, text))
}
