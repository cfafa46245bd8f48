//! The rotation between the magnetometer's axes and the accelerometer's, and the dip.
//!
//! Wherever the sensor lies still, the angle between gravity and the Earth's field is the
//! same: with `dᵢ` the unit "down" in the accelerometer's frame and `mᵢ` the unit
//! calibrated field in the magnetometer's,
//!
//! ```text
//! dᵢᵀ · R · mᵢ = sin δ        (δ the dip, positive down)
//! ```
//!
//! for the rotation `R` from the magnetometer's frame to the accelerometer's (the paper's
//! installation error `T`, with whatever rotation the ellipsoid fit leaves). This is the
//! dot-product invariant of Kok & Schön (2016) and of Papafotis & Sotiriadis's
//! MAG.I.C.AL. (2019). It is linear in `[vec R, sin δ]`. The smallest singular vector of
//! those ten unknowns is projected onto an orthogonal matrix, then a Gauss–Newton
//! refinement on `R·exp([θ]ₓ)` and `sin δ` gives the estimate and its covariance,
//! `σ² (JᵀJ)⁻¹`.
//!
//! `(R, sin δ)` and `(−R, −sin δ)` fit equally well: a magnetometer mirrored against
//! the accelerometer cannot be told from a dip of the other sign, and neither can an
//! accelerometer that reports gravity rather than specific force. The sign of the site's
//! inclination decides between them; without it the rotation is taken proper.
//!
//! Still samples come in runs: a minute on a table is thousands of samples of one
//! attitude, and its field may not be the room's. Each pair is weighted by one over the
//! number of pairs in its attitude cell (the direction of down on an equal-area grid of
//! 200 cells, times the field's azimuth about it in 15° steps), so that each attitude
//! counts once, and the covariance counts attitudes, not samples.
//!
//! The uncertainty is `σ² (JᵀWJ)⁻¹` with `σ²` from the weighted residual, widened when
//! the two halves of the recording in time disagree by more than it allows (χ² over its
//! 95 % point): a field that is not uniform or a lag between the sensors biases both
//! halves differently, and no residual shows it.
//!
//! The linear solution is poor when the attitudes are few, so the refinement also starts
//! from the best signed permutation and keeps whichever ends lower.
//!
//! A wiring mistake (a swapped or a negated axis) is a signed permutation of the axes.
//! The 48 signed permutations are 24 pairs `±P`, each pair scored by the spread of
//! `dᵢᵀ P mᵢ`. The best is named when its spread is at most a quarter of the next one's.

use crate::Error;
use alloc::string::String;
use alloc::vec::Vec;
use nalgebra::{Matrix3, Matrix4, Rotation3, SMatrix, SymmetricEigen, Vector3, Vector4, SVD};

/// χ² with 3 degrees of freedom at 95 %: the radius of the rotation's 95 % region in units
/// of its standard deviation, squared.
const CHI2_3_95: f64 = 7.814_727_903;

/// The named axes are taken when their spread is at most this share of the next best's.
const CLEARLY_BETTER: f64 = 0.25;

/// Least information about the rotation per pair, in its weakest direction (a pair
/// seen across the field at 90° gives up to 1).
const OBSERVABLE: f64 = 1e-6;

/// Fewest still pairs an alignment is fitted from.
pub const MIN_PAIRS: usize = 10;

