//! The Prompt pane.

use super::pane;
use crate::keymap::{KeyMode, Keymap};
use crate::sanitize::sanitize;
use crosswalk_curation::Curation;
use ratatui::layout::Rect;
use ratatui::style::{Color, Modifier, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::{Paragraph, Wrap};
use ratatui::Frame;

/// The prompt, what changes first: this step's scene, then the examples the bank gave
/// it, then (folded behind `s`) the whole prompt as sent with its static rules.
pub(super) fn draw_prompt(f: &mut Frame, app: &Curation, keys: &Keymap, r: Rect) {
    let Some(s) = &app.current else {
        f.render_widget(Paragraph::new("waiting for the first decision step…").block(pane("Prompt")), r);
        return;
    };
    let head = |t: String| Line::from(Span::styled(t, Style::default().fg(Color::Cyan).add_modifier(Modifier::BOLD)));
    let mut lines = vec![head("This step".into())];
    lines.extend(sanitize(s.scene.trim_end()).lines().map(|l| Line::from(l.to_string())));
    lines.push(Line::from(""));
    let turns = &s.decision.prompt.turns;
    if !turns.is_empty() {
        lines.push(head(format!("Examples in the prompt ({})", turns.len())));
        for t in turns {
            let scene: String = sanitize(&t.user).lines().map(str::trim).filter(|l| !l.is_empty()).collect::<Vec<_>>().join(" · ");
            lines.push(Line::from(format!("• {scene} → {}", sanitize(&t.assistant))));
        }
    } else if !s.neighbours.is_empty() {
        lines.push(head(format!("Examples in the prompt ({})", s.neighbours.len())));
        for n in &s.neighbours {
            let f = n.features();
            let ttc = if f.phase.is_some() { format!("; TTC {:.1} s", f.ttc) } else { String::new() };
            lines.push(Line::from(format!("• {}{ttc} → {} (d {:.3})", f.brief(), n.action().name(), n.distance)));
        }
    } else {
        lines.push(head("Examples in the prompt".into()));
        lines.push(Line::from(Span::styled("none retrieved (the layout's default examples)", Style::default().fg(Color::Gray))));
    }
    lines.push(Line::from(""));
    let full = sanitize(&s.decision.prompt.full());
    if app.show_rules {
        lines.push(head(keys.keyed(KeyMode::Reviewing, "The prompt as sent ({toggle_rules} folds it)")));
        lines.extend(full.lines().map(|l| Line::from(l.to_string())));
    } else {
        let n = full.lines().count();
        lines.push(Line::from(Span::styled(
            keys.keyed(
                KeyMode::Reviewing,
                &format!("▸ the prompt as sent, with its static rules: {n} lines — {{toggle_rules}} shows them"),
            ),
            Style::default().fg(Color::Gray),
        )));
    }
    let title = keys.keyed(
        KeyMode::Reviewing,
        if app.show_rules {
            "Prompt · as sent ({toggle_rules} folds the rules)"
        } else {
            "Prompt · this step first ({toggle_rules} shows the rules)"
        },
    );
    f.render_widget(Paragraph::new(lines).block(pane(&title)).wrap(Wrap { trim: false }).scroll((app.prompt_scroll, 0)), r);
}
