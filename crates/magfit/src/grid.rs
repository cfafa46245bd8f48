//! An equal-area partition of the unit sphere (Leopardi 2006, the zonal construction):
//! two polar caps and collars between them, each collar cut into equal cells in
//! longitude, the collar boundaries placed so that every cell has area `4π/n`.

use crate::math::{AzimuthBins, Bounds};
use alloc::vec::Vec;
use core::f64::consts::PI;
use nalgebra::Vector3;

/// An equal-area partition of the unit sphere.
#[derive(Debug, Clone, PartialEq)]
///
/// ```
/// use magfit::grid::EqualAreaGrid;
///
/// let grid = EqualAreaGrid::new(100);
/// assert_eq!(grid.len(), 100);
/// // Every cell's centre lies in that cell.
/// assert!((0..100).all(|c| grid.cell(&grid.centre(c)) == c));
/// ```
pub struct EqualAreaGrid {
    /// Boundaries in z, from +1 down to −1 (one more than the number of zones).
    z_bounds: Vec<f64>,
    /// Cells per zone (the first and last zones are the polar caps, one cell each).
    cells: Vec<usize>,
    /// Index of each zone's first cell.
    first: Vec<usize>,
    /// Each zone's azimuth bins.
    azimuth: Vec<AzimuthBins>,
    /// The zone boundaries below the north pole, increasing (−1 first), for lookups.
    zones: Bounds,
}

impl EqualAreaGrid {
    /// A partition into `n ≥ 2` cells of equal area.
    pub fn new(n: usize) -> Self {
        let n = n.max(2);
        let area = 4.0 * PI / n as f64;
        // Polar cap of one cell: 2π(1 − cos θc) = area.
        let theta_cap = libm::acos(1.0 - 2.0 / n as f64);
        let mut cells = alloc::vec![1usize];
        if n > 2 {
            let collars = libm::round((PI - 2.0 * theta_cap) / crate::math::sqrt(area)).max(1.0) as usize;
            let width = (PI - 2.0 * theta_cap) / collars as f64;
            let mut carry = 0.0;
            for i in 0..collars {
                let (t0, t1) = (theta_cap + i as f64 * width, theta_cap + (i + 1) as f64 * width);
                let ideal = 2.0 * PI * (libm::cos(t0) - libm::cos(t1)) / area + carry;
                let m = libm::round(ideal).max(1.0);
                carry = ideal - m;
                cells.push(m as usize);
            }
            // Rounding may leave the total off by one: the last collar absorbs it.
            let total: usize = cells.iter().sum::<usize>() + 1;
            let last = cells.len() - 1;
            cells[last] = (cells[last] + n).saturating_sub(total).max(1);
        }
        cells.push(1);
        let total: usize = cells.iter().sum();
        let mut z_bounds = alloc::vec![1.0];
        let mut first = Vec::with_capacity(cells.len());
        let mut cumulative = 0;
        for &m in &cells {
            first.push(cumulative);
            cumulative += m;
            // Area from the north pole to z is 2π(1 − z) = cumulative · 4π/total.
            z_bounds.push(1.0 - 2.0 * cumulative as f64 / total as f64);
        }
        let azimuth = cells.iter().map(|&m| AzimuthBins::new(m)).collect();
        let zones = Bounds::new(z_bounds[1..].iter().rev().copied().collect(), -1.0, 1.0);
        EqualAreaGrid { z_bounds, cells, first, azimuth, zones }
    }

    /// Number of cells.
    pub fn len(&self) -> usize {
        self.cells.iter().sum()
    }

    /// Whether the grid has no cells (never: at least two).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The cell holding unit direction `u`.
    pub fn cell(&self, u: &Vector3<f64>) -> usize {
        let z = u.z.clamp(-1.0, 1.0);
        // Zones run from the north pole down: the boundaries above z, counted as all but
        // those at or below it.
        let zone = (self.zones.len() - self.zones.count_at_most(z)).min(self.cells.len() - 1);
        self.first[zone] + self.azimuth[zone].bin(u.x, u.y)
    }

    /// The centre of a cell, a unit vector.
    pub fn centre(&self, cell: usize) -> Vector3<f64> {
        let zone = self.first.iter().rposition(|&f| f <= cell).unwrap_or(0);
        let (m, j) = (self.cells[zone], cell - self.first[zone]);
        if zone == 0 || zone == self.cells.len() - 1 {
            return Vector3::new(0.0, 0.0, if zone == 0 { 1.0 } else { -1.0 });
        }
        let z = 0.5 * (self.z_bounds[zone] + self.z_bounds[zone + 1]);
        let phi = (j as f64 + 0.5) / m as f64 * 2.0 * PI - PI;
        let r = crate::math::sqrt(1.0 - z * z);
        Vector3::new(r * libm::cos(phi), r * libm::sin(phi), z)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cells_have_equal_area_and_every_direction_has_one() {
        for n in [2, 10, 100, 200, 648] {
            let g = EqualAreaGrid::new(n);
            assert_eq!(g.len(), n);
            // Area by Monte Carlo over an even grid of directions.
            let grid = crate::sphere_grid(200_000);
            let mut count = alloc::vec![0usize; n];
            for u in &grid {
                count[g.cell(u)] += 1;
            }
            let expect = 200_000.0 / n as f64;
            for (c, k) in count.iter().enumerate() {
                assert!((*k as f64 / expect - 1.0).abs() < 0.05, "n {n} cell {c}: {k} vs {expect}");
            }
            // A cell's centre lies in the cell.
            for c in 0..n {
                assert_eq!(g.cell(&g.centre(c)), c, "n {n}");
            }
        }
    }
}
