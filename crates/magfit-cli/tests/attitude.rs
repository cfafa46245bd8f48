//! The attitude-aided fit (`fit --attitude`): a simulated flight's soft iron, offset, motor
//! term and compass rotation come back, the firmware parameters carry them; a level drive
//! leaves the vertical soft iron undetermined and says so; a real PX4 flight log's compass
//! is accepted at the rotation the vehicle was configured with, its broken second compass
//! rejected; bad input is a one-line error.

use magfit::nalgebra::{Matrix3, Vector3};
use serde_json::Value;
use std::process::{Command, Output};

fn magfit(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_magfit")).args(args).output().expect("magfit runs")
}

fn text(out: &Output) -> String {
    String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr)
}

const SITE: [&str; 6] = ["--lat", "47.37", "--lon", "8.54", "--date", "2025-06-01"];

const LOG: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../tests/data/real/px4_flight_review_ekf_failure/ekf_failure.ulg"
);

/// A simulated flight or drive with the attitude, the current and its truth.
fn flight(dir: &std::path::Path, tilt: &str, extra: &[&str]) -> (String, Value) {
    let csv = dir.join("flight.csv").to_str().unwrap().to_string();
    let truth = dir.join("truth.json").to_str().unwrap().to_string();
    let mut args = vec![
        "simulate",
        "--drive",
        "6",
        "--tilt",
        tilt,
        "--random-distortion",
        "--attitude",
        "--motor-field",
        "0.08,-0.05,0.12",
        "-n",
        "3000",
        "--seed",
        "3",
        "-o",
        &csv,
        "--truth",
        &truth,
    ];
    args.extend_from_slice(&SITE);
    args.extend_from_slice(extra);
    let out = magfit(&args);
    assert!(out.status.success(), "{}", text(&out));
    (csv, serde_json::from_str(&std::fs::read_to_string(&truth).unwrap()).unwrap())
}

fn fit(csv: &str, extra: &[&str]) -> (Output, Value) {
    let mut args = vec!["fit", csv, "--attitude", "--units", "uT", "--format", "json"];
    args.extend_from_slice(&SITE);
    args.extend_from_slice(extra);
    let out = magfit(&args);
    let doc = serde_json::from_slice(&out.stdout).unwrap_or(Value::Null);
    (out, doc)
}

fn vector(v: &Value) -> Vector3<f64> {
    Vector3::from_iterator(v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()))
}

fn matrix(v: &Value) -> Matrix3<f64> {
    let rows: Vec<f64> = v
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|r| r.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()))
        .collect();
    Matrix3::from_row_slice(&rows)
}