/// The magnetometer's rotation against the accelerometer.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Alignment {
    /// `R`: a calibrated magnetometer vector times this is the same vector in the
    /// accelerometer's axes (rows). Orthogonal; its determinant is −1 when the
    /// magnetometer's axes are a mirror image of the accelerometer's.
    pub matrix: [[f64; 3]; 3],
    /// The rotation's angle, degrees, after the named axes when there are some.
    pub angle_deg: f64,
    /// The radius of the rotation's 95 % region, degrees.
    pub uncertainty_deg: f64,
    /// The rotation's covariance, rad², in the accelerometer's axes.
    pub covariance: [[f64; 3]; 3],
    /// The dip: the mean angle of the field below the plane normal to gravity, degrees.
    pub dip_deg: f64,
    /// The dip's standard deviation, degrees.
    pub dip_uncertainty_deg: f64,
    /// RMS of `dᵢᵀ R mᵢ − sin δ`: the spread of the dip about its mean, as a sine.
    pub residual_rms: f64,
    /// Still pairs fitted.
    pub pairs: usize,
    /// The distinct attitudes among them (the pairs' weights summed).
    pub attitudes: f64,
    /// The signed permutation of the axes, when one is clearly the best: the
    /// magnetometer's axes that are the accelerometer's x, y and z, e.g. `+y,+x,-z`.
    pub axes: Option<String>,
}

impl Alignment {
    /// `R` as a matrix.
    pub fn rotation(&self) -> Matrix3<f64> {
        Matrix3::from_fn(|i, j| self.matrix[i][j])
    }

    /// The covariance as a matrix.
    pub fn covariance_matrix(&self) -> Matrix3<f64> {
        Matrix3::from_fn(|i, j| self.covariance[i][j])
    }

    /// The rotation to turn calibrated readings by: the whole estimate when its 95 % radius
    /// is at most `limit_deg`, else the named axes alone (a wiring is known long before its
    /// last degree), else none.
    pub fn applied(&self, limit_deg: f64) -> Option<Matrix3<f64>> {
        if self.uncertainty_deg <= limit_deg {
            return Some(self.rotation());
        }
        self.axes.as_deref().and_then(parse_axes)
    }

    /// Whether the magnetometer's axes are a mirror image of the accelerometer's.
    pub fn mirrored(&self) -> bool {
        self.rotation().determinant() < 0.0
    }
}

