//! The orientation-aided calibration (`fit::oriented`): a known sensor turned through
//! known orientations in a field with a gradient is recovered — offset, soft iron, the
//! mounting rotation, the field and its gradient — and the readings' lag is found.

use magfit::fit::oriented::{fit_oriented, fit_recording, pair, OrientedOptions, Recording, Reference};
use magfit::nalgebra::{Matrix3, UnitQuaternion, Vector3};
use magfit::{vector_error, Distortion};
use magfit_lab::sim::Random;

/// A sensor: offset, symmetric soft iron, a mounting rotation of a few degrees.
struct Sensor {
    offset: Vector3<f64>,
    soft: Matrix3<f64>,
    mounting: UnitQuaternion<f64>,
}

impl Sensor {
    /// The reading of the world's field `b` (world frame) by a sensor turned by `q`
    /// (sensor → world): `offset + soft · mountingᵀ · qᵀ · b`.
    fn read(&self, q: &UnitQuaternion<f64>, b: &Vector3<f64>) -> Vector3<f64> {
        self.offset + self.soft * (self.mounting.inverse() * (q.inverse() * b))
    }
}

fn sensor() -> Sensor {
    Sensor {
        offset: Vector3::new(4.0, -2.5, 1.5),
        soft: Matrix3::new(1.06, 0.03, -0.02, 0.03, 0.95, 0.015, -0.02, 0.015, 1.01),
        mounting: UnitQuaternion::from_euler_angles(0.03, -0.02, 0.05),
    }
}

/// A hand turning the sensor: a random walk of orientations, moving about 0.3 m around a
/// point of a room.
fn walk(rng: &mut Random, n: usize) -> Vec<(UnitQuaternion<f64>, Vector3<f64>)> {
    let mut q = UnitQuaternion::identity();
    let mut p = Vector3::zeros();
    (0..n)
        .map(|_| {
            let w = Vector3::new(rng.normal(), rng.normal(), rng.normal()) * 0.08;
            q = UnitQuaternion::from_scaled_axis(w) * q;
            p = (p + Vector3::new(rng.normal(), rng.normal(), rng.normal()) * 0.03) * 0.995;
            (q, p)
        })
        .collect()
}

#[test]
fn a_known_sensor_and_gradient_are_recovered_through_noise() {
    let mut rng = Random::new(21);
    let s = sensor();
    let h = Vector3::new(0.0, 16.0, -41.0);
    // 0.2 of the field per metre, symmetric and trace-free.
    let g = Matrix3::new(3.0, 1.0, 0.5, 1.0, -1.0, -2.0, 0.5, -2.0, -2.0);
    let path = walk(&mut rng, 4000);
    let refs: Vec<Reference> =
        path.iter().map(|(q, p)| Reference { rotation: *q, position: Some(*p) }).collect();
    let centre = path.iter().fold(Vector3::zeros(), |a, (_, p)| a + p) / path.len() as f64;
    let noise = 0.7;
    let samples: Vec<Vector3<f64>> = path
        .iter()
        .map(|(q, p)| {
            s.read(q, &(h + g * (p - centre)))
                + Vector3::new(rng.normal(), rng.normal(), rng.normal()) * noise
        })
        .collect();
    let fit = fit_oriented(&samples, &refs, &OrientedOptions::default()).unwrap();
    // The calibration that undoes the sensor, as ε: within 0.2 % of the field.
    let truth = Distortion {
        field: h.norm(),
        w: s.soft * s.mounting.inverse().to_rotation_matrix().into_inner(),
        offset: s.offset,
    };
    let e = vector_error(&fit.calibration, &truth);
    assert!(e < 0.002, "ε {e}");
    assert!((fit.calibration.offset - s.offset).norm() < 0.1, "{:?}", fit.calibration.offset);
    // The mounting (the rotation no sphere fit can see) within a tenth of a degree.
    let mounting_error = (fit.alignment * s.mounting.inverse()).angle().to_degrees();
    assert!(mounting_error < 0.1, "mounting off by {mounting_error}°");
    // The world's field's direction, and the gradient within 10 % of its size.
    assert!(fit.field_world.angle(&h).to_degrees() < 0.1);
    let gradient = fit.gradient.unwrap() / fit.calibration.field * h.norm();
    assert!((gradient - g).norm() < 0.1 * g.norm(), "{gradient} against {g}");
    // The residual is the noise: √3 σ.
    assert!((fit.residual_rms / (noise * 3f64.sqrt()) - 1.0).abs() < 0.05, "{}", fit.residual_rms);
    // Without the gradient the same data fit worse.
    let uniform =
        fit_oriented(&samples, &refs, &OrientedOptions { gradient: false, ..Default::default() }).unwrap();
    assert!(uniform.residual_rms > 1.2 * fit.residual_rms);
}

#[test]
fn the_lag_is_found_and_repeated_readings_are_left_out() {
    let mut rng = Random::new(5);
    let s = sensor();
    let h = Vector3::new(5.0, 15.0, -40.0);
    let rate = 285.714;
    let path = walk(&mut rng, 6000);
    let times: Vec<f64> = (0..path.len()).map(|i| i as f64 / rate).collect();
    let rotations: Vec<Option<UnitQuaternion<f64>>> = path.iter().map(|(q, _)| Some(*q)).collect();
    // The readings lag the reference by 14 ms, and every third is a repeat of the one
    // before (a magnetometer slower than the reference's rate).
    let lag = 0.014;
    let mut readings = Vec::with_capacity(path.len());
    for (i, t) in times.iter().enumerate() {
        let q = magfit::fit::oriented::rotation_at(&times, &rotations, t - lag).unwrap_or(path[0].0);
        let fresh = s.read(&q, &h) + Vector3::new(rng.normal(), rng.normal(), rng.normal()) * 0.3;
        readings.push(if i % 3 == 2 { readings[i - 1] } else { fresh });
    }
    let keep = |i: usize| i > 10;
    let recording =
        Recording { times: &times, readings: &readings, rotations: &rotations, positions: None, keep: &keep };
    let found =
        fit_recording(&recording, None, &OrientedOptions { gradient: false, ..Default::default() }).unwrap();
    assert!(found.lag_found && (found.lag - lag).abs() < 0.0005, "lag {} s", found.lag);
    // Only fresh readings: the repeats are not fitted.
    assert!(found.rows.iter().all(|&i| i % 3 != 2));
    let (_, _, rows) = pair(&times, &readings, &rotations, None, &keep, lag);
    assert_eq!(rows.len(), found.rows.len());
    assert!(found.fit.residual_rms < 0.3 * 3f64.sqrt() * 1.1, "{}", found.fit.residual_rms);
}
