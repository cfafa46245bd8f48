//! Heading: from the calibrated field, the accelerometer's tilt and the rotation between
//! the two sensors.
//!
//! ## Conventions
//!
//! * Both sensors' axes are right-handed once [`align::Alignment`] has turned the
//!   magnetometer's into the accelerometer's; the heading is computed in the
//!   accelerometer's axes.
//! * `down` is the unit vector towards the Earth in those axes. An accelerometer measures
//!   specific force, so at rest it reads `−g·down` (+9.81 m/s² on an axis that points up);
//!   one that reports gravity instead reads `+g·down`.
//! * The heading of an axis `forward` is the angle, clockwise seen from above, from
//!   magnetic north to `forward`'s horizontal part: 0–360°. With the declination `D`
//!   (east positive) the true heading is `heading + D`.
//!
//! With `e = down × m` (east) and `n = e × down` (magnetic north), the tilt-compensated
//! heading is `atan2(forward·ê, forward·n̂)`.

pub mod align;
pub mod still;

use nalgebra::{Matrix3, Vector3};

/// The tilt-compensated heading of `forward`, degrees clockwise from magnetic north in
/// 0–360, from the unit-free `down` and calibrated `field` in the same axes. `None` when
/// `forward` or the field is (nearly) vertical, or a vector is not finite.
pub fn heading(down: &Vector3<f64>, field: &Vector3<f64>, forward: &Vector3<f64>) -> Option<f64> {
    let down = down.try_normalize(0.0)?;
    let east = down.cross(field).try_normalize(1e-9 * field.norm())?;
    let north = east.cross(&down);
    let (x, y) = (forward.dot(&north), forward.dot(&east));
    if !(libm::hypot(x, y) > 1e-6 * forward.norm()) {
        return None;
    }
    let deg = libm::atan2(y, x).to_degrees();
    Some(if deg < 0.0 { deg + 360.0 } else { deg })
}

/// A still pair's calibrated field may differ from the calibration's by at most this
/// share: a field that is not the Earth's here (a steel table, a magnet) has another
/// direction too, and its dip is not the site's.
pub const FIELD_MARGIN: f64 = 0.02;

/// The pairs the alignment is fitted from: at each still sample (`still`) with an
/// accelerometer reading, the unit down (`−a`, or `+a` when `gravity` says the readings are
/// gravity) and the calibrated field, when its magnitude is within [`FIELD_MARGIN`] of the
/// calibration's. Also the rows they came from.
pub fn still_pairs(
    raw: &[Vector3<f64>],
    acc: &[Vector3<f64>],
    still: &[bool],
    calibration: &crate::Calibration,
    gravity: bool,
) -> (alloc::vec::Vec<usize>, alloc::vec::Vec<Vector3<f64>>, alloc::vec::Vec<Vector3<f64>>) {
    let sign = if gravity { 1.0 } else { -1.0 };
    let mut rows = alloc::vec::Vec::new();
    let mut down = alloc::vec::Vec::new();
    let mut field = alloc::vec::Vec::new();
    for (i, ((h, a), &s)) in raw.iter().zip(acc).zip(still).enumerate() {
        let m = calibration.apply(h);
        let (Some(d), true) = ((a * sign).try_normalize(0.0), s) else { continue };
        if (m.norm() / calibration.field - 1.0).abs() <= FIELD_MARGIN {
            rows.push(i);
            down.push(d);
            field.push(m);
        }
    }
    (rows, down, field)
}

/// Wrap an angle difference, degrees, into −180…180.
pub fn wrap_deg(a: f64) -> f64 {
    let w = libm::fmod(a + 180.0, 360.0);
    if w < 0.0 {
        w + 180.0
    } else {
        w - 180.0
    }
}

/// The heading error, degrees RMS over level attitudes and every heading, that a
/// calibration's vector error `vector_error` (ε, a share of the field) and an
/// alignment's rotation covariance (rad², accelerometer axes, z up or down) make at a
/// site of inclination `inclination_deg`.
///
/// A vector error turns the horizontal field by its horizontal part across the field,
/// one of three components, over the horizontal field `F cos I`: `ε / (√3 cos I)`. A
/// rotation error `θ` turns the heading by `θz` and, through the tilt it gives the
/// vertical field, by `θx, θy` times `tan I` (half of it on average over headings).
pub fn predicted_error_deg(vector_error: f64, inclination_deg: f64, alignment: Option<&Matrix3<f64>>) -> f64 {
    let i = inclination_deg.to_radians();
    let cos = libm::cos(i).abs().max(1e-3);
    let tan2 = (libm::sin(i) / cos) * (libm::sin(i) / cos);
    let calibration = vector_error / (libm::sqrt(3.0) * cos);
    let rotation =
        alignment.map_or(0.0, |c| c[(2, 2)].max(0.0) + tan2 * (c[(0, 0)] + c[(1, 1)]).max(0.0) / 2.0);
    libm::sqrt(calibration * calibration + rotation).to_degrees()
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Rotation3;

    #[test]
    fn heading_of_a_tilted_sensor_is_its_yaw() {
        // A site of dip 60°: the field in north-east-down axes.
        let world = Vector3::new(0.5, 0.0, 0.866);
        for yaw in [0.0_f64, 30.0, 135.0, 250.0, 359.0] {
            for (roll, pitch) in [(0.0, 0.0), (20.0_f64, -15.0_f64), (-40.0, 30.0)] {
                // Sensor axes from north-east-down: yaw, then pitch, then roll.
                let attitude =
                    Rotation3::from_euler_angles(roll.to_radians(), pitch.to_radians(), yaw.to_radians());
                let to_sensor = attitude.inverse();
                let got =
                    heading(&(to_sensor * Vector3::z()), &(to_sensor * world * 48.0), &Vector3::x()).unwrap();
                assert!(wrap_deg(got - yaw).abs() < 1e-9, "yaw {yaw} roll {roll} pitch {pitch}: {got}");
            }
        }
        assert_eq!(heading(&Vector3::z(), &Vector3::new(0.0, 0.0, 1.0), &Vector3::x()), None);
        assert_eq!(heading(&Vector3::z(), &Vector3::new(1.0, 0.0, 1.0), &Vector3::z()), None);
    }

    #[test]
    fn the_prediction_grows_with_the_inclination() {
        let at = |i: f64| predicted_error_deg(0.01, i, None);
        assert!((at(0.0) - (0.01 / 3f64.sqrt()).to_degrees()).abs() < 1e-12);
        assert!((at(60.0) / at(0.0) - 2.0).abs() < 1e-9);
        let c = Matrix3::from_diagonal(&Vector3::new(0.0, 0.0, 0.01f64.to_radians().powi(2)));
        assert!((predicted_error_deg(0.0, 60.0, Some(&c)) - 0.01).abs() < 1e-12);
        assert!((wrap_deg(350.0 - 10.0) + 20.0).abs() < 1e-12 && (wrap_deg(-190.0) - 170.0).abs() < 1e-12);
    }
}
