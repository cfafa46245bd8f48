//! The fit's information: what the geometric refinement's last pass knows of how well
//! the data determine the nine parameters, and the full-sphere vector error ε it implies.
//!
//! With `J` the Jacobian of the geometric residual in the nine parameters (offset and
//! symmetric matrix, in units of the field) and `D` stacking how a parameter error moves
//! the calibrated vector of each direction, less what a rotation or a scale absorbs,
//! `E[ε²] = tr(Dᵀ P D Σ) / M` for a parameter covariance `Σ`: `σ̂² (JᵀJ)⁻¹` for independent
//! residuals, and cluster-robust sandwiches for residuals correlated in time or in
//! direction. The judgement (`judge::fisher`) states the model and makes the directional scores.

use super::refine::NormalEquations;
use crate::math::{cbrt, sqrt};
use nalgebra::{Matrix3, SMatrix, Vector3};

type M9 = SMatrix<f64, 9, 9>;

/// Points of the quadrature rule for the mean over the sphere (exact here: see
/// [`crate::sphere_rule`]).
const GRID: usize = 6;

/// A cluster-robust sandwich's scores: per cluster of samples (a coverage cell, for the
/// directional part), the outer products of `Σ Jᵢᵀ(rᵢ − r̄)` in this module's units, summed,
/// and the number of clusters holding samples (the judgement makes them).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClusterScores {
    pub(crate) meat: M9,
    pub(crate) groups: usize,
}

/// The predicted ε and its parts (fractions of the field; see the module's notes).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Prediction {
    /// What is predicted: the [`COVERAGE`] quantile of ε under the largest of the three
    /// covariances ([`coverage_factor`] times its RMS), with the [`bias`](Self::bias)
    /// added in quadrature.
    pub error: f64,
    /// RMS ε from `σ̂² (JᵀJ)⁻¹`: independent residuals.
    pub independent: f64,
    /// From the cluster-robust covariance over runs of consecutive samples: the larger of
    /// runs of 24 and of 96 (the latter from [`MIN_LONG_CLUSTERS`] runs on).
    pub consecutive: f64,
    /// From the cluster-robust covariance over coverage cells (0 when under two cells).
    pub directional: f64,
    /// What of the noise bias may remain after its correction: [`BIAS_SHARE`] of the
    /// correction's size (0 for a fit not corrected).
    pub bias: f64,
}

/// The share of the noise-bias correction counted as what may remain of the bias: the
/// noise estimate it rests on is the residual's, which counts whatever else the residual
/// holds as noise, and the correction is exact only to first order in `σ²`.
pub const BIAS_SHARE: f64 = 0.1;

/// What the prediction needs of a fit, in this module's units (offset in units of the
/// radius, `Ã` of determinant 1), at the fitted calibration: `JᵀJ`, the residual sum of
/// squares and the consecutive clusters' scores' outer products about the mean residual.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Information {
    jtj: M9,
    rss: f64,
    meat: M9,
    clusters: usize,
    long_meat: M9,
    long_clusters: usize,
    samples: usize,
    shape: Matrix3<f64>,
    /// What may remain of the noise's bias, as ε (`debias.rs`; 0 for none).
    bias: f64,
}

impl Information {
    /// The information the refinement's last pass already holds, so that judging a fit
    /// costs no pass of its own. That pass worked in the fit's frame: samples
    /// `x = (h − m)/s`, residual `r = |A(x − c)| − 1`. With `g = ∛det A` and `κ` the mean
    /// `|A(x − c)|` that fixed the field (1 when the field was given), this module's
    /// residual is `r' = (r + 1)/κ − 1`, its parameters are `c' = (c − c₀)·g` and
    /// `Ã = A/g` up to the factor `κ`, so `J' = J·diag(1/g ×3, g/κ ×6)`,
    /// `Σr'² = (Σr² + 2(1 − κ)Σr + N(1 − κ)²)/κ²` and, about the mean, `r' − r̄' = (r − r̄)/κ`
    /// exactly. The pass was made at the last iterate evaluated, at most a step of 1e-7 of
    /// the field from the result, which changes the prediction by about as much.
    pub(crate) fn from_refinement(
        pass: &NormalEquations<9>,
        shape: &Matrix3<f64>,
        kappa: f64,
        samples: usize,
    ) -> Option<Self> {
        let g = cbrt(shape.determinant());
        if !(g > 0.0 && kappa > 0.0) || samples == 0 {
            return None;
        }
        let d = SMatrix::<f64, 9, 1>::from_fn(|i, _| if i < 3 { 1.0 / g } else { g / kappa });
        let scale = |m: &M9| M9::from_fn(|i, j| m[(i, j)] * d[i] * d[j]);
        let n = samples as f64;
        let rss = (pass.cost + 2.0 * (1.0 - kappa) * pass.sum + n * (1.0 - kappa) * (1.0 - kappa))
            / (kappa * kappa);
        let mean = pass.sum / n;
        // Scores of the centred residual, D·Σ_g Jᵢᵀ(rᵢ − r̄)/κ: Σ (s − r̄t)(s − r̄t)ᵀ in new units.
        let meat = |s: &super::refine::Scores<9>| {
            scale(&(s.ss - s.st * mean + s.tt * (mean * mean))) / (kappa * kappa)
        };
        Some(Information {
            jtj: scale(&pass.jtj),
            rss,
            meat: meat(&pass.scores),
            clusters: samples.div_ceil(super::refine::CLUSTER),
            long_meat: meat(&pass.long_scores),
            long_clusters: samples.div_ceil(super::refine::LONG_CLUSTER),
            samples,
            shape: shape / g,
            bias: 0.0,
        })
    }

