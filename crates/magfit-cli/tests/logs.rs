//! Flight logs: PX4 ULog and ArduPilot DataFlash, written by the test from a known
//! distortion (each format as its vehicle writes it, the DataFlash `MAG` corrected as
//! ArduPilot corrects it) and the real public logs in tests/data/real.

use magfit::nalgebra::{Matrix3, Vector3};
use magfit_lab::logs::{dataflash, mcap_bag, ros1_bag, ulog, Vehicle};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn real(path: &str) -> PathBuf {
    [env!("CARGO_MANIFEST_DIR"), "..", "..", "tests", "data", "real", path].iter().collect()
}

fn magfit(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_magfit")).args(args).output().expect("magfit runs")
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).to_string()
}

/// `magfit fit FILE --format json-lines`: one document per magnetometer, and standard error.
fn fit_all(file: &Path) -> (Vec<Value>, String) {
    fit_all_with(file, &[])
}

/// [`fit_all`] with more flags.
fn fit_all_with(file: &Path, flags: &[&str]) -> (Vec<Value>, String) {
    let out = magfit(&[&["fit", file.to_str().unwrap(), "--format", "json-lines"], flags].concat());
    assert!(out.status.success(), "{}: {}", file.display(), stderr(&out));
    let docs = String::from_utf8(out.stdout.clone())
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    (docs, stderr(&out))
}

fn calibration(v: &Value) -> magfit::Calibration {
    let f = |x: &Value| x.as_f64().unwrap();
    let offset = Vector3::from_iterator(v["offset"].as_array().unwrap().iter().map(f));
    let rows: Vec<f64> =
        v["matrix"].as_array().unwrap().iter().flat_map(|r| r.as_array().unwrap().iter().map(f)).collect();
    magfit::Calibration::new(offset, Matrix3::from_row_slice(&rows), f(&v["field"])).unwrap()
}

/// The readings of a sensor turned through every direction (a spiral of 20 turns, as a
/// hand turns it), with noise of 0.2 % of the field.
fn turned(d: &magfit::Distortion, n: usize) -> Vec<Vector3<f64>> {
    let mut state = 0x2545_f491_u64;
    let mut noise = move || {
        state = state.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
        ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 2.0 * 0.002 * 3f64.sqrt()
    };
    (0..n)
        .map(|k| {
            let z = 1.0 - 2.0 * (k as f64 + 0.5) / n as f64;
            let a = k as f64 * 40.0 * std::f64::consts::PI / n as f64;
            let r = (1.0 - z * z).sqrt();
            let u = Vector3::new(r * a.cos(), r * a.sin(), z);
            d.reading(&u) + Vector3::new(noise(), noise(), noise()) * d.field
        })
        .collect()
}

fn distortion(field: f64, offset: [f64; 3], skew: f64) -> magfit::Distortion {
    let w = Matrix3::new(1.06, skew, 0.02, skew, 0.95, -0.03, 0.02, -0.03, 1.0);
    magfit::Distortion { field, w, offset: Vector3::from(offset) * field }
}

fn vehicle(k: usize) -> Vehicle {
    [
        Vehicle::EXAMPLE,
        Vehicle {
            ofs: [40.0, -10.0, -60.0],
            dia: [0.0, 0.0, 0.0],
            odi: [0.0, 0.0, 0.0],
            scale: 0.0,
            motor: [0.0, 0.0, 0.0],
        },
    ]
    .into_iter()
    .nth(k)
    .unwrap()
}

/// `log` cut at each of `cuts` and fitted: an answer or a one-line error (exit 0 or 2),
/// never a panic.
fn cut_anywhere(path: &Path, log: &[u8], cuts: impl Iterator<Item = usize>) {
    for cut in cuts {
        std::fs::write(path, &log[..cut]).unwrap();
        let out = magfit(&["fit", path.to_str().unwrap()]);
        let e = stderr(&out);
        assert!(matches!(out.status.code(), Some(0 | 2)), "{} cut at {cut}: {e}", path.display());
        assert!(!e.contains("panicked") && e.lines().filter(|l| l.contains("error")).count() <= 1, "{e}");
    }
}

/// ε of a fitted document against the distortion that made the readings.
fn error_of(doc: &Value, truth: &magfit::Distortion) -> f64 {
    magfit::vector_error(&calibration(doc), truth)
}

