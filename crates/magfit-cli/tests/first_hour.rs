//! A new user's first hour: files shaped like what phone apps, ROS and loggers write, the
//! saved calibration applied back, verdicts for the smaller models, outputs that do what
//! they say, and numbers that keep their digits.

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn magfit(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_magfit")).args(args).output().expect("magfit runs")
}

fn real(path: &str) -> String {
    let p: PathBuf = [env!("CARGO_MANIFEST_DIR"), "..", "..", "tests", "data", "real", path].iter().collect();
    p.to_str().unwrap().to_string()
}

fn stdout(out: &Output) -> String {
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout.clone()).unwrap()
}

/// A sphere of readings with an offset, under `header`, each row made by `row(t, x, y, z)`.
fn write(dir: &Path, name: &str, header: &str, row: impl Fn(usize, f64, f64, f64) -> String) -> String {
    let mut s = String::new();
    if !header.is_empty() {
        s.push_str(header);
        s.push('\n');
    }
    for (i, u) in magfit::sphere_grid(400).iter().enumerate() {
        let h = u * 48.0 + magfit::nalgebra::Vector3::new(12.0, -7.0, 3.0);
        s.push_str(&row(i, h.x, h.y, h.z));
        s.push('\n');
    }
    let path = dir.join(name);
    std::fs::write(&path, s).unwrap();
    path.to_str().unwrap().to_string()
}

fn fit_json(file: &str, extra: &[&str]) -> Value {
    serde_json::from_str(&stdout(&magfit(&[&["fit", file, "--format", "json"], extra].concat()))).unwrap()
}

#[test]
fn columns_are_chosen_by_name_and_never_a_time() {
    let dir = tempfile::tempdir().unwrap();
    let t = |i: usize| 1_711_531_763.0 + 0.066 * i as f64;
    let cases: Vec<(String, [&str; 3])> = vec![
        (
            write(dir.path(), "phyphox.csv", "\"Time (s)\",\"Magnetic Field x (µT)\",\"Magnetic Field y (µT)\",\"Magnetic Field z (µT)\"", |i, x, y, z| {
                format!("{},{x},{y},{z}", 0.01 * i as f64)
            }),
            ["Magnetic Field x (µT)", "Magnetic Field y (µT)", "Magnetic Field z (µT)"],
        ),
        (
            write(dir.path(), "logger.csv", "Timestamp,Mag X,Mag Y,Mag Z", |i, x, y, z| format!("{},{x},{y},{z}", t(i))),
            ["Mag X", "Mag Y", "Mag Z"],
        ),
        (
            write(dir.path(), "compass.csv", "t,compass_x,compass_y,compass_z", |i, x, y, z| format!("{i},{x},{y},{z}")),
            ["compass_x", "compass_y", "compass_z"],
        ),
        (
            write(
                dir.path(),
                "rostopic.csv",
                "%time,field.header.seq,field.header.stamp,field.header.frame_id,field.magnetic_field.x,field.magnetic_field.y,field.magnetic_field.z,field.magnetic_field_covariance0",
                |i, x, y, z| format!("{},{i},{},imu,{x},{y},{z},0.0", 1_000_000 + i, 2_000_000 + i),
            ),
            ["field.magnetic_field.x", "field.magnetic_field.y", "field.magnetic_field.z"],
        ),
        (write(dir.path(), "headerless.csv", "", |i, x, y, z| format!("{},{x},{y},{z}", t(i))), ["column 2", "column 3", "column 4"]),
    ];
    for (file, want) in cases {
        let v = fit_json(&file, &[]);
        assert_eq!(v["columns"], serde_json::json!(want), "{file}");
        assert_eq!(v["verdict"], "accept", "{file}: {}", v["reasons"]);
        let offset: Vec<f64> = v["offset"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
        assert!((offset[0] - 12.0).abs() < 1e-6 && (offset[1] + 7.0).abs() < 1e-6, "{file}: {offset:?}");
        // The text says which columns and why.
        let text = stdout(&magfit(&["fit", &file]));
        let first = text.lines().next().unwrap();
        assert!(first.contains(want[0]), "{first}");
        assert!(first.contains("chosen by their names") || first.contains("skipped column 1"), "{first}");
    }
    // The bundled log with a unix time first: columns 2-4, and accepted.
    let v = fit_json(&real("wagonwheel_example/data.csv"), &[]);
    assert_eq!(v["columns"], serde_json::json!(["column 2", "column 3", "column 4"]));
    assert!(v["column_note"].as_str().unwrap().contains("a time or sequence number"));
    // More than three numeric readings: a guess, and it says how to choose.
    // (an accelerometer's three axes first, moving as the sensor turns)
    let file = write(dir.path(), "six.csv", "", |i, x, y, z| {
        let a = i as f64 * 0.1;
        format!("{},{},{},{x},{y},{z}", 9.8 * a.sin(), 9.8 * a.cos(), 0.3 * (2.0 * a).sin())
    });
    // Its magnitude is one g: it is recognised, and the magnetometer after it is taken.
    let v = fit_json(&file, &[]);
    assert_eq!(v["columns"], serde_json::json!(["column 4", "column 5", "column 6"]));
    assert!(
        v["column_note"].as_str().unwrap().contains("look like an accelerometer's"),
        "{}",
        v["column_note"]
    );
    assert_eq!(v["verdict"], "accept");
    assert_eq!(fit_json(&file, &["--columns", "4,5,6"])["offset"], v["offset"]);
    // Three readings that are no accelerometer (and lie on a plane) before the
    // magnetometer: a guess, and the error names the columns and the way out.
    let file = write(dir.path(), "six_unknown.csv", "", |i, x, y, z| {
        let a = i as f64 * 0.1;
        format!("{},{},{},{x},{y},{z}", 3.0 * a.sin(), 2.0 * a.cos(), 0.5 * a.sin())
    });
    let out = magfit(&["fit", &file]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2));
    assert!(err.contains("columns column 1, column 2, column 3") && err.contains("set --columns"), "{err}");
}

