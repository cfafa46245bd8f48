//! Dirty real data: faults put into a clean real recording, and the real faults of the
//! BROAD magnet recordings, through the `magfit` binary.

use magfit::nalgebra::Vector3;
use serde_json::Value;
use std::path::PathBuf;
use std::process::Command;

fn real(path: &str) -> String {
    let p: PathBuf = [env!("CARGO_MANIFEST_DIR"), "..", "..", "tests", "data", "real", path].iter().collect();
    p.to_str().unwrap().to_string()
}

/// `magfit fit FILE --format json` and its exit code.
fn fit_json(file: &str, extra: &[&str]) -> Value {
    let out = Command::new(env!("CARGO_BIN_EXE_magfit"))
        .args(["fit", file, "--format", "json"])
        .args(extra)
        .output()
        .expect("magfit runs");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap()
}

fn text(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_magfit")).args(args).output().expect("magfit runs");
    String::from_utf8(out.stdout).unwrap()
}

fn calibration(v: &Value) -> magfit::Calibration {
    let f = |x: &Value| x.as_f64().unwrap();
    let offset = Vector3::from_iterator(v["offset"].as_array().unwrap().iter().map(f));
    let rows: Vec<f64> =
        v["matrix"].as_array().unwrap().iter().flat_map(|r| r.as_array().unwrap().iter().map(f)).collect();
    magfit::Calibration::new(offset, magfit::nalgebra::Matrix3::from_row_slice(&rows), f(&v["field"]))
        .unwrap()
}

/// ε of `c` against the sensor `reference` calibrates exactly.
fn epsilon(c: &magfit::Calibration, reference: &magfit::Calibration) -> f64 {
    magfit::vector_error(c, &magfit::Distortion::undone_by(reference))
}

fn write_csv(dir: &tempfile::TempDir, name: &str, samples: &[Vector3<f64>]) -> String {
    let path = dir.path().join(name);
    let mut s = String::from("x,y,z\n");
    for h in samples {
        s.push_str(&format!("{},{},{}\n", h.x, h.y, h.z));
    }
    std::fs::write(&path, s).unwrap();
    path.to_str().unwrap().to_string()
}

/// The table of the outlier issue, rerun on hamagure_set1: each fault is either fitted
/// round (ε against the clean fit ≤ 0.5 %) with the fault named, or rejected with the
/// fault as a reason; never accepted with the fault unnamed.
#[test]
fn faults_put_into_a_clean_real_recording_are_named() {
    let file = real("hamagure_set1/data-set_1.csv");
    let clean_json = fit_json(&file, &[]);
    let clean = calibration(&clean_json);
    let samples = magfit_io::input::read(&file, None).unwrap().points;
    let field = clean.field;
    let mut rng = magfit_lab::sim::Random::new(9);
    let mut zeros = samples.clone();
    for i in (17..3000).step_by(100) {
        zeros[i] = Vector3::zeros();
    }
    let mut shifted = samples.clone();
    for h in &mut shifted[2000..2300] {
        h.x += 0.3 * field;
    }
    let spikes = |share: usize, rng: &mut magfit_lab::sim::Random| {
        let mut s = samples.clone();
        for _ in 0..share {
            let i = (rng.uniform() * 3000.0) as usize;
            s[i] += rng.direction() * field * rng.range(2.0, 20.0);
        }
        s
    };
    let few = spikes(15, &mut rng);
    let many = spikes(60, &mut rng);
    let dir = tempfile::tempdir().unwrap();
    for (name, data, kinds) in [
        ("zeros.csv", &zeros, &["zeros"][..]),
        ("shifted.csv", &shifted, &["disturbance", "calibration_change"][..]),
        ("spikes15.csv", &few, &["spike"][..]),
        ("spikes60.csv", &many, &["spike", "disturbance"][..]),
    ] {
        let path = write_csv(&dir, name, data);
        let v = fit_json(&path, &[]);
        let found: Vec<&str> =
            v["outliers"]["kinds"].as_array().unwrap().iter().map(|k| k["kind"].as_str().unwrap()).collect();
        assert!(found.iter().any(|k| kinds.contains(k)), "{name}: found {found:?}");
        let e = epsilon(&calibration(&v), &clean);
        let accepted = v["verdict"] == "accept";
        if accepted {
            assert!(e <= 0.005, "{name}: accepted with ε {e:.4} against the clean fit");
        } else {
            let reasons = v["reasons"].to_string();
            assert!(
                reasons.contains("calibration changed") || reasons.contains("left out"),
                "{name}: {reasons}"
            );
        }
        // The text output says it, one line per kind.
        let t = text(&["fit", &path]);
        assert!(t.lines().any(|l| l.starts_with("outliers ") && l.contains("left out")), "{name}: {t}");
    }
}

