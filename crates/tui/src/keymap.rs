//! Keys are data: per mode, a key maps to a `UiAction`. Defaults are embedded from
//! config/keymap.toml; a user TOML is merged over them.

use crossterm::event::{KeyCode, KeyEvent, KeyModifiers};
use crosswalk_curation::UiAction;
use std::collections::HashMap;
use std::path::Path;

pub const DEFAULT_KEYMAP: &str = include_str!("../../../config/keymap.toml");

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum KeyMode {
    Reviewing,
    Editing,
    Labelling,
}

#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct Key {
    pub code: KeyCode,
    pub ctrl: bool,
    pub alt: bool,
}

#[derive(Debug, Clone, Default)]
pub struct Keymap {
    map: HashMap<(KeyMode, Key), UiAction>,
}

#[derive(Debug, thiserror::Error)]
#[error("keymap {source_name}: {message}")]
pub struct KeymapError {
    pub source_name: String,
    pub message: String,
}

/// A keymap file the user gave.
impl crosswalk_base::error::Classify for KeymapError {
    fn kind(&self) -> crosswalk_base::error::Kind {
        crosswalk_base::error::Kind::BadInput
    }
}

pub fn parse_key(s: &str) -> Option<Key> {
    let mut ctrl = false;
    let mut alt = false;
    let mut rest = s;
    loop {
        if let Some(r) = rest.strip_prefix("ctrl-") {
            ctrl = true;
            rest = r;
        } else if let Some(r) = rest.strip_prefix("alt-") {
            alt = true;
            rest = r;
        } else {
            break;
        }
    }
    let code = match rest {
        "space" => KeyCode::Char(' '),
        "enter" => KeyCode::Enter,
        "esc" => KeyCode::Esc,
        "tab" => KeyCode::Tab,
        "backtab" => KeyCode::BackTab,
        "up" => KeyCode::Up,
        "down" => KeyCode::Down,
        "left" => KeyCode::Left,
        "right" => KeyCode::Right,
        "pageup" => KeyCode::PageUp,
        "pagedown" => KeyCode::PageDown,
        "backspace" => KeyCode::Backspace,
        f if f.starts_with('f') && f.len() > 1 => KeyCode::F(f[1..].parse().ok()?),
        c if c.chars().count() == 1 => KeyCode::Char(c.chars().next()?),
        _ => return None,
    };
    Some(Key { code, ctrl, alt })
}

impl Key {
    pub fn from_event(e: &KeyEvent) -> Key {
        Key { code: e.code, ctrl: e.modifiers.contains(KeyModifiers::CONTROL), alt: e.modifiers.contains(KeyModifiers::ALT) }
    }
}

/// The action a keymap file names ("accept", "take_expert", …).
fn action_named(name: &str) -> Option<UiAction> {
    serde_json::from_value(serde_json::Value::String(name.into())).ok()
}

fn mode_of(name: &str) -> Option<KeyMode> {
    match name {
        "reviewing" => Some(KeyMode::Reviewing),
        "editing" => Some(KeyMode::Editing),
        "labelling" => Some(KeyMode::Labelling),
        _ => None,
    }
}

impl Keymap {
    /// Merge a keymap TOML over this one.
    pub fn merge(&mut self, text: &str, source_name: &str) -> Result<(), KeymapError> {
        let err = |message: String| KeymapError { source_name: source_name.into(), message };
        let table: toml::Table = toml::from_str(text).map_err(|e| err(e.to_string()))?;
        for (mode_name, keys) in table {
            let mode = mode_of(&mode_name).ok_or_else(|| err(format!("unknown mode [{mode_name}] (reviewing, editing, labelling)")))?;
            let keys = keys.as_table().ok_or_else(|| err(format!("[{mode_name}] must be a table of key = \"action\"")))?;
            for (k, v) in keys {
                let key = parse_key(k).ok_or_else(|| err(format!("[{mode_name}] `{k}` is not a key")))?;
                let name = v.as_str().ok_or_else(|| err(format!("[{mode_name}] {k}: the action must be a string")))?;
                let action = action_named(name).ok_or_else(|| err(format!("[{mode_name}] {k}: unknown action `{name}`")))?;
                self.map.insert((mode, key), action);
            }
        }
        Ok(())
    }

    pub fn defaults() -> Keymap {
        let mut k = Keymap::default();
        k.merge(DEFAULT_KEYMAP, "embedded defaults").expect("the embedded keymap parses");
        k
    }

    /// Defaults, with the user's file over them when given.
    pub fn load(user: Option<&Path>) -> Result<Keymap, KeymapError> {
        let mut k = Keymap::defaults();
        if let Some(p) = user {
            let text =
                std::fs::read_to_string(p).map_err(|e| KeymapError { source_name: p.display().to_string(), message: e.to_string() })?;
            k.merge(&text, &p.display().to_string())?;
        }
        Ok(k)
    }