#[test]
fn a_ulog_gives_each_magnetometer_its_calibration_and_device_id() {
    let dir = tempfile::tempdir().unwrap();
    let truths = [distortion(0.48, [0.3, -0.6, 0.2], 0.04), distortion(0.51, [-0.2, 0.1, 0.5], -0.03)];
    let mags: Vec<(u32, Vec<Vector3<f64>>)> =
        truths.iter().zip([197_388, 197_644]).map(|(d, id)| (id, turned(d, 600))).collect();
    let path = dir.path().join("flight.ulg");
    std::fs::write(&path, ulog(&mags)).unwrap();
    let (docs, err) = fit_all(&path);
    assert_eq!(docs.len(), 2, "{err}");
    for (k, doc) in docs.iter().enumerate() {
        assert_eq!(doc["instance"], k);
        assert_eq!(doc["device_id"], mags[k].0);
        assert_eq!(doc["samples"], 600);
        let e = error_of(doc, &truths[k]);
        assert!(e < 0.005, "magnetometer {k}: ε {e}");
        assert_eq!(doc["verdict"], "accept", "{doc}");
    }
    assert!(err.contains("read as a PX4 ULog (magnetometer 0: 600 readings, device id 197388"), "{err}");
    assert!(err.contains("magnetometer 1 (device id 197644) is the log's CAL_MAG1_ID"), "{err}");
    // The notes are printed once, though each magnetometer reads the log again.
    assert_eq!(err.matches("read as a PX4 ULog").count(), 1, "{err}");
    // PX4's parameters carry the id, so that the vehicle applies them to this compass.
    let out = magfit(&["fit", path.to_str().unwrap(), "--format", "px4"]);
    let params = String::from_utf8(out.stdout).unwrap();
    assert!(params.contains("1\t1\tCAL_MAG1_ID\t197644\t6\n"), "{params}");
    // `judge` judges each, one JSON line apiece.
    let out = magfit(&["judge", path.to_str().unwrap(), "--format", "json-lines"]);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let lines: Vec<Value> =
        String::from_utf8(out.stdout).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(lines.len(), 2);
    for (k, l) in lines.iter().enumerate() {
        assert_eq!(l["instance"], k);
        assert_eq!(l["overall"]["verdict"], "accept");
    }
    // One picked, the others' rows left alone.
    let out = magfit(&["fit", path.to_str().unwrap(), "--instance", "1", "--format", "json"]);
    let one: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(error_of(&one, &truths[1]) < 0.005);
    // `apply` of that calibration calibrates the rows of the magnetometer it was fitted on.
    let cal = dir.path().join("cal1.json");
    std::fs::write(&cal, &out.stdout).unwrap();
    let out = magfit(&["apply", path.to_str().unwrap(), "--calibration", cal.to_str().unwrap()]);
    let text = String::from_utf8(out.stdout.clone()).unwrap();
    let rows: Vec<Vec<&str>> = text.lines().skip(1).map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 600, "{}", stderr(&out));
    assert!(rows.iter().all(|r| r[1] == "1" && r[2] == "197644"));
    let field = one["field"].as_f64().unwrap();
    assert!(rows.iter().all(|r| (r[6].parse::<f64>().unwrap() / field - 1.0).abs() < 0.02));
}

