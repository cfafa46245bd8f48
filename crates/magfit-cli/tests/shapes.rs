//! The shapes readings come in, written by the test from a real recording
//! (hamagure_set1, as counts): each read to the calibration of the same readings as a
//! plain table, and the first line or a note saying how it was read.

use magfit::nalgebra::{Matrix3, Vector3};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

fn real(path: &str) -> PathBuf {
    [env!("CARGO_MANIFEST_DIR"), "..", "..", "tests", "data", "real", path].iter().collect()
}

/// hamagure_set1's readings as integer counts (× 1000).
fn readings() -> Vec<[i64; 3]> {
    let text = std::fs::read_to_string(real("hamagure_set1/data-set_1.csv")).unwrap();
    text.lines()
        .skip(1)
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|f| f.trim().parse().unwrap()).collect();
            [0, 1, 2].map(|i| (v[i] * 1000.0).round() as i64)
        })
        .collect()
}

/// `magfit fit FILE --format json`: the document and standard error.
fn fit(file: &Path) -> (Value, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_magfit"))
        .args(["fit", file.to_str().unwrap(), "--format", "json"])
        .output()
        .expect("magfit runs");
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(out.status.success(), "{}: {stderr}", file.display());
    (serde_json::from_slice(&out.stdout).unwrap(), stderr)
}

fn calibration(v: &Value) -> magfit::Calibration {
    let f = |x: &Value| x.as_f64().unwrap();
    let offset = Vector3::from_iterator(v["offset"].as_array().unwrap().iter().map(f));
    let rows: Vec<f64> =
        v["matrix"].as_array().unwrap().iter().flat_map(|r| r.as_array().unwrap().iter().map(f)).collect();
    magfit::Calibration::new(offset, Matrix3::from_row_slice(&rows), f(&v["field"])).unwrap()
}

/// ε of what `file` reads to against the calibration of `reference`'s readings.
fn error_against(file: &Path, reference: &Value) -> f64 {
    let (v, _) = fit(file);
    magfit::vector_error(&calibration(&v), &magfit::Distortion::undone_by(&calibration(reference)))
}

fn write(dir: &Path, name: &str, text: String) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn every_shape_reads_to_the_calibration_of_the_same_table() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let r = readings();
    let rows = |f: &dyn Fn(usize, &[i64; 3]) -> String| {
        r.iter().enumerate().map(|(i, v)| f(i, v)).collect::<String>()
    };
    let plain =
        write(d, "plain.csv", format!("mx,my,mz\n{}", rows(&|_, v| format!("{},{},{}\n", v[0], v[1], v[2]))));
    let (reference, _) = fit(&plain);
    let shapes = [
        ("labelled.txt", rows(&|_, v| format!("Mx {} My {} Mz {}\n", v[0], v[1], v[2])), "label–value lines"),
        (
            "colon.txt",
            rows(&|_, v| format!("Mx: {} My: {} Mz: {}\r\n", v[0], v[1], v[2])),
            "label–value lines",
        ),
        ("equals.txt", rows(&|_, v| format!("X={} Y={} Z={}\n", v[0], v[1], v[2])), "label–value lines"),
        (
            "mag.txt",
            rows(&|_, v| format!("mag x: {}, y: {}, z: {}\n", v[0], v[1], v[2])),
            "label–value lines",
        ),
        (
            "sketch.txt",
            rows(&|_, v| format!("Accel X: 0.1 Y: 0.2 Z: 9.8\nMag X: {} Y: {} Z: {}\n", v[0], v[1], v[2])),
            "label–value lines (mag_x, mag_y, mag_z)",
        ),
        (
            "json.txt",
            rows(&|_, v| format!("{{\"mx\": {}, \"my\": {}, \"mz\": {}}}\n", v[0], v[1], v[2])),
            "JSON lines",
        ),
        (
            "array.txt",
            rows(&|i, v| format!("{{\"t\": {i}, \"mag\": [{}, {}, {}]}}\n", v[0], v[1], v[2])),
            "JSON lines",
        ),
        (
            "monitor.txt",
            rows(&|i, v| {
                format!(
                    "10:{:02}:{:02}.{:03} -> {},{},{}\n",
                    i / 6000,
                    (i / 100) % 60,
                    (i % 100) * 10,
                    v[0],
                    v[1],
                    v[2]
                )
            }),
            "serial monitor",
        ),
    ];
    for (name, text, says) in shapes {
        let file = write(d, name, text);
        let (v, _) = fit(&file);
        assert!(v["column_note"].as_str().unwrap().contains(says), "{name}: {}", v["column_note"]);
        assert_eq!(v["samples"], reference["samples"], "{name}");
        let e = error_against(&file, &reference);
        assert!(e < 1e-9, "{name}: ε {e} against the plain table");
    }
}

