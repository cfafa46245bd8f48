//! The error predicted from the fit itself: Fisher information → parameter covariance →
//! expected full-sphere vector error ε.
//!
//! At the solution, the geometric residual `r = |Ã x − …| − 1` has Jacobian `J` in the
//! nine parameters (offset and symmetric matrix, in units of the field). A parameter error
//! `δθ` changes the calibrated vector of the direction `u` by `δc(u) = δÃ·Ã⁻¹u − Ã·δb`; ε
//! counts what of `δc` no rotation or scale absorbs. So, with `D` stacking `∂δc/∂θ` over
//! directions `u` and `P` projecting out `u` (scale) and `eₖ × u` (rotation),
//! `E[ε²] = tr(Dᵀ P D Σ) / M` for a parameter covariance `Σ`. Every term is a quadratic in
//! `u`, so the six-point rule averages it over the sphere exactly.
//!
//! Three covariances, because real residuals are not independent noise:
//!
//! * **independent** — `Σ = σ̂² (JᵀJ)⁻¹`, `σ̂² = Σr²/(N − 9)`: right for white noise;
//! * **clustered** — the cluster-robust ("sandwich") covariance
//!   `Σ = (JᵀJ)⁻¹ (Σ_g s_g s_gᵀ) (JᵀJ)⁻¹ · G/(G − 1) · (N − 1)/(N − 9)` over runs `g` of
//!   24 consecutive samples with scores `s_g = Σ_g Jᵢᵀ(rᵢ − r̄)`: a residual correlated
//!   over tens of samples (lag-1 autocorrelation 0.6–0.94 on the bundled recordings)
//!   carries less information than its count says, and the sandwich sees it without a
//!   model of the correlation;
//! * **slow residual** — what varies too slowly for either: a residual that follows the
//!   direction (a distortion the ellipsoid cannot represent) or drifts over the whole
//!   window averages down over the directions visited, not over the samples. Its share of
//!   the residual variance, `σ²_slow = max(0, var r − ½·mean (Δr)² − 2·var r/√N)`
//!   (successive differences leave out what changes slowly; the last term is two standard
//!   deviations of that difference on white noise, so that noise alone adds nothing), is taken as independent from one
//!   occupied coverage cell to the next: `ε²_slow = σ²_slow · (N / cells) · tr(DᵀPD (JᵀJ)⁻¹)/M`.
//!
//! The prediction is `√(max(independent, clustered)² + slow²)`: on white noise it is the
//! independent one (the other two are then no larger), so nothing is lost there.
//!
//! Why it works where the residual cannot: on a cap of the sphere the residual stays at
//! the noise floor while `JᵀJ` loses rank in the directions the cap does not constrain,
//! and `Σ` grows accordingly.
//!
//! What it assumes: a linear model near the solution. On partial coverage the cost's
//! valley curves and the linearisation underestimates large errors (by 2–9× on caps and
//! short walks once it predicts more than 1 %; `magfit evaluate` prints the table), which
//! costs little in ranking. What no window can show is a calibration that changed
//! elsewhere in the recording: a window judged on its own is compared with the samples it
//! holds, so drift across a recording is the recording-level check's to find
//! ([`crate::faults`]).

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
    predict(samples, calibration).map(|p| p.error)
}

/// [`predicted_error`] with its parts, from a pass of its own over `samples` (in time
/// order) at `calibration`.
pub fn predict(samples: &[Vector3<f64>], calibration: &Calibration) -> Option<Prediction> {
    if samples.len() <= 9 {
        return None;
    }
    // Work about the offset in units of the radius: Ã has determinant 1.
    let shape = calibration.matrix / calibration.field;
    let radius = 1.0 / cbrt(shape.determinant());
    let a = shape * radius;
    let points = Frame::new(samples, calibration.offset, radius);
    let pass = ellipsoid_normal_equations(&points, &Ellipsoid { centre: Vector3::zeros(), shape: a });
    let grid = super::coverage::coverage_grid();
    let mut occupied = alloc::vec![false; grid.len()];
    for c in samples.iter().map(|h| calibration.apply(h)) {
        if c.norm() > 0.0 {
            occupied[grid.cell(&c.normalize())] = true;
        }
    }
    let cells = occupied.iter().filter(|&&o| o).count();
    Information::from_refinement(&pass, &a, 1.0, samples.len())?.predict(cells)
}

