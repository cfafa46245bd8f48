//! Orientation-aided calibration: when the sensor's orientation is known at every sample
//! (motion capture, a turntable, a trusted AHRS), the readings need no sphere.
//!
//! The model (the paper's eq. 1 with the orientation known, and a linear field gradient):
//!
//! `mᵢ = b + M·Rᵢᵀ·(h + G·(pᵢ − p̄))`
//!
//! with `Rᵢ` the rotation from the sensor's frame to the world's, `h` the world's field
//! (unit length: its size is in `M`), `M` the sensor's gains, soft iron and mounting
//! rotation together, `b` the offset, and `G` a symmetric, trace-free gradient (a field
//! without curl or divergence), in fractions of the field per metre, at positions `pᵢ`.
//!
//! Without the gradient the model is linear in `b` and `C = vec(M)·hᵀ` over the regressors
//! `[1, vec(Rᵢᵀ)]`: a linear least-squares fit, then the rank-one factor of `C`, starts a
//! Gauss–Newton refinement of every parameter, the gradient's five among them (Levenberg's
//! damping takes care of the scale shared by `M` and `h`, which is fixed by `|h| = 1` after
//! every step). The calibration is `M⁻¹ = U·P` split into its rotation `U` (the mounting:
//! the magnetometer's axes in the reference's sensor frame) and its symmetric positive
//! definite part `P`, which is what `calibrated = matrix · (raw − offset)` needs.

use crate::math::{cbrt, sqrt};
use crate::{Calibration, Error};
use alloc::vec::Vec;
use nalgebra::{Matrix3, SMatrix, SVector, UnitQuaternion, Vector3};

/// Parameters: offset 3, M 9 (rows), h 3, gradient 5.
const P: usize = 20;

/// How to fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrientedOptions {
    /// Fit a linear field gradient too (needs positions).
    pub gradient: bool,
    /// Gauss–Newton iterations at most.
    pub iterations: usize,
}

impl Default for OrientedOptions {
    fn default() -> Self {
        OrientedOptions { gradient: true, iterations: 30 }
    }
}

/// One sample's reference: the sensor's orientation (sensor frame → world frame) and,
/// when known, its position in metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reference {
    /// Sensor frame to world frame.
    pub rotation: UnitQuaternion<f64>,
    /// Position, metres (world frame).
    pub position: Option<Vector3<f64>>,
}

/// An orientation-aided calibration.
#[derive(Debug, Clone, PartialEq)]
pub struct OrientedFit {
    /// `calibrated = matrix · (raw − offset)`, `matrix` symmetric positive definite with
    /// determinant 1, `field` the calibrated magnitude at the mean position.
    pub calibration: Calibration,
    /// The rotation from the magnetometer's (calibrated) axes to the reference's sensor
    /// frame: the mounting, which no ellipsoid fit can see.
    pub alignment: UnitQuaternion<f64>,
    /// The world's field at the mean position, input units, world frame.
    pub field_world: Vector3<f64>,
    /// The field's gradient, input units per metre (world frame), when fitted.
    pub gradient: Option<Matrix3<f64>>,
    /// RMS of the vector residual `|mᵢ − model|`, input units.
    pub residual_rms: f64,
    /// Samples fitted.
    pub samples: usize,
}

/// The symmetric trace-free basis of the gradient.
fn gradient_basis() -> [Matrix3<f64>; 5] {
    let s = |i: usize, j: usize| {
        let mut m = Matrix3::zeros();
        m[(i, j)] = 1.0;
        m[(j, i)] = 1.0;
        m
    };
    [
        Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, 0.0)),
        Matrix3::from_diagonal(&Vector3::new(0.0, 1.0, -1.0)),
        s(0, 1),
        s(0, 2),
        s(1, 2),
    ]
}

/// The gradient of the five coordinates `g` in [`gradient_basis`].
fn gradient_of(g: &[f64; 5]) -> Matrix3<f64> {
    gradient_basis().iter().zip(g).fold(Matrix3::zeros(), |a, (b, x)| a + b * *x)
}

