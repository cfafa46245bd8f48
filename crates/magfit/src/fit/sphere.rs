//! Sphere fit: offset and radius, 4 parameters, linear least squares.
//!
//! Minimises `Σ (|x|² + 2 pᵀx + d)²` (the algebraic "Kåsa" fit), i.e. the quadric with
//! its quadratic part fixed to the identity. Centre `−p`, radius² `|p|² − d`.

use super::moments::{quadric_to_ellipsoid, Ellipsoid};
use crate::Error;
use nalgebra::{SMatrix, Vector6};

/// Closed-form sphere from the shared scatter matrix.
pub(crate) fn fit(s: &SMatrix<f64, 10, 10>) -> Result<Ellipsoid, Error> {
    let quad = Vector6::new(1.0, 1.0, 1.0, 0.0, 0.0, 0.0);
    let s22 = s.fixed_view::<4, 4>(6, 6).into_owned();
    let s21 = s.fixed_view::<4, 6>(6, 0).into_owned();
    let w = s22.lu().solve(&(-(s21 * quad))).ok_or(Error::NotEllipsoid)?;
    let mut v = [0.0; 10];
    v[..6].copy_from_slice(quad.as_slice());
    v[6..].copy_from_slice(w.as_slice());
    quadric_to_ellipsoid(&v)
}
