//! Level turns: the planar calibration of a vehicle that turns about one axis only (the
//! seed paper's planar ellipse method, for a carrier that moves in the horizontal plane).
//!
//! Turning about the down axis `n`, the readings' components in the plane normal to `n`
//! trace an ellipse; the calibrated horizontal field has constant length:
//!
//! `|horizᵢ(B·(pᵢ − o))| = 1`,  `B = [[M₂, k], [lᵀ, m_n]]`, `o = (c, z_b)`
//!
//! with `pᵢ` the reading in the basis `(u₁, u₂, n)`, `M₂` the symmetric 2×2 in-plane
//! correction and `c` the in-plane offset (estimated), `k` the axis's coupling into the
//! plane and `l` the plane's into the axis (estimated from the pitch and roll, under a
//! prior of [`K_PRIOR`] that holds them near zero when the drive is level: a level turn
//! alone cannot tell them from `M₂`), and `horizᵢ` the part normal to the sample's own
//! down `dᵢ` (the accelerometer's, when there is one; else `n`). The calibrated reading is
//! turned by the magnetometer's yaw `ρ` on the accelerometer before the tilt applies (the
//! pitch and roll show it; a level drive leaves it free, a constant in the heading). The
//! polar factors of `R_z(ρ)·B = R·S` are the calibration `S` (symmetric) and the
//! magnetometer's rotation against the accelerometer `R`. What a level turn cannot see is assumed and said so:
//!
//! - `z_b`, the offset along the turning axis, is not separable from the vertical field:
//!   it is set so that the calibrated vertical field is `tan I` of the horizontal (the
//!   site's inclination), or zero without one;
//! - `m_n`, the scale along the axis, is the in-plane scale `√det M₂`;
//! - the absolute scale is the horizontal field's: `field` is `1/cos I` of it, so with the
//!   site's `F` the calibration reads `F`.
//!
//! The ten parameters are fitted by an algebraic conic, then Gauss–Newton with
//! Levenberg's damping; their covariance is widened when the two halves in time disagree
//! by more than it allows. The heading error is predicted from it over level attitudes at
//! every heading, without its constant part (the compass's yaw on the vehicle, which only
//! a known heading shows).

use crate::math::{cbrt, cos, sin, sqrt, sym_eigen};
use crate::{Calibration, Error};
use alloc::vec::Vec;
use nalgebra::{Matrix2, Matrix3, SMatrix, SVector, Vector2, Vector3};

/// Parameters: the offset `c` (2), `M₂` (3: m₁₁, m₁₂, m₂₂), `k` (2: m₁₃, m₂₃), `l`
/// (2: m₃₁, m₃₂) and the magnetometer's yaw on the accelerometer `ρ` (1).
const P: usize = 10;

/// The prior's standard deviation of the yaw `ρ`, radians (30°): it holds `ρ` at zero
/// on a level drive, where the turns leave it free, and gives way to any pitch and roll.
pub const YAW_PRIOR: f64 = 0.5;

/// A drive's pitch and roll under this, degrees RMS, show nothing of the yaw `ρ`: it is
/// held at zero.
pub const MIN_TILT_DEG: f64 = 1.0;

/// The prior applies to these parameters: `k` and `l`.
const PRIOR: core::ops::Range<usize> = 5..9;

/// The prior's standard deviation of `k` and `l`, against `M₂`'s entries near 1: soft
/// iron couples the axes, and the magnetometer sits tilted on the accelerometer, by a few
/// per cent.
pub const K_PRIOR: f64 = 0.05;
type Theta = SVector<f64, P>;

/// Samples needed at least.
pub const MIN_SAMPLES: usize = 10;

/// Headings, every this many degrees, over which the heading error is predicted and the
/// coverage counted.
const BIN_DEG: f64 = 10.0;

/// A recording whose accelerometer stays within this of its mean down, at 95 % of its
/// samples, is a level drive (degrees): a vehicle pitches and rolls by a few degrees, a
/// hand that calibrates turns the sensor over.
pub const LEVEL_TILT_DEG: f64 = 20.0;

/// The tilt from the mean down under which 95 % of `downs` lie, degrees (`None` without
/// any).
pub fn level_tilt_deg(downs: &[Option<Vector3<f64>>]) -> Option<f64> {
    let mean = downs.iter().flatten().sum::<Vector3<f64>>().try_normalize(1e-9)?;
    let mut angles: Vec<f64> =
        downs.iter().flatten().map(|d| libm::acos(d.dot(&mean).clamp(-1.0, 1.0)).to_degrees()).collect();
    let k = (angles.len() * 95 / 100).min(angles.len() - 1);
    Some(*angles.select_nth_unstable_by(k, f64::total_cmp).1)
}

