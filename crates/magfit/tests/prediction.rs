//! The error prediction on residuals that are not white noise, the realistic simulator it
//! is measured with, and the windows carved from a recording.

use magfit::judge::fisher::{predict, predict_grouped};
use magfit::{fit, vector_error, FitOptions};
use magfit_lab::evaluate::{real_windows, simulated_windows, simulated_windows_with, Residuals};
use magfit_lab::sim::{random_distortion, Coverage, Random, Realism, Simulation};

/// RMS over seeds of (independent part, prediction) / actual ε, on walks of 1500 samples
/// with 1 % noise of the given realism.
fn ratios(realism: Realism, coverage: Coverage) -> (f64, f64) {
    let (mut actual, mut independent, mut predicted) = (0.0, 0.0, 0.0);
    for seed in 0..60u64 {
        let mut s = Simulation::new(coverage, 1500, seed);
        s.parts = random_distortion(&mut Random::new(seed + 500), 50.0);
        s.noise = 0.5;
        s.realism = realism;
        let out = s.run();
        let f = fit(&out.samples, &FitOptions::default()).unwrap();
        let p = predict(&out.samples, &f.calibration).unwrap();
        actual += vector_error(&f.calibration, &out.distortion).powi(2);
        independent += p.independent.powi(2);
        predicted += p.error.powi(2);
    }
    ((independent / actual).sqrt(), (predicted / actual).sqrt())
}

#[test]
fn correlated_noise_is_not_taken_for_more_information_than_it_holds() {
    // AR(1) noise with ρ = 0.9: 24-sample runs hold the information of a few samples. The
    // prediction that takes residuals as independent is low by about 4× on a walk; the
    // cluster-robust one is within 30 %.
    let correlated = Realism { correlation: 0.9, ..Realism::default() };
    let (independent, predicted) = ratios(correlated, Coverage::Walk);
    assert!(independent < 0.35, "independent / actual {independent}");
    assert!(predicted > 0.65 && predicted < 1.3, "predicted / actual {predicted}");
    // On white noise the prediction stays what it was: calibrated, and the largest part
    // never far above the independent one.
    let (independent, predicted) = ratios(Realism::default(), Coverage::Walk);
    assert!(independent > 0.8 && independent < 1.25, "white: independent / actual {independent}");
    assert!(predicted > 0.8 && predicted < 1.35, "white: predicted / actual {predicted}");
}

#[test]
fn the_consecutive_part_is_the_sandwich_over_runs_of_24_samples() {
    let mut s = Simulation::new(Coverage::Walk, 700, 3);
    s.realism = Realism { correlation: 0.8, ..Realism::default() };
    let out = s.run();
    let f = fit(&out.samples, &FitOptions::default()).unwrap();
    let p = predict(&out.samples, &f.calibration).unwrap();
    let runs: Vec<usize> = (0..out.samples.len()).map(|i| i / 24).collect();
    let grouped = predict_grouped(&out.samples, &f.calibration, &runs).unwrap();
    assert!((grouped / p.consecutive - 1.0).abs() < 1e-9, "{grouped} vs {p:?}");
    // The prediction is the 80 % point of ε under the largest of the three: above its
    // RMS, below the one-degree-of-freedom bound (1.27×); no bias without a correction.
    let largest = p.independent.max(p.consecutive).max(p.directional);
    assert!(p.error > largest && p.error < 1.28 * largest && p.bias == 0.0, "{p:?}");
}

