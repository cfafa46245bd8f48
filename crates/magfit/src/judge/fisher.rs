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
//!   model of the correlation. The same over runs of 96 (`fit::information`),
//!   the larger of the two, once there are 20 such runs: a run of 24 sees only part of a
//!   correlation that lasts longer;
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

pub use crate::fit::information::{ClusterScores, Information, Prediction};
use crate::fit::moments::{Ellipsoid, Frame};
use crate::fit::refine::ellipsoid_normal_equations;
use crate::math::cbrt;
use crate::Calibration;
use nalgebra::{Matrix3, SMatrix, Vector3};

type M9 = SMatrix<f64, 9, 9>;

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
    let directional = ClusterScores::new(samples, calibration, &cells);
    Information::from_refinement(&pass, &a, 1.0, samples.len())?.predict(directional.as_ref())
}

impl ClusterScores {
    /// From a pass over `samples` at `calibration`, each sample in the cell
    /// `cells[i]` ([`super::coverage::cell_of_each`] of its calibrated direction). `None`
    /// when fewer than two cells hold samples.
    pub fn new(samples: &[Vector3<f64>], calibration: &Calibration, cells: &[u16]) -> Option<Self> {
        Self::of_groups(samples, calibration, cells, super::coverage::COVERAGE_CELLS)
    }

    /// [`ClusterScores::new`] with each sample's cell found in the same pass, by
    /// `cell(h, y)` of the sample `h` and its calibrated direction `y`
    /// (`calibration.apply(h)` over the field, to rounding): also which cells hold a sample
    /// (every sample counted, scored or not), so that the coverage needs no pass and no
    /// list of cells of its own.
    pub fn with_cells(
        samples: &[Vector3<f64>],
        calibration: &Calibration,
        cell: impl Fn(&Vector3<f64>, &Vector3<f64>) -> u16 + Sync + Send,
    ) -> (Option<Self>, alloc::vec::Vec<bool>) {
        let s = GroupScores::of(samples, calibration, super::coverage::COVERAGE_CELLS, |_, h, y| {
            usize::from(cell(h, y))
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
        GroupScores::of(samples, calibration, groups, |i, _, _| {
            group.get(i).map_or(usize::MAX, |&g| g.into())
        })?
        .directional()
    }
}

impl GroupScores {
    /// The scores of `samples` at `calibration`, sample `i` (`h`) in group `group(i, h, y)`,
    /// `y` its direction calibrated (`calibration.apply(h)` over the field, to rounding):
    /// many samples in chunks on every core. `None` for no samples.
    fn of(
        samples: &[Vector3<f64>],
        calibration: &Calibration,
        groups: usize,
        group: impl Fn(usize, &Vector3<f64>, &Vector3<f64>) -> usize + Sync + Send,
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
                let x = (h - calibration.offset) / radius;
                let y = a * x;
                let g = group(first + k, h, &y);
                let Some(slot) = p.scores.get_mut(g) else { continue };
                p.occupied[g] = true;
                let Some((row, r)) = row_at(&a, &x, &y) else { continue };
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
    fn directional(&self) -> Option<ClusterScores> {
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
        Some(ClusterScores { meat, groups })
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
    let scores = ClusterScores::of_groups(samples, calibration, group, groups)?;
    Information::from_refinement(&pass, &a, 1.0, samples.len())?.predict(Some(&scores)).map(|p| p.directional)
}

/// The Jacobian row and residual of one sample `x` (offset removed, in units of the
/// radius) for the shape `a`, in the refinement's parameter order; `None` at the centre.
/// `y = a·x` is given: the caller has it.
#[inline]
fn row_at(a: &Matrix3<f64>, x: &Vector3<f64>, y: &Vector3<f64>) -> Option<(SMatrix<f64, 9, 1>, f64)> {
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