/// Readings thinner than this normal to their plane, against their spread in it
/// (`√(λ₃/λ₂)` of their scatter), are taken for level turns without an accelerometer: a
/// level turn's readings lie on one plane but for the noise, a tumble's fill a volume.
pub const LEVEL_THICKNESS: f64 = 0.08;

/// With an accelerometer that stays level, readings thicker than this are no level drive
/// (a sensor turned over while its accelerometer read otherwise): a drive's pitch and roll
/// of a few degrees thicken its plane to a fraction of this.
pub const LEVEL_DRIVE_THICKNESS: f64 = 0.35;

/// The readings' thickness normal to their plane against their spread in it, `√(λ₃/λ₂)`
/// (infinite for a point or a line).
pub fn thickness(samples: &[Vector3<f64>]) -> f64 {
    if samples.len() < 3 {
        return f64::INFINITY;
    }
    // In chunks on every core: `fit` asks this of every recording before choosing its path.
    let sum = crate::par::fold_chunks(samples, |_, c| c.iter().sum::<Vector3<f64>>(), |a, b| a + b);
    let mean = sum.unwrap_or_default() / samples.len() as f64;
    let scatter = crate::par::fold_chunks(
        samples,
        |_, c| c.iter().fold(Matrix3::zeros(), |m, s| m + (s - mean) * (s - mean).transpose()),
        |a, b| a + b,
    )
    .unwrap_or_default();
    let mut values: Vec<f64> = crate::math::sym_eigenvalues(&scatter).iter().copied().collect();
    values.sort_by(f64::total_cmp);
    // A point or a line is no plane of turning: infinitely thick, for this purpose.
    let size = mean.norm_squared() + values[2];
    if values[1] > 1e-12 * values[2] && values[2] > 1e-18 * size {
        sqrt(values[0].max(0.0) / values[1])
    } else {
        f64::INFINITY
    }
}

/// How to fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanarOptions {
    /// The site's inclination, degrees (positive down): sets the offset along the axis.
    pub inclination_deg: Option<f64>,
    /// The field's strength, input units: the calibrated magnitude (else determinant 1).
    pub field: Option<f64>,
    /// Gauss–Newton iterations at most.
    pub iterations: usize,
    /// Without an accelerometer, which way is down in the sensor's axes: the turning axis
    /// takes this side (the mounting's `Qᵀ·ẑ`). `None`: the sensor's axis nearest the
    /// turning axis is down, as in a north-east-down body frame.
    pub down: Option<Vector3<f64>>,
}

impl Default for PlanarOptions {
    fn default() -> Self {
        PlanarOptions { inclination_deg: None, field: None, iterations: 30, down: None }
    }
}

/// A level-turn calibration.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanarFit {
    /// `calibrated = matrix · (raw − offset)`, in the convention of every calibration.
    pub calibration: Calibration,
    /// The turning axis in the sensor's axes (unit): down when it came from gravity.
    pub down: Vector3<f64>,
    /// Whether `down` came from gravity (else from the data's plane, its sign that of the
    /// sensor's axis nearest it: that axis is taken as down).
    pub down_from_gravity: bool,
    /// RMS angle of the samples' down from the turning axis (with gravity), or of the
    /// readings from their plane (without), degrees.
    pub tilt_deg: f64,
    /// The magnetometer's calibrated axes → the accelerometer's: the rotation found from
    /// the pitch and roll (its yaw is free when the drive was level).
    pub alignment: Matrix3<f64>,
    /// Its angle, degrees.
    pub alignment_deg: f64,
    /// The standard deviation of its tilt (about the axes in the plane), degrees: what
    /// the heading needs under pitch and roll.
    pub alignment_tilt_sd_deg: f64,
    /// The standard deviation of its yaw (about the turning axis), degrees: a constant of
    /// the heading when level; 90 when the drive's pitch and roll show nothing of it and
    /// it is held at zero.
    pub alignment_yaw_sd_deg: f64,
    /// RMS of `|horizᵢ| − 1`: the residual, a share of the horizontal field.
    pub residual_rms: f64,
    /// The ten parameters' covariance (the normalised frame's), widened by the halves.
    pub covariance: SMatrix<f64, P, P>,
    /// The halves' χ² per parameter (1 when they agree within the covariance).
    pub halves_chi2: f64,
    /// The heading error predicted, degrees RMS over level attitudes and every heading.
    pub predicted_heading_error_deg: f64,
    /// The largest arc of heading with no sample, degrees (0 when every 10° has some).
    pub largest_gap_deg: f64,
    /// The turning, degrees, summed apart: clockwise and anticlockwise seen from above
    /// (about `down`; without gravity its sign, and so which is which, is unknown).
    pub turned_deg: [f64; 2],
    /// Samples fitted.
    pub samples: usize,
}

