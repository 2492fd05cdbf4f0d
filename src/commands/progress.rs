//! Progress on the terminal: [`Terminal`] draws the bars the batches of
//! [`crate::montecarlo`] report through [`Progress`], on stderr, hidden under `--quiet` or when
//! stderr is not a terminal.
use crate::montecarlo::progress::{Progress, Ticker};
use std::io::IsTerminal;

/// Bars on stderr (indicatif), or nothing when `show` is false or stderr is not a terminal.
#[derive(Clone, Copy, Debug)]
pub struct Terminal {
    show: bool,
}

impl Terminal {
    /// Bars shown unless `quiet`.
    pub fn unless(quiet: bool) -> Self {
        Terminal {
            show: !quiet && std::io::stderr().is_terminal(),
        }
    }
}

struct Bar(indicatif::ProgressBar);

impl Ticker for Bar {
    fn inc(&self, n: u64) {
        self.0.inc(n);
    }
    fn finish(&self) {
        self.0.finish_and_clear();
    }
}

impl Progress for Terminal {
    fn bar(&self, len: u64, what: &str) -> Box<dyn Ticker> {
        Box::new(Bar(progress_bar(len, what, self.show)))
    }
    fn spinner(&self, what: &str) -> Box<dyn Ticker> {
        Box::new(Bar(progress_spinner(what, self.show)))
    }
}

/// A progress bar of `len` steps of `what` on stderr, hidden when `show` is false or stderr is
/// not a terminal.
pub fn progress_bar(len: u64, what: &str, show: bool) -> indicatif::ProgressBar {
    if !show || !std::io::stderr().is_terminal() {
        return indicatif::ProgressBar::hidden();
    }
    let pb = indicatif::ProgressBar::new(len);
    if let Ok(style) = indicatif::ProgressStyle::with_template(&format!(
        "{{bar:40}} {{pos}}/{{len}} {what} {{elapsed_precise}} (eta {{eta}})"
    )) {
        pb.set_style(style);
    }
    pb
}

/// A spinner with `what` on stderr for work of unknown length, under the same rules as
/// [`progress_bar`].
pub fn progress_spinner(what: &str, show: bool) -> indicatif::ProgressBar {
    if !show || !std::io::stderr().is_terminal() {
        return indicatif::ProgressBar::hidden();
    }
    let pb = indicatif::ProgressBar::new_spinner();
    pb.set_message(what.to_string());
    pb.enable_steady_tick(std::time::Duration::from_millis(120));
    pb
}
