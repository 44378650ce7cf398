//! How sure the model was: the probability of its chosen action, and the mass on each of
//! the five, read from the log-probabilities a server returns for the tokens it generated
//! (OpenAI `logprobs`/`top_logprobs`, which llama.cpp's server and Ollama also give).
//!
//! At the token where the action's name begins, every alternative the server lists that
//! spells the start of an action counts for it; a token two actions share ("turn") is split
//! by the next token when the answer went on through it, and kept as one group otherwise.
//! The masses are normalised over what spells an action: the answer grammar lets nothing
//! else through, so this is the chosen action's probability under it. Without
//! log-probabilities (a server that gives none, an answer from the response cache stored
//! without them) there is no confidence: never a made-up value.

use crosswalk_base::action::Action;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// One generated token, its log-probability, and the server's top alternatives there.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TokenLogprob {
    pub token: String,
    pub logprob: f64,
    /// The alternatives, most likely first (the token itself among them).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub top: Vec<(String, f64)>,
}

/// How sure the model was of a decision's action.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Confidence {
    /// The probability of the chosen action among the five.
    pub chosen: f64,
    /// The mass on each action by name, normalised over the five (summing to 1); two
    /// actions whose shared first token the answer did not follow are one entry,
    /// "turn_left|turn_right". Actions outside the server's top alternatives are absent.
    pub mass: BTreeMap<String, f64>,
}

impl Confidence {
    /// "0.87 (idle 0.87, decelerate 0.10, accelerate 0.03)": the chosen action's
    /// probability, then the mass on each, largest first.
    pub fn describe(&self) -> String {
        let mut mass: Vec<(&String, &f64)> = self.mass.iter().collect();
        mass.sort_by(|a, b| b.1.total_cmp(a.1));
        let each: Vec<String> = mass.iter().map(|(a, m)| format!("{a} {m:.2}")).collect();
        format!("{:.2} ({})", self.chosen, each.join(", "))
    }
}

/// The confidence of `chosen`, answered in `tokens`; None when the tokens do not spell the
/// action's name or carry no alternatives.
pub fn confidence(tokens: &[TokenLogprob], chosen: Action) -> Option<Confidence> {
    let text: String = tokens.iter().map(|t| t.token.as_str()).collect();
    let at = text.find(chosen.name())?;
    // The token the name begins in, and what of that token comes before the name.
    let (mut start, mut j) = (0, None);
    for (i, t) in tokens.iter().enumerate() {
        if at < start + t.token.len() {
            j = Some(i);
            break;
        }
        start += t.token.len();
    }
    let j = j?;
    let lead = text.get(start..at)?;
    let (here, next) = (&tokens[j], tokens.get(j + 1));
    let mut mass: BTreeMap<String, f64> = BTreeMap::new();
    for (tok, lp) in &here.top {
        let Some(rest) = tok.strip_prefix(lead).filter(|r| !r.is_empty()) else { continue };
        let spelled = spelling(rest, &Action::ALL);
        let p = lp.exp();
        match spelled.as_slice() {
            [] => {}
            [a] => *mass.entry(a.name().to_string()).or_default() += p,
            shared => {
                let followed = tok == &here.token && shared.contains(&chosen);
                let split = next.filter(|_| followed).and_then(|n| split_by(rest, n, shared));
                match split {
                    Some(parts) => {
                        for (a, share) in parts {
                            *mass.entry(a.name().to_string()).or_default() += p * share;
                        }
                    }
                    None => {
                        let group: Vec<&str> = shared.iter().map(|a| a.name()).collect();
                        *mass.entry(group.join("|")).or_default() += p;
                    }
                }
            }
        }
    }
    let total: f64 = mass.values().sum();
    let chosen_mass = *mass.get(chosen.name())?;
    if total <= 0.0 {
        return None;
    }
    mass.values_mut().for_each(|m| *m /= total);
    Some(Confidence { chosen: chosen_mass / total, mass })
}

/// The actions whose name `text` spells the start of (or spells whole, and goes on).
fn spelling(text: &str, among: &[Action]) -> Vec<Action> {
    among.iter().copied().filter(|a| a.name().starts_with(text) || text.starts_with(a.name())).collect()
}

