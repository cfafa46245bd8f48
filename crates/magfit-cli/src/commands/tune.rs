//! `magfit tune-fuzzy`: [`magfit_lab::evaluate_report::tune_report`] with a progress bar.

use crate::args::TuneArgs;
use crate::error::CliError;
use magfit_lab::evaluate_report::{tune_report, tune_windows};

pub fn run(args: &TuneArgs) -> Result<String, CliError> {
    let windows = tune_windows(args.windows, args.seed)?;
    let bar = crate::terminal::progress(windows.len() as u64, "windows");
    let text = tune_report(&windows, args.seed, &|| bar.inc(1));
    bar.finish_and_clear();
    Ok(text)
}
