//! `magfit evaluate` (simulated windows, or windows carved from real recordings with
//! `--real`) and `magfit tune-fuzzy`: the windows gathered, scored on every core, and the
//! document people and scripts read — its JSON and its text.
//!
//! Two steps, so that a caller can show progress: [`EvaluateOptions::windows`] gathers the
//! windows (reading the recordings), [`EvaluateOptions::report`] scores them and reports.

use crate::evaluate::{
    calibration_table, evaluate, oracle, real_windows, score, simulated_windows, simulated_windows_with,
    tune, CalibrationRow, Evaluation, Residuals, Window,
};
use magfit::judge::JudgeOptions;
use magfit::{fit, vector_error, Distortion, FitOptions};
use magfit_io::output::pct;
use magfit_io::Error;
use rayon::prelude::*;
use serde::Serialize;
use std::fmt::Write;
use std::path::{Path, PathBuf};

/// What `magfit evaluate` evaluates: the flags, under the same names.
#[derive(Debug, Clone, PartialEq)]
pub struct EvaluateOptions {
    /// Number of simulated windows.
    pub windows: usize,
    /// Random seed.
    pub seed: u64,
    /// The limit on ε that makes a window bad.
    pub max_error: f64,
    /// Replicas of the oracle's ceiling per window (0: none; simulated windows only).
    pub oracle: usize,
    /// Simulated walks per fault kind of the robustness table (0: none).
    pub robustness: usize,
    /// What the simulated windows' residuals hold.
    pub residuals: Residuals,
    /// A folder of real recordings to carve the windows from instead.
    pub real: Option<PathBuf>,
    /// Windows per real recording.
    pub per_recording: usize,
}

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
    robustness: Vec<crate::robustness::RobustnessRow>,
}

/// Windows to evaluate, and what they came from.
pub struct WindowSet {
    windows: Vec<Window>,
    /// Per window, the recording it was carved from (real windows).
    recording: Vec<Option<usize>>,
    /// Per window, the ceiling's score of it when known in advance (real windows: mean ε
    /// of the window's fit against the fits of the two halves of its recording).
    ceiling: Vec<Option<f64>>,
    recordings: Vec<RecordingJson>,
}

impl WindowSet {
    /// How many windows there are to score.
    pub fn len(&self) -> usize {
        self.windows.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.windows.is_empty()
    }
}

/// The evaluation's document.
pub struct EvaluateReport {
    json: EvaluationJson,
    table: Vec<CalibrationRow>,
    evaluation: Evaluation,
    /// Walks per fault kind of the robustness table.
    robustness: usize,
}

/// Least coverage of a recording whose fit serves as the truth of its windows.
const TRUTH_COVERAGE: f64 = 0.7;

/// The data file of each recording in `dir`: one per subdirectory (its first file that is
/// not a licence, provenance or read-me), or the files in `dir` itself.
pub fn recordings_in(dir: &Path) -> Result<Vec<PathBuf>, Error> {
    let unreadable = |e: std::io::Error| Error::input(&dir.display().to_string(), None, e.to_string());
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
        return Err(Error::input(&dir.display().to_string(), None, "holds no recordings".into()));
    }
    Ok(files)
}

/// The windows of the real recordings in `dir`: each accepted recording of enough
/// coverage is the truth of the windows carved from it.
fn real_set(dir: &Path, o: &EvaluateOptions, options: &JudgeOptions) -> Result<WindowSet, Error> {
    let mut set =
        WindowSet { windows: Vec::new(), recording: Vec::new(), ceiling: Vec::new(), recordings: Vec::new() };
    for (k, path) in recordings_in(dir)?.iter().enumerate() {
        let name = path.display().to_string();
        let samples = magfit_io::input::read(&name, None)?;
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
            let seed = o.seed ^ (k as u64 + 1).wrapping_mul(0x9e37_79b9);
            let windows = real_windows(&inliers, &truth, o.per_recording, seed);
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
        return Err(Error::input(
            &dir.display().to_string(),
            None,
            format!("no recording is accepted with coverage of at least {:.0} %", TRUTH_COVERAGE * 100.0),
        ));
    }
    Ok(set)
}

impl EvaluateOptions {
    fn judge(&self) -> JudgeOptions {
        JudgeOptions { max_error: self.max_error, ..JudgeOptions::default() }
    }

    /// The windows to score: simulated, or carved from the recordings of `real`.
    pub fn windows(&self) -> Result<WindowSet, Error> {
        if self.windows < 10 {
            return Err(Error::input("--windows", None, "must be at least 10".into()));
        }
        Ok(match &self.real {
            Some(dir) => real_set(dir, self, &self.judge())?,
            None => {
                let windows = simulated_windows_with(self.windows, self.seed, self.residuals);
                let n = windows.len();
                WindowSet {
                    windows,
                    recording: vec![None; n],
                    ceiling: vec![None; n],
                    recordings: Vec::new(),
                }
            }
        })
    }