    /// The same information for a fit whose noise bias was corrected by `correction`
    /// (its ε): the prediction counts [`BIAS_SHARE`] of it.
    pub(crate) fn with_correction(self, correction: f64) -> Self {
        Information { bias: BIAS_SHARE * correction, ..self }
    }

    /// The same information for a fit left uncorrected although its noise bias was
    /// estimated at `bias` (its ε): the prediction counts all of it.
    pub(crate) fn with_bias_left(self, bias: f64) -> Self {
        Information { bias, ..self }
    }

    /// The predicted ε, or `None` when the data do not determine the nine parameters;
    /// `directional` holds the cell scores of the same samples at the same calibration.
    pub fn predict(&self, directional: Option<&ClusterScores>) -> Option<Prediction> {
        if self.samples <= 9 {
            return None;
        }
        let n = self.samples as f64;
        let inverse = self.jtj.try_inverse()?;
        let sensitivity = projected_sensitivity(&self.shape) / GRID as f64;
        // The RMS ε of a covariance, and the effective degrees of freedom of ε² under it.
        let spread = |covariance: &M9| {
            let m = sensitivity * covariance;
            let mean = m.trace();
            let e = sqrt(mean.max(0.0));
            let dof = mean * mean / (m * m).trace();
            e.is_finite().then_some((e, if dof.is_finite() && dof > 0.0 { dof } else { 1.0 }))
        };
        let sandwich = |meat: &M9, groups: usize| {
            let g = groups as f64;
            if groups < 2 {
                return Some((0.0, 1.0));
            }
            spread(&(inverse * meat * inverse * (g / (g - 1.0) * (n - 1.0) / (n - 9.0))))
        };
        let independent = spread(&(inverse * (self.rss / (n - 9.0))))?;
        let short = sandwich(&self.meat, self.clusters)?;
        let consecutive = if self.long_clusters >= MIN_LONG_CLUSTERS {
            let long = sandwich(&self.long_meat, self.long_clusters)?;
            if long.0 > short.0 {
                long
            } else {
                short
            }
        } else {
            short
        };
        let directional = match directional {
            Some(d) => sandwich(&d.meat, d.groups)?,
            None => (0.0, 1.0),
        };
        let bias = self.bias;
        let largest = [independent, consecutive, directional].into_iter().fold((0.0, 1.0), |a, b| {
            if b.0 > a.0 {
                b
            } else {
                a
            }
        });
        let spread = largest.0 * coverage_factor(largest.1);
        let error = sqrt(spread * spread + bias * bias);
        let (independent, consecutive, directional) = (independent.0, consecutive.0, directional.0);
        error.is_finite().then_some(Prediction { error, independent, consecutive, directional, bias })
    }
}

/// Fewest runs of 96 samples (`refine::LONG_CLUSTER`) whose sandwich is counted: with
/// fewer, its meat is too noisy an estimate to take the larger of it and the short runs'.
pub const MIN_LONG_CLUSTERS: usize = 20;

/// The share of fits whose ε the prediction is to cover: the prediction is this quantile
/// of ε, not its RMS.
pub const COVERAGE: f64 = 0.8;

/// `q / RMS` of ε at the quantile [`COVERAGE`] when ε² is a sum of `χ²₁` terms with
/// `dof` effective degrees of freedom (Welch–Satterthwaite: `ν = (Σλ)² / Σλ²` of the
/// eigenvalues `λ` of `D P D Σ`), by the Wilson–Hilferty cube-root approximation
/// `χ²_ν(p) ≈ ν (1 − 2/9ν + z_p √(2/9ν))³` (within 2 % of the exact quantile at ν = 1,
/// closer above), `z_0.8 = 0.8416`. About 1.27 for one dominant direction, 1.19 for six,
/// tending to 1 as the error spreads over many.
pub fn coverage_factor(dof: f64) -> f64 {
    const Z: f64 = 0.841_621_233_572_914_3;
    let nu = dof.max(1.0);
    let c = 2.0 / (9.0 * nu);
    let w = 1.0 - c + Z * sqrt(c);
    sqrt((w * w * w).max(0.0))
}

/// `Dᵀ P D` over the grid: how parameter errors turn into ε² (summed over the grid).
fn projected_sensitivity(a: &Matrix3<f64>) -> M9 {
    let a_inv = a.try_inverse().unwrap_or_else(Matrix3::identity);
    let mut btb = SMatrix::<f64, 4, 4>::zeros();
    let mut btd = SMatrix::<f64, 4, 9>::zeros();
    let mut dtd = M9::zeros();
    for u in crate::sphere_rule() {
        let x = a_inv * u;
        // ∂δc/∂θ, θ = (b, a11, a22, a33, a23, a13, a12), in the order of the refinement.
        let mut d = SMatrix::<f64, 3, 9>::zeros();
        for k in 0..3 {
            d.set_column(k, &(-a.column(k)));
            let mut e = Vector3::zeros();
            e[k] = x[k];
            d.set_column(3 + k, &e);
        }
        for (col, (i, j)) in [(6, (1, 2)), (7, (0, 2)), (8, (0, 1))] {
            let mut e = Vector3::zeros();
            e[i] = x[j];
            e[j] = x[i];
            d.set_column(col, &e);
        }
        let mut b = SMatrix::<f64, 3, 4>::zeros();
        b.set_column(0, &u);
        for k in 0..3 {
            let mut axis = Vector3::zeros();
            axis[k] = 1.0;
            b.set_column(1 + k, &axis.cross(&u));
        }
        btb += b.transpose() * b;
        btd += b.transpose() * d;
        dtd += d.transpose() * d;
    }
    let btb_inv = btb.try_inverse().unwrap_or_else(SMatrix::zeros);
    dtd - btd.transpose() * btb_inv * btd
}
