//! The calibration: `calibrated = matrix · (raw − offset)`.

use crate::math::sym_eigen;
use crate::Error;
use nalgebra::{Matrix3, Vector3};

/// A magnetometer calibration.
///
/// `calibrated = matrix · (raw − offset)`, all in the input's units.
///
/// * `offset` — the hard-iron offset, in input units.
/// * `matrix` — soft iron and non-orthogonality correction, symmetric positive definite.
///   Its determinant is 1 unless a field strength was given to the fit, in which case it
///   is scaled so that `|calibrated| ≈ field`.
/// * `field` — the calibrated field magnitude, in input units: the mean of
///   `|calibrated|` over the data (or the field strength the caller gave).
///
/// A symmetric matrix cannot express a constant rotation of the sensor frame: that
/// rotation is invisible to magnetometer-only calibration and is not part of the model.
///
/// ```
/// use magfit::Calibration;
/// use nalgebra::{Matrix3, Vector3};
///
/// let cal = Calibration::new(Vector3::new(1.0, 2.0, 3.0), Matrix3::identity() * 2.0, 10.0)?;
/// assert_eq!(cal.apply(&Vector3::new(2.0, 2.0, 3.0)), Vector3::new(2.0, 0.0, 0.0));
/// # Ok::<(), magfit::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(try_from = "CalibrationRepr", into = "CalibrationRepr")
)]
pub struct Calibration {
    /// Hard-iron offset, input units.
    pub offset: Vector3<f64>,
    /// Symmetric positive definite correction matrix.
    pub matrix: Matrix3<f64>,
    /// Calibrated field magnitude, input units.
    pub field: f64,
}

impl Calibration {
    /// A calibration from its parts, checked: finite values, `matrix` symmetric positive
    /// definite, `field` positive.
    pub fn new(offset: Vector3<f64>, matrix: Matrix3<f64>, field: f64) -> Result<Self, Error> {
        if !offset.iter().chain(matrix.iter()).all(|v| v.is_finite()) || !field.is_finite() {
            return Err(Error::InvalidCalibration("values must be finite"));
        }
        let scale = matrix.abs().max();
        if (matrix - matrix.transpose()).abs().max() > 1e-9 * scale {
            return Err(Error::InvalidCalibration("matrix must be symmetric"));
        }
        if !(sym_eigen(&matrix).0[0] > 0.0) {
            return Err(Error::InvalidCalibration("matrix must be positive definite"));
        }
        if !(field > 0.0) {
            return Err(Error::InvalidCalibration("field must be positive"));
        }
        Ok(Calibration { offset, matrix, field })
    }

    /// The identity calibration for data already calibrated.
    pub fn identity(field: f64) -> Self {
        Calibration { offset: Vector3::zeros(), matrix: Matrix3::identity(), field }
    }

    /// Calibrate one raw reading: `matrix · (raw − offset)`.
    pub fn apply(&self, raw: &Vector3<f64>) -> Vector3<f64> {
        self.matrix * (raw - self.offset)
    }

    /// The outline, in raw coordinates, of the ellipsoid this calibration maps onto the
    /// sphere of radius `field`, seen along the third axis: the shadow it casts on the
    /// plane of axes `i` and `j` (0 = x, 1 = y, 2 = z), as `points` points.
    ///
    /// The shadow of `{d : dᵀMd ≤ 1}` on a plane is the ellipse `pᵀ(P M⁻¹ Pᵀ)⁻¹p ≤ 1`.
    ///
    /// ```
    /// use magfit::Calibration;
    /// use nalgebra::{Matrix3, Vector3};
    ///
    /// // Readings on a sphere of radius 2 about (1, 0, 0): its outline is that circle.
    /// let cal = Calibration::new(Vector3::new(1.0, 0.0, 0.0), Matrix3::identity(), 2.0)?;
    /// for (x, y) in cal.outline(0, 1, 8) {
    ///     assert!((((x - 1.0).powi(2) + y * y).sqrt() - 2.0).abs() < 1e-12);
    /// }
    /// # Ok::<(), magfit::Error>(())
    /// ```
    pub fn outline(&self, i: usize, j: usize, points: usize) -> alloc::vec::Vec<(f64, f64)> {
        let shape = self.matrix / self.field;
        let m_inv = (shape.transpose() * shape).try_inverse().unwrap_or_else(Matrix3::identity);
        let (a, b, c) = (m_inv[(i, i)], m_inv[(i, j)], m_inv[(j, j)]);
        // Cholesky of [[a, b], [b, c]].
        let l11 = crate::math::sqrt(a.max(0.0));
        let l21 = if l11 > 0.0 { b / l11 } else { 0.0 };
        let l22 = crate::math::sqrt((c - l21 * l21).max(0.0));
        (0..points)
            .map(|k| {
                let t = 2.0 * core::f64::consts::PI * k as f64 / points.max(1) as f64;
                let (u, v) = (crate::math::cos(t), crate::math::sin(t));
                (self.offset[i] + l11 * u, self.offset[j] + l21 * u + l22 * v)
            })
            .collect()
    }
}

/// The serde form: plain arrays, `matrix` as rows.
#[cfg(feature = "serde")]
#[derive(serde::Serialize, serde::Deserialize)]
struct CalibrationRepr {
    offset: [f64; 3],
    matrix: [[f64; 3]; 3],
    field: f64,
}

#[cfg(feature = "serde")]
impl From<Calibration> for CalibrationRepr {
    fn from(c: Calibration) -> Self {
        CalibrationRepr {
            offset: [c.offset.x, c.offset.y, c.offset.z],
            matrix: core::array::from_fn(|r| core::array::from_fn(|k| c.matrix[(r, k)])),
            field: c.field,
        }
    }
}

#[cfg(feature = "serde")]
impl TryFrom<CalibrationRepr> for Calibration {
    type Error = Error;
    fn try_from(r: CalibrationRepr) -> Result<Self, Error> {
        Calibration::new(Vector3::from(r.offset), Matrix3::from_fn(|i, k| r.matrix[i][k]), r.field)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejects_a_matrix_that_is_not_positive_definite() {
        let m = Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, 1.0));
        assert!(matches!(Calibration::new(Vector3::zeros(), m, 1.0), Err(Error::InvalidCalibration(_))));
    }

    #[test]
    fn rejects_an_asymmetric_matrix() {
        let mut m = Matrix3::identity();
        m[(0, 1)] = 0.1;
        assert!(Calibration::new(Vector3::zeros(), m, 1.0).is_err());
    }

    #[cfg(feature = "serde")]
    #[test]
    fn serde_form_is_rows_and_round_trips() {
        let mut m = Matrix3::identity();
        m[(0, 1)] = 0.1;
        m[(1, 0)] = 0.1;
        let c = Calibration::new(Vector3::new(1.0, 2.0, 3.0), m, 50.0).unwrap();
        let json = serde_json::to_string(&c).unwrap();
        assert_eq!(
            json,
            r#"{"offset":[1.0,2.0,3.0],"matrix":[[1.0,0.1,0.0],[0.1,1.0,0.0],[0.0,0.0,1.0]],"field":50.0}"#
        );
        let back: Calibration = serde_json::from_str(&json).unwrap();
        assert_eq!(back, c);
        let bad = r#"{"offset":[0,0,0],"matrix":[[1,0,0],[0,-1,0],[0,0,1]],"field":1}"#;
        assert!(serde_json::from_str::<Calibration>(bad).is_err());
    }
}