/// The samples in the turning axis's basis, normalised: `pᵢ = Uᵀ(hᵢ − mean)/scale`, with
/// each one's down in the basis.
struct Frame {
    /// The prior's weight on `k` and `l`: the residuals' RMS over [`K_PRIOR`].
    prior_weight: f64,
    /// The weight that holds the yaw `ρ` at zero: [`YAW_PRIOR`]'s with gravity, stiff
    /// without.
    yaw_weight: f64,
    points: Vec<Vector3<f64>>,
    downs: Vec<Vector3<f64>>,
    tan_i: f64,
}

/// Basis columns `u₁, u₂, n`, right-handed.
fn basis_of(n: &Vector3<f64>) -> Matrix3<f64> {
    let helper = if n.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() };
    let u1 = (helper - n * n.dot(&helper)).normalize();
    let u2 = n.cross(&u1);
    Matrix3::from_columns(&[u1, u2, *n])
}

fn m2_of(t: &Theta) -> Matrix2<f64> {
    Matrix2::new(t[2], t[3], t[3], t[4])
}

/// The whole correction in the basis, the yaw `ρ` last: `m_n` is the in-plane scale
/// `√det M₂`.
fn b_of(t: &Theta) -> Matrix3<f64> {
    let mn = sqrt(m2_of(t).determinant().max(0.0));
    let (s, c) = (sin(t[9]), cos(t[9]));
    let yaw = Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0);
    yaw * Matrix3::new(t[2], t[3], t[5], t[3], t[4], t[6], t[7], t[8], mn)
}

impl Frame {
    /// The offset along the axis for `t`, so that the mean calibrated vertical is `tan I`.
    fn z_b(&self, t: &Theta) -> f64 {
        let b = b_of(t);
        let c = Vector3::new(t[0], t[1], 0.0);
        let axis = b * Vector3::z();
        let (mut num, mut den) = (0.0, 0.0);
        for (p, d) in self.points.iter().zip(&self.downs) {
            num += (b * (p - c)).dot(d) - self.tan_i;
            den += axis.dot(d);
        }
        if den.abs() > 0.0 {
            num / den
        } else {
            0.0
        }
    }

    /// The calibrated sample `i` in the basis.
    fn calibrated(&self, t: &Theta, z_b: f64, i: usize) -> Vector3<f64> {
        b_of(t) * (self.points[i] - Vector3::new(t[0], t[1], z_b))
    }

    fn residual(&self, t: &Theta, z_b: f64, i: usize) -> f64 {
        let c = self.calibrated(t, z_b, i);
        let d = &self.downs[i];
        (c - d * c.dot(d)).norm() - 1.0
    }

    /// Residuals and their Jacobian (central differences; `z_b` follows `t`) over `rows`.
    fn normal_equations(&self, t: &Theta, rows: &[usize]) -> (SMatrix<f64, P, P>, Theta, f64) {
        let z = self.z_b(t);
        let steps: [f64; P] = core::array::from_fn(|k| 1e-6 * (1.0 + t[k].abs()));
        let shifted: Vec<(Theta, f64, Theta, f64)> = (0..P)
            .map(|k| {
                let mut a = *t;
                a[k] += steps[k];
                let mut b = *t;
                b[k] -= steps[k];
                (a, self.z_b(&a), b, self.z_b(&b))
            })
            .collect();
        let mut jtj = SMatrix::<f64, P, P>::zeros();
        let mut jtr = Theta::zeros();
        let mut rss = 0.0;
        for &i in rows {
            let r = self.residual(t, z, i);
            let j = Theta::from_fn(|k, _| {
                let (a, za, b, zb) = &shifted[k];
                (self.residual(a, *za, i) - self.residual(b, *zb, i)) / (2.0 * steps[k])
            });
            jtj += j * j.transpose();
            jtr += j * r;
            rss += r * r;
        }
        // The prior on k, as residuals weighted against the data's noise.
        let w2 = self.prior_weight * self.prior_weight;
        for k in PRIOR {
            jtj[(k, k)] += w2;
            jtr[k] += w2 * t[k];
        }
        let y2 = self.yaw_weight * self.yaw_weight;
        jtj[(9, 9)] += y2;
        jtr[9] += y2 * t[9];
        (jtj, jtr, rss)
    }

