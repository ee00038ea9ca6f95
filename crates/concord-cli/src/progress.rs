//! Progress on stderr behind the library's `Progress` trait: a bar on a terminal, plain
//! periodic lines anywhere else (a pipe, CI, a notebook), or nothing.

use std::io::IsTerminal;
use std::sync::Mutex;
use std::time::{Duration, Instant};

use clap::ValueEnum;
use concord_data::progress::{Progress, Silent};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

const TEMPLATE: &str = "{msg:>12} [{bar:40}] {pos}/{len} ({eta})";

/// How often plain progress lines are printed.
const INTERVAL: Duration = Duration::from_secs(10);

/// When to report progress (`--progress`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum When {
    /// A bar on a terminal; elsewhere a line every 10 s once a task has run that long.
    Auto,
    /// A bar on a terminal; elsewhere a line when a task starts and every 10 s.
    Always,
    /// Nothing.
    Never,
}

/// A bar on stderr.
pub struct Bar(ProgressBar);

impl Progress for Bar {
    fn start(&self, task: &str, total: u64) {
        self.0.set_length(total);
        self.0.set_position(0);
        self.0.set_message(task.to_owned());
        self.0.reset_eta();
    }

    fn advance(&self, done: u64) {
        self.0.inc(done);
    }

    fn finish(&self) {
        self.0.finish_and_clear();
    }
}

/// Plain lines on stderr, `concord: <task>: <done>/<total> (<percent>%), <elapsed> s`, at
/// most one per [`INTERVAL`].
pub struct Lines {
    at_start: bool,
    state: Mutex<LineState>,
}

struct LineState {
    task: String,
    total: u64,
    done: u64,
    started: Instant,
    printed: Instant,
}

impl LineState {
    fn line(&self) -> String {
        let percent = if self.total == 0 {
            100.0
        } else {
            100.0 * self.done as f64 / self.total as f64
        };
        format!(
            "concord: {}: {}/{} ({percent:.0}%), {:.0} s",
            self.task,
            self.done,
            self.total,
            self.started.elapsed().as_secs_f64()
        )
    }
}

impl Lines {
    fn new(at_start: bool) -> Self {
        let now = Instant::now();
        Self {
            at_start,
            state: Mutex::new(LineState {
                task: String::new(),
                total: 0,
                done: 0,
                started: now,
                printed: now,
            }),
        }
    }

    fn with_state(&self, f: impl FnOnce(&mut LineState)) {
        // A poisoned lock only means another thread panicked while reporting; the counts
        // are still usable.
        let mut state = self.state.lock().unwrap_or_else(|e| e.into_inner());
        f(&mut state);
    }
}

impl Progress for Lines {
    fn start(&self, task: &str, total: u64) {
        let at_start = self.at_start;
        self.with_state(|s| {
            let now = Instant::now();
            *s = LineState {
                task: task.to_owned(),
                total,
                done: 0,
                started: now,
                printed: now,
            };
            if at_start {
                eprintln!("{}", s.line());
            }
        });
    }

    fn advance(&self, done: u64) {
        self.with_state(|s| {
            s.done = s.done.saturating_add(done);
            if s.printed.elapsed() >= INTERVAL {
                s.printed = Instant::now();
                eprintln!("{}", s.line());
            }
        });
    }

    fn finish(&self) {
        let at_start = self.at_start;
        self.with_state(|s| {
            // A task that printed anything says that it ended.
            if at_start || s.printed != s.started {
                s.done = s.total;
                eprintln!("{}", s.line());
            }
        });
    }
}

/// The reporter `when` asks for on this stderr.
pub fn reporter(when: When) -> Box<dyn Progress> {
    match when {
        When::Never => Box::new(Silent),
        _ if std::io::stderr().is_terminal() => {
            let bar = ProgressBar::with_draw_target(Some(0), ProgressDrawTarget::stderr());
            // TEMPLATE is a constant whose syntax the test below checks.
            let style = ProgressStyle::with_template(TEMPLATE)
                .expect("valid progress template")
                .progress_chars("=> ");
            bar.set_style(style);
            Box::new(Bar(bar))
        }
        When::Auto => Box::new(Lines::new(false)),
        When::Always => Box::new(Lines::new(true)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn template_parses() {
        assert!(ProgressStyle::with_template(TEMPLATE).is_ok());
    }

    #[test]
    fn a_line_states_task_counts_and_percent() {
        let lines = Lines::new(false);
        lines.start("conflicts", 200);
        lines.advance(50);
        lines.with_state(|s| {
            assert_eq!(s.done, 50);
            assert!(
                s.line().starts_with("concord: conflicts: 50/200 (25%), "),
                "{}",
                s.line()
            );
        });
    }
}
