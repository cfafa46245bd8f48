//! Axis-aligned ellipsoid, the paper's eq. 4: per-axis scale and offset, 6 parameters.
//!
//! `|H|² = Σ ((h_i − o_i) / k_i)²` is the quadric `a x² + b y² + c z² + 2px + 2qy + 2rz + d`
//! with no cross terms. Minimises the algebraic residual subject to `a + b + c = 1`
//! (a normalisation unchanged by translation), solved through its KKT system.

use super::moments::{quadric_to_ellipsoid, Ellipsoid};
use crate::Error;
use nalgebra::{SMatrix, SVector};

/// Indices of `(a, b, c, p, q, r, d)` in the monomial order.
const TERMS: [usize; 7] = [0, 1, 2, 6, 7, 8, 9];

/// Closed-form axis-aligned ellipsoid from the shared scatter matrix.
pub(crate) fn fit(s: &SMatrix<f64, 10, 10>) -> Result<Ellipsoid, Error> {
    // [S7 g; gᵀ 0] [v; μ] = [0; 1] with g = (1, 1, 1, 0, 0, 0, 0).
    let kkt = SMatrix::<f64, 8, 8>::from_fn(|i, j| match (i, j) {
        (7, 7) => 0.0,
        (7, j) => f64::from(u8::from(j < 3)),
        (i, 7) => f64::from(u8::from(i < 3)),
        (i, j) => s[(TERMS[i], TERMS[j])],
    });
    let mut rhs = SVector::<f64, 8>::zeros();
    rhs[7] = 1.0;
    let sol = kkt.lu().solve(&rhs).ok_or(Error::NotEllipsoid)?;
    let mut v = [0.0; 10];
    for (k, &t) in TERMS.iter().enumerate() {
        v[t] = sol[k];
    }
    quadric_to_ellipsoid(&v)
}
