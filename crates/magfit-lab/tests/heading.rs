//! The alignment and the heading against the simulator's truth: installation rotations up
//! to 10° recovered within their 95 % radius, a swapped axis named, and the predicted
//! heading error set against the actual one on simulated windows.

use magfit::heading::{align, predicted_error_deg, predicted_error_tilted_deg, still_pairs};
use magfit::nalgebra::{Matrix3, Rotation3, Unit};
use magfit_lab::heading::{auc, level_heading_error, tilted_heading_error, Imu};
use magfit_lab::sim::{random_distortion, Coverage, Random, Simulation};

const GRAVITY: f64 = 9.80665;

fn imu(coverage: Coverage, samples: usize, seed: u64, misalignment: Matrix3<f64>) -> Imu {
    let mut magnetometer = Simulation::new(coverage, samples, seed);
    magnetometer.parts = random_distortion(&mut Random::new(seed ^ 0x5eed), 50.0);
    magnetometer.inclination_deg = 64.0;
    Imu { magnetometer, misalignment, gravity: GRAVITY, acc_noise: 0.02 }
}

/// The rotation part of `m` (its polar factor).
fn rotation_part(m: &Matrix3<f64>) -> Matrix3<f64> {
    let svd = m.svd(true, true);
    svd.u.unwrap() * svd.v_t.unwrap()
}

fn angle_deg(m: &Matrix3<f64>) -> f64 {
    libm::acos(((m.trace() - 1.0) / 2.0).clamp(-1.0, 1.0)).to_degrees()
}

/// Calibrate the magnetometer, then align it with the accelerometer's still samples.
fn calibrate_and_align(imu: &Imu) -> Option<(magfit::Calibrated, magfit::Calibration, align::Alignment)> {
    let out = imu.run();
    let calibrated = magfit::calibrate(out.magnetometer.samples.clone(), &magfit::Options::default());
    let calibration = *calibrated.calibration()?;
    let all = vec![true; out.acc.len()];
    let (_, down, field) = still_pairs(&out.magnetometer.samples, &out.acc, &all, &calibration, false);
    let a = align::align(&down, &field, Some(imu.magnetometer.inclination_deg)).ok()?;
    Some((calibrated, calibration, a))
}

#[test]
fn installation_rotations_up_to_ten_degrees_are_recovered_within_their_95_percent_radius() {
    let draws = 200;
    let mut covered = 0;
    let mut worst: f64 = 0.0;
    for seed in 0..draws {
        let mut rng = Random::new(1000 + seed);
        let axis = Unit::new_normalize(rng.direction());
        let truth = Rotation3::from_axis_angle(&axis, rng.range(0.0, 10.0).to_radians()).into_inner();
        let imu = imu(Coverage::Full, 300, 1000 + seed, truth);
        let (_, calibration, a) = calibrate_and_align(&imu).expect("a full sphere of still poses aligns");
        // The calibrated axes are the magnetometer's turned by the rotation the fit leaves
        // in A·W: the alignment to find is the truth after undoing it.
        let distortion = imu.magnetometer.parts.distortion(imu.magnetometer.field);
        let left = rotation_part(&(calibration.matrix * distortion.w));
        let effective = truth * left.transpose();
        let error = angle_deg(&(a.rotation() * effective.transpose()));
        worst = worst.max(error);
        if error <= a.uncertainty_deg {
            covered += 1;
        }
    }
    let share = covered as f64 / draws as f64;
    eprintln!("the 95 % radius covers {covered} of {draws} draws; the largest error {worst:.3}°");
    assert!(
        (0.90..=0.99).contains(&share),
        "the 95 % radius covers {share} of {draws} draws (worst {worst:.3}°)"
    );
}

#[test]
fn a_swapped_pair_of_axes_is_named() {
    // x and y swapped in the wiring, and a 3° rotation on top.
    let swap = Matrix3::new(0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0);
    let tilt = Rotation3::from_euler_angles(0.03, -0.02, 0.04).into_inner();
    for seed in 0..10 {
        let imu = imu(Coverage::Full, 300, 50 + seed, tilt * swap);
        let (_, _, a) = calibrate_and_align(&imu).expect("aligns");
        assert_eq!(a.axes.as_deref(), Some("+y,+x,+z"), "seed {seed}");
        assert!(a.mirrored());
        assert!(a.angle_deg < 4.0, "{}", a.angle_deg);
    }
    // A z axis wired upside down with x and y swapped: a proper rotation (the MPU-9250's
    // magnetometer against its accelerometer).
    let mpu = Matrix3::new(0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, -1.0);
    let (_, _, a) = calibrate_and_align(&imu(Coverage::Full, 300, 7, mpu)).expect("aligns");
    assert_eq!(a.axes.as_deref(), Some("+y,+x,-z"));
    assert!(!a.mirrored() && a.angle_deg < 4.0, "{}", a.angle_deg);
}

#[test]
fn the_predicted_heading_error_ranks_and_sizes_the_actual_one() {
    // Per window: (predicted, actual) over level attitudes, and the same over tilted ones.
    let mut level: Vec<(f64, f64)> = Vec::new();
    let mut tilted: Vec<(f64, f64)> = Vec::new();
    for seed in 0..240u64 {
        let mut rng = Random::new(5000 + seed);
        let coverage = match seed % 4 {
            0 => Coverage::Full,
            1 => Coverage::Cap(rng.range(60.0, 150.0)),
            2 => Coverage::Band(rng.range(40.0, 100.0)),
            _ => Coverage::Walk,
        };
        let samples = 80 + (rng.uniform() * 320.0) as usize;
        let axis = Unit::new_normalize(rng.direction());
        let truth = Rotation3::from_axis_angle(&axis, rng.range(0.0, 5.0).to_radians()).into_inner();
        let imu = imu(coverage, samples, 5000 + seed, truth);
        let Some((calibrated, calibration, a)) = calibrate_and_align(&imu) else { continue };
        let Some(e) = calibrated.judgement.predicted_error else { continue };
        let (i, c) = (imu.magnetometer.inclination_deg, a.covariance_matrix());
        let distortion = imu.magnetometer.parts.distortion(imu.magnetometer.field);
        level.push((
            predicted_error_deg(e, i, Some(&c)),
            level_heading_error(&imu, &distortion, &calibration, &a.rotation()),
        ));
        tilted.push((
            predicted_error_tilted_deg(e, i, Some(&c)),
            tilted_heading_error(&imu, &distortion, &calibration, &a.rotation()),
        ));
    }
    assert!(level.len() >= 200, "{} windows", level.len());
    for (what, rows) in [("level", &level), ("tilted", &tilted)] {
        // Bad: an actual heading error over 1°.
        let scored: Vec<(f64, bool)> = rows.iter().map(|&(p, a)| (p, a > 1.0)).collect();
        let auc = auc(&scored);
        let mut ratios: Vec<f64> = rows.iter().map(|(p, a)| a / p).collect();
        ratios.sort_by(f64::total_cmp);
        let median = ratios[ratios.len() / 2];
        let bad = scored.iter().filter(|s| s.1).count();
        eprintln!(
            "{what}: {} windows, {bad} over 1°: AUC {auc:.3}, actual/predicted median {median:.2}, 10–90 % {:.2}–{:.2}",
            rows.len(),
            ratios[ratios.len() / 10],
            ratios[ratios.len() * 9 / 10]
        );
        assert!(auc >= 0.85, "{what}: AUC {auc}");
        // The prediction is the 80 % point of ε, not its RMS: the typical window sits below it.
        assert!((0.5..=1.3).contains(&median), "{what}: median actual/predicted {median}");
    }
}