    /// The cost: the residuals' squares and the prior's.
    fn rss(&self, t: &Theta, rows: &[usize]) -> f64 {
        let z = self.z_b(t);
        let prior = self.prior_weight * self.prior_weight * PRIOR.map(|k| t[k] * t[k]).sum::<f64>()
            + self.yaw_weight * self.yaw_weight * t[9] * t[9];
        rows.iter()
            .map(|&i| {
                let r = self.residual(t, z, i);
                r * r
            })
            .sum::<f64>()
            + prior
    }

    /// Gauss–Newton with Levenberg's damping from `start`: the parameters, their
    /// covariance and the RMS residual.
    fn refine(
        &self,
        start: Theta,
        rows: &[usize],
        iterations: usize,
    ) -> Option<(Theta, SMatrix<f64, P, P>, f64)> {
        let mut t = start;
        let mut lambda = 1e-4;
        let mut cost = self.rss(&t, rows);
        for _ in 0..iterations {
            let (jtj, jtr, _) = self.normal_equations(&t, rows);
            let mut improved = false;
            for _ in 0..8 {
                let mut a = jtj;
                for k in 0..P {
                    a[(k, k)] *= 1.0 + lambda;
                }
                let Some(step) = a.cholesky().map(|c| c.solve(&(-jtr))) else {
                    lambda *= 10.0;
                    continue;
                };
                let next = t + step;
                let next_cost = self.rss(&next, rows);
                if next_cost.is_finite() && next_cost <= cost && m2_of(&next).determinant() > 0.0 {
                    let small = step.norm() < 1e-12 * (1.0 + t.norm());
                    t = next;
                    cost = next_cost;
                    lambda = (lambda * 0.3).max(1e-12);
                    improved = !small;
                    break;
                }
                lambda *= 10.0;
            }
            if !improved {
                break;
            }
        }
        let (jtj, _, rss) = self.normal_equations(&t, rows);
        let dof = rows.len().saturating_sub(P).max(1) as f64;
        let covariance = jtj.try_inverse()? * (rss / dof);
        Some((t, covariance, sqrt(rss / rows.len() as f64)))
    }
}

/// The algebraic conic through the in-plane points, `A x² + B xy + C y² + D x + E y = 1`,
/// as a start: `(c, M₂)` with `|M₂(p − c)| ≈ 1`.
fn conic(points: &[Vector3<f64>]) -> Option<Theta> {
    let mut ata = SMatrix::<f64, 5, 5>::zeros();
    let mut atb = SVector::<f64, 5>::zeros();
    for p in points {
        let (x, y) = (p.x, p.y);
        let row = SVector::<f64, 5>::new(x * x, x * y, y * y, x, y);
        ata += row * row.transpose();
        atb += row;
    }
    let k = ata.cholesky()?.solve(&atb);
    let q = Matrix2::new(k[0], k[1] / 2.0, k[1] / 2.0, k[2]);
    let c = (q * 2.0).try_inverse()? * -Vector2::new(k[3], k[4]);
    let level = 1.0 + c.dot(&(q * c));
    let s = q / level;
    let det = s.determinant();
    if !(det > 0.0 && s[(0, 0)] > 0.0 && level > 0.0) {
        return None;
    }
    // √S for a 2×2 symmetric positive definite S: (S + √det·I) / √(tr S + 2√det).
    let root = (s + Matrix2::identity() * sqrt(det)) / sqrt(s.trace() + 2.0 * sqrt(det));
    Some(Theta::from_column_slice(&[
        c.x,
        c.y,
        root[(0, 0)],
        root[(0, 1)],
        root[(1, 1)],
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
    ]))
}

