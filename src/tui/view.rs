//! Drawing is a function of state: `draw(frame, &Curation, &Keymap)` paints the four
//! panes (Road, Prompt, Neighbours, Output), the status line and the help bar, and the
//! modal editor, label picker, help and entry popups. No I/O, no waiting.

use super::keymap::{KeyMode, Keymap};
use super::road::road_canvas;
use super::sanitize::sanitize;
use crate::curation::{Curation, Feed, Mode, Step, UiAction};
use crate::memory::entry::Label;
use crate::parser::ParseStatus;
use ratatui::layout::{Constraint, Direction, Layout, Rect};
use ratatui::style::{Color, Modifier, Style};
use ratatui::text::{Line, Span, Text};
use ratatui::widgets::{Block, Borders, Clear, List, ListItem, ListState, Paragraph, Wrap};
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
    draw_prompt(f, app, keys, top[1]);
    draw_neighbours(f, app, bottom[0]);
    draw_output(f, app, bottom[1]);
    draw_status(f, app, keys, rows[2]);
    draw_help_bar(f, app, keys, rows[3]);
    match &app.mode {
        Mode::Editing(ed) => {
            let r = centered(area, 80, 60);
            f.render_widget(Clear, r);
            let title = keys.keyed(KeyMode::Editing, "Edit the decision ({confirm} store · {next_field} field · {cancel} cancel)");
            let block = pane(&title);
            let inner = block.inner(r);
            f.render_widget(block, r);
            let parts =
                Layout::default().direction(Direction::Vertical).constraints([Constraint::Min(3), Constraint::Length(2)]).split(inner);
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
        Mode::Labelling(p) => {
            let r = centered(area, 60, 40);
            f.render_widget(Clear, r);
            let title = keys.keyed(
                KeyMode::Labelling,
                "Label ({label_good} good · {label_unsafe} unsafe · {label_ambiguous} ambiguous · tags below · {confirm} store · {cancel} cancel)",
            );
            let block = pane(&title);
            let inner = block.inner(r);
            f.render_widget(block, r);
            let parts =
                Layout::default().direction(Direction::Vertical).constraints([Constraint::Length(2), Constraint::Min(3)]).split(inner);
            let labels = choices([Label::Good, Label::Unsafe, Label::Ambiguous].iter().map(|l| (l.name(), *l == p.label)), Color::Yellow);
            f.render_widget(Paragraph::new(Line::from(labels)), parts[0]);
            let mut ta = text_area(&p.tags);
            ta.set_block(Block::default().borders(Borders::ALL).title("Tags (comma or space separated)"));
            f.render_widget(&ta, parts[1]);
        }
        Mode::Help => {
            let r = centered(area, 70, 80);
            f.render_widget(Clear, r);
            f.render_widget(
                Paragraph::new(help_text(keys, app))
                    .block(pane(&keys.keyed(KeyMode::Reviewing, "Help ({cancel} closes)")))
                    .wrap(Wrap { trim: false }),
                r,
            );
        }
        Mode::Neighbour(i) => {
            if let Some(n) = step.and_then(|s| s.neighbours.get(*i)) {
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
                    Paragraph::new(sanitize(&text))
                        .block(pane(&keys.keyed(KeyMode::Reviewing, "Entry ({cancel} closes)")))
                        .wrap(Wrap { trim: false }),
                    r,
                );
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

/// The prompt, what changes first: this step's scene, then the examples the bank gave
/// it, then (folded behind `s`) the whole prompt as sent with its static rules.
fn draw_prompt(f: &mut Frame, app: &Curation, keys: &Keymap, r: Rect) {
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
            let f = &n.entry.features;
            let ttc = if f.phase.is_some() { format!("; TTC {:.1} s", f.ttc) } else { String::new() };
            lines.push(Line::from(format!("• {}{ttc} → {} (d {:.3})", f.brief(), n.entry.current().action.name(), n.distance)));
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

fn draw_neighbours(f: &mut Frame, app: &Curation, r: Rect) {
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
                Line::from(format!("{} d={:.3} {} [{}]", n.entry.id, n.distance, cur.action.name(), cur.label.name())),
                Line::from(Span::styled(format!("  {}", n.entry.features.brief()), Style::default().fg(Color::Cyan))),
                Line::from(Span::styled(format!("  {first}"), Style::default().fg(Color::Gray))),
            ]))
        })
        .collect();
    let mut state = ListState::default().with_selected(Some(app.neighbour));
    let list = List::new(items).block(pane("Neighbours")).highlight_style(Style::default().add_modifier(Modifier::REVERSED));
    f.render_stateful_widget(list, r, &mut state);
}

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

