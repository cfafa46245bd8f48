//! The full-sphere vector error ε of a calibration against a known distortion.
//!
//! For a true distortion `h = F·W·u + b` (unit directions `u`) and an estimate
//! `(b̂, A)`, over uniformly distributed `u` with `c = A(h − b̂)`:
//!
//! `ε = min over rotations Q and scales s of RMS |c/s − Q·u|`.
//!
//! A constant rotation is invisible to magnetometer-only calibration and is not counted;
//! neither is the overall scale. ε = 1 % is about 0.6° of heading. This is the quantity
//! the judgement predicts.

use crate::math::{cbrt, sqrt, sym_pow};
use crate::Calibration;
use alloc::vec::Vec;
use nalgebra::{Matrix3, Vector3};

/// A true distortion of the error model, `h = field · W · u + offset`.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Distortion {
    /// Field strength `F`, input units.
    pub field: f64,
    /// Soft iron times non-orthogonality, `W = K·T`.
    #[cfg_attr(feature = "serde", serde(with = "matrix_rows"))]
    pub w: Matrix3<f64>,
    /// Hard-iron offset `b`, input units.
    #[cfg_attr(feature = "serde", serde(with = "vector_array"))]
    pub offset: Vector3<f64>,
}

impl Distortion {
    /// The raw reading for a unit field direction `u` in the sensor frame.
    pub fn reading(&self, u: &Vector3<f64>) -> Vector3<f64> {
        self.w * u * self.field + self.offset
    }

    /// The distortion that `calibration` undoes exactly (up to a rotation): the reference
    /// against which another calibration of the same sensor is compared when there is no
    /// truth, e.g. a window's fit against the whole file's.
    pub fn undone_by(calibration: &Calibration) -> Distortion {
        let shape = calibration.matrix / calibration.field;
        let w = shape.try_inverse().unwrap_or_else(Matrix3::identity);
        Distortion { field: 1.0, w, offset: calibration.offset }
    }

    /// The exact calibration that undoes this distortion: `matrix = (W Wᵀ)^(−1/2)`
    /// scaled to determinant 1, so that `matrix · W` is a rotation times a scale.
    pub fn exact_calibration(&self) -> Calibration {
        let a = sym_pow(&(self.w * self.w.transpose()), -0.5).expect("W of a distortion is invertible");
        let det = a.determinant();
        Calibration { offset: self.offset, matrix: a / cbrt(det), field: self.field / cbrt(det) }
    }
}

/// The full-sphere vector error ε of `estimate` against `truth` (a fraction, 0.01 = 1 %).
///
/// ```
/// use magfit::{vector_error, Distortion};
/// use nalgebra::{Matrix3, Vector3};
///
/// let truth = Distortion { field: 50.0, w: Matrix3::identity(), offset: Vector3::new(5.0, 0.0, 0.0) };
/// assert!(vector_error(&truth.exact_calibration(), &truth) < 1e-12);
/// let mut wrong = truth.exact_calibration();
/// wrong.offset.x += 0.5; // 1 % of the field: a shift no rotation or scale removes
/// assert!((vector_error(&wrong, &truth) - 0.01).abs() < 2e-4);
/// ```
pub fn vector_error(estimate: &Calibration, truth: &Distortion) -> f64 {
    // c is affine in u and every sum below is quadratic in u: the six-point rule gives the
    // exact mean over a uniform sphere of directions.
    let grid = crate::sphere_rule();
    let calibrated: Vec<Vector3<f64>> = grid.iter().map(|u| estimate.apply(&truth.reading(u))).collect();
    // Orthogonal Procrustes with scale: the best rotation maximises Σ cᵀ Q u.
    let k = grid.iter().zip(&calibrated).fold(Matrix3::zeros(), |acc, (u, c)| acc + c * u.transpose());
    let Some(svd) = k.try_svd(true, true, f64::EPSILON, crate::math::MAX_ITERATIONS) else {
        return f64::INFINITY;
    };
    let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else { return f64::INFINITY };
    // Q = U Vᵀ, made a rotation (not a reflection) by flipping the weakest axis if needed.
    let mut flip = Matrix3::identity();
    let imin = svd.singular_values.imin();
    flip[(imin, imin)] = (u * v_t).determinant().signum();
    let q = u * flip * v_t;
    // q maps u to the direction of c; the best 1/s is Σ cᵀ q u / Σ |c|².
    let (cqu, cc) = grid
        .iter()
        .zip(&calibrated)
        .fold((0.0, 0.0), |(a, b), (u, c)| (a + c.dot(&(q * u)), b + c.norm_squared()));
    let t = cqu / cc;
    let sum: f64 = grid.iter().zip(&calibrated).map(|(u, c)| (c * t - q * u).norm_squared()).sum();
    sqrt(sum / grid.len() as f64)
}

