use crate::args::ReportArgs;
use crate::error::CliError;

/// `magfit report FILE -o report.html [--svg DIR]`: the page, each figure on its own
/// with `--svg`, and one line saying what was written.
pub fn run(args: &ReportArgs) -> Result<String, CliError> {
    let options = magfit_analysis::Options {
        input: args.input.flags.clone(),
        known: args.known,
        field_flags: args.field_flags.clone(),
        judge: args.judge,
        gyro: args.gyro.clone(),
        accel: args.accel.clone(),
        max_heading_error: args.max_heading_error,
        vehicle: args.vehicle,
        heading_column: args.heading_column.clone(),
        heading_true: args.heading_true,
        mount: args.mount.clone(),
        window: args.window.window,
        ..Default::default()
    };
    let report = magfit_analysis::report::report(&super::input(&args.input), &options)?;
    super::write_file(&args.output, &report.html)?;
    if let Some(dir) = &args.svg {
        std::fs::create_dir_all(dir)
            .map_err(|e| CliError::input(&dir.display().to_string(), None, format!("cannot create: {e}")))?;
        for (name, svg) in &report.figures {
            super::write_file(&dir.join(format!("{name}.svg")), svg)?;
        }
    }
    Ok(report.summary(&args.output))
}
