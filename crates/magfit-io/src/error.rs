//! What is wrong with an input: the source (a file, standard input, a flag), the line
//! when there is one, and what is wrong, printed as one line.

use std::fmt;

/// An error with the source and line it concerns.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Error {
    source: String,
    line: Option<usize>,
    message: String,
}

impl Error {
    /// A problem with an input: `source` names the file, `line` is 1-based.
    pub fn input(source: &str, line: Option<usize>, message: String) -> Self {
        Error { source: source.to_string(), line, message }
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

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.line {
            Some(line) => write!(f, "{}:{}: {}", self.source, line, self.message),
            None => write!(f, "{}: {}", self.source, self.message),
        }
    }
}

impl std::error::Error for Error {}