    pub fn action(&self, mode: KeyMode, e: &KeyEvent) -> Option<UiAction> {
        self.map.get(&(mode, Key::from_event(e))).copied()
    }

    /// The keys bound to an action in a mode, for the help bar.
    pub fn keys_for(&self, mode: KeyMode, action: UiAction) -> Vec<String> {
        let mut v: Vec<String> = self.map.iter().filter(|((m, _), a)| *m == mode && **a == action).map(|((_, k), _)| describe(k)).collect();
        v.sort();
        v
    }

    /// `text` with each `{action}` (an action's name as the keymap file spells it) replaced
    /// by the key bound to it in `mode` (the first in sort order; "unbound" when none), so a
    /// hint names the key the operator's keymap gives. Other braces are left as they are.
    pub fn keyed(&self, mode: KeyMode, text: &str) -> String {
        let mut out = String::with_capacity(text.len());
        let mut rest = text;
        while let Some(i) = rest.find('{') {
            out.push_str(&rest[..i]);
            let after = &rest[i + 1..];
            let action = after.find('}').and_then(|j| action_named(&after[..j]).map(|a| (a, j)));
            match action {
                Some((a, j)) => {
                    out.push_str(self.keys_for(mode, a).first().map_or("unbound", String::as_str));
                    rest = &after[j + 1..];
                }
                None => {
                    out.push('{');
                    rest = after;
                }
            }
        }
        out.push_str(rest);
        out
    }
}

pub fn describe(k: &Key) -> String {
    let base = match k.code {
        KeyCode::Char(' ') => "space".to_string(),
        KeyCode::Char(c) => c.to_string(),
        KeyCode::Enter => "enter".into(),
        KeyCode::Esc => "esc".into(),
        KeyCode::Tab => "tab".into(),
        KeyCode::Up => "↑".into(),
        KeyCode::Down => "↓".into(),
        KeyCode::Left => "←".into(),
        KeyCode::Right => "→".into(),
        other => format!("{other:?}").to_lowercase(),
    };
    format!("{}{}{base}", if k.ctrl { "ctrl-" } else { "" }, if k.alt { "alt-" } else { "" })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ev(c: char) -> KeyEvent {
        KeyEvent::new(KeyCode::Char(c), KeyModifiers::NONE)
    }

    #[test]
    fn shipped_keymap_parses_and_binds_the_verdict_keys() {
        let k = Keymap::defaults();
        for (c, a) in [
            ('a', UiAction::Accept),
            ('e', UiAction::Edit),
            ('l', UiAction::Label),
            ('x', UiAction::Reject),
            (' ', UiAction::Skip),
            ('u', UiAction::Undo),
            ('c', UiAction::Continue),
            ('?', UiAction::Help),
            ('q', UiAction::Quit),
        ] {
            assert_eq!(k.action(KeyMode::Reviewing, &ev(c)), Some(a), "{c}");
        }
        let save = KeyEvent::new(KeyCode::Char('s'), KeyModifiers::CONTROL);
        assert_eq!(k.action(KeyMode::Editing, &save), Some(UiAction::Confirm));
        assert_eq!(k.action(KeyMode::Editing, &ev('a')), None, "typing in the editor is text");
        assert_eq!(k.action(KeyMode::Labelling, &ev('s')), Some(UiAction::LabelUnsafe));
    }

    #[test]
    fn user_keymap_merges_over_defaults_and_bad_files_are_named() {
        let mut k = Keymap::defaults();
        k.merge("[reviewing]\ny = \"accept\"\na = \"reject\"\n", "mine.toml").unwrap();
        assert_eq!(k.action(KeyMode::Reviewing, &ev('y')), Some(UiAction::Accept));
        assert_eq!(k.action(KeyMode::Reviewing, &ev('a')), Some(UiAction::Reject));
        assert_eq!(k.action(KeyMode::Reviewing, &ev('e')), Some(UiAction::Edit), "the rest stays");
        let e = k.merge("[reviewing]\nz = \"explode\"\n", "mine.toml").unwrap_err();
        assert!(e.to_string().contains("mine.toml") && e.to_string().contains("explode"));
        assert!(k.merge("[driving]\nz = \"accept\"\n", "m").is_err());
        assert!(k.merge("[reviewing]\nnotakey = \"accept\"\n", "m").is_err());
    }

    #[test]
    fn hints_name_the_bound_keys() {
        let mut k = Keymap::defaults();
        let hint = "paused: {accept} accept · {quit} quits · {label_good} · {nothing} {x";
        assert_eq!(k.keyed(KeyMode::Reviewing, hint), "paused: a accept · q quits · unbound · {nothing} {x");
        k.merge("[reviewing]\ny = \"accept\"\na = \"reject\"\n", "mine.toml").unwrap();
        assert_eq!(k.keyed(KeyMode::Reviewing, "{accept} accept"), "y accept");
        assert_eq!(k.keyed(KeyMode::Labelling, "{label_good} good"), "g good");
    }
}
