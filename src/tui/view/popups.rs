//! The popups over the panes: the editor, the label picker, help and an entry read whole.

use super::{centered, choices, help_text, pane, text_area};
use crate::curation::{Curation, Editor, LabelPicker};
use crate::memory::entry::Label;
use crate::tui::keymap::{KeyMode, Keymap};
use crate::tui::sanitize::sanitize;
use ratatui::layout::{Constraint, Direction, Layout, Rect};
use ratatui::style::Color;
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Borders, Clear, Paragraph, Wrap};
use ratatui::Frame;

/// The editor: the reasoning, and the action to store with it.
pub(super) fn editor(f: &mut Frame, ed: &Editor, keys: &Keymap, area: Rect) {
    let r = centered(area, 80, 60);
    f.render_widget(Clear, r);
    let title = keys.keyed(KeyMode::Editing, "Edit the decision ({confirm} store · {next_field} field · {cancel} cancel)");
    let block = pane(&title);
    let inner = block.inner(r);
    f.render_widget(block, r);
    let parts = Layout::default().direction(Direction::Vertical).constraints([Constraint::Min(3), Constraint::Length(2)]).split(inner);
    let mut ta = text_area(&ed.reasoning);
    ta.set_block(Block::default().borders(Borders::ALL).title(if ed.field == 0 { "Reasoning ◀" } else { "Reasoning" }));
    f.render_widget(&ta, parts[0]);
    let actions = choices(crate::action::Action::ALL.iter().map(|a| (a.name(), *a == ed.action)), Color::Cyan);
    let mut line = vec![Span::raw(if ed.field == 1 { "Action ◀ " } else { "Action   " })];
    line.extend(actions);
    f.render_widget(
        Paragraph::new(vec![
            Line::from(line),
            Line::from(keys.keyed(KeyMode::Editing, "  {action_prev} / {action_next} change the action")),
        ]),
        parts[1],
    );
}

/// The label picker: the label, and free tags.
pub(super) fn label_picker(f: &mut Frame, p: &LabelPicker, keys: &Keymap, area: Rect) {
    let r = centered(area, 60, 40);
    f.render_widget(Clear, r);
    let title = keys.keyed(
        KeyMode::Labelling,
        "Label ({label_good} good · {label_unsafe} unsafe · {label_ambiguous} ambiguous · tags below · {confirm} store · {cancel} cancel)",
    );
    let block = pane(&title);
    let inner = block.inner(r);
    f.render_widget(block, r);
    let parts = Layout::default().direction(Direction::Vertical).constraints([Constraint::Length(2), Constraint::Min(3)]).split(inner);
    let labels = choices([Label::Good, Label::Unsafe, Label::Ambiguous].iter().map(|l| (l.name(), *l == p.label)), Color::Yellow);
    f.render_widget(Paragraph::new(Line::from(labels)), parts[0]);
    let mut ta = text_area(&p.tags);
    ta.set_block(Block::default().borders(Borders::ALL).title("Tags (comma or space separated)"));
    f.render_widget(&ta, parts[1]);
}

/// Help: every key of the mode.
pub(super) fn help(f: &mut Frame, app: &Curation, keys: &Keymap, area: Rect) {
    let r = centered(area, 70, 80);
    f.render_widget(Clear, r);
    f.render_widget(
        Paragraph::new(help_text(keys, app))
            .block(pane(&keys.keyed(KeyMode::Reviewing, "Help ({cancel} closes)")))
            .wrap(Wrap { trim: false }),
        r,
    );
}

/// A neighbour's entry read whole.
pub(super) fn entry(f: &mut Frame, n: &crate::memory::Retrieved, keys: &Keymap, area: Rect) {
    let r = centered(area, 80, 70);
    f.render_widget(Clear, r);
    let e = &n.entry;
    let cur = e.current();
    let text = format!(
        "{} · rank {} · distance {:.3}\nscenario {} seed {} step {} · label {} · action {}\n\nScene:\n{}\n\nReasoning:\n{}\n\nrevisions: {}",
        e.id,
        n.rank,
        n.distance,
        e.scenario,
        e.seed,
        e.step,
        cur.label.name(),
        cur.action,
        e.scene,
        cur.reasoning,
        e.revisions.iter().map(|r| format!("{} {}", r.rev, r.change)).collect::<Vec<_>>().join(", ")
    );
    f.render_widget(
        Paragraph::new(sanitize(&text)).block(pane(&keys.keyed(KeyMode::Reviewing, "Entry ({cancel} closes)"))).wrap(Wrap { trim: false }),
        r,
    );
}
