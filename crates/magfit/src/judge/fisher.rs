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
//! * **consecutive** — the cluster-robust ("sandwich") covariance
//!   `Σ = (JᵀJ)⁻¹ (Σ_g s_g s_gᵀ) (JᵀJ)⁻¹ · G/(G − 1) · (N − 1)/(N − 9)` over runs `g` of
//!   24 consecutive samples, with scores `s_g = Σ_g Jᵢᵀ(rᵢ − r̄)`: a residual correlated
//!   over tens of samples (lag-1 autocorrelation 0.6–0.94 on the bundled recordings)
//!   carries less information than its count says, and the sandwich sees that without a
//!   model of the correlation;
//! * **directional** — the same sandwich with the coverage cells as clusters: a residual
//!   that follows the direction (a distortion the ellipsoid cannot represent, a drift
//!   along a path that never returns) is one draw per cell, however many samples the cell
//!   holds. A recording that passes a cell many times at different moments averages its
//!   drift there, and the cell's score shows it.
//!
//! The prediction is the largest of the three: on white noise they estimate the same
//! covariance, so little is lost there; each of the other two catches what the first
//! misses. `magfit evaluate --real` measures it on the bundled recordings.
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
    let directions: alloc::vec::Vec<Vector3<f64>> = samples.iter().map(|h| calibration.apply(h)).collect();
    let cells = super::coverage::cell_of_each(&directions);
    let directional = Directional::new(samples, calibration, &cells);
    Information::from_refinement(&pass, &a, 1.0, samples.len())?.predict(directional.as_ref())
}

/// The directional sandwich's scores: per coverage cell, `Σ Jᵢᵀ(rᵢ − r̄)` in this module's
/// units, and their outer products.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Directional {
    meat: M9,
    groups: usize,
}

impl Directional {
    /// From a pass over `samples` at `calibration`, each sample in the cell
    /// `cells[i]` ([`super::coverage::cell_of_each`] of its calibrated direction). `None`
    /// when fewer than two cells hold samples.
    pub fn new(samples: &[Vector3<f64>], calibration: &Calibration, cells: &[u16]) -> Option<Self> {
        Self::of_groups(samples, calibration, cells, super::coverage::COVERAGE_CELLS)
    }

    /// [`Directional::new`] with each sample's cell found in the same pass, by `cell`:
    /// also which cells hold a sample (every sample counted, scored or not), so that the
    /// coverage needs no pass and no list of cells of its own.
    pub fn with_cells(
        samples: &[Vector3<f64>],
        calibration: &Calibration,
        cell: impl Fn(&Vector3<f64>) -> u16 + Sync + Send,
    ) -> (Option<Self>, alloc::vec::Vec<bool>) {
        let s = GroupScores::of(samples, calibration, super::coverage::COVERAGE_CELLS, |_, h| {
            usize::from(cell(h))
        });
        match s {
            Some(mut s) => {
                let occupied = core::mem::take(&mut s.occupied);
                (s.directional(), occupied)
            }
            None => (None, alloc::vec![false; super::coverage::COVERAGE_CELLS]),
        }
    }

    /// The same scores for any grouping: sample `i` in group `group[i]` of `groups`
    /// (a sample of a group out of range counts in none).
    fn of_groups<G: Copy + Into<usize> + Sync>(
        samples: &[Vector3<f64>],
        calibration: &Calibration,
        group: &[G],
        groups: usize,
    ) -> Option<Self> {
        GroupScores::of(samples, calibration, groups, |i, _| group.get(i).map_or(usize::MAX, |&g| g.into()))?
            .directional()
    }
}

impl GroupScores {
    /// The scores of `samples` at `calibration`, sample `i` (`h`) in group `group(i, h)`:
    /// many samples in chunks on every core. `None` for no samples.
    fn of(
        samples: &[Vector3<f64>],
        calibration: &Calibration,
        groups: usize,
        group: impl Fn(usize, &Vector3<f64>) -> usize + Sync + Send,
    ) -> Option<Self> {
        if samples.is_empty() {
            return None;
        }
        let shape = calibration.matrix / calibration.field;
        let radius = 1.0 / cbrt(shape.determinant());
        let a = shape * radius;
        let part = |first: usize, samples: &[Vector3<f64>]| {
            let mut p = GroupScores {
                scores: alloc::vec![SMatrix::<f64, 9, 1>::zeros(); groups],
                sums: alloc::vec![SMatrix::<f64, 9, 1>::zeros(); groups],
                seen: alloc::vec![false; groups],
                occupied: alloc::vec![false; groups],
                total: 0.0,
                counted: 0,
            };
            for (k, h) in samples.iter().enumerate() {
                let g = group(first + k, h);
                let Some(slot) = p.scores.get_mut(g) else { continue };
                p.occupied[g] = true;
                let Some((row, r)) = row(&a, &((h - calibration.offset) / radius)) else { continue };
                *slot += row * r;
                p.sums[g] += row;
                p.seen[g] = true;
                p.total += r;
                p.counted += 1;
            }
            p
        };
        crate::par::fold_chunks(samples, part, GroupScores::add)
    }

    /// The directional part's meat, about the mean residual. `None` when fewer than two
    /// groups hold scored samples.
    fn directional(&self) -> Option<Directional> {
        let GroupScores { scores, sums, seen, total, counted, .. } = self;
        let (total, counted) = (*total, *counted);
        let groups = seen.iter().filter(|&&s| s).count();
        if groups < 2 || counted == 0 {
            return None;
        }
        // About the mean residual: s − r̄·t per group.
        let mean = total / counted as f64;
        let meat = scores.iter().zip(sums).fold(M9::zeros(), |m, (s, t)| {
            let c = s - t * mean;
            m + c * c.transpose()
        });
        Some(Directional { meat, groups })
    }
}

