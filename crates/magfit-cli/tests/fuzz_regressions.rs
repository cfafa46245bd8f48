//! Every input a fuzz target (fuzz/, `cargo +nightly fuzz run TARGET`) ever crashed on,
//! and the real inputs its corpus starts from, kept in tests/fuzz_regressions/TARGET/ and
//! fed to the same code: each must give a value or an error, never a panic, and the
//! values must keep the properties the targets assert. A folder without inputs fails.

use magfit::nalgebra::Vector3;
use std::path::PathBuf;

fn inputs(target: &str) -> Vec<(String, Vec<u8>)> {
    let dir: PathBuf =
        [env!("CARGO_MANIFEST_DIR"), "..", "..", "tests", "fuzz_regressions", target].iter().collect();
    let mut out: Vec<(String, Vec<u8>)> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .map(|path| (path.display().to_string(), std::fs::read(&path).unwrap()))
        .collect();
    out.sort();
    assert!(out.len() >= 3, "{}: {} inputs, not a corpus", dir.display(), out.len());
    out
}

/// As the fit and judge targets read their bytes: three f64 per sample, the non-finite
/// and the absurd dropped.
fn samples(data: &[u8]) -> Vec<Vector3<f64>> {
    data.chunks_exact(24)
        .map(|c| Vector3::from_fn(|i, _| f64::from_le_bytes(c[8 * i..8 * i + 8].try_into().unwrap())))
        .filter(|v| v.iter().all(|x| x.is_finite() && x.abs() <= 1e15))
        .collect()
}

#[test]
fn csv_reader_inputs_give_samples_or_a_located_error() {
    let mut read = 0;
    for (name, data) in inputs("csv_reader") {
        match magfit_io::input::parse(&data[..], "fuzz.csv".into(), None) {
            Ok(s) => {
                assert!(!s.points.is_empty(), "{name}");
                assert!(s.points.iter().all(|p| p.iter().all(|v| v.is_finite())), "{name}");
                read += 1;
            }
            Err(e) => assert!(e.to_string().starts_with("fuzz.csv"), "{name}: {e}"),
        }
    }
    // The real CSV files among them are read, and MotionCal's lines (what `magfit live
    // --record` writes), label–value lines and a JSON line.
    assert!(read >= 5, "{read} inputs read");
}

#[test]
fn fit_inputs_give_a_usable_calibration_or_an_error() {
    let mut fitted = 0;
    for (name, data) in inputs("fit") {
        let Some((&flags, rest)) = data.split_first() else { continue };
        let points = samples(rest);
        let model = magfit::Model::ALL[usize::from(flags & 3)];
        let options = magfit::FitOptions {
            model,
            refine: flags & 4 == 0,
            field: (flags & 8 != 0).then_some(50.0),
            noise_correction: flags & 16 == 0,
        };
        if let Ok(f) = magfit::fit(&points, &options) {
            assert!(f.calibration.field > 0.0 && f.residual_rms.is_finite(), "{name}");
            fitted += 1;
        }
        let robust = magfit::fit::robust::fit_robust(&points, &options, &Default::default());
        if let Ok(r) = &robust {
            assert_eq!(r.inliers.len(), points.len(), "{name}");
        }
    }
    assert!(fitted >= 2, "{fitted} inputs fitted");
}

#[test]
fn judge_inputs_give_a_judgement_with_its_ranges() {
    let mut judged = 0;
    for (name, data) in inputs("judge") {
        let points = samples(&data);
        if points.is_empty() {
            continue;
        }
        let windows = magfit::Options { robust: false, window: Some(16), ..magfit::Options::default() };
        let whole = magfit::calibrate(points.clone(), &windows);
        assert!((0.0..=1.0).contains(&whole.judgement.coverage), "{name}");
        assert_eq!(whole.windows.len(), magfit::pipeline::window_ranges(points.len(), 16).len(), "{name}");
        let robust = magfit::calibrate(points, &magfit::Options::default());
        // A cap, a plane, one point, five samples: never good enough.
        if ["cap", "plane", "one_point", "five_samples"].iter().any(|k| name.contains(k)) {
            assert_eq!(robust.judgement.verdict, magfit::judge::Verdict::Reject, "{name}");
        }
        judged += 1;
    }
    assert!(judged >= 3);
}

#[test]
fn calibration_json_inputs_are_refused_or_usable() {
    let mut usable = 0;
    for (name, data) in inputs("calibration_json") {
        if let Ok(c) = serde_json::from_slice::<magfit::Calibration>(&data) {
            assert!(c.field > 0.0 && c.field.is_finite(), "{name}");
            assert!(c.apply(&Vector3::new(1.0, -2.0, 3.0)).iter().all(|v| v.is_finite()), "{name}");
            usable += 1;
        }
    }
    // The real and the minimal calibrations; the others are refused.
    assert_eq!(usable, 2);
}

#[test]
fn recording_inputs_give_an_answer_or_one_error_from_bytes() {
    use magfit_analysis::{Input, Options};
    let mut answered = 0;
    for (name, data) in inputs("recording") {
        let input = Input::new(magfit_io::Source::bytes(&name, data), Default::default());
        if let Ok(r) = magfit_analysis::recording::read(&input) {
            assert!(!r.magnetometers.is_empty(), "{name}");
        }
        match magfit_analysis::fit(&input, &Options::default()) {
            Ok(answer) => {
                assert!(answer.json().is_ok_and(|j| j.contains("\"source\"")), "{name}");
                answered += 1;
            }
            // One line, naming the bytes' name.
            Err(e) => {
                assert!(e.to_string().starts_with(&name) && !e.to_string().contains('\n'), "{name}: {e}")
            }
        }
    }
    assert!(answered >= 1, "no input of the corpus was answered");
}
