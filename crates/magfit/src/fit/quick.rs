//! The fixed-yaw quick calibration (as ArduPilot's `MAV_CMD_FIXED_MAG_CAL_YAW` and PX4's
//! quick calibration): a few seconds of a still vehicle whose yaw is known, its tilt from
//! the accelerometer, and the site's field give the offsets.
//!
//! With the sensor still at attitude `C` (world north-east-down → sensor), the field it
//! should read is `f = C · F·(cos I, 0, sin I)` in magnetic north-east-down, and
//!
//! `offset = mean(readings) − f`
//!
//! It assumes the field is nearly spherical (soft iron small) and its scale right: the
//! matrix is the identity times the field's unit. The samples are averaged, not trusted
//! one by one; the offset's error is that of the mean plus what an error in the yaw or the
//! tilt turns the expected field by.

use crate::math::{cos, sin, sqrt};
use crate::{Calibration, Error};
use nalgebra::Vector3;

/// Samples needed at least.
pub const MIN_SAMPLES: usize = 10;

/// The readings' spread over which the sensor was not still, a share of the field (RMS
/// about their mean).
pub const STILL_SPREAD: f64 = 0.05;

/// What the quick calibration knows of the scene.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QuickOptions {
    /// The sensor's +x heading, degrees clockwise from magnetic north.
    pub yaw_deg: f64,
    /// Its standard error, degrees.
    pub yaw_sd_deg: f64,
    /// The site's inclination, degrees (positive down).
    pub inclination_deg: f64,
    /// The site's field, input units.
    pub field: f64,
}

/// A quick calibration.
#[derive(Debug, Clone, PartialEq)]
pub struct QuickFit {
    /// Offset, the identity matrix and the field.
    pub calibration: Calibration,
    /// The offset's standard error per axis, input units: the mean's noise and the yaw's
    /// and tilt's errors.
    pub offset_sd: Vector3<f64>,
    /// The field the sensor should have read, input units, its axes.
    pub expected: Vector3<f64>,
    /// Roll and pitch from the accelerometer, degrees.
    pub roll_pitch_deg: [f64; 2],
    /// RMS of the readings about their mean, a share of the field.
    pub spread: f64,
    /// Samples averaged.
    pub samples: usize,
}

/// The quick calibration of still `readings` with the accelerometer's `downs` (unit, sensor
/// axes).
pub fn fit_quick(
    readings: &[Vector3<f64>],
    downs: &[Vector3<f64>],
    options: &QuickOptions,
) -> Result<QuickFit, Error> {
    let n = readings.len();
    if n < MIN_SAMPLES || downs.len() < MIN_SAMPLES {
        return Err(Error::TooFewSamples { needed: MIN_SAMPLES, got: n.min(downs.len()) });
    }
    let mean = readings.iter().sum::<Vector3<f64>>() / n as f64;
    let var = readings.iter().map(|r| (r - mean).norm_squared()).sum::<f64>() / n as f64;
    let spread = sqrt(var) / options.field;
    if spread > STILL_SPREAD {
        return Err(Error::NotStill { spread });
    }
    let down = downs.iter().sum::<Vector3<f64>>().try_normalize(1e-9).ok_or(Error::Identical)?;
    let down_sd = sqrt(downs.iter().map(|d| (d - down).norm_squared()).sum::<f64>() / downs.len() as f64)
        / sqrt(downs.len() as f64);
    // Down in the sensor's axes is (−sin θ, sin φ cos θ, cos φ cos θ).
    let expected_at = |roll: f64, pitch: f64, yaw: f64| {
        let i = options.inclination_deg.to_radians();
        let world = Vector3::new(cos(i), 0.0, sin(i)) * options.field;
        crate::math::euler_rotation(roll, pitch, yaw).inverse() * world
    };
    let roll = libm::atan2(down.y, down.z);
    let pitch = libm::asin((-down.x).clamp(-1.0, 1.0));
    let yaw = options.yaw_deg.to_radians();
    let expected = expected_at(roll, pitch, yaw);
    // What an error of each angle turns the expected field by.
    let h = 1e-6;
    let turn = |d: Vector3<f64>| (expected_at(roll + d.x, pitch + d.y, yaw + d.z) - expected) / h;
    let (dr, dp, dy) = (turn(Vector3::x() * h), turn(Vector3::y() * h), turn(Vector3::z() * h));
    let (sr, sy) = (down_sd, options.yaw_sd_deg.to_radians());
    let noise = var / 3.0 / n as f64;
    let offset_sd = Vector3::from_fn(|k, _| {
        let (a, b, c) = (dr[k] * sr, dp[k] * sr, dy[k] * sy);
        sqrt(noise + a * a + b * b + c * c)
    });
    let calibration = Calibration::new(mean - expected, nalgebra::Matrix3::identity(), options.field)?;
    Ok(QuickFit {
        calibration,
        offset_sd,
        expected,
        roll_pitch_deg: [roll.to_degrees(), pitch.to_degrees()],
        spread,
        samples: n,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Rotation3;

    #[test]
    fn a_still_sensor_at_a_known_yaw_gives_its_offsets() {
        let options = QuickOptions { yaw_deg: 123.0, yaw_sd_deg: 1.0, inclination_deg: 64.0, field: 50.0 };
        let offset = Vector3::new(7.0, -3.0, 12.0);
        let attitude = Rotation3::from_euler_angles(0.05, -0.08, 123f64.to_radians());
        let i = 64f64.to_radians();
        let f = attitude.inverse() * (Vector3::new(cos(i), 0.0, sin(i)) * 50.0);
        let d = attitude.inverse() * Vector3::z();
        // ±0.3 of noise from a fixed sequence, on 100 samples.
        let readings: alloc::vec::Vec<_> = (0..100)
            .map(|k| f + offset + Vector3::new(sin(k as f64), cos(k as f64 * 1.3), sin(k as f64 * 2.1)) * 0.3)
            .collect();
        let downs = alloc::vec![d; 100];
        let q = fit_quick(&readings, &downs, &options).unwrap();
        let err = q.calibration.offset - offset;
        for k in 0..3 {
            assert!(
                err[k].abs() < 3.0 * q.offset_sd[k] + 0.05,
                "axis {k}: {} against ±{}",
                err[k],
                q.offset_sd[k]
            );
        }
        // A yaw known to 1° turns the horizontal field (22 units) by about 0.38.
        assert!(q.offset_sd.xy().norm() > 0.3 && q.offset_sd.xy().norm() < 0.6, "{:?}", q.offset_sd);
        // A sensor that moved is no quick calibration.
        let moving: alloc::vec::Vec<_> =
            (0..100).map(|k| readings[k] * (1.0 + 0.2 * sin(k as f64))).collect();
        assert!(matches!(fit_quick(&moving, &downs, &options), Err(Error::NotStill { .. })));
    }
}
