//! The HTML report and the firmware formats, checked for real: the HTML is parsed, the C
//! header is compiled with gcc and run, the Rust constants are compiled with rustc, and
//! the report is loaded in headless Chromium.

use scraper::{Html, Selector};
use std::path::{Path, PathBuf};
use std::process::Command;

fn magfit(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_magfit")).args(args).output().expect("magfit runs")
}

fn real(path: &str) -> String {
    let p: PathBuf = [env!("CARGO_MANIFEST_DIR"), "..", "..", "tests", "data", "real", path].iter().collect();
    p.to_str().unwrap().to_string()
}

fn select<'a>(doc: &'a Html, css: &str) -> Vec<scraper::ElementRef<'a>> {
    doc.select(&Selector::parse(css).unwrap()).collect()
}

fn report(dir: &Path, input: &str, extra: &[&str]) -> (String, Html) {
    let out = dir.join("report.html");
    let mut args = vec!["report", input, "-o", out.to_str().unwrap()];
    args.extend(extra);
    let run = magfit(&args);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let text = std::fs::read_to_string(&out).unwrap();
    let doc = Html::parse_document(&text);
    (text, doc)
}

#[test]
fn the_report_has_every_part_and_needs_no_network() {
    let dir = tempfile::tempdir().unwrap();
    let svg_dir = dir.path().join("svg");
    let (text, doc) = report(
        dir.path(),
        &real("hamagure_set2/data-set_2.csv"),
        &["--window", "2000", "--svg", svg_dir.to_str().unwrap()],
    );
    // The verdict comes first, with its reasons.
    let verdict = select(&doc, "#verdict");
    assert_eq!(verdict.len(), 1);
    assert!(verdict[0].text().collect::<String>().starts_with("REJECT"));
    assert!(verdict[0].value().classes().any(|c| c == "reject"));
    assert!(select(&doc, "#reasons li").len() >= 3);
    assert!(select(&doc, "#missing li").iter().any(|li| li.text().collect::<String>().contains("+z")));
    for id in ["calibration", "projections", "outliers", "coverage", "histogram", "windows", "fuzzy"] {
        assert_eq!(select(&doc, &format!("h2#{id}")).len(), 1, "section {id}");
    }
    for id in ["fig-projections", "fig-series", "fig-coverage", "fig-histogram", "fig-windows", "fig-rules"] {
        let figs = select(&doc, &format!("figure#{id} svg"));
        assert_eq!(figs.len(), 1, "figure {id}");
    }
    // One row per window, and the fuzzy inputs and fired rules.
    assert_eq!(select(&doc, "table.windows tr").len(), 1 + 5);
    assert_eq!(select(&doc, "table.fuzzy-inputs tr").len(), 1 + 3);
    assert!(select(&doc, "table.fuzzy-rules tr").len() >= 2);
    // Self-contained: nothing fetched from anywhere.
    assert!(select(&doc, "script[src], link[href], img[src]").is_empty());
    let without_namespaces = text.replace("xmlns=\"http://www.w3.org/2000/svg\"", "");
    assert!(!without_namespaces.contains("http://") && !without_namespaces.contains("https://"));
    for name in ["projections", "coverage", "histogram", "windows", "rules"] {
        let svg = std::fs::read_to_string(svg_dir.join(format!("{name}.svg"))).unwrap();
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"), "{name}.svg");
    }
}

#[test]
fn strings_from_the_input_are_escaped() {
    let dir = tempfile::tempdir().unwrap();
    let nasty = dir.path().join("a<b>&\"c'.csv");
    let mut text = String::from("<x>,y,z\n");
    for u in magfit::sphere_grid(300) {
        text.push_str(&format!("{},{},{}\n", 40.0 * u.x + 1.0, 40.0 * u.y, 40.0 * u.z));
    }
    std::fs::write(&nasty, text).unwrap();
    let (html, doc) = report(dir.path(), nasty.to_str().unwrap(), &["--columns", "<x>,y,z"]);
    assert!(!html.contains("a<b>"), "unescaped file name");
    assert!(!html.contains("<x>"), "unescaped column name");
    assert!(html.contains("a&lt;b&gt;&amp;&quot;c&#39;.csv"));
    assert!(select(&doc, "title")[0].text().collect::<String>().contains("a<b>&\"c'.csv"));
    assert!(select(&doc, "b").is_empty());
}

