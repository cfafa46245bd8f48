//! Convex-hull volume, the paper's index Z (eq. 8).
//!
//! The hull comes from magfit's own quickhull (`quickhull.rs`: faster than parry's for
//! the windows magfit judges, and checked against parry in the tests); the volume is the
//! sum of the signed tetrahedra from the centroid to each facet. Degenerate input (fewer
//! than four distinct points, or all points on one plane or line) has volume 0 by
//! definition and never reaches the hull algorithm.

use crate::math::sym_eigenvalues;
use alloc::vec::Vec;
use nalgebra::{Matrix3, Vector3};

/// Relative thickness below which the points count as flat (volume 0).
const FLAT: f64 = 1e-9;

/// Volume of the convex hull of `points`, in the points' units cubed.
///
/// ```
/// use magfit::judge::hull::hull_volume;
/// use nalgebra::Vector3;
///
/// let tetrahedron = [Vector3::zeros(), Vector3::x(), Vector3::y(), Vector3::z()];
/// assert!((hull_volume(&tetrahedron) - 1.0 / 6.0).abs() < 1e-12);
/// assert_eq!(hull_volume(&[Vector3::x(), Vector3::y(), -Vector3::x(), -Vector3::y()]), 0.0);
/// ```
pub fn hull_volume(points: &[Vector3<f64>]) -> f64 {
    if points.len() < 4 {
        return 0.0;
    }
    let inv_n = 1.0 / points.len() as f64;
    let centre = points.iter().fold(Vector3::zeros(), |a, p| a + p * inv_n);
    let cov =
        points.iter().fold(Matrix3::zeros(), |a, p| a + (p - centre) * (p - centre).transpose()) * inv_n;
    // Closed-form eigenvalues: a flat set their rounding misses is caught by the hull
    // itself (no tetrahedron of volume).
    let eig = sym_eigenvalues(&cov);
    if !(eig[0] > FLAT * FLAT * eig[2]) {
        return 0.0;
    }
    // Work about the centroid, in units of the spread: the hull's tolerance is relative.
    let scale = crate::math::sqrt(eig[2]);
    let inv_scale = 1.0 / scale;
    let local: Vec<Vector3<f64>> = points.iter().map(|p| (p - centre) * inv_scale).collect();
    super::quickhull::volume(&local).unwrap_or(0.0) * scale * scale * scale
}

/// The same volume by parry's hull, the reference the tests hold magfit's to.
#[cfg(test)]
fn parry_volume(points: &[Vector3<f64>]) -> f64 {
    use parry3d_f64::math::Vector as PVector;
    let n = points.len() as f64;
    let centre = points.iter().fold(Vector3::zeros(), |a, p| a + p / n);
    let cov = points.iter().fold(Matrix3::zeros(), |a, p| a + (p - centre) * (p - centre).transpose() / n);
    let eig = crate::math::sym_eigen(&cov).0;
    if points.len() < 4 || !(eig[0] > FLAT * FLAT * eig[2]) {
        return 0.0;
    }
    let local: Vec<PVector> =
        points.iter().map(|p| p - centre).map(|q| PVector::new(q.x, q.y, q.z)).collect();
    let Ok((v, faces)) = parry3d_f64::transformation::try_convex_hull(&local) else { return 0.0 };
    let six: f64 = faces
        .iter()
        .map(|f| {
            let [a, b, c] = f.map(|i| v[i as usize]);
            a.dot(b.cross(c))
        })
        .sum();
    (six / 6.0).abs()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quickhull_agrees_with_parry() {
        let mut rng = magfit_lab::sim::Random::new(4);
        for case in 0..400 {
            let n = if case % 50 == 7 { 5000 } else { 4 + case % 300 };
            let pts: Vec<Vector3<f64>> = (0..n)
                .map(|_| match case % 4 {
                    0 => rng.direction(),
                    1 => Vector3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)),
                    // Quantised: many duplicates and coplanar points.
                    2 => rng.direction().map(|c| libm::round(c * 4.0)),
                    _ => rng.direction() * 0.01 + Vector3::new(0.0, 0.0, 1.0),
                })
                .collect();
            let ours = hull_volume(&pts);
            let theirs = parry_volume(&pts);
            assert!((ours - theirs).abs() <= 1e-9 * theirs.max(1e-12), "case {case}: {ours} vs {theirs}");
        }
    }

    #[test]
    fn cube_and_sphere_volumes() {
        let mut cube = Vec::new();
        for i in 0..8 {
            cube.push(Vector3::new((i & 1) as f64, ((i >> 1) & 1) as f64, ((i >> 2) & 1) as f64) * 2.0);
        }
        cube.push(Vector3::new(1.0, 1.0, 1.0)); // interior
        assert!((hull_volume(&cube) - 8.0).abs() < 1e-9);
        let sphere: Vec<_> = crate::sphere_grid(2000).iter().map(|u| u * 3.0).collect();
        let v = hull_volume(&sphere);
        let exact = 4.0 / 3.0 * core::f64::consts::PI * 27.0;
        assert!(v < exact && v > 0.99 * exact, "{v} vs {exact}");
    }

    #[test]
    fn degenerate_input_has_zero_volume() {
        assert_eq!(hull_volume(&[]), 0.0);
        assert_eq!(hull_volume(&[Vector3::new(1.0, 2.0, 3.0); 50]), 0.0);
        let plane: Vec<_> = crate::sphere_grid(100).iter().map(|u| Vector3::new(u.x, u.y, 5.0)).collect();
        assert_eq!(hull_volume(&plane), 0.0);
        let line: Vec<_> = (0..30).map(|i| Vector3::new(i as f64, 2.0 * i as f64, 1.0)).collect();
        assert_eq!(hull_volume(&line), 0.0);
        let mut dupes = alloc::vec![Vector3::new(0.0, 0.0, 0.0); 20];
        dupes.extend([Vector3::x(), Vector3::y(), Vector3::z()]);
        assert!((hull_volume(&dupes) - 1.0 / 6.0).abs() < 1e-12);
    }
}
