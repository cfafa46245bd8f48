//! The `magfit` binary end to end: real data, bad input, and the round trips.

use serde_json::Value;
use std::io::Write;
use std::path::PathBuf;
use std::process::{Command, Output, Stdio};

fn magfit(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_magfit")).args(args).output().expect("magfit runs")
}

fn magfit_stdin(args: &[&str], input: &[u8]) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_magfit"))
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("magfit runs");
    child.stdin.take().unwrap().write_all(input).unwrap();
    child.wait_with_output().unwrap()
}

fn real(path: &str) -> String {
    let p: PathBuf = [env!("CARGO_MANIFEST_DIR"), "..", "..", "tests", "data", "real", path].iter().collect();
    p.to_str().unwrap().to_string()
}

fn json(out: &Output) -> Value {
    assert!(out.status.success(), "stderr: {}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).expect("valid JSON")
}

fn floats(v: &Value) -> Vec<f64> {
    match v {
        Value::Array(a) => a.iter().flat_map(floats).collect(),
        Value::Number(n) => vec![n.as_f64().unwrap()],
        _ => panic!("not numeric: {v}"),
    }
}

/// `../shared/docs/reference-results.md`: the closed-form Li–Griffiths fit on every
/// sample of each real data set (the same numbers as Magneto 1.4).
struct Reference {
    file: &'static str,
    columns: Option<&'static str>,
    samples: u64,
    offset: [f64; 3],
    field: f64,
    spread_percent: f64,
    matrix: [f64; 9],
}

const REFERENCES: [Reference; 7] = [
    Reference {
        file: "qmc5883l_tomisuarez/noisy_raw_data.csv",
        columns: None,
        samples: 22743,
        offset: [6136.14, 237.916, 3448.18],
        field: 1077.27,
        spread_percent: 6.64,
        matrix: [
            1.039683, -0.022721, -0.002455, -0.022721, 1.390207, -0.044487, -0.002455, -0.044487, 0.693543,
        ],
    },
    Reference {
        file: "ck_explorer_accmag/acc_mag_log.csv",
        columns: None,
        samples: 12000,
        offset: [0.148105, 0.38922, -0.0588699],
        field: 0.308486,
        spread_percent: 1.25,
        matrix: [
            0.975727, -0.019586, -0.032579, -0.019586, 1.024865, -0.000870, -0.032579, -0.000870, 1.001485,
        ],
    },
    Reference {
        file: "hamagure_set1/data-set_1.csv",
        columns: None,
        samples: 3000,
        offset: [-0.248569, 0.266955, -0.67475],
        field: 0.412261,
        spread_percent: 2.65,
        matrix: [1.016514, 0.025200, 0.001717, 0.025200, 1.055698, 0.011998, 0.001717, 0.011998, 0.932542],
    },
    Reference {
        file: "hamagure_set2/data-set_2.csv",
        columns: None,
        samples: 9765,
        offset: [-0.00528231, 0.0122231, -0.0757379],
        field: 0.463566,
        spread_percent: 0.82,
        matrix: [0.961442, 0.015177, 0.013434, 0.015177, 1.011933, -0.003006, 0.013434, -0.003006, 1.028281],
    },
    Reference {
        file: "caribou_timspi/imu_gnss_data.csv",
        columns: None,
        samples: 1252,
        offset: [-334.933, -66.9353, 253.36],
        field: 300.906,
        spread_percent: 2.32,
        matrix: [
            1.003763, 0.014955, -0.014919, 0.014955, 0.996090, -0.053440, -0.014919, -0.053440, 1.003452,
        ],
    },
    Reference {
        file: "wagonwheel_example/data.csv",
        columns: Some("2,3,4"),
        samples: 1139,
        offset: [85.3795, -87.3993, -104.031],
        field: 336.595,
        spread_percent: 2.41,
        matrix: [0.923357, 0.014391, 0.022816, 0.014391, 1.008535, 0.022901, 0.022816, 0.022901, 1.075146],
    },
    Reference {
        file: "bazhin_mag_out/mag_out.txt",
        columns: None,
        samples: 347,
        offset: [-68.1069, 82.8485, -133.43],
        field: 173.711,
        spread_percent: 2.06,
        matrix: [1.016050, 0.004194, -0.001286, 0.004194, 0.954454, 0.054544, -0.001286, 0.054544, 1.034307],
    },
];

fn fit_json(r: &Reference, extra: &[&str]) -> Value {
    let file = real(r.file);
    let mut args = vec!["fit", file.as_str(), "--format", "json"];
    if let Some(c) = r.columns {
        args.extend(["--columns", c]);
    }
    args.extend(extra);
    json(&magfit(&args))
}

#[test]
fn closed_form_reproduces_the_reference_fits() {
    for r in &REFERENCES {
        // The references fitted every sample.
        let v =
            fit_json(r, &["--model", "ellipsoid", "--no-refine", "--no-noise-correction", "--keep-outliers"]);
        assert_eq!(v["samples"].as_u64(), Some(r.samples), "{}", r.file);
        assert_eq!(v["refined"], Value::Bool(false));
        let field = v["field"].as_f64().unwrap();
        // The reference prints six significant digits.
        assert!((field / r.field - 1.0).abs() < 5e-6, "{}: field {field}", r.file);
        for (got, want) in floats(&v["offset"]).iter().zip(r.offset) {
            let printed = 5e-6 * want.abs();
            assert!((got - want).abs() <= 1e-5 * field + printed, "{}: offset {got} vs {want}", r.file);
        }
        for (got, want) in floats(&v["matrix"]).iter().zip(r.matrix) {
            assert!((got - want).abs() < 1e-4, "{}: matrix {got} vs {want}", r.file);
        }
        let spread = v["residual_rms"].as_f64().unwrap() * 100.0;
        assert!((spread - r.spread_percent).abs() < 0.006, "{}: spread {spread}", r.file);
    }
}

#[test]
fn refined_fit_spreads_no_more_than_the_closed_form() {
    let rms = |v: &Value| v["residual_rms"].as_f64().unwrap();
    for r in &REFERENCES {
        let closed = rms(&fit_json(r, &["--no-refine", "--no-noise-correction"]));
        let optimum = rms(&fit_json(r, &["--no-noise-correction"]));
        assert!(optimum <= closed * (1.0 + 1e-12), "{}: refined {optimum} > closed form {closed}", r.file);
        // The noise-corrected fit of the same samples is not the residual's minimum, but
        // lies next to it: the bias it removes is of order σ²/F², a small share of σ/F.
        let plain = fit_json(r, &["--no-noise-correction", "--keep-outliers"]);
        if plain["refined"] == Value::Bool(false) {
            continue; // refused on too little of the sphere: no optimum to compare with
        }
        let optimum = rms(&plain);
        let corrected = rms(&fit_json(r, &["--keep-outliers"]));
        assert!(
            corrected >= optimum * (1.0 - 1e-12) && corrected <= optimum * 1.01,
            "{}: corrected {corrected} against the optimum's {optimum}",
            r.file
        );
    }
    // About half the sphere: the refinement runs off and is refused, with a reason.
    let half = fit_json(&REFERENCES[3], &[]);
    assert_eq!(half["refined"], Value::Bool(false));
    assert!(half["warnings"][0].as_str().unwrap().contains("too little of the sphere"));
}

/// Run `fit` on `text` written to a file and return (exit code, stderr).
fn fit_text(name: &str, text: &[u8], extra: &[&str]) -> (i32, String) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(name);
    std::fs::write(&path, text).unwrap();
    let mut args = vec!["fit", path.to_str().unwrap()];
    args.extend(extra);
    let out = magfit(&args);
    let stderr = String::from_utf8(out.stderr).unwrap();
    (out.status.code().unwrap(), stderr.replace(path.to_str().unwrap(), name))
}

