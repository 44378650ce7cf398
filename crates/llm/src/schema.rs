//! The answer constraint: a strict JSON schema and the equivalent GBNF grammar, with the
//! five action names and a bounded reasoning (small models otherwise ramble until
//! max_tokens).

use crosswalk_base::action::Action;
use crosswalk_base::prompt::AnswerForm;
use serde_json::{json, Value};

/// The JSON schema of an answer; None for the `word` form, which is not JSON.
pub fn answer_schema(form: AnswerForm, reasoning_max_chars: u32) -> Option<Value> {
    let names: Vec<&str> = Action::ALL.iter().map(|a| a.name()).collect();
    match form {
        AnswerForm::Word => None,
        AnswerForm::Action => Some(json!({
            "type": "object",
            "properties": { "action": { "type": "string", "enum": names } },
            "required": ["action"],
            "additionalProperties": false,
        })),
        AnswerForm::ReasoningAction => Some(json!({
            "type": "object",
            "properties": {
                "reasoning": { "type": "string", "minLength": 1, "maxLength": reasoning_max_chars },
                "action": { "type": "string", "enum": names },
            },
            "required": ["reasoning", "action"],
            "additionalProperties": false,
        })),
    }
}

pub fn answer_grammar(form: AnswerForm, reasoning_max_chars: u32) -> String {
    if form == AnswerForm::Word {
        let names: Vec<String> = Action::ALL.iter().map(|a| format!("\"{}\"", a.name())).collect();
        return format!("root ::= {}\n", names.join(" | "));
    }
    let actions: Vec<String> = Action::ALL.iter().map(|a| format!("\"\\\"{}\\\"\"", a.name())).collect();
    if form == AnswerForm::Action {
        return format!(
            r#"root ::= "{{" ws "\"action\"" ws ":" ws action ws "}}"
action ::= {}
ws ::= [ \t\n]{{0,2}}
"#,
            actions.join(" | ")
        );
    }
    format!(
        r#"root ::= "{{" ws "\"reasoning\"" ws ":" ws reasoning ws "," ws "\"action\"" ws ":" ws action ws "}}"
reasoning ::= "\"" char{{1,{reasoning_max_chars}}} "\""
char ::= [^"\\\x7F\x00-\x1F] | "\\" (["\\/bfnrt] | "u" [0-9a-fA-F]{{4}})
action ::= {}
ws ::= [ \t\n]{{0,2}}
"#,
        actions.join(" | ")
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn schema_lists_every_action_and_forbids_extras() {
        let s = answer_schema(AnswerForm::ReasoningAction, 150).unwrap();
        assert_eq!(s["additionalProperties"], false);
        assert_eq!(s["properties"]["action"]["enum"].as_array().unwrap().len(), 5);
        assert_eq!(s["properties"]["reasoning"]["maxLength"], 150);
        let g = answer_grammar(AnswerForm::ReasoningAction, 150);
        assert!(g.contains(r#""\"turn_left\"""#), "{g}");
        assert!(g.contains("char{1,150}"));
        let s = answer_schema(AnswerForm::Action, 150).unwrap();
        assert_eq!(s["required"], json!(["action"]));
        assert!(s["properties"].get("reasoning").is_none());
        let g = answer_grammar(AnswerForm::Action, 150);
        assert!(g.contains(r#""\"decelerate\"""#) && !g.contains("reasoning"), "{g}");
        assert!(answer_schema(AnswerForm::Word, 150).is_none(), "a word answer is not JSON");
    }
}
