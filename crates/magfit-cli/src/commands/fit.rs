use crate::args::{FitArgs, FitFormat, ModelArg};
use crate::error::CliError;
use crate::output::FitReport;
use magfit::fit::robust::{fit_robust, RobustOptions};
use magfit::judge::{judge_fit, judge_robust};
use magfit::{FitOptions, Model};

pub fn run(args: &FitArgs) -> Result<String, CliError> {
    let judge_options = super::judge_options(&args.judge, args.field)?;
    let samples = super::read_input(&args.input)?;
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
    let fail = |e: magfit::Error| super::fit_error(&samples, e);
    let (fit, judgement) = if args.judge.keep_outliers {
        let fit = magfit::fit(&samples.points, &options).map_err(fail)?;
        let judgement = judge_fit(&samples.points, Ok(fit.clone()), &judge_options);
        (fit, judgement)
    } else {
        let robust = fit_robust(&samples.points, &options, &RobustOptions::default()).map_err(fail)?;
        let fit = robust.fit.clone();
        (fit, judge_robust(&samples.points, Ok(robust), &judge_options))
    };
    let report = FitReport::new(&samples.source, &samples.columns, &samples.column_note, &fit, &judgement);
    let render = |format: FitFormat| match format {
        FitFormat::Text => report.text(),
        FitFormat::Json => report.json(),
        FitFormat::C => report.c_header(),
        FitFormat::Rust => report.rust_source(),
    };
    match &args.output {
        Some(path) => {
            let format = args.format.unwrap_or_else(|| format_of(path));
            super::write_file(path, &render(format))?;
            Ok(report.text())
        }
        None => Ok(render(args.format.unwrap_or(FitFormat::Text))),
    }
}

/// The format a file's extension asks for; JSON (what `apply` reads) when it says none.
fn format_of(path: &std::path::Path) -> FitFormat {
    match path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref() {
        Some("h" | "c" | "hpp") => FitFormat::C,
        Some("rs") => FitFormat::Rust,
        Some("txt") => FitFormat::Text,
        _ => FitFormat::Json,
    }
}
