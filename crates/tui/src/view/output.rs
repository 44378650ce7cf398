//! The Output pane: the answer, how it parsed, the expert beside it, the confidence.

use super::{pane, SPINNER};
use crate::sanitize::sanitize;
use crosswalk_base::parser::ParseStatus;
use crosswalk_curation::{Curation, Feed, Step};
use ratatui::layout::{Constraint, Direction, Layout, Rect};
use ratatui::style::{Color, Modifier, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Borders, Paragraph, Wrap};
use ratatui::Frame;

fn proposal_lines(s: &Step) -> Vec<Line<'static>> {
    let p = &s.decision.parsed;
    let status = match p.status {
        ParseStatus::Ok => Span::styled(format!("parse ok ({:?})", p.rule).to_lowercase(), Style::default().fg(Color::Green)),
        ParseStatus::Ambiguous => Span::styled("parse AMBIGUOUS".to_string(), Style::default().fg(Color::Yellow)),
        ParseStatus::Fallback => Span::styled("FALLBACK (no usable answer)".to_string(), Style::default().fg(Color::Red)),
    };
    let consistency = if p.inconsistent {
        Span::styled(" · INCONSISTENT reasoning/action", Style::default().fg(Color::Red))
    } else {
        Span::raw(" · consistent")
    };
    let mut lines = vec![
        Line::from(vec![
            Span::styled(format!("action {}", p.action), Style::default().add_modifier(Modifier::BOLD)),
            Span::raw(" · "),
            status,
            consistency,
        ]),
        Line::from(format!(
            "{}{} · latency {:.0} ms · expert: {}{}",
            s.policy,
            s.model.as_ref().map(|m| format!(" ({m})")).unwrap_or_default(),
            s.decision.wall.latency_ms,
            s.expert.name(),
            if s.disagrees() { " (DISAGREES)" } else { " (agrees)" }
        )),
    ];
    if let Some(fail) = &s.decision.failure_text() {
        lines.push(Line::from(Span::styled(sanitize(fail), Style::default().fg(Color::Red))));
    }
    if let Some(ttc) = s.ttc() {
        lines.push(Line::from(format!("critical TTC {ttc:.2} s")));
    }
    if let Some(c) = &s.decision.confidence {
        let style = if c.chosen < 0.6 { Style::default().fg(Color::Yellow) } else { Style::default() };
        lines.push(Line::from(Span::styled(sanitize(&format!("confidence {}", c.describe())), style)));
    }
    lines.push(Line::from(""));
    for l in sanitize(&s.decision.raw_output).lines() {
        lines.push(Line::from(l.to_string()));
    }
    lines
}

pub(super) fn draw_output(f: &mut Frame, app: &Curation, r: Rect) {
    let block = pane("Output");
    if app.thinking && app.is_live() {
        let spin = SPINNER[(app.tick % SPINNER.len() as u64) as usize];
        let mut lines = vec![Line::from(format!("{spin} the policy is thinking…"))];
        if let Some(s) = &app.current {
            lines.push(Line::from(""));
            lines.push(Line::from(Span::styled("previous step:", Style::default().fg(Color::Gray))));
            lines.extend(proposal_lines(s));
        }
        f.render_widget(Paragraph::new(lines).block(block).wrap(Wrap { trim: false }), r);
        return;
    }
    let Some(s) = &app.current else {
        f.render_widget(Paragraph::new("").block(block), r);
        return;
    };
    if let Feed::Recorded { counterfactual: Some((at, result)), cursor, other, .. } = &app.feed {
        if at == cursor {
            let inner = block.inner(r);
            f.render_widget(block, r);
            let cols = Layout::default()
                .direction(Direction::Horizontal)
                .constraints([Constraint::Percentage(50), Constraint::Percentage(50)])
                .split(inner);
            f.render_widget(
                Paragraph::new(proposal_lines(s))
                    .block(Block::default().borders(Borders::RIGHT).title("recorded"))
                    .wrap(Wrap { trim: false }),
                cols[0],
            );
            let right: Vec<Line> = match result {
                Ok((raw, action)) => {
                    let mut v = vec![Line::from(Span::styled(format!("action {action}"), Style::default().add_modifier(Modifier::BOLD)))];
                    if *action != s.decision.parsed.action {
                        v.push(Line::from(Span::styled("differs from the recorded action", Style::default().fg(Color::Yellow))));
                    }
                    v.push(Line::from(""));
                    v.extend(sanitize(raw).lines().map(|l| Line::from(l.to_string())));
                    v
                }
                Err(e) => vec![Line::from(Span::styled(sanitize(&e.0), Style::default().fg(Color::Red)))],
            };
            let title = format!("counterfactual: {}", other.clone().unwrap_or_default());
            f.render_widget(Paragraph::new(right).block(Block::default().title(title)).wrap(Wrap { trim: false }), cols[1]);
            return;
        }
    }
    f.render_widget(Paragraph::new(proposal_lines(s)).block(block).wrap(Wrap { trim: false }), r);
}
