//! Adjusted least squares (ALS): the consistent closed-form ellipsoid.
//!
//! A. Kukush, I. Markovsky and S. Van Huffel, "Consistent estimation in an implicit
//! quadratic measurement error model", Comput. Stat. Data Anal. 47 (2004) 123–147, and
//! I. Markovsky, A. Kukush and S. Van Huffel, "Consistent least squares fitting of
//! ellipsoids", Numer. Math. 98 (2004) 177–194.
//!
//! The algebraic fits minimise `θᵀ S θ` with `S = Σ d(xᵢ) d(xᵢ)ᵀ` the scatter of the
//! monomials `d = [x², y², z², 2yz, 2xz, 2xy, 2x, 2y, 2z, 1]` of the noisy points
//! `xᵢ = x₀ᵢ + eᵢ`, `eᵢ ~ N(0, s² I)`. `E[S]` is not `S₀ = Σ d(x₀ᵢ) d(x₀ᵢ)ᵀ`: every
//! entry of `S` is a sum of monomials `x^a y^b z^c` of degree ≤ 4, and
//! `E[x^k] = Σⱼ C(k, 2j) (2j − 1)!! s^{2j} x₀^{k−2j}`, so the fit is pulled by terms of
//! order `s²` that do not fade with N. ALS replaces each monomial by its unbiased
//! estimate, a product over the axes of
//!
//! ```text
//! t₀ = 1, t₁ = x, t₂ = x² − s², t₃ = x³ − 3s²x, t₄ = x⁴ − 6s²x² + 3s⁴
//! ```
//!
//! (`E[t_k(x)] = x₀^k`: the Hermite polynomials in `x/s` scaled by `s^k`), which gives the
//! corrected moment matrix `Ψ(s²)` with `E[Ψ(s²)] = S₀`, a quadratic in `s²`. Every
//! monomial of degree ≤ 4 is already an entry of `S`, so `Ψ` is read off the scatter
//! matrix the other closed forms use: no pass of its own, and a stream that keeps the
//! running sums of the monomials can make it.
//!
//! The true points lie on the quadric, so `S₀ θ₀ = 0`: `S₀` is singular. The noise
//! variance is estimated as the `s²` that makes `Ψ(s²)` singular — the least `s² > 0`
//! where the least eigenvalue of `Ψ` reaches zero (`Ψ(0) = S` is positive definite for
//! noisy data) — and `θ` is the null vector of `Ψ(ŝ²)`. Both estimates are consistent
//! as N grows with the noise fixed (KMV 2004, theorems 1 and 2), for noise independent
//! of the points with the same variance on each axis; correlation in time does not
//! matter (only each sample's own noise enters), a different variance per axis does.
//!
//! The result has no ellipsoid constraint: on data that cover too little of the sphere
//! it may be another quadric. The Li–Griffiths fit (`ellipsoid.rs`) of the uncorrected
//! scatter is then the closed form, as before.

use super::moments::{quadric_to_ellipsoid, Ellipsoid};
use nalgebra::{SMatrix, SymmetricEigen};

type M10 = SMatrix<f64, 10, 10>;

/// Each monomial's exponents of `x, y, z` and its constant factor.
const MONOMIALS: [([usize; 3], f64); 10] = [
    ([2, 0, 0], 1.0),
    ([0, 2, 0], 1.0),
    ([0, 0, 2], 1.0),
    ([0, 1, 1], 2.0),
    ([1, 0, 1], 2.0),
    ([1, 1, 0], 2.0),
    ([1, 0, 0], 2.0),
    ([0, 1, 0], 2.0),
    ([0, 0, 1], 2.0),
    ([0, 0, 0], 1.0),
];

/// The coefficient of `s^{2j} x^{k − 2j}` in `t_k(x)`: `(−1)^j C(k, 2j) (2j − 1)!!`.
fn hermite(k: usize, j: usize) -> f64 {
    match (k, j) {
        (_, 0) => 1.0,
        (2, 1) => -1.0,
        (3, 1) => -3.0,
        (4, 1) => -6.0,
        (4, 2) => 3.0,
        _ => 0.0,
    }
}

/// The raw moments `Σ x^a y^b z^c` (degree ≤ 4), read off the scatter matrix.
struct Moments([[[f64; 5]; 5]; 5]);