/// Fit `samples[i]` (raw readings) to `references[i]`.
///
/// ```
/// use magfit::fit::oriented::{fit_oriented, OrientedOptions, Reference};
/// use nalgebra::{Matrix3, UnitQuaternion, Vector3};
///
/// // A sensor with soft iron and an offset, turned to 300 known orientations.
/// let soft = Matrix3::new(1.1, 0.05, 0.0, 0.05, 0.95, 0.02, 0.0, 0.02, 1.0);
/// let (b, h) = (Vector3::new(3.0, -2.0, 1.0), Vector3::new(20.0, 0.0, -40.0));
/// let refs: Vec<Reference> = (0..300).map(|i| {
///     let q = UnitQuaternion::from_euler_angles(i as f64 * 0.7, i as f64 * 0.31, i as f64 * 0.13);
///     Reference { rotation: q, position: None }
/// }).collect();
/// let samples: Vec<_> = refs.iter().map(|r| b + soft * (r.rotation.inverse() * h)).collect();
/// let fitted = fit_oriented(&samples, &refs, &OrientedOptions { gradient: false, ..Default::default() })?;
/// assert!((fitted.calibration.offset - b).norm() < 1e-8);
/// assert!(fitted.residual_rms < 1e-8);
/// // The field's direction in the world; its size is the calibrated magnitude
/// // (`matrix` has determinant 1).
/// assert!(fitted.field_world.angle(&h) < 1e-9);
/// assert!((fitted.calibration.field - h.norm() * soft.determinant().cbrt()).abs() < 1e-8);
/// assert!(fitted.alignment.angle() < 1e-9);
/// # Ok::<(), magfit::Error>(())
/// ```
pub fn fit_oriented(
    samples: &[Vector3<f64>],
    references: &[Reference],
    options: &OrientedOptions,
) -> Result<OrientedFit, Error> {
    let n = samples.len().min(references.len());
    let needed = if options.gradient { P } else { 15 };
    if n < needed {
        return Err(Error::Unreferenced { paired: n });
    }
    if let Some(index) = samples[..n].iter().position(|s| !s.iter().all(|v| v.is_finite())) {
        return Err(Error::NonFinite { index });
    }
    let (b, m, h) = linear_start(&samples[..n], &references[..n])?;
    let gradient = options.gradient && references[..n].iter().all(|r| r.position.is_some());
    let centre = if gradient {
        references[..n].iter().filter_map(|r| r.position).fold(Vector3::zeros(), |a, p| a + p) / n as f64
    } else {
        Vector3::zeros()
    };
    let mut theta = pack(&b, &m, &h, &[0.0; 5]);
    let mut cost = cost_of(&theta, &samples[..n], &references[..n], &centre, gradient);
    let mut lambda = 1e-6;
    for _ in 0..options.iterations {
        let (jtj, jtr) = normal_equations(&theta, &samples[..n], &references[..n], &centre, gradient);
        let mut improved = false;
        for _ in 0..12 {
            let mut a = jtj;
            for k in 0..P {
                a[(k, k)] += lambda * jtj[(k, k)].max(1e-12);
            }
            if !gradient {
                for k in 15..P {
                    a[(k, k)] = 1.0;
                }
            }
            let Some(step) = a.cholesky().map(|c| c.solve(&jtr)) else {
                lambda *= 10.0;
                continue;
            };
            let candidate = normalise(&(theta + step));
            let c = cost_of(&candidate, &samples[..n], &references[..n], &centre, gradient);
            if c <= cost {
                let settled = cost - c <= 1e-12 * cost.max(f64::MIN_POSITIVE);
                theta = candidate;
                cost = c;
                lambda = (lambda / 10.0).max(1e-12);
                improved = !settled;
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    let (b, m, h, g) = unpack(&theta);
    let m_inv = m.try_inverse().ok_or(Error::ReferenceUndetermined)?;
    let (rotation, symmetric) = polar(&m_inv).ok_or(Error::ReferenceUndetermined)?;
    let det = symmetric.determinant();
    if !(det > 0.0) {
        return Err(Error::ReferenceUndetermined);
    }
    let k = cbrt(det);
    let field = 1.0 / k;
    let gradient_matrix = gradient.then(|| gradient_of(&g) * field);
    Ok(OrientedFit {
        calibration: Calibration { offset: b, matrix: symmetric / k, field },
        alignment: UnitQuaternion::from_matrix(&rotation),
        field_world: h * field,
        gradient: gradient_matrix,
        residual_rms: sqrt(cost / n as f64),
        samples: n,
    })
}

/// The offset, `M` and `h` the refinement starts from.
type Start = (Vector3<f64>, Matrix3<f64>, Vector3<f64>);

/// The linear least-squares fit of `mᵢ = b + C·vec(Rᵢᵀ)`, and `C`'s rank-one factor
/// `vec(M)·hᵀ` with `|h| = 1` and `det M > 0`. Also the cheap residual the lag search
/// minimises ([`linear_residual`]).
pub(super) fn linear_start(samples: &[Vector3<f64>], references: &[Reference]) -> Result<Start, Error> {
    let (coefficients, _) = linear_solve(samples, references).ok_or(Error::ReferenceUndetermined)?;
    // Q[(a, j), k] = M[a, j]·h[k]: C's row a holds the 9 regressors of vec(Rᵀ) in row-major
    // order (j, k).
    let q = SMatrix::<f64, 9, 3>::from_fn(|r, k| coefficients[(1 + 3 * (r % 3) + k, r / 3)]);
    let svd = q.svd(true, true);
    let (u, v) = (svd.u.ok_or(Error::ReferenceUndetermined)?, svd.v_t.ok_or(Error::ReferenceUndetermined)?);
    let i = svd.singular_values.imax();
    let sigma = svd.singular_values[i];
    let mut h: Vector3<f64> = v.row(i).transpose();
    let mut m = Matrix3::from_fn(|a, j| u[(3 * a + j, i)] * sigma);
    if m.determinant() < 0.0 {
        h = -h;
        m = -m;
    }
    let b = Vector3::new(coefficients[(0, 0)], coefficients[(0, 1)], coefficients[(0, 2)]);
    Ok((b, m, h))
}

/// Regressors `[1, vec(Rᵀ)]` (row-major) of one reference.
fn regressors(r: &Reference) -> SVector<f64, 10> {
    let rt = r.rotation.to_rotation_matrix().into_inner().transpose();
    let mut x = SVector::<f64, 10>::zeros();
    x[0] = 1.0;
    for j in 0..3 {
        for k in 0..3 {
            x[1 + 3 * j + k] = rt[(j, k)];
        }
    }
    x
}

/// The linear fit's coefficients (10 × 3: one column per axis) and its residual sum of
/// squares, or `None` when the orientations do not determine it.
fn linear_solve(samples: &[Vector3<f64>], references: &[Reference]) -> Option<(SMatrix<f64, 10, 3>, f64)> {
    let mut xtx = SMatrix::<f64, 10, 10>::zeros();
    let mut xty = SMatrix::<f64, 10, 3>::zeros();
    let mut yty = 0.0;
    for (m, r) in samples.iter().zip(references) {
        let x = regressors(r);
        xtx += x * x.transpose();
        xty += x * m.transpose();
        yty += m.norm_squared();
    }
    let solved = xtx.cholesky()?.solve(&xty);
    let rss = yty - (xty.transpose() * solved).trace();
    Some((solved, rss.max(0.0)))
}

/// The RMS vector residual of the linear fit (no gradient, `C` not factored), input units:
/// what a search over the lag between the readings and the references minimises.
pub fn linear_residual(samples: &[Vector3<f64>], references: &[Reference]) -> Option<f64> {
    let n = samples.len().min(references.len());
    if n < 10 {
        return None;
    }
    linear_solve(&samples[..n], &references[..n]).map(|(_, rss)| sqrt(rss / n as f64))
}

fn pack(b: &Vector3<f64>, m: &Matrix3<f64>, h: &Vector3<f64>, g: &[f64; 5]) -> SVector<f64, P> {
    let mut t = SVector::<f64, P>::zeros();
    t.fixed_rows_mut::<3>(0).copy_from(b);
    for a in 0..3 {
        for j in 0..3 {
            t[3 + 3 * a + j] = m[(a, j)];
        }
    }
    t.fixed_rows_mut::<3>(12).copy_from(h);
    for l in 0..5 {
        t[15 + l] = g[l];
    }
    t
}

fn unpack(t: &SVector<f64, P>) -> (Vector3<f64>, Matrix3<f64>, Vector3<f64>, [f64; 5]) {
    let b = t.fixed_rows::<3>(0).into_owned();
    let m = Matrix3::from_fn(|a, j| t[3 + 3 * a + j]);
    let h = t.fixed_rows::<3>(12).into_owned();
    (b, m, h, core::array::from_fn(|l| t[15 + l]))
}

/// The same model with `|h| = 1`: `M·(h + G·d) = (M·|h|)·(h/|h| + G/|h|·d)`.
fn normalise(t: &SVector<f64, P>) -> SVector<f64, P> {
    let (b, m, h, g) = unpack(t);
    let s = h.norm();
    if !(s > 0.0) {
        return *t;
    }
    pack(&b, &(m * s), &(h / s), &g.map(|x| x / s))
}

/// The world field the sensor sees at reference `r`, in the sensor frame: `Rᵀ(h + G·d)`.
fn seen(
    h: &Vector3<f64>,
    g: &Matrix3<f64>,
    r: &Reference,
    centre: &Vector3<f64>,
    gradient: bool,
) -> (Vector3<f64>, Vector3<f64>) {
    let d = match (gradient, r.position) {
        (true, Some(p)) => p - centre,
        _ => Vector3::zeros(),
    };
    (r.rotation.inverse() * (h + g * d), d)
}

fn cost_of(
    t: &SVector<f64, P>,
    samples: &[Vector3<f64>],
    references: &[Reference],
    centre: &Vector3<f64>,
    gradient: bool,
) -> f64 {
    let (b, m, h, g) = unpack(t);
    let gm = gradient_of(&g);
    samples
        .iter()
        .zip(references)
        .map(|(x, r)| (x - b - m * seen(&h, &gm, r, centre, gradient).0).norm_squared())
        .sum()
}

/// `JᵀJ` and `Jᵀr` of the model at `t`.
fn normal_equations(
    t: &SVector<f64, P>,
    samples: &[Vector3<f64>],
    references: &[Reference],
    centre: &Vector3<f64>,
    gradient: bool,
) -> (SMatrix<f64, P, P>, SVector<f64, P>) {
    let (b, m, h, g) = unpack(t);
    let basis = gradient_basis();
    let gm = gradient_of(&g);
    let mut jtj = SMatrix::<f64, P, P>::zeros();
    let mut jtr = SVector::<f64, P>::zeros();
    for (x, r) in samples.iter().zip(references) {
        let (v, d) = seen(&h, &gm, r, centre, gradient);
        let residual = x - b - m * v;
        let mrt = m * r.rotation.inverse().to_rotation_matrix().into_inner();
        let mut j = SMatrix::<f64, 3, P>::zeros();
        j.fixed_view_mut::<3, 3>(0, 0).copy_from(&Matrix3::identity());
        for a in 0..3 {
            for k in 0..3 {
                j[(a, 3 + 3 * a + k)] = v[k];
            }
        }
        j.fixed_view_mut::<3, 3>(0, 12).copy_from(&mrt);
        if gradient {
            for (l, bl) in basis.iter().enumerate() {
                j.set_column(15 + l, &(mrt * (bl * d)));
            }
        }
        jtj += j.transpose() * j;
        jtr += j.transpose() * residual;
    }
    (jtj, jtr)
}

/// `A = U·P`: the rotation `U` and the symmetric positive definite `P`, by the SVD.
pub(super) fn polar(a: &Matrix3<f64>) -> Option<(Matrix3<f64>, Matrix3<f64>)> {
    let svd = a.svd(true, true);
    let (u, v_t) = (svd.u?, svd.v_t?);
    let rotation = u * v_t;
    if rotation.determinant() < 0.0 {
        return None;
    }
    let symmetric = v_t.transpose() * Matrix3::from_diagonal(&svd.singular_values) * v_t;
    Some((rotation, 0.5 * (symmetric + symmetric.transpose())))
}

/// The orientation at time `t` of references sampled at `times` (ascending), by spherical
/// interpolation between the two around it; `None` outside them or where one is missing.
pub fn rotation_at(
    times: &[f64],
    rotations: &[Option<UnitQuaternion<f64>>],
    t: f64,
) -> Option<UnitQuaternion<f64>> {
    let k = times.partition_point(|&s| s <= t);
    if k == 0 || k >= times.len() {
        return None;
    }
    let (t0, t1) = (times[k - 1], times[k]);
    let (q0, q1) = (rotations[k - 1]?, rotations[k]?);
    let span = t1 - t0;
    if !(span > 0.0) {
        return Some(q0);
    }
    q0.try_slerp(&q1, (t - t0) / span, 1e-9).or(Some(q0))
}

/// Readings paired with the references at `t − lag` (the readings lag the references by
/// `lag` seconds): only fresh readings (a reading equal to the one before is a repeat of a
/// sensor that had no new value) of the rows `keep` allows. Returns the readings, their
/// references and their row numbers.
pub fn pair(
    times: &[f64],
    readings: &[Vector3<f64>],
    rotations: &[Option<UnitQuaternion<f64>>],
    positions: Option<&[Option<Vector3<f64>>]>,
    keep: &dyn Fn(usize) -> bool,
    lag: f64,
) -> (Vec<Vector3<f64>>, Vec<Reference>, Vec<usize>) {
    let mut out = (Vec::new(), Vec::new(), Vec::new());
    for i in 0..readings.len().min(times.len()) {
        if (i > 0 && readings[i] == readings[i - 1]) || !keep(i) {
            continue;
        }
        let t = times[i] - lag;
        let Some(rotation) = rotation_at(times, rotations, t) else { continue };
        let position = match positions {
            Some(p) => match position_at(times, p, t) {
                Some(p) => Some(p),
                None => continue,
            },
            None => None,
        };
        out.0.push(readings[i]);
        out.1.push(Reference { rotation, position });
        out.2.push(i);
    }
    out
}

fn position_at(times: &[f64], positions: &[Option<Vector3<f64>>], t: f64) -> Option<Vector3<f64>> {
    let k = times.partition_point(|&s| s <= t);
    if k == 0 || k >= times.len() {
        return None;
    }
    let (p0, p1) = (positions[k - 1]?, positions[k]?);
    let span = times[k] - times[k - 1];
    let f = if span > 0.0 { (t - times[k - 1]) / span } else { 0.0 };
    Some(p0 + (p1 - p0) * f)
}

/// The lag (seconds, within `range`) at which the readings best follow the references:
/// the linear fit's residual over a grid of 0.5 ms, then a parabola through the best three.
pub fn find_lag(
    times: &[f64],
    readings: &[Vector3<f64>],
    rotations: &[Option<UnitQuaternion<f64>>],
    keep: &dyn Fn(usize) -> bool,
    range: (f64, f64),
) -> Option<f64> {
    let step = 0.0005;
    let count = libm::round((range.1 - range.0) / step).max(0.0) as usize + 1;
    let residual = |lag: f64| {
        let (m, r, _) = pair(times, readings, rotations, None, keep, lag);
        linear_residual(&m, &r)
    };
    let scores: Vec<(f64, f64)> = (0..count)
        .filter_map(|k| residual(range.0 + k as f64 * step).map(|e| (range.0 + k as f64 * step, e)))
        .collect();
    let best = (0..scores.len()).min_by(|&a, &b| scores[a].1.total_cmp(&scores[b].1))?;
    if best == 0 || best + 1 == scores.len() {
        return Some(scores[best].0);
    }
    let (y0, y1, y2) = (scores[best - 1].1, scores[best].1, scores[best + 1].1);
    let curvature = y0 - 2.0 * y1 + y2;
    let shift = if curvature > 0.0 { 0.5 * (y0 - y2) / curvature } else { 0.0 };
    Some(scores[best].0 + shift.clamp(-1.0, 1.0) * step)
}

/// A recording with a reference orientation: the time of each row (seconds), the raw
/// readings, the orientation (sensor → world; `None` where the reference was lost), the
/// positions (metres) when known, and which rows to use.
pub struct Recording<'a> {
    /// Seconds, ascending.
    pub times: &'a [f64],
    /// Raw readings, one per row.
    pub readings: &'a [Vector3<f64>],
    /// Sensor frame → world frame, one per row.
    pub rotations: &'a [Option<UnitQuaternion<f64>>],
    /// Metres, one per row.
    pub positions: Option<&'a [Option<Vector3<f64>>]>,
    /// Whether row `i` is to be used (the movement phase, say).
    pub keep: &'a dyn Fn(usize) -> bool,
}

/// An orientation-aided calibration of a recording, and how the rows were paired.
#[derive(Debug, Clone, PartialEq)]
pub struct OrientedRecording {
    /// The calibration.
    pub fit: OrientedFit,
    /// The readings' lag behind the reference, seconds.
    pub lag: f64,
    /// Whether the lag was found (else given).
    pub lag_found: bool,
    /// The rows fitted (fresh readings with a reference).
    pub rows: Vec<usize>,
}

/// The lags searched when none is given: readings up to 50 ms behind the reference, or
/// 10 ms ahead of it.
pub const LAG_RANGE: (f64, f64) = (-0.010, 0.050);

/// Calibrate `recording` against its reference orientation: the lag found (within
/// [`LAG_RANGE`]) unless given, fresh readings paired with the reference at `t − lag`, then
/// [`fit_oriented`].
pub fn fit_recording(
    recording: &Recording<'_>,
    lag: Option<f64>,
    options: &OrientedOptions,
) -> Result<OrientedRecording, Error> {
    let (lag, lag_found) = match lag {
        Some(l) => (l, false),
        None => {
            let found =
                find_lag(recording.times, recording.readings, recording.rotations, recording.keep, LAG_RANGE)
                    .ok_or(Error::Unreferenced { paired: 0 })?;
            (found, true)
        }
    };
    let positions = if options.gradient { recording.positions } else { None };
    let (samples, references, rows) =
        pair(recording.times, recording.readings, recording.rotations, positions, recording.keep, lag);
    let fit = fit_oriented(&samples, &references, options)?;
    Ok(OrientedRecording { fit, lag, lag_found, rows })
}
