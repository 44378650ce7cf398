//! The popups over the panes: the editor, the label picker, help and an entry read whole.

use super::pane;
use crate::keymap::{KeyMode, Keymap};
use crate::sanitize::sanitize;
use crosswalk_curation::{Curation, Editor, LabelPicker, UiAction};
use crosswalk_memory::entry::Label;
use ratatui::layout::{Constraint, Direction, Layout, Rect};
use ratatui::style::{Color, Style};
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
    let actions = choices(crosswalk_base::action::Action::ALL.iter().map(|a| (a.name(), *a == ed.action)), Color::Cyan);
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
pub(super) fn entry(f: &mut Frame, n: &crosswalk_memory::Retrieved, keys: &Keymap, area: Rect) {
    let r = centered(area, 80, 70);
    f.render_widget(Clear, r);
    let e = &n.entry;
    let cur = e.current();
    let text = format!(
        "{} · rank {} · distance {:.3}{}\nscenario {} seed {} step {} · label {} · action {}\n\nScene:\n{}\n\nReasoning:\n{}\n\nrevisions: {}",
        e.id,
        n.rank,
        n.distance,
        if n.mirrored { format!(" · retrieved as its mirror image ({} there)", n.action().name()) } else { String::new() },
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

/// A row of choices with the selected one highlighted.
fn choices<'a>(items: impl Iterator<Item = (&'a str, bool)>, highlight: Color) -> Vec<Span<'static>> {
    items
        .map(|(name, selected)| {
            let s = format!(" {name} ");
            if selected {
                Span::styled(s, Style::default().fg(Color::Black).bg(highlight))
            } else {
                Span::raw(s)
            }
        })
        .collect()
}

fn centered(area: Rect, pct_x: u16, pct_y: u16) -> Rect {
    let w = area.width * pct_x / 100;
    let h = (area.height * pct_y / 100).max(8).min(area.height);
    Rect { x: area.x + (area.width - w) / 2, y: area.y + (area.height - h) / 2, width: w, height: h }
}

/// The editor widget for a text field: its lines, its cursor, wrapped at words.
fn text_area(t: &crosswalk_curation::text::TextField) -> tui_textarea::TextArea<'static> {
    let mut ta = tui_textarea::TextArea::new(t.lines().to_vec());
    let (row, col) = t.cursor();
    ta.move_cursor(tui_textarea::CursorMove::Jump(row as u16, col as u16));
    ta.set_wrap_mode(tui_textarea::WrapMode::Word);
    if !t.placeholder.is_empty() {
        ta.set_placeholder_text(t.placeholder);
    }
    ta
}

fn help_text(keys: &Keymap, app: &Curation) -> String {
    let k = |a| keys.keys_for(KeyMode::Reviewing, a).join("/");
    let mut s = format!(
        "Reviewing a decision step\n  {} accept: store the step as an entry (label good)\n  {} expert's: store the expert's action and reasoning instead (and drive on with it)\n  {} edit: change reasoning and action, then store\n  {} label: good / unsafe / ambiguous and tags, then store\n  {} reject: record the verdict, store nothing\n  {} step: no verdict, stop again at the next decision\n  {} continue: no verdict, run on to the next pause\n  {} undo the last verdict (reverts the bank, also after a restart)\n  {} pause rule: every step → interaction → doubtful\n  {} / {} scroll the prompt · {} show or fold its static rules · {} next neighbour · {} read it whole\n  {} help · {} quit\n\nEvery verdict is written to the session; an entry counts as stored only once it is on disk.\n",
        k(UiAction::Accept),
        k(UiAction::TakeExpert),
        k(UiAction::Edit),
        k(UiAction::Label),
        k(UiAction::Reject),
        k(UiAction::Skip),
        k(UiAction::Continue),
        k(UiAction::Undo),
        k(UiAction::PauseRule),
        k(UiAction::ScrollUp),
        k(UiAction::ScrollDown),
        k(UiAction::ToggleRules),
        k(UiAction::NextNeighbour),
        k(UiAction::OpenNeighbour),
        k(UiAction::Help),
        k(UiAction::Quit)
    );
    if !app.is_live() {
        s.push_str(&format!(
            "\nAudit\n  {} / {} next / previous step · {} filter: all, fallbacks, inconsistent, low TTC, collisions, disagreements\n  {} re-ask this step with the other model or bank, shown side by side\n  {} (audit --results) this episode is reviewed: open the next one at its critical step\n",
            k(UiAction::Forward),
            k(UiAction::Back),
            k(UiAction::Filter),
            k(UiAction::Counterfactual),
            k(UiAction::NextEpisode)
        ));
    }
    s
}