impl Moments {
    fn of(s: &M10) -> Self {
        let mut m = [[[0.0; 5]; 5]; 5];
        for (i, (a, ca)) in MONOMIALS.iter().enumerate() {
            for (j, (b, cb)) in MONOMIALS.iter().enumerate().skip(i) {
                m[a[0] + b[0]][a[1] + b[1]][a[2] + b[2]] = s[(i, j)] / (ca * cb);
            }
        }
        Moments(m)
    }

    /// The coefficient of `s^{2p}` in the unbiased estimate of `Σ x₀^a y₀^b z₀^c`.
    fn corrected(&self, [a, b, c]: [usize; 3], p: usize) -> f64 {
        let mut total = 0.0;
        for jx in 0..=a / 2 {
            for jy in 0..=b / 2 {
                for jz in (0..=c / 2).filter(|jz| jx + jy + jz == p) {
                    let h = hermite(a, jx) * hermite(b, jy) * hermite(c, jz);
                    total += h * self.0[a - 2 * jx][b - 2 * jy][c - 2 * jz];
                }
            }
        }
        total
    }

    /// `Ψ(s²) = Ψ₀ + s² Ψ₁ + s⁴ Ψ₂` (the monomials' degrees are at most 4): the three
    /// matrices, so that the search for `ŝ²` evaluates `Ψ` at many `s²` for the cost of
    /// two additions each (on a 200-sample window, building `Ψ` entry by entry at each
    /// `s²` was a quarter of the whole judgement's time).
    fn psi(&self) -> Psi {
        Psi(core::array::from_fn(|p| {
            M10::from_fn(|i, j| {
                let ((a, ca), (b, cb)) = (MONOMIALS[i], MONOMIALS[j]);
                ca * cb * self.corrected([a[0] + b[0], a[1] + b[1], a[2] + b[2]], p)
            })
        }))
    }
}

/// The corrected moment matrix as its three coefficients in `s²`.
struct Psi([M10; 3]);

impl Psi {
    fn at(&self, s2: f64) -> M10 {
        self.0[0] + self.0[1] * s2 + self.0[2] * (s2 * s2)
    }

    /// `Ψ(s2)` with each monomial scaled by `d` (`D Ψ D`).
    fn scaled(&self, s2: f64, d: &SMatrix<f64, 10, 1>) -> M10 {
        let p = self.at(s2);
        M10::from_fn(|i, j| p[(i, j)] * d[i] * d[j])
    }
}

/// The monomials' scales `1/√S_ii`, so that they are of comparable size: the test of
/// definiteness is then fair, and the least eigenvector well posed.
fn scaling(s: &M10) -> SMatrix<f64, 10, 1> {
    SMatrix::<f64, 10, 1>::from_fn(|i, _| 1.0 / crate::math::sqrt(s[(i, i)].max(f64::MIN_POSITIVE)))
}

/// The ALS ellipsoid and its noise variance.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Adjusted {
    pub ellipsoid: Ellipsoid,
    /// `ŝ²`: the noise variance per axis in the frame's units.
    pub noise_variance: f64,
}

/// The noise variance `ŝ²` that makes `Ψ` singular, from the scatter matrix `s` of the
/// monomials of `n` points in the fits' frame (unit RMS radius, so `ŝ² < 1`); `None` when
/// `S` itself is singular (exact data) or no such `ŝ²` below 1 exists.
#[cfg(test)]
fn noise_variance(s: &M10) -> Option<f64> {
    singular_at(&Moments::of(s).psi(), &scaling(s))
}