#[test]
fn apply_uses_the_calibrations_columns_keeps_the_rest_and_warns() {
    let dir = tempfile::tempdir().unwrap();
    let file = real("wagonwheel_example/data.csv");
    let cal = dir.path().join("cal.json");
    stdout(&magfit(&["fit", &file, "--columns", "2,3,4", "-o", cal.to_str().unwrap()]));
    let out = magfit(&["apply", "--calibration", cal.to_str().unwrap(), &file]);
    let text = stdout(&out);
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("column 1,x,y,z,magnitude"));
    let first: Vec<f64> = lines.next().unwrap().split(',').map(|f| f.parse().unwrap()).collect();
    assert_eq!(first[0], 1711531763.618238);
    let v: Value = serde_json::from_str(&std::fs::read_to_string(&cal).unwrap()).unwrap();
    assert!((first[4] / v["field"].as_f64().unwrap() - 1.0).abs() < 0.1, "{first:?}");
    // Its 1139 samples are judged reject (a residual that varies with the direction), which
    // apply says once; nothing else.
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.lines().count() == 1 && err.contains("judged REJECT"), "{err}");

    // A calibration fitted on named columns, applied to a file without them: a named error.
    let broad = dir.path().join("broad.json");
    stdout(&magfit(&["fit", &real("broad_30_stationary_magnet_C/mag.csv"), "-o", broad.to_str().unwrap()]));
    let out =
        magfit(&["apply", "--calibration", broad.to_str().unwrap(), &real("hamagure_set1/data-set_1.csv")]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("no column named 'mx_uT'") && err.contains("set --columns"), "{err}");
    // The same sensor in nT: calibrated, with a warning about units.
    let nt = dir.path().join("nT.csv");
    let raw = std::fs::read_to_string(real("broad_30_stationary_magnet_C/mag.csv")).unwrap();
    let mut s = String::from("t_s,mx_uT,my_uT,mz_uT\n");
    for l in raw.lines().skip(1).take(2000) {
        let f: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
        s.push_str(&format!("{},{},{},{}\n", f[0], f[1] * 1000.0, f[2] * 1000.0, f[3] * 1000.0));
    }
    std::fs::write(&nt, s).unwrap();
    let out = magfit(&["apply", "--calibration", broad.to_str().unwrap(), nt.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success() && err.contains("are the input's units"), "{err}");
    // A rejected calibration is applied with a warning.
    let half = dir.path().join("half.json");
    stdout(&magfit(&["fit", &real("hamagure_set2/data-set_2.csv"), "-o", half.to_str().unwrap()]));
    let out =
        magfit(&["apply", "--calibration", half.to_str().unwrap(), &real("hamagure_set2/data-set_2.csv")]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success() && err.contains("judged REJECT"), "{err}");
}

