//! The geometric fit's noise bias and its removal: a hyper-accurate correction.
//!
//! In the spirit of K. Kanatani, "Statistical optimization for geometric fitting:
//! theoretical accuracy bound and high order error analysis", Int. J. Comput. Vis. 80
//! (2008) 167–188, and "Ellipse fitting with hyperaccuracy", IEICE Trans. Inf. & Syst.
//! E89-D (2006): the maximum-likelihood estimate of a curved model fitted to noisy points
//! is biased by a term of order `σ²` that no number of samples removes; it is estimated
//! from the data and subtracted.
//!
//! The refinement solves `ψ(θ) = Σ Jᵢᵀ rᵢ = 0` with `rᵢ = |A(xᵢ − b)| − 1` (`refine.rs`).
//! With `xᵢ = x₀ᵢ + eᵢ`, `eᵢ ~ N(0, Σ)` in the fit's frame, `Σ = diag(σₓ², σᵧ², σ_z²)`
//! (a sensor's axes are read apart: their noise is independent, not equal — a QMC5883L
//! at rest reads 72, 57 and 151 counts), `y = A(x − b)`, `ŷ = y/|y|`, `P = I − ŷŷᵀ` and
//! `g = Aŷ` (A symmetric), at the true `θ₀` (`|y₀| = 1`):
//!
//! ```text
//! r  ≈ ŷᵀAe + ½ eᵀA P A e,         βᵢ = E[rᵢ] = ½ (tr AΣA − gᵀΣg)
//! ŷ  ≈ ŷ₀ + P A e,                 d = x − b = d₀ + e
//! E[∂r/∂b · r]    = −A (ŷ β + w),                         w = P A Σ g = AΣg − ŷ gᵀΣg
//! E[∂r/∂A_kl · r] = (ŷ β + w)_k d_l + ŷ_k (Σg)_l
//! ```
//!
//! to order `Σ`, so `E[ψ(θ₀)] = Σ cᵢ ≠ 0`, and the estimate is off by
//! `θ̂ − θ₀ ≈ −(JᵀJ)⁻¹ Σ cᵢ`: the shape of `A` is pulled by `AΣA` (the noise is
//! larger, in the calibrated frame, along the axes `A` stretches and the axes that read
//! noisier). The correction solves `Σ (Jᵢᵀrᵢ − cᵢ(θ)) = 0` from `θ̂`, each Gauss–Newton
//! step with `cᵢ` at its own `θ`: the first step alone, `(JᵀJ)⁻¹ Σ cᵢ` at `θ̂`, leaves a
//! bias of order `Σ` times the correction, which the steps after it remove. The noise
//! variances are the residual's: `E[rᵢ²] = gᵢᵀΣgᵢ`, a linear regression of `rᵢ²` on
//! `gᵢ ∘ gᵢ` ([`axis_variances`]), shrunk towards the isotropic
//! `ŝ² = Σ rᵢ² / Σ |gᵢ|² · N/(N − p)` where the directions cannot tell the axes apart.
//! With `Σ = s² I` this is the isotropic correction; with a QMC5883L's rest noise on that
//! set's own directions, the isotropic one left the fit 2.0 % off the truth, the per-axis
//! one 0.41 % (docs/noise.md). Equal variances are kept unless the data reject them.
//!
use super::moments::{Ellipsoid, Frame};
use nalgebra::{Matrix3, SVector, Vector3};

/// Shrinkage of the per-axis variances towards the isotropic one, as a share of the
/// mean eigenvalue of the regression's normal matrix: on a full sphere its eigenvalues
/// are `N/3` and `2N/15` (twice), so the estimate is the data's; where an axis is never
/// along the field (a band, level turns) its variance is the isotropic one.
const RIDGE: f64 = 1e-3;

/// The noise variance of each axis (frame units) from the residual at the optimum `e`:
/// `E[rᵢ²] = gᵢᵀ Σ gᵢ = Σₖ gᵢₖ² σₖ²` for independent noise on the axes, so the
/// variances are the least-squares regression of `rᵢ²` on `gᵢ ∘ gᵢ`, shrunk towards
/// `isotropic` where the directions do not tell the axes apart ([`RIDGE`]), and scaled
/// by `N/(N − p)` as the isotropic estimate is.
/// `unweighted` is the [`Regression`] without weights at `e`, summed by the caller's pass.
pub(crate) fn axis_variances(
    points: &Frame<'_>,
    e: &Ellipsoid,
    unweighted: RegressionSums,
    isotropic: f64,
    dof: f64,
) -> Vector3<f64> {
    // Twice: `Var(rᵢ²) = 2 (gᵢᵀΣgᵢ)²`, so the second pass weights each sample by the
    // inverse of that from the first (unweighted, σ 3/2/8 % of the field read the 2 %
    // axis 13 % high; weighted, 5 %).
    let iso = Vector3::repeat(isotropic);
    let Some((first, _)) = solve(unweighted, isotropic, dof) else { return iso };
    let weighted = Regression::new(e, Some((first, 1e-3 * isotropic)));
    let Some((v, information)) = solve(super::refine::fold_extra(points, e, &weighted), isotropic, dof)
    else {
        return iso;
    };
    // One variance for every axis unless the data say otherwise: the weighted
    // regression's information is `Σ qqᵀ / 2(qᵀv)²`, and the χ² (2 degrees of freedom)
    // of the nearest equal variances must exceed [`ANISOTROPY_CHI2`].
    let ones = Vector3::repeat(1.0);
    let pull = (information * ones).dot(&ones);
    if !(pull > 0.0) {
        return iso;
    }
    let c = (information * v).dot(&ones) / pull;
    let d = v - ones * c;
    if (information * d).dot(&d) < ANISOTROPY_CHI2 {
        iso
    } else {
        v
    }
}