#[test]
fn a_correlation_longer_than_the_short_runs_is_counted_by_the_long_ones() {
    // AR(1) noise with ρ = 0.95 (a correlation time of 39 samples) on walks of 6000
    // samples: runs of 24 hold under half of the long-run variance of a sum, runs of 96
    // most of it, and the prediction takes the larger.
    let (mut actual, mut short, mut predicted) = (0.0, 0.0, 0.0);
    for seed in 0..24u64 {
        let mut s = Simulation::new(Coverage::Walk, 6000, seed);
        s.parts = random_distortion(&mut Random::new(seed + 700), 50.0);
        s.noise = 0.5;
        s.realism = Realism { correlation: 0.95, ..Realism::default() };
        let out = s.run();
        let f = fit(&out.samples, &FitOptions::default()).unwrap();
        let p = predict(&out.samples, &f.calibration).unwrap();
        let n = out.samples.len();
        let runs = |len: usize| (0..n).map(|i| i / len).collect::<Vec<usize>>();
        let by_24 = predict_grouped(&out.samples, &f.calibration, &runs(24)).unwrap();
        let by_96 = predict_grouped(&out.samples, &f.calibration, &runs(96)).unwrap();
        assert!((p.consecutive / by_24.max(by_96) - 1.0).abs() < 1e-9, "{p:?} {by_24} {by_96}");
        actual += vector_error(&f.calibration, &out.distortion).powi(2);
        short += by_24.powi(2);
        predicted += p.error.powi(2);
    }
    let (short, predicted) = ((short / actual).sqrt(), (predicted / actual).sqrt());
    eprintln!("RMS over seeds, / actual: runs of 24 {short:.2}, prediction {predicted:.2}");
    assert!(short < 0.8, "runs of 24 alone / actual {short}");
    assert!(predicted > 0.9 && predicted < 1.6, "predicted / actual {predicted}");
}

#[test]
fn the_realistic_simulator_makes_what_it_says() {
    let mut rng = Random::new(1);
    let distortion = magfit::Distortion {
        field: 50.0,
        w: magfit::nalgebra::Matrix3::identity(),
        offset: Default::default(),
    };
    let directions: Vec<_> = (0..20_000).map(|_| rng.direction()).collect();
    let clean: Vec<_> = directions.iter().map(|u| distortion.reading(u)).collect();
    // AR(1) noise: the lag-1 autocorrelation of each axis is ρ, its σ the one asked for.
    let ar = Realism { correlation: 0.7, ..Realism::default() };
    let noisy = ar.noisy(&mut rng, &clean, &distortion, 0.5);
    let e: Vec<f64> = noisy.iter().zip(&clean).map(|(h, c)| h.x - c.x).collect();
    let var = e.iter().map(|x| x * x).sum::<f64>() / e.len() as f64;
    let lag = e.windows(2).map(|p| p[0] * p[1]).sum::<f64>() / e.len() as f64 / var;
    assert!((lag - 0.7).abs() < 0.03 && (var.sqrt() - 0.5).abs() < 0.03, "lag {lag} σ {}", var.sqrt());
    // Counts: every reading a multiple of the step.
    let counts = Realism { quantum: 0.25, ..Realism::default() };
    for h in counts.noisy(&mut rng, &clean, &distortion, 0.5) {
        for x in h.iter() {
            assert!((x / 0.25 - (x / 0.25).round()).abs() < 1e-9, "{x}");
        }
    }
    // A wander of the field of 2 %: |B| varies by about that, slowly.
    let wander = Realism { wander: 0.02, wander_time: 200.0, ..Realism::default() };
    let m: Vec<f64> =
        wander.noisy(&mut rng, &clean, &distortion, 0.0).iter().map(|h| h.norm() / 50.0 - 1.0).collect();
    let rms = (m.iter().map(|x| x * x).sum::<f64>() / m.len() as f64).sqrt();
    let lag50 = m.windows(51).map(|p| p[0] * p[50]).sum::<f64>() / m.len() as f64 / (rms * rms);
    assert!((rms - 0.02).abs() < 0.006 && lag50 > 0.6, "rms {rms} lag50 {lag50}");
    // A misfit of 1 %: RMS 1 % off the ellipsoid's directions, and none of it in the
    // offset or matrix over the whole sphere (the truth stays the best calibration).
    let misfit = Realism { misfit: 0.01, ..Realism::default() };
    let bent = misfit.clean(&mut rng, &distortion, &directions);
    let off: f64 =
        bent.iter().zip(&clean).map(|(b, c)| ((b - c).norm() / 50.0).powi(2)).sum::<f64>() / 20_000.0;
    assert!((off.sqrt() - 0.01).abs() < 0.001, "{}", off.sqrt());
    let mean: magfit::nalgebra::Vector3<f64> =
        bent.iter().zip(&clean).map(|(b, c)| b - c).sum::<magfit::nalgebra::Vector3<f64>>() / 20_000.0;
    assert!(mean.norm() < 0.01, "{mean}");
}