fn draw_output(f: &mut Frame, app: &Curation, r: Rect) {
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

fn draw_status(f: &mut Frame, app: &Curation, keys: &Keymap, r: Rect) {
    let (step, time) = app.current.as_ref().map_or((0, 0.0), |s| (s.decision.obs.step, s.decision.obs.time));
    let bank = match (&app.bank_name, app.target) {
        (Some(b), Some(t)) => format!("bank {b} {}/{t}", app.entries),
        (Some(b), None) => format!("bank {b} {} entries", app.entries),
        (None, _) => "no bank".to_string(),
    };
    let state = match (&app.feed, app.paused, app.done) {
        (_, _, true) => "done".to_string(),
        (Feed::Live, true, _) => "PAUSED".to_string(),
        (Feed::Live, false, _) => "running".to_string(),
        (Feed::Recorded { filter, queue: Some(q), .. }, _, _) => format!("audit · {} · filter {}", q.progress(), filter.name()),
        (Feed::Recorded { filter, .. }, _, _) => format!("audit · filter {}", filter.name()),
    };
    let episode = app.current.as_ref().map_or(app.episode_line.clone(), |s| format!("{} seed {}", s.scenario, s.seed));
    let storing = if app.storing > 0 { format!(" · storing {}…", app.storing) } else { String::new() };
    let last: Vec<&str> = app.history.iter().take(3).map(|s| s.as_str()).collect();
    let tally = match app.tally.line() {
        t if t.is_empty() => t,
        t => format!(" · episodes {t}"),
    };
    let pause = if app.is_live() { format!(" · pause: {}", app.rule.name()) } else { String::new() };
    let text = format!(
        " {state} · {episode} · step {step} · t {time:.1} s · {bank}{storing}{tally}{pause} · last: {} · {}",
        if last.is_empty() { "–".to_string() } else { last.join(", ") },
        sanitize(&keys.keyed(KeyMode::Reviewing, &app.message))
    );
    f.render_widget(Paragraph::new(text).style(Style::default().fg(Color::Black).bg(Color::Gray)), r);
}

const AUDIT_KEYS: [(UiAction, &str); 13] = [
    (UiAction::NextEpisode, "next episode"),
    (UiAction::Forward, "next"),
    (UiAction::Back, "prev"),
    (UiAction::Filter, "filter"),
    (UiAction::Accept, "accept"),
    (UiAction::TakeExpert, "expert's"),
    (UiAction::Edit, "edit"),
    (UiAction::Label, "label"),
    (UiAction::Reject, "reject"),
    (UiAction::Counterfactual, "re-ask"),
    (UiAction::Undo, "undo"),
    (UiAction::Help, "help"),
    (UiAction::Quit, "quit"),
];

fn draw_help_bar(f: &mut Frame, app: &Curation, keys: &Keymap, r: Rect) {
    let mode = match app.mode {
        Mode::Editing(_) => KeyMode::Editing,
        Mode::Labelling(_) => KeyMode::Labelling,
        _ => KeyMode::Reviewing,
    };
    let wanted: &[(UiAction, &str)] = match mode {
        KeyMode::Editing => &[(UiAction::Confirm, "store"), (UiAction::NextField, "field"), (UiAction::Cancel, "cancel")],
        KeyMode::Labelling => &[
            (UiAction::LabelGood, "good"),
            (UiAction::LabelUnsafe, "unsafe"),
            (UiAction::LabelAmbiguous, "ambiguous"),
            (UiAction::Confirm, "store"),
            (UiAction::Cancel, "cancel"),
        ],
        KeyMode::Reviewing if app.is_live() => &[
            (UiAction::Accept, "accept"),
            (UiAction::TakeExpert, "expert's"),
            (UiAction::Edit, "edit"),
            (UiAction::Label, "label"),
            (UiAction::Reject, "reject"),
            (UiAction::Skip, "step"),
            (UiAction::Continue, "continue"),
            (UiAction::Undo, "undo"),
            (UiAction::PauseRule, "pause rule"),
            (UiAction::Help, "help"),
            (UiAction::Quit, "quit"),
        ],
        // An audit; a queue adds `]` in front, a counterfactual needs another model or bank.
        KeyMode::Reviewing => &AUDIT_KEYS[if app.queue().is_some() { 0 } else { 1 }..],
    };
    let counterfactual = matches!(&app.feed, Feed::Recorded { other: Some(_), .. });
    let spans: Vec<Span> = wanted
        .iter()
        .filter(|(a, _)| *a != UiAction::Counterfactual || counterfactual)
        .filter_map(|(a, label)| {
            let k = keys.keys_for(mode, *a);
            k.first().map(|k| Span::raw(format!(" {k} {label} ")))
        })
        .collect();
    f.render_widget(Paragraph::new(Line::from(spans)).style(Style::default().fg(Color::Cyan)), r);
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
