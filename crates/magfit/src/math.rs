//! Small numerical helpers shared by the fits and the judgement.
//!
//! `libm` provides the elementary functions so that the core needs no `std`.

use alloc::vec::Vec;
use nalgebra::{Matrix3, SymmetricEigen, Vector3};

pub(crate) fn sqrt(x: f64) -> f64 {
    libm::sqrt(x)
}

pub(crate) fn cbrt(x: f64) -> f64 {
    libm::cbrt(x)
}

pub(crate) fn ln(x: f64) -> f64 {
    libm::log(x)
}

pub(crate) fn sin(x: f64) -> f64 {
    libm::sin(x)
}

pub(crate) fn cos(x: f64) -> f64 {
    libm::cos(x)
}

/// Eigenvalues (ascending) and eigenvectors (columns) of a symmetric matrix.
pub(crate) fn sym_eigen(m: &Matrix3<f64>) -> (Vector3<f64>, Matrix3<f64>) {
    let e = SymmetricEigen::new(0.5 * (m + m.transpose()));
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| e.eigenvalues[a].total_cmp(&e.eigenvalues[b]));
    let values = Vector3::from_fn(|i, _| e.eigenvalues[order[i]]);
    let vectors = Matrix3::from_fn(|r, c| e.eigenvectors[(r, order[c])]);
    (values, vectors)
}

/// `m^p` for a symmetric positive definite `m` (p = 1/2 or −1/2 in practice).
/// Returns `None` when `m` is not positive definite.
pub(crate) fn sym_pow(m: &Matrix3<f64>, p: f64) -> Option<Matrix3<f64>> {
    let (values, vectors) = sym_eigen(m);
    if !(values[0] > 0.0) || !values.iter().all(|v| v.is_finite()) {
        return None;
    }
    let d = Matrix3::from_diagonal(&values.map(|v| libm::pow(v, p)));
    let r = vectors * d * vectors.transpose();
    Some(0.5 * (r + r.transpose()))
}

/// `n` directions spread uniformly over the unit sphere (a Fibonacci lattice).
///
/// Used as the "uniform grid of u" of the full-sphere vector error and wherever an
/// even covering of directions is needed. Deterministic.
pub fn sphere_grid(n: usize) -> Vec<Vector3<f64>> {
    let golden = core::f64::consts::PI * (3.0 - sqrt(5.0));
    (0..n)
        .map(|i| {
            let z = 1.0 - (2.0 * i as f64 + 1.0) / n as f64;
            let r = sqrt((1.0 - z * z).max(0.0));
            let phi = golden * i as f64;
            Vector3::new(r * cos(phi), r * sin(phi), z)
        })
        .collect()
}
