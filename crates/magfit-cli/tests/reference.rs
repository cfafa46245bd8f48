//! `magfit fit --orientation` and `magfit evaluate --reference` on a real recording with an
//! optical reference (tests/data/real/broad_02_orientation: 22 s of BROAD trial 02).

use serde_json::Value;
use std::path::PathBuf;
use std::process::Command;

fn trial() -> String {
    let p: PathBuf = [
        env!("CARGO_MANIFEST_DIR"),
        "..",
        "..",
        "tests",
        "data",
        "real",
        "broad_02_orientation",
        "trial.csv",
    ]
    .iter()
    .collect();
    p.to_str().unwrap().to_string()
}

fn magfit(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_magfit")).args(args).output().expect("magfit runs")
}

const ORIENTATION: [&str; 6] = [
    "--orientation",
    "quat_w,quat_x,quat_y,quat_z",
    "--position",
    "pos_x_m,pos_y_m,pos_z_m",
    "--rows-where",
    "movement",
];

#[test]
fn the_optical_reference_gives_a_calibration_at_the_sensors_noise() {
    let file = trial();
    let mut args = vec!["fit", file.as_str()];
    args.extend(ORIENTATION);
    args.extend(["--format", "json"]);
    let out = magfit(&args);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    // The magnetometer lags the optical reference by 12.5–15.1 ms in every BROAD trial.
    let lag = v["lag_s"].as_f64().unwrap() * 1e3;
    assert!(v["lag_found"].as_bool().unwrap() && (12.5..=15.1).contains(&lag), "lag {lag} ms");
    // Paired right, the residual is the sensor's noise: 0.7 µT per axis at rest, √3 × that.
    let residual = v["residual_rms_units"].as_f64().unwrap();
    assert!((1.0..1.4).contains(&residual), "residual {residual} µT");
    // Only fresh readings of the movement rows (6300 rows, about 29 % repeats).
    let samples = v["samples"].as_u64().unwrap();
    assert!((4000..=4700).contains(&samples), "{samples}");
    assert!((44.0..45.0).contains(&v["field"].as_f64().unwrap()));
    assert!(v["gradient"].is_array() && v["alignment_deg"].as_f64().unwrap() < 3.0);
    // Each half in time agrees with the whole within a few per cent (22 s of slow turning).
    let halves: Vec<f64> = v["halves"].as_array().unwrap().iter().map(|h| h.as_f64().unwrap()).collect();
    assert!(halves.iter().all(|&h| h > 0.0 && h < 0.05), "{halves:?}");
    // The blind fit of the same file (its rests included, 700 rows at one orientation)
    // is far off the truth, and says so: it does not accept.
    let blind = &v["blind"];
    assert!(blind["vector_error"].as_f64().unwrap() > 0.05, "{blind}");
    assert_eq!(blind["verdict"], "reject");
}

#[test]
fn a_wrong_lag_is_visible_in_the_residual() {
    let file = trial();
    let residual = |lag: Option<&str>| {
        let mut args = vec!["fit", file.as_str()];
        args.extend(ORIENTATION);
        args.extend(["--format", "json"]);
        if let Some(l) = lag {
            args.extend(["--lag", l]);
        }
        let v: Value = serde_json::from_slice(&magfit(&args).stdout).unwrap();
        assert_eq!(v["lag_found"].as_bool().unwrap(), lag.is_none());
        v["residual_rms_units"].as_f64().unwrap()
    };
    let (found, none) = (residual(None), residual(Some("0")));
    assert!(none > 1.15 * found, "{none} against {found}");
}

#[test]
fn orientation_columns_are_checked() {
    let file = trial();
    let out = magfit(&["fit", &file, "--orientation", "quat_w,quat_x,quat_y"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("expected 4 comma-separated columns"));
    let out = magfit(&["fit", &file, "--orientation", "qw,quat_x,quat_y,quat_z"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("no column named \"qw\""), "{err}");
}

#[test]
fn evaluate_against_the_reference_scores_every_part() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(trial(), dir.path().join("broad_02_cut.csv")).unwrap();
    let out = magfit(&[
        "evaluate",
        "--reference",
        dir.path().to_str().unwrap(),
        "--format",
        "json",
        "--sizes",
        "200",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    let t = &v["trials"][0];
    assert_eq!(t["name"], "broad_02_cut");
    // The whole file (with its rests) is scored worse than its movement phase.
    let whole = t["whole"]["actual"].as_f64().unwrap();
    let movement = t["movement"]["actual"].as_f64().unwrap();
    assert!(whole > movement, "{whole} {movement}");
    // 6300 movement rows at every 5th: six windows of 200.
    assert_eq!(t["windows"][0][1].as_array().unwrap().len(), 6);
    // Those a calibration could be fitted to are scored.
    let scored = v["windows"][0][1]["windows"].as_u64().unwrap();
    assert!((4..=6).contains(&scored), "{scored}");
}