#[test]
fn the_c_header_compiles_and_calibrates_like_magfit() {
    let dir = tempfile::tempdir().unwrap();
    let input = real("hamagure_set1/data-set_1.csv");
    let header = magfit(&["fit", &input, "--format", "c"]);
    assert!(header.status.success());
    std::fs::write(dir.path().join("mag.h"), &header.stdout).unwrap();
    let cal: serde_json::Value =
        serde_json::from_slice(&magfit(&["fit", &input, "--format", "json"]).stdout).unwrap();
    let main = r#"#include <stdio.h>
#include "mag.h"
int main(void) {
    const float r[3] = {-0.19628f, -0.05390f, -0.91966f};
    float c[3];
    for (int i = 0; i < 3; i++)
        c[i] = MAG_MATRIX[i][0] * (r[0] - MAG_OFFSET[0]) + MAG_MATRIX[i][1] * (r[1] - MAG_OFFSET[1])
             + MAG_MATRIX[i][2] * (r[2] - MAG_OFFSET[2]);
    printf("%.7f %.7f %.7f %.7f\n", c[0], c[1], c[2], MAG_FIELD);
    return 0;
}
"#;
    std::fs::write(dir.path().join("main.c"), main).unwrap();
    let exe = dir.path().join("main");
    let cc = Command::new("gcc")
        .args(["-std=c99", "-Wall", "-Werror", "-o", exe.to_str().unwrap(), "main.c"])
        .current_dir(dir.path())
        .output()
        .expect("gcc runs");
    assert!(cc.status.success(), "{}", String::from_utf8_lossy(&cc.stderr));
    let out = String::from_utf8(Command::new(&exe).output().unwrap().stdout).unwrap();
    let got: Vec<f64> = out.split_whitespace().map(|v| v.parse().unwrap()).collect();
    let o: Vec<f64> = cal["offset"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    let m: Vec<Vec<f64>> = cal["matrix"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r.as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect())
        .collect();
    let r = [-0.19628, -0.05390, -0.91966];
    for i in 0..3 {
        let want: f64 = (0..3).map(|j| m[i][j] * (r[j] - o[j])).sum();
        assert!((got[i] - want).abs() < 1e-5, "axis {i}: {} vs {want}", got[i]);
    }
    assert!((got[3] - cal["field"].as_f64().unwrap()).abs() < 1e-6);
}

#[test]
fn the_rust_constants_compile() {
    let dir = tempfile::tempdir().unwrap();
    let src = magfit(&["fit", &real("hamagure_set1/data-set_1.csv"), "--format", "rust"]);
    assert!(src.status.success());
    let mut code = String::from_utf8(src.stdout).unwrap();
    code.push_str("fn main() { println!(\"{}\", MAG_MATRIX[1][1] * (1.0 - MAG_OFFSET[1]) + MAG_FIELD); }\n");
    std::fs::write(dir.path().join("m.rs"), code).unwrap();
    let rustc = Command::new("rustc")
        .args(["--edition", "2021", "-D", "warnings", "-o", "m", "m.rs"])
        .current_dir(dir.path())
        .output()
        .expect("rustc runs");
    assert!(rustc.status.success(), "{}", String::from_utf8_lossy(&rustc.stderr));
}

/// Loads the report in headless Chromium: its rendered DOM must hold the verdict and the
/// five figures, and the screenshot must be a full-size, non-blank page. `.ci/run` installs
/// Debian's chromium and sets MAGFIT_BROWSER_TEST=1; elsewhere the test runs when
/// chromium is there and says so when it is not.
#[test]
fn the_report_renders_in_headless_chromium() {
    let chromium =
        ["/usr/bin/chromium", "/usr/bin/chromium-browser"].into_iter().find(|p| Path::new(p).exists());
    let Some(chromium) = chromium else {
        assert!(
            std::env::var_os("MAGFIT_BROWSER_TEST").is_none(),
            "MAGFIT_BROWSER_TEST is set but chromium is missing"
        );
        eprintln!("chromium not installed: browser test not run (apt-get install chromium)");
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let (_, _) = report(dir.path(), &real("hamagure_set1/data-set_1.csv"), &["--window", "1000"]);
    let page = format!("file://{}", dir.path().join("report.html").display());
    let profile = dir.path().join("profile");
    let shot = dir.path().join("report.png");
    let base = [
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--hide-scrollbars",
    ];
    let user_dir = format!("--user-data-dir={}", profile.display());
    let dom = Command::new(chromium).args(base).arg(&user_dir).args(["--dump-dom", &page]).output().unwrap();
    assert!(dom.status.success(), "{}", String::from_utf8_lossy(&dom.stderr));
    let dom = String::from_utf8_lossy(&dom.stdout);
    let parsed = Html::parse_document(&dom);
    assert_eq!(select(&parsed, "figure svg").len(), 6, "figures in the rendered DOM");
    // hamagure_set1's prediction (1.12 %) is over the limit.
    assert!(select(&parsed, "#verdict")[0].text().collect::<String>().starts_with("REJECT"));
    let run = Command::new(chromium)
        .args(base)
        .arg(&user_dir)
        .args(["--window-size=1100,2000", &format!("--screenshot={}", shot.display()), &page])
        .output()
        .unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let png = std::fs::read(&shot).expect("a screenshot");
    assert_eq!(&png[1..4], b"PNG");
    let (w, h) = (
        u32::from_be_bytes(png[16..20].try_into().unwrap()),
        u32::from_be_bytes(png[20..24].try_into().unwrap()),
    );
    assert_eq!((w, h), (1100, 2000));
    assert!(png.len() > 50_000, "a blank page compresses to almost nothing: {} bytes", png.len());
    // Keep the screenshot where a person can look at it.
    let keep: PathBuf = [env!("CARGO_TARGET_TMPDIR"), "report.png"].iter().collect();
    std::fs::copy(&shot, &keep).unwrap();
}

#[test]
fn the_report_shows_what_was_left_out_and_where() {
    let dir = tempfile::tempdir().unwrap();
    let (_, doc) = report(dir.path(), &real("broad_32_attached_magnet_1cm/mag.csv"), &[]);
    assert!(select(&doc, "#verdict")[0].text().collect::<String>().starts_with("REJECT"));
    assert_eq!(select(&doc, "h2#outliers").len(), 1);
    let rows: Vec<String> =
        select(&doc, "table.outliers tr").iter().map(|r| r.text().collect::<String>()).collect();
    // The magnet was on from about t = 38 s to 95 s (at 285.714 Hz).
    assert!(rows.iter().any(|r| r.contains("calibration_change") && r.contains("–27243")), "{rows:?}");
    // |B| along the recording, the stretch shaded, the left-out samples in their colour.
    let series = select(&doc, "figure#fig-series svg");
    assert_eq!(series.len(), 1);
    let svg = series[0].html();
    let orange = svg.matches("#EB8C00").count();
    assert!(orange > 100, "{orange} left-out marks");
    let projections = select(&doc, "figure#fig-projections svg")[0].html();
    assert!(projections.matches("#EB8C00").count() > 100);
    // With every sample fitted there is nothing in that colour.
    let (_, kept) = report(dir.path(), &real("broad_32_attached_magnet_1cm/mag.csv"), &["--keep-outliers"]);
    let projections = select(&kept, "figure#fig-projections svg")[0].html();
    assert_eq!(projections.matches("#EB8C00").count(), 0);
}

#[test]
fn data_no_calibration_fits_still_get_a_report_that_says_why() {
    let dir = tempfile::tempdir().unwrap();
    // Every sample the same point: no calibration, on either path.
    let point = dir.path().join("point.csv");
    std::fs::write(&point, "x,y,z\n".to_string() + &"12.5,-3.25,40\n".repeat(300)).unwrap();
    let (_, doc) = report(dir.path(), point.to_str().unwrap(), &[]);
    assert!(select(&doc, "#verdict")[0].text().collect::<String>().starts_with("REJECT"));
    let reasons: String = select(&doc, "#reasons li").iter().map(|l| l.text().collect::<String>()).collect();
    assert!(reasons.contains("same point"), "{reasons}");
    let text: String = doc.root_element().text().collect();
    assert!(text.contains("No calibration is shown because none can be fitted"), "{text}");
    assert_eq!(select(&doc, "figure#fig-projections svg").len(), 1);
    // Readings on one plane take the level-turn path by themselves, as `fit` does.
    let plane = dir.path().join("plane.csv");
    let sim = magfit(&["simulate", "--coverage", "plane", "-n", "300", "-o", plane.to_str().unwrap()]);
    assert!(sim.status.success());
    let (text, doc) = report(dir.path(), plane.to_str().unwrap(), &[]);
    assert!(text.contains("the level-turn path (the samples lie on one plane)"), "{text}");
    assert_eq!(select(&doc, "#fig-ellipse svg").len(), 1);
}

#[test]
fn a_vehicles_report_draws_the_ellipse_of_its_turns_and_its_deviation_curve() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("flat.csv");
    let site = ["--lat", "52.51", "--lon", "13.33", "--date", "2025-06-01"];
    let mut sim =
        vec!["simulate", "--drive", "1.5", "--tilt", "0", "--random-distortion", "--misalignment", "0,0,30"];
    sim.extend(["-n", "1500", "--seed", "5", "-o", csv.to_str().unwrap()]);
    sim.extend(site);
    assert!(magfit(&sim).status.success());
    let svg_dir = dir.path().join("svg");
    let mut extra = vec!["--heading-column", "ref_heading_deg", "--svg", svg_dir.to_str().unwrap()];
    extra.extend(site);
    let (text, doc) = report(dir.path(), csv.to_str().unwrap(), &extra);
    // The level-turn path, judged in turns.
    assert!(text.contains("the level-turn path (the accelerometer stayed level)"));
    assert!(!text.contains("tumbl") && !text.contains("rotate the sensor"));
    assert_eq!(select(&doc, "#verdict.accept").len(), 1);
    // The ellipse (two panels: raw with its fitted ellipse, calibrated with its circle) and
    // the deviation curve, inline and as files.
    for id in ["#fig-ellipse svg", "#fig-deviation svg"] {
        assert_eq!(select(&doc, id).len(), 1, "{id}");
    }
    assert!(svg_dir.join("ellipse.svg").exists() && svg_dir.join("deviation.svg").exists());
    // The card: twelve headings, each near the −29.3° the compass was turned by (less the
    // simulated 30°: the compass's yaw on the vehicle).
    let card: Vec<f64> = select(&doc, "table.card td:nth-child(2)")
        .iter()
        .map(|td| td.text().collect::<String>().trim_end_matches('°').parse().unwrap())
        .collect();
    assert_eq!(card.len(), 12);
    assert!(card.iter().all(|d| (d + 29.3).abs() < 0.5), "{card:?}");
}
