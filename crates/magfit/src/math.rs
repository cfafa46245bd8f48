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

/// `Rotation3::from_euler_angles(roll, pitch, yaw)` (R = R_z(yaw) R_y(pitch) R_x(roll)),
/// with `libm`'s sine and cosine: nalgebra takes the platform's, which differ in the last
/// bit between a native build and WebAssembly, and the page must print what the CLI does.
pub(crate) fn euler_rotation(roll: f64, pitch: f64, yaw: f64) -> nalgebra::Rotation3<f64> {
    let (sr, cr) = (sin(roll), cos(roll));
    let (sp, cp) = (sin(pitch), cos(pitch));
    let (sy, cy) = (sin(yaw), cos(yaw));
    nalgebra::Rotation3::from_matrix_unchecked(Matrix3::new(
        cy * cp,
        cy * sp * sr - sy * cr,
        cy * sp * cr + sy * sr,
        sy * cp,
        sy * sp * sr + cy * cr,
        sy * sp * cr - cy * sr,
        -sp,
        cp * sr,
        cp * cr,
    ))
}

/// Iterations any iterative decomposition may take. nalgebra's plain constructors iterate
/// without a bound, and on extreme or non-finite entries never finish (the fuzzer found
/// one); these bounded ones give up instead, far beyond what a finite matrix needs.
pub(crate) const MAX_ITERATIONS: usize = 10_000;

/// Eigenvalues (ascending) and eigenvectors (columns) of a symmetric matrix; NaN when
/// the iteration does not converge, so that every positivity check fails.
pub(crate) fn sym_eigen(m: &Matrix3<f64>) -> (Vector3<f64>, Matrix3<f64>) {
    let Some(e) = SymmetricEigen::try_new(0.5 * (m + m.transpose()), f64::EPSILON, MAX_ITERATIONS) else {
        return (Vector3::repeat(f64::NAN), Matrix3::repeat(f64::NAN));
    };
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| e.eigenvalues[a].total_cmp(&e.eigenvalues[b]));
    let values = Vector3::from_fn(|i, _| e.eigenvalues[order[i]]);
    let vectors = Matrix3::from_fn(|r, c| e.eigenvectors[(r, order[c])]);
    (values, vectors)
}

/// Eigenvalues (ascending) of a symmetric matrix, in closed form (the trigonometric
/// solution of the characteristic cubic, Smith 1961): a tenth of the cost of the
/// iterative solver where the eigenvectors are not needed. Accurate to about 1e-15 of
/// the largest eigenvalue, and to about 1e-8 (the square root of the rounding) for two
/// nearly equal ones: ample for the thickness and axis-ratio checks, which compare
/// eigenvalues against thresholds of a few per cent.
pub(crate) fn sym_eigenvalues(m: &Matrix3<f64>) -> Vector3<f64> {
    let a = 0.5 * (m + m.transpose());
    let off = a[(0, 1)] * a[(0, 1)] + a[(0, 2)] * a[(0, 2)] + a[(1, 2)] * a[(1, 2)];
    let q = a.trace() / 3.0;
    let (d0, d1, d2) = (a[(0, 0)] - q, a[(1, 1)] - q, a[(2, 2)] - q);
    let p2 = d0 * d0 + d1 * d1 + d2 * d2 + 2.0 * off;
    if !(p2 > 0.0) || !(off > 1e-32 * p2) {
        // Diagonal (or a multiple of the identity): the diagonal is the answer.
        let mut v = [a[(0, 0)], a[(1, 1)], a[(2, 2)]];
        v.sort_by(f64::total_cmp);
        return Vector3::from(v);
    }
    let p = sqrt(p2 / 6.0);
    let b = (a - Matrix3::identity() * q) / p;
    let r = (b.determinant() / 2.0).clamp(-1.0, 1.0);
    let phi = libm::acos(r) / 3.0;
    let largest = q + 2.0 * p * cos(phi);
    let smallest = q + 2.0 * p * cos(phi + 2.0 * core::f64::consts::PI / 3.0);
    Vector3::new(smallest, 3.0 * q - largest - smallest, largest)
}

