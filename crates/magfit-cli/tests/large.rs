//! Large inputs: the answers computed from a bounded subset equal, within what is stated,
//! the answers of every sample.

use magfit::judge::indices::{occupancy, occupancy_of_each, OCCUPANCY_SAMPLES};
use magfit_lab::sim::{Coverage, Simulation};
use std::path::PathBuf;

fn real_sets() -> Vec<(String, Vec<magfit::nalgebra::Vector3<f64>>)> {
    let dir: PathBuf = [env!("CARGO_MANIFEST_DIR"), "..", "..", "tests", "data", "real"].iter().collect();
    let mut sets = Vec::new();
    for entry in std::fs::read_dir(&dir).expect("the bundled recordings") {
        let entry = entry.expect("a directory entry");
        for file in std::fs::read_dir(entry.path()).expect("a recording's directory") {
            let path = file.expect("an entry").path();
            if path.extension().is_some_and(|e| e == "csv") {
                let samples = magfit_io::input::read(path.to_str().expect("a UTF-8 path"), None)
                    .expect("a bundled recording reads");
                // A log's few readings (a flight log's export) are no set to fit.
                if samples.points.len() >= 9 {
                    sets.push((entry.file_name().to_string_lossy().into_owned(), samples.points));
                }
            }
        }
    }
    sets.sort_by(|a, b| a.0.cmp(&b.0));
    sets
}

fn empty(o: &[bool; 648]) -> usize {
    o.iter().filter(|&&b| !b).count()
}

/// X's bins are exact: the quick occupancy (a subset first, then only what could still
/// fill an empty bin) equals placing every sample, on the real sets and on simulated ones
/// large enough for the subset to be taken.
#[test]
fn occupancy_is_exact_on_real_and_large_simulated_sets() {
    let mut worst_subset = 0;
    let sets = real_sets();
    assert!(sets.len() >= 7, "{} sets", sets.len());
    for (name, samples) in sets {
        let fit = magfit::fit(&samples, &Default::default()).unwrap_or_else(|e| panic!("{name}: {e}"));
        let c = fit.calibration.offset;
        let all = occupancy_of_each(&samples, &c);
        assert_eq!(occupancy(&samples, &c), all, "{name}");
        // Why a subset alone will not do: every second sample already leaves bins empty.
        let half: Vec<_> = samples.iter().step_by(2).copied().collect();
        worst_subset = worst_subset.max(empty(&occupancy_of_each(&half, &c)) - empty(&all));
    }
    assert!((2..=62).contains(&worst_subset), "the doc's figure: {worst_subset}");
    for (coverage, n) in
        [(Coverage::Walk, 300_000), (Coverage::Cap(60.0), 200_000), (Coverage::Circles(2), 120_000)]
    {
        assert!(n > OCCUPANCY_SAMPLES);
        let samples = Simulation::new(coverage, n, 3).run().samples;
        let c = magfit::fit(&samples, &Default::default()).map(|f| f.calibration.offset).unwrap_or_default();
        let all = occupancy_of_each(&samples, &c);
        assert_eq!(occupancy(&samples, &c), all, "{coverage:?}");
        println!("{coverage:?}: X {}", empty(&all));
    }
}

/// The passes over a large input run in fixed chunks on every core: the result is the
/// same to the last bit whatever the number of cores.
#[test]
fn a_large_fit_does_not_depend_on_the_number_of_cores() {
    let mut s = Simulation::new(Coverage::Walk, 300_000, 8);
    s.parts = magfit_lab::sim::random_distortion(&mut magfit_lab::sim::Random::new(8), s.field);
    let mut samples = s.run().samples;
    // Spikes, so that the robust fit's rounds fit a masked frame.
    for i in (0..samples.len()).step_by(9973) {
        samples[i] *= 3.0;
    }
    let dir = tempfile::tempdir().expect("a temporary directory");
    let path = dir.path().join("large.csv");
    let mut text = String::from("x,y,z\n");
    for h in &samples {
        text += &format!("{},{},{}\n", h.x, h.y, h.z);
    }
    std::fs::write(&path, text).expect("written");
    let run = |threads: &str| {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_magfit"))
            .args(["fit", path.to_str().expect("UTF-8"), "--format", "json"])
            .env("RAYON_NUM_THREADS", threads)
            .output()
            .expect("magfit runs");
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        String::from_utf8(out.stdout).expect("UTF-8")
    };
    let one = run("1");
    // The 31 spikes put in, and a few of the walk's own tail.
    let v: serde_json::Value = serde_json::from_str(&one).expect("JSON");
    let dropped = v["outliers"]["count"].as_u64().expect("a count");
    assert!((31..=40).contains(&dropped), "{dropped}");
    assert_eq!(one, run("2"));
    assert_eq!(one, run("3"));
}

/// Coverage and the missing directions, found in the directional part's pass, equal the
/// coverage of every calibrated direction placed in its cell, on the real sets and on a
/// simulated set of several chunks.
#[test]
fn coverage_from_the_judgements_pass_is_exact() {
    let mut sets = real_sets();
    sets.push(("cap:90, 200 000".into(), Simulation::new(Coverage::Cap(90.0), 200_000, 4).run().samples));
    let count = sets.len();
    assert!(count >= 8, "{count} sets");
    for (name, samples) in sets {
        let j =
            magfit::judge::judge(&samples, magfit::fit(&samples, &Default::default()), &Default::default());
        // Every bundled set and the simulated one can be fitted: none is skipped unchecked.
        let fit = j.fit.as_ref().unwrap_or_else(|e| panic!("{name}: {e}"));
        // The pass places samples by the geometric optimum (before its noise bias is removed).
        let at = fit.noise.map_or(fit.calibration, |n| n.optimum);
        let directions: Vec<_> = samples.iter().map(|h| at.apply(h)).collect();
        let (coverage, missing) = magfit::judge::coverage::coverage(&directions);
        assert_eq!(j.coverage, coverage, "{name}");
        assert_eq!(j.missing_directions, missing, "{name}");
    }
}
