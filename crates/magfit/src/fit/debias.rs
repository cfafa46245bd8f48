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
//! With `xᵢ = x₀ᵢ + eᵢ`, `eᵢ ~ N(0, s² I)` in the fit's frame, `y = A(x − b)`, `ŷ = y/|y|`,
//! `P = I − ŷŷᵀ` and `g = Aŷ` (A symmetric), at the true `θ₀` (`|y₀| = 1`):
//!
//! ```text
//! r  ≈ ŷᵀAe + ½ eᵀA P A e,         βᵢ = E[rᵢ] = ½ s² (tr A² − |g|²)
//! ŷ  ≈ ŷ₀ + P A e,                 d = x − b = d₀ + e
//! E[∂r/∂b · r]    = −A (ŷ β + s² w),                       w = P A g = A g − ŷ |g|²
//! E[∂r/∂A_kl · r] = (ŷ β + s² w)_k d_l + s² ŷ_k g_l
//! ```
//!
//! to order `s²`, so `E[ψ(θ₀)] = Σ cᵢ ≠ 0`, and the estimate is off by
//! `θ̂ − θ₀ ≈ −(JᵀJ)⁻¹ Σ cᵢ`: the shape of `A` is pulled by `s² A²` (the noise is
//! larger, in the calibrated frame, along the axes `A` stretches). The correction adds
//! `(JᵀJ)⁻¹ Σ cᵢ`, evaluated at `θ̂` (what that changes is of order `s⁴`). The noise
//! variance is the residual's: `E[rᵢ²] = s² |gᵢ|²`, so `ŝ² = Σ rᵢ² / Σ |gᵢ|² · N/(N − p)`
//! (with `Σ |gᵢ|²` the trace of the offset block of `JᵀJ`: no pass of its own).
//!
//! That estimate holds for white noise, for noise correlated in time (only each sample's
//! own variance enters) and for quantisation (a step `q` adds `q²/12`, as it adds to the
//! residual). It counts as noise whatever else the residual holds — a distortion the
//! ellipsoid cannot represent, a field that wanders — and then over-corrects in
//! proportion; the judgement counts a share of the correction as its uncertainty
//! (`information.rs`). The successive-difference estimate `Σ |xᵢ₊₁ − xᵢ|² / 6(N − 1)`,
//! which a misfit does not inflate, fails the other way: motion between samples
//! inflates it, correlated noise deflates it by `1 − ρ`, so it is not used here.

use super::moments::{Ellipsoid, Frame};
use nalgebra::{SVector, Vector3};

/// `Σ cᵢ` and `Σ βᵢ` at `e` for noise variance `s2` (see the module's notes), with
/// `matrix_part` the model's `∂r/∂(matrix entries)`.
pub(crate) fn expected_scores<const N: usize>(
    points: &Frame<'_>,
    e: &Ellipsoid,
    s2: f64,
    matrix_part: fn(&Vector3<f64>, &Vector3<f64>, &mut [f64; N]),
) -> (SVector<f64, N>, f64) {
    let a = e.shape;
    let trace_a2 = (a * a).trace();
    points
        .fold_chunks(
            |part| {
                let mut c = SVector::<f64, N>::zeros();
                let mut beta_sum = 0.0;
                let (mut first, mut second) = ([0.0f64; N], [0.0f64; N]);
                for x in part.points() {
                    let d = x - e.centre;
                    let y = a * d;
                    let norm = y.norm();
                    if !(norm > 0.0) {
                        continue;
                    }
                    let yhat = y / norm;
                    let g = a * yhat;
                    let g2 = g.norm_squared();
                    let beta = 0.5 * s2 * (trace_a2 - g2);
                    let w = a * g - yhat * g2;
                    let u = yhat * beta + w * s2;
                    let db = -(a * u);
                    matrix_part(&u, &d, &mut first);
                    matrix_part(&yhat, &(g * s2), &mut second);
                    c[0] += db.x;
                    c[1] += db.y;
                    c[2] += db.z;
                    for (k, (f, s)) in first.iter().zip(&second).enumerate().skip(3) {
                        c[k] += f + s;
                    }
                    beta_sum += beta;
                }
                (c, beta_sum)
            },
            |p, q| (p.0 + q.0, p.1 + q.1),
        )
        .unwrap_or((SVector::zeros(), 0.0))
}
