//! The reference experiments' cells (Exp 1–4, the gate, seen and unseen scenarios) and
//! the reference values each row is read beside.

/// One row of the reference table.
#[derive(Debug, Clone)]
pub struct Cell {
    pub experiment: &'static str,
    pub condition: String,
    pub scenario: &'static str,
    /// A policy spec (llm, dqn:FILE, ...), filled in when run.
    pub policy: String,
    /// The model behind `llm`, for the table.
    pub model: Option<String>,
    pub memory: Option<&'static str>,
    pub paper_model: &'static str,
    /// The reference's figure, where it reports one.
    pub paper: Option<f64>,
}

/// A policy as the tables name it: without the weights file of a trained baseline.
pub(super) fn policy_name(spec: &str) -> String {
    match crosswalk_decision::policy::spec_file(spec) {
        Some(_) => spec.split(':').next().unwrap_or("").to_string(),
        None => spec.to_string(),
    }
}

/// Reference success rates (design §7) for a reference model name.
fn paper_llm(model: &str) -> (&'static str, [f64; 3]) {
    // (no memory, memory) on seen single-pedestrian, then three pedestrians with memory.
    match model {
        m if m.contains("qwen3") => ("qwen3:1.7b", [74.0, 92.0, 76.0]),
        m if m.contains("llama3.2") => ("llama3.2:1b", [76.0, 68.0, 68.0]),
        _ => ("gemma3:1b", [72.0, 96.0, 88.0]),
    }
}

/// A row of the table; `paper` is the reference model's name and figure.
fn cell(
    experiment: &'static str,
    condition: &str,
    scenario: &'static str,
    policy: &str,
    model: Option<&str>,
    memory: Option<&'static str>,
    paper: (&'static str, Option<f64>),
) -> Cell {
    Cell {
        experiment,
        condition: condition.into(),
        scenario,
        policy: policy.into(),
        model: model.map(String::from),
        memory,
        paper_model: paper.0,
        paper: paper.1,
    }
}

/// The rows of the grid, experiment by experiment.
pub fn cells(models: &[String]) -> Vec<Cell> {
    let mut v = gate_cells();
    v.extend(unseen_cells(models));
    v.extend(seen_cells(models));
    v.extend(three_pedestrian_cells(models));
    v.extend(turn_back_cells(models));
    v
}

/// The gate every scenario must pass (design §3): the rule-based expert and the five
/// blind drivers on the table's main scenario, so each figure below has its floor.
fn gate_cells() -> Vec<Cell> {
    let mut v = vec![cell("0 gate", "rule-based expert (yields)", "single-crossing", "expert", None, None, ("–", None))];
    for blind in crosswalk_decision::policy::Constant::all() {
        let cond = format!("blind: always {}", blind.0.name());
        v.push(cell("0 gate", &cond, "single-crossing", &blind.spec(), None, None, ("–", None)));
    }
    v
}

/// Exp 1: a single pedestrian, unseen (no memory; the RL baselines trained elsewhere).
fn unseen_cells(models: &[String]) -> Vec<Cell> {
    const EXP: &str = "1 unseen single ped";
    let mut v: Vec<Cell> =
        models.iter().map(|m| cell(EXP, "LLM, no memory", "single-crossing", "llm", Some(m), None, ("gemma3:27b", Some(68.0)))).collect();
    let trained = "(trained on vehicle traffic)";
    v.push(cell(
        EXP,
        &format!("Dueling DQN {trained}"),
        "single-crossing",
        "dueling@vehicle-traffic",
        None,
        None,
        ("Dueling DQN", Some(17.7)),
    ));
    v.push(cell(EXP, &format!("RPF {trained}"), "single-crossing", "rpf@vehicle-traffic", None, None, ("RPF", Some(42.8))));
    v
}

/// Exp 2: a single pedestrian, seen: memory off and on, DQN, and retrieval alone.
fn seen_cells(models: &[String]) -> Vec<Cell> {
    const EXP: &str = "2 seen single ped";
    let mut v = Vec::new();
    for m in models {
        let (pm, p) = paper_llm(m);
        v.push(cell(EXP, "LLM, no memory", "single-crossing", "llm", Some(m), None, (pm, Some(p[0]))));
        v.push(cell(
            EXP,
            "LLM, memory (single-crossing bank)",
            "single-crossing",
            "llm",
            Some(m),
            Some("single-crossing"),
            (pm, Some(p[1])),
        ));
    }
    v.push(cell(
        EXP,
        "DQN (trained on single crossing)",
        "single-crossing",
        "dqn@single-crossing",
        None,
        None,
        ("DQN (200k steps)", Some(82.0)),
    ));
    // Retrieval alone: what a model adds beyond its memory is its row minus this one.
    let knn = "kNN vote of the single-crossing bank (no model)";
    v.push(cell(EXP, knn, "single-crossing", "knn", None, Some("single-crossing"), ("–", None)));
    v
}

/// Exp 3: three pedestrians with the single-pedestrian memory.
fn three_pedestrian_cells(models: &[String]) -> Vec<Cell> {
    const EXP: &str = "3 three peds";
    let mut v: Vec<Cell> = models
        .iter()
        .map(|m| {
            let (pm, p) = paper_llm(m);
            cell(EXP, "LLM, single-ped memory", "three-pedestrians", "llm", Some(m), Some("single-crossing"), (pm, Some(p[2])))
        })
        .collect();
    v.push(cell(EXP, "DQN (trained on single crossing)", "three-pedestrians", "dqn@single-crossing", None, None, ("DQN", Some(92.0))));
    v
}

/// Exp 4: the turn-back memory on turn-back, hesitation and bidirectional crossings.
fn turn_back_cells(models: &[String]) -> Vec<Cell> {
    const EXP: &str = "4 turn-back memory";
    let knn = "kNN vote of the turn-back bank (no model)";
    let mut v = vec![cell(EXP, knn, "turn-back", "knn", None, Some("turn-back"), ("–", None))];
    for m in models {
        for (scenario, paper) in [("turn-back", 94.0), ("hesitation", 82.0), ("bidirectional", 90.0)] {
            v.push(cell(EXP, "LLM, turn-back memory", scenario, "llm", Some(m), Some("turn-back"), ("gemma3:1b", Some(paper))));
        }
    }
    v
}
