//! `magfit evaluate --reference DIR`: the flags to [`magfit_lab::reference_report`], the
//! document printed as asked.

use crate::args::{EvaluateArgs, Format};
use crate::error::CliError;
use magfit_lab::reference_report::{reference, ReferenceOptions};
use std::path::Path;

pub fn run(args: &EvaluateArgs, dir: &Path) -> Result<String, CliError> {
    let options = ReferenceOptions {
        max_error: args.max_error,
        sizes: args.sizes.clone(),
        thin: args.thin,
        heading: args.heading,
        rotation: super::rotation,
    };
    let report = reference(dir, &options)?;
    Ok(match args.format {
        Format::Json => report.json(),
        Format::JsonLines => report.json_line(),
        Format::Text => report.text(),
    })
}
