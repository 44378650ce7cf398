//! The language-model policy: the prompt goes to the connected server; the answer (or the
//! reason there is none) comes back as a proposal for the parser.

use super::{DecisionInput, Pending, Policy, PolicyError, PolicyInfo, Proposal};
use crosswalk_llm::{ApiKind, ChatRequest, LlmClient};
use std::sync::Arc;

pub struct LlmPolicy {
    client: Arc<LlmClient>,
}

impl LlmPolicy {
    pub fn new(client: Arc<LlmClient>) -> LlmPolicy {
        LlmPolicy { client }
    }
}

/// One completion as a proposal.
pub async fn propose(client: &LlmClient, req: ChatRequest) -> Proposal {
    let c = client.complete(&req).await;
    let latency_ms = Some(c.latency.as_secs_f64() * 1e3);
    match c.result {
        Ok(r) => Proposal {
            raw: r.content,
            decided: None,
            failure: None,
            prompt_tokens: r.prompt_tokens,
            completion_tokens: r.completion_tokens,
            cached_tokens: r.cached_tokens,
            cached: c.cached,
            latency_ms,
            logprobs: r.logprobs,
            confidence: None,
            served_again: false,
        },
        Err(e) => Proposal { latency_ms, ..Proposal::failed(e.cause(), e.to_string()) },
    }
}

impl Policy for LlmPolicy {
    fn info(&self) -> PolicyInfo {
        let ep = &self.client.endpoint;
        PolicyInfo {
            name: "llm".into(),
            backend: match (ep.kind, ep.llama_cpp) {
                (ApiKind::Ollama, _) => "ollama".into(),
                (ApiKind::OpenAi, true) => "llama.cpp".into(),
                (ApiKind::OpenAi, false) => "openai".into(),
            },
            model: Some(ep.model.clone()),
            parameters: self.client.describe_parameters(),
        }
    }

    fn request(&mut self, input: &DecisionInput) -> Result<Pending, PolicyError> {
        let req = input.prompt.clone();
        let (tx, rx) = tokio::sync::oneshot::channel();
        let client = self.client.clone();
        self.client.runtime().spawn(async move {
            let _ = tx.send(propose(&client, req).await);
        });
        Ok(Pending::InFlight(rx))
    }

    /// The reference system's design: the next answer is asked while the current action
    /// runs. Asked from the scene foreseen for when it lands, and asked again where the
    /// scene came otherwise, it measured as safe as the sequential loop (docs/models.md,
    /// "Pipelining").
    fn pipelined(&self) -> bool {
        true
    }
}