fn sphere_csv(n: usize) -> String {
    let mut s = String::from("x,y,z\n");
    for (i, u) in magfit::sphere_grid(n).iter().enumerate() {
        // Quantised like a real sensor, so lines differ.
        s.push_str(&format!(
            "{:.3},{:.3},{:.3}\n",
            100.0 * u.x + 5.0,
            100.0 * u.y - 3.0,
            100.0 * u.z + (i % 3) as f64 * 0.01
        ));
    }
    s
}

#[test]
fn bad_input_gets_exit_2_and_one_line() {
    let mut nonnumeric = sphere_csv(50);
    nonnumeric.push_str("1.0,oops,2.0\n");
    let mut nan = sphere_csv(50);
    nan.push_str("1.0,2.0,NaN\n");
    let mut inf = sphere_csv(50);
    inf.push_str("inf,2.0,1.0\n");
    let mut huge = sphere_csv(50);
    huge.push_str("1e300,1e300,-1e300\n");
    let identical = "x,y,z\n".to_string() + &"12,34,56\n".repeat(100);
    let cases: Vec<(&str, Vec<u8>, Vec<&str>, &str)> = vec![
        ("empty.csv", vec![], vec![], "empty.csv: empty file, no samples"),
        ("header.csv", b"x,y,z\n".to_vec(), vec![], "header.csv: header only, no samples"),
        (
            "few.csv",
            sphere_csv(8).into_bytes(),
            vec![],
            "few.csv: too few samples: the model needs at least 9, got 8",
        ),
        (
            "few4.csv",
            sphere_csv(3).into_bytes(),
            vec!["--model", "sphere"],
            "few4.csv: too few samples: the model needs at least 4, got 3",
        ),
        ("text.csv", nonnumeric.into_bytes(), vec![], "text.csv:52: column 2: 'oops' is not a number"),
        ("nan.csv", nan.into_bytes(), vec![], "nan.csv:52: column 3: value 'NaN' is not finite"),
        ("inf.csv", inf.into_bytes(), vec![], "inf.csv:52: column 1: value 'inf' is not finite"),
        ("huge.csv", huge.into_bytes(), vec![], "huge.csv:52: column 1: value 1e300 is out of range"),
        ("same.csv", identical.into_bytes(), vec![], "same.csv: all samples are the same point"),
        (
            "cols.csv",
            sphere_csv(20).into_bytes(),
            vec!["--columns", "x,y,w"],
            "cols.csv:1: no column named 'w'",
        ),
        ("utf.csv", b"x,y,z\n1,2,3\n\xff\xfe,1,2\n".to_vec(), vec![], "utf.csv:3: not valid UTF-8 text"),
    ];
    for (name, text, extra, expected) in cases {
        let (code, stderr) = fit_text(name, &text, &extra);
        assert_eq!(code, 2, "{name}: {stderr}");
        assert_eq!(stderr.lines().count(), 1, "{name}: {stderr}");
        assert!(stderr.starts_with("magfit: error: "), "{name}: {stderr}");
        assert!(stderr.contains(expected), "{name}: {stderr:?} lacks {expected:?}");
    }
    let out = magfit(&["fit", "/nonexistent/m.csv"]);
    assert_eq!(out.status.code(), Some(2));
    assert_eq!(String::from_utf8(out.stderr).unwrap(), "magfit: error: /nonexistent/m.csv: no such file\n");
}

