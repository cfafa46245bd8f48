//! The paper's three indices of how the data spread over the sphere (eq. 6–8).
//!
//! * X — empty bins of the 10° × 10° φ–θ grid (36 × 18 = 648 bins), angles taken about
//!   the estimated offset (raw readings carry a large hard-iron offset). Smaller is better.
//! * Y — the sum of the three axis spans, `Σ (max h_i − min h_i)`. Larger is better.
//! * Z — the convex-hull volume of the samples. Larger is better.
//!
//! Normalised scale-free by default: `X/648`, `Y/(6R)`, `Z/(4/3·π·R³)` with `R` the field
//! radius, so a full sphere scores about (small, 1, 1) whatever the units. The paper's
//! own constants (`X/648`, `Y/555`, `Z/3.28e6`) fit only its sensor.

use super::hull::hull_volume;
use core::f64::consts::PI;
use nalgebra::Vector3;
use once_cell::race::OnceBox;

/// Number of φ–θ bins: 36 in φ by 18 in θ.
pub const BINS: usize = 648;

/// Z of more samples than this is the hull of every k-th sample, `k = ⌈N / HULL_SAMPLES⌉`:
/// the hull of a million samples costs half a second and differs from that of 20 000 of
/// them, spread through the recording, by well under 0.1 %.
pub const HULL_SAMPLES: usize = 20_000;

/// Of more samples than this, X first places every k-th sample, `k = ⌈N / OCCUPANCY_SAMPLES⌉`,
/// and then asks of the others only whether they fall in a bin still empty (see
/// [`occupancy`]): the answer is exact, and on dense data most of the work is skipped.
pub const OCCUPANCY_SAMPLES: usize = 50_000;

/// How to normalise the indices.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Normalisation {
    /// `X/648`, `Y/(6R)`, `Z/(4/3·π·R³)` for a field radius `R` in input units.
    ScaleFree {
        /// Field radius, input units.
        radius: f64,
    },
    /// The paper's constants: `X/648`, `Y/555`, `Z/3.28e6`.
    Paper,
}

/// The three indices, raw and normalised.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Indices {
    /// X: empty φ–θ bins (of 648).
    pub x_empty_bins: usize,
    /// X normalised.
    pub x_norm: f64,
    /// Y: sum of the axis spans, input units.
    pub y_span: f64,
    /// Y normalised.
    pub y_norm: f64,
    /// Z: convex-hull volume, input units cubed.
    pub z_hull_volume: f64,
    /// Z normalised.
    pub z_norm: f64,
}

/// Compute X, Y and Z of `samples`, with X's angles about `centre`.
///
/// ```
/// use magfit::judge::indices::{indices, Normalisation};
/// use nalgebra::Vector3;
///
/// let sphere: Vec<_> = magfit::sphere_grid(20_000).iter().map(|u| u * 2.0).collect();
/// let i = indices(&sphere, &Vector3::zeros(), Normalisation::ScaleFree { radius: 2.0 });
/// assert_eq!(i.x_empty_bins, 0);
/// assert!((i.y_norm - 1.0).abs() < 0.01 && (i.z_norm - 1.0).abs() < 0.01);
/// ```
pub fn indices(samples: &[Vector3<f64>], centre: &Vector3<f64>, normalisation: Normalisation) -> Indices {
    let x_empty_bins = empty_bins(samples, centre);
    let y_span = axis_span(samples);
    let z_hull_volume = if samples.len() > HULL_SAMPLES {
        let stride = samples.len().div_ceil(HULL_SAMPLES);
        let subset: alloc::vec::Vec<Vector3<f64>> = samples.iter().step_by(stride).copied().collect();
        hull_volume(&subset)
    } else {
        hull_volume(samples)
    };
    let (y_ref, z_ref) = match normalisation {
        Normalisation::ScaleFree { radius } => (6.0 * radius, 4.0 / 3.0 * PI * radius * radius * radius),
        Normalisation::Paper => (555.0, 3.28e6),
    };
    Indices {
        x_empty_bins,
        x_norm: x_empty_bins as f64 / BINS as f64,
        y_span,
        y_norm: y_span / y_ref,
        z_hull_volume,
        z_norm: z_hull_volume / z_ref,
    }
}

