//! What a person at a terminal sees beyond the results: colour and progress. Neither
//! appears when output goes to a file or a pipe, and colour never when `NO_COLOR` is set
//! (<https://no-color.org>).

use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;

fn colour_allowed(is_terminal: bool) -> bool {
    is_terminal && std::env::var_os("NO_COLOR").is_none_or(|v| v.is_empty())
}

/// ANSI colours used, sparingly.
#[derive(Clone, Copy)]
pub enum Colour {
    Green,
    Red,
}

fn paint(text: &str, colour: Colour, enabled: bool) -> String {
    if !enabled {
        return text.to_string();
    }
    let code = match colour {
        Colour::Green => "32",
        Colour::Red => "31",
    };
    format!("\x1b[1;{code}m{text}\x1b[0m")
}

/// `text` in `colour` when standard output is a terminal and colour is allowed.
pub fn stdout_paint(text: &str, colour: Colour) -> String {
    paint(text, colour, colour_allowed(std::io::stdout().is_terminal()))
}

/// `text` in `colour` when standard error is a terminal and colour is allowed.
pub fn stderr_paint(text: &str, colour: Colour) -> String {
    paint(text, colour, colour_allowed(std::io::stderr().is_terminal()))
}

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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_colour_off_a_terminal() {
        assert_eq!(paint("ACCEPT", Colour::Green, false), "ACCEPT");
        assert_eq!(paint("REJECT", Colour::Red, true), "\x1b[1;31mREJECT\x1b[0m");
        assert!(!colour_allowed(false));
    }
}