/// The sensor passes a magnet: the samples more than 10 % off the field are found, and
/// the calibration is that of the undisturbed samples.
#[test]
fn broad_30_disturbed_samples_are_found_and_left_out() {
    let file = real("broad_30_stationary_magnet_C/mag.csv");
    let v = fit_json(&file, &[]);
    assert_eq!(v["columns"], serde_json::json!(["mx_uT", "my_uT", "mz_uT"]));
    assert_eq!(v["verdict"], "accept");
    let samples = magfit_io::input::read(&file, None).unwrap().points;
    // As the data set's provenance counts them: |m − c| more than 10 % from 43.9 µT.
    let centre = Vector3::new(0.1192, -0.0991, 0.2388);
    let disturbed: Vec<usize> =
        (0..samples.len()).filter(|&i| ((samples[i] - centre).norm() / 43.9 - 1.0).abs() > 0.1).collect();
    assert!(disturbed.len() > 120);
    let mut dropped = vec![false; samples.len()];
    for k in v["outliers"]["kinds"].as_array().unwrap() {
        for r in k["ranges"].as_array().unwrap() {
            let (a, b) = (r[0].as_u64().unwrap() as usize, r[1].as_u64().unwrap() as usize);
            dropped[a..b].fill(true);
        }
    }
    let found = disturbed.iter().filter(|&&i| dropped[i]).count();
    assert!(found as f64 >= 0.95 * disturbed.len() as f64, "{found} of {}", disturbed.len());
    assert!(v["outliers"]["fraction"].as_f64().unwrap() < 0.01);
    // The undisturbed samples: all but those and their 100 neighbours on either side.
    let mut near = vec![false; samples.len()];
    for &i in &disturbed {
        near[i.saturating_sub(100)..(i + 101).min(samples.len())].fill(true);
    }
    let undisturbed: Vec<_> = (0..samples.len()).filter(|&i| !near[i]).map(|i| samples[i]).collect();
    // Fitted as the pipeline fits a file with a time column: each rest thinned.
    let text = std::fs::read_to_string(&file).unwrap();
    let times: Vec<f64> =
        text.lines().skip(1).map(|l| l.split(',').next().unwrap().parse().unwrap()).collect();
    let times: Vec<f64> = (0..samples.len()).filter(|&i| !near[i]).map(|i| times[i]).collect();
    let plain = magfit::Options { robust: false, ..Default::default() };
    let truth = *magfit::pipeline::calibrate_timed(undisturbed, &times, &plain).calibration().unwrap();
    let got = calibration(&v);
    let moved = (got.offset - truth.offset).norm() / truth.field;
    assert!(moved < 0.002, "offset {moved:.5} of the field from the undisturbed samples' fit");
    assert!(epsilon(&got, &truth) < 0.002, "ε {:.5}", epsilon(&got, &truth));
    // Fitting every sample is further off: the disturbance mattered.
    let plain = calibration(&fit_json(&file, &["--keep-outliers"]));
    assert!((plain.offset - truth.offset).norm() / truth.field > 2.0 * moved);
}

/// A magnet attached beside the sensor for the middle of the recording: one calibration
/// cannot serve it, and the change is reported with its samples (t ≈ 38–95 s).
#[test]
fn broad_32_change_of_calibration_is_reported_and_rejected() {
    let file = real("broad_32_attached_magnet_1cm/mag.csv");
    let v = fit_json(&file, &[]);
    assert_eq!(v["verdict"], "reject");
    let change = v["outliers"]["kinds"]
        .as_array()
        .unwrap()
        .iter()
        .find(|k| k["kind"] == "calibration_change")
        .expect("a calibration change");
    let r = &change["ranges"][0];
    let rate = 285.714;
    let (t0, t1) = (r[0].as_f64().unwrap() / rate, r[1].as_f64().unwrap() / rate);
    assert!((36.0..41.0).contains(&t0) && (92.0..98.0).contains(&t1), "{t0:.1}–{t1:.1} s");
    // With its time, read from the file's t_s column.
    let times = &change["times"][0];
    assert!((times[0].as_f64().unwrap() - t0).abs() < 0.01 && (times[1].as_f64().unwrap() - t1).abs() < 0.01);
    assert!(change["description"].as_str().unwrap().contains("(t_s 38."), "{}", change["description"]);
    assert!(v["reasons"].to_string().contains("the calibration changed during the recording"));
    // Judged as a whole file too.
    let out = Command::new(env!("CARGO_BIN_EXE_magfit")).args(["judge", &file]).output().unwrap();
    assert_eq!(out.status.code(), Some(1));
}

