//! The status line and the help bar.

use crate::keymap::{KeyMode, Keymap};
use crate::sanitize::sanitize;
use crosswalk_curation::{Curation, Feed, Mode, UiAction};
use ratatui::layout::Rect;
use ratatui::style::{Color, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::Paragraph;
use ratatui::Frame;

pub(super) fn draw_status(f: &mut Frame, app: &Curation, keys: &Keymap, r: Rect) {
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

pub(super) fn draw_help_bar(f: &mut Frame, app: &Curation, keys: &Keymap, r: Rect) {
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
