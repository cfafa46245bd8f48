//! Robust fitting on simulated faults with a known truth: what is found, and how close
//! the calibration stays to the clean one.

use magfit::faults::FaultKind;
use magfit::fit::robust::{fit_robust, RobustFit, RobustOptions};
use magfit::{fit, vector_error, FitOptions};
use magfit_lab::sim::{random_distortion, Coverage, Faults, Glitch, Random, Simulated, Simulation};

const FIELD: f64 = 50.0;

/// 3000 samples of a randomly distorted sensor turned through every direction, 1 % noise.
fn recording(seed: u64, coverage: Coverage) -> Simulated {
    let mut s = Simulation::new(coverage, 3000, seed);
    s.parts = random_distortion(&mut Random::new(seed ^ 0x5eed), FIELD);
    s.noise = 0.01 * FIELD;
    s.run()
}

fn robust(samples: &[magfit::nalgebra::Vector3<f64>]) -> RobustFit {
    fit_robust(samples, &FitOptions::default(), &RobustOptions::default()).unwrap()
}

/// Precision and recall of the samples left out against those made bad.
fn detection(found: &RobustFit, bad: &[bool]) -> (f64, f64) {
    let dropped = found.inliers.iter().filter(|&&k| !k).count();
    let hits = found.inliers.iter().zip(bad).filter(|(&k, &b)| !k && b).count();
    let truly = bad.iter().filter(|&&b| b).count();
    (hits as f64 / dropped.max(1) as f64, hits as f64 / truly.max(1) as f64)
}

#[test]
fn on_clean_data_the_robust_fit_is_the_plain_fit() {
    for seed in 0..6 {
        let coverage = if seed % 2 == 0 { Coverage::Full } else { Coverage::Walk };
        let out = recording(seed, coverage);
        let plain = fit(&out.samples, &FitOptions::default()).unwrap().calibration;
        let r = robust(&out.samples);
        let c = r.fit.calibration;
        let moved = (c.offset - plain.offset).norm() / plain.field;
        let matrix = (c.matrix - plain.matrix).amax();
        assert!(moved < 5e-4 && matrix < 5e-4, "seed {seed}: offset moved {moved:e}, matrix {matrix:e}");
        assert!(r.dropped() <= 3, "seed {seed}: {} dropped of clean data: {:?}", r.dropped(), r.faults);
    }
}

#[test]
fn twenty_percent_gross_outliers_cost_at_most_half_again_the_clean_error() {
    for seed in 0..4 {
        let out = recording(seed, Coverage::Full);
        let clean =
            vector_error(&fit(&out.samples, &FitOptions::default()).unwrap().calibration, &out.distortion);
        let mut samples = out.samples.clone();
        let bad = Faults { outliers: 0.2, ..Faults::default() }.apply(
            &mut samples,
            &out.distortion,
            &mut Random::new(seed),
        );
        let plain =
            vector_error(&fit(&samples, &FitOptions::default()).unwrap().calibration, &out.distortion);
        let r = robust(&samples);
        let e = vector_error(&r.fit.calibration, &out.distortion);
        let (precision, recall) = detection(&r, &bad);
        assert!(
            e <= 1.5 * clean.max(1e-3),
            "seed {seed}: robust ε {e:.5} vs clean {clean:.5} (plain {plain:.3})"
        );
        assert!(
            precision >= 0.9 && recall >= 0.9,
            "seed {seed}: precision {precision:.3} recall {recall:.3}"
        );
        assert!(plain > 10.0 * e, "seed {seed}: the outliers should have mattered: plain ε {plain:.4}");
    }
}