/// Which of the 648 φ–θ bins hold a sample (row-major: θ rows from −90°, φ columns from
/// −180°), with angles about `centre`.
///
/// Exact, with the work spent where the answer can still change: above
/// [`OCCUPANCY_SAMPLES`], every k-th sample is placed first; then each sample's θ row is
/// found (one division) and its φ bin only when that row still has an empty bin, and the
/// pass ends as soon as no bin is empty. Every k-th sample of the bundled recordings
/// leaves from 2 to 62 more bins empty than all of them already at k = 2 (tests/large.rs),
/// so a subset alone would not do.
pub fn occupancy(samples: &[Vector3<f64>], centre: &Vector3<f64>) -> [bool; BINS] {
    let bounds = bin_bounds();
    let mut bins = Bins { occupied: [false; BINS], empty_in_row: [36; 18], empty: BINS };
    if samples.len() > OCCUPANCY_SAMPLES {
        let stride = samples.len().div_ceil(OCCUPANCY_SAMPLES);
        for h in samples.iter().step_by(stride) {
            bins.place(bounds, &(h - centre));
        }
    }
    for chunk in samples.chunks(1024) {
        if bins.empty == 0 {
            break;
        }
        for h in chunk {
            bins.place(bounds, &(h - centre));
        }
    }
    bins.occupied
}

/// The bins filled so far, and how many are still empty, per θ row and in all.
struct Bins {
    occupied: [bool; BINS],
    empty_in_row: [u8; 18],
    empty: usize,
}

impl Bins {
    #[inline(always)]
    fn place(&mut self, bounds: &BinBounds, d: &Vector3<f64>) {
        let Some(j) = bounds.row(d) else { return };
        if self.empty_in_row[j] == 0 {
            return;
        }
        let bin = j * 36 + bounds.phi.bin(d.x, d.y);
        if !self.occupied[bin] {
            self.occupied[bin] = true;
            self.empty_in_row[j] -= 1;
            self.empty -= 1;
        }
    }
}

/// φ bins by diamond angle, θ bins by sin θ = z/r: exact, and no trigonometry per sample.
/// The boundaries are computed once.
struct BinBounds {
    phi: crate::math::AzimuthBins,
    sin_theta: crate::math::Bounds,
}

impl BinBounds {
    /// The θ row of direction `d` about the centre (`None` at the centre itself).
    #[inline(always)]
    fn row(&self, d: &Vector3<f64>) -> Option<usize> {
        let r = d.norm();
        (r > 0.0).then(|| self.sin_theta.count_at_most(d.z / r))
    }
}

fn bin_bounds() -> &'static BinBounds {
    static BOUNDS: OnceBox<BinBounds> = OnceBox::new();
    BOUNDS.get_or_init(|| {
        alloc::boxed::Box::new(BinBounds {
            phi: crate::math::AzimuthBins::new(36),
            sin_theta: crate::math::Bounds::new(
                (0..17).map(|j| libm::sin(((j as f64 + 1.0) * 10.0 - 90.0).to_radians())).collect(),
                -1.0,
                1.0,
            ),
        })
    })
}

/// Every sample placed in its bin, the reference [`occupancy`] is held to.
#[doc(hidden)]
pub fn occupancy_of_each(samples: &[Vector3<f64>], centre: &Vector3<f64>) -> [bool; BINS] {
    let bounds = bin_bounds();
    let mut occupied = [false; BINS];
    for h in samples {
        let d = h - centre;
        if let Some(j) = bounds.row(&d) {
            occupied[j * 36 + bounds.phi.bin(d.x, d.y)] = true;
        }
    }
    occupied
}

