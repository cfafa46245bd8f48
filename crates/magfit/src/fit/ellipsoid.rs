//! Li–Griffiths ellipsoid-specific least-squares fit, 9 parameters.
//!
//! Q. Li and J. G. Griffiths, "Least squares ellipsoid specific fitting", GMAP 2004.
//! Minimise `vᵀ S v` over the quadric coefficients `v` subject to `k·J − I² = 1`, with
//! `I = a + b + c` and `J = ab + bc + ca − f² − g² − h²`. Eliminating the linear part
//! leaves the generalised eigenproblem `S̃ v₁ = λ C v₁` with
//! `S̃ = S₁₁ − S₁₂ S₂₂⁻¹ S₂₁`. `C⁻¹ S̃` is **not symmetric** (a symmetric solver applied
//! to it silently gives wrong answers), but with `S̃ = L Lᵀ` (Cholesky: `S̃` is a Schur
//! complement of a scatter matrix, positive definite for noisy data) and `w = Lᵀ v₁` the
//! problem becomes the symmetric `L⁻¹ C L⁻ᵀ w = (1/λ) w`. The wanted `v₁` minimises
//! `v₁ᵀS̃v₁ / v₁ᵀCv₁ = 1/μ` over `μ = 1/λ > 0`: the eigenvector of the largest eigenvalue.
//! One 6×6 symmetric eigen-solution replaces a real Schur decomposition and six SVDs
//! (25 µs to a few on 200 samples). Exact, noise-free data leave `S̃` singular; they take
//! the general route, Schur decomposition for the eigenvalues and a null vector of
//! `C⁻¹S̃ − λI` for each.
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
#[derive(Debug, Clone, Copy)]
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
    let vu = least_eigenvector(&reduced, &v1);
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

