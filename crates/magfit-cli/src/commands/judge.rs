use crate::args::{Format, JudgeArgs};
use crate::error::CliError;

/// `magfit judge FILE [MORE…]`: the output and the exit code — 0 when every verdict is
/// accept, 1 when one is reject, 2 when a file of many could not be judged.
pub fn run(args: &JudgeArgs) -> Result<(String, u8), CliError> {
    use crate::error::{EXIT_OK, EXIT_REJECT};
    let code = |accept: bool| if accept { EXIT_OK } else { EXIT_REJECT };
    let options = options(args);
    if args.more.is_empty() {
        let judged = magfit_analysis::judge(&super::input(&args.input), &options)?;
        return Ok((judged.render(args.format)?, code(judged.accepted())));
    }
    let rejected = std::sync::atomic::AtomicBool::new(false);
    let (text, status) =
        super::many_files(&args.input, &args.more, args.format == Format::JsonLines, |input| {
            let judged = magfit_analysis::judge_one(&super::input(input), &options)?;
            if !judged.accepted() {
                rejected.store(true, std::sync::atomic::Ordering::Relaxed);
            }
            judged.render(args.format)
        });
    let status = if status == EXIT_OK && rejected.into_inner() { EXIT_REJECT } else { status };
    Ok((text, status))
}

/// The analysis's options, from the flags.
fn options(args: &JudgeArgs) -> magfit_analysis::Options {
    magfit_analysis::Options {
        input: args.input.flags.clone(),
        known: args.known,
        field_flags: args.field_flags.clone(),
        judge: args.judge,
        gyro: args.gyro.clone(),
        accel: args.accel.clone(),
        max_heading_error: args.max_heading_error,
        vehicle: args.vehicle,
        attitude: args.attitude.attitude,
        no_attitude: args.attitude.no_attitude,
        attitude_model: args.attitude.attitude_model,
        heading_column: args.heading_column.clone(),
        heading_true: args.heading_true,
        mount: args.mount.clone(),
        sensor: args.sensor,
        window: args.window.window,
        no_noise_correction: args.no_noise_correction,
        ..Default::default()
    }
}
