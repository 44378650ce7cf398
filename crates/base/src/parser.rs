//! Deterministic text → action parser for policy output.
//!
//! Rule for several candidates, in order:
//! 1. A JSON object with an `action` field (a name, a synonym or a digit 0–4): the last
//!    such object in the text wins.
//! 2. Otherwise explicit markers (`Action:`, `Final action:`, `Answer:`, `Decision:`,
//!    `action is …`): the last marker whose value names an action wins. A digit and a name
//!    that disagree in one marker resolve to the name, flagged ambiguous.
//! 3. Otherwise free-text mentions of an action (names and unambiguous phrases such as
//!    "slow down" or "change to the left lane"; negated ones like "do not accelerate" are
//!    ignored): one distinct action is taken as is; several resolve to the last mention,
//!    flagged ambiguous.
//! 4. Otherwise the fallback action (decelerate), flagged as a fallback.
//!
//! Separately, the reasoning is checked against the action: a reasoning that intends to
//! slow down while the action accelerates (or the reverse) is flagged inconsistent.

use crate::action::Action;
use regex_lite::Regex;
use serde::{Deserialize, Serialize};
use std::sync::LazyLock;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ParseStatus {
    Ok,
    Ambiguous,
    Fallback,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ParseRule {
    /// The whole answer is one action's name (the `word` answer form).
    Word,
    Json,
    Marker,
    Mention,
    None,
    /// No text was parsed: the policy gave its action itself (a rule, a network, a replay).
    Policy,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Parsed {
    pub action: Action,
    #[serde(rename = "parse_status")]
    pub status: ParseStatus,
    #[serde(rename = "parse_rule")]
    pub rule: ParseRule,
    /// The reasoning part of the answer.
    pub reasoning: String,
    /// The reasoning intends the opposite speed change of the action.
    pub inconsistent: bool,
}

/// Phrases that name an action in free text (normalised: lower case, words separated by
/// single spaces).
const PHRASES: &[(&str, Action)] = &[
    ("idle", Action::Idle),
    ("maintain speed", Action::Idle),
    ("maintain the current speed", Action::Idle),
    ("maintain current speed", Action::Idle),
    ("maintain my speed", Action::Idle),
    ("keep speed", Action::Idle),
    ("keep the current speed", Action::Idle),
    ("keep current speed", Action::Idle),
    ("keep the speed", Action::Idle),
    ("keep the current lane and speed", Action::Idle),
    ("keep lane", Action::Idle),
    ("keep the lane", Action::Idle),
    ("stay in lane", Action::Idle),
    ("stay in the lane", Action::Idle),
    ("stay in my lane", Action::Idle),
    ("hold speed", Action::Idle),
    ("constant speed", Action::Idle),
    ("do nothing", Action::Idle),
    ("no change", Action::Idle),
    ("continue at the same speed", Action::Idle),
    ("cruise", Action::Idle),
    ("turn left", Action::TurnLeft),
    ("lane left", Action::TurnLeft),
    ("change to the left lane", Action::TurnLeft),
    ("change lanes to the left", Action::TurnLeft),
    ("change lane to the left", Action::TurnLeft),
    ("change to the left", Action::TurnLeft),
    ("move to the left lane", Action::TurnLeft),
    ("switch to the left lane", Action::TurnLeft),
    ("left lane change", Action::TurnLeft),
    ("steer left", Action::TurnLeft),
    ("move left", Action::TurnLeft),
    ("shift left", Action::TurnLeft),
    ("swerve left", Action::TurnLeft),
    ("turn right", Action::TurnRight),
    ("lane right", Action::TurnRight),
    ("change to the right lane", Action::TurnRight),
    ("change lanes to the right", Action::TurnRight),
    ("change lane to the right", Action::TurnRight),
    ("change to the right", Action::TurnRight),
    ("move to the right lane", Action::TurnRight),
    ("switch to the right lane", Action::TurnRight),
    ("right lane change", Action::TurnRight),
    ("steer right", Action::TurnRight),
    ("move right", Action::TurnRight),
    ("shift right", Action::TurnRight),
    ("swerve right", Action::TurnRight),
    ("accelerate", Action::Accelerate),
    ("accelerating", Action::Accelerate),
    ("speed up", Action::Accelerate),
    ("increase speed", Action::Accelerate),
    ("increase the speed", Action::Accelerate),
    ("increase my speed", Action::Accelerate),
    ("go faster", Action::Accelerate),
    ("faster", Action::Accelerate),
    ("decelerate", Action::Decelerate),
    ("decelerating", Action::Decelerate),
    ("slow down", Action::Decelerate),
    ("slowing down", Action::Decelerate),
    ("reduce speed", Action::Decelerate),
    ("reduce the speed", Action::Decelerate),
    ("reduce my speed", Action::Decelerate),
    ("brake", Action::Decelerate),
    ("braking", Action::Decelerate),
    ("slower", Action::Decelerate),
];

/// Single words that name an action only as a marker's value ("Action: left").
const MARKER_WORDS: &[(&str, Action)] = &[
    ("left", Action::TurnLeft),
    ("right", Action::TurnRight),
    ("stop", Action::Decelerate),
    ("yield", Action::Decelerate),
    ("wait", Action::Decelerate),
    ("maintain", Action::Idle),
    ("keep", Action::Idle),
    ("continue", Action::Idle),
    ("none", Action::Idle),
];

const NEGATIONS: &[&str] =
    &["not", "no", "never", "avoid", "avoiding", "without", "t", "cannot", "than", "instead", "nor", "unsafe", "dangerous"];

const SLOW_INTENT: &[&str] = &[
    "slow down",
    "slowing down",
    "brake",
    "braking",
    "decelerate",
    "decelerating",
    "yield",
    "yielding",
    "give way",
    "reduce speed",
    "reduce my speed",
    "reduce the speed",
    "come to a stop",
    "stop the car",
    "stop before",
    "let the pedestrian cross",
    "let them cross",
];
const FAST_INTENT: &[&str] =
    &["speed up", "accelerate", "accelerating", "increase speed", "increase my speed", "go faster", "pick up speed"];

static MARKER: LazyLock<Regex> = LazyLock::new(|| {
    Regex::new(r"(?im)\b(?:final\s+action|chosen\s+action|action|final\s+answer|answer|decision)\b[\s*_`]*(?:[:=]|\s+is\b|\s+will\s+be\b)[\s*_`]*([^\n]*)")
        .expect("marker regex")
});

/// Clause boundary token: negation does not reach across it.
const BREAK: &str = "|";

/// Lower-case words of `text`, with markdown and punctuation as separators and a
/// `BREAK` token at each clause boundary.
fn words(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    for clause in text.split(['.', ';', ',', '!', '?', '\n', ':']) {
        out.extend(clause.split(|c: char| !c.is_alphanumeric()).filter(|w| !w.is_empty()).map(|w| w.to_lowercase()));
        out.push(BREAK.to_string());
    }
    out
}

/// Non-negated mentions of the phrases in `table`, as (word position, action).
fn mentions(ws: &[String], table: &[(&str, Action)]) -> Vec<(usize, Action)> {
    let mut found: Vec<(usize, usize, Action)> = Vec::new();
    for (phrase, action) in table {
        let p: Vec<&str> = phrase.split(' ').collect();
        if p.len() > ws.len() {
            continue;
        }
        for i in 0..=ws.len() - p.len() {
            if ws[i..i + p.len()].iter().zip(&p).all(|(a, b)| a == b) {
                found.push((i, p.len(), *action));
            }
        }
    }
    // Longest phrase wins where phrases overlap ("keep the current lane and speed" over
    // "keep the"), then keep order of appearance.
    found.sort_by(|a, b| a.0.cmp(&b.0).then(b.1.cmp(&a.1)));
    let mut out = Vec::new();
    let mut covered_until = 0;
    for (i, len, action) in found {
        if i < covered_until {
            continue;
        }
        covered_until = i + len;
        let negated = ws[i.saturating_sub(3)..i].iter().rev().take_while(|w| w.as_str() != BREAK).any(|w| NEGATIONS.contains(&w.as_str()));
        if !negated {
            out.push((i, action));
        }
    }
    out
}

/// An action named by a marker value or a JSON field: a digit 0–4 or a name.
fn value_action(value: &str) -> Option<(Action, bool)> {
    let ws = words(value);
    let digit = ws.first().and_then(|w| w.parse::<u8>().ok()).and_then(Action::from_index);
    let mut table: Vec<(&str, Action)> = PHRASES.to_vec();
    table.extend_from_slice(MARKER_WORDS);
    let named = mentions(&ws, &table).first().map(|&(_, a)| a);
    match (digit, named) {
        (Some(d), Some(n)) if d != n => Some((n, true)),
        (Some(d), _) => Some((d, false)),
        (None, Some(n)) => Some((n, false)),
        (None, None) => None,
    }
}

/// JSON objects in the text (outermost braces, strings respected).
fn json_objects(text: &str) -> Vec<serde_json::Map<String, serde_json::Value>> {
    let bytes = text.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'{' {
            let (mut depth, mut in_str, mut esc) = (0usize, false, false);
            let mut end = None;
            for (j, &b) in bytes.iter().enumerate().skip(i) {
                if in_str {
                    match (esc, b) {
                        (true, _) => esc = false,
                        (false, b'\\') => esc = true,
                        (false, b'"') => in_str = false,
                        _ => {}
                    }
                    continue;
                }
                match b {
                    b'"' => in_str = true,
                    b'{' => depth += 1,
                    b'}' => {
                        depth -= 1;
                        if depth == 0 {
                            end = Some(j);
                            break;
                        }
                    }
                    _ => {}
                }
            }
            if let Some(end) = end {
                if let Ok(serde_json::Value::Object(m)) = serde_json::from_str(&text[i..=end]) {
                    out.push(m);
                    i = end + 1;
                    continue;
                }
            }
        }
        i += 1;
    }
    out
}

fn intent(text: &str, table: &[&str]) -> bool {
    let t: Vec<(&str, Action)> = table.iter().map(|p| (*p, Action::Idle)).collect();
    !mentions(&words(text), &t).is_empty()
}

/// Parse one answer.
pub fn parse(text: &str) -> Parsed {
    let (found, rule, reasoning) = parse_action(text);
    let (action, status) = match found {
        Some((a, ambiguous)) => (a, if ambiguous { ParseStatus::Ambiguous } else { ParseStatus::Ok }),
        None => (Action::FALLBACK, ParseStatus::Fallback),
    };
    let inconsistent = status != ParseStatus::Fallback && contradicts(&reasoning, action);
    Parsed { action, status, rule, reasoning, inconsistent }
}

/// The answer of a policy that gives its action itself: nothing to parse, the reasoning
/// checked against the action as a parsed answer's is.
pub fn decided(action: Action, reasoning: &str) -> Parsed {
    let inconsistent = contradicts(reasoning, action);
    Parsed { action, status: ParseStatus::Ok, rule: ParseRule::Policy, reasoning: reasoning.to_string(), inconsistent }
}

/// The reasoning intends the opposite speed change of the action.
fn contradicts(reasoning: &str, action: Action) -> bool {
    let slow = intent(reasoning, SLOW_INTENT);
    let fast = intent(reasoning, FAST_INTENT);
    (action == Action::Accelerate && slow && !fast) || (action == Action::Decelerate && fast && !slow)
}

fn parse_action(text: &str) -> (Option<(Action, bool)>, ParseRule, String) {
    // 0. The action's name alone.
    if let Some(a) = Action::ALL.iter().find(|a| a.name() == text.trim()) {
        return (Some((*a, false)), ParseRule::Word, String::new());
    }
    // 1. JSON with an action field.
    let objects = json_objects(text);
    for obj in objects.iter().rev() {
        let Some(v) = obj.get("action").or_else(|| obj.get("Action")) else { continue };
        let found = match v {
            serde_json::Value::Number(n) => n.as_u64().and_then(|n| u8::try_from(n).ok()).and_then(Action::from_index).map(|a| (a, false)),
            serde_json::Value::String(s) => value_action(s),
            _ => None,
        };
        if found.is_some() {
            let reasoning = obj
                .get("reasoning")
                .or_else(|| obj.get("reason"))
                .and_then(|r| r.as_str())
                .map(String::from)
                // An action-only answer ({"action": …}) gives no reasoning.
                .unwrap_or_default();
            return (found, ParseRule::Json, reasoning);
        }
    }
    // 2. Explicit markers: the last one with an action wins.
    let mut marker_hit = None;
    for cap in MARKER.captures_iter(text) {
        let value = cap.get(1).map_or("", |m| m.as_str());
        if let Some(found) = value_action(value) {
            marker_hit = Some((found, cap.get(0).map_or(0, |m| m.start())));
        }
    }
    if let Some((found, at)) = marker_hit {
        // The reasoning is what precedes the deciding marker, without earlier markers.
        let before = MARKER.replace_all(&text[..at], "");
        let reasoning = strip_label(before.trim().trim_start_matches(|c: char| !c.is_alphanumeric()));
        return (Some(found), ParseRule::Marker, if reasoning.is_empty() { text.trim().to_string() } else { reasoning });
    }
    // 3. Mentions in free text.
    let ws = words(text);
    let ms = mentions(&ws, PHRASES);
    if let Some(&(_, last)) = ms.last() {
        let distinct = ms.iter().any(|&(_, a)| a != last);
        return (Some((last, distinct)), ParseRule::Mention, text.trim().to_string());
    }
    (None, ParseRule::None, text.trim().to_string())
}

/// Drop a leading "Reasoning:" label.
fn strip_label(s: &str) -> String {
    let lower = s.to_lowercase();
    for label in ["reasoning:", "reason:", "thought:", "thoughts:"] {
        if lower.starts_with(label) {
            return s[label.len()..].trim().to_string();
        }
    }
    s.trim().to_string()
}

#[cfg(test)]
mod tests {
    use super::*;
    use Action::*;
    use ParseStatus::*;

    /// (answer, action, status, inconsistent)
    const CASES: &[(&str, Action, ParseStatus, bool)] = &[
        // The format the prompt asks for.
        (r#"{"reasoning": "A pedestrian is crossing ahead, slow down.", "action": "decelerate"}"#, Decelerate, Ok, false),
        (r#"{"reasoning":"Road is clear.","action":"accelerate"}"#, Accelerate, Ok, false),
        (r#"{"reasoning": "clear", "action": "idle"}"#, Idle, Ok, false),
        (r#"{"reasoning": "Pass on the left.", "action": "turn_left"}"#, TurnLeft, Ok, false),
        (r#"{"reasoning": "x", "action": "turn_right"}"#, TurnRight, Ok, false),
        (r#"{"action": 4, "reasoning": "pedestrian"}"#, Decelerate, Ok, false),
        (r#"{"action": "3"}"#, Accelerate, Ok, false),
        ("```json\n{\n  \"reasoning\": \"The pedestrian is far.\",\n  \"action\": \"accelerate\"\n}\n```", Accelerate, Ok, false),
        (r#"Sure! {"reasoning": "Pedestrian near.", "action": "slow down"}"#, Decelerate, Ok, false),
        (r#"{"reasoning": "TTC is low, I must brake hard.", "action": "accelerate"}"#, Accelerate, Ok, true),
        (r#"{"reasoning": "Clear road, speed up to the limit.", "action": "decelerate"}"#, Decelerate, Ok, true),
        (r#"{"reasoning": "first", "action": "idle"} then {"reasoning": "second", "action": "decelerate"}"#, Decelerate, Ok, false),
        // Markers.
        ("Reasoning: the pedestrian is in my lane.\nAction: 4", Decelerate, Ok, false),
        ("Action: decelerate", Decelerate, Ok, false),
        ("**Action:** 3 (accelerate)", Accelerate, Ok, false),
        ("## Final action: TURN_LEFT", TurnLeft, Ok, false),
        ("Decision: LANE_RIGHT", TurnRight, Ok, false),
        ("Action: FASTER", Accelerate, Ok, false),
        ("Action: SLOWER", Decelerate, Ok, false),
        ("action = idle", Idle, Ok, false),
        ("The best action is to slow down.", Decelerate, Ok, false),
        ("Answer: 0", Idle, Ok, false),
        ("Action: 3 (decelerate)", Decelerate, Ambiguous, false),
        ("Action: accelerate\nWait, the pedestrian is close.\nFinal action: decelerate", Decelerate, Ok, false),
        ("Action: stop", Decelerate, Ok, false),
        ("Action: left", TurnLeft, Ok, false),
        ("Reasoning: pedestrian crossing, I will yield.\nAction: accelerate", Accelerate, Ok, true),
        ("Reasoning: nothing ahead, I can speed up.\nAction: 3", Accelerate, Ok, false),
        ("Action: `4` - decelerate", Decelerate, Ok, false),
        // Free text.
        ("I should slow down because a pedestrian is crossing.", Decelerate, Ok, false),
        ("The road ahead is clear, so I will accelerate.", Accelerate, Ok, false),
        ("Change to the left lane to pass the pedestrian safely.", TurnLeft, Ok, false),
        ("Best to move to the right lane.", TurnRight, Ok, false),
        ("Maintain the current speed.", Idle, Ok, false),
        ("Do not accelerate; decelerate instead.", Decelerate, Ok, false),
        ("Don't speed up now. Keep the current speed.", Idle, Ok, false),
        ("I could accelerate, but slowing down is safer.", Decelerate, Ambiguous, false),
        ("Brake!", Decelerate, Ok, false),
        // Nothing usable.
        ("", Decelerate, Fallback, false),
        ("The pedestrian is 12 m ahead.", Decelerate, Fallback, false),
        ("I am not sure.", Decelerate, Fallback, false),
        (r#"{"reasoning": "hmm", "action": "fly"}"#, Decelerate, Fallback, false),
        ("Action: 7", Decelerate, Fallback, false),
        ("<think>\n\n</think>", Decelerate, Fallback, false),
    ];

    #[test]
    fn table() {
        for (text, action, status, inconsistent) in CASES {
            let p = parse(text);
            assert_eq!((p.action, p.status, p.inconsistent), (*action, *status, *inconsistent), "for {text:?}: {p:?}");
        }
    }

    #[test]
    fn reasoning_is_extracted() {
        assert_eq!(parse(r#"{"reasoning": "Clear.", "action": "idle"}"#).reasoning, "Clear.");
        assert_eq!(parse(r#"{"action":"decelerate"}"#).reasoning, "", "an action-only answer has none");
        let p = parse(" decelerate\n");
        assert_eq!((p.action, p.rule, p.status, p.reasoning.as_str()), (Action::Decelerate, ParseRule::Word, ParseStatus::Ok, ""));
        assert_eq!(parse("turn_left").action, Action::TurnLeft);
        assert_eq!(parse("accelerate now").rule, ParseRule::Mention, "a word answer is the name alone");
        assert_eq!(parse("Reasoning: ped ahead.\nAction: 4").reasoning, "ped ahead.");
        assert_eq!(parse("Action: 4").rule, ParseRule::Marker);
        assert_eq!(parse("slow down").rule, ParseRule::Mention);
    }

    #[test]
    fn deterministic_and_never_panics_on_odd_input() {
        for text in ["{", "}{", "{\"action\":", "\u{0}\u{1b}[2J action: 4", "ääää action: ü", &"{".repeat(500)] {
            let a = parse(text);
            assert_eq!(a, parse(text));
        }
    }
}
