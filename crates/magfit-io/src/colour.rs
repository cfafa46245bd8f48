//! Colour in text output: only when the stream is a terminal, and never when `NO_COLOR`
//! is set (<https://no-color.org>).

use std::io::IsTerminal;

fn colour_allowed(is_terminal: bool) -> bool {
    is_terminal && std::env::var_os("NO_COLOR").is_none_or(|v| v.is_empty())
}

/// ANSI colours used, sparingly.
#[derive(Clone, Copy)]
pub enum Colour {
    /// Accept.
    Green,
    /// Reject, errors.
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
