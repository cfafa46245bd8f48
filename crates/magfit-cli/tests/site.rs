//! The site's field from the World Magnetic Model (`--lat`, `--lon`, `--alt`, `--date`):
//! shown, compared with the fitted field, its inclination used for the heading error, and
//! a site outside the model named by its flag.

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

/// BROAD's lab in Berlin (52.51° N, 13.33° E) in 2021: the model's field there is
/// 49 824 nT, inclined 67.98°; the lab's own field, fitted from the bundled recording in
/// µT, is 13 % weaker (a building's steel), which is within the model's margin.
#[test]
fn the_site_is_shown_and_the_fitted_field_compared_with_it() {
    let file = real("broad_30_stationary_magnet_C/mag.csv");
    let site = ["--lat", "52.51", "--lon", "13.33", "--date", "2021-03-01"];
    let out = magfit(&[&["fit", file.as_str(), "--format", "json"][..], &site[..]].concat());
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let doc: Value = serde_json::from_slice(&out.stdout).unwrap();
    let w = &doc["wmm"];
    assert!((w["field_nt"].as_f64().unwrap() - 49_824.0).abs() < 1.0, "{w}");
    assert!((w["inclination_deg"].as_f64().unwrap() - 67.98).abs() < 0.01, "{w}");
    assert!((w["declination_deg"].as_f64().unwrap() - 4.40).abs() < 0.01, "{w}");
    assert_eq!(w["date"], "2021-03-01");
    // The fitted field (µT, as the file says) over the model's; the calibration is then
    // scaled to the model's F, in µT.
    let ratio = w["field_ratio"].as_f64().unwrap();
    assert!((ratio - 0.873).abs() < 0.001, "{ratio}");
    assert!((doc["field"].as_f64().unwrap() * 1000.0 - w["field_nt"].as_f64().unwrap()).abs() < 1e-6);
    let det = {
        let m = |i: usize, j: usize| doc["matrix"][i][j].as_f64().unwrap();
        m(0, 0) * (m(1, 1) * m(2, 2) - m(1, 2) * m(2, 1)) - m(0, 1) * (m(1, 0) * m(2, 2) - m(1, 2) * m(2, 0))
            + m(0, 2) * (m(1, 0) * m(2, 1) - m(1, 1) * m(2, 0))
    };
    assert!((det.cbrt() - 1.0 / ratio).abs() < 1e-6, "{det}");
    // --field keeps its own.
    let given =
        magfit(&[&["fit", file.as_str(), "--format", "json", "--field", "43.6"][..], &site[..]].concat());
    let given: Value = serde_json::from_slice(&given.stdout).unwrap();
    assert_eq!(given["field"].as_f64(), Some(43.6));
    let text = String::from_utf8(magfit(&[&["fit", file.as_str()][..], &site[..]].concat()).stdout).unwrap();
    assert!(
        text.contains("site      WMM at 52.5100° N 13.3300° E, 0 m, 2021-03-01: F 49824 ± 145 nT"),
        "{text}"
    );
    assert!(text.contains("is 12.7 % below the site's\n"), "{text}");
    assert!(
        text.contains("the calibration is scaled to it: |calibrated| = 49.82397 uT (49824 nT)"),
        "{text}"
    );
    // Its inclination gives the heading error, unless --inclination is given.
    let judge =
        String::from_utf8(magfit(&[&["judge", file.as_str()][..], &site[..]].concat()).stdout).unwrap();
    assert!(judge.contains("of heading at inclination 67.97729°"), "{judge}");
}

#[test]
fn a_field_in_other_units_is_said_to_be_the_sites_in_them_and_a_wrong_unit_is_named() {
    // hamagure_set1 is in gauss without saying so: at a site of 46 900 nT, gauss fits.
    let file = real("hamagure_set1/data-set_1.csv");
    let site = ["--lat", "35.68", "--lon", "139.69", "--date", "2026-06-01"];
    let text = String::from_utf8(magfit(&[&["fit", file.as_str()][..], &site[..]].concat()).stdout).unwrap();
    assert!(text.contains("the field is the site's if the input is in gauss (--units gauss)"), "{text}");
    // Told microtesla, the field is 99 % below the site's: not the Earth's here.
    let wrong =
        String::from_utf8(magfit(&[&["fit", file.as_str(), "--units", "uT"][..], &site[..]].concat()).stdout)
            .unwrap();
    assert!(wrong.contains("% below the site's: not the Earth's field here"), "{wrong}");
}

#[test]
fn a_site_outside_the_model_is_named_by_its_flag() {
    let file = real("hamagure_set1/data-set_1.csv");
    for (flags, flag, says) in [
        (vec!["--lat", "95", "--lon", "0"], "--lat", "latitude 95 is not between -90 and 90 degrees"),
        (
            vec!["--lat", "50", "--lon", "0", "--date", "2026-02-30"],
            "--date",
            "is not a date written YYYY-MM-DD",
        ),
        (vec!["--lat", "50", "--lon", "0", "--alt", "2000000"], "--alt", "outside of model validity range"),
    ] {
        let out = magfit(&[&["fit", file.as_str()][..], &flags[..]].concat());
        assert_eq!(out.status.code(), Some(2), "{flags:?}");
        let e = String::from_utf8_lossy(&out.stderr);
        assert!(e.contains(&format!("magfit: error: {flag}: ")) && e.contains(says), "{flags:?}: {e}");
        assert_eq!(e.lines().count(), 1, "{e}");
    }
    // A date after the models: the last day's field, the years between stated.
    let out = magfit(&["fit", file.as_str(), "--lat", "50", "--lon", "0", "--date", "2035-01-01"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("the field is 2029-12-31's, 5.0 years from 2035-01-01"), "{text}");
    // --lat needs --lon.
    let out = magfit(&["fit", file.as_str(), "--lat", "50"]);
    assert_eq!(out.status.code(), Some(2));
}
