//! The attitude-aided fit against the truth of simulated flights: the compass's rotation
//! among the firmwares' standard ones, the motor term, and the heading error it leaves
//! against the one it predicts, with an attitude whose yaw is off by a slowly wandering
//! error (an estimator's).

use magfit::fit::attitude::{fit_attitude, AttitudeModel, AttitudeOptions};
use magfit::heading::rotation::{distinct, StandardRotation};
use magfit::heading::{heading, wrap_deg};
use magfit::nalgebra::{Rotation3, UnitQuaternion, Vector3};
use magfit_lab::heading::auc;
use magfit_lab::sim::{random_distortion, Random};
use magfit_lab::vehicle::Drive;
const YAW_SCALE: f64 = 1.0;

/// A random flight: 0.5–4 circles, 200–3000 samples, roll and pitch swinging to 0–40°,
/// noise 0.2–2 %, a random distortion, a compass mounted by any standard rotation, a motor
/// field of 0–0.3 % of the field per ampere; and the attitude's yaw error, 0–3° RMS.
fn random_flight(seed: u64) -> (Drive, StandardRotation, f64) {
    let mut rng = Random::new(7000 + seed);
    let parts = random_distortion(&mut rng, 50.0);
    let turns = rng.range(0.5, 4.0) * if rng.uniform() < 0.5 { 1.0 } else { -1.0 };
    let samples = 200 + (rng.uniform() * 2800.0) as usize;
    let mut drive = Drive::new(samples, turns, parts, 7000 + seed);
    drive.tilt_deg = rng.range(0.0, 40.0);
    drive.noise = rng.range(0.002, 0.02);
    drive.inclination_deg = rng.range(-70.0, 70.0);
    let rotations: Vec<&StandardRotation> = distinct().collect();
    let mount = *rotations[(rng.uniform() * rotations.len() as f64) as usize % rotations.len()];
    drive.mount = mount.matrix();
    drive.motor_field = Vector3::new(rng.normal(), rng.normal(), rng.normal()) * (0.0017 * drive.field);
    let yaw_error = rng.range(0.0, 3.0) * YAW_SCALE;
    (drive, mount, yaw_error)
}

/// The level heading error of a fit against the flight's truth, degrees RMS over every 10°
/// of heading at 20 A: whole, and without its constant part (the mean of the attitude's yaw
/// error, which the fit takes for the compass's mounting).
fn actual(drive: &Drive, fit: &magfit::fit::attitude::AttitudeFit) -> (f64, f64) {
    let distortion = drive.parts.distortion(drive.field);
    let world = drive.world();
    let u = fit.alignment.to_rotation_matrix().into_inner();
    let k = fit.motor.unwrap_or_else(Vector3::zeros);
    let errors: Vec<f64> = (0..36)
        .map(|j| {
            let yaw = Rotation3::from_axis_angle(&Vector3::z_axis(), (j as f64 * 10.0).to_radians());
            // The distortion reads unit directions.
            let e = yaw.inverse() * world;
            let raw = distortion.reading(&(drive.mount.transpose() * e)) + drive.motor_field * 20.0;
            let c = u * fit.calibration.matrix * (raw - fit.calibration.offset - k * 20.0);
            let (h, t) =
                (heading(&Vector3::z(), &c, &Vector3::x()), heading(&Vector3::z(), &e, &Vector3::x()));
            wrap_deg(h.unwrap_or(0.0) - t.unwrap_or(180.0))
        })
        .collect();
    let rms = |e: &[f64]| (e.iter().map(|x| x * x).sum::<f64>() / e.len() as f64).sqrt();
    let mean = errors.iter().sum::<f64>() / errors.len() as f64;
    let shape: Vec<f64> = errors.iter().map(|e| e - mean).collect();
    (rms(&errors), rms(&shape))
}

/// What 200 flights gave: (predicted, actual, actual without its constant part, tilt), the
/// rotations right among the flights tilted 15° or more, and the motor terms within 10 %
/// among the soft-iron fits.
struct Figures {
    rows: Vec<(f64, f64, f64)>,
    tilted: (usize, usize),
    motor: (usize, usize),
}

