//! Drawing is a function of state: `draw(frame, &Curation, &Keymap)` paints the four
//! panes (Road, Prompt, Neighbours, Output), the status line and the help bar, and the
//! modal editor, label picker, help and entry popups. No I/O, no waiting.
//! Each pane is drawn in a file of its own.

mod neighbours;
mod output;
mod popups;
mod prompt;
mod status;

use super::keymap::{KeyMode, Keymap};
use super::road::road_canvas;
use crate::curation::{Curation, Mode, UiAction};
use ratatui::layout::{Constraint, Direction, Layout, Rect};
use ratatui::style::{Color, Modifier, Style};
use ratatui::text::Span;
use ratatui::widgets::{Block, Borders};
use ratatui::Frame;

const SPINNER: [&str; 8] = ["⠋", "⠙", "⠹", "⠸", "⠼", "⠴", "⠦", "⠧"];

fn pane(title: &str) -> Block<'_> {
    Block::default().borders(Borders::ALL).title(Span::styled(title, Style::default().add_modifier(Modifier::BOLD)))
}

pub fn draw(f: &mut Frame, app: &Curation, keys: &Keymap) {
    let area = f.area();
    let rows = Layout::default()
        .direction(Direction::Vertical)
        .constraints([Constraint::Percentage(55), Constraint::Min(6), Constraint::Length(1), Constraint::Length(1)])
        .split(area);
    let top = Layout::default()
        .direction(Direction::Horizontal)
        .constraints([Constraint::Percentage(50), Constraint::Percentage(50)])
        .split(rows[0]);
    let bottom = Layout::default()
        .direction(Direction::Horizontal)
        .constraints([Constraint::Percentage(40), Constraint::Percentage(60)])
        .split(rows[1]);
    let step = app.current.as_ref();
    f.render_widget(road_canvas(&app.road, step, pane("Road")), top[0]);
    prompt::draw_prompt(f, app, keys, top[1]);
    neighbours::draw_neighbours(f, app, bottom[0]);
    output::draw_output(f, app, bottom[1]);
    status::draw_status(f, app, keys, rows[2]);
    status::draw_help_bar(f, app, keys, rows[3]);
    match &app.mode {
        Mode::Editing(ed) => popups::editor(f, ed, keys, area),
        Mode::Labelling(p) => popups::label_picker(f, p, keys, area),
        Mode::Help => popups::help(f, app, keys, area),
        Mode::Neighbour(i) => {
            if let Some(n) = step.and_then(|s| s.neighbours.get(*i)) {
                popups::entry(f, n, keys, area);
            }
        }
        Mode::Reviewing => {}
    }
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
fn text_area(t: &crate::curation::text::TextField) -> tui_textarea::TextArea<'static> {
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