#[test]
fn each_fault_kind_is_found_and_costs_little() {
    let cases: [(&str, Faults, FaultKind); 6] = [
        ("spikes", Faults { outliers: 0.05, ..Faults::default() }, FaultKind::Spike),
        ("zeros", Faults { glitch: Some((Glitch::Zeros, 0.02)), ..Faults::default() }, FaultKind::Zeros),
        ("stuck", Faults { glitch: Some((Glitch::Stuck, 0.05)), ..Faults::default() }, FaultKind::Stuck),
        (
            "overflow",
            Faults { glitch: Some((Glitch::Overflow, 0.01)), ..Faults::default() },
            FaultKind::Saturated,
        ),
        (
            "disturbance",
            Faults { disturbance: Some((1000, 300, 0.15)), ..Faults::default() },
            FaultKind::Disturbance,
        ),
        ("saturation", Faults::default(), FaultKind::Saturated),
    ];
    for seed in 0..3 {
        for (name, faults, kind) in cases {
            let out = recording(seed, Coverage::Walk);
            let clean = vector_error(
                &fit(&out.samples, &FitOptions::default()).unwrap().calibration,
                &out.distortion,
            );
            let mut samples = out.samples.clone();
            let faults = if name == "saturation" {
                // Clip the largest axis at the level 4 % of its readings exceed.
                let mut v: Vec<f64> =
                    samples.iter().flat_map(|s| s.iter().map(|x| x.abs()).collect::<Vec<_>>()).collect();
                v.sort_by(f64::total_cmp);
                Faults { saturate: Some(v[v.len() * 99 / 100]), ..faults }
            } else {
                faults
            };
            let bad = faults.apply(&mut samples, &out.distortion, &mut Random::new(seed + 40));
            let r = robust(&samples);
            let e = vector_error(&r.fit.calibration, &out.distortion);
            let (mut precision, recall) = detection(&r, &bad);
            // The readings beside a clip are left out on purpose: the precision is that of
            // the rest.
            let beside: usize = r.faults.iter().map(|f| f.beside).sum();
            if beside > 0 {
                let dropped = r.dropped();
                precision = precision * dropped as f64 / (dropped - beside) as f64;
            }
            assert!(r.faults.iter().any(|f| f.kind == kind), "{name} seed {seed}: {:?}", r.faults);
            assert!(
                precision >= 0.9 && recall >= 0.9,
                "{name} seed {seed}: precision {precision:.3} recall {recall:.3}"
            );
            assert!(e <= 1.5 * clean.max(1e-3), "{name} seed {seed}: ε {e:.5} vs clean {clean:.5}");
        }
    }
}

#[test]
fn drift_is_reported_and_a_steady_offset_is_not() {
    for seed in 0..3 {
        let out = recording(seed, Coverage::Walk);
        let r = robust(&out.samples);
        assert!(!r.faults.iter().any(|f| f.kind == FaultKind::Drift), "seed {seed}: {:?}", r.faults);
        let mut samples = out.samples.clone();
        Faults { drift: 0.1, ..Faults::default() }.apply(
            &mut samples,
            &out.distortion,
            &mut Random::new(seed),
        );
        let r = robust(&samples);
        let drift = r.faults.iter().find(|f| f.kind == FaultKind::Drift);
        let size = drift.and_then(|f| f.size).unwrap_or(0.0);
        // Thirds centred at 1/6 and 5/6 of the recording: 2/3 of the drift apart, in units
        // of the field as calibrated (the matrix scales it by up to 1.6).
        assert!(size > 0.03 && size < 0.15, "seed {seed}: {:?}", r.faults);
        // The ranges are the first and the last third of the inliers.
        let ranges = &drift.expect("drift found").ranges;
        let kept: Vec<usize> = (0..samples.len()).filter(|&i| r.inliers[i]).collect();
        let third = kept.len() / 3;
        assert_eq!(
            ranges[..],
            [(kept[0], kept[third - 1] + 1), (kept[kept.len() - third], kept[kept.len() - 1] + 1)]
        );
    }
}