/// The alignment of calibrated magnetometer readings `field` with the accelerometer's
/// unit `down` at the same still samples. `inclination_deg`, the site's, chooses between
/// the two mirror-image solutions (see the module's notes).
pub fn align(
    down: &[Vector3<f64>],
    field: &[Vector3<f64>],
    inclination_deg: Option<f64>,
) -> Result<Alignment, Error> {
    let pairs: Vec<(Vector3<f64>, Vector3<f64>)> = down
        .iter()
        .zip(field)
        .filter_map(|(d, m)| Some((d.try_normalize(0.0)?, m.try_normalize(0.0)?)))
        .filter(|(d, m)| d.iter().chain(m.iter()).all(|v| v.is_finite()))
        .collect();
    let n = pairs.len();
    let unaligned = Error::Unaligned { pairs: n };
    let weights = weights(&pairs);
    let attitudes: f64 = weights.iter().sum();
    if n < MIN_PAIRS || attitudes < MIN_PAIRS as f64 {
        return Err(unaligned);
    }
    // The mirror-image pair: the site's inclination decides, else a proper rotation.
    let sign = |(r, c): (Matrix3<f64>, f64)| {
        let flip = match inclination_deg {
            Some(i) if i.abs() > 0.5 => c * i < 0.0,
            _ => r.determinant() < 0.0,
        };
        if flip {
            (-r, -c)
        } else {
            (r, c)
        }
    };
    let scored = permutations(&pairs, &weights);
    let p = scored[0].1;
    let c = mean_dot(&pairs, &weights, &p);
    let starts = [linear(&pairs, &weights).map(sign), Some(sign((p, c)))];
    let (r, c, information, rss) = starts
        .into_iter()
        .flatten()
        .filter_map(|(r, c)| refine(&pairs, &weights, r, c))
        .min_by(|a, b| a.3.total_cmp(&b.3))
        .ok_or(unaligned.clone())?;
    let (covariance, mut dip_var) = uncertainty(r, information, rss, attitudes).ok_or(unaligned.clone())?;
    // The two halves in time, each refined from the whole's estimate: when they differ by
    // more than their uncertainties allow (a field that is not uniform, a lag between the
    // sensors), the uncertainty is widened to cover the difference.
    let mut covariance = covariance;
    let half = weights.iter().scan(0.0, |t, w| {
        *t += w;
        Some(*t)
    });
    let split = half.take_while(|&t| t < attitudes / 2.0).count();
    let halves = [(0, split), (split, n)].map(|(a, b)| {
        let w = &weights[a..b];
        let total: f64 = w.iter().sum();
        let (r, c, info, rss) = refine(&pairs[a..b], w, r, c)?;
        let (cov, var) = uncertainty(r, info, rss, total)?;
        Some((r, c, cov, var))
    });
    if let [Some((r1, c1, cov1, var1)), Some((r2, c2, cov2, var2))] = halves {
        let apart = Rotation3::from_matrix_unchecked(r1 * r2.transpose()).scaled_axis();
        let chi2 = (cov1 + cov2).try_inverse().map_or(0.0, |inv| (apart.transpose() * inv * apart)[(0, 0)]);
        if chi2 > CHI2_3_95 {
            covariance *= chi2 / 3.0;
        }
        let dip_chi2 = (c1 - c2) * (c1 - c2) / (var1 + var2);
        if dip_chi2 > 3.84 {
            dip_var *= dip_chi2;
        }
    }
    let largest = SymmetricEigen::new(covariance).eigenvalues.max().max(0.0);
    let uncertainty = libm::sqrt(CHI2_3_95 * largest);
    // A rotation that the attitudes leave free is no alignment.
    if !(uncertainty < core::f64::consts::FRAC_PI_2) {
        return Err(unaligned);
    }
    let sin_dip = c.clamp(-1.0, 1.0);
    let dip = libm::asin(sin_dip);
    let dip_sd = libm::sqrt(dip_var.max(0.0)) / libm::cos(dip).max(1e-9);
    let axes = axes(&scored, &r);
    let rest = match &axes {
        Some((p, _)) => r * p.transpose(),
        None => r,
    };
    // The angle of the proper part (a mirror's angle is that of −R).
    let proper = if rest.determinant() < 0.0 { -rest } else { rest };
    let angle = libm::acos(((proper.trace() - 1.0) / 2.0).clamp(-1.0, 1.0));
    Ok(Alignment {
        matrix: rows(&r),
        angle_deg: angle.to_degrees(),
        uncertainty_deg: uncertainty.to_degrees(),
        covariance: rows(&covariance),
        dip_deg: dip.to_degrees(),
        dip_uncertainty_deg: dip_sd.to_degrees(),
        residual_rms: libm::sqrt(rss / attitudes),
        pairs: n,
        attitudes,
        axes: axes.map(|(_, name)| name),
    })
}

/// The rotation's covariance (rad², the accelerometer's axes) and the variance of
/// `sin δ`, from the information and the weighted residual of `attitudes` attitudes;
/// `None` when an axis is left free.
fn uncertainty(
    r: Matrix3<f64>,
    information: Matrix4<f64>,
    rss: f64,
    attitudes: f64,
) -> Option<(Matrix3<f64>, f64)> {
    // The rotation's information with the dip eliminated: an attitude set that leaves an
    // axis free (turns about gravity alone) has a null direction here, however small the
    // residual.
    let schur = information.fixed_view::<3, 3>(0, 0).into_owned()
        - information.fixed_view::<3, 1>(0, 3) * information.fixed_view::<1, 3>(3, 0) / information[(3, 3)];
    if !(attitudes > 8.0 && SymmetricEigen::new(schur).eigenvalues.min() > OBSERVABLE * attitudes) {
        return None;
    }
    let covariance4 = information.try_inverse()? * (rss / (attitudes - 4.0));
    let local: Matrix3<f64> = covariance4.fixed_view::<3, 3>(0, 0).into_owned();
    // R·exp([θ]ₓ) = exp([Rθ]ₓ)·R: the same uncertainty about the accelerometer's axes.
    Some((r * local * r.transpose(), covariance4[(3, 3)]))
}