fn fly(yaw_scale: f64) -> Figures {
    let mut rows = Vec::new();
    let (mut tilted, mut tilted_right, mut soft, mut motor_ok) = (0, 0, 0, 0);
    for seed in 0..200u64 {
        let (drive, mount, yaw_error) = random_flight(seed);
        let yaw_error = yaw_error * yaw_scale;
        let driven = drive.run();
        // The estimator's yaw: off by a slow wander of `yaw_error` RMS.
        let mut rng = Random::new(100 + seed);
        let phase = rng.range(0.0, std::f64::consts::TAU);
        let n = driven.attitude.len();
        let attitudes: Vec<UnitQuaternion<f64>> = driven
            .attitude
            .iter()
            .enumerate()
            .map(|(i, q)| {
                let off = yaw_error * std::f64::consts::SQRT_2 * (phase + 5.0 * i as f64 / n as f64).sin();
                UnitQuaternion::from_axis_angle(&Vector3::z_axis(), off.to_radians()) * q
            })
            .collect();
        // The world's field: magnetic north (the drive's declination is 0).
        let field = drive.world() * drive.field;
        let Ok(fit) = fit_attitude(
            &driven.readings,
            &attitudes,
            &field,
            Some(&driven.current),
            &AttitudeOptions::default(),
        ) else {
            continue;
        };
        if drive.tilt_deg >= 15.0 {
            tilted += 1;
            tilted_right += usize::from((fit.rotation.0.matrix() - mount.matrix()).norm() < 1e-9);
        }
        if fit.model == AttitudeModel::SoftIron {
            soft += 1;
            let k = fit.motor.unwrap_or_else(Vector3::zeros);
            motor_ok +=
                usize::from((k - drive.motor_field).norm() < 0.1 * drive.motor_field.norm().max(0.01));
        }
        let (whole, shape) = actual(&drive, &fit);
        rows.push((fit.predicted_heading_error_deg, whole, shape));
    }
    Figures { rows, tilted: (tilted_right, tilted), motor: (motor_ok, soft) }
}

/// AUC of the prediction against `actual` over 1°, median and 10–90 % of actual/predicted,
/// and how many were over 1°; printed.
fn scored(label: &str, rows: &[(f64, f64)]) -> (f64, f64) {
    let scored: Vec<(f64, bool)> = rows.iter().map(|&(p, a)| (p, a > 1.0)).collect();
    let auc = auc(&scored);
    let mut ratios: Vec<f64> = rows.iter().map(|(p, a)| a / p).collect();
    ratios.sort_by(f64::total_cmp);
    let median = ratios[ratios.len() / 2];
    eprintln!(
        "{label}: {} flights, {} over 1°: AUC {auc:.3}, actual/predicted median {median:.2}, 10–90 % {:.2}–{:.2}, \
         actual ≤ predicted in {}",
        rows.len(),
        scored.iter().filter(|s| s.1).count(),
        ratios[ratios.len() / 10],
        ratios[ratios.len() * 9 / 10],
        rows.iter().filter(|(p, a)| a <= p).count()
    );
    (auc, median)
}

#[test]
fn with_a_true_attitude_the_fit_finds_rotation_soft_iron_and_motor_term_and_predicts_its_error() {
    let f = fly(0.0);
    assert!(f.rows.len() >= 190, "{} flights fitted", f.rows.len());
    let (auc, _) = scored("true attitude", &f.rows.iter().map(|r| (r.0, r.1)).collect::<Vec<_>>());
    eprintln!(
        "rotation right in {} of {} flights tilted 15° or more; soft iron fitted in {}, its motor term within 10 % in {}",
        f.tilted.0, f.tilted.1, f.motor.1, f.motor.0
    );
    assert!(auc >= 0.95, "AUC {auc}");
    assert!(f.tilted.0 * 100 >= f.tilted.1 * 95, "rotation right in {} of {}", f.tilted.0, f.tilted.1);
    assert!(f.motor.0 * 100 >= f.motor.1 * 80, "motor term in {} of {}", f.motor.0, f.motor.1);
    // Not overconfident: no flight more than 2° off is predicted under 1°.
    let missed: Vec<_> = f.rows.iter().filter(|r| r.1 > 2.0 && r.0 < 1.0).collect();
    assert!(missed.is_empty(), "{missed:?}");
}

#[test]
fn an_estimators_yaw_error_goes_into_the_heading_and_the_prediction_sees_its_varying_part() {
    let f = fly(1.0);
    let (_, _) = scored("yaw off by 0–3° RMS, whole", &f.rows.iter().map(|r| (r.0, r.1)).collect::<Vec<_>>());
    let (auc, _) = scored(
        "yaw off by 0–3° RMS, without the constant",
        &f.rows.iter().map(|r| (r.0, r.2)).collect::<Vec<_>>(),
    );
    eprintln!("soft iron fitted in {}, its motor term within 10 % in {}", f.motor.1, f.motor.0);
    assert!(auc >= 0.8, "AUC {auc}");
    let missed: Vec<_> = f.rows.iter().filter(|r| r.2 > 2.0 && r.0 < 1.0).collect();
    assert!(missed.is_empty(), "{missed:?}");
}
