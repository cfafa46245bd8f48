//! Properties of the fits on simulated data with a known truth.

use magfit::nalgebra::{Matrix3, Vector3};
use magfit::{fit, vector_error, Error, FitOptions, Model, Warning};
use magfit_lab::sim::{random_distortion, Coverage, Random, Simulation};
use proptest::prelude::*;

fn simulate(coverage: Coverage, n: usize, noise_frac: f64, seed: u64) -> magfit_lab::sim::Simulated {
    let mut s = Simulation::new(coverage, n, seed);
    s.parts = random_distortion(&mut Random::new(seed ^ 0xabc), s.field);
    s.noise = noise_frac * s.field;
    s.run()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    /// The default fit recovers any distortion in the stated range to within
    /// ε ≤ 0.5·(σ/F)·√(1000/N), about four times the typical error.
    #[test]
    fn default_fit_recovers_random_distortions(
        seed in any::<u64>(),
        n in 500usize..=5000,
        noise_frac in 0.005f64..=0.02,
    ) {
        let out = simulate(Coverage::Full, n, noise_frac, seed);
        let result = fit(&out.samples, &FitOptions::default()).unwrap();
        let eps = vector_error(&result.calibration, &out.distortion);
        let bound = 0.5 * noise_frac * (1000.0 / n as f64).sqrt();
        prop_assert!(eps <= bound, "ε = {eps:.5} > bound {bound:.5}");
        let m = result.calibration.matrix;
        prop_assert!((m - m.transpose()).abs().max() < 1e-12);
        prop_assert!(m.symmetric_eigenvalues().min() > 0.0);
        prop_assert!((m.determinant() - 1.0).abs() < 1e-9);
        prop_assert!(result.refined);
    }
}

#[test]
fn closed_form_is_right_beyond_two_to_one() {
    // An oblate ellipsoid (semi-axes r:r:1), which the k = 4 constraint excludes:
    // unrelaxed, the closed form is off by ε = 0.16 at r = 2.5.
    for ratio in [2.5, 3.0, 4.0] {
        let mut s = Simulation::new(Coverage::Full, 2000, 4);
        s.parts.soft_iron = Matrix3::from_diagonal(&Vector3::new(ratio, ratio, 1.0));
        s.parts.offset = Vector3::new(10.0, -20.0, 5.0);
        s.noise = 0.25;
        let out = s.run();
        let options = FitOptions { refine: false, ..FitOptions::default() };
        let result = fit(&out.samples, &options).unwrap();
        let eps = vector_error(&result.calibration, &out.distortion);
        assert!(eps < 1e-3, "ratio {ratio}: ε = {eps}");
        // The closed form is the adjusted least squares fit, which has no constraint to
        // relax (the Li–Griffiths fit it falls back on relaxes its own: ellipsoid.rs).
        assert!(!result.warnings.iter().any(|w| matches!(w, Warning::ConstraintRelaxed { .. })));
    }
}

#[test]
fn raw_counts_and_gauss_are_equally_accurate() {
    let out = simulate(Coverage::Full, 2000, 0.01, 11);
    let eps_of = |scale: f64, shift: f64| {
        let samples: Vec<_> = out.samples.iter().map(|h| h * scale + Vector3::repeat(shift)).collect();
        let r = fit(&samples, &FitOptions::default()).unwrap();
        let mut truth = out.distortion;
        truth.field *= scale;
        truth.offset = truth.offset * scale + Vector3::repeat(shift);
        vector_error(&r.calibration, &truth)
    };
    let reference = eps_of(1.0, 0.0);
    // Gauss (radius ≈ 0.3), counts (offset 6000, radius ≈ 1000), tesla (radius 5e-6).
    for (scale, shift) in [(0.006, 0.0), (20.0, 6000.0), (1e-7, 1e-5)] {
        let e = eps_of(scale, shift);
        assert!((e - reference).abs() < 1e-6 * reference, "scale {scale}: {e} vs {reference}");
    }
}

/// RMS of `|calibrated|` about its mean, relative to the mean.
fn rms_about_mean(c: &magfit::Calibration, samples: &[Vector3<f64>]) -> f64 {
    let m: Vec<f64> = samples.iter().map(|h| c.apply(h).norm()).collect();
    let mean = m.iter().sum::<f64>() / m.len() as f64;
    (m.iter().map(|x| (x / mean - 1.0).powi(2)).sum::<f64>() / m.len() as f64).sqrt()
}