#[test]
fn a_tilting_flight_gives_back_its_soft_iron_motor_term_and_compass_rotation() {
    let dir = tempfile::tempdir().unwrap();
    // The MPU-9250's magnetometer: its y, x, −z are the body's x, y, z (ROTATION_ROLL_180_YAW_90).
    let (csv, truth) = flight(dir.path(), "30", &["--axes", "+y,+x,-z"]);
    let (out, doc) = fit(&csv, &[]);
    assert!(out.status.success(), "{}", text(&out));
    assert_eq!(doc["verdict"], "accept");
    assert_eq!(doc["attitude"]["model"], "soft_iron");
    assert_eq!(doc["attitude"]["rotation"]["number"], 10);
    assert_eq!(doc["attitude"]["rotation"]["name"], "ROLL_180_YAW_90");
    // The offset within 0.3 µT (of 48 µT), the motor term within 0.005 µT/A.
    let offset = vector(&doc["offset"]) - vector(&truth["offset"]);
    assert!(offset.norm() < 0.3, "{offset}");
    let motor = vector(&doc["attitude"]["motor"]["per_ampere"]) - vector(&truth["motor_field"]);
    assert!(motor.norm() < 0.005, "{motor}");
    // The calibration undoes the true distortion (raw = field · W · u + offset, W the
    // distortion's matrix) within 1 % of the field: P·W is a rotation (the mounting) times
    // the identity.
    let w = matrix(&truth["distortion"]["w"]);
    let pw = matrix(&doc["matrix"]) * w;
    let svd = pw.svd(false, false);
    for s in svd.singular_values.iter() {
        assert!((s - 1.0).abs() < 0.01, "{}", svd.singular_values);
    }
    // The heading error over level attitudes against the truth, at 20 A, and the prediction
    // beside it: no smaller, and under 1°.
    let (b, k) = (vector(&doc["offset"]), vector(&doc["attitude"]["motor"]["per_ampere"]));
    let q = &doc["attitude"]["alignment"];
    let u = magfit::nalgebra::UnitQuaternion::from_quaternion(magfit::nalgebra::Quaternion::new(
        q[0].as_f64().unwrap(),
        q[1].as_f64().unwrap(),
        q[2].as_f64().unwrap(),
        q[3].as_f64().unwrap(),
    ));
    let wmm = &doc["wmm"];
    let (f, i, d) = (
        wmm["field_nt"].as_f64().unwrap() / 1000.0,
        wmm["inclination_deg"].as_f64().unwrap().to_radians(),
        wmm["declination_deg"].as_f64().unwrap().to_radians(),
    );
    let h = Vector3::new(i.cos() * d.cos(), i.cos() * d.sin(), i.sin()) * f;
    let mount = matrix(&truth["misalignment"]);
    let (offset, motor) = (vector(&truth["offset"]), vector(&truth["motor_field"]));
    let p = matrix(&doc["matrix"]);
    let heading = |v: &Vector3<f64>| magfit::heading::heading(&Vector3::z(), v, &Vector3::x()).unwrap();
    let actual = ((0..36)
        .map(|j| {
            let yaw = magfit::nalgebra::Rotation3::from_axis_angle(
                &Vector3::z_axis(),
                (j as f64 * 10.0).to_radians(),
            );
            let e = yaw.inverse() * h;
            let raw = w * (mount.transpose() * e) + offset + motor * 20.0;
            let c = u * (p * (raw - b - k * 20.0));
            magfit::heading::wrap_deg(heading(&c) - heading(&e)).powi(2)
        })
        .sum::<f64>()
        / 36.0)
        .sqrt();
    let predicted = doc["predicted_heading_error_deg"].as_f64().unwrap();
    assert!(actual <= predicted && predicted < 1.0, "actual {actual} predicted {predicted}");

    // The firmwares' parameters: the rotation and the motor term (current) in each.
    let ap =
        magfit(&[&["fit", &csv, "--attitude", "--units", "uT", "--format", "ardupilot"][..], &SITE].concat());
    let ap = text(&ap);
    assert!(ap.contains("\nCOMPASS_ORIENT,10\n"), "{ap}");
    assert!(ap.contains("\nCOMPASS_MOTCT,2\n") && ap.contains("\nCOMPASS_MOT_X,"), "{ap}");
    let px4 = magfit(&[&["fit", &csv, "--attitude", "--units", "uT", "--format", "px4"][..], &SITE].concat());
    let px4 = text(&px4);
    assert!(px4.contains("\tCAL_MAG0_ROT\t10\t6\n"), "{px4}");
    assert!(px4.contains("\tCAL_MAG_COMP_TYP\t2\t6\n") && px4.contains("\tCAL_MAG0_XCOMP\t"), "{px4}");
    // PX4's compensation is gauss per kiloampere, added before the offset: −1000·k, k in
    // gauss per ampere (0.08 µT/A = 0.0008 G/A on x).
    let xcomp: f64 = px4
        .lines()
        .find(|l| l.contains("CAL_MAG0_XCOMP"))
        .unwrap()
        .split('\t')
        .nth(3)
        .unwrap()
        .parse()
        .unwrap();
    assert!((xcomp + 0.8).abs() < 0.05, "{xcomp}");
}

#[test]
fn a_level_drive_names_what_its_attitudes_leave_undetermined() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, _) = flight(dir.path(), "2", &[]);
    let (out, doc) = fit(&csv, &[]);
    assert!(out.status.success(), "{}", text(&out));
    assert_ne!(doc["attitude"]["model"], "soft_iron");
    let undetermined: Vec<&str> =
        doc["attitude"]["undetermined"].as_array().unwrap().iter().map(|u| u.as_str().unwrap()).collect();
    assert!(
        undetermined.iter().any(|u| u.starts_with("soft_iron: matrix") && u.ends_with('z')),
        "{undetermined:?}"
    );
    assert!(doc["attitude"]["coverage"].as_f64().unwrap() < 0.3);
    let t = text(&magfit(&[&["fit", &csv, "--attitude", "--units", "uT"][..], &SITE].concat()));
    // A vehicle that stayed level is pointed to the level-turn path, not told to bank.
    assert!(
        t.contains("undetermined") && t.contains("--vehicle fits its level turns") && !t.contains("bank and"),
        "{t}"
    );
}

