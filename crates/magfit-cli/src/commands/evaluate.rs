use crate::args::{EvaluateArgs, Format, ResidualsArg};
use crate::error::CliError;
use magfit::judge::JudgeOptions;
use magfit::{fit, vector_error, Distortion, FitOptions};
use magfit_lab::evaluate::{
    calibration_table, evaluate, oracle, real_windows, score, simulated_windows_with, Residuals, Window,
};
use rayon::prelude::*;
use serde::Serialize;
use std::fmt::Write;
use std::path::{Path, PathBuf};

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
struct VerdictJson {
    bad_rejected: f64,
    good_accepted: f64,
    balanced_accuracy: f64,
    accepted_over_twice_the_limit: usize,
    worst_accepted: Vec<WindowJson>,
}

#[derive(Serialize)]
struct WindowJson {
    recording: Option<String>,
    coverage: String,
    samples: usize,
    actual: f64,
    predicted: f64,
}

/// A real recording the evaluation looked at.
#[derive(Serialize, Clone)]
struct RecordingJson {
    path: String,
    samples: usize,
    /// Whether its windows were used; if not, why.
    used: bool,
    note: String,
    coverage: f64,
    windows: usize,
    /// ε of the fit of each half of the recording (in time) against the whole one's.
    halves: Option<[f64; 2]>,
}

#[derive(Serialize)]
struct EvaluationJson {
    /// `simulated` or `real`.
    source: &'static str,
    residuals: Option<&'static str>,
    recordings: Vec<RecordingJson>,
    windows: usize,
    seed: u64,
    max_error: f64,
    refused: usize,
    bad: usize,
    judges: Vec<JudgeJson>,
    verdict: VerdictJson,
    /// How well the information-based prediction is calibrated.
    calibration: Vec<CalibrationJson>,
    /// Per fault kind: ε of the plain fit, Magneto's rule and the robust fit, and what
    /// the robust fit found (empty with --robustness 0).
    robustness: Vec<magfit_lab::robustness::RobustnessRow>,
}

/// Windows to evaluate, and what they came from.
struct Set {
    windows: Vec<Window>,
    /// Per window, the recording it was carved from (real windows).
    recording: Vec<Option<usize>>,
    /// Per window, the ceiling's score of it when known in advance (real windows: mean ε
    /// of the window's fit against the fits of the two halves of its recording).
    ceiling: Vec<Option<f64>>,
    recordings: Vec<RecordingJson>,
}

/// Least coverage of a recording whose fit serves as the truth of its windows.
const TRUTH_COVERAGE: f64 = 0.7;

/// The data file of each recording in `dir`: one per subdirectory (its first file that is
/// not a licence, provenance or read-me), or the files in `dir` itself.
pub(crate) fn recordings_in(dir: &Path) -> Result<Vec<PathBuf>, CliError> {
    let unreadable = |e: std::io::Error| CliError::input(&dir.display().to_string(), None, e.to_string());
    let mut entries: Vec<PathBuf> =
        std::fs::read_dir(dir).map_err(unreadable)?.filter_map(|e| e.ok().map(|e| e.path())).collect();
    entries.sort();
    let data = |p: &Path| {
        let name = p.file_name().map(|n| n.to_string_lossy().to_uppercase()).unwrap_or_default();
        p.is_file() && !["LICENSE", "PROVENANCE", "README"].iter().any(|s| name.starts_with(s))
    };
    let mut files = Vec::new();
    for e in entries {
        if e.is_dir() {
            let mut inner: Vec<PathBuf> = std::fs::read_dir(&e)
                .map_err(unreadable)?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| data(p))
                .collect();
            inner.sort();
            files.extend(inner.into_iter().next());
        } else if data(&e) {
            files.push(e);
        }
    }
    if files.is_empty() {
        return Err(CliError::input(&dir.display().to_string(), None, "holds no recordings".into()));
    }
    Ok(files)
}

