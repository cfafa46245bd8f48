//! Saving the live calibration as `fit -o` writes it: the terminal UI's `s` and `q`, and
//! the end of every session.

use crate::args::LiveSave;
use crate::error::CliError;
use crate::output::FitReport;
use magfit::judge::Judgement;
use std::path::Path;

/// Write the calibration of `judgement` to `path`, as `fit -o` does.
pub fn save(
    path: &Path,
    format: Option<LiveSave>,
    name: &str,
    judgement: &Judgement,
) -> Result<(), CliError> {
    let Ok(fit) = &judgement.fit else {
        return Err(CliError::input(name, None, "no calibration to save yet".into()));
    };
    let report = FitReport::new(name, &["x", "y", "z"].map(String::from), "live", fit, judgement);
    let format = format.unwrap_or(match magfit_analysis::fit::format_of(path) {
        crate::args::FitFormat::C => LiveSave::C,
        crate::args::FitFormat::Rust => LiveSave::Rust,
        _ => LiveSave::Json,
    });
    let text = match format {
        LiveSave::C => report.c_header(),
        LiveSave::Rust => report.rust_source(),
        LiveSave::Json => report.json(),
    };
    crate::commands::write_file(path, &text)
}
