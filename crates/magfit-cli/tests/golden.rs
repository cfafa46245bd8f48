//! Every output of every bundled recording, byte for byte: `fit` and `judge` (text and
//! JSON, robust and every sample), `judge --window 200`, `apply`, `clean`, each firmware
//! format, the HTML report, and a simulated million samples. The stored outputs are in
//! tests/golden/; a change in any byte fails here, so a change of behaviour is always a
//! decision, never an accident.
//!
//! After a deliberate change of output, rewrite them (and review the diff):
//!
//! ```sh
//! MAGFIT_GOLDEN_WRITE=1 cargo test -p magfit-cli --test golden
//! ```
//!
//! Outputs up to 64 KiB are stored whole (`NAME.out`, which git diffs); larger ones as
//! their length and SHA-256 (`NAME.sha256`), with the actual output written to
//! `target/golden-actual/` when it differs.

use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};
use std::process::Command;

#[path = "common/recordings.rs"]
mod recordings;
use recordings::RECORDINGS;

const WHOLE_LIMIT: usize = 64 * 1024;

fn root() -> PathBuf {
    [env!("CARGO_MANIFEST_DIR"), "..", ".."].iter().collect::<PathBuf>().canonicalize().unwrap()
}

/// One command: a name for its stored output and its arguments (`{tmp}` is a scratch
/// folder, shared by the commands of one recording, in order).
struct Case {
    name: String,
    args: Vec<String>,
}

fn case(name: String, args: &[&str]) -> Case {
    Case { name, args: args.iter().map(|s| s.to_string()).collect() }
}

fn cases_of(recording: &str) -> Vec<Case> {
    let file = format!("tests/data/real/{recording}");
    let stem = recording.split('/').next().unwrap();
    let f = file.as_str();
    let n = |what: &str| format!("{stem}.{what}");
    let mut cases = vec![
        case(n("fit"), &["fit", f]),
        case(n("fit.json"), &["fit", f, "--format", "json"]),
        case(n("fit.keep.json"), &["fit", f, "--format", "json", "--keep-outliers"]),
        case(n("fit.auto.json"), &["fit", f, "--format", "json", "--model", "auto"]),
        case(n("judge"), &["judge", f]),
        case(n("judge.json"), &["judge", f, "--format", "json"]),
        case(n("judge.keep.json"), &["judge", f, "--format", "json", "--keep-outliers"]),
        case(n("judge.w200"), &["judge", f, "--window", "200"]),
        case(n("judge.w200.json"), &["judge", f, "--window", "200", "--format", "json"]),
        case(n("cal"), &["fit", f, "-o", "{tmp}/cal.json"]),
        case(n("cal.json"), &["cat", "{tmp}/cal.json"]),
        case(n("apply"), &["apply", "--calibration", "{tmp}/cal.json", f]),
        case(n("clean"), &["clean", f]),
        case(n("clean.flag"), &["clean", f, "--flag"]),
        case(n("report"), &["report", f, "-o", "{tmp}/report.html"]),
        case(n("report.html"), &["cat", "{tmp}/report.html"]),
    ];
    for format in ["c", "rust", "ardupilot", "px4", "ros"] {
        cases.push(case(n(&format!("format.{format}")), &["fit", f, "--units", "uT", "--format", format]));
    }
    cases
}

/// Runs `case` with `bin` in the repository's root: exit code, standard output, standard
/// error, as one byte string.
fn run(bin: &Path, case: &Case, tmp: &Path) -> Vec<u8> {
    let args: Vec<String> = case.args.iter().map(|a| a.replace("{tmp}", tmp.to_str().unwrap())).collect();
    if args[0] == "cat" {
        return std::fs::read(&args[1]).unwrap_or_else(|e| format!("cannot read: {e}\n").into_bytes());
    }
    let out = Command::new(bin).args(&args).current_dir(root()).output().expect("magfit runs");
    let mut bytes = format!("exit {}\n", out.status.code().unwrap_or(-1)).into_bytes();
    bytes.extend_from_slice(&out.stdout);
    bytes.extend_from_slice(b"\n--- stderr\n");
    bytes.extend_from_slice(&out.stderr);
    // The scratch folder's name differs from run to run.
    String::from_utf8_lossy(&bytes).replace(tmp.to_str().unwrap(), "{tmp}").into_bytes()
}