/// The least `s² < 1` where `Ψ` (scaled by `d`) turns singular. The bracket is kept by
/// definiteness (a Cholesky factorisation), as a bisection keeps it; each new point is
/// the Illinois variant of regula falsi on `det Ψ(s²)` (a polynomial, of one sign below
/// the root and of the other just above it), or the midpoint when that proposal is not
/// inside the bracket. A 200-sample window's bisection took about 45 factorisations;
/// this takes about a dozen factorisations and determinants, to the same 1e-12.
fn singular_at(psi: &Psi, d: &SMatrix<f64, 10, 1>) -> Option<f64> {
    let definite = |t: f64| psi.scaled(t, d).cholesky().is_some();
    let det = |t: f64| psi.scaled(t, d).determinant();
    if !definite(0.0) {
        return None;
    }
    let (mut lo, mut hi) = (0.0, 1e-8);
    while definite(hi) {
        lo = hi;
        hi *= 4.0;
        if hi > 1.0 {
            return None;
        }
    }
    let (mut f_lo, mut f_hi) = (det(lo), det(hi));
    // Which end moved last: the Illinois step halves the other end's value when the same
    // end moves twice, so that both ends close in.
    let mut last_low = None;
    for _ in 0..60 {
        let secant = (lo * f_hi - hi * f_lo) / (f_hi - f_lo);
        let t = if f_lo * f_hi < 0.0 && secant > lo && secant < hi { secant } else { 0.5 * (lo + hi) };
        if definite(t) {
            (lo, f_lo) = (t, det(t));
            if last_low == Some(true) {
                f_hi *= 0.5;
            }
            last_low = Some(true);
        } else {
            (hi, f_hi) = (t, det(t));
            if last_low == Some(false) {
                f_lo *= 0.5;
            }
            last_low = Some(false);
        }
        if hi - lo <= 1e-12 * hi {
            break;
        }
    }
    Some(0.5 * (lo + hi))
}

/// The ALS fit from the scatter matrix, or `None` when the corrected quadric is not an
/// ellipsoid (or `S` is singular: exact data, which the uncorrected fit fits exactly).
pub(crate) fn fit(s: &M10) -> Option<Adjusted> {
    let (psi, d) = (Moments::of(s).psi(), scaling(s));
    let s2 = singular_at(&psi, &d)?;
    let scaled = psi.scaled(s2, &d);
    let eigen = SymmetricEigen::try_new(scaled, f64::EPSILON, crate::math::MAX_ITERATIONS)?;
    let k = eigen.eigenvalues.iamin();
    let w = eigen.eigenvectors.column(k);
    let v: [f64; 10] = core::array::from_fn(|i| w[i] * d[i]);
    let ellipsoid = quadric_to_ellipsoid(&v).ok()?;
    // A quadric whose quadratic part is not definite has no real `shape`; one of the
    // wrong sign has none either: `quadric_to_ellipsoid` refuses both.
    Some(Adjusted { ellipsoid, noise_variance: s2 })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fit::moments::{scatter, Frame};
    use magfit_lab::sim::{random_distortion, Coverage, Random, Simulation};

    #[test]
    fn the_noise_variance_is_recovered() {
        // σ = 4 % of the field on a random distortion, 20 000 samples: ŝ within 3 %.
        for seed in 0..4 {
            let mut sim = Simulation::new(Coverage::Full, 20_000, seed);
            sim.parts = random_distortion(&mut Random::new(seed + 77), sim.field);
            sim.noise = 0.04 * sim.field;
            let samples = sim.run().samples;
            let frame = Frame::normalised(&samples).unwrap();
            let s2 = noise_variance(&scatter(frame.points())).unwrap();
            let sigma = crate::math::sqrt(s2) * frame.scale;
            assert!((sigma / sim.noise - 1.0).abs() < 0.03, "seed {seed}: {sigma} vs {}", sim.noise);
        }
    }

    #[test]
    fn corrected_moments_are_unbiased_for_known_points() {
        // Ψ(s²) of a point x equals d(x₀)d(x₀)ᵀ in expectation: with x = x₀ ± s on each
        // axis in all eight sign combinations (a design whose moments up to the third
        // match the Gaussian's), the degree-≤ 2 entries are exact.
        let x0 = nalgebra::Vector3::new(0.3, -0.5, 0.8);
        let s = 0.1;
        let mut points = alloc::vec::Vec::new();
        for k in 0..8 {
            let sign = |b: usize| if k >> b & 1 == 1 { s } else { -s };
            points.push(x0 + nalgebra::Vector3::new(sign(0), sign(1), sign(2)));
        }
        let psi = Moments::of(&scatter(points.iter().copied())).psi().at(s * s);
        let d = crate::fit::moments::monomials(&x0);
        // Entries of degree ≤ 2 in the point: the linear monomials against everything
        // of degree ≤ 1, and x², y², z² against the constant.
        for (i, j) in [(6, 9), (7, 9), (8, 9), (6, 6), (6, 7), (7, 8), (0, 9), (3, 9), (9, 9)] {
            assert!((psi[(i, j)] / 8.0 - d[i] * d[j]).abs() < 1e-12, "({i}, {j})");
        }
    }
}