#[test]
fn stdin_crlf_bom_and_semicolons() {
    let text = sphere_csv(200).replace(',', ";").replace('\n', "\r\n");
    let input = [b"\xef\xbb\xbf# a comment\r\n".as_slice(), text.as_bytes()].concat();
    let v = json(&magfit_stdin(&["fit", "-", "--format", "json"], &input));
    assert_eq!(v["source"], "<stdin>");
    assert_eq!(v["samples"], 200);
    let offset = floats(&v["offset"]);
    assert!((offset[0] - 5.0).abs() < 0.01 && (offset[1] + 3.0).abs() < 0.01, "{offset:?}");
    assert!((v["field"].as_f64().unwrap() - 100.0).abs() < 0.05);
}

#[test]
fn simulate_fit_apply_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    let p = |n: &str| dir.path().join(n).to_str().unwrap().to_string();
    let args = [
        "simulate",
        "--random-distortion",
        "--seed",
        "5",
        "--coverage",
        "walk",
        "-n",
        "3000",
        "--noise",
        "0.25",
    ];
    let a = magfit(&[&args[..], &["--truth", &p("truth.json"), "-o", &p("raw.csv")]].concat());
    assert!(a.status.success());
    // Deterministic for a seed.
    let again = magfit(&args);
    assert_eq!(std::fs::read(p("raw.csv")).unwrap(), again.stdout);

    let fit = magfit(&["fit", &p("raw.csv"), "-o", &p("cal.json")]);
    assert!(fit.status.success());
    let cal: Value = serde_json::from_str(&std::fs::read_to_string(p("cal.json")).unwrap()).unwrap();
    let truth: Value = serde_json::from_str(&std::fs::read_to_string(p("truth.json")).unwrap()).unwrap();
    let (got, want) = (floats(&cal["offset"]), floats(&truth["calibration"]["offset"]));
    for (g, w) in got.iter().zip(&want) {
        assert!((g - w).abs() < 0.05, "offset {got:?} vs truth {want:?}");
    }
    for (g, w) in floats(&cal["matrix"]).iter().zip(floats(&truth["calibration"]["matrix"])) {
        assert!((g - w).abs() < 2e-3, "matrix {g} vs truth {w}");
    }

    let applied = magfit(&["apply", "--calibration", &p("cal.json"), &p("raw.csv")]);
    assert!(applied.status.success());
    let text = String::from_utf8(applied.stdout).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("x,y,z,magnitude"));
    let field = cal["field"].as_f64().unwrap();
    let mags: Vec<f64> = lines.map(|l| l.rsplit(',').next().unwrap().parse().unwrap()).collect();
    assert_eq!(mags.len(), 3000);
    let mean = mags.iter().sum::<f64>() / 3000.0;
    assert!((mean / field - 1.0).abs() < 1e-3);

    std::fs::write(p("bad.json"), r#"{"offset":[0,0,0],"matrix":[[1,0,0],[0,-1,0],[0,0,1]],"field":1}"#)
        .unwrap();
    let bad = magfit(&["apply", "--calibration", &p("bad.json"), &p("raw.csv")]);
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8(bad.stderr).unwrap().contains("positive definite"));
}

