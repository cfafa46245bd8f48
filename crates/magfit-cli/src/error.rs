//! Errors that end a command: one line for the user (the files' error type: the source,
//! the line, what is wrong), and an exit code.

pub use magfit_io::Error as CliError;

/// Exit code for success.
pub const EXIT_OK: u8 = 0;
/// Exit code of `judge` when the overall verdict is reject.
pub const EXIT_REJECT: u8 = 1;
/// Exit code for bad input, a fit that cannot be made, or bad arguments.
pub const EXIT_ERROR: u8 = 2;
