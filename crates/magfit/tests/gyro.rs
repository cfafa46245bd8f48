//! The gyroscope-aided pipeline on simulated recordings whose field is not uniform: a
//! known distortion recovered where the magnitude-only fit is pulled, a gyroscope mounted
//! at a right angle to the magnetometer, and a bias and a lag found.

use magfit::fit::gyro::integrate;
use magfit::judge::Verdict;
use magfit::nalgebra::{Matrix3, UnitQuaternion, Vector3};
use magfit::pipeline::{calibrate_gyro, Gyro};
use magfit::{Calibration, Distortion, Options};

struct Recording {
    times: Vec<f64>,
    readings: Vec<Vector3<f64>>,
    rates: Vec<Vector3<f64>>,
    truth: Distortion,
}

/// 60 s at 100 Hz: a 3 s rest in a field 4 % weaker (a table), then turning about
/// changing axes while the field's strength wanders by ±2.5 % (a gradient along the path);
/// the readings lag the gyroscope by `lag`, the gyroscope has a bias and is mounted
/// rotated by 90° about z; deterministic noise of 0.3 % of the field.
fn recording(lag: f64) -> Recording {
    let dt = 0.01;
    let times: Vec<f64> = (0..6000).map(|i| i as f64 * dt).collect();
    let rate = |t: f64| {
        if t < 3.0 {
            Vector3::zeros()
        } else {
            Vector3::new((0.7 * t).sin() + 0.3, (0.43 * t).cos(), 0.8 * (0.29 * t + 1.0).sin()) * 1.5
        }
    };
    // Fine steps for the truth's orientation, so that the lag can be applied exactly.
    let fine: Vec<f64> = (0..60000).map(|i| i as f64 * dt / 10.0).collect();
    let orientation = integrate(&fine, &fine.iter().map(|&t| rate(t)).collect::<Vec<_>>(), &Vector3::zeros());
    let at = |t: f64| orientation[((t / (dt / 10.0)).round() as usize).min(fine.len() - 1)];
    let soft = Matrix3::new(1.1, 0.04, -0.02, 0.04, 0.93, 0.03, -0.02, 0.03, 1.0);
    let offset = Vector3::new(6.0, -4.0, 9.0);
    let h = Vector3::new(18.0, 0.0, -42.0);
    let mount = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_2);
    let bias = Vector3::new(0.012, -0.008, 0.02);
    let readings = times
        .iter()
        .enumerate()
        .map(|(i, &t)| {
            let strength = if t < 3.0 { 0.96 } else { 1.0 + 0.025 * (0.05 * t).sin() };
            let seen = at((t - lag).max(0.0)).inverse() * h * strength;
            let noise = Vector3::new(
                ((i * 7919) % 17) as f64 - 8.0,
                ((i * 104729) % 13) as f64 - 6.0,
                ((i * 1299709) % 11) as f64 - 5.0,
            ) * (0.3 / 8.0 * 0.01 * h.norm());
            offset + soft * (mount * seen) + noise
        })
        .collect();
    // The gyroscope turns with the sensor's frame, its axes the magnetometer's rotated back.
    let rates = times.iter().map(|&t| rate(t) + bias).collect();
    // The calibration with determinant 1 and the field it leaves.
    let k = soft.determinant().cbrt();
    let truth = Distortion::undone_by(
        &Calibration::new(offset, soft.try_inverse().unwrap() * k, h.norm() * k).unwrap(),
    );
    Recording { times, readings, rates, truth }
}

#[test]
fn the_aided_fit_recovers_the_distortion_the_lag_the_bias_and_the_mounting() {
    let r = recording(0.008);
    let options = Options::default();
    let blind = magfit::calibrate(r.readings.clone(), &options);
    let gyro = Gyro { times: &r.times, rates: &r.rates, options: Default::default() };
    let aided = calibrate_gyro(r.readings.clone(), &gyro, &options);
    let e_blind = magfit::vector_error(blind.calibration().unwrap(), &r.truth);
    let e_aided = magfit::vector_error(aided.calibration().unwrap(), &r.truth);
    // A slow wander hardly pulls the blind fit (0.31 %); the real rests and gradients do
    // (tests of `magfit fit --gyro` on BROAD). The aided fit is not pulled either way.
    assert!(e_aided < 0.002, "aided {e_aided}, blind {e_blind}");
    let check = aided.judgement.gyro.as_ref().expect("the gyroscope was used");
    assert!((check.lag - 0.008).abs() < 0.001, "lag {}", check.lag);
    // The bias is found on the rest, the mounting as the rotation between the two frames.
    assert!((check.gyro_bias.unwrap() - Vector3::new(0.012, -0.008, 0.02)).norm() < 1e-3);
    assert!(
        (check.alignment.angle() - std::f64::consts::FRAC_PI_2).abs() < 0.01,
        "{}",
        check.alignment.angle()
    );
    // The strength the segments see spreads as simulated (0.66 % RMS over the turning).
    assert!((0.004..0.01).contains(&check.field_spread), "{}", check.field_spread);
    let difference = check.blind_difference.unwrap();
    assert!((difference - e_blind).abs() < 2.0 * e_aided + 1e-3, "{difference} {e_blind}");
    assert_eq!(aided.judgement.verdict, Verdict::Accept, "{:?}", aided.judgement.reasons);
    let predicted = aided.judgement.predicted_error.unwrap();
    assert!(predicted > 0.1 * e_aided && predicted < 0.01, "predicted {predicted}, actual {e_aided}");
}

#[test]
fn a_gyroscope_that_never_turns_falls_back_to_the_blind_judgement_with_the_reason() {
    let r = recording(0.0);
    let still = vec![Vector3::zeros(); r.times.len()];
    let gyro = Gyro { times: &r.times, rates: &still, options: Default::default() };
    let out = calibrate_gyro(r.readings.clone(), &gyro, &Options::default());
    assert!(out.judgement.gyro.is_none());
    assert!(
        out.judgement.reasons[0].starts_with("the gyroscope could not be used"),
        "{:?}",
        out.judgement.reasons
    );
}

#[test]
fn a_rate_or_a_time_that_is_not_a_number_is_named() {
    use magfit::fit::gyro::{fit_gyro, GyroOptions, Motion};
    let r = recording(0.0);
    let start = Calibration::new(Vector3::zeros(), Matrix3::identity(), 45.0).unwrap();
    let mut rates = r.rates.clone();
    rates[1234].y = f64::NAN;
    let motion = Motion { times: &r.times, readings: &r.readings, gyro: &rates, keep: &|_| true };
    assert_eq!(
        fit_gyro(&motion, &start, &GyroOptions::default()),
        Err(magfit::Error::NonFinite { index: 1234 })
    );
    let mut times = r.times.clone();
    times[0] = f64::NEG_INFINITY;
    let motion = Motion { times: &times, readings: &r.readings, gyro: &r.rates, keep: &|_| true };
    assert_eq!(
        fit_gyro(&motion, &start, &GyroOptions::default()),
        Err(magfit::Error::NonFinite { index: 0 })
    );
    // Times and rates that do not match the samples: the blind judgement, saying so.
    let gyro = Gyro { times: &r.times[1..], rates: &r.rates, options: Default::default() };
    let out = calibrate_gyro(r.readings.clone(), &gyro, &Options::default());
    assert!(out.judgement.gyro.is_none() && out.judgement.reasons[0].contains("5999 times"));
}