/// The level-turn calibration of `samples`, with each sample's down (unit, sensor axes;
/// `None` where the accelerometer gave none) when there is an accelerometer.
pub fn fit_planar(
    samples: &[Vector3<f64>],
    downs: Option<&[Option<Vector3<f64>>]>,
    options: &PlanarOptions,
) -> Result<PlanarFit, Error> {
    let n_samples = samples.len();
    if n_samples < MIN_SAMPLES {
        return Err(Error::TooFewSamples { needed: MIN_SAMPLES, got: n_samples });
    }
    if let Some(i) = samples.iter().position(|s| !s.iter().all(|v| v.is_finite())) {
        return Err(Error::NonFinite { index: i });
    }
    let mean = samples.iter().sum::<Vector3<f64>>() / n_samples as f64;
    let mut scatter = Matrix3::zeros();
    for s in samples {
        let d = s - mean;
        scatter += d * d.transpose();
    }
    let (values, vectors) = sym_eigen(&(scatter / n_samples as f64));
    // Each down, unit and finite, or none.
    let valid = |d: &Vector3<f64>| d.try_normalize(1e-12).filter(|u| u.iter().all(|v| v.is_finite()));
    // The turning axis: gravity's mean, else the data's thinnest direction, its sign that of
    // the sensor's axis nearest it (the sensor's z down, as in a north-east-down body frame).
    let gravity = downs.and_then(|d| {
        let sum: Vector3<f64> = d.iter().flatten().filter_map(valid).sum();
        sum.try_normalize(1e-9)
    });
    let smallest = (0..3).min_by(|&a, &b| values[a].total_cmp(&values[b])).unwrap_or(0);
    let n = gravity.unwrap_or_else(|| {
        let v = vectors.column(smallest).into_owned();
        let side = match options.down {
            Some(down) => v.dot(&down),
            None => v[v.iamax()],
        };
        if side < 0.0 {
            -v
        } else {
            v
        }
    });
    let basis = basis_of(&n);
    let in_plane = |d: &Vector3<f64>| {
        let b = basis.transpose() * d;
        b.x * b.x + b.y * b.y
    };
    let scale = sqrt(samples.iter().map(|s| in_plane(&(s - mean))).sum::<f64>() / n_samples as f64);
    if !(scale > 0.0) {
        return Err(Error::Identical);
    }
    let points: Vec<Vector3<f64>> = samples.iter().map(|s| basis.transpose() * (s - mean) / scale).collect();
    let downs_b: Vec<Vector3<f64>> = (0..n_samples)
        .map(|i| {
            downs
                .and_then(|d| d.get(i).copied().flatten())
                .and_then(|d| valid(&d))
                .map_or(Vector3::z(), |d| basis.transpose() * d)
        })
        .collect();
    let tilt_deg = match gravity {
        Some(_) => {
            let s: f64 = downs_b
                .iter()
                .map(|d| {
                    let a = libm::acos(d.z.clamp(-1.0, 1.0));
                    a * a
                })
                .sum();
            sqrt(s / n_samples as f64).to_degrees()
        }
        None => libm::atan(sqrt(values[smallest].max(0.0)) / scale).to_degrees(),
    };
    let tan_i = options.inclination_deg.map_or(0.0, |i| libm::tan(i.to_radians()));
    let mut frame = Frame { prior_weight: 0.0, yaw_weight: 1e6, points, downs: downs_b, tan_i };
    let start = conic(&frame.points).ok_or(Error::NotEllipse)?;
    let all: Vec<usize> = (0..n_samples).collect();
    // First without k and l (held at zero by a stiff prior), for the noise the prior is set
    // against.
    frame.prior_weight = 1e6;
    let (level, _, noise) = frame.refine(start, &all, options.iterations).ok_or(Error::NotEllipse)?;
    frame.prior_weight = noise.max(1e-6) / K_PRIOR;
    // The yaw, from the best of twelve starts: the tilts show it, a level turn does not
    // (an accelerometer's noise alone would pin it anywhere).
    let starts = if gravity.is_some() && tilt_deg >= MIN_TILT_DEG {
        frame.yaw_weight = noise.max(1e-6) / YAW_PRIOR;
        12
    } else {
        1
    };
    let level = (0..starts)
        .map(|k| {
            let mut t = level;
            // −180…150°: the prior on ρ is on its angle, not on a turn past it.
            t[9] = (k as f64 * 30.0 - 180.0).to_radians();
            t
        })
        .min_by(|a, b| frame.rss(a, &all).total_cmp(&frame.rss(b, &all)))
        .unwrap_or(level);
    let (theta, mut covariance, _) =
        frame.refine(level, &all, options.iterations).ok_or(Error::NotEllipse)?;
    let residual_rms = {
        let z = frame.z_b(&theta);
        sqrt(
            all.iter()
                .map(|&i| {
                    let r = frame.residual(&theta, z, i);
                    r * r
                })
                .sum::<f64>()
                / n_samples as f64,
        )
    };

    // The halves in time: their difference against what the covariance allows.
    let (first, second) = all.split_at(n_samples / 2);
    let mut halves_chi2 = 1.0;
    if first.len() >= MIN_SAMPLES && second.len() >= MIN_SAMPLES {
        if let (Some((a, ca, _)), Some((b, cb, _))) =
            (frame.refine(theta, first, options.iterations), frame.refine(theta, second, options.iterations))
        {
            if let Some(inv) = (ca + cb).try_inverse() {
                let d = a - b;
                let chi2 = (d.transpose() * inv * d)[(0, 0)] / P as f64;
                if chi2.is_finite() && chi2 > 1.0 {
                    halves_chi2 = chi2;
                    covariance *= chi2;
                }
            }
        }
    }

    let predicted_heading_error_deg = heading_error(&frame, &theta, &covariance);
    let (largest_gap_deg, turned_deg) = coverage(&frame, &theta);

    // Back to the sensor's axes: calibrated = U·B·Uᵀ·(h − offset) / scale.
    let z_b = frame.z_b(&theta);
    let b = b_of(&theta);
    // B = R·S: S = √(BᵀB) the calibration, R the tilt.
    let s = crate::math::sym_pow(&(b.transpose() * b), 0.5).ok_or(Error::NotEllipse)?;
    let r = b * s.try_inverse().ok_or(Error::NotEllipse)?;
    let tilt = basis * r * basis.transpose();
    // Its uncertainty: the rotation's covariance through its gradient in the parameters
    // (finite differences of the polar factor), about the plane's axes (the tilt) and the
    // turning axis (the yaw).
    let (tilt_sd, yaw_sd) = {
        let rotation_of = |t: &Theta| -> Option<Matrix3<f64>> {
            let b = b_of(t);
            Some(b * crate::math::sym_pow(&(b.transpose() * b), -0.5)?)
        };
        let mut g = SMatrix::<f64, 3, P>::zeros();
        for k in 0..P {
            let h = 1e-6 * (1.0 + theta[k].abs());
            let (mut up, mut down) = (theta, theta);
            up[k] += h;
            down[k] -= h;
            if let (Some(a), Some(b)) = (rotation_of(&up), rotation_of(&down)) {
                // The small rotation between the two, as a vector: the antisymmetric part.
                let d = a * b.transpose();
                let w =
                    Vector3::new(d[(2, 1)] - d[(1, 2)], d[(0, 2)] - d[(2, 0)], d[(1, 0)] - d[(0, 1)]) / 2.0;
                g.set_column(k, &(w / (2.0 * h)));
            }
        }
        let c = g * covariance * g.transpose();
        // A yaw held at zero is not known: 90° (a 95 % radius of 180°).
        let yaw = if starts > 1 { sqrt(c[(2, 2)].max(0.0)).to_degrees() } else { 90.0 };
        (sqrt((c[(0, 0)] + c[(1, 1)]).max(0.0)).to_degrees(), yaw)
    };
    let mut matrix = basis * s * basis.transpose() / scale;
    let offset = mean + basis * Vector3::new(theta[0], theta[1], z_b) * scale;
    // The calibrated magnitude: the horizontal field 1, the vertical tan I.
    let mut field = sqrt(1.0 + tan_i * tan_i);
    let det = cbrt(matrix.determinant());
    matrix /= det;
    field /= det;
    if let Some(f) = options.field {
        matrix *= f / field;
        field = f;
    }
    matrix = (matrix + matrix.transpose()) / 2.0;
    let calibration = Calibration::new(offset, matrix, field)?;
    Ok(PlanarFit {
        calibration,
        down: n,
        down_from_gravity: gravity.is_some(),
        tilt_deg,
        alignment: tilt,
        alignment_deg: rotation_angle_deg(&tilt),
        alignment_tilt_sd_deg: tilt_sd,
        alignment_yaw_sd_deg: yaw_sd,
        residual_rms,
        covariance,
        halves_chi2,
        predicted_heading_error_deg,
        largest_gap_deg,
        turned_deg,
        samples: n_samples,
    })
}

