use crate::args::{FitArgs, FitFormat, ModelArg};
use crate::error::CliError;
use crate::input;
use crate::output::FitReport;
use magfit::judge::judge_fit;
use magfit::{FitOptions, Model};

pub fn run(args: &FitArgs) -> Result<String, CliError> {
    let columns = super::columns(&args.input)?;
    let judge_options = super::judge_options(&args.judge, args.field)?;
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
    let judgement = judge_fit(&samples.points, Ok(fit.clone()), &judge_options);
    let report = FitReport::new(&samples.source, &samples.columns, &fit, &judgement);
    if let Some(path) = &args.output {
        super::write_file(path, &report.json())?;
    }
    Ok(match args.format {
        FitFormat::Text => report.text(),
        FitFormat::Json => report.json(),
        FitFormat::C => report.c_header(),
        FitFormat::Rust => report.rust_source(),
    })
}
