//! `magfit experiment`: [`magfit_lab::experiment_report`] run under the judge's flags, its
//! files and figure (`crate::plot`) written into the directory, its table printed.

use crate::args::ExperimentArgs;
use crate::error::CliError;
use crate::plot::{per_group, Series};
use magfit_lab::experiment_report::{experiment_report, FILES};
use plotters::style::RGBColor;

pub fn run(args: &ExperimentArgs) -> Result<String, CliError> {
    let options = args.judge.options(crate::args::KnownField { field: None });
    let spinner = crate::terminal::progress(1, "experiment");
    let report = experiment_report(args.seed, &options);
    spinner.finish_and_clear();
    let dir = &args.out;
    std::fs::create_dir_all(dir)
        .map_err(|err| CliError::input(&dir.display().to_string(), None, format!("cannot create: {err}")))?;
    let f = &report.figure;
    let series: Vec<Series> = f
        .series
        .iter()
        .map(|s| Series {
            name: s.name,
            values: s.values.clone(),
            colour: RGBColor(s.colour[0], s.colour[1], s.colour[2]),
        })
        .collect();
    let svg = per_group(f.title, &series, &f.labels, &f.limits);
    for (file, text) in FILES.iter().zip([&report.json, &report.csv, &svg]) {
        super::write_file(&dir.join(file), text)?;
    }
    Ok(report.text(dir))
}