/// A rotation's angle, degrees.
fn rotation_angle_deg(r: &Matrix3<f64>) -> f64 {
    libm::acos(((r.trace() - 1.0) / 2.0).clamp(-1.0, 1.0)).to_degrees()
}

/// The heading, radians, of the level calibrated direction `psi` under `t` when the true
/// calibration is `truth` (with its offset along the axis `z_truth`), at a site of
/// `tan_i`.
fn heading_under(truth: &Theta, z_truth: f64, tan_i: f64, t: &Theta, z_t: f64, psi: f64) -> Option<f64> {
    let o = |t: &Theta, z: f64| Vector3::new(t[0], t[1], z);
    let p = o(truth, z_truth) + b_of(truth).try_inverse()? * Vector3::new(cos(psi), sin(psi), tan_i);
    let q = b_of(t) * (p - o(t, z_t));
    Some(libm::atan2(q.y, q.x))
}

/// RMS over level headings every [`BIN_DEG`] of the heading error `covariance` makes,
/// its constant part removed, degrees.
fn heading_error(frame: &Frame, theta: &Theta, covariance: &SMatrix<f64, P, P>) -> f64 {
    let z = frame.z_b(theta);
    let k = (360.0 / BIN_DEG) as usize;
    let step = 1e-6;
    let gradients: Vec<Theta> = (0..k)
        .map(|j| {
            let psi = (j as f64 * BIN_DEG).to_radians();
            Theta::from_fn(|p, _| {
                let mut up = *theta;
                up[p] += step;
                let mut down = *theta;
                down[p] -= step;
                let under = |t: &Theta| heading_under(theta, z, frame.tan_i, t, frame.z_b(t), psi);
                match (under(&up), under(&down)) {
                    (Some(a), Some(b)) => {
                        crate::heading::wrap_deg((a - b).to_degrees()).to_radians() / (2.0 * step)
                    }
                    _ => 0.0,
                }
            })
        })
        .collect();
    let mean = gradients.iter().sum::<Theta>() / k as f64;
    let sum: f64 = gradients
        .iter()
        .map(|g| {
            let g = g - mean;
            (g.transpose() * covariance * g)[(0, 0)].max(0.0)
        })
        .sum();
    sqrt(sum / k as f64).to_degrees()
}

