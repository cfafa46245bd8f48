//! One module per subcommand: parse nothing, compute nothing; call the core and print.

pub mod apply;
pub mod fit;
pub mod simulate;

use crate::error::CliError;
use std::path::Path;

/// Write `text` to `path`, naming the file in the error.
pub fn write_file(path: &Path, text: &str) -> Result<(), CliError> {
    std::fs::write(path, text)
        .map_err(|e| CliError::input(&path.display().to_string(), None, format!("cannot write: {e}")))
}
