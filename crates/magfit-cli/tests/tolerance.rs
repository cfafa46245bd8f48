//! The tolerance a faster magfit is held to, against stored results (tests/tolerance/
//! baseline.json): on every bundled recording, the shared ones when they are here, a
//! gyroscope-aided fit and a simulated million samples with faults, the calibration within
//! 1e-6 of the field (offset, and each element of the matrix scaled by it), the verdict the
//! same and the predicted error within 1 % of its value. The golden outputs hold every byte;
//! this holds the numbers when a change of method moves bytes and is meant to.
//!
//! After a change that is meant to move the numbers beyond this, rewrite the baseline (and
//! say why in the change):
//!
//! ```sh
//! MAGFIT_TOLERANCE_WRITE=1 cargo test --release -p magfit-cli --test tolerance
//! ```

use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::process::Command;

#[path = "common/recordings.rs"]
mod recordings;
use recordings::RECORDINGS as BUNDLED;

/// Shared recordings (the data folder beside the repository, when there is one) that are
/// not bundled.
const SHARED: &[&str] = &[
    "broad_02_slow_rotation_B/mag.csv",
    "lis3mdl_pololu_skinematics/data_polulu.txt",
    "lsm9ds1_pmodnav_sebkm/sphere.csv",
    "ximu_00033_skinematics/00033_CalInertialAndMag.csv",
    "ximu_fusion_sensor_data/sensor_data.csv",
    "yei3space_skinematics/data_yei.txt",
];

fn root() -> PathBuf {
    [env!("CARGO_MANIFEST_DIR"), "..", ".."].iter().collect::<PathBuf>().canonicalize().unwrap()
}

fn shared() -> PathBuf {
    std::env::var_os("MAGFIT_SHARED_DATA")
        .map_or_else(|| root().join("..").join("shared").join("data").join("real"), PathBuf::from)
}

/// One result to hold: a name and `fit`'s arguments (`{root}`, `{shared}`, `{tmp}` replaced).
fn cases() -> Vec<(String, Vec<String>)> {
    let mut cases = Vec::new();
    for (place, list) in [("{root}/tests/data/real", BUNDLED), ("{shared}", SHARED)] {
        for r in list {
            let file = format!("{place}/{r}");
            let stem = r.split('/').next().unwrap();
            let tag = if place == "{shared}" { "shared" } else { "bundled" };
            cases.push((format!("{tag}/{stem}"), vec![file.clone()]));
            cases.push((format!("{tag}/{stem} --keep-outliers"), vec![file, "--keep-outliers".into()]));
        }
    }
    let gyro = "{root}/tests/data/reference/broad_21_gyro/trial.csv".to_string();
    cases.push((
        "bundled/broad_21_gyro --gyro".into(),
        ["--columns", "mag_x_uT,mag_y_uT,mag_z_uT", "--gyro", "gyr_x,gyr_y,gyr_z"].iter().fold(
            vec![gyro],
            |mut v, a| {
                v.push(a.to_string());
                v
            },
        ),
    ));
    cases.push(("simulated/million".into(), vec!["{tmp}/million.csv".into()]));
    cases.push((
        "simulated/million --keep-outliers".into(),
        vec!["{tmp}/million.csv".into(), "--keep-outliers".into()],
    ));
    cases
}

fn fit(args: &[String], tmp: &Path) -> Option<Value> {
    let args: Vec<String> = args
        .iter()
        .map(|a| {
            a.replace("{root}", root().to_str().unwrap())
                .replace("{shared}", shared().to_str().unwrap())
                .replace("{tmp}", tmp.to_str().unwrap())
        })
        .collect();
    if !Path::new(&args[0]).exists() {
        return None;
    }
    let out = Command::new(env!("CARGO_BIN_EXE_magfit"))
        .arg("fit")
        .args(&args)
        .args(["--format", "json"])
        .output()
        .expect("magfit runs");
    // A fit that cannot be made is held too: as its exit code.
    let doc: Value = serde_json::from_slice(&out.stdout).unwrap_or(Value::Null);
    Some(json!({
        "exit": out.status.code(),
        "offset": doc["offset"],
        "matrix": doc["matrix"],
        "field": doc["field"],
        "verdict": doc["verdict"],
        "predicted_error": doc["predicted_error"],
    }))
}

fn numbers(v: &Value) -> Vec<f64> {
    match v {
        Value::Array(a) => a.iter().flat_map(numbers).collect(),
        Value::Number(n) => vec![n.as_f64().unwrap()],
        _ => Vec::new(),
    }
}

#[test]
fn results_stay_within_the_tolerance_of_the_stored_ones() {
    let tmp = tempfile::tempdir().unwrap();
    let million = tmp.path().join("million.csv");
    let made = Command::new(env!("CARGO_BIN_EXE_magfit"))
        .args(["simulate", "-n", "1000000", "--random-distortion", "--seed", "7", "--outliers", "0.001"])
        .args(["--disturbance", "400000:3000:0.2", "-o", million.to_str().unwrap()])
        .status()
        .unwrap();
    assert!(made.success());
    let path = root().join("tests/tolerance/baseline.json");
    if std::env::var_os("MAGFIT_TOLERANCE_WRITE").is_some() {
        let all: Vec<Value> = cases()
            .into_iter()
            .filter_map(|(name, args)| {
                fit(&args, tmp.path()).map(|r| json!({"name": name, "args": args, "result": r}))
            })
            .collect();
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, serde_json::to_string_pretty(&all).unwrap() + "\n").unwrap();
        return;
    }
    let stored: Vec<Value> = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    let (mut held, mut absent) = (0, Vec::new());
    let mut failures = Vec::new();
    for entry in &stored {
        let name = entry["name"].as_str().unwrap();
        let args: Vec<String> =
            entry["args"].as_array().unwrap().iter().map(|a| a.as_str().unwrap().to_string()).collect();
        let Some(now) = fit(&args, tmp.path()) else {
            absent.push(name.to_string());
            continue;
        };
        held += 1;
        let then = &entry["result"];
        if now["exit"] != then["exit"] || now["verdict"] != then["verdict"] {
            failures.push(format!(
                "{name}: exit/verdict {} {} became {} {}",
                then["exit"], then["verdict"], now["exit"], now["verdict"]
            ));
            continue;
        }
        let Some(field) = then["field"].as_f64() else { continue };
        let off = |key: &str, scale: f64| -> f64 {
            numbers(&now[key])
                .iter()
                .zip(numbers(&then[key]))
                .map(|(a, b)| (a - b).abs() * scale)
                .fold(0.0, f64::max)
        };
        let (o, m) = (off("offset", 1.0 / field), off("matrix", 1.0));
        let f = (now["field"].as_f64().unwrap() - field).abs() / field;
        if o > 1e-6 || m > 1e-6 || f > 1e-6 {
            failures.push(format!("{name}: offset {o:.2e}, matrix {m:.2e}, field {f:.2e} of the field"));
        }
        if let (Some(a), Some(b)) = (now["predicted_error"].as_f64(), then["predicted_error"].as_f64()) {
            if (a - b).abs() > 0.01 * b.abs() {
                failures.push(format!("{name}: predicted error {b} became {a}"));
            }
        } else if now["predicted_error"] != then["predicted_error"] {
            failures.push(format!(
                "{name}: predicted error {} became {}",
                then["predicted_error"], now["predicted_error"]
            ));
        }
    }
    eprintln!("{held} results held to the tolerance; not here: {absent:?}");
    assert!(failures.is_empty(), "{failures:#?}");
    // The bundled ones are always here.
    assert!(held >= 21, "only {held} results were compared");
}
