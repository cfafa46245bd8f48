use crate::args::{Format, QuickArgs};
use crate::error::CliError;

/// `magfit quick FILE --yaw DEG --lat --lon`: the fixed-yaw quick calibration.
pub fn run(args: &QuickArgs) -> Result<String, CliError> {
    let options = magfit_analysis::quick::QuickArgs {
        yaw: args.yaw,
        yaw_sd: args.yaw_sd,
        units: args.units,
        site: args.site.clone(),
        accel: args.accel.clone(),
    };
    let quick = magfit_analysis::quick::quick(&super::input(&args.input), &options)?;
    match &args.output {
        Some(path) => {
            super::write_file(path, &quick.json())?;
            Ok(quick.text)
        }
        None => Ok(match args.format {
            Format::Text => quick.text,
            _ => quick.json(),
        }),
    }
}
