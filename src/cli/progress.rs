//! Progress, in the program's one style: a bar on a terminal; without one (a log under
//! nohup, Slurm or CI) plain lines on stderr at a steady pace; nothing with `--quiet`.

use std::time::{Duration, Instant};

/// A progress bar of `len`: the bar, then `what` (a template tail such as
/// "{pos}/{len} episodes  {msg}").
pub fn progress_bar(len: u64, what: &str) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(len);
    bar.set_style(
        indicatif::ProgressStyle::with_template(&format!("{{bar:30}} {what}")).unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar
}

/// A line above the bar, or on stderr when the bar is hidden (stderr is not a terminal),
/// where the bar's own println would print nothing.
pub fn note(bar: &indicatif::ProgressBar, line: String) {
    if bar.is_hidden() {
        eprintln!("{line}");
    } else {
        bar.println(line);
    }
}

/// How often a log gets a progress line.
const EVERY: Duration = Duration::from_secs(10);

/// Progress messages of a long measurement on stderr at the program's pace: each new stage
/// at once, and within a stage ("latency: call 3/80") a line every 10 s, not one a call.
#[derive(Default)]
pub struct Paced {
    said: Option<(String, Instant)>,
}

impl Paced {
    /// Whether `message` is due: the first of its stage (the text before its last number),
    /// or 10 s after the last line.
    pub fn due(&mut self, message: &str) -> bool {
        let stage = message.trim_end_matches(|c: char| c.is_ascii_digit() || c == '/').to_string();
        let due = match &self.said {
            Some((s, at)) => *s != stage || at.elapsed() >= EVERY,
            None => true,
        };
        if due {
            self.said = Some((stage, Instant::now()));
        }
        due
    }
}

/// Work done of a run, counted in `unit`s (episodes, steps, entries): the bar on a
/// terminal, else a line on stderr every 10 s and at the end ("batch: 12/40 episodes, 35 s
/// elapsed, about 80 s left"); nothing with `--quiet`.
pub struct Progress {
    pub bar: indicatif::ProgressBar,
    command: &'static str,
    unit: &'static str,
    quiet: bool,
    started: Instant,
    said: Instant,
}

impl Progress {
    pub fn new(command: &'static str, unit: &'static str, len: u64, template: &str, quiet: bool) -> Progress {
        let bar = if quiet { indicatif::ProgressBar::hidden() } else { progress_bar(len, template) };
        Progress { bar, command, unit, quiet, started: Instant::now(), said: Instant::now() }
    }

    /// A line for the log (an error, a start); `--quiet` keeps errors.
    pub fn note(&self, line: String) {
        note(&self.bar, line);
    }

    /// One more done, with the bar's message.
    pub fn done(&mut self, message: String) {
        self.set(self.bar.position() + 1, message);
    }

    /// `pos` done, with the bar's message.
    pub fn set(&mut self, pos: u64, message: String) {
        self.bar.set_message(message);
        self.bar.set_position(pos);
        if self.said.elapsed() >= EVERY {
            self.log();
        }
    }

    /// The progress line, when there is no bar and no `--quiet`.
    fn log(&mut self) {
        if self.quiet || !self.bar.is_hidden() {
            return;
        }
        self.said = Instant::now();
        let (pos, len) = (self.bar.position(), self.bar.length().unwrap_or(0));
        let elapsed = self.started.elapsed().as_secs_f64();
        let left = (pos > 0 && pos < len).then(|| elapsed / pos as f64 * (len - pos) as f64);
        let left = left.map_or(String::new(), |s| format!(", about {s:.0} s left"));
        eprintln!("{}: {pos}/{len} {}, {elapsed:.0} s elapsed{left}", self.command, self.unit);
    }

    /// An episode's row: its error, if it ended in one, as a line; then one more done.
    pub fn row(&mut self, row: &crosswalk_batch::report::EpisodeRow, message: String) {
        if let crosswalk_base::metrics::Outcome::Error { message } = &row.outcome {
            let first = message.lines().next().unwrap_or("");
            self.note(format!("{} {} seed {}: error: {first}", row.scenario, row.policy, row.seed));
        }
        self.done(message);
    }

    /// The bar goes; a log gets its last line.
    pub fn finish(&mut self) {
        self.log();
        self.bar.finish_and_clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stage_s_first_message_is_said_and_its_next_calls_wait_ten_seconds() {
        let mut p = Paced::default();
        assert!(p.due("latency: call 1/80"));
        assert!(!p.due("latency: call 2/80"));
        assert!(!p.due("latency: call 3/80"));
        assert!(p.due("episode, sequential"), "a new stage is said at once");
        assert!(p.due("latency: call 4/80"));
        p.said = p.said.take().map(|(s, at)| (s, at - EVERY));
        assert!(p.due("latency: call 5/80"), "ten seconds on");
    }
}