#[test]
fn a_real_px4_flight_finds_its_compass_at_the_configured_rotation_and_cannot_vouch_for_its_heading() {
    // No --lat/--lon/--date: the log's own positions and GPS date give the site.
    let out = magfit(&["fit", LOG, "--attitude", "--instance", "0", "--format", "json"]);
    assert!(out.status.success(), "{}", text(&out));
    let doc: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(doc["wmm"]["date"], "2025-02-10");
    assert!((doc["wmm"]["latitude_deg"].as_f64().unwrap() - 53.716).abs() < 0.01);
    assert_eq!(doc["attitude"]["site_from"], "the log's positions");
    // The vehicle's CAL_MAG0_ROT is 0: the rotation the search finds.
    assert_eq!(doc["attitude"]["rotation"]["number"], 0);
    let residual = doc["attitude"]["residual_rms"].as_f64().unwrap();
    assert!(residual < 0.08, "{residual}");
    assert!(doc["attitude"]["motor"]["column"] == "current_a");
    // 79 readings at 1 Hz in an aggressive flight: the compass and the vehicle's attitude
    // disagree by some 5° of heading (the vehicle's own CAL_MAG0 calibration by 6.5°,
    // PROVENANCE.txt), which is what the verdict says rather than accepting the offsets.
    assert_eq!(doc["verdict"], "reject");
    let left = doc["attitude"]["heading_residual_deg"].as_f64().unwrap();
    assert!((3.0..8.0).contains(&left), "{left}");
    let why = doc["reasons"][0].as_str().unwrap();
    assert!(why.contains("disagree") && why.contains("; log the compass faster (79 readings here)"), "{why}");
    // Magnetometer 1 (CAL_MAG1_ROT −1: disabled by the vehicle) is a third of the field off
    // what the attitude says.
    let out = magfit(&["fit", LOG, "--attitude", "--instance", "1", "--format", "json"]);
    assert!(out.status.success(), "{}", text(&out));
    let doc: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(doc["verdict"], "reject");
    assert!(doc["attitude"]["residual_rms"].as_f64().unwrap() > 0.2);
}

#[test]
fn a_file_without_an_attitude_or_units_is_a_one_line_error() {
    let dir = tempfile::tempdir().unwrap();
    let plain = dir.path().join("plain.csv");
    let out = magfit(&["simulate", "-n", "200", "-o", plain.to_str().unwrap()]);
    assert!(out.status.success());
    let (out, _) = fit(plain.to_str().unwrap(), &[]);
    assert_eq!(out.status.code(), Some(2));
    let e = String::from_utf8_lossy(&out.stderr);
    assert_eq!(e.trim().lines().count(), 1, "{e}");
    assert!(e.contains("q_w, q_x, q_y, q_z"), "{e}");
    let (csv, _) = flight(dir.path(), "30", &[]);
    let out = magfit(&[&["fit", &csv, "--attitude"][..], &SITE].concat());
    assert_eq!(out.status.code(), Some(2));
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(e.contains("--units") && e.trim().lines().count() == 1, "{e}");
    // Standard input cannot be read twice.
    let mut child = Command::new(env!("CARGO_BIN_EXE_magfit"))
        .args([&["fit", "-", "--attitude", "--units", "uT"][..], &SITE].concat())
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    {
        use std::io::Write;
        let _ = child.stdin.take().unwrap().write_all(&std::fs::read(&csv).unwrap());
    }
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("name the file"));
    // Without a site and without positions in the file.
    let out = magfit(&["fit", &csv, "--attitude", "--units", "uT"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--lat --lon"));
    // judge takes the same flags: forced where the log would not choose the path (no
    // unit of the field), and then the same one-line error; with the unit, the path.
    let out = magfit(&[&["judge", &csv, "--attitude"][..], &SITE].concat());
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.code() == Some(2) && e.contains("--units") && e.trim().lines().count() == 1, "{e}");
    let out =
        magfit(&[&["judge", &csv, "--attitude", "--units", "uT", "--format", "json"][..], &SITE].concat());
    let judged: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(judged["attitude"]["chosen_by"], "--attitude", "{judged}");
}

/// A flight at 47.37 N 8.54 E from `utc_s` (seconds since 1970; the field the model gives
/// on that day), its compass wired ROTATION_YAW_90, written as ArduPilot logs it (MAG in
/// milligauss, ATT, GPS, BAT): the log, the distortion and the drive.
fn ardupilot_flight(
    utc_s: f64,
    (year, day): (i32, u16),
) -> (magfit_lab::logs::DataFlashLog, magfit_lab::sim::DistortionParts, magfit_lab::vehicle::Drive) {
    let site = magfit::site::Site { latitude_deg: 47.37, longitude_deg: 8.54, altitude_m: 400.0, year, day };
    let wmm = site.field().unwrap();
    let mut rng = magfit_lab::sim::Random::new(11);
    let parts = magfit_lab::sim::random_distortion(&mut rng, wmm.field_nt / 100.0);
    let mut drive = magfit_lab::vehicle::Drive::new(3000, 5.0, parts, 11);
    drive.field = wmm.field_nt / 100.0; // milligauss
    drive.inclination_deg = wmm.inclination_deg;
    drive.declination_deg = wmm.declination_deg;
    drive.tilt_deg = 30.0;
    drive.noise = 0.003;
    drive.mount = magfit::heading::rotation::STANDARD[2].matrix();
    drive.motor_field = Vector3::new(0.6, -0.4, 1.1); // mG per ampere
    let driven = drive.run();
    let flight = magfit_lab::logs::Flight {
        attitude: &driven.attitude,
        position: [47.37, 8.54, 400.0],
        current: &driven.current,
        utc_s,
    };
    (magfit_lab::logs::dataflash_flight(&driven.readings, &flight), parts, drive)
}

