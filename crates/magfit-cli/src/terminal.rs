//! What a person at a terminal sees beyond the results: colour (the files' crate decides
//! it, [`magfit_io::colour`]) and progress, which appears only on a terminal.

use indicatif::{ProgressBar, ProgressStyle};
pub use magfit_io::colour::{stderr_paint, stdout_paint, Colour};
use std::io::IsTerminal;

/// A progress bar on standard error for `len` steps of `what`, hidden unless standard
/// error is a terminal.
pub fn progress(len: u64, what: &str) -> ProgressBar {
    bar(len, what, "{pos}/{len}")
}

/// A progress bar counting bytes, for reading large files.
pub fn byte_progress(len: u64, what: &str) -> ProgressBar {
    bar(len, what, "{bytes}/{total_bytes}")
}

fn bar(len: u64, what: &str, counter: &str) -> ProgressBar {
    if !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let template = format!("{{msg:>12}} [{{bar:40}}] {counter} ({{eta}})");
    let style = ProgressStyle::with_template(&template)
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> ");
    ProgressBar::new(len).with_style(style).with_message(what.to_string())
}