#[test]
fn magfits_own_motioncal_recording_is_read_in_microtesla() {
    let dir = tempfile::tempdir().unwrap();
    let r = readings();
    let raw: String =
        r.iter().map(|v| format!("Raw:12,-40,8190,0,1,-1,{},{},{}\n", v[0], v[1], v[2])).collect();
    // Uni: lines carry µT; Raw: counts of 0.1 µT.
    let micro: String = r
        .iter()
        .map(|v| format!("{},{},{}\n", v[0] as f64 / 10.0, v[1] as f64 / 10.0, v[2] as f64 / 10.0))
        .collect();
    let file = write(dir.path(), "rec.txt", raw);
    let plain = write(dir.path(), "plain.csv", format!("mx,my,mz\n{micro}"));
    let (v, _) = fit(&file);
    assert_eq!(v["columns"], serde_json::json!(["mag_x_uT", "mag_y_uT", "mag_z_uT"]));
    let (reference, _) = fit(&plain);
    let (a, b) = (calibration(&v), calibration(&reference));
    assert!((a.offset - b.offset).norm() < 1e-9 * b.field && (a.field - b.field).abs() < 1e-9 * b.field);
}

#[test]
fn a_tables_prelude_is_read_and_said() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let r = readings();
    let body: String =
        r.iter().enumerate().map(|(i, v)| format!("{},{},{},{}\n", i, v[0], v[1], v[2])).collect();
    let plain = write(d, "plain.csv", format!("t,mx,my,mz\n{body}"));
    let (reference, _) = fit(&plain);
    for (name, text, note) in [
        ("banner.csv", format!("HMC5883L found!\nStarting, please wait\nt,mx,my,mz\n{body}"), "2 lines before the table left out"),
        ("units.csv", format!("t,mx,my,mz\ns,uT,uT,uT\n{body}"), "line 2 read as the columns' units: s, uT, uT, uT"),
        (
            "comment.txt",
            format!("# Data format: \"%int(TimeMS),%float(RawCompassX),%float(RawCompassY),%float(RawCompassZ)\"\n{body}"),
            "names read from the comment on line 1",
        ),
        ("partial.csv", format!("t,mx,my,mz\n{body}3000,12,-4"), "line 3002: a partial last line"),
    ] {
        let file = write(d, name, text);
        let (v, stderr) = fit(&file);
        assert!(stderr.contains(note), "{name}: {stderr}");
        assert_eq!(v["samples"], reference["samples"], "{name}");
        assert!(error_against(&file, &reference) < 1e-9, "{name}");
    }
    // The banner without a header, with a comma in it, is no header either.
    let file = write(d, "banner2.csv", format!("QMC5883L ready, 50 Hz\n{body}"));
    let (v, stderr) = fit(&file);
    assert!(stderr.contains("1 line before the table left out"), "{stderr}");
    assert_eq!(v["columns"], serde_json::json!(["column 2", "column 3", "column 4"]));
}

#[test]
fn a_first_column_of_whole_seconds_is_time_not_a_reading() {
    let dir = tempfile::tempdir().unwrap();
    let r = readings();
    let body: String = r
        .iter()
        .enumerate()
        .map(|(i, v)| format!("{},{},{},{}\n", 1_700_000_000 + i / 10, v[0], v[1], v[2]))
        .collect();
    let file = write(dir.path(), "unix.csv", body);
    let plain = write(
        dir.path(),
        "plain.csv",
        format!(
            "mx,my,mz\n{}",
            r.iter().map(|v| format!("{},{},{}\n", v[0], v[1], v[2])).collect::<String>()
        ),
    );
    let (v, _) = fit(&file);
    assert_eq!(v["columns"], serde_json::json!(["column 2", "column 3", "column 4"]), "{}", v["column_note"]);
    let (reference, _) = fit(&plain);
    assert!(error_against(&file, &reference) < 1e-9);
}