/// The predicted ε and its parts (fractions of the field; see the module's notes).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Prediction {
    /// What is predicted: `√(max(independent, clustered)² + slow_residual²)`.
    pub error: f64,
    /// From `σ̂² (JᵀJ)⁻¹`: independent residuals.
    pub independent: f64,
    /// From the cluster-robust covariance over runs of consecutive samples.
    pub clustered: f64,
    /// From the slowly varying part of the residual, averaged over the cells visited.
    pub slow_residual: f64,
}

/// What the prediction needs of a fit, in this module's units (offset in units of the
/// radius, `Ã` of determinant 1), at the fitted calibration: `JᵀJ`, the residual sum of
/// squares, the residual's variance, the cluster scores' outer products about that mean and
/// the sum of squared successive differences.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Information {
    jtj: M9,
    rss: f64,
    variance: f64,
    meat: M9,
    clusters: usize,
    differences: f64,
    samples: usize,
    shape: Matrix3<f64>,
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
        let s = &pass.scores;
        let meat = scale(&(s.ss - s.st * mean + s.tt * (mean * mean))) / (kappa * kappa);
        Some(Information {
            jtj: scale(&pass.jtj),
            rss,
            variance: (pass.cost - n * mean * mean).max(0.0) / (kappa * kappa) / n,
            meat,
            clusters: samples.div_ceil(crate::fit::refine::CLUSTER),
            differences: pass.differences / (kappa * kappa),
            samples,
            shape: shape / g,
        })
    }

    /// The predicted ε, or `None` when the data do not determine the nine parameters;
    /// `cells` is the number of coverage cells ([`super::coverage::COVERAGE_CELLS`]) the
    /// samples occupy.
    pub fn predict(&self, cells: usize) -> Option<Prediction> {
        if self.samples <= 9 {
            return None;
        }
        let n = self.samples as f64;
        let inverse = self.jtj.try_inverse()?;
        let sensitivity = projected_sensitivity(&self.shape) / GRID as f64;
        let spread = |covariance: &M9| {
            let e = sqrt(sensitivity.component_mul(covariance).sum().max(0.0));
            e.is_finite().then_some(e)
        };
        let independent = spread(&(inverse * (self.rss / (n - 9.0))))?;
        let g = self.clusters as f64;
        let clustered = if self.clusters >= 2 {
            spread(&(inverse * self.meat * inverse * (g / (g - 1.0) * (n - 1.0) / (n - 9.0))))?
        } else {
            0.0
        };
        let variance = self.variance;
        let white = self.differences / (2.0 * (n - 1.0).max(1.0));
        // var − white estimates the lag-1 autocovariance; on white noise it scatters about
        // zero with a standard deviation of var/√N, so only what exceeds two of those counts.
        let slow_variance = (variance - white - 2.0 * variance / sqrt(n)).max(0.0);
        let slow_residual = spread(&(inverse * (slow_variance * n / cells.max(1) as f64)))?;
        let noise = independent.max(clustered);
        let error = sqrt(noise * noise + slow_residual * slow_residual);
        error.is_finite().then_some(Prediction { error, independent, clustered, slow_residual })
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
                let own_pass = predict(&out.samples, &f.calibration).unwrap();
                let cells = {
                    let grid = crate::judge::coverage::coverage_grid();
                    let mut seen = alloc::vec![false; grid.len()];
                    out.samples
                        .iter()
                        .for_each(|h| seen[grid.cell(&f.calibration.apply(h).normalize())] = true);
                    seen.iter().filter(|&&s| s).count()
                };
                let reused = information.predict(cells).unwrap();
                // Equal but for the last, unevaluated step of at most 1e-7 of the field (the cluster
                // scores, sums of few terms, move by up to 1e-6 of themselves with it).
                for (a, b) in [
                    (reused.error, own_pass.error),
                    (reused.independent, own_pass.independent),
                    (reused.clustered, own_pass.clustered),
                ] {
                    assert!((a / b - 1.0).abs() < 1e-5, "seed {seed}: {reused:?} vs {own_pass:?}");
                }
                assert!((reused.slow_residual - own_pass.slow_residual).abs() < 1e-4 * own_pass.error);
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