#[test]
fn realistic_windows_leave_the_white_ones_alone() {
    let white = simulated_windows(40, 5);
    let mixed = simulated_windows_with(40, 5, Residuals::Mixed);
    for (k, (w, m)) in white.iter().zip(&mixed).enumerate() {
        if k % 2 == 0 {
            assert_eq!(w.samples, m.samples, "window {k}");
        } else {
            assert_ne!(w.samples, m.samples, "window {k}");
            assert!(m.realism.correlation > 0.0 || m.realism.wander > 0.0);
        }
        assert_eq!(w.directions, m.directions);
    }
}

#[test]
fn real_windows_are_parts_of_the_recording_in_their_order() {
    let mut s = Simulation::new(Coverage::Walk, 3000, 9);
    s.parts = random_distortion(&mut Random::new(9), 50.0);
    let out = s.run();
    let truth = fit(&out.samples, &FitOptions::default()).unwrap().calibration;
    let windows = real_windows(&out.samples, &truth, 60, 4);
    assert_eq!(windows.len(), 60);
    assert_eq!(windows[7].samples, real_windows(&out.samples, &truth, 60, 4)[7].samples);
    for w in &windows {
        assert!(w.samples.len() >= 100 && w.samples.len() <= 1500, "{}", w.samples.len());
        // Each sample is the recording's, and they come in the recording's order.
        let mut at = 0;
        for h in &w.samples {
            at += out.samples[at..].iter().position(|x| x == h).expect("a sample of the recording");
        }
        let kind = w.coverage.split(':').next().unwrap();
        assert!(["stretch", "cap", "band"].contains(&kind), "{}", w.coverage);
    }
    // Too short a recording to carve.
    assert!(real_windows(&out.samples[..150], &truth, 10, 4).is_empty());
}

/// A fit through almost as many samples as parameters has almost no residual and so
/// predicts almost no error: below `MIN_ACCEPT_SAMPLES` the verdict rejects, saying why,
/// however small the prediction; from there on, data that deserve it are accepted.
#[test]
fn too_few_samples_are_never_accepted_however_small_the_prediction() {
    use magfit::judge::verdict::MIN_ACCEPT_SAMPLES;
    use magfit::judge::{judge, JudgeOptions, Verdict};
    let mut wrongly_confident = 0;
    for seed in 0..20u64 {
        let mut s = Simulation::new(Coverage::Full, 20, seed);
        s.parts = random_distortion(&mut Random::new(seed + 70), 500.0);
        s.field = 500.0;
        s.noise = 3.0;
        let out = s.run();
        let j = judge(&out.samples, fit(&out.samples, &FitOptions::default()), &JudgeOptions::default());
        assert_eq!(j.verdict, Verdict::Reject, "seed {seed}");
        assert!(j.reasons.iter().any(|r| r.contains("only 20 samples")), "{:?}", j.reasons);
        let f = j.fit.as_ref().unwrap();
        let predicted_fine = j.predicted_error.is_some_and(|p| p <= 0.01);
        wrongly_confident +=
            usize::from(predicted_fine && vector_error(&f.calibration, &out.distortion) > 0.01);
    }
    // Without the rule some would have been accepted above the limit: the rule is needed.
    assert!(wrongly_confident >= 1, "no fit of 20 samples predicted within the limit and was above it");
    let mut s = Simulation::new(Coverage::Full, MIN_ACCEPT_SAMPLES * 4, 3);
    s.parts = random_distortion(&mut Random::new(73), 500.0);
    s.field = 500.0;
    s.noise = 1.0;
    let samples = s.run().samples;
    let j = judge(&samples, fit(&samples, &FitOptions::default()), &JudgeOptions::default());
    assert_eq!(j.verdict, Verdict::Accept);
}
