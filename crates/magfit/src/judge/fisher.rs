//! The error predicted from the fit itself: Fisher information → parameter covariance →
//! expected full-sphere vector error ε.
//!
//! At the solution, the geometric residual `r = |Ã x − …| − 1` has Jacobian `J` in the
//! nine parameters (offset and symmetric matrix, in units of the field). With σ̂² the
//! residual variance, the parameters' covariance is `Σ = σ̂² (JᵀJ)⁻¹`. A parameter error
//! `δθ` changes the calibrated vector of the direction `u` by
//! `δc(u) = δÃ·Ã⁻¹u − Ã·δb`; ε counts what of `δc` no rotation or scale absorbs. So,
//! with `D` stacking `∂δc/∂θ` over directions `u` and `P` projecting out `u` (scale) and
//! `eₖ × u` (rotation), `E[ε²] = tr(Dᵀ P D Σ) / M`. The prediction is `√E[ε²]`. Every
//! term is a quadratic in `u`, so the six-point rule averages it over the sphere exactly.
//!
//! Why it works where the residual cannot: on a cap of the sphere the residual stays at
//! the noise floor while `JᵀJ` loses rank in the directions the cap does not constrain,
//! and `Σ` grows accordingly.
//!
//! What it assumes: a linear model near the solution and residuals independent from
//! sample to sample. On partial coverage the cost's valley curves and the linearisation
//! underestimates large errors (by 2–9× on caps and short walks once it predicts more
//! than 1 %; `magfit evaluate` prints the table), which costs little in ranking. A real recording whose
//! residual is mostly systematic (a disturbance, a nonlinearity) varies slowly along the
//! path, carries less information than that, and the prediction is then optimistic.

use crate::fit::moments::{Ellipsoid, Frame};
use crate::fit::refine::{ellipsoid_normal_equations, NormalEquations};
use crate::math::{cbrt, sqrt};
use crate::Calibration;
use nalgebra::{Matrix3, SMatrix, Vector3};

type M9 = SMatrix<f64, 9, 9>;

/// Points of the quadrature rule for the mean over the sphere (exact here: see
/// [`crate::sphere_rule`]).
const GRID: usize = 6;

/// The predicted full-sphere vector error ε of `calibration` fitted to `samples`, or
/// `None` when the data do not determine the nine parameters at all.
///
/// ```
/// use magfit::judge::fisher::predicted_error;
/// use magfit::{fit, FitOptions};
/// use nalgebra::Vector3;
///
/// // A sphere of samples with a little deterministic noise, then only a cap of it.
/// let noisy: Vec<Vector3<f64>> = magfit::sphere_grid(800).iter().enumerate()
///     .map(|(i, u)| u * (50.0 + 0.5 * ((i * 7919 % 17) as f64 - 8.0) / 8.0))
///     .collect();
/// let cap: Vec<_> = noisy.iter().copied().filter(|h| h.z > 25.0).collect();
/// let full = predicted_error(&noisy, &fit(&noisy, &FitOptions::default())?.calibration).unwrap();
/// let partial = predicted_error(&cap, &fit(&cap, &FitOptions::default())?.calibration).unwrap();
/// assert!(full < 0.003 && partial > 5.0 * full, "{full} {partial}");
/// # Ok::<(), magfit::Error>(())
/// ```
pub fn predicted_error(samples: &[Vector3<f64>], calibration: &Calibration) -> Option<f64> {
    if samples.len() <= 9 {
        return None;
    }
    // Work about the offset in units of the radius: Ã has determinant 1.
    let shape = calibration.matrix / calibration.field;
    let radius = 1.0 / cbrt(shape.determinant());
    let a = shape * radius;
    let points = Frame::new(samples, calibration.offset, radius);
    let pass = ellipsoid_normal_equations(&points, &Ellipsoid { centre: Vector3::zeros(), shape: a });
    Information { jtj: pass.jtj, rss: pass.cost, samples: samples.len(), shape: a }.predicted_error()
}

/// What the prediction needs of a fit: `JᵀJ` and the residual sum of squares of the
/// nine parameters in this module's units (offset in units of the radius, `Ã` of
/// determinant 1), at the fitted calibration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Information {
    jtj: M9,
    rss: f64,
    samples: usize,
    shape: Matrix3<f64>,
}

