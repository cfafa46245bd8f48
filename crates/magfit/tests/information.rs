//! The error predicted from the fit's information matrix (`judge::fisher`): the same
//! from the refinement's own pass as from a pass of its own, and right on average.

use magfit::judge::fisher::{predict, predicted_error, ClusterScores};
use magfit::{fit, vector_error, FitOptions};
use magfit_lab::sim::{random_distortion, Coverage, Random, Simulation};

fn sqrt(x: f64) -> f64 {
    x.sqrt()
}

#[test]
fn the_refinements_information_gives_the_same_prediction() {
    let mut checked = 0;
    for seed in 0..30 {
        let coverage = [Coverage::Full, Coverage::Walk, Coverage::Cap(120.0)][seed as usize % 3];
        let mut s = Simulation::new(coverage, 150 + 30 * seed as usize, seed);
        s.parts = random_distortion(&mut Random::new(seed + 300), 50.0);
        s.noise = 0.5;
        let out = s.run();
        for field in [None, Some(47.0)] {
            let f = fit(&out.samples, &FitOptions { field, ..FitOptions::default() }).unwrap();
            let Some(information) = f.information else { continue };
            // The refinement's pass was made at the geometric optimum, before the noise
            // bias was removed: compare with a pass of its own there.
            let at = f.noise.map_or(f.calibration, |n| n.optimum);
            let own_pass = predict(&out.samples, &at).unwrap();
            let directions: Vec<_> = out.samples.iter().map(|h| at.apply(h)).collect();
            let cells = magfit::judge::coverage::cell_of_each(&directions);
            let directional = ClusterScores::new(&out.samples, &at, &cells);
            let reused = information.predict(directional.as_ref()).unwrap();
            // The reused prediction adds a share of the correction (`bias`) to the same
            // spread, in quadrature.
            let spread = (reused.error.powi(2) - reused.bias.powi(2)).max(0.0).sqrt();
            // Equal but for the last, unevaluated step of at most 1e-7 of the field (the
            // cluster scores, sums of few terms, move by up to 1e-6 of themselves with it).
            for (a, b) in [
                (spread, own_pass.error),
                (reused.independent, own_pass.independent),
                (reused.consecutive, own_pass.consecutive),
                (reused.directional, own_pass.directional),
            ] {
                // A corrected fit's optimum is rebuilt from its normalised frame, with the
                // field of the pass's mean magnitude: the parts then agree to 5.8e-4 of
                // themselves at worst (seed 10, 450 samples of a 120° cap, directional),
                // not 1e-5.
                let tolerance = if f.noise.is_some() { 1e-3 } else { 1e-5 };
                assert!((a / b - 1.0).abs() < tolerance, "seed {seed}: {reused:?} vs {own_pass:?}");
            }
            checked += 1;
        }
    }
    assert!(checked > 40, "{checked} fits carried their information");
}

#[test]
fn predicts_the_error_of_full_and_partial_coverage() {
    // Over many full-coverage fits, the prediction matches the RMS actual error.
    let (mut predicted, mut actual) = (0.0, 0.0);
    for seed in 0..40 {
        let mut s = Simulation::new(Coverage::Full, 300, seed);
        s.parts = random_distortion(&mut Random::new(seed + 100), 50.0);
        s.noise = 0.5;
        let out = s.run();
        let f = fit(&out.samples, &FitOptions::default()).unwrap();
        predicted += predicted_error(&out.samples, &f.calibration).unwrap().powi(2);
        actual += vector_error(&f.calibration, &out.distortion).powi(2);
    }
    let ratio = sqrt(predicted / actual);
    assert!(ratio > 0.8 && ratio < 1.25, "predicted / actual = {ratio}");

    // On a 60° cap the residual stays at the noise floor; the prediction does not.
    let mut s = Simulation::new(Coverage::Cap(60.0), 300, 7);
    s.noise = 0.5;
    let out = s.run();
    let f = fit(&out.samples, &FitOptions::default()).unwrap();
    assert!(f.residual_rms < 0.015);
    let p = predicted_error(&out.samples, &f.calibration).unwrap();
    assert!(p > 0.02, "cap prediction {p}");
}