fn rows(m: &Matrix3<f64>) -> [[f64; 3]; 3] {
    [0, 1, 2].map(|i| [0, 1, 2].map(|j| m[(i, j)]))
}

/// The linear solution: the smallest singular vector of the rows `[vec(dᵢ mᵢᵀ), −1]`,
/// its matrix projected onto the nearest orthogonal one.
fn linear(pairs: &[(Vector3<f64>, Vector3<f64>)], weights: &[f64]) -> Option<(Matrix3<f64>, f64)> {
    let mut normal = SMatrix::<f64, 10, 10>::zeros();
    for ((d, m), w) in pairs.iter().zip(weights) {
        let outer = d * m.transpose();
        let mut row = SMatrix::<f64, 10, 1>::zeros();
        for (k, v) in outer.iter().enumerate() {
            row[k] = *v;
        }
        row[9] = -1.0;
        normal += row * row.transpose() * *w;
    }
    let eigen = SymmetricEigen::try_new(normal, f64::EPSILON, crate::math::MAX_ITERATIONS)?;
    let x = eigen.eigenvectors.column(eigen.eigenvalues.imin()).into_owned();
    let m = Matrix3::from_column_slice(&x.as_slice()[..9]);
    let svd = SVD::try_new(m, true, true, f64::EPSILON, crate::math::MAX_ITERATIONS)?;
    let scale = svd.singular_values.mean();
    if !(scale > 0.0) {
        return None;
    }
    let q = svd.u? * svd.v_t?;
    Some((q, x[9] / scale))
}

/// Gauss–Newton on `R·exp([θ]ₓ)` and `c`: the estimate, the information `JᵀJ` and the
/// residual sum of squares.
fn refine(
    pairs: &[(Vector3<f64>, Vector3<f64>)],
    weights: &[f64],
    mut r: Matrix3<f64>,
    mut c: f64,
) -> Option<(Matrix3<f64>, f64, Matrix4<f64>, f64)> {
    let mut last = None;
    for _ in 0..30 {
        let mut information = Matrix4::zeros();
        let mut gradient = Vector4::zeros();
        let mut rss = 0.0;
        for ((d, m), &w) in pairs.iter().zip(weights) {
            let e = d.dot(&(r * m)) - c;
            let lever = m.cross(&(r.transpose() * d));
            let j = Vector4::new(lever.x, lever.y, lever.z, -1.0);
            information += j * j.transpose() * w;
            gradient += j * (e * w);
            rss += e * e * w;
        }
        let step = information.cholesky()?.solve(&-gradient);
        let theta = Vector3::new(step.x, step.y, step.z);
        last = Some((information, rss));
        if theta.norm() < 1e-12 && step.w.abs() < 1e-12 {
            break;
        }
        r *= Rotation3::new(theta).into_inner();
        c += step.w;
    }
    let (information, rss) = last?;
    Some((r, c, information, rss))
}

/// Each attitude's weight: one over the pairs in its cell.
fn weights(pairs: &[(Vector3<f64>, Vector3<f64>)]) -> Vec<f64> {
    const AZIMUTHS: usize = 24;
    let grid = crate::grid::EqualAreaGrid::new(200);
    let keys: Vec<usize> = pairs
        .iter()
        .map(|(d, m)| {
            let cell = grid.cell(d);
            let centre = grid.centre(cell);
            let across = if centre.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() };
            let e1 = centre.cross(&across).normalize();
            let e2 = centre.cross(&e1);
            let azimuth = libm::atan2(m.dot(&e2), m.dot(&e1)) + core::f64::consts::PI;
            let step = (azimuth / (2.0 * core::f64::consts::PI) * AZIMUTHS as f64) as usize;
            cell * AZIMUTHS + step.min(AZIMUTHS - 1)
        })
        .collect();
    let mut counts = alloc::vec![0u32; grid.len() * AZIMUTHS];
    for &k in &keys {
        counts[k] += 1;
    }
    keys.iter().map(|&k| 1.0 / f64::from(counts[k])).collect()
}