impl Information {
    /// The information the refinement's last pass already holds, so that judging a fit
    /// costs no pass of its own. That pass worked in the fit's frame: samples
    /// `x = (h − m)/s`, residual `r = |A(x − c)| − 1`. With `g = ∛det A` and `κ` the mean
    /// `|A(x − c)|` that fixed the field (1 when the field was given), this module's
    /// residual is `r' = (r + 1)/κ − 1`, its parameters are `c' = (c − c₀)·g` and
    /// `Ã = A/g` up to the factor `κ`, so `J' = J·diag(1/g ×3, g/κ ×6)` and
    /// `Σr'² = (Σr² + 2(1 − κ)Σr + N(1 − κ)²)/κ²` exactly. The pass was made at the last
    /// iterate evaluated, at most a step of 1e-7 of the field from the result, which
    /// changes the prediction by about as much.
    pub(crate) fn from_refinement(
        pass: &NormalEquations<9>,
        shape: &Matrix3<f64>,
        kappa: f64,
        samples: usize,
    ) -> Option<Self> {
        let g = cbrt(shape.determinant());
        if !(g > 0.0 && kappa > 0.0) {
            return None;
        }
        let d = SMatrix::<f64, 9, 1>::from_fn(|i, _| if i < 3 { 1.0 / g } else { g / kappa });
        let jtj = M9::from_fn(|i, j| pass.jtj[(i, j)] * d[i] * d[j]);
        let n = samples as f64;
        let rss = (pass.cost + 2.0 * (1.0 - kappa) * pass.sum + n * (1.0 - kappa) * (1.0 - kappa))
            / (kappa * kappa);
        Some(Information { jtj, rss, samples, shape: shape / g })
    }

    /// The predicted ε, or `None` when the data do not determine the nine parameters.
    pub fn predicted_error(&self) -> Option<f64> {
        if self.samples <= 9 {
            return None;
        }
        let sigma2 = self.rss / (self.samples as f64 - 9.0);
        let covariance = self.jtj.try_inverse()? * sigma2;
        let expected =
            sqrt(projected_sensitivity(&self.shape).component_mul(&covariance).sum().max(0.0) / GRID as f64);
        expected.is_finite().then_some(expected)
    }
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fit::{fit, FitOptions};
    use crate::sim::{random_distortion, Coverage, Random, Simulation};
    use crate::vector_error;

    #[test]
    fn the_refinements_information_gives_the_same_prediction() {
        let mut checked = 0;
        for seed in 0..30 {
            let coverage = [Coverage::Full, Coverage::Walk, Coverage::Cap(120.0)][seed as usize % 3];
            let mut s = Simulation::new(coverage, 150 + 30 * seed as usize, seed);
            s.parts = random_distortion(&mut Random::new(seed + 300), 50.0);
            s.noise = 0.5;
            let out = s.run();
            for field in [None, Some(47.0)] {
                let f = fit(&out.samples, &FitOptions { field, ..FitOptions::default() }).unwrap();
                let Some(information) = f.information else { continue };
                let reused = information.predicted_error().unwrap();
                let own_pass = predicted_error(&out.samples, &f.calibration).unwrap();
                // Equal but for the last, unevaluated step of at most 1e-7 of the field.
                assert!((reused / own_pass - 1.0).abs() < 1e-6, "seed {seed}: {reused} vs {own_pass}");
                checked += 1;
            }
        }
        assert!(checked > 40, "{checked} fits carried their information");
    }

    #[test]
    fn predicts_the_error_of_full_and_partial_coverage() {
        // Over many full-coverage fits, the prediction matches the RMS actual error.
        let (mut predicted, mut actual) = (0.0, 0.0);
        for seed in 0..40 {
            let mut s = Simulation::new(Coverage::Full, 300, seed);
            s.parts = random_distortion(&mut Random::new(seed + 100), 50.0);
            s.noise = 0.5;
            let out = s.run();
            let f = fit(&out.samples, &FitOptions::default()).unwrap();
            predicted += predicted_error(&out.samples, &f.calibration).unwrap().powi(2);
            actual += vector_error(&f.calibration, &out.distortion).powi(2);
        }
        let ratio = sqrt(predicted / actual);
        assert!(ratio > 0.8 && ratio < 1.25, "predicted / actual = {ratio}");

        // On a 60° cap the residual stays at the noise floor; the prediction does not.
        let mut s = Simulation::new(Coverage::Cap(60.0), 300, 7);
        s.noise = 0.5;
        let out = s.run();
        let f = fit(&out.samples, &FitOptions::default()).unwrap();
        assert!(f.residual_rms < 0.015);
        let p = predicted_error(&out.samples, &f.calibration).unwrap();
        assert!(p > 0.02, "cap prediction {p}");
    }
}
