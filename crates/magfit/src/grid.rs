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
    /// Optional ([`EqualAreaGrid::with_lookup`]): the cell of each texel of a
    /// `LOOKUP_Z × LOOKUP_D` table over `z` and the diamond angle, or [`MIXED`] where a
    /// boundary crosses the texel.
    lookup: Vec<u16>,
}

/// Texels of the lookup table along `z` (over `[−1, 1]`) and along the diamond angle
/// (over `[0, 4)`).
const LOOKUP_Z: usize = 256;
const LOOKUP_D: usize = 512;
/// A texel that a zone or bin boundary crosses: its directions take the exact path.
const MIXED: u16 = u16::MAX;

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
        EqualAreaGrid { z_bounds, cells, first, azimuth, zones, lookup: Vec::new() }
    }

    /// [`EqualAreaGrid::new`] with a table that finds most directions' cells in one read
    /// (cells are rectangles in `z` and the diamond angle, so a texel no boundary crosses
    /// belongs to one cell; the rest take the exact path). Worth its 256 KiB and its
    /// construction for a grid that bins millions of directions; the cells are the same.
    pub fn with_lookup(n: usize) -> Self {
        let mut grid = Self::new(n);
        if grid.len() >= usize::from(MIXED) {
            return grid;
        }
        // A boundary within a small margin of a texel counts as crossing it, so that the
        // rounding of a texel index can never put a direction in the wrong cell. Each
        // boundary marks the texels it crosses: one pass over the bounds, one over the
        // texels.
        let crossed = |bounds: &[f64], lo: f64, hi: f64, texels: usize| {
            let mut mixed = alloc::vec![false; texels];
            let width = (hi - lo) / texels as f64;
            let margin = 1e-9 * (hi - lo);
            for &b in bounds {
                let first = libm::floor((b - margin - lo) / width).max(0.0) as usize;
                let last = (libm::floor((b + margin - lo) / width).max(0.0) as usize).min(texels - 1);
                for m in &mut mixed[first.min(texels - 1)..=last] {
                    *m = true;
                }
            }
            mixed
        };
        let mixed_z = crossed(&grid.z_bounds[1..grid.z_bounds.len() - 1], -1.0, 1.0, LOOKUP_Z);
        let mut lookup = alloc::vec![MIXED; LOOKUP_Z * LOOKUP_D];
        for iz in (0..LOOKUP_Z).filter(|&iz| !mixed_z[iz]) {
            let zone = grid.zone_of(-1.0 + 2.0 * (iz as f64 + 0.5) / LOOKUP_Z as f64);
            let bins = &grid.azimuth[zone];
            let mixed_d = crossed(bins.bounds(), 0.0, 4.0, LOOKUP_D);
            for id in (0..LOOKUP_D).filter(|&id| !mixed_d[id]) {
                let cell = grid.first[zone] + bins.bin_of_diamond(4.0 * (id as f64 + 0.5) / LOOKUP_D as f64);
                lookup[iz * LOOKUP_D + id] = cell as u16;
            }
        }
        grid.lookup = lookup;
        grid
    }

    /// The zone (0 at the north pole) holding height `z`.
    fn zone_of(&self, z: f64) -> usize {
        // Zones run from the north pole down: the boundaries above z, counted as all but
        // those at or below it.
        (self.zones.len() - self.zones.count_at_most(z)).min(self.cells.len() - 1)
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
        let d = crate::math::diamond_angle(-u.x, -u.y);
        if !self.lookup.is_empty() && z.is_finite() {
            let iz = (((z + 1.0) * (LOOKUP_Z as f64 / 2.0)) as usize).min(LOOKUP_Z - 1);
            let id = ((d * (LOOKUP_D as f64 / 4.0)) as usize).min(LOOKUP_D - 1);
            let cell = self.lookup[iz * LOOKUP_D + id];
            if cell != MIXED {
                return usize::from(cell);
            }
        }
        let zone = self.zone_of(z);
        self.first[zone] + self.azimuth[zone].bin_of_diamond(d)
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

    #[test]
    fn the_lookup_table_finds_the_same_cells() {
        for n in [2, 10, 100, 648, 2000] {
            let (plain, quick) = (EqualAreaGrid::new(n), EqualAreaGrid::with_lookup(n));
            // The table decides most directions itself (the coverage grid's: 100 cells).
            let decided =
                quick.lookup.iter().filter(|&&c| c != MIXED).count() as f64 / quick.lookup.len() as f64;
            assert!(n > 100 || decided > 0.85, "n {n}: {decided}");
            let mut directions = crate::sphere_grid(300_000);
            // Directions on and beside every zone boundary, where a texel's rounding would show.
            for zone in 1..plain.z_bounds.len() - 1 {
                let z = plain.z_bounds[zone];
                for k in 0..2000 {
                    let phi = k as f64 / 2000.0 * 2.0 * PI;
                    for z in [z, z + 1e-12, z - 1e-12, libm::nextafter(z, 2.0), libm::nextafter(z, -2.0)] {
                        let r = crate::math::sqrt((1.0 - z * z).max(0.0));
                        directions.push(Vector3::new(r * libm::cos(phi), r * libm::sin(phi), z));
                    }
                }
            }
            for c in 0..n {
                directions.push(plain.centre(c));
            }
            directions.extend([Vector3::z(), -Vector3::z(), Vector3::x(), -Vector3::y()]);
            for u in &directions {
                assert_eq!(plain.cell(u), quick.cell(u), "n {n} at {u:?}");
            }
        }
    }
}