#[test]
fn smaller_models_are_judged_with_what_they_cannot_represent() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("soft.csv");
    let truth = dir.path().join("truth.json");
    stdout(&magfit(&[
        "simulate",
        "--soft-iron",
        "1.3,0.7,1,0,0,0",
        "--seed",
        "5",
        "-n",
        "2000",
        "-o",
        data.to_str().unwrap(),
        "--truth",
        truth.to_str().unwrap(),
    ]));
    let t: Value = serde_json::from_str(&std::fs::read_to_string(&truth).unwrap()).unwrap();
    let truth: magfit::Distortion = serde_json::from_value(t["distortion"].clone()).unwrap();
    for (model, verdict) in [("sphere", "reject"), ("axis", "accept"), ("ellipsoid", "accept")] {
        let v = fit_json(data.to_str().unwrap(), &["--model", model]);
        let cal: magfit::Calibration = serde_json::from_value(v.clone()).unwrap();
        let actual = magfit::vector_error(&cal, &truth);
        let predicted = v["predicted_error"].as_f64().unwrap();
        assert_eq!(v["verdict"], verdict, "{model}: {}", v["reasons"]);
        // The prediction is of the size of the error the model's calibration has.
        assert!(
            predicted > 0.5 * actual && predicted < 3.0 * actual.max(0.002),
            "{model}: {predicted} vs {actual}"
        );
        if model == "sphere" {
            assert!(actual > 0.2 && v["reasons"].to_string().contains("cannot represent"));
        }
    }
    // A soft iron with a cross term is beyond the axis model too.
    let skew = dir.path().join("skew.csv");
    stdout(&magfit(&[
        "simulate",
        "--soft-iron",
        "1.3,0.7,1,0.1,0,0",
        "--seed",
        "5",
        "-n",
        "2000",
        "-o",
        skew.to_str().unwrap(),
    ]));
    let v = fit_json(skew.to_str().unwrap(), &["--model", "axis"]);
    assert_eq!(v["verdict"], "reject");
    assert!(v["reasons"].to_string().contains("fit --model ellipsoid"), "{}", v["reasons"]);
}

#[test]
fn a_reject_at_full_coverage_names_the_noise_not_the_coverage() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("noisy.csv");
    stdout(&magfit(&["simulate", "--noise", "6", "-n", "400", "--seed", "2", "-o", data.to_str().unwrap()]));
    let v = fit_json(data.to_str().unwrap(), &["--keep-outliers"]);
    assert_eq!(v["verdict"], "reject", "{}", v["reasons"]);
    assert!(v["coverage"].as_f64().unwrap() >= 0.9);
    let reasons = v["reasons"].to_string();
    assert!(!reasons.contains("rotate"), "{reasons}");
    assert!(reasons.contains("noise"), "{reasons}");
}

#[test]
fn o_writes_the_chosen_format() {
    let dir = tempfile::tempdir().unwrap();
    let file = real("hamagure_set1/data-set_1.csv");
    let header = dir.path().join("mag_cal.h");
    let out = stdout(&magfit(&["fit", &file, "--format", "c", "-o", header.to_str().unwrap()]));
    assert!(std::fs::read_to_string(&header).unwrap().contains("static const float MAG_OFFSET[3]"));
    assert!(out.contains("verdict"), "the summary still goes to standard output");
    // Without --format, the extension says: .h is C, .json (or anything else) JSON.
    let by_name = dir.path().join("other.h");
    stdout(&magfit(&["fit", &file, "-o", by_name.to_str().unwrap()]));
    assert!(std::fs::read_to_string(&by_name).unwrap().starts_with("/* Magnetometer calibration"));
    let json = dir.path().join("cal.json");
    stdout(&magfit(&["fit", &file, "-o", json.to_str().unwrap()]));
    let v: Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert!(v["offset"].is_array());
}