#[cfg(feature = "serde")]
mod matrix_rows {
    use nalgebra::Matrix3;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};
    pub fn serialize<S: Serializer>(m: &Matrix3<f64>, s: S) -> Result<S::Ok, S::Error> {
        let rows: [[f64; 3]; 3] = core::array::from_fn(|r| core::array::from_fn(|c| m[(r, c)]));
        rows.serialize(s)
    }
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Matrix3<f64>, D::Error> {
        let rows = <[[f64; 3]; 3]>::deserialize(d)?;
        Ok(Matrix3::from_fn(|r, c| rows[r][c]))
    }
}

#[cfg(feature = "serde")]
mod vector_array {
    use nalgebra::Vector3;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};
    pub fn serialize<S: Serializer>(v: &Vector3<f64>, s: S) -> Result<S::Ok, S::Error> {
        [v.x, v.y, v.z].serialize(s)
    }
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vector3<f64>, D::Error> {
        Ok(Vector3::from(<[f64; 3]>::deserialize(d)?))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_rotation_of_the_calibrated_frame_is_not_counted() {
        let truth = Distortion { field: 1.0, w: Matrix3::identity(), offset: Vector3::zeros() };
        let rot = nalgebra::Rotation3::from_euler_angles(0.3, -0.2, 0.1).into_inner();
        // A calibration whose matrix is a rotation: not symmetric, so built directly.
        let est = Calibration { offset: Vector3::zeros(), matrix: rot, field: 1.0 };
        assert!(vector_error(&est, &truth) < 1e-12);
    }

    #[test]
    fn exact_calibration_undoes_soft_iron() {
        let w = Matrix3::new(1.3, 0.1, 0.0, 0.05, 0.8, 0.02, 0.0, 0.1, 1.1);
        let truth = Distortion { field: 48.0, w, offset: Vector3::new(1.0, 2.0, 3.0) };
        let cal = truth.exact_calibration();
        assert!((cal.matrix.determinant() - 1.0).abs() < 1e-12);
        assert!(vector_error(&cal, &truth) < 1e-10);
        let c = cal.apply(&truth.reading(&Vector3::new(0.0, 0.6, 0.8)));
        assert!((c.norm() - cal.field).abs() < 1e-9);
    }

    #[test]
    fn six_points_average_as_a_fine_grid_does() {
        // The same ε over 20 000 Fibonacci directions, by brute force over rotations
        // given by the six-point solution (the optimum is the same rotation and scale).
        let w = Matrix3::new(1.2, 0.1, -0.05, 0.1, 0.9, 0.08, -0.05, 0.08, 1.05);
        let truth = Distortion { field: 50.0, w, offset: Vector3::new(20.0, -7.0, 3.0) };
        let mut est = truth.exact_calibration();
        est.offset += Vector3::new(0.4, -0.3, 0.2);
        est.matrix[(0, 1)] += 0.01;
        est.matrix[(1, 0)] += 0.01;
        let exact = vector_error(&est, &truth);
        let grid = crate::sphere_grid(20_000);
        let c: Vec<Vector3<f64>> = grid.iter().map(|u| est.apply(&truth.reading(u))).collect();
        let k = grid.iter().zip(&c).fold(Matrix3::zeros(), |a, (u, c)| a + c * u.transpose());
        let svd = k.svd(true, true);
        let q = svd.u.unwrap() * svd.v_t.unwrap();
        let t = grid.iter().zip(&c).map(|(u, c)| c.dot(&(q * u))).sum::<f64>()
            / c.iter().map(|c| c.norm_squared()).sum::<f64>();
        let dense =
            sqrt(grid.iter().zip(&c).map(|(u, c)| (c * t - q * u).norm_squared()).sum::<f64>() / 20_000.0);
        assert!((dense / exact - 1.0).abs() < 1e-3, "{dense} vs {exact}");
    }

    #[test]
    fn a_calibration_does_not_differ_from_itself() {
        let w = Matrix3::new(1.3, 0.1, 0.0, 0.1, 0.8, 0.02, 0.0, 0.02, 1.1);
        let truth = Distortion { field: 48.0, w, offset: Vector3::new(1.0, 2.0, 3.0) };
        let cal = truth.exact_calibration();
        assert!(vector_error(&cal, &Distortion::undone_by(&cal)) < 1e-12);
    }

    #[test]
    fn a_scale_error_on_one_axis_is_counted() {
        let truth = Distortion { field: 1.0, w: Matrix3::identity(), offset: Vector3::zeros() };
        let mut est = truth.exact_calibration();
        est.matrix[(0, 0)] = 1.03;
        let e = vector_error(&est, &truth);
        assert!(e > 0.01 && e < 0.03, "ε = {e}");
    }
}