/// No false alarms on the clean bundled sets: under 1 % left out and the calibration
/// unchanged, or the faults that are there named with their samples.
#[test]
fn clean_real_sets_lose_nothing_or_name_what_they_hold() {
    // (file, samples the set really holds that do not fit: its own note)
    let sets: [(&str, &[(u64, u64)]); 7] = [
        ("ck_explorer_accmag/acc_mag_log.csv", &[]),
        ("qmc5883l_tomisuarez/noisy_raw_data.csv", &[]),
        ("wagonwheel_example/data.csv", &[]),
        ("bazhin_mag_out/mag_out.txt", &[]),
        // The last 45 samples read |B| 10.8 % high: the board was set down near something.
        ("hamagure_set1/data-set_1.csv", &[(2955, 3000)]),
        // 147 samples at +4.3 % while the residual elsewhere is ±1.5 %.
        ("hamagure_set2/data-set_2.csv", &[(3035, 3182)]),
        // A vehicle: the first 97 samples 9.3 % high (the engine starting).
        ("caribou_timspi/imu_gnss_data.csv", &[(0, 99)]),
    ];
    for (file, holds) in sets {
        let path = real(file);
        let robust = fit_json(&path, &[]);
        let plain = fit_json(&path, &["--keep-outliers"]);
        let out = &robust["outliers"];
        let ranges: Vec<(u64, u64)> = out["kinds"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|k| k["kind"] != "spike")
            .flat_map(|k| {
                k["ranges"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|r| (r[0].as_u64().unwrap(), r[1].as_u64().unwrap()))
            })
            .collect();
        assert_eq!(ranges, holds, "{file}");
        let spikes: u64 = out["kinds"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|k| k["kind"] == "spike")
            .map(|k| k["count"].as_u64().unwrap())
            .sum();
        let total = robust["samples"].as_u64().unwrap() + out["count"].as_u64().unwrap();
        assert!(spikes * 200 < total, "{file}: {spikes} spikes of {total}");
        if holds.is_empty() {
            assert!(out["fraction"].as_f64().unwrap() < 0.01, "{file}");
            let (a, b) = (calibration(&robust), calibration(&plain));
            assert!(
                (a.offset - b.offset).norm() / b.field < 0.002,
                "{file}: {:?} vs {:?}",
                a.offset,
                b.offset
            );
        }
    }
}