/// Per group of samples, the sums of their scores `Jᵢᵀrᵢ` and rows `Jᵢᵀ`.
struct GroupScores {
    scores: alloc::vec::Vec<SMatrix<f64, 9, 1>>,
    sums: alloc::vec::Vec<SMatrix<f64, 9, 1>>,
    seen: alloc::vec::Vec<bool>,
    /// Groups holding a sample, scored or not.
    occupied: alloc::vec::Vec<bool>,
    total: f64,
    counted: usize,
}

impl GroupScores {
    fn add(mut self, other: GroupScores) -> GroupScores {
        for (a, b) in self.scores.iter_mut().zip(&other.scores) {
            *a += b;
        }
        for (a, b) in self.sums.iter_mut().zip(&other.sums) {
            *a += b;
        }
        for (a, b) in self.seen.iter_mut().zip(&other.seen) {
            *a |= b;
        }
        for (a, b) in self.occupied.iter_mut().zip(&other.occupied) {
            *a |= b;
        }
        self.total += other.total;
        self.counted += other.counted;
        self
    }
}

/// The cluster-robust prediction for any grouping of the samples (`group[i]` is sample
/// `i`'s), from a pass of its own at `calibration`: for trying other clusterings than the
/// two [`predict`] uses. `None` when under two groups hold samples.
pub fn predict_grouped(samples: &[Vector3<f64>], calibration: &Calibration, group: &[usize]) -> Option<f64> {
    if samples.len() <= 9 || group.len() != samples.len() {
        return None;
    }
    let shape = calibration.matrix / calibration.field;
    let radius = 1.0 / cbrt(shape.determinant());
    let a = shape * radius;
    let points = Frame::new(samples, calibration.offset, radius);
    let pass = ellipsoid_normal_equations(&points, &Ellipsoid { centre: Vector3::zeros(), shape: a });
    let groups = group.iter().copied().max()? + 1;
    let scores = Directional::of_groups(samples, calibration, group, groups)?;
    Information::from_refinement(&pass, &a, 1.0, samples.len())?.predict(Some(&scores)).map(|p| p.directional)
}

/// The Jacobian row and residual of one sample `x` (offset removed, in units of the
/// radius) for the shape `a`, in the refinement's parameter order; `None` at the centre.
fn row(a: &Matrix3<f64>, x: &Vector3<f64>) -> Option<(SMatrix<f64, 9, 1>, f64)> {
    let y = a * x;
    let norm = y.norm();
    if norm <= 0.0 {
        return None;
    }
    let yh = y / norm;
    let db = -(a * yh);
    let mut row = SMatrix::<f64, 9, 1>::zeros();
    row[0] = db.x;
    row[1] = db.y;
    row[2] = db.z;
    for i in 0..3 {
        row[3 + i] = yh[i] * x[i];
    }
    row[6] = yh[1] * x[2] + yh[2] * x[1];
    row[7] = yh[0] * x[2] + yh[2] * x[0];
    row[8] = yh[0] * x[1] + yh[1] * x[0];
    Some((row, norm - 1.0))
}

/// The predicted ε and its parts (fractions of the field; see the module's notes).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Prediction {
    /// What is predicted: the largest of the three.
    pub error: f64,
    /// From `σ̂² (JᵀJ)⁻¹`: independent residuals.
    pub independent: f64,
    /// From the cluster-robust covariance over runs of consecutive samples.
    pub consecutive: f64,
    /// From the cluster-robust covariance over coverage cells (0 when under two cells).
    pub directional: f64,
}

/// What the prediction needs of a fit, in this module's units (offset in units of the
/// radius, `Ã` of determinant 1), at the fitted calibration: `JᵀJ`, the residual sum of
/// squares and the consecutive clusters' scores' outer products about the mean residual.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Information {
    jtj: M9,
    rss: f64,
    meat: M9,
    clusters: usize,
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
            meat,
            clusters: samples.div_ceil(crate::fit::refine::CLUSTER),
            samples,
            shape: shape / g,
        })
    }

    /// The predicted ε, or `None` when the data do not determine the nine parameters;
    /// `directional` holds the cell scores of the same samples at the same calibration.
    pub fn predict(&self, directional: Option<&Directional>) -> Option<Prediction> {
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
        let sandwich = |meat: &M9, groups: usize| {
            let g = groups as f64;
            if groups < 2 {
                return Some(0.0);
            }
            spread(&(inverse * meat * inverse * (g / (g - 1.0) * (n - 1.0) / (n - 9.0))))
        };
        let independent = spread(&(inverse * (self.rss / (n - 9.0))))?;
        let consecutive = sandwich(&self.meat, self.clusters)?;
        let directional = match directional {
            Some(d) => sandwich(&d.meat, d.groups)?,
            None => 0.0,
        };
        let error = independent.max(consecutive).max(directional);
        error.is_finite().then_some(Prediction { error, independent, consecutive, directional })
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
                let directions: alloc::vec::Vec<_> =
                    out.samples.iter().map(|h| f.calibration.apply(h)).collect();
                let cells = crate::judge::coverage::cell_of_each(&directions);
                let directional = Directional::new(&out.samples, &f.calibration, &cells);
                let reused = information.predict(directional.as_ref()).unwrap();
                // Equal but for the last, unevaluated step of at most 1e-7 of the field (the
                // cluster scores, sums of few terms, move by up to 1e-6 of themselves with it).
                for (a, b) in [
                    (reused.error, own_pass.error),
                    (reused.independent, own_pass.independent),
                    (reused.consecutive, own_pass.consecutive),
                    (reused.directional, own_pass.directional),
                ] {
                    assert!((a / b - 1.0).abs() < 1e-5, "seed {seed}: {reused:?} vs {own_pass:?}");
                }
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
