//! Li–Griffiths ellipsoid-specific least-squares fit, 9 parameters.
//!
//! Q. Li and J. G. Griffiths, "Least squares ellipsoid specific fitting", GMAP 2004.
//! Minimise `vᵀ S v` over the quadric coefficients `v` subject to `k·J − I² = 1`, with
//! `I = a + b + c` and `J = ab + bc + ca − f² − g² − h²`. Eliminating the linear part
//! leaves the generalised eigenproblem `S̃ v₁ = λ C v₁` with
//! `S̃ = S₁₁ − S₁₂ S₂₂⁻¹ S₂₁`. The reduced matrix `C⁻¹ S̃` is **not symmetric**: it is
//! solved here by a real Schur decomposition for the eigenvalues and a null vector of
//! `C⁻¹S̃ − λI` for each eigenvector (a symmetric solver would silently give wrong
//! answers).
//!
//! With `k = 4` the result is guaranteed to be an ellipsoid, and it is the right one
//! while the longest semi-axis is under twice the shortest. Beyond that the constrained
//! fit is biased. This module then does what Li and Griffiths propose: relax `k` (the
//! constraint `kJ − I² > 0` admits longer ellipsoids as `k` grows) until the constraint
//! admits the data's own unconstrained quadric, and keep the result only if it is an
//! ellipsoid.

use super::moments::{quadric_to_ellipsoid, Ellipsoid};
use crate::Error;
use nalgebra::{SMatrix, SymmetricEigen, Vector6, SVD};

type M6 = SMatrix<f64, 6, 6>;

/// The result of the closed-form fit, with the constraint constant it used.
pub(crate) struct LiGriffiths {
    pub ellipsoid: Ellipsoid,
    /// The `k` of `kJ − I² = 1`: 4 unless the data needed it relaxed.
    pub k: f64,
}

/// Closed-form ellipsoid from the shared scatter matrix.
pub(crate) fn fit(s: &SMatrix<f64, 10, 10>) -> Result<LiGriffiths, Error> {
    let s11: M6 = s.fixed_view::<6, 6>(0, 0).into_owned();
    let s12 = s.fixed_view::<6, 4>(0, 6).into_owned();
    let s22 = s.fixed_view::<4, 4>(6, 6).into_owned();
    let s22_inv = s22.try_inverse().ok_or(Error::NotEllipsoid)?;
    // v₂ = −S₂₂⁻¹ S₂₁ v₁ minimises over the linear part for a given quadratic part.
    let linear = -(s22_inv * s12.transpose());
    let reduced = s11 + s12 * linear;
    let reduced = 0.5 * (reduced + reduced.transpose());

    let complete = |v1: &Vector6<f64>| -> Result<Ellipsoid, Error> {
        let v2 = linear * v1;
        let mut v = [0.0; 10];
        v[..6].copy_from_slice(v1.as_slice());
        v[6..].copy_from_slice(v2.as_slice());
        quadric_to_ellipsoid(&v)
    };

    let v1 = constrained(&reduced, 4.0)?;
    let first = complete(&v1)?;

    // Is the data's own (unconstrained) quadric an ellipsoid that k = 4 excludes?
    let unconstrained = SymmetricEigen::new(reduced);
    let imin = unconstrained.eigenvalues.imin();
    let vu: Vector6<f64> = unconstrained.eigenvectors.column(imin).into_owned();
    let (i, j) = invariants(&vu);
    if j > 0.0 && 4.0 * j - i * i < 0.0 && complete(&vu).is_ok() {
        let k = 1.25 * i * i / j;
        if let Ok(v1) = constrained(&reduced, k) {
            if let Ok(ellipsoid) = complete(&v1) {
                return Ok(LiGriffiths { ellipsoid, k });
            }
        }
    }
    Ok(LiGriffiths { ellipsoid: first, k: 4.0 })
}

/// `I = a + b + c` and `J = ab + bc + ca − f² − g² − h²` of a quadratic part.
fn invariants(v: &Vector6<f64>) -> (f64, f64) {
    let i = v[0] + v[1] + v[2];
    let j = v[0] * v[1] + v[1] * v[2] + v[0] * v[2] - v[3] * v[3] - v[4] * v[4] - v[5] * v[5];
    (i, j)
}

/// The constraint matrix of `kJ − I²` in the coefficients `(a, b, c, f, g, h)`.
fn constraint(k: f64) -> M6 {
    let o = k / 2.0 - 1.0;
    M6::from_fn(|r, c| match (r < 3, c < 3) {
        (true, true) if r == c => -1.0,
        (true, true) => o,
        (false, false) if r == c => -k,
        _ => 0.0,
    })
}

/// Minimise `v₁ᵀ S̃ v₁` subject to `v₁ᵀ C v₁ = 1`: among the eigenvectors of the
/// non-symmetric `C⁻¹ S̃` with `vᵀCv > 0`, the one of least `vᵀS̃v / vᵀCv`.
fn constrained(reduced: &M6, k: f64) -> Result<Vector6<f64>, Error> {
    let c = constraint(k);
    let m = c.try_inverse().ok_or(Error::NotEllipsoid)? * reduced;
    let scale = m.amax().max(f64::MIN_POSITIVE);
    let eigenvalues = m.schur().complex_eigenvalues();
    let mut best: Option<(f64, Vector6<f64>)> = None;
    for lambda in eigenvalues.iter() {
        if lambda.im.abs() > 1e-9 * scale {
            continue;
        }
        let shifted = m - M6::identity() * lambda.re;
        let svd = SVD::new(shifted, false, true);
        let v_t = svd.v_t.ok_or(Error::NotEllipsoid)?;
        let v: Vector6<f64> = v_t.row(svd.singular_values.imin()).transpose();
        let norm = v.dot(&(c * v));
        if !(norm > 0.0) {
            continue;
        }
        let score = v.dot(&(reduced * v)) / norm;
        if best.as_ref().is_none_or(|(s, _)| score < *s) {
            best = Some((score, v / crate::math::sqrt(norm)));
        }
    }
    best.map(|(_, v)| v).ok_or(Error::NotEllipsoid)
}
