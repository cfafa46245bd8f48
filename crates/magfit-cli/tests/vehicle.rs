//! Vehicles that cannot tumble: a simulated drive takes the level-turn path by itself, is
//! judged in turns (never in tumbling), and `apply`'s heading follows the true one; a half
//! circle is rejected with the turn that is missing; a tumbled recording is refused.

use serde_json::Value;
use std::process::{Command, Output};

fn magfit(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_magfit")).args(args).output().expect("magfit runs")
}

fn text(out: &Output) -> String {
    String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr)
}

const SITE: [&str; 6] = ["--lat", "52.51", "--lon", "13.33", "--date", "2025-06-01"];

/// No advice of the 3-D path.
fn no_tumbling(t: &str) {
    for word in ["tumbl", "turn the sensor so that", "rotate the sensor", "rotate about another axis"] {
        assert!(!t.contains(word), "{word:?} in:\n{t}");
    }
}

fn simulate(dir: &std::path::Path, name: &str, turns: &str, tilt: &str, extra: &[&str]) -> String {
    let csv = dir.join(name).to_str().unwrap().to_string();
    let mut args =
        vec!["simulate", "--drive", turns, "--tilt", tilt, "--random-distortion", "-n", "1500", "-o", &csv];
    args.extend_from_slice(&SITE);
    args.extend_from_slice(extra);
    let out = magfit(&args);
    assert!(out.status.success(), "{}", text(&out));
    csv
}

#[test]
fn a_drive_takes_the_level_turn_path_and_its_heading_follows_the_truth() {
    let dir = tempfile::tempdir().unwrap();
    let csv = simulate(dir.path(), "drive.csv", "2", "3", &["--seed", "3"]);
    let cal = dir.path().join("cal.json");
    let mut args = vec!["fit", &csv, "--units", "uT", "-o", cal.to_str().unwrap()];
    args.extend_from_slice(&SITE);
    let out = magfit(&args);
    let t = text(&out);
    assert!(out.status.success(), "{t}");
    assert!(t.contains("level turns (the accelerometer stayed level)"), "{t}");
    no_tumbling(&t);
    let doc: Value = serde_json::from_str(&std::fs::read_to_string(&cal).unwrap()).unwrap();
    assert_eq!(doc["verdict"], "accept", "{t}");
    let predicted = doc["predicted_heading_error_deg"].as_f64().unwrap();
    assert!(predicted < 1.0, "{predicted}");
    assert!(doc["planar"]["assumed"]
        .as_array()
        .unwrap()
        .iter()
        .any(|a| a.as_str().unwrap().contains("inclination 68.07")));
    // The site's field in µT: the calibration reads it.
    assert!((doc["field"].as_f64().unwrap() - 50.02).abs() < 0.05, "{}", doc["field"]);

    // apply's heading against the vehicle's, after the one constant a level turn cannot see.
    let out = magfit(&["apply", "--calibration", cal.to_str().unwrap(), &csv]);
    assert!(out.status.success(), "{}", text(&out));
    let lines: Vec<String> = String::from_utf8(out.stdout).unwrap().lines().map(String::from).collect();
    let head: Vec<&str> = lines[0].split(',').collect();
    let (h, r) = (
        head.iter().position(|c| *c == "heading_deg").unwrap(),
        head.iter().position(|c| *c == "ref_heading_deg").unwrap(),
    );
    let errors: Vec<f64> = lines[1..]
        .iter()
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            let d: f64 = f[h].parse::<f64>().unwrap() - f[r].parse::<f64>().unwrap();
            (d + 540.0).rem_euclid(360.0) - 180.0
        })
        .collect();
    let (s, c) =
        errors.iter().fold((0.0, 0.0), |(s, c), e| (s + e.to_radians().sin(), c + e.to_radians().cos()));
    let mean = s.atan2(c).to_degrees();
    let rms = (errors.iter().map(|e| ((e - mean + 540.0).rem_euclid(360.0) - 180.0).powi(2)).sum::<f64>()
        / errors.len() as f64)
        .sqrt();
    // Per sample: the noise (0.5 µT on a 18.7 µT horizontal field, 1.5°) and the pitch and
    // roll's tilt error on top of the calibration's part.
    assert!(rms < 3.0, "heading {rms:.2}° RMS after {mean:.1}°");

    // The firmware's parameters come out of the same path.
    let mut args = vec!["fit", &csv, "--units", "uT", "--format", "ardupilot"];
    args.extend_from_slice(&SITE);
    let out = magfit(&args);
    assert!(out.status.success() && text(&out).contains("COMPASS_OFS_X"), "{}", text(&out));
}

