//! Errors that end a command: one line for the user, and an exit code.

use std::fmt;

/// Exit code for success.
pub const EXIT_OK: u8 = 0;
/// Exit code of `judge` when the overall verdict is reject.
pub const EXIT_REJECT: u8 = 1;
/// Exit code for bad input, a fit that cannot be made, or bad arguments.
pub const EXIT_ERROR: u8 = 2;

/// An error with the source and line it concerns.
#[derive(Debug)]
pub struct CliError {
    source: String,
    line: Option<usize>,
    message: String,
}

impl CliError {
    /// A problem with an input: `source` names the file, `line` is 1-based.
    pub fn input(source: &str, line: Option<usize>, message: String) -> Self {
        CliError { source: source.to_string(), line, message }
    }

    /// The line it concerns, if any.
    pub fn line(&self) -> Option<usize> {
        self.line
    }

    /// What is wrong, without the source and line.
    pub fn message(&self) -> &str {
        &self.message
    }

    /// The same error with what to do about it appended.
    pub fn with_hint(mut self, hint: &str) -> Self {
        self.message = format!("{}; {hint}", self.message);
        self
    }
}

impl fmt::Display for CliError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.line {
            Some(line) => write!(f, "{}:{}: {}", self.source, line, self.message),
            None => write!(f, "{}: {}", self.source, self.message),
        }
    }
}

impl std::error::Error for CliError {}
