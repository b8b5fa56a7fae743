//! A progress bar on stderr when it is a terminal; silent otherwise.

use indicatif::{ProgressBar, ProgressStyle};

/// Progress of one long step.
pub struct Bar(Option<ProgressBar>);

impl Bar {
    /// A bar for `total` units, shown only when `enabled` and stderr is a terminal.
    pub fn new(enabled: bool, total: u64, what: &str) -> Self {
        use std::io::IsTerminal as _;
        if !enabled || !std::io::stderr().is_terminal() {
            return Bar(None);
        }
        let bar = ProgressBar::new(total);
        bar.set_style(
            ProgressStyle::with_template(
                "{msg} {bar:40} {pos}/{len} [{elapsed_precise}, eta {eta}]",
            )
            .expect("valid template"),
        );
        bar.set_message(what.to_owned());
        Bar(Some(bar))
    }

    /// Sets the units done.
    pub fn set(&self, done: u64) {
        if let Some(b) = &self.0 {
            b.set_position(done);
        }
    }

    /// One more unit done.
    pub fn inc(&self) {
        if let Some(b) = &self.0 {
            b.inc(1);
        }
    }

    /// Adds `units` to the total (work found as it goes: the jobs of one more level).
    pub fn grow(&self, units: u64) {
        if let Some(b) = &self.0 {
            b.inc_length(units);
        }
    }

    /// Clears the bar.
    pub fn finish(&self) {
        if let Some(b) = &self.0 {
            b.finish_and_clear();
        }
    }
}
