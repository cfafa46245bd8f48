use crate::args::{Format, JudgeArgs};
use crate::error::CliError;
use crate::output::{JudgeReport, JudgementJson};
use magfit::fit::robust::{fit_robust, RobustOptions};
use magfit::judge::{judge_fit, judge_robust, Verdict};
use magfit::FitOptions;

/// What `magfit judge` computes of samples, and the Python binding with it: the
/// judgement of the whole (on a robust fit unless `keep_outliers`) and, with `window`,
/// of consecutive windows of that many samples on every core, each judged on the samples
/// the whole's fit kept, against its calibration.
pub fn judge_samples(
    points: &[magfit::nalgebra::Vector3<f64>],
    window: Option<usize>,
    options: &magfit::judge::JudgeOptions,
    keep_outliers: bool,
) -> (magfit::judge::Judgement, Vec<magfit::judge::Judgement>) {
    let fit_options = FitOptions { field: options.field, ..FitOptions::default() };
    let (overall, inliers) = if keep_outliers {
        (judge_fit(points, magfit::fit(points, &fit_options), options), None)
    } else {
        let robust = fit_robust(points, &fit_options, &RobustOptions::default());
        let inliers = robust.as_ref().ok().map(|r| r.inliers.clone());
        (judge_robust(points, robust, options), inliers)
    };
    let reference = overall.fit.as_ref().ok().map(|f| f.calibration);
    let windows = match window {
        Some(n) => super::judge_windows_parallel(points, inliers.as_deref(), n, reference.as_ref(), options),
        None => Vec::new(),
    };
    (overall, windows)
}

/// `magfit judge FILE [MORE…]`: the output and the exit code — 0 when every verdict is
/// accept, 1 when one is reject, 2 when a file of many could not be judged.
pub fn run(args: &JudgeArgs) -> Result<(String, u8), CliError> {
    use crate::error::{EXIT_OK, EXIT_REJECT};
    let code = |accept: bool| if accept { EXIT_OK } else { EXIT_REJECT };
    if args.more.is_empty() {
        return run_one(args, &args.input).map(|(text, accept)| (text, code(accept)));
    }
    super::judge_options(&args.judge, args.field)?;
    let rejected = std::sync::atomic::AtomicBool::new(false);
    let (text, status) =
        super::many_files(&args.input, &args.more, args.format == Format::JsonLines, |input| {
            run_one(args, input).map(|(text, accept)| {
                if !accept {
                    rejected.store(true, std::sync::atomic::Ordering::Relaxed);
                }
                text
            })
        });
    let status = if status == EXIT_OK && rejected.into_inner() { EXIT_REJECT } else { status };
    Ok((text, status))
}

/// One file: the output and whether the overall verdict is accept.
fn run_one(args: &JudgeArgs, input: &crate::args::InputArgs) -> Result<(String, bool), CliError> {
    let options = super::judge_options(&args.judge, args.field)?;
    super::inclination(&args.field_flags)?;
    if args.window == Some(0) {
        return Err(CliError::input("--window", None, "must be at least 1".into()));
    }
    let samples = super::read_input(input)?;
    let (overall, windows) = judge_samples(&samples.points, args.window, &options, args.judge.keep_outliers);
    let reference = overall.fit.as_ref().ok().map(|f| f.calibration);
    let mut overall_json = JudgementJson::new(&overall);
    overall_json.outliers = super::with_times(&samples, &input.file, overall_json.outliers.take());
    let report = JudgeReport {
        source: samples.source.clone(),
        overall: overall_json,
        windows: windows.iter().map(JudgementJson::new).collect(),
        inclination: super::inclination(&args.field_flags)?,
    };
    let text = match args.format {
        Format::Text => {
            let mut text = report
                .text(&samples.source, &format!("{} ({})", samples.columns.join(", "), samples.column_note));
            if let Some(f) = reference {
                text += &super::field_line(f.field, args.field_flags.units);
            }
            text
        }
        Format::Json => serde_json::to_string_pretty(&report).expect("plain data serialises") + "\n",
        Format::JsonLines => serde_json::to_string(&report).expect("plain data serialises") + "\n",
    };
    Ok((text, overall.verdict == Verdict::Accept))
}
