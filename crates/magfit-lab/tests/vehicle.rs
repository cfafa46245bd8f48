//! Level-turn calibration against the truth of simulated drives: the heading error it
//! leaves, against the one it predicts.

use magfit::fit::planar::{fit_planar, PlanarOptions};
use magfit::nalgebra::{Rotation3, Vector3};
use magfit_lab::heading::auc;
use magfit_lab::sim::{random_distortion, Random};
use magfit_lab::vehicle::Drive;

fn downs(acc: &[Vector3<f64>]) -> Vec<Option<Vector3<f64>>> {
    acc.iter().map(|a| (-a).try_normalize(1e-9)).collect()
}

/// A random drive: 0.3–3 circles either way, 60–1500 samples, pitch and roll up to 5°,
/// noise 0.2–2 %, a random distortion, the compass turned on the vehicle by any yaw.
fn random_drive(seed: u64) -> Drive {
    let mut rng = Random::new(9000 + seed);
    let parts = random_distortion(&mut rng, 50.0);
    let turns = rng.range(0.3, 3.0) * if rng.uniform() < 0.5 { 1.0 } else { -1.0 };
    let samples = 60 + (rng.uniform() * 1440.0) as usize;
    let mut drive = Drive::new(samples, turns, parts, 9000 + seed);
    drive.tilt_deg = rng.range(0.0, 5.0);
    drive.noise = rng.range(0.002, 0.02);
    drive.inclination_deg = rng.range(-70.0, 70.0);
    drive.mount =
        Rotation3::from_axis_angle(&Vector3::z_axis(), rng.range(0.0, std::f64::consts::TAU)).into_inner();
    drive
}

#[test]
fn the_predicted_heading_error_of_level_turns_ranks_and_sizes_the_actual_one() {
    let mut rows = Vec::new();
    for seed in 0..240u64 {
        let drive = random_drive(seed);
        let driven = drive.run();
        let options = PlanarOptions {
            inclination_deg: Some(drive.inclination_deg),
            field: Some(drive.field),
            ..Default::default()
        };
        let Ok(fit) = fit_planar(&driven.readings, Some(&downs(&driven.acc)), &options) else { continue };
        rows.push((
            fit.predicted_heading_error_deg,
            drive.level_heading_error(&fit.calibration, &fit.alignment),
            fit.largest_gap_deg,
        ));
    }
    assert!(rows.len() >= 200, "{} drives fitted", rows.len());
    let scored: Vec<(f64, bool)> = rows.iter().map(|&(p, a, _)| (p, a > 1.0)).collect();
    let auc = auc(&scored);
    let mut ratios: Vec<f64> = rows.iter().map(|(p, a, _)| a / p).collect();
    ratios.sort_by(f64::total_cmp);
    let median = ratios[ratios.len() / 2];
    let bad = scored.iter().filter(|s| s.1).count();
    let full: Vec<f64> = rows.iter().filter(|r| r.2 == 0.0).map(|r| r.1).collect();
    eprintln!(
        "{} drives, {bad} over 1°: AUC {auc:.3}, actual/predicted median {median:.2}, 10–90 % {:.2}–{:.2}; \
         {} full circles, worst {:.2}°",
        rows.len(),
        ratios[ratios.len() / 10],
        ratios[ratios.len() * 9 / 10],
        full.len(),
        full.iter().copied().fold(0.0, f64::max)
    );
    assert!(auc >= 0.9, "AUC {auc}");
    assert!((0.5..=1.5).contains(&median), "median actual/predicted {median}");
    // Full circles calibrate; no drive far off is predicted good.
    assert!(full.iter().all(|&a| a < 2.5), "a full circle {:?}", full.iter().copied().fold(0.0, f64::max));
    let missed: Vec<_> = rows.iter().filter(|&&(p, a, _)| a > 5.0 && p < 2.0).collect();
    assert!(missed.is_empty(), "off by more than 5° yet predicted under 2°: {missed:?}");
}