#[test]
fn help_documents_exit_codes_and_examples() {
    for sub in ["fit", "apply", "judge", "live", "report", "simulate", "experiment", "evaluate", "tune-fuzzy"]
    {
        let out = magfit(&[sub, "--help"]);
        let text = String::from_utf8(out.stdout).unwrap();
        assert!(text.contains("Example:") || text.contains("Examples:"), "{sub}");
        assert!(text.contains("Exit codes: 0"), "{sub}");
    }
}

fn judge_json(file: &str, extra: &[&str]) -> (i32, Value) {
    let mut args = vec!["judge", file, "--format", "json"];
    args.extend(extra);
    let out = magfit(&args);
    let code = out.status.code().unwrap();
    let v = serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|_| panic!("{}", String::from_utf8_lossy(&out.stderr)));
    (code, v)
}

#[test]
fn judge_accepts_full_coverage_and_flags_half_a_sphere() {
    // The recordings that cover at least 90 % of the sphere are accepted when their
    // prediction is within the limit, and rejected for that alone when it is not.
    let (mut full, mut accepted) = (0, 0);
    for r in REFERENCES.iter() {
        let file = real(r.file);
        let mut extra = vec![];
        if let Some(c) = r.columns {
            extra.extend(["--columns", c]);
        }
        let (code, v) = judge_json(&file, &extra);
        if v["overall"]["coverage"].as_f64().unwrap() < 0.9 {
            continue;
        }
        full += 1;
        assert_eq!(v["windows"], Value::Array(vec![]));
        let p = &v["overall"]["prediction"];
        let part = |k: &str| p[k].as_f64().unwrap();
        // The prediction is the 80 % point of the largest part's spread (1–1.27× its RMS)
        // with what may remain of the noise's bias.
        let largest = part("independent").max(part("consecutive")).max(part("directional"));
        let spread = (part("error").powi(2) - part("bias").powi(2)).sqrt();
        assert!(spread >= largest && spread <= 1.28 * largest, "{}: {p}", r.file);
        if part("error") <= 0.01 {
            accepted += 1;
            assert_eq!(code, 0, "{}: {}", r.file, v["overall"]["reasons"]);
            assert_eq!(v["overall"]["verdict"], "accept");
        } else {
            assert_eq!(v["overall"]["verdict"], "reject");
            let reasons = v["overall"]["reasons"].to_string();
            assert!(reasons.contains("exceeds the limit"), "{}: {reasons}", r.file);
        }
    }
    // hamagure_set1's 3000 samples predict 1.12 %: the 80 % point of a 0.93 % RMS.
    assert_eq!(accepted, 2, "qmc5883l and ck_explorer");
    assert_eq!(full, 3, "qmc5883l, ck_explorer and hamagure_set1 cover the sphere");
    // The 81 % of wagonwheel's 1139 samples hold a residual that varies from direction to
    // direction (lag-1 autocorrelation 0.95; its halves' fits differ from the whole's by
    // 4.4 and 1.1 %): the prediction counts each direction once, and says so.
    let (code, v) = judge_json(&real("wagonwheel_example/data.csv"), &[]);
    assert_eq!(code, 1);
    let reasons = v["overall"]["reasons"].to_string();
    assert!(reasons.contains("varies from direction to direction"), "{reasons}");
    let (code, v) = judge_json(&real("hamagure_set2/data-set_2.csv"), &[]);
    assert_eq!(code, 1);
    let o = &v["overall"];
    assert_eq!(o["verdict"], "reject");
    let missing = o["missing_directions"].as_array().unwrap();
    assert!(
        missing.iter().any(
            |m| m["direction"][2].as_f64().unwrap() > 0.8 && m["advice"].as_str().unwrap().contains("+z")
        ),
        "{missing:?}"
    );
    assert!(o["coverage"].as_f64().unwrap() < 0.5);
    for key in [
        "start",
        "end",
        "samples",
        "x_empty_bins",
        "x_norm",
        "y_span",
        "y_norm",
        "z_hull_volume",
        "z_norm",
        "fuzzy_error",
        "predicted_error",
        "coverage",
        "missing_directions",
        "verdict",
        "reasons",
    ] {
        assert!(o.get(key).is_some(), "missing {key}");
    }
    assert_eq!(o["start"], 0);
    assert_eq!(o["end"], 9765);
}