#[test]
fn half_a_circle_is_rejected_with_the_turn_that_is_missing() {
    let dir = tempfile::tempdir().unwrap();
    let csv = simulate(dir.path(), "half.csv", "0.5", "3", &[]);
    let mut args = vec!["judge", &csv];
    args.extend_from_slice(&SITE);
    let out = magfit(&args);
    let t = text(&out);
    assert_eq!(out.status.code(), Some(1), "{t}");
    assert!(t.contains("REJECT") && t.contains("drive another full circle"), "{t}");
    assert!(t.contains("every turn went the same way"), "{t}");
    no_tumbling(&t);
}

#[test]
fn a_tumbled_recording_keeps_the_3d_path_and_refuses_vehicle() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("imu.csv");
    let out = magfit(&[
        "simulate",
        "--accelerometer",
        "-n",
        "400",
        "--random-distortion",
        "-o",
        csv.to_str().unwrap(),
    ]);
    assert!(out.status.success());
    let csv = csv.to_str().unwrap();
    let t = text(&magfit(&["fit", csv]));
    assert!(t.contains("model     ellipsoid") && !t.contains("level turns"), "{t}");
    let out = magfit(&["fit", csv, "--vehicle"]);
    assert_eq!(out.status.code(), Some(2));
    let t = text(&out);
    assert!(t.contains("not level turns; leave out --vehicle") && t.lines().count() == 1, "{t}");
}

#[test]
fn planar_readings_without_an_accelerometer_take_the_level_turn_path() {
    let dir = tempfile::tempdir().unwrap();
    let drive = simulate(dir.path(), "drive.csv", "1.5", "0", &[]);
    // Only the magnetometer's columns.
    let mag: String = std::fs::read_to_string(&drive)
        .unwrap()
        .lines()
        .map(|l| l.split(',').take(3).collect::<Vec<_>>().join(",") + "\n")
        .collect();
    let csv = dir.path().join("mag.csv");
    std::fs::write(&csv, mag).unwrap();
    let out = magfit(&["fit", csv.to_str().unwrap(), "--inclination", "68"]);
    let t = text(&out);
    assert!(out.status.success(), "{t}");
    assert!(
        t.contains("level turns (the samples lie on one plane)") && t.contains("no accelerometer"),
        "{t}"
    );
    no_tumbling(&t);
}

/// A compass turned 30° on a vehicle that drove level: the turns cannot see the yaw, the
/// known heading can; the deviation curve takes it out and `apply`'s heading follows the
/// reference.
#[test]
fn a_known_heading_gives_the_deviation_curve_and_apply_uses_it() {
    let dir = tempfile::tempdir().unwrap();
    let csv = simulate(dir.path(), "flat.csv", "1.5", "0", &["--misalignment", "0,0,30", "--seed", "5"]);
    let cal = dir.path().join("cal.json");
    let mut args = vec!["fit", &csv, "--heading-column", "ref_heading_deg", "-o", cal.to_str().unwrap()];
    args.extend_from_slice(&SITE);
    let out = magfit(&args);
    let t = text(&out);
    assert!(out.status.success(), "{t}");
    assert!(t.contains("deviation") && t.lines().filter(|l| l.starts_with("card ")).count() == 2, "{t}");
    let doc: Value = serde_json::from_str(&std::fs::read_to_string(&cal).unwrap()).unwrap();
    let d = &doc["deviation"];
    // A is the compass's yaw on the vehicle (and the distortion's own small turn).
    let a = d["coefficients_deg"][0].as_f64().unwrap();
    assert!((a + 30.0).abs() < 3.0, "A {a}");
    let (before, after) = (d["before_rms_deg"].as_f64().unwrap(), d["residual_rms_deg"].as_f64().unwrap());
    assert!(before > 25.0 && after < 2.0, "{before} → {after}");
    let out = magfit(&["apply", "--calibration", cal.to_str().unwrap(), &csv]);
    let lines: Vec<String> = String::from_utf8(out.stdout).unwrap().lines().map(String::from).collect();
    let head: Vec<&str> = lines[0].split(',').collect();
    let (h, r) = (
        head.iter().position(|c| *c == "heading_deg").unwrap(),
        head.iter().position(|c| *c == "ref_heading_deg").unwrap(),
    );
    let rms = (lines[1..]
        .iter()
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            let d = f[h].parse::<f64>().unwrap() - f[r].parse::<f64>().unwrap();
            ((d + 540.0).rem_euclid(360.0) - 180.0).powi(2)
        })
        .sum::<f64>()
        / (lines.len() - 1) as f64)
        .sqrt();
    assert!(rms < 2.0, "apply's heading {rms:.2}° RMS from the reference");
    // The 3-D path has no deviation curve, and says so.
    let imu = dir.path().join("imu.csv");
    magfit(&["simulate", "--accelerometer", "-n", "300", "-o", imu.to_str().unwrap()]);
    let out = magfit(&["fit", imu.to_str().unwrap(), "--heading-column", "ref_heading_deg"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out).contains("--heading-column"), "{}", text(&out));
}