    /// Score every window of `set` (calling `step` after each) and report how well each
    /// judge predicted the actual error, with the robustness table for simulated windows.
    pub fn report(&self, set: &WindowSet, step: &(dyn Fn() + Sync)) -> EvaluateReport {
        let options = self.judge();
        let real = self.real.is_some();
        let windows = &set.windows;
        let scored: Vec<_> = windows
            .par_iter()
            .enumerate()
            .map(|(i, w)| {
                step();
                let mut s = score(w, &options);
                if real {
                    s.oracle = set.ceiling[i];
                } else if self.oracle > 0 && s.actual.is_some() {
                    s.oracle = Some(oracle(w, self.oracle, self.max_error, self.seed ^ (i as u64 + 1)));
                }
                s
            })
            .collect();
        let e = evaluate(&scored, self.max_error);
        let table = calibration_table(windows, &scored);
        let kinds = crate::robustness::fault_kinds();
        let robustness: Vec<_> = if self.robustness == 0 || real {
            Vec::new()
        } else {
            kinds
                .par_iter()
                .map(|(name, faults)| crate::robustness::row(name, faults, self.robustness, self.seed))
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
            residuals: (!real).then_some(match self.residuals {
                Residuals::White => "white",
                Residuals::Realistic => "realistic",
                Residuals::Mixed => "mixed",
            }),
            recordings: set.recordings.clone(),
            windows: e.windows,
            seed: self.seed,
            max_error: self.max_error,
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
        EvaluateReport { json, table, evaluation: e, robustness: self.robustness }
    }
}

impl EvaluateReport {
    /// The document as pretty JSON, ending in a newline.
    pub fn json(&self) -> String {
        serde_json::to_string_pretty(&self.json).expect("plain data serialises") + "\n"
    }

    /// The document on one line of JSON, ending in a newline.
    pub fn json_line(&self) -> String {
        serde_json::to_string(&self.json).expect("plain data serialises") + "\n"
    }

    /// The tables for people: the recordings used, each judge's ROC AUC and Spearman
    /// correlation, the verdict's rates, the calibration of the prediction per coverage
    /// class and band, and the robustness table.
    pub fn text(&self) -> String {
        let (json, e, table) = (&self.json, &self.evaluation, &self.table);
        let mut s = String::new();
        if json.source == "real" {
            for r in &json.recordings {
                let _ = match (r.used, r.halves) {
                    (true, Some([a, b])) => writeln!(
                        s,
                        "recording {}: {} samples, coverage {:.0} %, {} windows (its halves' fits differ from the whole's by {} and {})",
                        r.path, r.samples, r.coverage * 100.0, r.windows, pct(a), pct(b)
                    ),
                    (true, None) => writeln!(s, "recording {}: {} samples, {} windows", r.path, r.samples, r.windows),
                    (false, _) => writeln!(s, "recording {}: not used, {}", r.path, r.note),
                };
            }
            let _ = writeln!(
                s,
                "{} real windows (seed {}): {} refused by the fit, {} of the rest bad (ε > {} against the whole recording's fit)",
                e.windows, json.seed, e.refused, e.bad, json.max_error
            );
        } else {
            let _ = writeln!(
                s,
                "{} simulated windows (seed {}, {} residuals): {} refused by the fit, {} of the rest bad (ε > {})",
                e.windows,
                json.seed,
                json.residuals.unwrap_or("white"),
                e.refused,
                e.bad,
                json.max_error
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
            pct(2.0 * json.max_error)
        );
        for w in &v.worst_accepted {
            let _ = writeln!(
                s,
                "  accepted: ε {} predicted {}  {} samples, {}{}",
                pct(w.actual),
                pct(w.predicted),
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
            let cells: Vec<String> = crate::evaluate::PREDICTED_BANDS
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
                self.robustness,
                crate::robustness::MAGNETO_SIGMAS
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
                    pct(r.clean),
                    pct(r.plain),
                    pct(r.magneto),
                    pct(r.robust),
                    r.precision,
                    r.recall
                );
            }
        }
        s
    }
}

/// `magfit tune-fuzzy`'s windows: `count` simulated windows of `seed` (at least 100).
pub fn tune_windows(count: usize, seed: u64) -> Result<Vec<Window>, Error> {
    if count < 100 {
        return Err(Error::input("--windows", None, "must be at least 100".into()));
    }
    Ok(simulated_windows(count, seed))
}

/// `magfit tune-fuzzy`: the fuzzy system's breakpoints and outputs fitted to the `windows`
/// of `seed` ([`tune_windows`]; scored on every core, `step` called after each), as Rust
/// constants to paste into the judge.
pub fn tune_report(windows: &[Window], seed: u64, step: &(dyn Fn() + Sync)) -> String {
    let options = JudgeOptions::default();
    let scored: Vec<_> = windows
        .par_iter()
        .map(|w| {
            step();
            score(w, &options)
        })
        .collect();
    let t = tune(&scored);
    let mut s = String::new();
    let _ = writeln!(s, "// Tuned by `magfit tune-fuzzy --windows {} --seed {seed}`:", windows.len());
    let _ = writeln!(s, "// RMS of log10(fuzzy_error / actual ε) on these windows: {:.3}", t.rms_log_error);
    let bp: Vec<String> =
        t.breakpoints.iter().map(|b| format!("[{:.4}, {:.4}, {:.4}]", b[0], b[1], b[2])).collect();
    let _ = writeln!(s, "pub const BREAKPOINTS: [[f64; 3]; 3] = [{}];", bp.join(", "));
    let _ = writeln!(
        s,
        "pub const OUTPUTS: [f64; 3] = [{:.4}, {:.4}, {:.4}];",
        t.outputs[0], t.outputs[1], t.outputs[2]
    );
    s
}
