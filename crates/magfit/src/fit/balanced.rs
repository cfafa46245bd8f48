//! A fit in which every direction counts once: the geometric refinement (the paper's
//! eq. 5) with each sample weighted by one over the number of samples in its cell of an
//! equal-area grid of the sphere, the cells those of a calibration already made.
//!
//! Why: the plain fit gives every sample one vote, so a sensor that rests for a third of
//! a recording gives one direction — and whatever field it rested in — a third of the
//! weight. On BROAD's trials, whose rests on a table read a field 2–5 % weaker than the
//! capture volume's, that is most of the blind fit's error against the optical truth
//! (docs/truth.md). Weighted by cell, a rest is one direction among many.

use super::moments::{Ellipsoid, Frame};
use super::refine::{self, Budget};
use super::Model;
use crate::grid::EqualAreaGrid;
use crate::math::cbrt;
use crate::{Calibration, Error};
use alloc::vec::Vec;
use nalgebra::Vector3;

/// Cells of the grid the weights are counted in.
pub const BALANCE_CELLS: usize = 200;

/// Each sample's cell (of `start`'s calibrated direction, in a grid of `cells`) and each
/// cell's count.
fn cells_of(samples: &[Vector3<f64>], start: &Calibration, cells: usize) -> (Vec<usize>, Vec<usize>) {
    let grid = EqualAreaGrid::new(cells);
    let cell: Vec<usize> = samples
        .iter()
        .map(|h| {
            let c = start.apply(h);
            let n = c.norm();
            if n > 0.0 {
                grid.cell(&(c / n))
            } else {
                0
            }
        })
        .collect();
    let mut count = alloc::vec![0usize; grid.len()];
    for &c in &cell {
        count[c] += 1;
    }
    (cell, count)
}

/// Each sample's weight: `N / (occupied cells · samples in its cell)` (mean 1), the cells
/// those of `start`'s calibrated directions in a grid of `cells`.
pub fn cell_weights(samples: &[Vector3<f64>], start: &Calibration, cells: usize) -> Vec<f64> {
    let (cell, count) = cells_of(samples, start, cells);
    let occupied = count.iter().filter(|&&c| c > 0).count().max(1) as f64;
    let n = samples.len() as f64;
    cell.iter().map(|&c| n / (occupied * count[c] as f64)).collect()
}

/// The nine-parameter fit of `samples` with each direction counting once, refined from
/// `start` (a fit of the same samples).
///
/// ```
/// use magfit::fit::balanced::{fit_balanced, BALANCE_CELLS};
/// use magfit::{fit, FitOptions};
/// use nalgebra::Vector3;
///
/// // A sphere of readings, then a long rest at one orientation in a field 4 % weaker.
/// let mut samples: Vec<_> = magfit::sphere_grid(600).iter().map(|u| u * 50.0).collect();
/// samples.extend(std::iter::repeat(Vector3::new(0.0, 0.0, 48.0)).take(400));
/// let plain = fit(&samples, &FitOptions::default())?.calibration;
/// let balanced = fit_balanced(&samples, &plain, BALANCE_CELLS)?;
/// assert!(plain.offset.norm() > 0.4);
/// assert!(balanced.offset.norm() < 0.1 * plain.offset.norm());
/// # Ok::<(), magfit::Error>(())
/// ```
pub fn fit_balanced(
    samples: &[Vector3<f64>],
    start: &Calibration,
    cells: usize,
) -> Result<Calibration, Error> {
    if samples.len() < Model::Ellipsoid.min_samples() {
        return Err(Error::TooFewSamples { needed: Model::Ellipsoid.min_samples(), got: samples.len() });
    }
    let weights = cell_weights(samples, start, cells);
    // In the frame of the start: x = (h − offset)/field, where |matrix · x| ≈ 1.
    let frame = Frame::new(samples, start.offset, start.field);
    let from = Ellipsoid { centre: Vector3::zeros(), shape: start.matrix };
    let refined = refine::refine_weighted(
        Model::Ellipsoid,
        &frame,
        &from,
        Budget::FROM_CLOSED_FORM,
        |_| false,
        weights.as_slice(),
        false,
    );
    let e = refined.ellipsoid;
    let det = e.shape.determinant();
    if !(det > 0.0) {
        return Err(Error::NotEllipsoid);
    }
    let k = cbrt(det);
    Calibration::new(frame.raw_point(&e.centre), e.shape / k, start.field / k)
        .map_err(|_| Error::NotEllipsoid)
}

/// The samples thinned so that no cell of `start`'s calibrated directions (a grid of
/// `cells`) holds more than the median occupied cell does: a rest, or a direction the hand
/// lingered in, keeps as many samples as a direction passed once. Which are kept is spread
/// evenly over each cell's samples, in time order. Returns the flags of the samples kept.
pub fn thin_by_direction(samples: &[Vector3<f64>], start: &Calibration, cells: usize) -> Vec<bool> {
    let (cell, count) = cells_of(samples, start, cells);
    let mut occupied: Vec<usize> = count.iter().copied().filter(|&c| c > 0).collect();
    occupied.sort_unstable();
    let cap = occupied.get(occupied.len() / 2).copied().unwrap_or(0).max(1);
    // Keep sample k of a cell of n when ⌊k·cap/n⌋ steps up: cap of them, evenly spread.
    let mut seen = alloc::vec![0usize; count.len()];
    cell.iter()
        .map(|&c| {
            let (k, n) = (seen[c], count[c]);
            seen[c] += 1;
            n <= cap || (k * cap) / n != ((k + 1) * cap) / n
        })
        .collect()
}
