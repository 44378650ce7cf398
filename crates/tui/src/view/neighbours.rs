//! The Neighbours pane.

use super::pane;
use crate::sanitize::sanitize;
use crosswalk_curation::Curation;
use ratatui::layout::Rect;
use ratatui::style::{Color, Modifier, Style};
use ratatui::text::{Line, Span, Text};
use ratatui::widgets::{List, ListItem, ListState, Paragraph};
use ratatui::Frame;

pub(super) fn draw_neighbours(f: &mut Frame, app: &Curation, r: Rect) {
    let Some(s) = &app.current else {
        f.render_widget(Paragraph::new("").block(pane("Neighbours")), r);
        return;
    };
    if s.neighbours.is_empty() {
        let why = match s.decision.obs.nothing_to_remember(app.memory.key) {
            Some(why) => format!("{why}: nothing to retrieve"),
            None => "no bank, or nothing retrievable".into(),
        };
        f.render_widget(Paragraph::new(why).block(pane("Neighbours")), r);
        return;
    }
    let items: Vec<ListItem> = s
        .neighbours
        .iter()
        .map(|n| {
            let cur = n.entry.current();
            let first: String = sanitize(cur.reasoning.lines().next().unwrap_or("")).chars().take(60).collect();
            ListItem::new(Text::from(vec![
                Line::from(format!(
                    "{}{} d={:.3} {} [{}]",
                    n.entry.id,
                    if n.mirrored { " (mirrored)" } else { "" },
                    n.distance,
                    n.action().name(),
                    cur.label.name()
                )),
                Line::from(Span::styled(format!("  {}", n.features().brief()), Style::default().fg(Color::Cyan))),
                Line::from(Span::styled(format!("  {first}"), Style::default().fg(Color::Gray))),
            ]))
        })
        .collect();
    let mut state = ListState::default().with_selected(Some(app.neighbour));
    let list = List::new(items).block(pane("Neighbours")).highlight_style(Style::default().add_modifier(Modifier::REVERSED));
    f.render_stateful_widget(list, r, &mut state);
}