fn real_set(dir: &Path, args: &EvaluateArgs, options: &JudgeOptions) -> Result<Set, CliError> {
    let mut set =
        Set { windows: Vec::new(), recording: Vec::new(), ceiling: Vec::new(), recordings: Vec::new() };
    for (k, path) in recordings_in(dir)?.iter().enumerate() {
        let name = path.display().to_string();
        let samples = crate::input::read(&name, None)?;
        let options = magfit::Options { judge: *options, inlier_flags: true, ..magfit::Options::default() };
        let calibrated = magfit::calibrate(samples.points.clone(), &options);
        let mut note = RecordingJson {
            path: name.clone(),
            samples: samples.points.len(),
            used: false,
            note: String::new(),
            coverage: 0.0,
            windows: 0,
            halves: None,
        };
        let (Ok(whole), Some(flags)) = (calibrated.fit(), &calibrated.inliers) else {
            note.note = "no calibration can be fitted".into();
            set.recordings.push(note);
            continue;
        };
        let inliers: Vec<_> = samples.points.iter().zip(flags).filter(|(_, &k)| k).map(|(h, _)| *h).collect();
        let truth = whole.calibration;
        let j = &calibrated.judgement;
        note.coverage = j.coverage;
        if j.verdict != magfit::judge::Verdict::Accept {
            note.note = "its own verdict is reject".into();
        } else if j.coverage < TRUTH_COVERAGE {
            note.note =
                format!("coverage {:.0} % is below {:.0} %", j.coverage * 100.0, TRUTH_COVERAGE * 100.0);
        } else {
            let half = inliers.len() / 2;
            let halves: Option<Vec<magfit::Calibration>> = [&inliers[..half], &inliers[half..]]
                .iter()
                .map(|part| fit(part, &FitOptions::default()).ok().map(|f| f.calibration))
                .collect();
            let whole = Distortion::undone_by(&truth);
            let seed = args.seed ^ (k as u64 + 1).wrapping_mul(0x9e37_79b9);
            let windows = real_windows(&inliers, &truth, args.per_recording, seed);
            note.used = true;
            note.windows = windows.len();
            note.halves = halves.as_ref().map(|h| [0, 1].map(|i| vector_error(&h[i], &whole)));
            let halves: Option<Vec<Distortion>> =
                halves.map(|h| h.iter().map(Distortion::undone_by).collect());
            let index = set.recordings.len();
            for w in windows {
                let ceiling = halves.as_ref().and_then(|h| {
                    let f = fit(&w.samples, &FitOptions::default()).ok()?;
                    Some(h.iter().map(|t| vector_error(&f.calibration, t)).sum::<f64>() / h.len() as f64)
                });
                set.windows.push(w);
                set.recording.push(Some(index));
                set.ceiling.push(ceiling);
            }
        }
        set.recordings.push(note);
    }
    if set.windows.is_empty() {
        return Err(CliError::input(
            &dir.display().to_string(),
            None,
            format!("no recording is accepted with coverage of at least {:.0} %", TRUTH_COVERAGE * 100.0),
        ));
    }
    Ok(set)
}

