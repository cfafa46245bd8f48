//! `magfit fit|judge --gyro` on a recording as a logger writes it (tests/data/reference/broad_21_gyro:
//! 24.5 s of BROAD trial 21, a rest on the table then fast turning), against the recording's
//! own optical truth.

use magfit::nalgebra::{Matrix3, Vector3};
use serde_json::Value;
use std::path::PathBuf;
use std::process::Command;

fn trial() -> String {
    let p: PathBuf =
        [env!("CARGO_MANIFEST_DIR"), "..", "..", "tests", "data", "reference", "broad_21_gyro", "trial.csv"]
            .iter()
            .collect();
    p.to_str().unwrap().to_string()
}

fn magfit(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_magfit")).args(args).output().expect("magfit runs")
}

const MAG: [&str; 2] = ["--columns", "mag_x_uT,mag_y_uT,mag_z_uT"];
const GYRO: [&str; 2] = ["--gyro", "gyr_x,gyr_y,gyr_z"];

fn json(args: &[&str]) -> Value {
    let out = magfit(args);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap()
}

fn calibration(v: &Value) -> magfit::Calibration {
    let f = |x: &Value| x.as_f64().unwrap();
    let o = &v["offset"];
    let m = &v["matrix"];
    magfit::Calibration::new(
        Vector3::new(f(&o[0]), f(&o[1]), f(&o[2])),
        Matrix3::from_fn(|r, c| f(&m[r][c])),
        f(&v["field"]),
    )
    .unwrap()
}

#[test]
fn the_gyroscope_calibrates_where_the_rest_on_the_table_pulls_the_blind_fit() {
    let file = trial();
    let truth = json(&[
        "fit",
        &file,
        MAG[0],
        MAG[1],
        "--orientation",
        "quat_w,quat_x,quat_y,quat_z",
        "--position",
        "pos_x_m,pos_y_m,pos_z_m",
        "--rows-where",
        "movement",
        "--format",
        "json",
    ]);
    let truth = magfit::Distortion::undone_by(&calibration(&truth));
    let blind = json(&["fit", &file, MAG[0], MAG[1], "--format", "json"]);
    let aided = json(&["fit", &file, MAG[0], MAG[1], GYRO[0], GYRO[1], "--format", "json"]);
    let blind_error = magfit::vector_error(&calibration(&blind), &truth);
    let aided_error = magfit::vector_error(&calibration(&aided), &truth);
    // Measured: blind 1.73 % (predicting 2.35 %, REJECT: the rest on the table read a field
    // 1.66 % weaker, so the prediction is widened); with the gyroscope 0.53 % (predicting
    // 0.43 %). Unthinned, the rest pulled the blind fit 1.88 % off, accepted predicting 0.63 %.
    assert!(blind_error > 0.008, "blind {blind_error}");
    assert_eq!(blind["verdict"], "reject");
    assert!(blind["reasons"].to_string().contains("weaker than where it was turned"), "{}", blind["reasons"]);
    assert!(blind["rests"]["margin"].as_f64().is_some(), "{}", blind["rests"]);
    assert!(aided_error < 0.008, "aided {aided_error}");
    assert_eq!(aided["verdict"], "accept");
    let predicted = aided["predicted_error"].as_f64().unwrap();
    assert!(predicted > 0.002 && predicted < 0.01, "{predicted}");
    let g = &aided["gyro"];
    // The blind fit's difference is reported, and the reason says what pulled it.
    assert!(g["blind_difference"].as_f64().unwrap() > 0.01, "{g}");
    let reasons = aided["reasons"].to_string();
    assert!(
        reasons.contains("calibrated with the gyroscope") && reasons.contains("turn the sensor in place")
    );
    // The magnetometer lags the gyroscope by a few milliseconds; the rest gives the bias.
    let lag = g["lag_s"].as_f64().unwrap() * 1e3;
    assert!((0.0..20.0).contains(&lag), "lag {lag} ms");
    assert!(g["gyro_bias"].is_array());
    assert!(g["alignment"].as_array().unwrap()[0].as_f64().unwrap().abs() > 0.999);
}

#[test]
fn judge_with_the_gyroscope_reports_it_in_json() {
    let file = trial();
    let v = json(&["judge", &file, MAG[0], MAG[1], GYRO[0], GYRO[1], "--format", "json"]);
    assert!(v["overall"]["gyro"]["segments"].as_u64().unwrap() >= 8, "{}", v["overall"]["gyro"]);
    // Without the gyroscope the cut is rejected (its rest read a weaker field): exit 1.
    let out = magfit(&["judge", &file, MAG[0], MAG[1], "--format", "json"]);
    assert_eq!(out.status.code(), Some(1), "{}", String::from_utf8_lossy(&out.stderr));
    let plain: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(plain["overall"].get("gyro").is_none());
    assert!(plain["overall"]["rests"]["margin"].as_f64().is_some(), "{}", plain["overall"]);
}

#[test]
fn bad_gyroscope_columns_are_one_line_errors() {
    let file = trial();
    let out = magfit(&["fit", &file, MAG[0], MAG[1], "--gyro", "gyr_x,gyr_y"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--gyro") && err.trim().lines().count() == 1, "{err}");
    let out = magfit(&["fit", &file, MAG[0], MAG[1], "--gyro", "gyr_x,gyr_y,no_such"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("no_such") && err.trim().lines().count() == 1, "{err}");
    // No time column: said so.
    let dir = std::env::temp_dir().join(format!("magfit-gyro-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let untimed = dir.join("untimed.csv");
    let text: String = std::iter::once("mx,my,mz,gx,gy,gz\n".to_string())
        .chain((0..200).map(|i| {
            let a = i as f64 * 0.1;
            format!("{},{},{},0.1,0.2,0.3\n", 40.0 * a.cos(), 40.0 * a.sin(), 10.0 * (0.3 * a).sin())
        }))
        .collect();
    std::fs::write(&untimed, text).unwrap();
    let out = magfit(&["fit", untimed.to_str().unwrap(), "--gyro", "gx,gy,gz"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("time column") && err.trim().lines().count() == 1, "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_file_with_gyroscope_columns_is_told_about_gyro() {
    let file = trial();
    let out = magfit(&["judge", &file, MAG[0], MAG[1]]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("`--gyro gyr_x,gyr_y,gyr_z`"), "{text}");
    let out = magfit(&["judge", &file, MAG[0], MAG[1], GYRO[0], GYRO[1]]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        !text.contains("look like a gyroscope") && text.contains("calibrated with the gyroscope"),
        "{text}"
    );
}

#[test]
fn the_report_takes_the_gyroscope_too() {
    let file = trial();
    let dir = std::env::temp_dir().join(format!("magfit-gyro-report-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let html = dir.join("r.html");
    let out = magfit(&["report", &file, MAG[0], MAG[1], GYRO[0], GYRO[1], "-o", html.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let page = std::fs::read_to_string(&html).unwrap();
    assert!(page.contains("calibrated with the gyroscope"));
    std::fs::remove_dir_all(&dir).ok();
}