/// The eigenvector of the least eigenvalue of `S̃`: the unconstrained minimiser of
/// `v₁ᵀS̃v₁ / |v₁|²`. By inverse iteration from `start` (the constrained solution, which
/// for most data is close to it), through the Cholesky factor; converged in a few steps
/// when the least eigenvalue stands apart, as it does for data near any quadric. Where it
/// does not converge (or `S̃` is singular), the full eigen-decomposition decides.
fn least_eigenvector(reduced: &M6, start: &Vector6<f64>) -> Vector6<f64> {
    if let Some(cholesky) = reduced.cholesky() {
        let mut v = start.normalize();
        for _ in 0..40 {
            let w = cholesky.solve(&v);
            let w = w / w.norm();
            if !w.iter().all(|x| x.is_finite()) {
                break;
            }
            let change = (w - v).norm().min((w + v).norm());
            v = w;
            if change < 1e-13 {
                return v;
            }
        }
    }
    match SymmetricEigen::try_new(*reduced, f64::EPSILON, crate::math::MAX_ITERATIONS) {
        Some(eigen) => eigen.eigenvectors.column(eigen.eigenvalues.imin()).into_owned(),
        None => Vector6::repeat(f64::NAN),
    }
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

/// Minimise `v₁ᵀ S̃ v₁` subject to `v₁ᵀ C v₁ = 1`.
fn constrained(reduced: &M6, k: f64) -> Result<Vector6<f64>, Error> {
    let c = constraint(k);
    symmetric_route(reduced, &c).map_or_else(|| general_route(reduced, &c), Ok)
}

/// Through the Cholesky factor of `S̃`: the eigenvector of the largest eigenvalue of
/// `L⁻¹ C L⁻ᵀ`, or `None` when `S̃` is not positive definite.
fn symmetric_route(reduced: &M6, c: &M6) -> Option<Vector6<f64>> {
    let l = reduced.cholesky()?.l();
    let l_inv = l.solve_lower_triangular(&M6::identity())?;
    let k = l_inv * c * l_inv.transpose();
    let eigen =
        SymmetricEigen::try_new(0.5 * (k + k.transpose()), f64::EPSILON, crate::math::MAX_ITERATIONS)?;
    let i = eigen.eigenvalues.imax();
    if !(eigen.eigenvalues[i] > 0.0) {
        return None;
    }
    let v = l_inv.transpose() * eigen.eigenvectors.column(i);
    let norm = v.dot(&(c * v));
    (norm > 0.0 && v.iter().all(|x| x.is_finite())).then(|| v / crate::math::sqrt(norm))
}

/// Among the eigenvectors of the non-symmetric `C⁻¹ S̃` with `vᵀCv > 0`, the one of least
/// `vᵀS̃v / vᵀCv`: for any `S̃`, singular ones included.
fn general_route(reduced: &M6, c: &M6) -> Result<Vector6<f64>, Error> {
    let c = *c;
    let m = c.try_inverse().ok_or(Error::NotEllipsoid)? * reduced;
    let scale = m.amax().max(f64::MIN_POSITIVE);
    let eigenvalues = m
        .try_schur(f64::EPSILON, crate::math::MAX_ITERATIONS)
        .ok_or(Error::NotEllipsoid)?
        .complex_eigenvalues();
    let mut best: Option<(f64, Vector6<f64>)> = None;
    for lambda in eigenvalues.iter() {
        if lambda.im.abs() > 1e-9 * scale {
            continue;
        }
        let shifted = m - M6::identity() * lambda.re;
        let svd = SVD::try_new(shifted, false, true, f64::EPSILON, crate::math::MAX_ITERATIONS)
            .ok_or(Error::NotEllipsoid)?;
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fit::moments::{scatter, Frame};
    use magfit_lab::sim::{random_distortion, Coverage, Random, Simulation};

    fn reduced_scatter(samples: &[nalgebra::Vector3<f64>]) -> M6 {
        let s = scatter(Frame::normalised(samples).unwrap().points());
        let s22_inv = s.fixed_view::<4, 4>(6, 6).into_owned().try_inverse().unwrap();
        let s12 = s.fixed_view::<6, 4>(0, 6).into_owned();
        let r = s.fixed_view::<6, 6>(0, 0).into_owned() - s12 * s22_inv * s12.transpose();
        0.5 * (r + r.transpose())
    }

    /// The quadric is defined up to sign: compare directions.
    fn same_direction(a: &Vector6<f64>, b: &Vector6<f64>) -> f64 {
        1.0 - a.normalize().dot(&b.normalize()).abs()
    }

    #[test]
    fn symmetric_route_finds_the_general_routes_eigenvector() {
        for seed in 0..60 {
            let coverage = [Coverage::Full, Coverage::Cap(70.0), Coverage::Walk][seed as usize % 3];
            let mut sim = Simulation::new(coverage, 100 + 40 * seed as usize, seed);
            sim.parts = random_distortion(&mut Random::new(seed + 500), 1000.0);
            sim.noise = 5.0;
            let reduced = reduced_scatter(&sim.run().samples);
            for k in [4.0, 6.5] {
                let c = constraint(k);
                let fast = symmetric_route(&reduced, &c).expect("noisy data: S̃ positive definite");
                let general = general_route(&reduced, &c).unwrap();
                assert!(same_direction(&fast, &general) < 1e-10, "seed {seed} k {k}");
                assert!((fast.dot(&(c * fast)) - 1.0).abs() < 1e-9);
            }
        }
    }

    #[test]
    fn inverse_iteration_finds_the_least_eigenvector() {
        for seed in 0..60 {
            let coverage = [Coverage::Full, Coverage::Cap(70.0), Coverage::Walk][seed as usize % 3];
            let mut sim = Simulation::new(coverage, 100 + 40 * seed as usize, seed);
            sim.parts = random_distortion(&mut Random::new(seed + 900), 1000.0);
            sim.noise = 5.0;
            let reduced = reduced_scatter(&sim.run().samples);
            let start = constrained(&reduced, 4.0).unwrap();
            let fast = least_eigenvector(&reduced, &start);
            let eigen = SymmetricEigen::new(reduced);
            let exact: Vector6<f64> = eigen.eigenvectors.column(eigen.eigenvalues.imin()).into_owned();
            assert!(same_direction(&fast, &exact) < 1e-14, "seed {seed}");
        }
    }

    #[test]
    fn exact_data_still_fit() {
        // Noise-free samples make S̃ singular: whichever route runs, the fit is exact.
        let gains = nalgebra::Matrix3::new(1.1, 0.05, 0.0, 0.05, 0.9, 0.02, 0.0, 0.02, 1.0);
        let raw: alloc::vec::Vec<_> = crate::sphere_grid(300).iter().map(|u| gains * u).collect();
        let s = scatter(Frame::normalised(&raw).unwrap().points());
        let e = fit(&s).unwrap().ellipsoid;
        let frame = Frame::normalised(&raw).unwrap();
        let worst =
            frame.points().map(|x| ((e.shape * (x - e.centre)).norm() - 1.0).abs()).fold(0.0, f64::max);
        assert!(worst < 1e-9, "{worst}");
    }
}