#[test]
fn refinement_beats_the_closed_form_on_full_coverage() {
    // Without the noise correction the geometric optimum beats the Li–Griffiths closed
    // form (its weighting). With it, the closed form is adjusted least squares
    // (consistent) and the refinement's optimum is corrected only where the correction is
    // at least its statistical spread: at N 1000 and σ 2 % it rarely is, and the optimum
    // keeps a bias of about a quarter of its spread — over these 20 fits RMS ε 0.321 %
    // against the consistent closed form's 0.312 % (corrected every time: 0.311 %). It
    // may lose that much, no more.
    let rms = |e: f64| (e / 20.0).sqrt();
    let (mut lg2, mut ml2, mut als2, mut fit2) = (0.0, 0.0, 0.0, 0.0);
    for seed in 0..20 {
        let out = simulate(Coverage::Full, 1000, 0.02, seed);
        let plain = FitOptions { noise_correction: false, ..Default::default() };
        let lg = fit(&out.samples, &FitOptions { refine: false, ..plain }).unwrap();
        let ml = fit(&out.samples, &plain).unwrap();
        let als = fit(&out.samples, &FitOptions { refine: false, ..Default::default() }).unwrap();
        let refined = fit(&out.samples, &FitOptions::default()).unwrap();
        // The geometric optimum has the least residual.
        assert!(
            rms_about_mean(&ml.calibration, &out.samples) <= rms_about_mean(&lg.calibration, &out.samples)
        );
        lg2 += vector_error(&lg.calibration, &out.distortion).powi(2);
        ml2 += vector_error(&ml.calibration, &out.distortion).powi(2);
        als2 += vector_error(&als.calibration, &out.distortion).powi(2);
        fit2 += vector_error(&refined.calibration, &out.distortion).powi(2);
    }
    assert!(ml2 <= lg2, "RMS ε optimum {} Li–Griffiths {}", rms(ml2), rms(lg2));
    assert!(fit2 <= ml2 * (1.0 + 1e-9), "RMS ε fit {} optimum {}", rms(fit2), rms(ml2));
    assert!(rms(fit2) <= 1.04 * rms(als2), "RMS ε fit {} adjusted least squares {}", rms(fit2), rms(als2));
}

#[test]
fn field_strength_scales_the_matrix() {
    let out = simulate(Coverage::Full, 1000, 0.005, 3);
    let r = fit(&out.samples, &FitOptions { field: Some(50.0), ..Default::default() }).unwrap();
    assert_eq!(r.calibration.field, 50.0);
    let mean: f64 = out.samples.iter().map(|h| r.calibration.apply(h).norm()).sum::<f64>() / 1000.0;
    assert!((mean - 50.0).abs() < 0.05, "mean |calibrated| = {mean}");
}

#[test]
fn each_model_recovers_its_own_distortion_and_auto_picks_it() {
    let grid = magfit::sphere_grid(800);
    let mut rng = Random::new(9);
    let offset = Vector3::new(30.0, -10.0, 5.0);
    let cases = [
        (Model::Sphere, Matrix3::identity()),
        (Model::Axis, Matrix3::from_diagonal(&Vector3::new(1.2, 0.9, 1.05))),
        (Model::Ellipsoid, Matrix3::new(1.1, 0.08, -0.05, 0.08, 0.95, 0.06, -0.05, 0.06, 1.0)),
    ];
    for (model, w) in cases {
        let samples: Vec<_> = grid
            .iter()
            .map(|u| w * u * 100.0 + offset + Vector3::new(rng.normal(), rng.normal(), rng.normal()) * 0.5)
            .collect();
        let truth = magfit::Distortion { field: 100.0, w, offset };
        let own = fit(&samples, &FitOptions { model, ..Default::default() }).unwrap();
        assert!(vector_error(&own.calibration, &truth) < 2e-3, "{model:?}");
        let auto = fit(&samples, &FitOptions { model: Model::Auto, ..Default::default() }).unwrap();
        assert_eq!(auto.model, model);
    }
}