/// A still vehicle at a known true yaw: the quick calibration's offsets within three of its
/// stated standard errors; a moving one is refused in one line.
#[test]
fn the_quick_calibration_finds_the_offsets_of_a_still_vehicle() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("still.csv");
    let truth = dir.path().join("truth.json");
    let mut args = vec![
        "simulate",
        "--drive",
        "0.0005",
        "--tilt",
        "1",
        "--offset",
        "5,-3,8",
        "-n",
        "200",
        "-o",
        csv.to_str().unwrap(),
        "--truth",
        truth.to_str().unwrap(),
    ];
    args.extend_from_slice(&SITE);
    assert!(magfit(&args).status.success());
    let t: Value = serde_json::from_str(&std::fs::read_to_string(&truth).unwrap()).unwrap();
    let declination = t["declination_deg"].as_f64().unwrap();
    let body = std::fs::read_to_string(&csv).unwrap();
    let magnetic: f64 = body.lines().nth(1).unwrap().split(',').nth(6).unwrap().parse().unwrap();
    let yaw = format!("{}", magnetic + declination);
    let csv = csv.to_str().unwrap();
    let mut args = vec!["quick", csv, "--yaw", &yaw, "--units", "uT", "--format", "json"];
    args.extend_from_slice(&SITE);
    let out = magfit(&args);
    assert!(out.status.success(), "{}", text(&out));
    let q: Value = serde_json::from_slice(&out.stdout).unwrap();
    for (k, want) in [5.0, -3.0, 8.0].iter().enumerate() {
        let (got, sd) = (q["offset"][k].as_f64().unwrap(), q["offset_sd"][k].as_f64().unwrap());
        assert!((got - want).abs() < 3.0 * sd + 0.05, "axis {k}: {got} ± {sd} against {want}");
    }
    // The yaw's ±2° is most of the horizontal offsets' error, nothing of the vertical's.
    assert!(q["offset_sd"][0].as_f64().unwrap() > 0.2 && q["offset_sd"][2].as_f64().unwrap() < 0.2, "{q}");

    // Turning: not still.
    let drive = dir.path().join("drive.csv");
    let mut args = vec!["simulate", "--drive", "1", "-n", "200", "-o", drive.to_str().unwrap()];
    args.extend_from_slice(&SITE);
    magfit(&args);
    let mut args = vec!["quick", drive.to_str().unwrap(), "--yaw", "0", "--units", "uT"];
    args.extend_from_slice(&SITE);
    let out = magfit(&args);
    assert_eq!(out.status.code(), Some(2));
    let t = text(&out);
    assert!(t.contains("needs the vehicle still") && t.lines().count() == 1, "{t}");
    // No site: no field to expect.
    let out = magfit(&["quick", csv, "--yaw", "0", "--units", "uT"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out).contains("--lat and --lon"), "{}", text(&out));
}

