//! Drawing is a function of state: `draw(frame, &Curation, &Keymap)` paints the four
//! panes (Road, Prompt, Neighbours, Output), the status line and the help bar, and the
//! modal editor, label picker, help and entry popups. No I/O, no waiting.
//! Each pane is drawn in a file of its own.

mod neighbours;
mod output;
mod popups;
mod prompt;
mod status;

use super::keymap::Keymap;
use super::road::road_canvas;
use crosswalk_curation::{Curation, Mode};
use ratatui::layout::{Constraint, Direction, Layout};
use ratatui::style::{Modifier, Style};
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