#[test]
fn a_headerless_imu_log_gives_the_magnetometer_not_the_accelerometer() {
    let dir = tempfile::tempdir().unwrap();
    let r = readings();
    // Gravity in m/s² with the hand's wobble, then a gyroscope, then the magnetometer.
    let body: String = r
        .iter()
        .enumerate()
        .map(|(i, v)| {
            let w = (i as f64 * 1.7).sin();
            format!(
                "{:.3},{:.3},{:.3},{:.4},{:.4},{:.4},{},{},{}\n",
                0.3 * w,
                -0.2,
                9.78 + 0.1 * w,
                0.01 * w,
                -0.02,
                0.0,
                v[0],
                v[1],
                v[2]
            )
        })
        .collect();
    let file = write(dir.path(), "imu.csv", body);
    let (v, _) = fit(&file);
    assert_eq!(v["columns"], serde_json::json!(["column 7", "column 8", "column 9"]));
    assert!(v["column_note"]
        .as_str()
        .unwrap()
        .contains("look like an accelerometer's (|a| steady at 9.81 m/s²)"));
}

/// Two magnetometers written from the real recording: as it is, and moved and scaled.
fn two_compasses() -> (Vec<[i64; 3]>, Vec<[i64; 3]>) {
    let a = readings();
    let b = a.iter().map(|v| [v[0] * 9 / 10 + 300, v[1] * 11 / 10 - 120, v[2] + 50]).collect();
    (a, b)
}

fn run(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_magfit")).args(args).output().expect("magfit runs")
}

#[test]
fn each_of_two_magnetometers_is_calibrated_on_its_own() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (a, b) = two_compasses();
    let untimed = |v: &[[i64; 3]]| {
        format!("mx,my,mz\n{}", v.iter().map(|p| format!("{},{},{}\n", p[0], p[1], p[2])).collect::<String>())
    };
    let untimed = [fit(&write(d, "a0.csv", untimed(&a))).0, fit(&write(d, "b0.csv", untimed(&b))).0];
    // The same with the rows' times below (a time finds the rests).
    let timed = |v: &[[i64; 3]], t0: usize| {
        let rows: String = v
            .iter()
            .enumerate()
            .map(|(i, p)| format!("{},{},{},{}\n", i * 20000 + t0, p[0], p[1], p[2]))
            .collect();
        format!("TimeUS,mx,my,mz\n{rows}")
    };
    let timed = [fit(&write(d, "a.csv", timed(&a, 0))).0, fit(&write(d, "b.csv", timed(&b, 5000))).0];
    let columns = write(
        d,
        "columns.csv",
        format!(
            "mag0_x,mag0_y,mag0_z,mag1_x,mag1_y,mag1_z\n{}",
            a.iter()
                .zip(&b)
                .map(|(p, q)| format!("{},{},{},{},{},{}\n", p[0], p[1], p[2], q[0], q[1], q[2]))
                .collect::<String>()
        ),
    );
    // ArduPilot's MAG rows: the instance I takes turns.
    let rows = write(
        d,
        "mag_rows.csv",
        format!(
            "TimeUS,I,MagX,MagY,MagZ\n{}",
            a.iter()
                .zip(&b)
                .enumerate()
                .map(|(i, (p, q))| format!(
                    "{},0,{},{},{}\n{},1,{},{},{}\n",
                    i * 20000,
                    p[0],
                    p[1],
                    p[2],
                    i * 20000 + 5000,
                    q[0],
                    q[1],
                    q[2]
                ))
                .collect::<String>()
        ),
    );
    for (file, references) in [(&columns, &untimed), (&rows, &timed)] {
        let f = file.to_str().unwrap();
        let out = run(&["fit", f, "--format", "json-lines"]);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let lines: Vec<Value> = String::from_utf8(out.stdout)
            .unwrap()
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect();
        assert_eq!(lines.len(), 2, "{f}");
        for (k, (doc, reference)) in lines.iter().zip(references).enumerate() {
            assert_eq!(doc["instance"], k, "{f}");
            let e = magfit::vector_error(
                &calibration(doc),
                &magfit::Distortion::undone_by(&calibration(reference)),
            );
            assert!(e < 1e-9, "{f}, magnetometer {k}: ε {e}");
        }
        // Each compass's parameters under its own names.
        let ardupilot =
            String::from_utf8(run(&["fit", f, "--format", "ardupilot", "--units", "mG"]).stdout).unwrap();
        assert!(ardupilot.contains("COMPASS_OFS_X,") && ardupilot.contains("COMPASS_OFS2_X,"), "{ardupilot}");
        let px4 = String::from_utf8(run(&["fit", f, "--format", "px4", "--units", "mG"]).stdout).unwrap();
        assert!(px4.contains("CAL_MAG0_XOFF") && px4.contains("CAL_MAG1_XOFF"), "{px4}");
        // `judge` judges each; other commands ask which; --instance picks one.
        let judge = run(&["judge", f]);
        assert!(matches!(judge.status.code(), Some(0 | 1)), "{}", String::from_utf8_lossy(&judge.stderr));
        let text = String::from_utf8_lossy(&judge.stdout);
        assert!(text.contains("magnetometer 0 (") && text.contains("magnetometer 1 ("), "{text}");
        let clean = run(&["clean", f]);
        assert_eq!(clean.status.code(), Some(2));
        assert!(String::from_utf8_lossy(&clean.stderr).contains("2 magnetometers in this file"));
        let cleaned = run(&["clean", f, "--instance", "1", "--flag"]);
        assert_eq!(cleaned.status.code(), Some(0), "{}", String::from_utf8_lossy(&cleaned.stderr));
        let rows = String::from_utf8_lossy(&cleaned.stdout).lines().count();
        assert_eq!(rows, b.len() + 1, "the header and one row per reading of magnetometer 1");
        let one = run(&["fit", f, "--instance", "1", "--format", "json"]);
        let doc: Value = serde_json::from_slice(&one.stdout).unwrap();
        assert_eq!(doc["instance"], 1);
        let none = run(&["fit", f, "--instance", "5"]);
        assert_eq!(none.status.code(), Some(2));
        assert!(String::from_utf8_lossy(&none.stderr).contains("no magnetometer 5: the file has 0, 1"));
    }
}

