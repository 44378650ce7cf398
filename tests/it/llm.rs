//! LLM clients against servers on loopback: fault behaviour of a misbehaving server,
//! Ollama protocol conformance, API keys, the response cache.

use crate::support;

use crosswalk_base::action::Action;
use crosswalk_base::prompt::PromptSet;
use crosswalk_decision::config::Config;
use crosswalk_decision::episode::{run_episode, RunContext};
use crosswalk_decision::policy::LlmPolicy;
use crosswalk_decision::session::{MemoryRecorder, Record};
use crosswalk_llm as llm;
use crosswalk_llm::{ApiKind, ChatRequest, Endpoint, LlmClient, LlmConfig, LlmParams, LlmSetupError, ResponseCache};
use crosswalk_sim::scenario::Catalog;
use crosswalk_sim::FreeSim;
use std::path::Path;
use std::sync::Arc;
use std::time::Duration;
use support::mock_http::{MockServer, Reply};

use support::bin::ROOT;

fn openai_client(url: &str, params: LlmParams) -> Arc<LlmClient> {
    let ep = Endpoint { kind: ApiKind::OpenAi, url: url.into(), model: "m".into(), llama_cpp: true };
    Arc::new(LlmClient::new(ep, params, None).unwrap())
}

fn fast_params() -> LlmParams {
    LlmParams { timeout_s: 1.5, connect_timeout_s: 0.5, retries: 1, max_response_bytes: 1 << 20, ..LlmParams::default() }
}

fn chat_body(content: &str) -> String {
    serde_json::json!({
        "choices": [{ "index": 0, "finish_reason": "stop", "message": { "role": "assistant", "content": content } }],
        "usage": { "prompt_tokens": 400, "completion_tokens": 20, "total_tokens": 420 },
    })
    .to_string()
}

/// Run a 3-decision episode with the LLM policy; return the decision records.
fn episode_decisions(client: Arc<LlmClient>, pipeline: bool) -> Vec<crosswalk_decision::session::Decision> {
    let mut config = Config::default();
    config.episode.max_decisions = Some(3);
    config.episode.pipeline = Some(pipeline);
    let prompts = PromptSet::load(&Path::new(ROOT).join("prompts")).unwrap();
    let scenario = Catalog::new(Path::new(ROOT).join("scenarios")).resolve("single-crossing").unwrap();
    let ctx = RunContext { config: &config, prompts: &prompts, scenario: &scenario, memory: None };
    let mut rec = MemoryRecorder::default();
    let r = run_episode(&ctx, 1, &mut FreeSim::new(0.1), &mut LlmPolicy::new(client), &mut rec).unwrap();
    assert_eq!(r.outcome, crosswalk_base::metrics::Outcome::Truncated);
    rec.records
        .into_iter()
        .filter_map(|r| match r {
            Record::Decision(d) => Some(*d),
            _ => None,
        })
        .collect()
}

fn assert_all_fall_back(decisions: &[crosswalk_decision::session::Decision], cause: &str) {
    assert_eq!(decisions.len(), 3);
    for d in decisions {
        assert_eq!(d.parsed.action, Action::Decelerate, "{d:?}");
        assert_eq!(d.fallback_cause.map(|c| c.name()), Some(cause), "{:?}", d.failure);
    }
}

#[test]
fn refused_connection_falls_back() {
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let d = episode_decisions(openai_client(&format!("http://127.0.0.1:{port}"), fast_params()), false);
    assert_all_fall_back(&d, "connection");
    assert!(d[0].failure.as_ref().unwrap().message.contains(&port.to_string()));
}

