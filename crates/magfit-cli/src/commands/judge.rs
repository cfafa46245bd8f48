use crate::args::{Format, JudgeArgs};
use crate::error::CliError;
use crate::output::{JudgeReport, JudgementJson};
use magfit::fit::robust::{fit_robust, RobustOptions};
use magfit::judge::{judge_fit, judge_robust, Verdict};
use magfit::FitOptions;

/// Returns the output and whether the overall verdict is accept.
pub fn run(args: &JudgeArgs) -> Result<(String, bool), CliError> {
    let options = super::judge_options(&args.judge, args.field)?;
    super::inclination(&args.field_flags)?;
    if args.window == Some(0) {
        return Err(CliError::input("--window", None, "must be at least 1".into()));
    }
    let samples = super::read_input(&args.input)?;
    let fit_options = FitOptions { field: args.field, ..FitOptions::default() };
    let (overall, inliers) = if args.judge.keep_outliers {
        (judge_fit(&samples.points, magfit::fit(&samples.points, &fit_options), &options), None)
    } else {
        let robust = fit_robust(&samples.points, &fit_options, &RobustOptions::default());
        let inliers = robust.as_ref().ok().map(|r| r.inliers.clone());
        (judge_robust(&samples.points, robust, &options), inliers)
    };
    let reference = overall.fit.as_ref().ok().map(|f| f.calibration);
    let windows = match args.window {
        Some(n) => super::judge_windows_parallel(
            &samples.points,
            inliers.as_deref(),
            n,
            reference.as_ref(),
            &options,
        ),
        None => Vec::new(),
    };
    let mut overall_json = JudgementJson::new(&overall);
    overall_json.outliers = super::with_times(&samples, &args.input.file, overall_json.outliers.take());
    let report = JudgeReport {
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
    };
    Ok((text, overall.verdict == Verdict::Accept))
}
