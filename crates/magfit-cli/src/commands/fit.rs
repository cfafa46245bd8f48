use crate::args::{FitArgs, Format, ModelArg};
use crate::error::CliError;
use crate::input;
use crate::output::FitReport;
use magfit::{FitOptions, Model};

pub fn run(args: &FitArgs) -> Result<String, CliError> {
    let columns = args
        .input
        .columns
        .as_deref()
        .map(input::parse_columns)
        .transpose()
        .map_err(|m| CliError::input("--columns", None, m))?;
    if let Some(f) = args.field {
        if !(f.is_finite() && f > 0.0) {
            return Err(CliError::input("--field", None, format!("must be a positive number, got {f}")));
        }
    }
    let samples = input::read(&args.input.file, columns.as_ref())?;
    let options = FitOptions {
        model: match args.model {
            ModelArg::Sphere => Model::Sphere,
            ModelArg::Axis => Model::Axis,
            ModelArg::Ellipsoid => Model::Ellipsoid,
            ModelArg::Auto => Model::Auto,
        },
        refine: !args.no_refine,
        field: args.field,
    };
    let fit = magfit::fit(&samples.points, &options)
        .map_err(|e| CliError::input(&samples.source, None, e.to_string()))?;
    let report = FitReport::new(&samples.source, &samples.columns, &fit);
    if let Some(path) = &args.output {
        super::write_file(path, &report.json())?;
    }
    Ok(match args.format {
        Format::Text => report.text(),
        Format::Json => report.json(),
    })
}
