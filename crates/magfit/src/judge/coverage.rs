//! Equal-area coverage of the calibrated directions, and where the gaps are.
//!
//! The sphere is cut into `n` cells of exactly equal area by the zonal construction of
//! Leopardi (2006): two polar caps and collars between them, each collar cut into equal
//! cells in longitude, the collar boundaries placed so that every cell has area `4π/n`.
//! Unlike the paper's 10° φ–θ bins, a cell near a pole is as large as one at the equator.

use alloc::string::String;
use alloc::vec::Vec;
use core::f64::consts::PI;
use nalgebra::Vector3;

/// An equal-area partition of the unit sphere.
#[derive(Debug, Clone, PartialEq)]
pub struct EqualAreaGrid {
    /// Boundaries in z, from +1 down to −1 (one more than the number of zones).
    z_bounds: Vec<f64>,
    /// Cells per zone (the first and last zones are the polar caps, one cell each).
    cells: Vec<usize>,
    /// Index of each zone's first cell.
    first: Vec<usize>,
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
            let collars = ((PI - 2.0 * theta_cap) / crate::math::sqrt(area)).round().max(1.0) as usize;
            let width = (PI - 2.0 * theta_cap) / collars as f64;
            let mut carry = 0.0;
            for i in 0..collars {
                let (t0, t1) = (theta_cap + i as f64 * width, theta_cap + (i + 1) as f64 * width);
                let ideal = 2.0 * PI * (libm::cos(t0) - libm::cos(t1)) / area + carry;
                let m = ideal.round().max(1.0);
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
        EqualAreaGrid { z_bounds, cells, first }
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
        let zone = self.z_bounds[1..].iter().position(|&b| z >= b).unwrap_or(self.cells.len() - 1);
        let m = self.cells[zone];
        let phi = libm::atan2(u.y, u.x) + PI; // 0 ..= 2π
        let j = ((phi / (2.0 * PI) * m as f64) as usize).min(m - 1);
        self.first[zone] + j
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

/// Cells of the equal-area grid used for coverage; MotionCal uses 100 as well.
pub const COVERAGE_CELLS: usize = 100;

/// A region of the sphere with no sample.
#[derive(Debug, Clone, PartialEq)]
pub struct MissingDirection {
    /// Centre of the empty region: a unit vector in the sensor frame.
    pub direction: Vector3<f64>,
    /// The region's share of the sphere (0–1).
    pub fraction: f64,
    /// What to do about it, for a person.
    pub advice: String,
}

/// Coverage of calibrated directions: the fraction of cells holding a sample, and the
/// largest empty regions (at most three, each of at least two adjacent empty cells).
pub fn coverage(directions: &[Vector3<f64>]) -> (f64, Vec<MissingDirection>) {
    let grid = EqualAreaGrid::new(COVERAGE_CELLS);
    let n = grid.len();
    let mut occupied = alloc::vec![false; n];
    for u in directions {
        let norm = u.norm();
        if norm > 0.0 {
            occupied[grid.cell(&(u / norm))] = true;
        }
    }
    let fraction = occupied.iter().filter(|&&o| o).count() as f64 / n as f64;

    // Group empty cells into regions: neighbours are cells whose centres are within 1.6
    // cell spacings (a spacing is √(4π/n) radians).
    let centres: Vec<Vector3<f64>> = (0..n).map(|c| grid.centre(c)).collect();
    let reach = libm::cos(1.6 * crate::math::sqrt(4.0 * PI / n as f64));
    let mut region: Vec<usize> = (0..n).collect();
    fn root(region: &mut [usize], mut i: usize) -> usize {
        while region[i] != i {
            region[i] = region[region[i]];
            i = region[i];
        }
        i
    }
    for a in (0..n).filter(|&a| !occupied[a]) {
        for b in (a + 1..n).filter(|&b| !occupied[b]) {
            if centres[a].dot(&centres[b]) >= reach {
                let (ra, rb) = (root(&mut region, a), root(&mut region, b));
                region[ra] = rb;
            }
        }
    }
    let mut sizes: Vec<(usize, Vector3<f64>)> = alloc::vec![(0, Vector3::zeros()); n];
    for c in (0..n).filter(|&c| !occupied[c]) {
        let r = root(&mut region, c);
        sizes[r].0 += 1;
        sizes[r].1 += centres[c];
    }
    let mut regions: Vec<(usize, Vector3<f64>)> = sizes.into_iter().filter(|(k, _)| *k >= 2).collect();
    regions.sort_by_key(|r| core::cmp::Reverse(r.0));
    let missing = regions
        .into_iter()
        .take(3)
        .map(|(k, sum)| {
            // A region wrapping the whole sphere has no meaningful mean: fall back to a member.
            let direction = if sum.norm() > 1e-9 { sum.normalize() } else { Vector3::z() };
            let fraction = k as f64 / n as f64;
            MissingDirection { direction, fraction, advice: advice(&direction, fraction) }
        })
        .collect();
    (fraction, missing)
}

/// The sensor axes a direction leans on, like "+z" or "−x+z".
pub fn axis_label(d: &Vector3<f64>) -> String {
    let mut s = String::new();
    let strongest = d.iamax();
    for (i, name) in ['x', 'y', 'z'].into_iter().enumerate() {
        // Components above sin 22.5° count, and the strongest always does.
        if d[i].abs() > 0.383 || i == strongest {
            s.push(if d[i] >= 0.0 { '+' } else { '-' });
            s.push(name);
        }
    }
    s
}

fn advice(d: &Vector3<f64>, fraction: f64) -> String {
    let label = axis_label(d);
    alloc::format!(
        "no samples with the field along {label} of the sensor ({:.0} % of the sphere): turn the sensor \
         so that its {label} axis points along the Earth's field (north and down in the northern \
         hemisphere, north and up in the southern)",
        fraction * 100.0
    )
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
    fn a_lower_hemisphere_misses_plus_z() {
        let lower: Vec<_> = crate::sphere_grid(3000).into_iter().filter(|u| u.z < -0.1).collect();
        let (fraction, missing) = coverage(&lower);
        assert!(fraction > 0.4 && fraction < 0.56, "{fraction}");
        assert!(missing[0].direction.z > 0.9, "{:?}", missing[0].direction);
        assert!(missing[0].fraction > 0.45);
        assert!(missing[0].advice.contains("+z"), "{}", missing[0].advice);
        let (full, none) = coverage(&crate::sphere_grid(3000));
        assert_eq!(full, 1.0);
        assert!(none.is_empty());
    }

    #[test]
    fn axis_labels() {
        assert_eq!(axis_label(&Vector3::new(0.1, -0.2, 0.97)), "+z");
        assert_eq!(axis_label(&Vector3::new(-0.7, 0.0, 0.7)), "-x+z");
    }
}