/// `m^p` for a symmetric positive definite `m` (p = 1/2 or −1/2 in practice).
/// Returns `None` when `m` is not positive definite.
pub(crate) fn sym_pow(m: &Matrix3<f64>, p: f64) -> Option<Matrix3<f64>> {
    if m[(0, 1)] == 0.0
        && m[(0, 2)] == 0.0
        && m[(1, 2)] == 0.0
        && m[(1, 0)] == 0.0
        && m[(2, 0)] == 0.0
        && m[(2, 1)] == 0.0
    {
        // Diagonal (the sphere and axis fits): the power of each entry.
        let d = m.diagonal();
        if !(d.min() > 0.0) || !d.iter().all(|v| v.is_finite()) {
            return None;
        }
        return Some(Matrix3::from_diagonal(&d.map(|v| libm::pow(v, p))));
    }
    let (values, vectors) = sym_eigen(m);
    if !(values[0] > 0.0) || !values.iter().all(|v| v.is_finite()) {
        return None;
    }
    let d = Matrix3::from_diagonal(&values.map(|v| libm::pow(v, p)));
    let r = vectors * d * vectors.transpose();
    Some(0.5 * (r + r.transpose()))
}

/// A monotone stand-in for the angle of `(x, y)` from the +x axis, counter-clockwise,
/// in `[0, 4)` (the "diamond angle"): comparing it against the same function of bin
/// boundaries bins an azimuth exactly, without the cost of `atan2` in hot loops.
pub(crate) fn diamond_angle(x: f64, y: f64) -> f64 {
    let l1 = x.abs() + y.abs();
    if !(l1 > 0.0) {
        return 0.0;
    }
    // Quadrant q counter-clockwise from +x, and the way into it: y/l1, −x/l1, −y/l1,
    // x/l1, which are |y|/l1 or |x|/l1. Selected without branches: random directions
    // made the quadrant's branch mispredict on every other sample.
    let (y_neg, x_neg) = (y < 0.0, x < 0.0);
    let odd = y_neg != x_neg;
    let q = f64::from(2 * u8::from(y_neg) + u8::from(odd));
    let along = if odd { x.abs() } else { y.abs() };
    q + along / l1
}

/// Increasing boundaries inside `[lo, hi]`, with a table over that range so that a
/// lookup is one table read and a step or two instead of a binary search (whose
/// unpredictable branches were the cost of binning directions).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Bounds {
    bounds: Vec<f64>,
    /// `table[t]`: how many boundaries lie at or below the left edge of cell `t`.
    table: Vec<u16>,
    lo: f64,
    /// Cells per unit of `x`.
    scale: f64,
}

impl Bounds {
    pub fn new(bounds: Vec<f64>, lo: f64, hi: f64) -> Self {
        let cells = 4 * (bounds.len() + 1);
        let scale = cells as f64 / (hi - lo);
        let table = (0..cells)
            .map(|t| if t == 0 { 0 } else { bounds.partition_point(|&b| b <= lo + t as f64 / scale) as u16 })
            .collect();
        Bounds { bounds, table, lo, scale }
    }

    /// `bounds.partition_point(|&b| b <= x)`, exactly.
    #[inline]
    pub fn count_at_most(&self, x: f64) -> usize {
        // One cell early, so that rounding in the cell index can only start the count
        // low, never high (a NaN starts at cell 0).
        let t = (((x - self.lo) * self.scale) as usize).saturating_sub(1).min(self.table.len() - 1);
        let mut i = usize::from(self.table[t]);
        while i < self.bounds.len() && self.bounds[i] <= x {
            i += 1;
        }
        i
    }

    /// Number of boundaries.
    pub fn len(&self) -> usize {
        self.bounds.len()
    }

    /// The boundaries, increasing.
    pub fn bounds(&self) -> &[f64] {
        &self.bounds
    }
}

/// Equal azimuth bins, measured as `atan2(y, x) + π`: bin `j` of `m` covers
/// `[2πj/m, 2π(j+1)/m)` from the −x axis.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct AzimuthBins {
    /// Diamond angles of the interior boundaries, increasing, in `(0, 4)`.
    bounds: Bounds,
}

impl AzimuthBins {
    pub fn new(m: usize) -> Self {
        let bounds = (1..m)
            .map(|j| {
                let t = 2.0 * core::f64::consts::PI * j as f64 / m as f64;
                diamond_angle(cos(t), sin(t))
            })
            .collect();
        AzimuthBins { bounds: Bounds::new(bounds, 0.0, 4.0) }
    }

    /// The bin of the direction `(x, y)`.
    #[inline]
    pub fn bin(&self, x: f64, y: f64) -> usize {
        self.bin_of_diamond(diamond_angle(-x, -y))
    }

    /// The bin of the direction whose [`diamond_angle`] of `(−x, −y)` is `d`.
    #[inline]
    pub fn bin_of_diamond(&self, d: f64) -> usize {
        self.bounds.count_at_most(d)
    }

    /// The interior boundaries' diamond angles, increasing.
    pub fn bounds(&self) -> &[f64] {
        self.bounds.bounds()
    }
}

