use crate::args::CleanArgs;
use crate::error::CliError;

/// `magfit clean FILE`: the inliers' rows as read (or every row with an `outlier`
/// column); what was found goes to standard error, one line per kind.
pub fn run(args: &CleanArgs) -> Result<String, CliError> {
    let cleaned = magfit_analysis::clean::clean(&super::input(&args.input), args.known.field, args.flag)?;
    for line in &cleaned.found {
        eprintln!("{line}");
    }
    super::stream(args.output.as_deref(), |out| cleaned.write(out))?;
    Ok(String::new())
}