/// The largest arc of calibrated heading without a sample, and the turning clockwise and
/// anticlockwise (degrees, about the basis's `n`).
fn coverage(frame: &Frame, t: &Theta) -> (f64, [f64; 2]) {
    let k = (360.0 / BIN_DEG) as usize;
    let mut filled = alloc::vec![false; k];
    let z = frame.z_b(t);
    // The turning is counted in steps of BIN_DEG from the last step's angle, so that the
    // noise's back and forth between samples does not add up.
    let mut anchor: Option<f64> = None;
    let mut turned = [0.0, 0.0];
    for i in 0..frame.points.len() {
        let c = frame.calibrated(t, z, i);
        let angle = libm::atan2(c.y, c.x).to_degrees();
        let bin = ((angle + 180.0) / BIN_DEG) as usize;
        filled[bin.min(k - 1)] = true;
        match anchor {
            Some(a) => {
                let d = crate::heading::wrap_deg(angle - a);
                if d.abs() >= BIN_DEG {
                    // The field turns against the sensor: with n down, an angle that shrinks
                    // about it is the sensor turning clockwise seen from above.
                    turned[usize::from(d > 0.0)] += d.abs();
                    anchor = Some(angle);
                }
            }
            None => anchor = Some(angle),
        }
    }
    let mut gap = 0;
    let mut run = 0;
    for j in 0..2 * k {
        if filled[j % k] {
            run = 0;
        } else {
            run += 1;
            gap = gap.max(run.min(k));
        }
    }
    (gap as f64 * BIN_DEG, turned)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Rotation3;

    /// Level turns of a distorted sensor, `turns` circles over `n` samples, tilted by
    /// `tilt` (roll, pitch, degrees), with the downs it would read.
    fn drive(
        n: usize,
        turns: f64,
        tilt: f64,
        w: &Matrix3<f64>,
        b: &Vector3<f64>,
    ) -> (Vec<Vector3<f64>>, Vec<Option<Vector3<f64>>>) {
        let i = 60f64.to_radians();
        // North, east, down.
        let field = Vector3::new(cos(i), 0.0, sin(i)) * 50.0;
        let mut readings = Vec::new();
        let mut downs = Vec::new();
        for k in 0..n {
            let f = k as f64 / n as f64;
            let yaw = turns * 2.0 * core::f64::consts::PI * f;
            let roll = tilt * sin(7.0 * f * core::f64::consts::TAU);
            let pitch = tilt * cos(5.0 * f * core::f64::consts::TAU);
            let to_world = Rotation3::from_euler_angles(roll.to_radians(), pitch.to_radians(), yaw);
            readings.push(w * (to_world.inverse() * field) + b);
            downs.push(Some(to_world.inverse() * Vector3::z()));
        }
        (readings, downs)
    }

    #[test]
    fn a_level_drive_recovers_the_in_plane_distortion_and_the_heading() {
        let w = Matrix3::new(1.08, 0.05, 0.0, 0.05, 0.93, 0.0, 0.0, 0.0, 1.0);
        let b = Vector3::new(12.0, -7.0, 3.0);
        let (readings, downs) = drive(720, 2.0, 3.0, &w, &b);
        let options = PlanarOptions { inclination_deg: Some(60.0), field: Some(50.0), ..Default::default() };
        let fit = fit_planar(&readings, Some(&downs), &options).unwrap();
        // The offsets come back, the vertical one through the site's inclination.
        assert!((fit.calibration.offset - b).norm() < 0.05, "offset {:?}", fit.calibration.offset);
        assert!(fit.down_from_gravity && (fit.down.z - 1.0).abs() < 1e-3);
        // Every calibrated reading's horizontal part, tilt-compensated, points where it should:
        // the heading error is nil.
        let i = 60f64.to_radians();
        let world = Vector3::new(cos(i), 0.0, sin(i)) * 50.0;
        for k in 0..36 {
            let yaw = (k * 10) as f64;
            let to_world = Rotation3::from_euler_angles(0.02, -0.03, yaw.to_radians());
            let raw = w * (to_world.inverse() * world) + b;
            let d = to_world.inverse() * Vector3::z();
            let h =
                crate::heading::heading(&d, &(fit.alignment * fit.calibration.apply(&raw)), &Vector3::x())
                    .unwrap();
            assert!(crate::heading::wrap_deg(h - yaw).abs() < 0.05, "yaw {yaw}: {h}");
        }
        assert!((fit.calibration.field - 50.0).abs() < 1e-9);
        assert!(fit.largest_gap_deg == 0.0 && fit.turned_deg[0] > 700.0 && fit.turned_deg[1] < 1.0);
        assert!(fit.predicted_heading_error_deg < 0.05);
    }

    #[test]
    fn a_half_turn_leaves_a_gap_and_a_larger_prediction() {
        let w = Matrix3::new(1.08, 0.05, 0.0, 0.05, 0.93, 0.0, 0.0, 0.0, 1.0);
        let b = Vector3::new(12.0, -7.0, 3.0);
        let (mut full, downs) = drive(400, 1.0, 0.0, &w, &b);
        let (mut half, half_downs) = drive(400, 0.5, 0.0, &w, &b);
        // Noise, the same on both.
        for (k, r) in full.iter_mut().chain(half.iter_mut()).enumerate() {
            *r += Vector3::new(sin(k as f64 * 1.7), cos(k as f64 * 2.3), sin(k as f64 * 0.9)) * 0.3;
        }
        let options = PlanarOptions::default();
        let f = fit_planar(&full, Some(&downs), &options).unwrap();
        let h = fit_planar(&half, Some(&half_downs), &options).unwrap();
        assert!(
            f.largest_gap_deg <= 10.0 && h.largest_gap_deg >= 150.0,
            "{} {}",
            f.largest_gap_deg,
            h.largest_gap_deg
        );
        assert!(h.predicted_heading_error_deg > 3.0 * f.predicted_heading_error_deg);
    }

    #[test]
    fn without_gravity_the_plane_is_the_datas() {
        let w = Matrix3::identity();
        let b = Vector3::new(1.0, 2.0, 3.0);
        let (readings, _) = drive(200, 1.0, 0.0, &w, &b);
        let fit = fit_planar(&readings, None, &PlanarOptions::default()).unwrap();
        assert!(!fit.down_from_gravity && fit.down.z.abs() > 0.999);
        assert!(matches!(
            fit_planar(&readings[..5], None, &PlanarOptions::default()),
            Err(Error::TooFewSamples { .. })
        ));
    }
}
