//! A terminal progress bar behind the library's `Progress` trait.

use std::io::IsTerminal;

use concord_data::progress::{Progress, Silent};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

const TEMPLATE: &str = "{msg:>12} [{bar:40}] {pos}/{len} ({eta})";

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

/// A bar when stderr is a terminal and the user did not ask for quiet, else nothing.
pub fn for_terminal(quiet: bool) -> Box<dyn Progress> {
    if quiet || !std::io::stderr().is_terminal() {
        return Box::new(Silent);
    }
    let bar = ProgressBar::with_draw_target(Some(0), ProgressDrawTarget::stderr());
    // TEMPLATE is a constant whose syntax the test below checks.
    let style = ProgressStyle::with_template(TEMPLATE)
        .expect("valid progress template")
        .progress_chars("=> ");
    bar.set_style(style);
    Box::new(Bar(bar))
}

#[cfg(test)]
mod tests {
    #[test]
    fn template_parses() {
        assert!(indicatif::ProgressStyle::with_template(super::TEMPLATE).is_ok());
    }
}
