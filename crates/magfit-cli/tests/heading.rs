//! The accelerometer beside the magnetometer: its columns found, the alignment and the
//! dip from its still samples (against a simulated truth and on a real log), the heading
//! `apply` writes, and `--max-heading-error`.

use serde_json::Value;
use std::path::PathBuf;
use std::process::{Command, Output};

fn real(path: &str) -> String {
    let p: PathBuf = [env!("CARGO_MANIFEST_DIR"), "..", "..", "tests", "data", "real", path].iter().collect();
    p.to_str().unwrap().to_string()
}

fn magfit(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_magfit")).args(args).output().expect("magfit runs")
}

fn ok(out: &Output) -> String {
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout.clone()).unwrap()
}

fn angle_deg(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> f64 {
    // trace(A·Bᵀ)
    let t: f64 = (0..3).map(|i| (0..3).map(|j| a[i][j] * b[i][j]).sum::<f64>()).sum();
    ((t - 1.0) / 2.0).clamp(-1.0, 1.0).acos().to_degrees()
}

fn matrix(v: &Value) -> [[f64; 3]; 3] {
    std::array::from_fn(|i| std::array::from_fn(|j| v[i][j].as_f64().unwrap()))
}

const SITE: [&str; 6] = ["--lat", "52.51", "--lon", "13.33", "--date", "2025-06-01"];

/// A simulated IMU in Berlin, its magnetometer wired with x and y swapped and z
/// reversed, then turned by 3.6°: the axes are named, the rotation found within its 95 %
/// radius, the dip agrees with the model's inclination, and `apply`'s heading follows the
/// true one.
#[test]
fn a_simulated_misalignment_is_found_and_the_heading_follows_the_truth() {
    let dir = std::env::temp_dir().join(format!("magfit-heading-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (csv, truth, cal) = (dir.join("imu.csv"), dir.join("truth.json"), dir.join("cal.json"));
    let p = |p: &PathBuf| p.to_str().unwrap().to_string();
    ok(
        &magfit(
            &[
                &[
                    "simulate",
                    "--accelerometer",
                    "--axes",
                    "+y,+x,-z",
                    "--misalignment",
                    "2,-1,3",
                    "-n",
                    "600",
                ][..],
                &[
                    "--random-distortion",
                    "--noise",
                    "0.3",
                    "--seed",
                    "4",
                    "--truth",
                    &p(&truth),
                    "-o",
                    &p(&csv),
                ],
                &SITE[..],
            ]
            .concat(),
        ),
    );
    let fitted = ok(&magfit(&[&["fit", &p(&csv), "-o", &p(&cal)][..], &SITE[..]].concat()));
    assert!(fitted.contains("after the axes +y,+x,-z"), "{fitted}");
    assert!(fitted.contains("the model's 68.07° ± 0.20°: agrees"), "{fitted}");
    let doc: Value = serde_json::from_str(&std::fs::read_to_string(&cal).unwrap()).unwrap();
    let t: Value = serde_json::from_str(&std::fs::read_to_string(&truth).unwrap()).unwrap();
    let a = &doc["alignment"];
    assert_eq!(a["axes"], "+y,+x,-z");
    assert_eq!(doc["accelerometer"]["columns"], serde_json::json!(["ax", "ay", "az"]));
    // The calibration leaves a rotation of its own (the distortion's non-orthogonality):
    // the found alignment is within a few degrees of the wiring and turn.
    let error = angle_deg(&matrix(&a["matrix"]), &matrix(&t["misalignment"]));
    assert!(error < 3.0, "{error}° from the truth; {a}");
    assert!(a["uncertainty_deg"].as_f64().unwrap() < 1.0, "{a}");
    assert!((doc["dip_deg"].as_f64().unwrap() - 68.07).abs() < 0.5, "{doc}");
    assert!(doc["predicted_heading_error_deg"].as_f64().unwrap() < 1.0, "{doc}");
    // The firmwares' orientation parameters name the wiring; the C header carries the
    // whole rotation.
    let fw = |format: &str| ok(&magfit(&["fit", &p(&csv), "--format", format, "--units", "uT"]));
    assert!(fw("ardupilot").contains("\nCOMPASS_ORIENT,10\n"), "{}", fw("ardupilot"));
    assert!(fw("px4").contains("\n1\t1\tCAL_MAG0_ROT\t10\t6\n"), "{}", fw("px4"));
    assert!(fw("c").contains("static const float MAG_ALIGNMENT[3][3]"));
    // The heading apply writes, against the simulator's.
    let applied = ok(&magfit(&[&["apply", "--calibration", &p(&cal), &p(&csv)][..], &SITE[..]].concat()));
    let mut lines = applied.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| head.iter().position(|h| *h == name).unwrap();
    let (r, h, th) = (col("ref_heading_deg"), col("heading_deg"), col("true_heading_deg"));
    let declination = t["declination_deg"].as_f64().unwrap();
    let mut sum = 0.0;
    let mut n = 0.0;
    for line in lines {
        let f: Vec<f64> = line.split(',').map(|v| v.parse().unwrap_or(f64::NAN)).collect();
        let d = (f[h] - f[r] + 540.0).rem_euclid(360.0) - 180.0;
        if d.is_finite() {
            sum += d * d;
            n += 1.0;
        }
        assert!(((f[th] - f[h] - declination + 540.0).rem_euclid(360.0) - 180.0).abs() < 0.01);
    }
    let rms = (sum / n).sqrt();
    // The noise (0.3 of 50: 0.6 % per axis, 0.9° of heading at this dip) sets the floor.
    assert!(n > 590.0 && rms < 2.0, "heading {rms:.2}° RMS over {n} rows");
    let _ = std::fs::remove_dir_all(&dir);
}

/// CK-Explorer's log of an accelerometer and a magnetometer (Apache-2.0, place not
/// stated): the columns are found by name, the still poses give the alignment and the dip.
#[test]
fn a_real_log_with_an_accelerometer_names_the_alignment_and_the_dip() {
    let file = real("ck_explorer_accmag/acc_mag_log.csv");
    let doc: Value = serde_json::from_str(&ok(&magfit(&["fit", &file, "--format", "json"]))).unwrap();
    assert_eq!(doc["accelerometer"]["columns"], serde_json::json!(["ax", "ay", "az"]));
    assert!((doc["accelerometer"]["gravity"].as_f64().unwrap() - 1.0).abs() < 0.01, "in g");
    let a = &doc["alignment"];
    assert!(a["pairs"].as_u64().unwrap() > 1000, "{a}");
    assert!(a["uncertainty_deg"].as_f64().unwrap() < 2.0, "{a}");
    assert!(a["angle_deg"].as_f64().unwrap() < 3.0, "{a}");
    assert_eq!(a["axes"], "+x,+y,+z");
    // Without a site the dip is measured but not compared; the sign says the southern
    // hemisphere, or an accelerometer that reports gravity (its z reads −1 g face up).
    let dip = doc["dip_deg"].as_f64().unwrap();
    assert!((-25.0..-10.0).contains(&dip), "{dip}");
    assert!(doc.get("wmm").is_none());
    // The report shows the same.
    let dir = std::env::temp_dir().join(format!("magfit-heading-report-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let html = dir.join("r.html");
    ok(&magfit(&["report", &file, "-o", html.to_str().unwrap()]));
    let page = std::fs::read_to_string(&html).unwrap();
    assert!(
        page.contains("<table class=\"heading\">") && page.contains("<td class=\"l\">alignment</td>"),
        "{page}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn max_heading_error_rejects_over_its_limit_and_where_nothing_predicts_it() {
    let file = real("ck_explorer_accmag/acc_mag_log.csv");
    let out = magfit(&["judge", &file, "--inclination", "-18", "--max-heading-error", "0.01"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(1), "{text}");
    assert!(text.contains("is over --max-heading-error 0.01°"), "{text}");
    let out = magfit(&["judge", &file, "--inclination", "-18", "--max-heading-error", "5"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stdout));
    // No accelerometer: no heading error to hold to the limit.
    let plain = real("hamagure_set1/data-set_1.csv");
    let out = magfit(&["judge", &plain, "--max-heading-error", "5"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stdout).contains("no heading error can be predicted"));
    let bad = magfit(&["judge", &plain, "--max-heading-error", "0"]);
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--max-heading-error"));
}

#[test]
fn acc_columns_that_are_not_there_are_one_error_line() {
    let file = real("ck_explorer_accmag/acc_mag_log.csv");
    let out = magfit(&["fit", &file, "--acc-columns", "ax,ay,accz"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("no column named \"accz\""), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    let out = magfit(&["fit", &file, "--acc-columns", "1,2"]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("--acc-columns"));
}

/// `--sensor accel` on twelve still poses of an accelerometer with a known offset and
/// scale errors (written here, with noise from a fixed sequence): both recovered.
#[test]
fn an_accelerometer_is_calibrated_from_its_still_poses() {
    let dir = std::env::temp_dir().join(format!("magfit-accel-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("poses.csv");
    let (offset, scale) = ([0.25, -0.18, 0.31], [1.03, 0.98, 1.015]);
    let mut text = String::from("t,ax,ay,az\n");
    let mut k = 0u64;
    let mut noise = || {
        // A fixed, deterministic sequence in ±0.01 m/s².
        k = k.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((k >> 33) as f64 / (1u64 << 31) as f64 - 0.5) * 0.02
    };
    let poses = [
        (0.0f64, 0.0f64),
        (180.0, 0.0),
        (90.0, 0.0),
        (-90.0, 0.0),
        (0.0, 90.0),
        (0.0, -90.0),
        (45.0, 30.0),
        (-60.0, 120.0),
        (130.0, -45.0),
        (30.0, 200.0),
        (-120.0, 60.0),
        (75.0, -150.0),
    ];
    let mut t = 0.0;
    for (roll, pitch) in poses {
        let (r, p) = (roll.to_radians(), pitch.to_radians());
        // Specific force of a still sensor: g along "up" in its axes.
        let up = [-p.sin(), r.sin() * p.cos(), r.cos() * p.cos()];
        for _ in 0..60 {
            let a: Vec<f64> = (0..3).map(|i| 9.80665 * up[i] * scale[i] + offset[i] + noise()).collect();
            text += &format!("{t:.3},{:.5},{:.5},{:.5}\n", a[0], a[1], a[2]);
            t += 0.01;
        }
        // Turning to the next pose: not still.
        for _ in 0..30 {
            text += &format!("{t:.3},{:.5},{:.5},{:.5}\n", 3.0, 12.0, -4.0);
            t += 0.01;
        }
    }
    std::fs::write(&file, text).unwrap();
    let path = file.to_str().unwrap();
    let out = ok(&magfit(&["fit", path, "--sensor", "accel", "--format", "json"]));
    let doc: Value = serde_json::from_str(&out).unwrap();
    for i in 0..3 {
        assert!((doc["offset"][i].as_f64().unwrap() - offset[i]).abs() < 0.02, "{doc}");
        let gain = doc["matrix"][i][i].as_f64().unwrap();
        assert!((gain * scale[i] - 1.0).abs() < 0.005, "axis {i}: {gain} against {}", 1.0 / scale[i]);
    }
    assert_eq!(doc["field"].as_f64().unwrap(), 9.80665);
    let text = ok(&magfit(&["fit", path, "--sensor", "accel"]));
    assert!(text.contains("still samples in 12 poses, --sensor accel"), "{text}");
    // Five poses are too few.
    let five: String =
        std::fs::read_to_string(&file).unwrap().lines().take(1 + 5 * 90).collect::<Vec<_>>().join("\n");
    std::fs::write(&file, five + "\n").unwrap();
    let out = magfit(&["fit", path, "--sensor", "accel"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("5 still poses"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// CK-Explorer's log holds an accelerometer turned through still poses: calibrated in g.
#[test]
fn a_real_accelerometer_is_calibrated_from_its_still_poses() {
    let file = real("ck_explorer_accmag/acc_mag_log.csv");
    let doc: Value =
        serde_json::from_str(&ok(&magfit(&["fit", &file, "--sensor", "accel", "--format", "json"]))).unwrap();
    assert_eq!(doc["columns"], serde_json::json!(["ax", "ay", "az"]));
    assert_eq!(doc["field"].as_f64().unwrap(), 1.0, "in g");
    for i in 0..3 {
        assert!(doc["offset"][i].as_f64().unwrap().abs() < 0.1, "{doc}");
        assert!((doc["matrix"][i][i].as_f64().unwrap() - 1.0).abs() < 0.1, "{doc}");
    }
    assert_eq!(doc["sensor"], "accel");
    // The advice speaks of gravity, not of the Earth's field.
    let text = ok(&magfit(&["fit", &file, "--sensor", "accel"]));
    assert!(text.contains("no samples with gravity along") && text.contains("axis points up"), "{text}");
    assert!(!text.contains("Earth's field"), "{text}");
    // Applied, it calibrates the accelerometer's columns and writes no heading.
    let dir = std::env::temp_dir().join(format!("magfit-accel-real-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cal = dir.join("acc.json");
    ok(&magfit(&["fit", &file, "--sensor", "accel", "-o", cal.to_str().unwrap()]));
    let applied = ok(&magfit(&["apply", "--calibration", cal.to_str().unwrap(), &file]));
    assert_eq!(applied.lines().next(), Some("mx,my,mz,x,y,z,magnitude"));
    // Given to the magnetometer's fit, it calibrates the tilt; the document keeps it and
    // `apply` uses it.
    let (acc, mag) = (cal.to_str().unwrap(), dir.join("mag.json"));
    let doc: Value =
        serde_json::from_str(&ok(&magfit(&["fit", &file, "--acc-calibration", acc, "--format", "json"])))
            .unwrap();
    assert_eq!(doc["accelerometer"]["calibration"]["field"].as_f64(), Some(1.0), "{doc}");
    assert!(doc["alignment"]["uncertainty_deg"].as_f64().unwrap() < 2.0);
    ok(&magfit(&["fit", &file, "--acc-calibration", acc, "-o", mag.to_str().unwrap()]));
    let with = ok(&magfit(&["apply", "--calibration", mag.to_str().unwrap(), &file]));
    assert!(with.lines().next().unwrap().ends_with(",heading_deg"));
    // A magnetometer's calibration is not an accelerometer's; --sensor accel takes none.
    let wrong = magfit(&["fit", &file, "--acc-calibration", mag.to_str().unwrap()]);
    assert!(String::from_utf8_lossy(&wrong.stderr).contains("not an accelerometer's calibration"));
    let both = magfit(&["fit", &file, "--sensor", "accel", "--acc-calibration", acc]);
    assert!(String::from_utf8_lossy(&both.stderr).contains("leave out --acc-calibration"));
    let _ = std::fs::remove_dir_all(&dir);
}
