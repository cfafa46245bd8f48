//! `magfit evaluate --stream`: the flags to [`magfit_lab::stopping_report`]; JSON with
//! `--format json`, else the table.

use crate::args::{EvaluateArgs, Format};
use crate::error::CliError;
use magfit_lab::stopping_report::{stopping, StoppingOptions};

pub fn run(args: &EvaluateArgs) -> Result<String, CliError> {
    let report = stopping(&StoppingOptions {
        seeds: args.seeds,
        first_seed: args.first_seed,
        settle_refits: args.settle_refits,
        settle_margin: args.settle_margin,
        capacity: args.capacity,
        refit_every: args.refit_every,
        max_error: args.max_error,
        noise: args.noise,
    })?;
    Ok(if args.format == Format::Json { report.json() } else { report.text() })
}