#[test]
fn a_gps_course_from_true_north_gives_the_deviation_with_the_declination_taken_off() {
    let dir = tempfile::tempdir().unwrap();
    // The compass turned 30° on the vehicle; the GPS course from true north with 1° of noise.
    let csv = simulate(
        dir.path(),
        "course.csv",
        "1.5",
        "0",
        &["--misalignment", "0,0,30", "--course-noise", "1", "--seed", "5"],
    );
    let deviation = |extra: &[&str]| -> Value {
        let mut args = vec!["fit", &csv, "--heading-column", "gps_course_deg", "--format", "json"];
        args.extend_from_slice(&SITE);
        args.extend_from_slice(extra);
        let out = magfit(&args);
        assert!(out.status.success(), "{}", text(&out));
        serde_json::from_slice::<Value>(&out.stdout).unwrap()["deviation"].clone()
    };
    let a = |d: &Value| d["coefficients_deg"][0].as_f64().unwrap();
    let magnetic = deviation(&["--heading-true"]);
    let as_given = deviation(&[]);
    // The compass's yaw on the vehicle, within 1° of −30°; without --heading-true it is off
    // by the site's declination (4.98° east at 52.51 N 13.33 E).
    assert!((a(&magnetic) + 30.0).abs() < 1.5, "{}", magnetic);
    assert!((a(&as_given) - a(&magnetic) - 4.98).abs() < 0.02, "{} {}", a(&as_given), a(&magnetic));
    // The residual: the compass's noise and the course's, each about 1–2°.
    assert!(magnetic["residual_rms_deg"].as_f64().unwrap() < 2.5, "{magnetic}");
    // A course from true north without a site is a one-line error.
    let out = magfit(&["fit", &csv, "--heading-column", "gps_course_deg", "--heading-true"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--lat --lon"));
}

/// A compass mounted upside down on a vehicle without an accelerometer: the level turns
/// cannot tell its z from the vehicle's down, the dip the readings show can. Without its
/// mounting it is rejected, the rotation to pass named; with `--mount ROLL_180` its heading
/// error is that of the same compass mounted upright, in `fit`'s deviation and `apply`'s heading.
#[test]
fn a_compass_mounted_upside_down_is_named_and_with_its_mounting_heads_as_an_upright_one() {
    let dir = tempfile::tempdir().unwrap();
    let only_mag = |name: &str, misalignment: &str| -> String {
        let drive = simulate(dir.path(), name, "1.5", "0", &["--misalignment", misalignment, "--seed", "5"]);
        let kept: String = std::fs::read_to_string(&drive)
            .unwrap()
            .lines()
            .map(|l| {
                let c: Vec<&str> = l.split(',').collect();
                format!("{},{},{},{}\n", c[0], c[1], c[2], c[6])
            })
            .collect();
        let csv = dir.path().join(format!("mag-{name}"));
        std::fs::write(&csv, kept).unwrap();
        csv.to_str().unwrap().to_string()
    };
    let (upright, upside_down) = (only_mag("upright.csv", "0,0,0"), only_mag("upside.csv", "180,0,0"));
    let fit = |csv: &str, extra: &[&str]| -> (Value, String) {
        let cal = format!("{csv}.json");
        let mut args = vec!["fit", csv, "--heading-column", "ref_heading_deg", "-o", &cal];
        args.extend_from_slice(&SITE);
        args.extend_from_slice(extra);
        let out = magfit(&args);
        (serde_json::from_str(&std::fs::read_to_string(&cal).unwrap()).unwrap(), text(&out))
    };
    let before = |doc: &Value| doc["deviation"]["before_rms_deg"].as_f64().unwrap();
    let (level, _) = fit(&upright, &[]);
    assert_eq!(level["verdict"], "accept", "{level}");
    let (mirrored, t) = fit(&upside_down, &[]);
    assert_eq!(mirrored["verdict"], "reject");
    assert!(
        t.contains("the compass is mounted the other way up") && t.contains("pass --mount ROLL_180"),
        "{t}"
    );
    assert!(before(&mirrored) > 45.0, "{}", before(&mirrored));
    let (mounted, t) = fit(&upside_down, &["--mount", "ROLL_180"]);
    assert_eq!(mounted["verdict"], "accept", "{t}");
    assert_eq!(mounted["planar"]["mount"]["name"], "ROLL_180");
    assert!(t.contains("down as --mount ROLL_180 has it"), "{t}");
    assert!(
        (before(&mounted) - before(&level)).abs() < 0.25,
        "{} against {}",
        before(&mounted),
        before(&level)
    );
    // apply takes the mounting from the calibration: the vehicle's heading, as upright.
    let heading_rms = |cal: &str, csv: &str| -> f64 {
        let out = magfit(&["apply", "--calibration", cal, csv]);
        let lines: Vec<String> = String::from_utf8(out.stdout).unwrap().lines().map(String::from).collect();
        let head: Vec<&str> = lines[0].split(',').collect();
        let at = |name: &str| head.iter().position(|c| *c == name).unwrap();
        let (h, r) = (at("heading_deg"), at("ref_heading_deg"));
        let sum: f64 = lines[1..]
            .iter()
            .map(|l| {
                let f: Vec<&str> = l.split(',').collect();
                let d = f[h].parse::<f64>().unwrap() - f[r].parse::<f64>().unwrap();
                ((d + 540.0).rem_euclid(360.0) - 180.0).powi(2)
            })
            .sum();
        (sum / (lines.len() - 1) as f64).sqrt()
    };
    let (a, b) = (
        heading_rms(&format!("{upright}.json"), &upright),
        heading_rms(&format!("{upside_down}.json"), &upside_down),
    );
    assert!(
        a < 3.0 && (a - b).abs() < 0.25,
        "apply's heading: upright {a:.2}°, upside down with --mount {b:.2}°"
    );
    // A name that is no rotation is the flag's error.
    let out = magfit(&["fit", &upright, "--mount", "ROLL_181"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out).contains("--mount: no rotation \"ROLL_181\""), "{}", text(&out));
}