/// A server that cannot be reached for several decisions in a row is gone: the episode
/// ends as an error naming it (in the session's summary too), not as the policy's driving.
#[test]
fn a_server_gone_for_several_decisions_ends_the_episode_as_an_error() {
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let mut config = Config::default();
    config.episode.max_decisions = Some(20);
    config.episode.pipeline = Some(false);
    let prompts = PromptSet::load(&Path::new(ROOT).join("prompts")).unwrap();
    let scenario = Catalog::new(Path::new(ROOT).join("scenarios")).resolve("single-crossing").unwrap();
    let ctx = RunContext { config: &config, prompts: &prompts, scenario: &scenario, memory: None };
    let mut rec = MemoryRecorder::default();
    let client = openai_client(&format!("http://127.0.0.1:{port}"), fast_params());
    let e = run_episode(&ctx, 1, &mut FreeSim::new(0.1), &mut LlmPolicy::new(client), &mut rec).unwrap_err();
    assert!(
        matches!(e, crosswalk_decision::episode::EpisodeError::ServerGone { decisions: crosswalk_decision::episode::SERVER_GONE, .. }),
        "{e}"
    );
    assert!(e.to_string().contains("the model server stopped answering") && e.to_string().contains(&port.to_string()), "{e}");
    // (Here the server is found gone while the crossing is timed, before the episode's
    // own decisions; the summary says why the episode ended.)
    match rec.records.last() {
        Some(Record::Summary(s)) => {
            assert!(matches!(&s.outcome, crosswalk_base::metrics::Outcome::Error { message } if message.contains("stopped answering")))
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn server_errors_are_retried_then_fall_back() {
    let server = MockServer::start(|_, _| Reply::Json(500, "{\"error\":\"boom\"}".into()));
    let client = openai_client(&server.url(), fast_params());
    let d = episode_decisions(client.clone(), false);
    assert_all_fall_back(&d, "http_status");
    assert_eq!(server.captured().len(), 3 * 2, "one retry per decision");
    let counts = client.endpoint_counts();
    assert_eq!((counts[0].served, counts[0].failures, counts[0].moved), (0, 3, 0), "a lone server counts its failures: {counts:?}");
    // A 500 followed by a good answer is a good answer.
    let server = MockServer::start(|_, n| {
        if n % 2 == 1 {
            Reply::Json(503, "busy".into())
        } else {
            Reply::Json(200, chat_body("{\"reasoning\":\"clear\",\"action\":\"accelerate\"}"))
        }
    });
    let d = episode_decisions(openai_client(&server.url(), fast_params()), false);
    assert!(d.iter().all(|d| d.parsed.action == Action::Accelerate && d.fallback_cause.is_none()));
}

#[test]
fn a_response_that_never_finishes_times_out() {
    let server = MockServer::start(|_, _| Reply::Hang(Duration::from_secs(10)));
    assert_all_fall_back(&episode_decisions(openai_client(&server.url(), fast_params()), false), "timeout");
    let server = MockServer::start(|_, _| Reply::Drip { every: Duration::from_millis(100), total: Duration::from_secs(10) });
    assert_all_fall_back(&episode_decisions(openai_client(&server.url(), fast_params()), true), "timeout");
}

#[test]
fn invalid_json_and_huge_bodies_fall_back() {
    let server = MockServer::start(|_, _| Reply::Json(200, "{\"choices\": [ oops".into()));
    assert_all_fall_back(&episode_decisions(openai_client(&server.url(), fast_params()), false), "invalid_response");
    let server = MockServer::start(|_, _| Reply::Json(200, "{\"object\":\"list\"}".into()));
    assert_all_fall_back(&episode_decisions(openai_client(&server.url(), fast_params()), false), "invalid_response");
    let server = MockServer::start(|_, _| Reply::Huge(10 << 20));
    assert_all_fall_back(&episode_decisions(openai_client(&server.url(), fast_params()), false), "too_large");
}

#[test]
fn terminal_escapes_in_answers_are_data() {
    let nasty = "\u{1b}[2J\u{1b}]0;owned\u{7}\u{1b}[31mI am thinking\u{0}\u{1b}[0m";
    let server = MockServer::start(move |_, _| Reply::Json(200, chat_body(nasty)));
    let d = episode_decisions(openai_client(&server.url(), fast_params()), false);
    assert_all_fall_back(&d, "no_action");
    assert_eq!(d[0].raw_output, nasty, "recorded as received (JSON-escaped in the session)");
    let line = serde_json::to_string(&d[0]).unwrap();
    assert!(!line.contains('\u{1b}'), "no raw escape byte in the session line");
}

/// An OpenAI-compatible server's `logprobs.content` becomes the decision's confidence: the
/// request asks for the top alternatives, and the answer's first token's alternatives
/// that spell an action share the mass.
#[test]
fn openai_log_probabilities_give_the_confidence() {
    let lp = |p: f64| p.ln();
    let body = serde_json::json!({
        "choices": [{ "index": 0, "finish_reason": "stop",
            "message": { "role": "assistant", "content": "idle" },
            "logprobs": { "content": [
                { "token": "id", "logprob": lp(0.6), "top_logprobs": [
                    { "token": "id", "logprob": lp(0.6) }, { "token": "dec", "logprob": lp(0.3) },
                    { "token": "speed", "logprob": lp(0.05) }, { "token": "acc", "logprob": lp(0.05) } ] },
                { "token": "le", "logprob": lp(0.99), "top_logprobs": [ { "token": "le", "logprob": lp(0.99) } ] } ] } }],
        "usage": { "prompt_tokens": 100, "completion_tokens": 2, "total_tokens": 102 },
    })
    .to_string();
    let server = MockServer::start(move |_, _| Reply::Json(200, body.clone()));
    let d = episode_decisions(openai_client(&server.url(), fast_params()), false);
    let c = d[0].confidence.as_ref().expect("a confidence from logprobs");
    assert_eq!(d[0].parsed.action, Action::Idle);
    assert!((c.chosen - 0.6 / 0.95).abs() < 1e-9 && (c.mass["decelerate"] - 0.3 / 0.95).abs() < 1e-9, "{c:?}");
    let req = server.captured()[0].json();
    assert_eq!((req["logprobs"].as_bool(), req["top_logprobs"].as_u64()), (Some(true), Some(10)));
    // Asked for none, none is recorded.
    let server = MockServer::start(move |_, _| Reply::Json(200, chat_body("idle")));
    let d = episode_decisions(openai_client(&server.url(), LlmParams { top_logprobs: 0, ..fast_params() }), false);
    assert!(d.iter().all(|d| d.confidence.is_none()));
    assert!(server.captured()[0].json().get("logprobs").is_none());
}

/// A mock Ollama that has gemma3:1b pulled and answers its chats with the fixture `chat`.
fn ollama_mock(chat: &str) -> MockServer {
    let fixture = |name: &str| std::fs::read_to_string(Path::new(ROOT).join("tests/fixtures/ollama").join(name)).unwrap();
    let (tags, chat, missing) = (fixture("tags.json"), fixture(chat), fixture("chat_not_found.json"));
    MockServer::start(move |req, _| match (req.method.as_str(), req.path.as_str()) {
        ("GET", "/api/tags") => Reply::Json(200, tags.clone()),
        ("POST", "/api/chat") if req.json()["model"] == "gemma3:1b" => Reply::Json(200, chat.clone()),
        ("POST", "/api/chat") => Reply::Json(404, missing.clone()),
        _ => Reply::Json(404, "{\"error\":\"not found\"}".into()),
    })
}

/// A 3-decision episode's decisions from the mock Ollama's gemma3:1b.
fn ollama_decisions(server: &MockServer) -> Vec<crosswalk_decision::session::Decision> {
    let dir = support::bin::scratch();
    let cfg = LlmConfig { spec: format!("ollama:gemma3:1b@{}", server.url()), cache: false, ..LlmConfig::default() };
    let conn = llm::connect(&cfg, dir.path()).unwrap();
    episode_decisions(conn.client.clone(), false)
}

/// Ollama's `logprobs` list becomes the decision's confidence: the chosen action's share of
/// the alternatives that spell an action at the token where its name begins.
#[test]
fn ollama_log_probabilities_give_the_confidence() {
    let d = ollama_decisions(&ollama_mock("chat_logprobs.json"));
    let c = d[0].confidence.as_ref().expect("a confidence from the log-probabilities");
    assert_eq!(d[0].parsed.action, Action::Decelerate);
    // "dec" 0.72, "id" 0.18, "acc" 0.06 spell actions; a bare quote does not.
    assert!((c.chosen - 0.72 / 0.96).abs() < 1e-6, "{c:?}");
    assert!((c.mass["idle"] - 0.18 / 0.96).abs() < 1e-6 && (c.mass["accelerate"] - 0.06 / 0.96).abs() < 1e-6, "{c:?}");
}

#[test]
fn ollama_protocol_conformance() {
    let server = ollama_mock("chat.json");
    let d = ollama_decisions(&server);
    assert!(d.iter().all(|d| d.parsed.action == Action::Decelerate && d.fallback_cause.is_none()));
    assert_eq!((d[0].prompt_tokens, d[0].completion_tokens), (Some(412), Some(31)));
    assert!(d[0].parsed.reasoning.starts_with("ped0 is crossing"));
    let reqs = server.captured();
    assert_eq!(reqs[0].path, "/api/tags", "the model is checked before any episode");
    let body = reqs[1].json();
    assert_eq!(reqs[1].path, "/api/chat");
    assert_eq!(body["model"], "gemma3:1b");
    assert_eq!(body["stream"], false);
    assert_eq!(body["options"]["temperature"], 0.0);
    assert_eq!(body["options"]["top_p"], 0.9);
    assert_eq!(body["options"]["num_predict"], 2000);
    assert_eq!(body["options"]["seed"], 42);
    assert_eq!(body["messages"][0]["role"], "system");
    assert_eq!(body["messages"][1]["role"], "user");
    assert!(body["messages"][1]["content"].as_str().unwrap().contains("Ego at x ="));
    assert_eq!(body["format"]["properties"]["action"]["enum"].as_array().unwrap().len(), 5);
    assert_eq!(body["format"]["additionalProperties"], false);
    // Log-probabilities are asked for, for the decision's confidence; this answer has none.
    assert_eq!((body["logprobs"].as_bool(), body["top_logprobs"].as_u64()), (Some(true), Some(10)));
    assert!(d.iter().all(|d| d.confidence.is_none()), "no log-probabilities, no confidence");
    // A model that is not pulled is named, with the command to get it.
    let dir = support::bin::scratch();
    let cfg = LlmConfig { spec: format!("ollama:qwen3:1.7b@{}", server.url()), cache: false, ..LlmConfig::default() };
    match llm::connect(&cfg, dir.path()) {
        Err(e) => assert!(e.to_string().contains("ollama pull qwen3:1.7b"), "{e}"),
        Ok(_) => panic!("connected to a model that is not there"),
    }
}

#[test]
fn an_unreachable_server_is_one_clear_error_at_start() {
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let url = format!("http://127.0.0.1:{port}");
    let dir = support::bin::scratch();
    for spec in [format!("openai:m@{url}"), format!("ollama:gemma3:1b@{url}")] {
        let cfg = LlmConfig { spec, cache: false, ..LlmConfig::default() };
        match llm::connect(&cfg, dir.path()) {
            Err(e @ LlmSetupError::Unreachable { .. }) => assert!(e.to_string().contains(&url), "{e}"),
            Err(e) => panic!("wrong error {e}"),
            Ok(_) => panic!("connected to nothing"),
        }
    }
}

#[test]
fn api_key_comes_from_the_environment_and_stays_out_of_records() {
    let server = MockServer::start(|req, _| match req.path.as_str() {
        "/v1/models" => Reply::Json(200, "{\"data\":[]}".into()),
        _ => Reply::Json(200, chat_body("{\"reasoning\":\"ok\",\"action\":\"idle\"}")),
    });
    std::env::set_var("CROSSWALK_TEST_API_KEY", "sk-test-secret");
    let params = LlmParams { api_key_env: "CROSSWALK_TEST_API_KEY".into(), ..LlmParams::default() };
    let cfg = LlmConfig { spec: format!("openai:gpt-x@{}", server.url()), params, cache: false, ..LlmConfig::default() };
    let conn = llm::connect(&cfg, Path::new(ROOT)).unwrap();
    let d = episode_decisions(conn.client.clone(), false);
    for r in server.captured() {
        assert_eq!(r.header("authorization"), Some("Bearer sk-test-secret"));
    }
    let body = server.captured()[1].json();
    assert!(body.get("cache_prompt").is_none(), "no llama.cpp extensions for a hosted service");
    assert_eq!(body["response_format"]["type"], "json_schema");
    let params = conn.client.describe_parameters().to_string();
    assert!(!params.contains("sk-test-secret") && params.contains("CROSSWALK_TEST_API_KEY"), "{params}");
    assert!(!serde_json::to_string(&d).unwrap().contains("sk-test-secret"));
}

#[test]
fn cached_answers_cost_nothing() {
    let server = MockServer::start(|_, _| Reply::Json(200, chat_body("{\"reasoning\":\"ok\",\"action\":\"idle\"}")));
    let dir = support::bin::scratch();
    let ep = Endpoint { kind: ApiKind::OpenAi, url: server.url(), model: "m".into(), llama_cpp: true };
    let client = LlmClient::new(ep, LlmParams::default(), Some(ResponseCache::open(dir.path()).unwrap())).unwrap();
    let req = ChatRequest { system: "s".into(), user: "u".into(), ..ChatRequest::default() };
    let a = client.runtime().block_on(client.complete(&req));
    let b = client.runtime().block_on(client.complete(&req));
    assert!(!a.cached && b.cached);
    assert_eq!(a.result, b.result);
    assert_eq!(server.captured().len(), 1);
}

#[test]
fn retrieved_examples_reach_the_model_and_the_session() {
    use crosswalk_memory::{JsonlBank, MemoryConfig};
    let server = MockServer::start(|_, _| Reply::Json(200, chat_body("{\"reasoning\":\"keep going\",\"action\":\"idle\"}")));
    // The scene key retrieves only with something in view (the conflict key, at every step).
    let cfg = MemoryConfig { key: crosswalk_base::observe::Key::Scene, ..MemoryConfig::default() };
    let bank = JsonlBank::load(&Path::new(ROOT).join("memory_store/single-crossing.jsonl"), &cfg).unwrap();
    let mut config = Config::default();
    config.episode.max_decisions = Some(16);
    config.episode.pipeline = Some(false);
    let prompts = PromptSet::load(&Path::new(ROOT).join("prompts")).unwrap();
    let scenario = Catalog::new(Path::new(ROOT).join("scenarios")).resolve("single-crossing").unwrap();
    let ctx = RunContext { config: &config, prompts: &prompts, scenario: &scenario, memory: Some(&bank) };
    let mut rec = MemoryRecorder::default();
    run_episode(&ctx, 3, &mut FreeSim::new(0.1), &mut LlmPolicy::new(openai_client(&server.url(), fast_params())), &mut rec).unwrap();
    let decisions: Vec<_> = rec.records.iter().filter_map(|r| if let Record::Decision(d) = r { Some(d) } else { None }).collect();
    let with = decisions.iter().filter(|d| !d.neighbours.is_empty()).count();
    assert!(with >= 4 && with < decisions.len(), "examples only once a pedestrian is in view: {with} of {}", decisions.len());
    // The requests include those of the run that timed the crossing (its answers are served
    // again while the prompts match): each decision's prompt is among them.
    let sent: Vec<String> = server.captured().iter().map(|r| r.json()["messages"][1]["content"].as_str().unwrap().to_string()).collect();
    for d in &decisions {
        let user = sent.iter().find(|u| **u == d.prompt.user).unwrap_or_else(|| panic!("decision {} was never sent", d.index)).clone();
        if d.neighbours.is_empty() {
            assert!(!user.contains("Past decisions"));
            continue;
        }
        assert_eq!(d.neighbours.len(), 5, "k = 5 retrieved, the nearest 3 in the prompt");
        assert!(d.neighbours.windows(2).all(|w| w[0].distance <= w[1].distance));
        assert!(user.starts_with("Past decisions in similar situations"), "{user}");
        assert!(user.contains("Example 3:") && !user.contains("Example 4:"));
        for n in &d.neighbours {
            assert!(n.id.starts_with("single-crossing-"));
        }
    }
}

fn pool_client(urls: &[String], params: LlmParams) -> Arc<LlmClient> {
    let eps = urls.iter().map(|u| Endpoint { kind: ApiKind::OpenAi, url: u.clone(), model: "m".into(), llama_cpp: true }).collect();
    Arc::new(LlmClient::pool(eps, params, None).unwrap())
}

fn dead_url() -> String {
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    format!("http://127.0.0.1:{port}")
}

fn ask(client: &LlmClient, user: &str) -> llm::Completion {
    client.runtime().block_on(client.complete(&ChatRequest { system: "s".into(), user: user.into(), ..ChatRequest::default() }))
}

#[test]
fn a_pool_spreads_concurrent_requests_over_its_servers() {
    let answer = chat_body(r#"{"reasoning":"clear","action":"idle"}"#);
    let slow = |answer: String| {
        move |_: &support::mock_http::Captured, _| {
            std::thread::sleep(Duration::from_millis(150));
            Reply::Json(200, answer.clone())
        }
    };
    let (a, b) = (MockServer::start(slow(answer.clone())), MockServer::start(slow(answer)));
    let client = pool_client(&[a.url(), b.url()], fast_params());
    let handles: Vec<_> = (0..8)
        .map(|i| {
            let c = client.clone();
            client.runtime().spawn(async move {
                c.complete(&ChatRequest { system: "s".into(), user: format!("u{i}"), ..ChatRequest::default() }).await
            })
        })
        .collect();
    for h in handles {
        assert!(client.runtime().block_on(h).unwrap().result.is_ok());
    }
    let counts = client.endpoint_counts();
    assert_eq!(counts.iter().map(|c| c.served).sum::<u64>(), 8);
    assert!(counts.iter().all(|c| c.served >= 2), "least-loaded choice spreads the load: {counts:?}");
    assert_eq!((a.captured().len() + b.captured().len()), 8);
}

#[test]
fn a_failing_server_is_taken_out_its_requests_moved_and_it_is_tried_again_later() {
    let answer = chat_body(r#"{"reasoning":"clear","action":"idle"}"#);
    // The first server fails its first request (503, and 503 on the retry), then recovers.
    let a2 = answer.clone();
    let flaky = MockServer::start(
        move |_, n| if n <= 2 { Reply::Json(503, "{\"error\":\"loading\"}".into()) } else { Reply::Json(200, a2.clone()) },
    );
    let good = MockServer::start(move |_, _| Reply::Json(200, answer.clone()));
    let client = pool_client(&[flaky.url(), good.url()], fast_params());
    for i in 0..3 {
        let c = ask(&client, &format!("u{i}"));
        assert!(c.result.is_ok(), "no request is lost: {:?}", c.result);
    }
    let counts = client.endpoint_counts();
    assert_eq!((counts[0].served, counts[0].failures, counts[0].moved), (0, 1, 1), "{counts:?}");
    assert_eq!(counts[1].served, 3, "{counts:?}");
    assert_eq!(flaky.captured().len(), 2, "out of the pool after its failure: {counts:?}");
    // After its time out of the pool (2 s) it is tried again, and serves.
    std::thread::sleep(Duration::from_millis(2100));
    assert!(ask(&client, "u3").result.is_ok());
    let counts = client.endpoint_counts();
    assert_eq!((counts[0].served, counts[0].failures), (1, 1), "{counts:?}");
}

#[test]
fn a_dead_server_in_the_pool_loses_no_request_and_a_dead_pool_is_one_clear_error() {
    let answer = chat_body(r#"{"reasoning":"clear","action":"idle"}"#);
    let good = MockServer::start(move |req, _| {
        if req.path.ends_with("/models") {
            Reply::Json(200, r#"{"object":"list","data":[{"id":"m","object":"model","owned_by":"llamacpp"}]}"#.into())
        } else {
            Reply::Json(200, answer.clone())
        }
    });
    let dead = dead_url();
    let cfg = LlmConfig { spec: format!("openai:m@{dead},{}", good.url()), cache: false, params: fast_params(), ..LlmConfig::default() };
    // Connecting warns about the dead one and goes on.
    let conn = llm::connect(&cfg, Path::new(ROOT)).unwrap();
    assert!(conn.client.endpoint.llama_cpp, "the llama.cpp server is recognised from its model list");
    let decisions = episode_decisions(conn.client.clone(), false);
    assert!(decisions.iter().all(|d| d.fallback_cause.is_none()), "no decision falls back");
    let counts = conn.client.endpoint_counts();
    assert_eq!(counts[0].url, dead);
    assert_eq!((counts[0].served, counts[0].failures), (0, 0), "out of the pool from the start, no request sent there: {counts:?}");
    assert_eq!(counts[1].served, 3, "{counts:?}");
    assert!(conn.client.describe_parameters().to_string().contains(&dead), "sessions list every server");
    // Nobody answers: one error naming them all.
    let cfg = LlmConfig { spec: format!("openai:m@{dead},{}", dead_url()), cache: false, params: fast_params(), ..LlmConfig::default() };
    match llm::connect(&cfg, Path::new(ROOT)) {
        Err(LlmSetupError::Unreachable { url, .. }) => assert!(url.contains(&dead) && url.contains(", "), "{url}"),
        Err(e) => panic!("unexpected error {e}"),
        Ok(_) => panic!("a pool of dead servers connected"),
    }
}