#[test]
fn partial_coverage_does_not_let_the_refinement_run_away() {
    // On a 50° cap the unguarded refinement drifts to a huge, flat ellipsoid.
    let mut rejected = 0;
    for seed in 0..10 {
        let out = simulate(Coverage::Cap(50.0), 500, 0.01, seed);
        let closed = fit(&out.samples, &FitOptions { refine: false, ..Default::default() }).unwrap();
        let r = fit(&out.samples, &FitOptions::default()).unwrap();
        let (c0, c1) = (&closed.calibration, &r.calibration);
        // Whatever is kept stays near the closed form's field and offset.
        assert!((c1.field / c0.field - 1.0).abs() < 0.5);
        assert!((c1.offset - c0.offset).norm() < 0.75 * c0.field);
        if r.warnings.iter().any(|w| matches!(w, Warning::RefinementRejected { .. })) {
            rejected += 1;
            assert!(!r.refined);
            assert_eq!(c1.offset, c0.offset);
        }
    }
    assert!(rejected > 0, "no runaway detected on a 50° cap");
}

#[test]
fn named_errors_for_bad_data() {
    let opts = FitOptions::default();
    let few: Vec<_> = magfit::sphere_grid(8);
    assert_eq!(fit(&few, &opts), Err(Error::TooFewSamples { needed: 9, got: 8 }));
    let sphere = FitOptions { model: Model::Sphere, ..opts };
    assert!(fit(&magfit::sphere_grid(4), &sphere).is_ok());

    let same = vec![Vector3::new(1.0, 2.0, 3.0); 100];
    assert_eq!(fit(&same, &opts), Err(Error::Identical));

    let mut bad = magfit::sphere_grid(100);
    bad[17].y = f64::NAN;
    assert_eq!(fit(&bad, &opts), Err(Error::NonFinite { index: 17 }));

    let plane = Simulation::new(Coverage::Plane, 500, 1).run();
    for model in [Model::Sphere, Model::Axis, Model::Ellipsoid, Model::Auto] {
        let e = fit(&plane.samples, &FitOptions { model, ..opts }).unwrap_err();
        assert!(matches!(e, Error::Planar { .. }), "{model:?}: {e}");
        assert!(e.to_string().contains("rotate about another axis"));
    }
}

#[test]
fn huge_values_fit_without_overflow() {
    let samples: Vec<_> =
        magfit::sphere_grid(200).iter().map(|u| u * 1e300 + Vector3::new(2e300, 0.0, 0.0)).collect();
    let r = fit(&samples, &FitOptions::default()).unwrap();
    assert!((r.calibration.offset.x / 2e300 - 1.0).abs() < 1e-9);
    assert!((r.calibration.field / 1e300 - 1.0).abs() < 1e-9);
    assert!(r.residual_rms < 1e-9);
}

#[test]
fn a_long_still_stretch_does_not_spoil_a_large_recording() {
    // 200 000 samples, a third of them with the sensor lying still: the refinement (the
    // spread subset, then every sample) stays within the property-test bound of the
    // moving part.
    let mut s = Simulation::new(Coverage::Full, 200_000, 21);
    s.parts = random_distortion(&mut Random::new(5), s.field);
    s.noise = 0.01 * s.field;
    let mut out = s.run();
    let still = out.distortion.reading(&out.directions[0]);
    for (h, u) in out.samples.iter_mut().zip(&out.directions).take(66_000) {
        // Same direction, each its own noise.
        *h = still + (*h - out.distortion.reading(u));
    }
    let r = fit(&out.samples, &FitOptions::default()).unwrap();
    assert!(r.refined);
    let eps = vector_error(&r.calibration, &out.distortion);
    let bound = 0.5 * 0.01 * (1000.0f64 / 134_000.0).sqrt();
    assert!(eps < bound, "ε = {eps}, bound {bound}");
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

    /// Whatever the input, every model and the judgement return a value or a named
    /// error; nothing panics and no calibration comes back non-finite.
    #[test]
    fn arbitrary_input_never_panics(
        raw in proptest::collection::vec((-1e6f64..1e6, -1e6f64..1e6, -1e6f64..1e6), 0..40),
        repeat in 1usize..4,
    ) {
        let samples: Vec<Vector3<f64>> = raw
            .iter()
            .flat_map(|&(x, y, z)| std::iter::repeat_n(Vector3::new(x, y, z), repeat))
            .collect();
        for model in [Model::Sphere, Model::Axis, Model::Ellipsoid, Model::Auto] {
            for refine in [false, true] {
                if let Ok(r) = fit(&samples, &FitOptions { model, refine, ..FitOptions::default() }) {
                    let c = r.calibration;
                    prop_assert!(c.offset.iter().chain(c.matrix.iter()).all(|v| v.is_finite()));
                    prop_assert!(c.field.is_finite() && c.field > 0.0);
                }
            }
        }
        let j = magfit::judge::judge(&samples, magfit::fit(&samples, &Default::default()), &Default::default());
        prop_assert!(j.fuzzy_error.is_finite());
    }
}