/// The six directions ±x, ±y, ±z: with equal weights, a quadrature rule that gives the
/// exact mean over the sphere of any polynomial in `u` of degree up to 3. The full-sphere
/// error and its prediction only ever average quadratics in `u`, so six points do exactly
/// what a fine grid does approximately.
pub fn sphere_rule() -> [Vector3<f64>; 6] {
    [Vector3::x(), -Vector3::x(), Vector3::y(), -Vector3::y(), Vector3::z(), -Vector3::z()]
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_diamond_angle_is_the_quadrant_formula_bit_for_bit() {
        let by_quadrant = |x: f64, y: f64| {
            let l1 = x.abs() + y.abs();
            if !(l1 > 0.0) {
                return 0.0;
            }
            let (x, y) = (x / l1, y / l1);
            match (y >= 0.0, x >= 0.0) {
                (true, true) => y,
                (true, false) => 1.0 - x,
                (false, false) => 2.0 - y,
                (false, true) => 3.0 + x,
            }
        };
        let values = [0.0, -0.0, 1e-300, -1e-300, 0.3, -0.3, 1.0, -1.0, 7.5e12, -2.0 / 3.0, f64::NAN];
        for k in 0..200_000u64 {
            let h = k.wrapping_mul(0x9E37_79B9_7F4A_7C15);
            let (x, y) = if k < (values.len() * values.len()) as u64 {
                (values[k as usize % values.len()], values[k as usize / values.len()])
            } else {
                (
                    ((h >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0,
                    ((h >> 3) % 2001) as f64 / 1000.0 - 1.0,
                )
            };
            let (a, b) = (diamond_angle(x, y), by_quadrant(x, y));
            assert!(a == b || (a.is_nan() && b.is_nan()), "({x}, {y}): {a} against {b}");
        }
    }

    #[test]
    fn azimuth_bins_agree_with_atan2() {
        for m in [1, 3, 36, 100] {
            let bins = AzimuthBins::new(m);
            for k in 0..10_000 {
                // Avoid exact boundaries, where rounding may go either way.
                let t = (k as f64 + 0.37) / 10_000.0 * 2.0 * core::f64::consts::PI;
                let (x, y) = (cos(t) * 3.0, sin(t) * 3.0);
                let phi = libm::atan2(y, x) + core::f64::consts::PI;
                let expect = ((phi / (2.0 * core::f64::consts::PI) * m as f64) as usize).min(m - 1);
                assert_eq!(bins.bin(x, y), expect, "m {m} t {t}");
            }
        }
    }

    #[test]
    fn closed_form_eigenvalues_match_the_iterative_solver() {
        let mut rng = magfit_lab::sim::Random::new(3);
        for case in 0..500 {
            let r = rng.rotation().into_inner();
            let mut d = Vector3::new(rng.range(0.01, 2.0), rng.range(0.01, 2.0), rng.range(0.01, 2.0));
            match case % 5 {
                0 => d.y = d.x,                // a repeated eigenvalue
                1 => d = Vector3::repeat(d.x), // a multiple of the identity
                2 => d.x = 1e-9,               // nearly singular
                _ => {}
            }
            let m = r * Matrix3::from_diagonal(&d) * r.transpose();
            let fast = sym_eigenvalues(&m);
            let slow = sym_eigen(&m).0;
            // Nearly equal eigenvalues are only determined to the square root of the rounding.
            let tolerance = if case % 5 <= 1 { 1e-7 } else { 1e-12 };
            assert!((fast - slow).amax() < tolerance * slow.amax(), "case {case}: {fast:?} vs {slow:?}");
        }
        let diagonal = Matrix3::from_diagonal(&Vector3::new(3.0, -1.0, 2.0));
        assert_eq!(sym_eigenvalues(&diagonal), Vector3::new(-1.0, 2.0, 3.0));
    }

    #[test]
    fn bounds_count_as_partition_point() {
        let mut rng = magfit_lab::sim::Random::new(9);
        for m in [0usize, 1, 5, 17, 40] {
            let mut b: Vec<f64> = (0..m).map(|_| rng.range(-1.0, 1.0)).collect();
            b.sort_by(f64::total_cmp);
            let bounds = Bounds::new(b.clone(), -1.0, 1.0);
            let mut probes: Vec<f64> = (0..2000).map(|_| rng.range(-1.2, 1.2)).collect();
            probes.extend(b.iter().copied()); // exact ties
            probes.extend([-1.0, 1.0, f64::NAN, f64::INFINITY, f64::NEG_INFINITY]);
            for x in probes {
                assert_eq!(bounds.count_at_most(x), b.partition_point(|&v| v <= x), "m {m} x {x}");
            }
        }
    }
}