fn digest(bytes: &[u8]) -> String {
    let hash = Sha256::digest(bytes);
    let hex: String = hash.iter().map(|b| format!("{b:02x}")).collect();
    format!("{} {hex}\n", bytes.len())
}

/// Compares (or, with MAGFIT_GOLDEN_WRITE, stores) `actual` under `name`; the mismatch's
/// description, if any.
fn check(name: &str, actual: &[u8]) -> Option<String> {
    let dir = root().join("tests/golden");
    let whole = dir.join(format!("{name}.out"));
    let hashed = dir.join(format!("{name}.sha256"));
    if std::env::var_os("MAGFIT_GOLDEN_WRITE").is_some() {
        std::fs::create_dir_all(&dir).unwrap();
        let _ = std::fs::remove_file(&whole);
        let _ = std::fs::remove_file(&hashed);
        if actual.len() <= WHOLE_LIMIT {
            std::fs::write(&whole, actual).unwrap();
        } else {
            std::fs::write(&hashed, digest(actual)).unwrap();
        }
        return None;
    }
    let same = match (std::fs::read(&whole), std::fs::read_to_string(&hashed)) {
        (Ok(stored), _) => stored == actual,
        (_, Ok(stored)) => stored == digest(actual),
        _ => return Some(format!("{name}: no stored output in {}", dir.display())),
    };
    if same {
        return None;
    }
    let save = root().join("target/golden-actual");
    std::fs::create_dir_all(&save).unwrap();
    std::fs::write(save.join(name), actual).unwrap();
    Some(format!("{name}: differs (actual in target/golden-actual/{name})"))
}

fn bin() -> PathBuf {
    std::env::var_os("MAGFIT_GOLDEN_BIN")
        .map_or_else(|| PathBuf::from(env!("CARGO_BIN_EXE_magfit")), PathBuf::from)
}

#[test]
fn every_output_of_every_bundled_recording_is_unchanged() {
    let bin = bin();
    let mut failures = Vec::new();
    let mut checked = 0;
    for recording in RECORDINGS {
        let tmp = tempfile::tempdir().unwrap();
        for case in cases_of(recording) {
            failures.extend(check(&case.name, &run(&bin, &case, tmp.path())));
            checked += 1;
        }
    }
    assert_eq!(checked, RECORDINGS.len() * 21);
    assert!(failures.is_empty(), "{} of {checked} outputs changed:\n{}", failures.len(), failures.join("\n"));
}

#[test]
fn a_simulated_million_samples_give_the_same_outputs() {
    let bin = bin();
    let tmp = tempfile::tempdir().unwrap();
    let t = tmp.path().to_str().unwrap();
    let million = format!("{t}/million.csv");
    let made = Command::new(&bin)
        .args(["simulate", "-n", "1000000", "--random-distortion", "--seed", "7", "--outliers", "0.001"])
        .args(["--disturbance", "400000:3000:0.2", "-o", &million])
        .output()
        .unwrap();
    assert!(made.status.success(), "{}", String::from_utf8_lossy(&made.stderr));
    let m = million.as_str();
    let cases = [
        case("million.fit.json".into(), &["fit", m, "--format", "json"]),
        case("million.fit.keep.json".into(), &["fit", m, "--format", "json", "--keep-outliers"]),
        case("million.judge.json".into(), &["judge", m, "--format", "json"]),
        case("million.judge.w20000.json".into(), &["judge", m, "--window", "20000", "--format", "json"]),
    ];
    let mut failures = Vec::new();
    for case in &cases {
        let out = run(&bin, case, tmp.path());
        failures.extend(check(&case.name, &out));
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