/// χ² (2 degrees of freedom) beyond which the axes' noise variances count as different:
/// a chance of 3·10⁻⁴ for equal ones.
const ANISOTROPY_CHI2: f64 = 16.0;

/// A [`Regression`]'s sums, `(Σ wᵢ qᵢqᵢᵀ, Σ wᵢ rᵢ² qᵢ)`.
pub(crate) type RegressionSums = (Matrix3<f64>, Vector3<f64>);

/// The sums of the regression of `rᵢ²` on `qᵢ = gᵢ ∘ gᵢ` at an ellipsoid, `Σ wᵢ qᵢqᵢᵀ`
/// and `Σ wᵢ rᵢ² qᵢ`: unweighted, or with `wᵢ = 1/(qᵢᵀv)²` for the variances `v` of a
/// first regression (`qᵢᵀv` floored).
pub(crate) struct Regression {
    a: Matrix3<f64>,
    weights_from: Option<(Vector3<f64>, f64)>,
}

impl Regression {
    pub(crate) fn new(e: &Ellipsoid, weights_from: Option<(Vector3<f64>, f64)>) -> Self {
        Regression { a: e.shape, weights_from }
    }
}

impl super::refine::Extra for Regression {
    type Sum = RegressionSums;
    fn zero(&self) -> Self::Sum {
        (Matrix3::zeros(), Vector3::zeros())
    }
    #[inline(always)]
    fn add(&self, (m, rhs): &mut Self::Sum, _: &Vector3<f64>, y: &Vector3<f64>, norm: f64) {
        let g = self.a * (y / norm);
        let q = g.component_mul(&g);
        let w = self.weights_from.map_or(1.0, |(v, floor)| {
            let expected = q.dot(&v).max(floor);
            1.0 / (expected * expected)
        });
        let r = norm - 1.0;
        *m += q * q.transpose() * w;
        *rhs += q * (r * r * w);
    }
    fn merge(&self, a: Self::Sum, b: Self::Sum) -> Self::Sum {
        (a.0 + b.0, a.1 + b.1)
    }
}

/// The variances of the regression from its sums, and its information matrix (for the
/// weighted one, `Σ qqᵀ / 2(qᵀv)²`).
fn solve(
    (m, rhs): (Matrix3<f64>, Vector3<f64>),
    isotropic: f64,
    dof: f64,
) -> Option<(Vector3<f64>, Matrix3<f64>)> {
    let ridge = RIDGE * m.trace() / 3.0;
    if !(ridge > 0.0 && isotropic > 0.0) {
        return None;
    }
    let shrunk = m + Matrix3::identity() * ridge;
    let v = shrunk.cholesky()?.solve(&(rhs * dof + Vector3::repeat(isotropic) * ridge));
    // A misfit may push a variance below zero: none is.
    let v = v.map(|x| if x.is_finite() { x.max(0.0) } else { isotropic });
    Some((v, m * 0.5))
}

/// `Σ cᵢ` and `Σ βᵢ` at an ellipsoid for the noise variances of the axes (see the
/// module's notes), with `matrix_part` the model's `∂r/∂(matrix entries)`.
pub(crate) struct ExpectedScores<const N: usize> {
    a: Matrix3<f64>,
    noise: Vector3<f64>,
    trace_a_sigma_a: f64,
    matrix_part: fn(&Vector3<f64>, &Vector3<f64>, &mut [f64; N]),
}

impl<const N: usize> ExpectedScores<N> {
    pub(crate) fn new(
        e: &Ellipsoid,
        noise: &Vector3<f64>,
        matrix_part: fn(&Vector3<f64>, &Vector3<f64>, &mut [f64; N]),
    ) -> Self {
        let a = e.shape;
        let trace_a_sigma_a = (a * Matrix3::from_diagonal(noise) * a).trace();
        ExpectedScores { a, noise: *noise, trace_a_sigma_a, matrix_part }
    }
}

impl<const N: usize> super::refine::Extra for ExpectedScores<N> {
    type Sum = (SVector<f64, N>, f64);
    fn zero(&self) -> Self::Sum {
        (SVector::zeros(), 0.0)
    }
    #[inline(always)]
    fn add(&self, (c, beta_sum): &mut Self::Sum, d: &Vector3<f64>, y: &Vector3<f64>, norm: f64) {
        let a = self.a;
        let (mut first, mut second) = ([0.0f64; N], [0.0f64; N]);
        let yhat = y / norm;
        let g = a * yhat;
        let sg = g.component_mul(&self.noise);
        let gsg = g.dot(&sg);
        let beta = 0.5 * (self.trace_a_sigma_a - gsg);
        let w = a * sg - yhat * gsg;
        let u = yhat * beta + w;
        let db = -(a * u);
        (self.matrix_part)(&u, d, &mut first);
        (self.matrix_part)(&yhat, &sg, &mut second);
        c[0] += db.x;
        c[1] += db.y;
        c[2] += db.z;
        for (k, (f, s)) in first.iter().zip(&second).enumerate().skip(3) {
            c[k] += f + s;
        }
        *beta_sum += beta;
    }
    fn merge(&self, a: Self::Sum, b: Self::Sum) -> Self::Sum {
        (a.0 + b.0, a.1 + b.1)
    }
}