#[test]
fn a_cut_off_ulog_is_read_up_to_the_cut_and_a_broken_one_names_the_byte() {
    let dir = tempfile::tempdir().unwrap();
    let truth = distortion(0.48, [0.3, -0.6, 0.2], 0.04);
    let whole = ulog(&[(1, turned(&truth, 600))]);
    let path = dir.path().join("cut.ulg");
    // Power lost mid-record: every reading before it is kept, and the note says where.
    std::fs::write(&path, &whole[..whole.len() - 17]).unwrap();
    let (docs, err) = fit_all(&path);
    assert_eq!(docs[0]["samples"], 599, "{err}");
    assert!(err.contains("(cut off): read up to it"), "{err}");
    assert!(error_of(&docs[0], &truth) < 0.005);
    // Every cut, anywhere, is an answer or a one-line error: never a panic.
    cut_anywhere(&path, &whole, (0..whole.len()).step_by(97).chain([15, 16, 17, 18, 19]));
    // A format record damaged before the data: an error naming the byte of the record
    // that needed it (the subscription, after the format and the parameter).
    let mut broken = whole.clone();
    let at = 16 + 43 + 2; // the 'F' record's kind byte, after the header and flag bits
    assert_eq!(broken[at], b'F');
    broken[at + 12] = b'#';
    std::fs::write(&path, &broken).unwrap();
    let out = magfit(&["fit", path.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    let e = stderr(&out);
    let subscription = at - 2 + 3 + u16::from_le_bytes([whole[at - 2], whole[at - 1]]) as usize + 3 + 20 + 4;
    assert_eq!(whole[subscription + 2], b'A');
    assert!(e.contains(&format!("cut.ulg: byte {subscription}: not a readable PX4 ULog")), "{e}");
    assert_eq!(e.lines().count(), 1, "{e}");
}

/// Two compasses' distortions (milligauss, as ArduPilot logs) and the vehicles that
/// corrected them.
fn two_compasses() -> ([magfit::Distortion; 2], [Vehicle; 2]) {
    let truths = [distortion(480.0, [0.3, -0.6, 0.2], 0.04), distortion(510.0, [-0.2, 0.1, 0.5], -0.03)];
    (truths, [vehicle(0), vehicle(1)])
}

#[test]
fn a_dataflash_log_is_rebuilt_to_the_raw_field_before_it_is_fitted() {
    let dir = tempfile::tempdir().unwrap();
    let (truths, [v0, v1]) = two_compasses();
    for old in [false, true] {
        let mags = [(&v0, turned(&truths[0], 600)), (&v1, turned(&truths[1], 600))];
        let path = dir.path().join(if old { "old.bin" } else { "new.bin" });
        std::fs::write(&path, dataflash(&mags, old).binary()).unwrap();
        let (docs, err) = fit_all(&path);
        assert_eq!(docs.len(), 2, "{err}");
        for (k, doc) in docs.iter().enumerate() {
            // The corrections undone: the raw distortion is found within the 1 mG
            // rounding of the log (0.2 % of the field) and the noise.
            let e = error_of(doc, &truths[k]);
            assert!(e < 0.005, "old layout {old}, magnetometer {k}: ε {e}");
            assert_eq!(doc["device_id"], 97539 + k, "{doc}");
        }
        assert!(err.contains("rebuilt to the raw field for magnetometers 0, 1"), "{err}");
        assert!(err.contains("read as an ArduPilot DataFlash log (magnetometer 0: 600 readings"), "{err}");
        // ArduPilot's parameters of the raw fit: OFS is minus the offset, in milligauss.
        let out = magfit(&["fit", path.to_str().unwrap(), "--instance", "0", "--format", "ardupilot"]);
        let params = String::from_utf8(out.stdout).unwrap();
        let ofs_x: f64 =
            params.lines().find_map(|l| l.strip_prefix("COMPASS_OFS_X,")).unwrap().parse().unwrap();
        assert!((ofs_x + truths[0].offset[0]).abs() < 3.0, "{params}");
    }
}

#[test]
fn damaged_bytes_in_a_dataflash_log_are_skipped_and_named() {
    let dir = tempfile::tempdir().unwrap();
    let truth = distortion(480.0, [0.3, -0.6, 0.2], 0.04);
    let v = vehicle(0);
    let whole = dataflash(&[(&v, turned(&truth, 600))], false).binary();
    let mut damaged = whole.clone();
    let at = whole.len() / 2;
    let at = at + whole[at..].windows(3).position(|w| w == [0xA3, 0x95, 65]).unwrap();
    damaged[at] = 0;
    let path = dir.path().join("damaged.bin");
    std::fs::write(&path, &damaged).unwrap();
    let (docs, err) = fit_all(&path);
    assert_eq!(docs[0]["samples"], 599, "{err}");
    assert!(err.contains(&format!("35 damaged bytes at byte {at} are not a message: skipped")), "{err}");
    cut_anywhere(&path, &whole, (0..whole.len()).step_by(89).chain([1, 2, 3, 88, 89, 90]));
}

#[test]
fn a_dataflash_log_exported_as_text_reads_as_the_binary_log_does() {
    let dir = tempfile::tempdir().unwrap();
    let (truths, [v0, v1]) = two_compasses();
    for old in [false, true] {
        let mags = [(&v0, turned(&truths[0], 600)), (&v1, turned(&truths[1], 600))];
        let log = dataflash(&mags, old);
        let (bin, text) = (dir.path().join("log.bin"), dir.path().join("log.log"));
        std::fs::write(&bin, log.binary()).unwrap();
        std::fs::write(&text, log.text()).unwrap();
        let ((from_bin, _), (from_text, err)) = (fit_all(&bin), fit_all(&text));
        assert_eq!(from_text.len(), 2, "{err}");
        for (k, (t, b)) in from_text.iter().zip(&from_bin).enumerate() {
            for key in ["samples", "device_id", "offset", "matrix", "field", "predicted_error", "verdict"] {
                assert_eq!(t[key], b[key], "old layout {old}, magnetometer {k}: {key}");
            }
            assert!(error_of(t, &truths[k]) < 0.005);
        }
        assert!(
            err.contains("read as an ArduPilot DataFlash log as text (magnetometer 0: 600 readings"),
            "{err}"
        );
        assert!(err.contains("rebuilt to the raw field for magnetometers 0, 1"), "{err}");
    }
    // The real log through pymavlink's decoding, written as Mission Planner exports it
    // (scripts/dataflash-text.py): every document as the `.BIN`'s.
    let (from_text, err) = fit_all(&real("ardusub_small/small.log"));
    let (from_bin, _) = fit_all(&real("ardusub_small/small.BIN"));
    assert_eq!(from_text.len(), 2, "{err}");
    for (mut t, mut b) in from_text.into_iter().zip(from_bin) {
        t["source"] = Value::Null;
        b["source"] = Value::Null;
        assert_eq!(t, b);
    }
}

#[test]
fn lines_of_a_text_dataflash_log_that_are_not_messages_are_skipped_and_named() {
    let dir = tempfile::tempdir().unwrap();
    let truth = distortion(480.0, [0.3, -0.6, 0.2], 0.04);
    let v = vehicle(0);
    let whole = dataflash(&[(&v, turned(&truth, 600))], false).text();
    let mut lines: Vec<&str> = whole.lines().collect();
    let first_mag = lines.iter().position(|l| l.starts_with("MAG,")).unwrap();
    lines[first_mag + 10] = "MAG, 2100000, 0, -12";
    lines.insert(first_mag + 20, "XKF9, 1, 2, 3");
    let path = dir.path().join("damaged.log");
    std::fs::write(&path, lines.join("\r\n")).unwrap();
    let (docs, err) = fit_all(&path);
    assert_eq!(docs[0]["samples"], 599, "{err}");
    assert!(
        err.contains(&format!(
            "2 lines that are not messages of the log's formats (the first at line {}; line {}'s \"XKF9\" has no FMT line): skipped",
            first_mag + 11,
            first_mag + 21
        )),
        "{err}"
    );
    // A layout that cannot be read is the error, on its line.
    let bad = whole.replacen("QBhhhhhhhhhBI", "QBhhhhhhhhhB?", 1);
    std::fs::write(&path, &bad).unwrap();
    let out = magfit(&["fit", path.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        stderr(&out).contains("damaged.log: line 3: a format line (FMT) that cannot be read"),
        "{}",
        stderr(&out)
    );
    cut_anywhere(&path, whole.as_bytes(), (0..whole.len()).step_by(97).chain([1, 2, 3, 4, 5]));
}

#[test]
fn the_real_ulog_reads_to_the_calibration_of_pyulogs_export() {
    // pyulog's `ulog2csv -m sensor_mag` of the same log is the independent reader.
    let log = real("px4_pyulog/sample_px4_events.ulg");
    // The readings alone, as the export holds them (the log's attitude and positions would
    // take the attitude-aided path).
    let (docs, err) = fit_all_with(&log, &["--no-attitude"]);
    let (csv, _) = fit_all(&real("px4_pyulog/sample_px4_events_sensor_mag_0.csv"));
    let (by_itself, _) = fit_all(&log);
    assert_eq!(by_itself[0]["attitude"]["chosen_by"], "the log's attitude and site");
    assert_eq!(docs.len(), 1);
    assert_eq!(docs[0]["samples"], 31);
    assert_eq!(docs[0]["device_id"], 197388);
    for key in ["offset", "matrix", "field", "predicted_error", "verdict"] {
        assert_eq!(docs[0][key], csv[0][key], "{key}");
    }
    assert!(
        err.contains("read as a PX4 ULog (magnetometer 0: 31 readings, device id 197388; 30.0 s)"),
        "{err}"
    );
    // A bench log of 31 readings a second apart: rejected, for the real reason.
    assert_eq!(docs[0]["verdict"], "reject");
    // Two magnetometers of six readings: too few, said of the first, for the path taken.
    let small = real("px4_pyulog/sample_log_small.ulg");
    let out = magfit(&["fit", small.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    let says = "too few samples with the vehicle's attitude beside them: the attitude-aided fit needs at least 20, got 6";
    assert!(stderr(&out).contains(says), "{}", stderr(&out));
    let out = magfit(&["fit", small.to_str().unwrap(), "--no-attitude"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("too few samples: the model needs at least 9, got 6"), "{}", stderr(&out));
}

#[test]
fn the_real_dataflash_log_reads_to_the_calibration_of_pymavlinks_rebuild() {
    // pymavlink's reading of the same MAG and PARM messages, rebuilt to raw by
    // scripts/dataflash-export.py, is the independent reader.
    let log = real("ardusub_small/small.BIN");
    let (docs, err) = fit_all(&log);
    assert_eq!(docs.len(), 2, "{err}");
    for (k, doc) in docs.iter().enumerate() {
        let (csv, _) = fit_all(&real(&format!("ardusub_small/small_pymavlink_raw_{k}.csv")));
        for key in ["samples", "offset", "matrix", "field", "predicted_error", "verdict", "reasons"] {
            assert_eq!(doc[key], csv[0][key], "magnetometer {k}: {key}");
        }
        // A vehicle sitting still: rejected because it was not turned.
        assert_eq!(doc["verdict"], "reject");
        assert!(doc["reasons"][0].as_str().unwrap().contains("hardly turned"), "{doc}");
    }
    assert!(
        err.contains("read as an ArduPilot DataFlash log (magnetometer 0: 237 readings, device id 1379337; magnetometer 1: 237 readings, device id 1245450; 23.6 s)"),
        "{err}"
    );
}

#[test]
fn ros_bags_give_a_magnetometer_per_topic_in_tesla() {
    let dir = tempfile::tempdir().unwrap();
    let truths = [distortion(48e-6, [0.3, -0.6, 0.2], 0.04), distortion(51e-6, [-0.2, 0.1, 0.5], -0.03)];
    let topics = [("/imu/mag", turned(&truths[0], 600)), ("/compass/mag", turned(&truths[1], 600))];
    let mut files: Vec<(String, Vec<u8>)> =
        ["none", "bz2", "lz4"].iter().map(|c| (format!("{c}.bag"), ros1_bag(&topics, c, true))).collect();
    files.push(("unindexed.bag".into(), ros1_bag(&topics, "none", false)));
    files.push(("plain.mcap".into(), mcap_bag(&topics, None)));
    files.push(("zstd.mcap".into(), mcap_bag(&topics, Some(mcap::Compression::Zstd))));
    files.push(("lz4.mcap".into(), mcap_bag(&topics, Some(mcap::Compression::Lz4))));
    for (name, bytes) in &files {
        let path = dir.path().join(name);
        std::fs::write(&path, bytes).unwrap();
        let (docs, err) = fit_all(&path);
        assert_eq!(docs.len(), 2, "{name}: {err}");
        for (k, doc) in docs.iter().enumerate() {
            let e = error_of(doc, &truths[k]);
            assert!(e < 0.005, "{name}, magnetometer {k}: ε {e}");
            assert_eq!(doc["verdict"], "accept", "{name}: {doc}");
        }
        assert!(
            err.contains(
                "topics read: magnetometer 0: /imu/mag (MagneticField); magnetometer 1: /compass/mag"
            ),
            "{name}: {err}"
        );
        assert!(err.contains("600 readings; 6.0 s)"), "{name}: {err}");
        // Tesla, as the message type says: the field is the Earth's.
        let text =
            String::from_utf8(magfit(&["fit", path.to_str().unwrap(), "--instance", "0"]).stdout).unwrap();
        assert!(text.contains("(in T, as the file says)"), "{name}: {text}");
    }
    for (name, bytes) in &files {
        cut_anywhere(
            &dir.path().join(format!("cut-{name}")),
            bytes,
            (0..bytes.len()).step_by(bytes.len() / 37 + 1),
        );
    }
}

#[test]
fn the_real_ros_bag_is_read_and_its_one_point_refused() {
    let bag = real("ros_inorbit_fake_sensors/fake_sensors_sample.bag");
    let out = magfit(&["fit", bag.to_str().unwrap()]);
    let e = stderr(&out);
    assert!(e.contains("read as a ROS 1 bag (magnetometer 0: 10 readings; 18.0 s)"), "{e}");
    assert!(e.contains("topics read: magnetometer 0: /my_magnetic_field (MagneticField)"), "{e}");
    assert_eq!(out.status.code(), Some(2), "{e}");
    assert!(e.contains("all samples are the same point"), "{e}");
}
