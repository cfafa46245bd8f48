//! `magfit evaluate`: the flags to [`magfit_lab::evaluate_report`] (or, with `--stream` and
//! `--reference`, to the commands of those), with a progress bar, printed as asked.

use crate::args::{EvaluateArgs, Format, ResidualsArg};
use crate::error::CliError;
use magfit_lab::evaluate::Residuals;
use magfit_lab::evaluate_report::EvaluateOptions;

pub fn run(args: &EvaluateArgs) -> Result<String, CliError> {
    if args.stream {
        return super::stopping::run(args);
    }
    if let Some(dir) = &args.reference {
        return super::reference::run(args, dir);
    }
    let residuals = match args.residuals {
        ResidualsArg::White => Residuals::White,
        ResidualsArg::Realistic => Residuals::Realistic,
        ResidualsArg::Mixed => Residuals::Mixed,
    };
    let options = EvaluateOptions {
        windows: args.windows,
        seed: args.seed,
        max_error: args.max_error,
        oracle: args.oracle,
        robustness: args.robustness,
        residuals,
        real: args.real.clone(),
        per_recording: args.per_recording,
    };
    let set = options.windows()?;
    let bar = crate::terminal::progress(set.len() as u64, "windows");
    let report = options.report(&set, &|| bar.inc(1));
    bar.finish_and_clear();
    Ok(match args.format {
        Format::Json => report.json(),
        Format::JsonLines => report.json_line(),
        Format::Text => report.text(),
    })
}