/// `magfit clean` writes the rows the fit used, as read; `--flag` every row with the kind.
#[test]
fn clean_writes_the_inliers_as_read_and_flags_the_rest() {
    let file = real("broad_30_stationary_magnet_C/mag.csv");
    let dir = tempfile::tempdir().unwrap();
    let cleaned = dir.path().join("cleaned.csv");
    let out = Command::new(env!("CARGO_BIN_EXE_magfit"))
        .args(["clean", &file, "-o", cleaned.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("disturbed stretch") && stderr.contains("samples left out"), "{stderr}");
    let original = std::fs::read_to_string(&file).unwrap();
    let text = std::fs::read_to_string(&cleaned).unwrap();
    let v = fit_json(&file, &[]);
    let dropped = v["outliers"]["count"].as_u64().unwrap() as usize;
    // Header and rows as read, time column included; the rest left out.
    assert_eq!(text.lines().next(), original.lines().next());
    assert_eq!(text.lines().count(), original.lines().count() - dropped);
    assert!(text.lines().all(|l| original.contains(l)));
    // What is left fits to the robust fit's calibration, with nothing more to leave out.
    let again = fit_json(cleaned.to_str().unwrap(), &["--keep-outliers"]);
    let (a, b) = (calibration(&again), calibration(&v));
    // The same optimum, to the refinement's step tolerance (1e-7 of the field).
    let gap = ((a.offset - b.offset).norm() / b.field).max((a.matrix - b.matrix).amax());
    assert!(gap < 1e-6, "{gap:e}");

    let flagged = text_of(&["clean", &file, "--flag"]);
    let mut lines = flagged.lines();
    assert_eq!(lines.next(), Some("t_s,mx_uT,my_uT,mz_uT,outlier"));
    let kinds: Vec<&str> = lines.map(|l| l.rsplit(',').next().unwrap()).collect();
    assert_eq!(kinds.len(), original.lines().count() - 1);
    assert_eq!(kinds.iter().filter(|k| !k.is_empty()).count(), dropped);
    assert!(kinds.contains(&"disturbance"));
}

fn text_of(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_magfit")).args(args).output().expect("magfit runs");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout).unwrap()
}

/// The simulator's faults, marked in its truth file, are what `magfit fit` leaves out.
#[test]
fn simulated_faults_are_marked_in_the_truth_and_found() {
    let dir = tempfile::tempdir().unwrap();
    let (data, truth) = (dir.path().join("w.csv"), dir.path().join("truth.json"));
    let out = Command::new(env!("CARGO_BIN_EXE_magfit"))
        .args(["simulate", "--coverage", "walk", "--random-distortion", "--seed", "4", "-n", "3000"])
        .args(["--outliers", "0.03", "--glitch", "zeros", "--glitch-share", "0.01"])
        .args([
            "--disturbance",
            "1500:250:0.2",
            "-o",
            data.to_str().unwrap(),
            "--truth",
            truth.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let t: Value = serde_json::from_str(&std::fs::read_to_string(&truth).unwrap()).unwrap();
    let mut bad = vec![false; 3000];
    for r in t["bad"].as_array().unwrap() {
        bad[r[0].as_u64().unwrap() as usize..r[1].as_u64().unwrap() as usize].fill(true);
    }
    assert_eq!(bad.iter().filter(|&&b| b).count(), 90 + 30 + 250);
    let v = fit_json(data.to_str().unwrap(), &[]);
    let mut dropped = vec![false; 3000];
    for k in v["outliers"]["kinds"].as_array().unwrap() {
        for r in k["ranges"].as_array().unwrap() {
            dropped[r[0].as_u64().unwrap() as usize..r[1].as_u64().unwrap() as usize].fill(true);
        }
    }
    let hits = bad.iter().zip(&dropped).filter(|(&b, &d)| b && d).count() as f64;
    let (precision, recall) = (hits / dropped.iter().filter(|&&d| d).count() as f64, hits / 370.0);
    assert!(precision >= 0.9 && recall >= 0.9, "precision {precision:.3} recall {recall:.3}");
    let truth_cal: magfit::Calibration = serde_json::from_value(t["calibration"].clone()).unwrap();
    assert!(epsilon(&calibration(&v), &truth_cal) < 0.005);
    // A malformed fault is one line and exit 2.
    let out = Command::new(env!("CARGO_BIN_EXE_magfit"))
        .args(["simulate", "--disturbance", "10:20"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains("--disturbance: expected START:LEN:SIZE"), "{err}");
}

/// Real sets with one and two axes clipped at several percentiles, as a sensor whose range
/// is too small clips them: each clip is named in the text and the JSON (its axis, its
/// limit, the readings beside it), and each accepted fit stays within 1 % of the fit of
/// the unclipped set (docs/robust.md, "Clipped axes", has the 128 cases of
/// `clipped_sets`).
#[test]
fn clipped_real_sets_are_named_and_stay_near_the_unclipped_fit() {
    let dir = tempfile::tempdir().unwrap();
    for set in ["qmc5883l_tomisuarez/noisy_raw_data.csv", "ck_explorer_accmag/acc_mag_log.csv"] {
        let file = real(set);
        let unclipped = calibration(&fit_json(&file, &[]));
        let samples = magfit_io::input::read(&file, None).unwrap().points;
        for (axes, percentile) in [(&[1usize][..], 90), (&[2], 95), (&[1], 99), (&[0, 2], 95)] {
            let mut clipped = samples.clone();
            let mut limits = Vec::new();
            for &a in axes {
                let mut v: Vec<f64> = samples.iter().map(|s| s[a]).collect();
                v.sort_by(f64::total_cmp);
                let limit = v[(v.len() - 1) * percentile / 100];
                clipped.iter_mut().for_each(|s| s[a] = s[a].min(limit));
                limits.push((a, limit));
            }
            let name = format!("clipped_{}_{percentile}.csv", axes.len());
            let path = write_csv(&dir, &name, &clipped);
            let json = fit_json(&path, &[]);
            let case = format!("{set} {axes:?} p{percentile}");
            for (a, limit) in limits {
                let axis = ["x", "y", "z"][a];
                let kind = json["outliers"]["kinds"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .find(|k| k["kind"] == "saturated" && k["axis"] == axis)
                    .unwrap_or_else(|| panic!("{case}: {axis} not named: {}", json["outliers"]));
                assert_eq!(kind["limits"], serde_json::json!([limit]), "{case}");
                let pinned = clipped.iter().filter(|s| s[a] == limit).count() as u64;
                let beside = kind["beside"].as_u64().unwrap_or(0);
                assert_eq!(kind["count"].as_u64().unwrap() - beside, pinned, "{case}");
                let reasons = json["reasons"].to_string();
                assert!(
                    reasons.contains(&format!("{axis} saturates at {limit:+} in {pinned} samples")),
                    "{case}: {reasons}"
                );
            }
            if json["verdict"] == "accept" {
                let eps = epsilon(&calibration(&json), &unclipped);
                assert!(eps <= 0.01, "{case}: accepted {:.2} % off the unclipped fit", eps * 100.0);
            }
        }
    }
}

/// A clip on a recording whose residual is not only noise: the fit moves with the
/// directions it is given, and the prediction adds what a further clip extrapolates to
/// (`judge::clip`). A simulated walk with a misfit of 2 % of the field (`--misfit`), y
/// clipped at its 80th percentile, is fitted 2.85 % off the truth; the statistical
/// prediction alone says 0.97 % and accepted it. The same walk without the misfit,
/// clipped at its 90th percentile, keeps a small extrapolation and is accepted close to
/// the truth.
#[test]
fn a_clip_the_fit_moves_with_is_counted_in_the_prediction() {
    let dir = tempfile::tempdir().unwrap();
    for (misfit, percentile, accept) in [("0.02", 80, false), ("0", 90, true)] {
        let (data, truth) = (dir.path().join("walk.csv"), dir.path().join("truth.json"));
        let out = Command::new(env!("CARGO_BIN_EXE_magfit"))
            .args(["simulate", "-n", "5000", "--coverage", "walk", "--random-distortion", "--seed", "6"])
            .args(["--noise", "0.3", "--misfit", misfit, "-o", data.to_str().unwrap()])
            .args(["--truth", truth.to_str().unwrap()])
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let truth: Value = serde_json::from_str(&std::fs::read_to_string(&truth).unwrap()).unwrap();
        let truth = calibration(&truth["calibration"]);
        let mut samples = magfit_io::input::read(data.to_str().unwrap(), None).unwrap().points;
        let mut y: Vec<f64> = samples.iter().map(|s| s.y).collect();
        y.sort_by(f64::total_cmp);
        let limit = y[(y.len() - 1) * percentile / 100];
        samples.iter_mut().for_each(|s| s.y = s.y.min(limit));
        let json = fit_json(&write_csv(&dir, "clipped.csv", &samples), &[]);
        let case = format!("misfit {misfit}, y clipped at p{percentile}");
        let eps = epsilon(&calibration(&json), &truth);
        let clip = &json["clip_extrapolation"];
        assert_eq!(clip["axis"], 1, "{case}: {clip}");
        let extrapolated = clip["error"].as_f64().unwrap();
        assert!(json["predicted_error"].as_f64().unwrap() >= extrapolated, "{case}");
        if accept {
            assert_eq!(json["verdict"], "accept", "{case}: {}", json["reasons"]);
            assert!(eps < 0.005 && extrapolated < 0.003, "{case}: ε {eps}, extrapolated {extrapolated}");
        } else {
            assert!(eps > 0.02, "{case}: the clipped fit is {:.2} % off the truth", eps * 100.0);
            assert_eq!(json["verdict"], "reject", "{case}: {}", json["reasons"]);
            assert!(extrapolated > 0.01, "{case}: {clip}");
            let reasons = json["reasons"].to_string();
            assert!(reasons.contains("the y axis's clip cuts off"), "{case}: {reasons}");
            assert!(reasons.contains("lower the gain"), "{case}: {reasons}");
        }
    }
}
