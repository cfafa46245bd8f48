//! Equal-area coverage of the calibrated directions, and where the gaps are.
//!
//! The sphere is cut into 100 cells of equal area ([`EqualAreaGrid`]): unlike the paper's
//! 10° φ–θ bins, a cell near a pole is as large as one at the equator.

pub use crate::grid::EqualAreaGrid;
use alloc::string::String;
use alloc::vec::Vec;
use core::f64::consts::PI;
use nalgebra::Vector3;
use once_cell::race::OnceBox;

/// Cells of the equal-area grid used for coverage; MotionCal uses 100 as well.
pub const COVERAGE_CELLS: usize = 100;

/// The coverage grid, built once: building it costs as much as judging a window's
/// coverage with it.
pub fn coverage_grid() -> &'static EqualAreaGrid {
    &cells().grid
}

/// The grid with each cell's centre and its neighbours of higher index: cells whose
/// centres are within 1.6 cell spacings (a spacing is `√(4π/n)` radians).
struct Cells {
    grid: EqualAreaGrid,
    centres: Vec<Vector3<f64>>,
    neighbours: Vec<Vec<usize>>,
}

fn cells() -> &'static Cells {
    static CELLS: OnceBox<Cells> = OnceBox::new();
    CELLS.get_or_init(|| {
        let grid = EqualAreaGrid::with_lookup(COVERAGE_CELLS);
        let n = grid.len();
        let centres: Vec<Vector3<f64>> = (0..n).map(|c| grid.centre(c)).collect();
        let reach = libm::cos(1.6 * crate::math::sqrt(4.0 * PI / n as f64));
        let neighbours =
            (0..n).map(|a| (a + 1..n).filter(|&b| centres[a].dot(&centres[b]) >= reach).collect()).collect();
        alloc::boxed::Box::new(Cells { grid, centres, neighbours })
    })
}

/// A region of the sphere with no sample.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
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
///
/// ```
/// use magfit::judge::coverage::coverage;
///
/// let upper: Vec<_> = magfit::sphere_grid(5000).into_iter().filter(|u| u.z > 0.0).collect();
/// let (fraction, missing) = coverage(&upper);
/// assert!((fraction - 0.5).abs() < 0.05);
/// assert!(missing[0].direction.z < -0.9 && missing[0].advice.contains("-z"));
/// ```
pub fn coverage(directions: &[Vector3<f64>]) -> (f64, Vec<MissingDirection>) {
    coverage_of_cells(&cell_of_each(directions))
}

/// A direction of length zero has no cell.
pub const NO_CELL: u16 = u16::MAX;

/// The coverage cell of each direction ([`NO_CELL`] for a zero vector).
pub fn cell_of_each(directions: &[Vector3<f64>]) -> Vec<u16> {
    directions.iter().map(cell_of).collect()
}

/// The coverage cell of direction `u` (need not be a unit vector; [`NO_CELL`] for zero).
pub fn cell_of(u: &Vector3<f64>) -> u16 {
    let norm = u.norm();
    if norm > 0.0 {
        cells().grid.cell(&(u / norm)) as u16
    } else {
        NO_CELL
    }
}

/// Which coverage cells hold `direction(sample)` of some sample, on every core for many.
pub fn occupied_cells(
    samples: &[Vector3<f64>],
    direction: impl Fn(&Vector3<f64>) -> Vector3<f64> + Sync + Send,
) -> Vec<bool> {
    crate::par::fold_chunks(
        samples,
        |_, part| {
            let mut occupied = alloc::vec![false; COVERAGE_CELLS];
            for h in part {
                if let Some(o) = occupied.get_mut(usize::from(cell_of(&direction(h)))) {
                    *o = true;
                }
            }
            occupied
        },
        or_cells,
    )
    .unwrap_or_else(|| alloc::vec![false; COVERAGE_CELLS])
}

/// Cells occupied in either.
fn or_cells(mut a: Vec<bool>, b: Vec<bool>) -> Vec<bool> {
    for (x, y) in a.iter_mut().zip(&b) {
        *x |= y;
    }
    a
}

/// [`coverage`] of directions already placed in their cells.
pub fn coverage_of_cells(of_each: &[u16]) -> (f64, Vec<MissingDirection>) {
    let mut occupied = alloc::vec![false; cells().grid.len()];
    for &c in of_each.iter().filter(|&&c| c != NO_CELL) {
        occupied[c as usize] = true;
    }
    coverage_of_occupied(&occupied)
}

/// [`coverage`] of the cells that hold a direction (`occupied[cell]`).
pub fn coverage_of_occupied(occupied: &[bool]) -> (f64, Vec<MissingDirection>) {
    let Cells { grid, centres, neighbours } = cells();
    let n = grid.len();
    let fraction = occupied.iter().filter(|&&o| o).count() as f64 / n as f64;

    // Group empty cells into regions of neighbouring empty cells.
    let mut region: Vec<usize> = (0..n).collect();
    fn root(region: &mut [usize], mut i: usize) -> usize {
        while region[i] != i {
            region[i] = region[region[i]];
            i = region[i];
        }
        i
    }
    for a in (0..n).filter(|&a| !occupied[a]) {
        for &b in neighbours[a].iter().filter(|&&b| !occupied[b]) {
            let (ra, rb) = (root(&mut region, a), root(&mut region, b));
            region[ra] = rb;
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