#[test]
fn an_ardupilot_log_of_a_flight_gives_its_attitude_site_date_and_current_to_the_fit() {
    let (flight_log, parts, drive) = ardupilot_flight(1_748_779_200.0, (2025, 152)); // 2025-06-01 12:00 UTC
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("flight.bin");
    std::fs::write(&log, flight_log.binary()).unwrap();
    let out = magfit(&["fit", log.to_str().unwrap(), "--attitude", "--format", "json"]);
    assert!(out.status.success(), "{}", text(&out));
    let doc: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(doc["wmm"]["date"], "2025-06-01");
    assert!((doc["wmm"]["altitude_m"].as_f64().unwrap() - 400.0).abs() < 0.5);
    assert_eq!(doc["attitude"]["rotation"]["name"], "YAW_90");
    assert_eq!(doc["attitude"]["model"], "soft_iron");
    assert_eq!(doc["verdict"], "accept", "{}", doc["reasons"]);
    // The offset within 3 mG (of 483), the motor term within 0.05 mG/A (the current is
    // logged every 0.2 s and interpolated).
    let offset = vector(&doc["offset"]) - parts.offset;
    assert!(offset.norm() < 3.0, "{offset}");
    let motor = vector(&doc["attitude"]["motor"]["per_ampere"]) - drive.motor_field;
    assert!(motor.norm() < 0.05, "{motor}");
    // Mission Planner's text export of the same log (`.log`): the same calibration, to the
    // rounding of its degrees of latitude.
    let exported = dir.path().join("flight.log");
    std::fs::write(&exported, flight_log.text()).unwrap();
    let out = magfit(&["fit", exported.to_str().unwrap(), "--attitude", "--format", "json"]);
    assert!(out.status.success(), "{}", text(&out));
    let from_text: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!((vector(&from_text["offset"]) - vector(&doc["offset"])).norm() < 1e-6, "{from_text}");
    for key in ["rotation", "model"] {
        assert_eq!(from_text["attitude"][key], doc["attitude"][key], "{key}");
    }
    assert_eq!(from_text["wmm"]["date"], doc["wmm"]["date"]);
    assert_eq!(from_text["verdict"], doc["verdict"]);
}

#[test]
fn a_flight_log_with_its_attitude_and_site_takes_the_attitude_path_by_itself_whatever_its_date() {
    // Flown on 2016-06-01: before the bundled models (2020–2029).
    let (flight_log, parts, _) = ardupilot_flight(1_464_782_400.0, (2016, 153));
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("flight.bin");
    std::fs::write(&log, flight_log.binary()).unwrap();
    let log = log.to_str().unwrap();
    let out = magfit(&["fit", log, "--format", "json"]);
    assert!(out.status.success(), "{}", text(&out));
    let doc: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(doc["attitude"]["chosen_by"], "the log's attitude and site", "{doc}");
    assert!((vector(&doc["offset"]) - parts.offset).norm() < 3.0);
    // The field of the models' first day, its uncertainty grown by the drift since.
    let w = &doc["wmm"];
    assert_eq!((w["date"].as_str(), w["model_date"].as_str()), (Some("2016-06-01"), Some("2020-01-01")));
    assert!((w["years_from_model"].as_f64().unwrap() - 3.58).abs() < 0.01, "{w}");
    let drift = w["declination_drift_deg"].as_f64().unwrap();
    assert!(drift > 0.2 && drift < 1.5, "{w}");
    assert!(doc["predicted_heading_error_deg"].as_f64().unwrap() >= drift, "{doc}");
    let shown = text(&magfit(&["fit", log]));
    assert!(
        shown.contains(
            "model     attitude-aided (the log's attitude and site; --no-attitude fits the readings alone)"
        ),
        "{shown}"
    );
    assert!(
        shown.contains(
            "the models cover 2020-01-01 to 2029-12-31: the field is 2020-01-01's, 3.6 years from 2016-06-01"
        ),
        "{shown}"
    );
    // judge takes the same path; --no-attitude the readings alone.
    let judged: Value = serde_json::from_slice(&magfit(&["judge", log, "--format", "json"]).stdout).unwrap();
    assert_eq!(judged["attitude"]["chosen_by"], "the log's attitude and site");
    let alone: Value =
        serde_json::from_slice(&magfit(&["fit", log, "--no-attitude", "--format", "json"]).stdout).unwrap();
    assert!(alone.get("attitude").is_none() && alone["model"] == "ellipsoid", "{alone}");
}