#[test]
fn judge_windows_and_paper_constants() {
    let (_, v) = judge_json(&real("hamagure_set1/data-set_1.csv"), &["--window", "1000"]);
    let w = v["windows"].as_array().unwrap();
    assert_eq!(w.len(), 3);
    assert_eq!(
        (w[1]["start"].as_u64(), w[1]["end"].as_u64(), w[1]["samples"].as_u64()),
        (Some(1000), Some(2000), Some(1000))
    );
    // The paper's constants fit its sensor (radius ≈ 92.5 units), not a log in gauss.
    let (_, p) = judge_json(&real("hamagure_set1/data-set_1.csv"), &["--paper-constants"]);
    let y = p["overall"]["y_span"].as_f64().unwrap();
    assert!((p["overall"]["y_norm"].as_f64().unwrap() - y / 555.0).abs() < 1e-12);
    // A tighter limit rejects what the default accepts.
    let (code, _) = judge_json(&real("hamagure_set1/data-set_1.csv"), &["--max-error", "0.0001"]);
    assert_eq!(code, 1);
}

#[test]
fn judge_takes_a_plane_for_level_turns_and_fit_reports_the_verdict() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("yaw.csv");
    let sim = magfit(&["simulate", "--coverage", "plane", "-n", "400", "-o", path.to_str().unwrap()]);
    assert!(sim.status.success());
    // Turned about one axis only: the level-turn calibration, judged in turns.
    let (_, v) = judge_json(path.to_str().unwrap(), &[]);
    assert_eq!(v["planar"]["chosen_by"], "planar data");
    assert!(v["predicted_heading_error_deg"].as_f64().unwrap() < 2.0, "{v}");
    let reasons = v["reasons"].to_string();
    assert!(reasons.contains("no accelerometer") && !reasons.contains("rotate"), "{reasons}");
    // From standard input (which cannot be read twice) the 3-D path's error stands.
    let csv = std::fs::read(&path).unwrap();
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_magfit"))
        .args(["fit", "-"])
        .stdin(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::io::Write::write_all(child.stdin.as_mut().unwrap(), &csv).unwrap();
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("--vehicle"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );

    let fit = fit_json(&REFERENCES[3], &[]);
    assert_eq!(fit["verdict"], "reject");
    assert!(fit["reasons"].as_array().unwrap().len() >= 2);
    let fit = fit_json(&REFERENCES[1], &[]);
    assert_eq!(fit["verdict"], "accept");
    assert!(fit["predicted_error"].as_f64().unwrap() < 0.01);
}