pub fn run(args: &EvaluateArgs) -> Result<String, CliError> {
    if args.stream {
        return super::stopping::run(args);
    }
    if let Some(dir) = &args.reference {
        return super::reference::run(args, dir);
    }
    if args.windows < 10 {
        return Err(CliError::input("--windows", None, "must be at least 10".into()));
    }
    let options = JudgeOptions { max_error: args.max_error, ..JudgeOptions::default() };
    let residuals = match args.residuals {
        ResidualsArg::White => Residuals::White,
        ResidualsArg::Realistic => Residuals::Realistic,
        ResidualsArg::Mixed => Residuals::Mixed,
    };
    let set = match &args.real {
        Some(dir) => real_set(dir, args, &options)?,
        None => {
            let windows = simulated_windows_with(args.windows, args.seed, residuals);
            let n = windows.len();
            Set { windows, recording: vec![None; n], ceiling: vec![None; n], recordings: Vec::new() }
        }
    };
    let real = args.real.is_some();
    let windows = &set.windows;
    let bar = crate::terminal::progress(windows.len() as u64, "windows");
    let scored: Vec<_> = windows
        .par_iter()
        .enumerate()
        .map(|(i, w)| {
            bar.inc(1);
            let mut s = score(w, &options);
            if real {
                s.oracle = set.ceiling[i];
            } else if args.oracle > 0 && s.actual.is_some() {
                s.oracle = Some(oracle(w, args.oracle, args.max_error, args.seed ^ (i as u64 + 1)));
            }
            s
        })
        .collect();
    bar.finish_and_clear();
    let e = evaluate(&scored, args.max_error);
    let table = calibration_table(windows, &scored);
    let kinds = magfit_lab::robustness::fault_kinds();
    let robustness: Vec<_> = if args.robustness == 0 || real {
        Vec::new()
    } else {
        kinds
            .par_iter()
            .map(|(name, faults)| magfit_lab::robustness::row(name, faults, args.robustness, args.seed))
            .collect()
    };
    let ceiling_name = if real { "half-log truths (ceiling)" } else { "oracle (ceiling)" };
    let describe = |i: usize| WindowJson {
        recording: set.recording[i].map(|r| set.recordings[r].path.clone()),
        coverage: windows[i].coverage.clone(),
        samples: windows[i].samples.len(),
        actual: scored[i].actual.unwrap_or(f64::NAN),
        predicted: scored[i].predicted,
    };
    let json = EvaluationJson {
        source: if real { "real" } else { "simulated" },
        residuals: (!real).then_some(match residuals {
            Residuals::White => "white",
            Residuals::Realistic => "realistic",
            Residuals::Mixed => "mixed",
        }),
        recordings: set.recordings.clone(),
        windows: e.windows,
        seed: args.seed,
        max_error: args.max_error,
        refused: e.refused,
        bad: e.bad,
        judges: e
            .judges
            .iter()
            .map(|j| JudgeJson {
                judge: if j.name.starts_with("oracle") { ceiling_name } else { j.name },
                roc_auc: j.auc,
                spearman: j.spearman,
            })
            .collect(),
        verdict: VerdictJson {
            bad_rejected: e.verdict.bad_rejected,
            good_accepted: e.verdict.good_accepted,
            balanced_accuracy: e.verdict.balanced_accuracy,
            accepted_over_twice_the_limit: e.verdict.accepted_over_twice,
            worst_accepted: e.verdict.worst_accepted.iter().map(|&i| describe(i)).collect(),
        },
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
        Format::JsonLines => serde_json::to_string(&json).expect("plain data serialises") + "\n",
        Format::Text => {
            let mut s = String::new();
            if real {
                for r in &json.recordings {
                    let _ = match (r.used, r.halves) {
                        (true, Some([a, b])) => writeln!(
                            s,
                            "recording {}: {} samples, coverage {:.0} %, {} windows (its halves' fits differ from the whole's by {} and {})",
                            r.path, r.samples, r.coverage * 100.0, r.windows, crate::output::pct(a), crate::output::pct(b)
                        ),
                        (true, None) => writeln!(s, "recording {}: {} samples, {} windows", r.path, r.samples, r.windows),
                        (false, _) => writeln!(s, "recording {}: not used, {}", r.path, r.note),
                    };
                }
                let _ = writeln!(
                    s,
                    "{} real windows (seed {}): {} refused by the fit, {} of the rest bad (ε > {} against the whole recording's fit)",
                    e.windows, args.seed, e.refused, e.bad, args.max_error
                );
            } else {
                let _ = writeln!(
                    s,
                    "{} simulated windows (seed {}, {} residuals): {} refused by the fit, {} of the rest bad (ε > {})",
                    e.windows, args.seed, json.residuals.unwrap_or("white"), e.refused, e.bad, args.max_error
                );
            }
            let _ = writeln!(s, "{:<26} {:>8} {:>9}", "judge", "ROC AUC", "Spearman");
            for j in &json.judges {
                let _ = writeln!(s, "{:<26} {:>8.4} {:>9.4}", j.judge, j.roc_auc, j.spearman);
            }
            let v = &json.verdict;
            let _ = writeln!(
                s,
                "\nverdict: rejects {:.1} % of bad windows, accepts {:.1} % of good ones (balanced accuracy {:.3}); {} accepted above {}",
                v.bad_rejected * 100.0,
                v.good_accepted * 100.0,
                v.balanced_accuracy,
                v.accepted_over_twice_the_limit,
                crate::output::pct(2.0 * args.max_error)
            );
            for w in &v.worst_accepted {
                let _ = writeln!(
                    s,
                    "  accepted: ε {} predicted {}  {} samples, {}{}",
                    crate::output::pct(w.actual),
                    crate::output::pct(w.predicted),
                    w.samples,
                    w.coverage,
                    w.recording.as_ref().map_or(String::new(), |r| format!(", {r}"))
                );
            }
            let _ = writeln!(s, "\ninformation-based prediction: median actual / predicted ε (windows)");
            let bands = ["< 0.5 %", "0.5-1 %", "1-3 %", ">= 3 %"];
            let _ = writeln!(s, "{:<8} {}", "class", bands.map(|b| format!("{b:>14}")).join(""));
            for class in ["full", "walk", "stretch", "cap", "band", "circles", "plane"]
                .into_iter()
                .filter(|c| table.iter().any(|r| r.class == *c))
            {
                let cells: Vec<String> = magfit_lab::evaluate::PREDICTED_BANDS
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
                    magfit_lab::robustness::MAGNETO_SIGMAS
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
