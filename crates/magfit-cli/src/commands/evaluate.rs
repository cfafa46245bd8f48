use crate::args::{EvaluateArgs, Format};
use crate::error::CliError;
use magfit::judge::evaluate::{calibration_table, evaluate, oracle, score, simulated_windows};
use magfit::judge::JudgeOptions;
use rayon::prelude::*;
use serde::Serialize;
use std::fmt::Write;

#[derive(Serialize)]
struct JudgeJson {
    judge: &'static str,
    roc_auc: f64,
    spearman: f64,
}

#[derive(Serialize)]
struct CalibrationJson {
    class: String,
    predicted_from: f64,
    predicted_to: Option<f64>,
    windows: usize,
    median_actual_over_predicted: f64,
}

#[derive(Serialize)]
struct EvaluationJson {
    windows: usize,
    seed: u64,
    max_error: f64,
    refused: usize,
    bad: usize,
    judges: Vec<JudgeJson>,
    /// How well the information-based prediction is calibrated.
    calibration: Vec<CalibrationJson>,
    /// Per fault kind: ε of the plain fit, Magneto's rule and the robust fit, and what
    /// the robust fit found (empty with --robustness 0).
    robustness: Vec<magfit::judge::robustness::RobustnessRow>,
}

pub fn run(args: &EvaluateArgs) -> Result<String, CliError> {
    if args.windows < 10 {
        return Err(CliError::input("--windows", None, "must be at least 10".into()));
    }
    if !(args.max_error.is_finite() && args.max_error > 0.0) {
        return Err(CliError::input("--max-error", None, "must be a positive number".into()));
    }
    let options = JudgeOptions { max_error: args.max_error, ..JudgeOptions::default() };
    let windows = simulated_windows(args.windows, args.seed);
    let bar = crate::terminal::progress(windows.len() as u64, "windows");
    let scored: Vec<_> = windows
        .par_iter()
        .enumerate()
        .map(|(i, w)| {
            bar.inc(1);
            let mut s = score(w, &options);
            if args.oracle > 0 && s.actual.is_some() {
                s.oracle = Some(oracle(w, args.oracle, args.max_error, args.seed ^ (i as u64 + 1)));
            }
            s
        })
        .collect();
    bar.finish_and_clear();
    let e = evaluate(&scored, args.max_error);
    let table = calibration_table(&windows, &scored);
    let kinds = magfit::judge::robustness::fault_kinds();
    let robustness: Vec<_> = if args.robustness == 0 {
        Vec::new()
    } else {
        kinds
            .par_iter()
            .map(|(name, faults)| magfit::judge::robustness::row(name, faults, args.robustness, args.seed))
            .collect()
    };
    let json = EvaluationJson {
        windows: e.windows,
        seed: args.seed,
        max_error: args.max_error,
        refused: e.refused,
        bad: e.bad,
        judges: e
            .judges
            .iter()
            .map(|j| JudgeJson { judge: j.name, roc_auc: j.auc, spearman: j.spearman })
            .collect(),
        calibration: table
            .iter()
            .map(|r| CalibrationJson {
                class: r.class.clone(),
                predicted_from: r.predicted.0,
                predicted_to: r.predicted.1.is_finite().then_some(r.predicted.1),
                windows: r.windows,
                median_actual_over_predicted: r.median_ratio,
            })
            .collect(),
        robustness,
    };
    Ok(match args.format {
        Format::Json => serde_json::to_string_pretty(&json).expect("plain data serialises") + "\n",
        Format::Text => {
            let mut s = String::new();
            let _ = writeln!(
                s,
                "{} simulated windows (seed {}): {} refused by the fit, {} of the rest bad (ε > {})",
                e.windows, args.seed, e.refused, e.bad, args.max_error
            );
            let _ = writeln!(s, "{:<20} {:>8} {:>9}", "judge", "ROC AUC", "Spearman");
            for j in &json.judges {
                let _ = writeln!(s, "{:<20} {:>8.4} {:>9.4}", j.judge, j.roc_auc, j.spearman);
            }
            let _ = writeln!(s, "\ninformation-based prediction: median actual / predicted ε (windows)");
            let bands = ["< 0.5 %", "0.5-1 %", "1-3 %", ">= 3 %"];
            let _ = writeln!(s, "{:<8} {}", "class", bands.map(|b| format!("{b:>14}")).join(""));
            for class in ["full", "walk", "cap", "band", "circles", "plane"] {
                let cells: Vec<String> = magfit::judge::evaluate::PREDICTED_BANDS
                    .iter()
                    .map(|band| {
                        table
                            .iter()
                            .find(|r| r.class == class && r.predicted == *band)
                            .map_or(format!("{:>14}", "-"), |r| {
                                format!("{:>14}", format!("{:.2} ({})", r.median_ratio, r.windows))
                            })
                    })
                    .collect();
                let _ = writeln!(s, "{class:<8} {}", cells.join(""));
            }
            if !json.robustness.is_empty() {
                let _ = writeln!(
                    s,
                    "\nrobustness: mean ε over {} simulated walks of 3000 samples per fault (Magneto's rule at {} σ)",
                    args.robustness,
                    magfit::judge::robustness::MAGNETO_SIGMAS
                );
                let _ = writeln!(
                    s,
                    "{:<27} {:>8} {:>8} {:>8} {:>8} {:>10} {:>7}",
                    "fault", "clean", "plain", "magneto", "robust", "precision", "recall"
                );
                for r in &json.robustness {
                    let _ = writeln!(
                        s,
                        "{:<27} {:>8} {:>8} {:>8} {:>8} {:>10.3} {:>7.3}",
                        r.fault,
                        crate::output::pct(r.clean),
                        crate::output::pct(r.plain),
                        crate::output::pct(r.magneto),
                        crate::output::pct(r.robust),
                        r.precision,
                        r.recall
                    );
                }
            }
            s
        }
    })
}
