use super::*;

#[test]
fn a_spec_without_url_reads_ollama_host_and_openai_base_url() {
    let env =
        |pairs: &'static [(&'static str, &'static str)]| move |k: &str| pairs.iter().find(|(n, _)| *n == k).map(|(_, v)| v.to_string());
    let url = |spec: &str, e: &dyn Fn(&str) -> Option<String>| match LlmSpec::parse_env(spec, e).unwrap() {
        LlmSpec::Remote { url, .. } => url,
        other => panic!("{other:?}"),
    };
    let none = env(&[]);
    assert_eq!(url("ollama:gemma3:1b", &none), "http://127.0.0.1:11434");
    assert_eq!(url("openai:m", &none), "http://localhost:8080");
    // As the ollama CLI reads OLLAMA_HOST.
    for (value, want) in [
        ("gpu-box", "http://gpu-box:11434"),
        ("gpu-box:9000", "http://gpu-box:9000"),
        ("0.0.0.0", "http://0.0.0.0:11434"),
        (":9000", "http://127.0.0.1:9000"),
        ("http://gpu-box", "http://gpu-box:80"),
        ("https://ollama.example.com", "https://ollama.example.com:443"),
        ("https://ollama.example.com:8443/base/", "https://ollama.example.com:8443/base"),
        ("\"gpu-box:9000\"", "http://gpu-box:9000"),
    ] {
        let e = move |k: &str| (k == "OLLAMA_HOST").then(|| value.to_string());
        assert_eq!(url("ollama:qwen3:1.7b", &e), want, "OLLAMA_HOST={value}");
        assert_eq!(url("openai:m", &e), "http://localhost:8080", "OLLAMA_HOST is Ollama's only");
    }
    let e = env(&[("OPENAI_BASE_URL", "https://api.example.com/v1/")]);
    assert_eq!(url("openai:gpt-4o-mini", &e), "https://api.example.com");
    assert_eq!(url("ollama:m", &e), "http://127.0.0.1:11434");
    // A URL in the spec wins over the environment.
    let e = env(&[("OPENAI_BASE_URL", "https://api.example.com/v1"), ("OLLAMA_HOST", "gpu-box")]);
    assert_eq!(url("openai:m@http://h:1", &e), "http://h:1");
    assert_eq!(url("ollama:m@http://h:2", &e), "http://h:2");
}

#[test]
fn specs_parse() {
    assert_eq!(
        LlmSpec::parse("ollama:gemma3:1b@http://localhost:11434").unwrap(),
        LlmSpec::Remote { kind: ApiKind::Ollama, model: "gemma3:1b".into(), url: "http://localhost:11434".into() }
    );
    assert_eq!(
        LlmSpec::parse_env("ollama:qwen3:1.7b", &|_| None).unwrap(),
        LlmSpec::Remote { kind: ApiKind::Ollama, model: "qwen3:1.7b".into(), url: OLLAMA_DEFAULT_URL.into() }
    );
    assert_eq!(
        LlmSpec::parse("openai:gpt-4o-mini@https://api.example.com/").unwrap(),
        LlmSpec::Remote { kind: ApiKind::OpenAi, model: "gpt-4o-mini".into(), url: "https://api.example.com".into() }
    );
    assert_eq!(LlmSpec::parse("local").unwrap(), LlmSpec::Local { model: "smollm2".into() });
    assert_eq!(LlmSpec::parse("local:gemma3-270m").unwrap(), LlmSpec::Local { model: "gemma3-270m".into() });
    assert!(LlmSpec::parse("claude").unwrap_err().0.contains("unknown LLM spec"));
    assert!(LlmSpec::parse("openai:@http://x").unwrap_err().0.contains("model name"));
    assert!(LlmSpec::parse("openai:m@ftp://x").unwrap_err().0.contains("http://"));
    assert_eq!(
        LlmSpec::parse("openai:m@http://a:1, http://b:2/,openai:m@http://c:3").unwrap(),
        LlmSpec::Pool {
            kind: ApiKind::OpenAi,
            model: "m".into(),
            urls: vec!["http://a:1".into(), "http://b:2".into(), "http://c:3".into()]
        }
    );
    assert!(LlmSpec::parse("openai:m@http://a:1,openai:n@http://b:2").unwrap_err().0.contains("one model"));
    assert!(LlmSpec::parse("openai:m@http://a:1,ollama:m@http://b:2").unwrap_err().0.contains("one model"));
    assert!(LlmSpec::parse("openai:m@http://a:1,http://a:1").unwrap_err().0.contains("twice"));
    assert!(LlmSpec::parse("local,local").unwrap_err().0.contains("pool"));
}