#[test]
fn numbers_keep_their_digits_in_any_unit() {
    let dir = tempfile::tempdir().unwrap();
    let tesla = dir.path().join("tesla.csv");
    stdout(&magfit(&[
        "simulate",
        "--field",
        "0.00005",
        "--noise",
        "0.0000005",
        "-n",
        "500",
        "-o",
        tesla.to_str().unwrap(),
    ]));
    let text = stdout(&magfit(&["fit", tesla.to_str().unwrap()]));
    let field = text.lines().find(|l| l.starts_with("field")).unwrap();
    let value: f64 = field.split_whitespace().nth(1).unwrap().parse().unwrap();
    assert!((value / 5e-5 - 1.0).abs() < 1e-3, "{field}");
    assert!(field.contains("e-5"), "{field}");
    let residual = text.lines().find(|l| l.starts_with("residual")).unwrap();
    assert!(!residual.contains("0.000000"), "{residual}");
}

#[test]
fn flags_are_checked_and_negative_values_accepted() {
    let out = magfit(&["fit", &real("hamagure_set1/data-set_1.csv"), "--max-error", "5"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains("--max-error") && err.contains("did you mean 0.05"), "{err}");
    assert!(magfit(&["simulate", "--inclination", "-60", "-n", "20"]).status.success());
    let out = magfit(&["simulate", "--inclination", "200", "-n", "20"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("between -90 and 90"));
}

#[test]
fn parser_reads_mixed_separators_decimal_commas_and_skips_bad_lines_when_asked() {
    let dir = tempfile::tempdir().unwrap();
    // A tab-separated header over space-separated rows.
    let mixed = write(dir.path(), "mixed.txt", "x\ty\tz", |_, x, y, z| format!("{x} {y}\t{z}"));
    assert_eq!(fit_json(&mixed, &[])["samples"], 400);
    // Semicolons with decimal commas, as some locales write CSV.
    let comma = write(dir.path(), "comma.csv", "mx;my;mz", |_, x, y, z| {
        format!("{x:.6};{y:.6};{z:.6}").replace('.', ",")
    });
    let v = fit_json(&comma, &[]);
    assert_eq!(v["columns"], serde_json::json!(["mx", "my", "mz"]));
    assert!((v["offset"][0].as_f64().unwrap() - 12.0).abs() < 1e-4);
    // One text line in the middle: an error naming it, with the way past it.
    let text = std::fs::read_to_string(&mixed).unwrap();
    let mut lines: Vec<&str> = text.lines().collect();
    lines.insert(200, "error: sensor timeout");
    let bad = dir.path().join("bad.txt");
    std::fs::write(&bad, lines.join("\n")).unwrap();
    let out = magfit(&["fit", bad.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("bad.txt:201:") && err.contains("--skip-bad-lines"), "{err}");
    let out = magfit(&["fit", bad.to_str().unwrap(), "--skip-bad-lines", "--format", "json"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("skipped 1 bad line") && err.contains("line 201"), "{err}");
    let v: Value = serde_json::from_str(&stdout(&out)).unwrap();
    assert_eq!(v["samples"], 400);
    // apply skips the same line and keeps the rest aligned.
    let cal = dir.path().join("cal.json");
    stdout(&magfit(&["fit", &mixed, "-o", cal.to_str().unwrap()]));
    let applied = stdout(&magfit(&[
        "apply",
        "--calibration",
        cal.to_str().unwrap(),
        bad.to_str().unwrap(),
        "--skip-bad-lines",
    ]));
    assert_eq!(applied.lines().count(), 1 + 400);
    let clean = stdout(&magfit(&["apply", "--calibration", cal.to_str().unwrap(), &mixed]));
    assert_eq!(applied, clean);
}

#[test]
fn argument_errors_are_one_magfit_line_then_the_usage() {
    let out = magfit(&["fit", "--bogus"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    let mut lines = err.lines();
    assert!(lines.next().unwrap().starts_with("magfit: error: unexpected argument '--bogus'"), "{err}");
    assert!(err.contains("Usage: magfit fit"), "{err}");
    // -o is "write the output here" everywhere; experiment keeps --out as an alias.
    let dir = tempfile::tempdir().unwrap();
    assert!(magfit(&["experiment", "--seed", "3", "-o", dir.path().to_str().unwrap()]).status.success());
    assert!(dir.path().join("experiment.json").exists());
}

#[test]
fn fit_against_a_simulated_truth_and_one_spelling_of_the_verdict() {
    let dir = tempfile::tempdir().unwrap();
    let (data, truth) = (dir.path().join("w.csv"), dir.path().join("truth.json"));
    stdout(&magfit(&[
        "simulate",
        "--coverage",
        "walk",
        "--random-distortion",
        "--seed",
        "3",
        "-n",
        "3000",
        "-o",
        data.to_str().unwrap(),
        "--truth",
        truth.to_str().unwrap(),
    ]));
    let text = stdout(&magfit(&["fit", data.to_str().unwrap(), "--truth", truth.to_str().unwrap()]));
    let line = text.lines().find(|l| l.starts_with("vs truth")).expect("a vs truth line");
    let e: f64 = line.split_whitespace().nth(3).unwrap().parse().unwrap();
    assert!(e > 0.0 && e < 0.5, "{line}");
    assert!(line.contains("° of heading"), "{line}");
    // The verdict reads the same in the text and in the generated code.
    let c = stdout(&magfit(&["fit", data.to_str().unwrap(), "--format", "c"]));
    assert!(c.contains("Verdict on the data: ACCEPT") && text.contains("verdict   ACCEPT"), "{c}");
}

/// ArduPilot, PX4 and ROS (phidgets_spatial) parameters, applied the way each applies them, calibrate as
/// `magfit apply` does (in the firmware's units).
#[test]
fn ardupilot_px4_and_ros_parameters_calibrate_as_magfit_does() {
    use magfit::nalgebra::{Matrix3, Vector3};
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("uT.csv");
    stdout(&magfit(&[
        "simulate",
        "--random-distortion",
        "--seed",
        "8",
        "-n",
        "1000",
        "-o",
        data.to_str().unwrap(),
    ]));
    let data = data.to_str().unwrap();
    let cal: magfit::Calibration = serde_json::from_value(fit_json(data, &[])).unwrap();
    let samples = magfit_io::input::read(data, None).unwrap().points;
    let params = |format: &str| -> std::collections::HashMap<String, f64> {
        stdout(&magfit(&["fit", data, "--format", format, "--units", "uT"]))
            .lines()
            .filter(|l| !l.starts_with('#'))
            .map(|l| {
                let f: Vec<&str> =
                    if format == "px4" { l.split('\t').collect() } else { l.split(',').collect() };
                let (name, value) = if format == "px4" { (f[2], f[3]) } else { (f[0], f[1]) };
                (name.to_string(), value.parse().unwrap())
            })
            .collect()
    };
    let symmetric =
        |d: [f64; 3], o: [f64; 3]| Matrix3::new(d[0], o[0], o[1], o[0], d[1], o[2], o[1], o[2], d[2]);
    // ArduPilot, milligauss (1 µT = 10 mG): m += OFS; m = M m.
    let p = params("ardupilot");
    let get =
        |p: &std::collections::HashMap<String, f64>, k: &str| *p.get(k).unwrap_or_else(|| panic!("{k}"));
    let ofs = Vector3::new(get(&p, "COMPASS_OFS_X"), get(&p, "COMPASS_OFS_Y"), get(&p, "COMPASS_OFS_Z"));
    let m = symmetric(
        [get(&p, "COMPASS_DIA_X"), get(&p, "COMPASS_DIA_Y"), get(&p, "COMPASS_DIA_Z")],
        [get(&p, "COMPASS_ODI_X"), get(&p, "COMPASS_ODI_Y"), get(&p, "COMPASS_ODI_Z")],
    );
    // PX4, gauss (1 µT = 0.01 G): S (m − OFF).
    let q = params("px4");
    let off = Vector3::new(get(&q, "CAL_MAG0_XOFF"), get(&q, "CAL_MAG0_YOFF"), get(&q, "CAL_MAG0_ZOFF"));
    let s = symmetric(
        [get(&q, "CAL_MAG0_XSCALE"), get(&q, "CAL_MAG0_YSCALE"), get(&q, "CAL_MAG0_ZSCALE")],
        [get(&q, "CAL_MAG0_XODIAG"), get(&q, "CAL_MAG0_YODIAG"), get(&q, "CAL_MAG0_ZODIAG")],
    );
    for h in samples.iter().step_by(37) {
        let ours = cal.apply(h);
        let ardupilot = m * (h * 10.0 + ofs);
        let px4 = s * (h * 0.01 - off);
        assert!(
            (ardupilot - ours * 10.0).norm() < 1e-5 * (ours.norm() * 10.0),
            "{ardupilot} vs {}",
            ours * 10.0
        );
        assert!((px4 - ours * 0.01).norm() < 1e-6 * (ours.norm() * 0.01), "{px4} vs {}", ours * 0.01);
    }
    // ROS 2 parameters for phidgets_spatial, applied as libphidget22's getCorrectedField.
    let r: std::collections::HashMap<String, f64> =
        stdout(&magfit(&["fit", data, "--format", "ros", "--units", "uT"]))
            .lines()
            .filter_map(|l| l.trim().split_once(": "))
            .filter_map(|(k, v)| Some((k.to_string(), v.parse().ok()?)))
            .collect();
    let (f, g, t) = (
        get(&r, "cc_mag_field"),
        |k: usize| get(&r, &format!("cc_gain{k}")),
        |k: usize| get(&r, &format!("cc_t{k}")),
    );
    for h in samples.iter().step_by(37) {
        let d = h * 0.01 - Vector3::new(get(&r, "cc_offset0"), get(&r, "cc_offset1"), get(&r, "cc_offset2"));
        let phidget = Vector3::new(
            f * (g(0) * d.x + t(0) * d.y + t(1) * d.z),
            f * (t(2) * d.x + g(1) * d.y + t(3) * d.z),
            f * (t(4) * d.x + t(5) * d.y + g(2) * d.z),
        );
        let ours = cal.apply(h) * 0.01;
        assert!((phidget - ours).norm() < 1e-6 * ours.norm(), "{phidget} vs {ours}");
    }
    // Without units there are no such parameters.
    let out = magfit(&["fit", data, "--format", "ardupilot"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--units"));
}

/// Units: checked against the Earth's field when given, guessed and said when not, and
/// counts refused where a firmware needs a physical unit. The heading error at an
/// inclination is ε / cos(inclination).
#[test]
fn units_and_the_heading_error_at_an_inclination() {
    let broad = real("broad_30_stationary_magnet_C/mag.csv");
    let text = stdout(&magfit(&["fit", &broad, "--units", "uT"]));
    assert!(text.contains("µT: within the Earth's 22–67 µT"), "{text}");
    let text = stdout(&magfit(&["fit", &broad, "--units", "mG"]));
    assert!(text.contains("outside the Earth's 22–67 µT: check --units"), "{text}");
    // Without units: hamagure's field of 0.41 is the Earth's in gauss, the QMC5883L's
    // 1084 in whole numbers is counts.
    let text = stdout(&magfit(&["fit", &real("hamagure_set1/data-set_1.csv")]));
    assert!(text.contains("is the Earth's if the input is in gauss; say --units"), "{text}");
    let qmc = real("qmc5883l_tomisuarez/noisy_raw_data.csv");
    let out = magfit(&["judge", &qmc]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("in whole numbers: probably raw counts"), "{text}");
    let text = stdout(&magfit(&["fit", &qmc, "--units", "counts"]));
    assert!(text.contains("counts (raw sensor units)"), "{text}");
    for format in ["ardupilot", "px4", "ros"] {
        let out = magfit(&["fit", &qmc, "--units", "counts", "--format", format]);
        assert_eq!(out.status.code(), Some(2), "{format}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            err.contains("--units: counts have no fixed size in gauss") && out.stdout.is_empty(),
            "{err}"
        );
    }
    // At inclination 60° the heading error is twice the least.
    let ck = real("ck_explorer_accmag/acc_mag_log.csv");
    let v = fit_json(&ck, &[]);
    let least = v["predicted_error"].as_f64().unwrap().to_degrees();
    let text = stdout(&magfit(&["fit", &ck, "--inclination", "60"]));
    let at = format!("about {:.2}° of heading at inclination 60°; ≥ {least:.2}° anywhere", 2.0 * least);
    assert!(text.contains(&at), "{at} in {text}");
    let text = String::from_utf8_lossy(&magfit(&["judge", &ck, "--inclination", "-60"]).stdout).to_string();
    assert!(text.contains("at inclination -60°"), "{text}");
    for bad in ["100", "-91", "nan"] {
        let out = magfit(&["judge", &ck, "--inclination", bad]);
        assert_eq!(out.status.code(), Some(2), "{bad}");
        assert!(String::from_utf8_lossy(&out.stderr).starts_with("magfit: error:"), "{bad}");
    }
}

/// Every flag the documentation names exists, and every flag a subcommand has is documented.
#[test]
fn help_and_the_documentation_agree_on_the_flags() {
    let root: PathBuf = [env!("CARGO_MANIFEST_DIR"), "..", ".."].iter().collect();
    let mut docs = std::fs::read_to_string(root.join("README.md")).unwrap();
    for entry in std::fs::read_dir(root.join("docs")).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "md") {
            docs.push_str(&std::fs::read_to_string(path).unwrap());
        }
    }
    let flags = |text: &str| -> std::collections::BTreeSet<String> {
        let mut out = std::collections::BTreeSet::new();
        let bytes = text.as_bytes();
        for (i, _) in text.match_indices("--") {
            let before = if i == 0 { b' ' } else { bytes[i - 1] };
            if before.is_ascii_alphanumeric() || before == b'-' {
                continue;
            }
            let name: String =
                text[i + 2..].chars().take_while(|c| c.is_ascii_lowercase() || *c == '-').collect();
            if name.len() > 1 && !name.ends_with('-') {
                out.insert(format!("--{name}"));
            }
        }
        out
    };
    let mut known = std::collections::BTreeSet::new();
    let subcommands = [
        "fit",
        "apply",
        "judge",
        "live",
        "clean",
        "report",
        "simulate",
        "evaluate",
        "experiment",
        "tune-fuzzy",
        "quick",
    ];
    for sub in subcommands {
        let help = stdout(&magfit(&[sub, "--help"]));
        let own = flags(&help);
        for f in &own {
            if f != "--help" && f != "--version" && f != "--out" {
                assert!(
                    docs.contains(f.as_str()),
                    "`magfit {sub} {f}` is in --help but not in README or docs/"
                );
            }
        }
        known.extend(own);
    }
    // Cargo's and other tools' flags that the documentation quotes.
    let outside = [
        "--release",
        "--workspace",
        "--path",
        "--bench",
        "--example",
        "--edition",
        "--no-deps",
        "--locked",
        "--test",
        "--nocapture",
        "--features",
        // Chromium's, and `cargo install --version`, in docs/web.md.
        "--user-data-dir",
        "--version",
        // `valgrind --tool=callgrind`, in docs/performance.md.
        "--tool",
    ];
    for f in flags(&docs) {
        assert!(
            known.contains(&f) || outside.contains(&f.as_str()),
            "the documentation names {f}, which no subcommand has"
        );
    }
}
