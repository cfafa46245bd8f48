//! Every input a fuzz target (fuzz/, `cargo +nightly fuzz run TARGET`) ever crashed on,
//! kept in tests/fuzz_regressions/TARGET/ and fed to the same code: each must now give a
//! value or an error, never a panic.

use magfit::nalgebra::Vector3;
use std::path::PathBuf;

fn inputs(target: &str) -> Vec<(String, Vec<u8>)> {
    let dir: PathBuf =
        [env!("CARGO_MANIFEST_DIR"), "..", "..", "tests", "fuzz_regressions", target].iter().collect();
    let mut out: Vec<(String, Vec<u8>)> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .filter(|p| p.file_name().is_some_and(|n| n != ".keep"))
        .map(|path| (path.display().to_string(), std::fs::read(&path).unwrap()))
        .collect();
    out.sort();
    out
}

/// As the fit and judge targets read their bytes.
fn samples(data: &[u8]) -> Vec<Vector3<f64>> {
    data.chunks_exact(24)
        .map(|c| Vector3::from_fn(|i, _| f64::from_le_bytes(c[8 * i..8 * i + 8].try_into().unwrap())))
        .filter(|v| v.iter().all(|x| x.is_finite() && x.abs() <= 1e15))
        .collect()
}

#[test]
fn csv_reader_crashes_are_errors_or_samples_now() {
    let cases = inputs("csv_reader");
    assert!(!cases.is_empty());
    for (name, data) in cases {
        if let Ok(s) = magfit_cli::input::parse(&data[..], "fuzz.csv".into(), None) {
            assert!(!s.points.is_empty(), "{name}");
        }
    }
}

#[test]
fn fit_and_judge_crashes_are_errors_or_results_now() {
    for target in ["fit", "judge"] {
        for (name, data) in inputs(target) {
            let points = samples(data.get(1..).unwrap_or_default());
            let robust = magfit::fit::robust::fit_robust(&points, &Default::default(), &Default::default());
            if let Ok(r) = &robust {
                assert_eq!(r.inliers.len(), points.len(), "{name}");
            }
            if !points.is_empty() {
                let _ = magfit::judge::judge_robust(&points, robust, &Default::default());
            }
        }
    }
}

#[test]
fn calibration_json_crashes_are_refused_or_usable_now() {
    for (name, data) in inputs("calibration_json") {
        if let Ok(c) = serde_json::from_slice::<magfit::Calibration>(&data) {
            assert!(c.field > 0.0, "{name}");
        }
    }
}