/// The weighted mean of `dᵢᵀ P mᵢ`.
fn mean_dot(pairs: &[(Vector3<f64>, Vector3<f64>)], weights: &[f64], p: &Matrix3<f64>) -> f64 {
    let (sum, total) =
        pairs.iter().zip(weights).fold((0.0, 0.0), |(s, t), ((d, m), w)| (s + w * d.dot(&(p * m)), t + w));
    sum / total
}

/// The 24 pairs `±P` of signed permutations, best first, each scored by the weighted
/// spread of `dᵢᵀ P mᵢ` (the proper one of each pair given).
fn permutations(pairs: &[(Vector3<f64>, Vector3<f64>)], weights: &[f64]) -> Vec<(f64, Matrix3<f64>)> {
    let mut scored: Vec<(f64, Matrix3<f64>)> = proper_permutations()
        .into_iter()
        .map(|p| {
            let c = mean_dot(pairs, weights, &p);
            let spread = pairs
                .iter()
                .zip(weights)
                .map(|((d, m), w)| {
                    let e = d.dot(&(p * m)) - c;
                    w * e * e
                })
                .sum();
            (spread, p)
        })
        .collect();
    scored.sort_by(|a, b| a.0.total_cmp(&b.0));
    scored
}

/// The clearly best signed permutation of the axes, as the sign of `r` has it, and its
/// name.
fn axes(scored: &[(f64, Matrix3<f64>)], r: &Matrix3<f64>) -> Option<(Matrix3<f64>, String)> {
    let (best, p) = scored[0];
    if !(best <= CLEARLY_BETTER * scored[1].0) {
        return None;
    }
    // Of ±P, the one nearer to the fitted rotation.
    let p = if (p.transpose() * r).trace() >= 0.0 { p } else { -p };
    Some((p, axes_name(&p)))
}

/// The 24 signed permutations of determinant +1.
fn proper_permutations() -> Vec<Matrix3<f64>> {
    let orders = [[0, 1, 2], [0, 2, 1], [1, 0, 2], [1, 2, 0], [2, 0, 1], [2, 1, 0]];
    let mut out = Vec::with_capacity(24);
    for order in orders {
        for signs in 0..8u8 {
            let mut p = Matrix3::zeros();
            for (row, &col) in order.iter().enumerate() {
                p[(row, col)] = if signs & (1 << row) != 0 { -1.0 } else { 1.0 };
            }
            if p.determinant() > 0.0 {
                out.push(p);
            }
        }
    }
    out
}

/// `+y,+x,-z`: which of the magnetometer's axes is the accelerometer's x, y and z.
pub fn axes_name(p: &Matrix3<f64>) -> String {
    let mut name = String::new();
    for row in 0..3 {
        let col = (0..3).max_by(|&a, &b| p[(row, a)].abs().total_cmp(&p[(row, b)].abs())).unwrap_or(row);
        if row > 0 {
            name.push(',');
        }
        name.push(if p[(row, col)] < 0.0 { '-' } else { '+' });
        name.push(['x', 'y', 'z'][col]);
    }
    name
}