#[test]
fn experiment_writes_its_table_and_figure() {
    let dir = tempfile::tempdir().unwrap();
    let out = magfit(&["experiment", "--seed", "2", "--out", dir.path().to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("experiment.json")).unwrap()).unwrap();
    let groups = v["groups"].as_array().unwrap();
    assert_eq!(groups.len(), 15);
    let labels: Vec<u64> = groups.iter().map(|g| g["label"].as_u64().unwrap()).collect();
    let expected: Vec<u64> = (1..=15).map(|g| u64::from(g != 1 && g != 9)).collect();
    assert_eq!(labels, expected);
    let csv = std::fs::read_to_string(dir.path().join("experiment.csv")).unwrap();
    assert_eq!(csv.lines().count(), 16);
    let svg = std::fs::read_to_string(dir.path().join("fig5.svg")).unwrap();
    assert!(
        svg.starts_with("<svg") && svg.contains("information-based") && svg.trim_end().ends_with("</svg>")
    );
    // Deterministic for a seed.
    let again = magfit(&["experiment", "--seed", "2", "-o", dir.path().to_str().unwrap()]);
    assert_eq!(out.stdout, again.stdout);
}

#[test]
fn large_files_parse_in_blocks_with_exact_line_numbers() {
    // ~4 MB: several parallel blocks. Blank and comment lines sit inside later blocks.
    let mut text = String::from("# big\nx,y,z\n");
    let grid = magfit::sphere_grid(150_000);
    for (i, u) in grid.iter().enumerate() {
        if i % 10_000 == 5 {
            text.push_str("\n# a note\n");
        }
        text.push_str(&format!("{:.5},{:.5},{:.5}\n", 48.0 * u.x + 3.0, 48.0 * u.y, 48.0 * u.z - 1.0));
    }
    let dir = tempfile::tempdir().unwrap();
    let good = dir.path().join("big.csv");
    std::fs::write(&good, &text).unwrap();
    let v = json(&magfit(&["fit", good.to_str().unwrap(), "--format", "json"]));
    assert_eq!(v["samples"], 150_000);
    assert!((floats(&v["offset"])[0] - 3.0).abs() < 1e-3);

    // Break one value deep inside: the message names its exact line.
    let mut lines: Vec<&str> = text.lines().collect();
    let target = 123_457; // 1-based
    assert!(!lines[target - 1].starts_with('#') && !lines[target - 1].is_empty());
    let broken = lines[target - 1].replacen(',', ",x", 1);
    lines[target - 1] = &broken;
    let bad = dir.path().join("bad.csv");
    std::fs::write(&bad, lines.join("\n") + "\n").unwrap();
    let out = magfit(&["fit", bad.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8(out.stderr).unwrap();
    assert!(stderr.contains(&format!("bad.csv:{target}: column 2: 'x")), "{stderr}");
}

#[test]
fn windows_judged_on_every_core_equal_those_judged_on_one() {
    let file = real("hamagure_set1/data-set_1.csv");
    let out = magfit(&["judge", &file, "--window", "200", "--format", "json"]);
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    let samples = magfit_io::input::read(&file, None).unwrap().points;
    let options = magfit::Options { window: Some(200), ..magfit::Options::default() };
    let one_core = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    let alone = one_core.install(|| magfit::calibrate(samples, &options));
    let windows = v["windows"].as_array().unwrap();
    assert_eq!(windows.len(), 15);
    assert_eq!(windows.len(), alone.windows.len());
    for (w, j) in windows.iter().zip(&alone.windows) {
        let expected = serde_json::to_value(magfit_io::output::JudgementJson::new(j)).unwrap();
        assert_eq!(w, &expected);
    }
}

#[test]
fn colour_only_on_a_terminal_and_never_with_no_color() {
    let file = real("ck_explorer_accmag/acc_mag_log.csv");
    // Off a terminal: no escape codes, and no progress bars on standard error.
    let out = magfit(&["judge", &file]);
    assert!(!String::from_utf8_lossy(&out.stdout).contains('\x1b'));
    assert!(out.stderr.is_empty());
    let eval = magfit(&["evaluate", "--windows", "20"]);
    assert!(eval.status.success() && eval.stderr.is_empty());
    // On a terminal (`script` gives the command a pty): colour, unless NO_COLOR is set.
    if !std::path::Path::new("/usr/bin/script").exists() {
        eprintln!("script(1) not installed: terminal colour not checked");
        return;
    }
    let cmd = format!("{} judge {}", env!("CARGO_BIN_EXE_magfit"), file);
    let tty = |no_color: bool| {
        let mut c = Command::new("script");
        c.args(["-qc", &cmd, "/dev/null"]).env_remove("NO_COLOR");
        if no_color {
            c.env("NO_COLOR", "1");
        }
        String::from_utf8_lossy(&c.output().unwrap().stdout).into_owned()
    };
    assert!(tty(false).contains("\x1b[1;32mACCEPT\x1b[0m"));
    let plain = tty(true);
    assert!(plain.contains("ACCEPT") && !plain.contains('\x1b'));
}

#[test]
fn evaluate_on_the_bundled_real_recordings() {
    let dir = real("");
    let out = magfit(&["evaluate", "--real", &dir, "--per-recording", "60", "--format", "json"]);
    let v = json(&out);
    assert_eq!(v["source"], "real");
    let recordings = v["recordings"].as_array().unwrap();
    let used: Vec<&str> = recordings
        .iter()
        .filter(|r| r["used"] == Value::Bool(true))
        .map(|r| r["path"].as_str().unwrap())
        .collect();
    // The accepted recordings covering at least 70 % of the sphere; never the half sphere.
    assert_eq!(used.len(), 3, "{used:?}");
    assert!(used.iter().all(|p| !p.contains("hamagure_set2") && !p.contains("broad_32")), "{used:?}");
    let skipped = recordings.iter().find(|r| r["path"].as_str().unwrap().contains("hamagure_set2")).unwrap();
    assert_eq!(skipped["note"], "its own verdict is reject");
    assert_eq!(v["windows"].as_u64(), Some(180));
    let auc = |name: &str| {
        v["judges"].as_array().unwrap().iter().find(|j| j["judge"] == name).unwrap()["roc_auc"]
            .as_f64()
            .unwrap()
    };
    // Residuals taken as independent rank real windows worse than the prediction that
    // allows for their correlation (0.95 against 0.97 on these 180 windows).
    assert!(auc("information-based") > auc("independent residuals") + 0.02, "{}", v["judges"]);
    assert!(auc("information-based") > 0.9, "{}", v["judges"]);
    assert!(auc("half-log truths (ceiling)") > auc("information-based"));
    let verdict = &v["verdict"];
    assert!(verdict["bad_rejected"].as_f64().unwrap() > 0.9, "{verdict}");
    // Not a directory of recordings: one line naming it.
    let out = magfit(&["evaluate", "--real", &real("hamagure_set1/data-set_1.csv")]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("data-set_1.csv") && err.lines().count() == 1, "{err}");
}

#[test]
fn simulate_realistic_residuals_and_refuse_bad_ones() {
    let out = magfit(&[
        "simulate",
        "--coverage",
        "walk",
        "-n",
        "2000",
        "--correlation",
        "0.9",
        "--wander",
        "0.01",
        "--quantum",
        "0.1",
        "--seed",
        "4",
    ]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    let xs: Vec<f64> = text.lines().skip(1).map(|l| l.split(',').next().unwrap().parse().unwrap()).collect();
    assert_eq!(xs.len(), 2000);
    assert!(xs.iter().all(|x| ((x * 10.0).round() - x * 10.0).abs() < 1e-6), "counts of 0.1");
    for (flag, value) in
        [("--correlation", "1"), ("--misfit", "-0.1"), ("--wander", "0.9"), ("--wander-time", "0")]
    {
        let out = magfit(&["simulate", flag, value]);
        assert_eq!(out.status.code(), Some(2), "{flag} {value}");
        assert!(String::from_utf8_lossy(&out.stderr).contains(flag), "{flag}");
    }
}

#[test]
fn many_files_each_on_its_own_and_one_bad_file_does_not_stop_the_rest() {
    let (a, b) = (real("hamagure_set1/data-set_1.csv"), real("hamagure_set2/data-set_2.csv"));
    let out = magfit(&["judge", &a, "/no/such.csv", &b, "--format", "json-lines"]);
    assert_eq!(out.status.code(), Some(2));
    let lines: Vec<Value> =
        String::from_utf8(out.stdout).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(lines.len(), 3);
    assert_eq!(lines[1]["error"], "/no/such.csv: no such file");
    for (line, file) in [(&lines[0], &a), (&lines[2], &b)] {
        let single: Value =
            serde_json::from_slice(&magfit(&["judge", file, "--format", "json"]).stdout).unwrap();
        assert_eq!(line, &single);
        assert_eq!(line["source"], file.as_str());
    }
    // Without a failure: 1 when any verdict is reject (hamagure_set2), 0 when all accept.
    assert_eq!(magfit(&["judge", &a, &b]).status.code(), Some(1));
    let c = real("ck_explorer_accmag/acc_mag_log.csv");
    assert_eq!(magfit(&["judge", &c, &c]).status.code(), Some(0));
    let out = magfit(&["fit", &a, &b]);
    assert_eq!(out.status.code(), Some(0));
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("data-set_1.csv: 3000 samples") && text.contains("data-set_2.csv: 9765 samples"));
    let out = magfit(&["fit", &a, &b, "--format", "c"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("with several files"));
}

#[test]
fn judge_without_the_noise_correction_judges_the_plain_fit() {
    // `judge --no-noise-correction` is what other tools' fits are judged as: fit's plain
    // calibration (its prediction the same), counting no bias left.
    let file = real("wagonwheel_example/data.csv");
    // Its verdict is REJECT (exit 1): the JSON is written all the same.
    let out = |args: &[&str]| -> Value { serde_json::from_slice(&magfit(args).stdout).expect("valid JSON") };
    let plain = out(&["fit", &file, "--format", "json", "--no-noise-correction"]);
    let judged = out(&["judge", &file, "--format", "json", "--no-noise-correction"]);
    let default = out(&["judge", &file, "--format", "json"]);
    assert_eq!(judged["overall"]["prediction"], plain["prediction"]);
    assert_eq!(judged["overall"]["prediction"]["bias"].as_f64(), Some(0.0));
    let bias = default["overall"]["prediction"]["bias"].as_f64().unwrap();
    assert!(bias > 0.0, "by default the bias estimated is counted: {bias}");
}