/// The paper's spherical angles of a direction, degrees: `φ ∈ [−180, 180)` (azimuth from
/// +x), `θ ∈ [−90, 90]` (elevation).
pub fn spherical(d: &Vector3<f64>) -> (f64, f64) {
    let r = d.norm().max(f64::MIN_POSITIVE);
    (libm::atan2(d.y, d.x).to_degrees(), libm::asin((d.z / r).clamp(-1.0, 1.0)).to_degrees())
}

/// X: the number of 10° × 10° bins of `φ ∈ [−180°, 180°)`, `θ ∈ [−90°, 90°]` with no sample.
pub fn empty_bins(samples: &[Vector3<f64>], centre: &Vector3<f64>) -> usize {
    occupancy(samples, centre).iter().filter(|&&o| !o).count()
}

/// Y: `Σ (max h_i − min h_i)` over the three axes.
pub fn axis_span(samples: &[Vector3<f64>]) -> f64 {
    // Per axis in plain arrays, on every core for many samples: min and max do not depend
    // on the order they are taken in.
    let extent = |part: &[Vector3<f64>]| {
        let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
        for h in part {
            for k in 0..3 {
                lo[k] = lo[k].min(h[k]);
                hi[k] = hi[k].max(h[k]);
            }
        }
        (lo, hi)
    };
    let Some((lo, hi)) = crate::par::fold_chunks(
        samples,
        |_, part| extent(part),
        |(a, b), (c, d)| (core::array::from_fn(|k| a[k].min(c[k])), core::array::from_fn(|k| b[k].max(d[k]))),
    ) else {
        return 0.0;
    };
    (0..3).map(|k| hi[k] - lo[k]).sum()
}

/// Samples on a sphere about a centre, for the tests.
#[cfg(test)]
fn on_sphere(n: usize, radius: f64, centre: Vector3<f64>) -> alloc::vec::Vec<Vector3<f64>> {
    crate::sphere_grid(n).iter().map(|u| u * radius + centre).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_full_sphere_leaves_few_bins_empty_and_scores_one() {
        let c = Vector3::new(6000.0, 200.0, 3000.0);
        let full = indices(&on_sphere(5000, 1000.0, c), &c, Normalisation::ScaleFree { radius: 1000.0 });
        assert!(full.x_empty_bins <= 10, "{}", full.x_empty_bins);
        assert!((full.y_norm - 1.0).abs() < 0.01, "{}", full.y_norm);
        assert!(full.z_norm > 0.99 && full.z_norm <= 1.0, "{}", full.z_norm);
        // About the raw origin instead of the offset, nearly every bin is empty.
        assert!(empty_bins(&on_sphere(5000, 1000.0, c), &Vector3::zeros()) > 600);
    }

    #[test]
    fn a_cap_and_a_plane() {
        let c = Vector3::zeros();
        let cap: alloc::vec::Vec<_> = on_sphere(100_000, 1.0, c).into_iter().filter(|u| u.z > 0.5).collect();
        let i = indices(&cap, &c, Normalisation::ScaleFree { radius: 1.0 });
        // θ > 30°: only the 6 upper rows of 36 bins can hold samples.
        assert_eq!(i.x_empty_bins, BINS - 6 * 36);
        // Spans 2·sin 60° on x and y, 0.5 on z.
        let expect = (2.0 * 2.0 * 60f64.to_radians().sin() + 0.5) / 6.0;
        assert!((i.y_norm - expect).abs() < 0.01, "{} vs {expect}", i.y_norm);
        // Cap volume π h² (3 − h) / 3 with h = 0.5, over the sphere's 4π/3.
        let vol = PI * 0.25 * 2.5 / 3.0 / (4.0 / 3.0 * PI);
        assert!((i.z_norm - vol).abs() < 0.01, "{} vs {vol}", i.z_norm);

        let plane: alloc::vec::Vec<_> =
            on_sphere(500, 1.0, c).iter().map(|u| Vector3::new(u.x, u.y, 0.0)).collect();
        assert_eq!(indices(&plane, &c, Normalisation::Paper).z_hull_volume, 0.0);
    }
}