/// The signed permutation an axes name (`+y,+x,-z`, signs optional) stands for.
pub fn parse_axes(name: &str) -> Option<Matrix3<f64>> {
    let parts: Vec<&str> = name.split(',').map(str::trim).collect();
    if parts.len() != 3 {
        return None;
    }
    let mut p = Matrix3::zeros();
    for (row, part) in parts.iter().enumerate() {
        let (sign, axis) = match part.strip_prefix('-') {
            Some(rest) => (-1.0, rest),
            None => (1.0, part.strip_prefix('+').unwrap_or(part)),
        };
        let col = ["x", "y", "z"].iter().position(|a| axis.eq_ignore_ascii_case(a))?;
        p[(row, col)] = sign;
    }
    (p.transpose() * p == Matrix3::identity()).then_some(p)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sphere_grid;

    /// Still poses of a sensor at a site of dip `dip_deg`: down and the field in the
    /// accelerometer's frame, the field seen by a magnetometer turned by `r` against it.
    fn poses(r: &Matrix3<f64>, dip_deg: f64, n: usize) -> (Vec<Vector3<f64>>, Vec<Vector3<f64>>) {
        let dip = dip_deg.to_radians();
        let world_field = Vector3::new(libm::cos(dip), 0.0, libm::sin(dip));
        let down = Vector3::z();
        sphere_grid(n)
            .into_iter()
            .enumerate()
            .map(|(k, u)| {
                // A rotation taking the world into the sensor, varied over the grid.
                let attitude = Rotation3::rotation_between(&Vector3::z(), &u)
                    .unwrap_or_else(Rotation3::identity)
                    * Rotation3::from_axis_angle(&Vector3::z_axis(), k as f64 * 0.7);
                let d = attitude * down;
                let m_acc = attitude * world_field;
                (d, r.transpose() * m_acc)
            })
            .unzip()
    }

    #[test]
    fn a_small_rotation_and_the_dip_are_recovered() {
        let r = Rotation3::from_euler_angles(0.05, -0.08, 0.12).into_inner();
        let (d, m) = poses(&r, 67.0, 300);
        let a = align(&d, &m, Some(67.0)).unwrap();
        assert!((a.rotation() - r).norm() < 1e-9, "{:?}", a.matrix);
        assert!((a.dip_deg - 67.0).abs() < 1e-9);
        assert!((a.angle_deg - libm::acos((r.trace() - 1.0) / 2.0).to_degrees()).abs() < 1e-6);
        assert_eq!(a.axes.as_deref(), Some("+x,+y,+z"));
    }

    #[test]
    fn a_swapped_axis_is_named_and_the_mirror_follows_the_inclination() {
        // x and y swapped: a mirror image, which only the sign of the dip tells.
        let swap = Matrix3::new(0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0);
        let (d, m) = poses(&swap, 60.0, 200);
        let a = align(&d, &m, Some(60.0)).unwrap();
        assert!(a.mirrored());
        assert_eq!(a.axes.as_deref(), Some("+y,+x,+z"));
        assert!((a.dip_deg - 60.0).abs() < 1e-6 && a.angle_deg < 1e-6);
        // Without the site, the proper rotation: the dip comes out with the other sign.
        let b = align(&d, &m, None).unwrap();
        assert!(!b.mirrored() && (b.dip_deg + 60.0).abs() < 1e-6);
        assert_eq!(b.axes.as_deref(), Some("-y,-x,-z"));
    }

    #[test]
    fn turning_about_gravity_alone_leaves_the_rotation_undetermined() {
        let down: Vec<Vector3<f64>> = (0..100).map(|_| Vector3::z()).collect();
        let field: Vec<Vector3<f64>> = (0..100)
            .map(|k| {
                let a = k as f64 * 0.0628;
                Vector3::new(0.4 * libm::cos(a), 0.4 * libm::sin(a), 0.9)
            })
            .collect();
        assert!(matches!(align(&down, &field, Some(65.0)), Err(Error::Unaligned { pairs: 100 })));
        assert!(matches!(align(&down[..5], &field[..5], None), Err(Error::Unaligned { pairs: 5 })));
    }

    #[test]
    fn axes_names_read_back() {
        for p in proper_permutations() {
            assert_eq!(parse_axes(&axes_name(&p)), Some(p));
        }
        assert_eq!(parse_axes("y,x,-z"), Some(Matrix3::new(0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, -1.0)));
        assert_eq!(parse_axes("x,x,z"), None);
    }
}