/// How the next token splits a prefix `rest` that several actions share: each action's
/// share of the alternatives there that go on to spell it alone. None when none does.
fn split_by(rest: &str, next: &TokenLogprob, shared: &[Action]) -> Option<Vec<(Action, f64)>> {
    let mut parts: BTreeMap<usize, f64> = BTreeMap::new();
    for (tok, lp) in &next.top {
        if let [a] = spelling(&format!("{rest}{tok}"), shared).as_slice() {
            *parts.entry(shared.iter().position(|s| s == a).unwrap_or(0)).or_default() += lp.exp();
        }
    }
    let total: f64 = parts.values().sum();
    (total > 0.0).then(|| parts.into_iter().map(|(i, m)| (shared[i], m / total)).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tok(token: &str, top: &[(&str, f64)]) -> TokenLogprob {
        let top: Vec<(String, f64)> = top.iter().map(|(t, p)| (t.to_string(), p.ln())).collect();
        let logprob = top.iter().find(|(t, _)| t == token).map_or(f64::NEG_INFINITY, |(_, l)| *l);
        TokenLogprob { token: token.into(), logprob, top }
    }

    /// As llama.cpp answered "idle" here: the alternatives that spell no action ("speed",
    /// "1") do not count, and what spells one is normalised over the five.
    #[test]
    fn the_chosen_action_s_share_of_what_spells_an_action() {
        let tokens = [tok("id", &[("id", 0.6), ("speed", 0.2), ("dec", 0.1), ("acc", 0.05), ("1", 0.05)]), tok("le", &[("le", 1.0)])];
        let c = confidence(&tokens, Action::Idle).unwrap();
        assert!((c.chosen - 0.6 / 0.75).abs() < 1e-9, "{c:?}");
        assert!((c.mass["decelerate"] - 0.1 / 0.75).abs() < 1e-9);
        assert!((c.mass.values().sum::<f64>() - 1.0).abs() < 1e-9);
        assert!(!c.mass.contains_key("turn_left"));
        assert_eq!(c.describe(), "0.80 (idle 0.80, decelerate 0.13, accelerate 0.07)");
    }

    /// A first token the two turns share is split by the next one when the answer went
    /// through it, and kept as one group when it did not.
    #[test]
    fn a_shared_first_token_is_split_by_the_next_when_followed() {
        let through = [tok("turn", &[("turn", 0.5), ("id", 0.5)]), tok("_left", &[("_left", 0.75), ("_right", 0.25)])];
        let c = confidence(&through, Action::TurnLeft).unwrap();
        assert!((c.chosen - 0.375).abs() < 1e-9 && (c.mass["turn_right"] - 0.125).abs() < 1e-9, "{c:?}");
        let past = [tok("id", &[("id", 0.5), ("turn", 0.25), ("acc", 0.25)]), tok("le", &[("le", 1.0)])];
        let c = confidence(&past, Action::Idle).unwrap();
        assert!((c.mass["turn_left|turn_right"] - 0.25).abs() < 1e-9 && (c.chosen - 0.5).abs() < 1e-9, "{c:?}");
    }

    /// In a JSON answer the name begins inside a token ("\"dec"): what comes before it in
    /// that token must be spelled alike by an alternative.
    #[test]
    fn the_name_may_begin_inside_a_token() {
        let tokens = [
            tok("{\"action\": ", &[("{\"action\": ", 1.0)]),
            tok("\"dec", &[("\"dec", 0.7), ("\"acc", 0.2), ("dec", 0.1)]),
            tok("elerate\"}", &[("elerate\"}", 1.0)]),
        ];
        let c = confidence(&tokens, Action::Decelerate).unwrap();
        assert!((c.chosen - 0.7 / 0.9).abs() < 1e-9, "{c:?}");
    }

    /// No alternatives, or tokens that do not spell the answer: no confidence.
    #[test]
    fn without_alternatives_there_is_none() {
        assert_eq!(confidence(&[tok("idle", &[])], Action::Idle), None);
        assert_eq!(confidence(&[], Action::Idle), None);
        assert_eq!(confidence(&[tok("idle", &[("speed", 1.0)])], Action::Idle), None);
    }
}
