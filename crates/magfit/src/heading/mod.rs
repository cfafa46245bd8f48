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
pub mod deviation;
pub mod rotation;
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

/// The tilted prediction's attitudes: roll and pitch of −TILT_DEG, 0 and +TILT_DEG, at
/// every 15° of heading.
pub const TILT_DEG: f64 = 30.0;

/// [`predicted_error_deg`] over tilted attitudes as well as level ones: the mean square
/// over roll and pitch of 0 and ±[`TILT_DEG`] at every 15° of heading. Each attitude's
/// heading error is linearised: an isotropic vector error of RMS `vector_error` (a third
/// of its square on each axis) and the rotation's covariance through the heading's
/// gradients, found by finite differences of [`heading`].
pub fn predicted_error_tilted_deg(
    vector_error: f64,
    inclination_deg: f64,
    alignment: Option<&Matrix3<f64>>,
) -> f64 {
    let i = inclination_deg.to_radians();
    // North, east, down: the field and down in the world.
    let field = Vector3::new(libm::cos(i), 0.0, libm::sin(i));
    let down = Vector3::z();
    let step = 1e-6;
    let tilts = [-TILT_DEG, 0.0, TILT_DEG];
    let mut sum = 0.0;
    let mut n = 0.0;
    for k in 0..24 {
        for roll in tilts {
            for pitch in tilts {
                let yaw = (k * 15) as f64;
                let to_world =
                    crate::math::euler_rotation(roll.to_radians(), pitch.to_radians(), yaw.to_radians());
                let (m, d) = (to_world.inverse() * field, to_world.inverse() * down);
                let Some(h0) = heading(&d, &m, &Vector3::x()) else { continue };
                let change = |m2: Vector3<f64>| {
                    heading(&d, &m2, &Vector3::x()).map_or(0.0, |h| wrap_deg(h - h0).to_radians() / step)
                };
                let axes = [Vector3::x(), Vector3::y(), Vector3::z()];
                let g_field = Vector3::from_iterator(axes.iter().map(|e| change(m + e * step)));
                let g_turn = Vector3::from_iterator(axes.iter().map(|e| change(m + e.cross(&m) * step)));
                let rotation = alignment.map_or(0.0, |c| (g_turn.transpose() * c * g_turn)[(0, 0)].max(0.0));
                sum += vector_error * vector_error / 3.0 * g_field.norm_squared() + rotation;
                n += 1.0;
            }
        }
    }
    libm::sqrt(sum / n).to_degrees()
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

    #[test]
    fn tilting_adds_to_the_level_prediction_where_the_field_is_steep() {
        let c = Matrix3::from_diagonal(&Vector3::repeat(0.5f64.to_radians().powi(2)));
        for i in [0.0, 45.0, 68.0] {
            let level = predicted_error_deg(0.01, i, Some(&c));
            let tilted = predicted_error_tilted_deg(0.01, i, Some(&c));
            assert!(tilted >= level * 0.99, "I {i}: tilted {tilted} against level {level}");
        }
        // An isotropic vector error turns the tilt-compensated heading alike at any tilt:
        // through the horizontal field alone.
        for i in [0.0, 68.0] {
            let (l, t) = (predicted_error_deg(0.01, i, None), predicted_error_tilted_deg(0.01, i, None));
            assert!((t / l - 1.0).abs() < 1e-3, "I {i}: {t} against {l}");
        }
    }

    #[test]
    fn the_predictions_match_the_error_of_drawn_distortions() {
        // Gaussian draws from a fixed xorshift: rotations of covariance `c` and vector
        // errors of RMS 1 %, each put through the tilt compensation at every attitude of
        // a grid; the RMS heading error they make against each prediction.
        let mut state = 0x2545_f491_4f6c_dd1d_u64;
        let mut uniform = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut gauss = move || {
            let (u, v) = (uniform().max(1e-300), uniform());
            libm::sqrt(-2.0 * libm::log(u)) * libm::cos(2.0 * core::f64::consts::PI * v)
        };
        let sd = Vector3::new(0.8f64, 0.5, 1.0).map(f64::to_radians);
        let c = Matrix3::from_diagonal(&sd.component_mul(&sd));
        let (e, i) = (0.01, 60.0f64);
        let field = Vector3::new(libm::cos(i.to_radians()), 0.0, libm::sin(i.to_radians()));
        let draws: alloc::vec::Vec<_> = (0..400)
            .map(|_| {
                let theta = Vector3::new(gauss(), gauss(), gauss()).component_mul(&sd);
                (Rotation3::new(theta), Vector3::new(gauss(), gauss(), gauss()) * (e / libm::sqrt(3.0)))
            })
            .collect();
        let actual = |tilts: &[f64]| {
            let (mut sum, mut n) = (0.0, 0.0);
            for (turn, delta) in &draws {
                for k in 0..24 {
                    for &roll in tilts {
                        for &pitch in tilts {
                            let yaw = (k * 15) as f64;
                            let to_world = Rotation3::from_euler_angles(
                                roll.to_radians(),
                                pitch.to_radians(),
                                yaw.to_radians(),
                            );
                            let (m, d) = (to_world.inverse() * field, to_world.inverse() * Vector3::z());
                            let got = heading(&d, &(turn * m + delta), &Vector3::x()).unwrap();
                            sum += wrap_deg(got - yaw).powi(2);
                            n += 1.0;
                        }
                    }
                }
            }
            libm::sqrt(sum / n)
        };
        for (what, got, predicted) in [
            ("level", actual(&[0.0]), predicted_error_deg(e, i, Some(&c))),
            ("tilted", actual(&[-TILT_DEG, 0.0, TILT_DEG]), predicted_error_tilted_deg(e, i, Some(&c))),
        ] {
            assert!(
                (got / predicted - 1.0).abs() < 0.05,
                "{what}: actual {got:.3}° against predicted {predicted:.3}°"
            );
        }
    }
}