#[test]
fn noise_bias_is_removed_so_the_error_keeps_falling_with_n() {
    // σ = 6 % of the field on full turns (as `magfit simulate --random-distortion --noise 3
    // --coverage full` draws them): the geometric optimum is biased by 0.5–1 % whatever N
    // (issue 38); the corrected fit falls with N as its variance does.
    for seed in 1..=3u64 {
        let mut errors = Vec::new();
        for n in [10_000, 30_000] {
            let mut s = Simulation::new(Coverage::Full, n, seed);
            s.parts = random_distortion(&mut Random::new(seed ^ 0x6d61_6766_6974), s.field);
            s.noise = 0.06 * s.field;
            let out = s.run();
            let r = fit(&out.samples, &FitOptions::default()).unwrap();
            let noise = r.noise.expect("corrected");
            let eps = vector_error(&r.calibration, &out.distortion);
            let optimum = vector_error(&noise.optimum, &out.distortion);
            // σ estimated within 2 % by the residual and by adjusted least squares.
            assert!((noise.sigma / s.noise - 1.0).abs() < 0.02, "seed {seed}: σ {}", noise.sigma);
            let als = noise.sigma_closed_form.expect("the ALS closed form");
            assert!((als / s.noise - 1.0).abs() < 0.02, "seed {seed}: ALS σ {als}");
            // The bias stays; the corrected error is below it at 10 000, far below at 30 000.
            let share = if n == 10_000 { 0.7 } else { 0.3 };
            assert!(optimum > 0.005 && eps < share * optimum, "seed {seed} n {n}: ε {eps} optimum {optimum}");
            errors.push(eps);
        }
        assert!(errors[0] < 0.006 && errors[1] < 0.0025, "seed {seed}: {errors:?}");
    }
}

#[test]
fn noise_that_differs_between_axes_is_estimated_per_axis_and_removed() {
    // A sensor's axes are read apart and need not be equally noisy (a QMC5883L at rest:
    // 72, 57 and 151 counts). One variance for all three leaves the shape pulled along
    // the noisiest axis; the per-axis correction removes it.
    let relative = [0.03, 0.02, 0.08];
    for seed in 1..=3u64 {
        let mut s = Simulation::new(Coverage::Full, 30_000, seed);
        s.parts = random_distortion(&mut Random::new(seed ^ 0x6178_6573), s.field);
        s.noise = 0.0;
        let clean = s.run();
        let mut rng = Random::new(seed ^ 0x6e6f_6973);
        let noisy: Vec<_> = clean
            .samples
            .iter()
            .map(|h| h + magfit::nalgebra::Vector3::from_fn(|k, _| relative[k] * s.field * rng.normal()))
            .collect();
        let r = fit(&noisy, &FitOptions::default()).unwrap();
        let noise = r.noise.expect("corrected");
        for (k, (sigma, share)) in noise.sigma_axes.iter().zip(relative).enumerate() {
            let ratio = sigma / (share * s.field);
            println!("seed {seed} axis {k}: σ ratio {ratio:.3}");
            assert!((ratio - 1.0).abs() < 0.07, "seed {seed} axis {k}: σ {:?}", noise.sigma_axes);
        }
        let eps = vector_error(&r.calibration, &clean.distortion);
        let optimum = vector_error(&noise.optimum, &clean.distortion);
        println!("seed {seed}: ε {eps} optimum {optimum}");
        assert!(optimum > 0.004 && eps < 0.3 * optimum, "seed {seed}: ε {eps} optimum {optimum}");
    }
}