#[test]
fn an_iso_date_and_time_column_is_read_as_seconds() {
    let dir = tempfile::tempdir().unwrap();
    let r = readings();
    let iso: String = r
        .iter()
        .enumerate()
        .map(|(i, v)| {
            format!(
                "2024-05-01T12:{:02}:{:02}.{:02}0Z,{},{},{}\n",
                i / 6000,
                (i / 100) % 60,
                i % 100,
                v[0],
                v[1],
                v[2]
            )
        })
        .collect();
    let seconds: String = r
        .iter()
        .enumerate()
        .map(|(i, v)| format!("{},{},{},{}\n", 1_714_564_800.0 + i as f64 * 0.01, v[0], v[1], v[2]))
        .collect();
    let file = write(dir.path(), "iso.csv", format!("time,mx,my,mz\n{iso}"));
    let plain = write(dir.path(), "seconds.csv", format!("time,mx,my,mz\n{seconds}"));
    let (v, _) = fit(&file);
    assert!(v["column_note"].as_str().unwrap().contains("a date and time first"), "{}", v["column_note"]);
    let (reference, _) = fit(&plain);
    assert!(error_against(&file, &reference) < 1e-9);
}

#[test]
fn the_units_a_file_states_are_taken() {
    let dir = tempfile::tempdir().unwrap();
    // hamagure_set1's readings scaled to a field of about 45 µT.
    let r = readings();
    let rows: String = r
        .iter()
        .map(|v| format!("{},{},{}\n", v[0] as f64 * 0.11, v[1] as f64 * 0.11, v[2] as f64 * 0.11))
        .collect();
    for (name, text) in [
        ("names.csv", format!("mx_uT,my_uT,mz_uT\n{rows}")),
        ("brackets.csv", format!("Magnetometer X (uT),Magnetometer Y (uT),Magnetometer Z (uT)\n{rows}")),
        ("row.csv", format!("mx,my,mz\nuT,uT,uT\n{rows}")),
    ] {
        let file = write(dir.path(), name, text);
        let f = file.to_str().unwrap();
        let text = String::from_utf8(run(&["fit", f]).stdout).unwrap();
        assert!(text.contains("µT: within the Earth's 22–67 µT (in uT, as the file says)"), "{name}: {text}");
        // A firmware output needs no --units then.
        let out = run(&["fit", f, "--format", "ardupilot"]);
        assert!(
            out.status.success() && String::from_utf8_lossy(&out.stdout).contains("COMPASS_OFS_X"),
            "{name}"
        );
    }
    // Without a unit in the file, the guess and the advice as before.
    let file = write(dir.path(), "none.csv", format!("mx,my,mz\n{rows}"));
    let text = String::from_utf8(run(&["fit", file.to_str().unwrap()]).stdout).unwrap();
    assert!(text.contains("say --units to be sure"), "{text}");
}