/// A hand-turned walk of `n` samples with noise `noise` (a share of the field) and a random
/// distortion, and its samples with y clipped at the reading `percentile` % up the sorted
/// ones: the simulation, the clipped samples, the limit.
fn walk_clipped_on_y(
    seed: u64,
    n: usize,
    noise: f64,
    percentile: usize,
) -> (Simulated, Vec<magfit::nalgebra::Vector3<f64>>, f64) {
    let mut s = Simulation::new(Coverage::Walk, n, seed);
    s.parts = random_distortion(&mut Random::new(seed ^ 0xc11b), FIELD);
    s.noise = noise * FIELD;
    let out = s.run();
    let mut y: Vec<f64> = out.samples.iter().map(|h| h.y).collect();
    y.sort_by(f64::total_cmp);
    let limit = y[percentile * y.len() / 100];
    let clipped =
        out.samples.iter().map(|h| magfit::nalgebra::Vector3::new(h.x, h.y.min(limit), h.z)).collect();
    (out, clipped, limit)
}

#[test]
fn readings_beside_a_clip_are_left_out_with_it() {
    // A noisy sensor (6 % of the field) turned by hand, y clipped at its 90th percentile.
    // Of the readings near the limit, those the noise pushed past it are pinned there and
    // left out; the ones it pulled inward would stay and pull the fit in on that side.
    // Their neighbours in time read near the limit too: they are left out with them.
    let (mut kept_beside, mut kept_pinned) = (0.0, 0.0);
    for seed in 1..=5u64 {
        let (out, clipped, limit) = walk_clipped_on_y(seed, 10_000, 0.06, 90);
        let found = robust(&clipped);
        let saturation = found.faults.iter().find(|f| f.kind == FaultKind::Saturated).expect("named");
        let pinned = clipped.iter().filter(|h| h.y == limit).count();
        assert_eq!((saturation.axis, saturation.count - saturation.beside), (Some(1), pinned));
        let eps = vector_error(&found.fit.calibration, &out.distortion);
        // What leaving out only the pinned readings gives.
        let rest: Vec<_> = clipped.iter().copied().filter(|h| h.y < limit).collect();
        let only_pinned =
            vector_error(&fit(&rest, &FitOptions::default()).unwrap().calibration, &out.distortion);
        println!("seed {seed}: beside {} ε {eps} only the pinned left out {only_pinned}", saturation.beside);
        // Measured: 0.22–0.47 % against 0.63–1.59 %.
        assert!(
            saturation.beside > 0 && eps < 0.005 && eps < 0.7 * only_pinned,
            "seed {seed}: ε {eps}, {only_pinned}"
        );
        (kept_beside, kept_pinned) = (kept_beside + eps, kept_pinned + only_pinned);
    }
    assert!(kept_beside < 0.5 * kept_pinned, "{kept_beside} against {kept_pinned}");
}

#[test]
fn a_clip_on_an_exact_ellipsoid_leaves_little_to_extrapolate() {
    // White noise on an ellipsoid: the fit does not move with the directions it is given
    // beyond what the noise explains, so the clip's extrapolation stays small; the range
    // cut off is measured against the true ellipsoid's extent along the axis.
    use magfit::pipeline::{calibrate, Options};
    for seed in 1..=3u64 {
        for percentile in [80, 90] {
            let (out, clipped, limit) = walk_clipped_on_y(seed, 5000, 0.01, percentile);
            let judged = calibrate(clipped, &Options::default()).judgement;
            let clip = judged.clip.expect("a clipped axis is extrapolated");
            let d = &out.distortion;
            let half = d.field * d.w.row(1).norm();
            let beyond = (d.offset.y + half - limit) / (2.0 * half);
            println!("seed {seed} p{percentile}: {clip:?}, true beyond {beyond}");
            assert_eq!(clip.axis, 1);
            // Measured: within 0.0011 of the true share, error at most 0.07 %.
            assert!((clip.beyond - beyond).abs() < 0.005, "seed {seed} p{percentile}: {clip:?}, {beyond}");
            assert!(clip.error < 0.003, "seed {seed} p{percentile}: {clip:?}");
        }
    }
}
