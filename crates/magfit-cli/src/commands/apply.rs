use crate::args::ApplyArgs;
use crate::error::CliError;

/// `magfit apply --calibration FILE RAW`: the calibrated rows, to `-o` or standard output.
pub fn run(args: &ApplyArgs) -> Result<String, CliError> {
    let options = magfit_analysis::apply::ApplyOptions {
        calibration: super::read_file(&args.calibration, " calibration")?,
        accel: args.accel.clone(),
        site: args.site.clone(),
        forward: args.forward.clone(),
        mount: args.mount.clone(),
    };
    let applied = magfit_analysis::apply::apply(&super::input(&args.input), &options)?;
    super::stream(args.output.as_deref(), |out| applied.write(out))?;
    Ok(String::new())
}
