//! Gyroscope-aided calibration: the calibrated field must turn, from sample to sample,
//! as the gyroscope says the sensor turned.
//!
//! The orientation-aided model ([`super::oriented`]) with the rotations integrated from
//! the gyroscope, `Ṙ = R·[ω]×` (sensor frame → the frame of the first sample). Integrated
//! rotations drift (a bias of 0.01 rad/s is 6° a minute), so the world's field is not one
//! vector but one per segment of [`GyroOptions::segment`] seconds:
//!
//! `mᵢ = b + M·Rᵢᵀ·h_s(i)`
//!
//! Within a segment the drift is a fraction of a degree; across segments only `b` and `M`
//! are shared. The free `h_s` also absorbs what a magnitude-only fit cannot tell from soft
//! iron: a field that differs from place to place (a lab's gradient, a table the sensor
//! rested on) changes `h_s` between segments, not `M`. A segment in which the sensor
//! rests fits any `h_s` and so pulls nothing.
//!
//! Solved by alternating least squares from the linear orientation-aided start: each
//! `h_s` given `b, M` (a 3 × 3 solve per segment), then `b, M` given every `h_s` (one
//! linear regression). The readings' lag behind the gyroscope is the one whose fit leaves
//! the least residual (a grid of 5 ms over −10…50 ms, then golden sections to 0.1 ms).
//!
//! The alternating fit is finished by Levenberg–Marquardt on the cost with every `h_s`
//! profiled out (variable projection), whose normal equations also give the error
//! predicted: the covariance of `b, M` (independent noise, and sandwiches with segments and
//! with groups of segments as clusters, the largest), mapped to ε.
//!
//! On BROAD's nine rotation trials (`magfit evaluate --reference`) the movement phases
//! calibrate 0.15–0.76 % from the optical truth, where the magnitude-only fit of the same
//! samples is 0.40–4.82 % off; the whole files, rests included, 0.14–1.19 % against
//! 1.44–16.3 % (docs/truth.md).

use super::oriented::{self, Reference};
use crate::math::{cbrt, sqrt};
use crate::{Calibration, Distortion, Error};
use alloc::vec::Vec;
use nalgebra::{Matrix3, SMatrix, SVector, UnitQuaternion, Vector3};

/// How to fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GyroOptions {
    /// Seconds of each segment with a field of its own (default 2).
    pub segment: f64,
    /// The readings' lag behind the gyroscope, seconds (`None`: found).
    pub lag: Option<f64>,
    /// Alternating iterations at most, per lag.
    pub iterations: usize,
    /// Predict the error (from the covariance of the calibration and the lag).
    pub predict: bool,
}

impl Default for GyroOptions {
    fn default() -> Self {
        GyroOptions { segment: 2.0, lag: None, iterations: 200, predict: true }
    }
}

/// A gyroscope-aided calibration.
#[derive(Debug, Clone, PartialEq)]
pub struct GyroFit {
    /// `calibrated = matrix · (raw − offset)`, determinant 1; `field` the calibrated
    /// magnitude (the segments' mean).
    pub calibration: Calibration,
    /// The rotation from the magnetometer's calibrated axes to the gyroscope's.
    pub alignment: UnitQuaternion<f64>,
    /// RMS of the vector residual, input units.
    pub residual_rms: f64,
    /// The readings' lag behind the gyroscope, seconds.
    pub lag: f64,
    /// The gyroscope's bias taken out (rad/s), from the still stretches; `None` when the
    /// sensor was never still (none taken out).
    pub gyro_bias: Option<Vector3<f64>>,
    /// Segments fitted.
    pub segments: usize,
    /// Readings fitted.
    pub samples: usize,
    /// The ε predicted (when asked for and there are enough segments).
    pub predicted_error: Option<f64>,
    /// The spread of the segments' field strengths (RMS about their mean, a fraction): a
    /// field that differs from place to place, seen without a sphere.
    pub field_spread: f64,
}

/// A recording with a gyroscope: time (seconds, ascending), raw readings, angular rate
/// (rad/s, the sensor's frame), one of each per row, and which rows to use.
pub struct Motion<'a> {
    /// Seconds, ascending.
    pub times: &'a [f64],
    /// Raw magnetometer readings.
    pub readings: &'a [Vector3<f64>],
    /// Angular rate, rad/s.
    pub gyro: &'a [Vector3<f64>],
    /// Whether row `i` is to be used.
    pub keep: &'a dyn Fn(usize) -> bool,
}

/// Rows closer than this to one another in time are not integrated over (a repeated
/// time stamp); a gap longer than [`MAX_STEP`] starts a new segment.
const MAX_STEP: f64 = 0.25;
/// A still stretch: this long (seconds), …
pub const STILL_SECONDS: f64 = 0.5;
/// … the rate's spread per axis below this (rad/s), …
pub const STILL_SPREAD: f64 = 0.02;
/// … and its mean below this (rad/s).
pub const STILL_RATE: f64 = 0.1;
/// The segments must turn through this much together, radians (90°).
const MIN_TURNED: f64 = core::f64::consts::FRAC_PI_2;
/// The lag search's grid, seconds, and the alternating iterations per lag tried.
const LAG_GRID: f64 = 0.005;
const LAG_ITERATIONS: usize = 40;
/// Contiguous groups of segments for the prediction's second sandwich, and the fewest
/// segments a prediction is made from.
const GROUPS: usize = 8;
const MIN_PREDICT_SEGMENTS: usize = 4;
/// Levenberg–Marquardt iterations after the alternating ones.
const REFINE_ITERATIONS: usize = 20;

/// The rows of the still stretches (see [`STILL_SECONDS`]): each half second whose rate
/// spreads by less than [`STILL_SPREAD`] per axis about a mean below [`STILL_RATE`].
pub fn still_rows(times: &[f64], gyro: &[Vector3<f64>]) -> Vec<bool> {
    let n = times.len().min(gyro.len());
    let mut still = alloc::vec![false; n];
    let mut start = 0;
    while start < n {
        let mut end = start;
        while end < n && times[end] - times[start] < STILL_SECONDS {
            end += 1;
        }
        // Always on by one row (a time that is not a number ends no stretch).
        let end = end.max(start + 1);
        let k = (end - start) as f64;
        let mean = gyro[start..end].iter().fold(Vector3::zeros(), |a, w| a + w) / k;
        let spread = gyro[start..end].iter().fold(Vector3::zeros(), |a, w| {
            let d = w - mean;
            a + d.component_mul(&d)
        }) / k;
        if end - start >= 3 && spread.iter().all(|&v| sqrt(v) < STILL_SPREAD) && mean.norm() < STILL_RATE {
            still[start..end].iter_mut().for_each(|s| *s = true);
        }
        start = end;
    }
    still
}

/// The gyroscope's bias: its mean rate over the still stretches ([`still_rows`]), or
/// `None` when the sensor was never still.
pub fn gyro_bias(times: &[f64], gyro: &[Vector3<f64>]) -> Option<Vector3<f64>> {
    bias_over(gyro, &still_rows(times, gyro))
}

/// The mean rate over the rows `still` marks.
fn bias_over(gyro: &[Vector3<f64>], still: &[bool]) -> Option<Vector3<f64>> {
    let (sum, count) = gyro
        .iter()
        .zip(still)
        .filter(|(_, &s)| s)
        .fold((Vector3::zeros(), 0usize), |(a, c), (w, _)| (a + w, c + 1));
    (count > 0).then(|| sum / count as f64)
}

/// The rotation of each row's sensor frame into the first row's, integrated from the rate
/// (bias removed) by the midpoint rule.
pub fn integrate(times: &[f64], gyro: &[Vector3<f64>], bias: &Vector3<f64>) -> Vec<UnitQuaternion<f64>> {
    let n = times.len().min(gyro.len());
    let mut out = Vec::with_capacity(n);
    let mut q = UnitQuaternion::identity();
    for i in 0..n {
        if i > 0 {
            let dt = times[i] - times[i - 1];
            if dt > 0.0 && dt <= MAX_STEP {
                let w = 0.5 * (gyro[i] + gyro[i - 1]) - bias;
                q *= UnitQuaternion::from_scaled_axis(w * dt);
            }
        }
        out.push(q);
    }
    out
}

/// One reading paired with the integrated rotation at its time less the lag.
struct Paired {
    reading: Vector3<f64>,
    /// `Rᵀ` (world → sensor).
    rt: Matrix3<f64>,
    /// Angular rate there, bias removed (for the model's change with the lag).
    rate: Vector3<f64>,
    segment: usize,
}

/// Calibrate `motion` with the gyroscope, starting from `start` (a blind fit of the same
/// readings, which only sets the scale when the linear start fails).
///
/// ```
/// use magfit::fit::gyro::{fit_gyro, GyroOptions, Motion};
/// use magfit::Calibration;
/// use nalgebra::{Matrix3, UnitQuaternion, Vector3};
///
/// // A sensor with soft iron turned about changing axes at 100 Hz; its gyroscope has a bias.
/// let soft = Matrix3::new(1.08, 0.04, 0.0, 0.04, 0.94, 0.02, 0.0, 0.02, 1.0);
/// let (b, h) = (Vector3::new(5.0, -3.0, 2.0), Vector3::new(20.0, 0.0, -40.0));
/// let bias = Vector3::new(0.01, -0.02, 0.005);
/// let times: Vec<f64> = (0..3000).map(|i| i as f64 * 0.01).collect();
/// let rate = |t: f64| if t < 1.0 { Vector3::zeros() }
///     else { Vector3::new((0.7 * t).sin(), (0.43 * t).cos(), 0.6 * (0.29 * t).sin()) * 2.0 };
/// let gyro: Vec<Vector3<f64>> = times.iter().map(|&t| rate(t) + bias).collect();
/// let truth = magfit::fit::gyro::integrate(&times, &times.iter().map(|&t| rate(t)).collect::<Vec<_>>(), &Vector3::zeros());
/// let readings: Vec<Vector3<f64>> = truth.iter().map(|q| b + soft * (q.inverse() * h)).collect();
/// let start = Calibration::new(Vector3::zeros(), Matrix3::identity(), 45.0).unwrap();
/// let motion = Motion { times: &times, readings: &readings, gyro: &gyro, keep: &|_| true };
/// let fitted = fit_gyro(&motion, &start, &GyroOptions { lag: Some(0.0), ..GyroOptions::default() })?;
/// let k = soft.determinant().cbrt();
/// let distortion = magfit::Distortion::undone_by(&Calibration::new(b, soft.try_inverse().unwrap() * k, h.norm() * k).unwrap());
/// assert!(magfit::vector_error(&fitted.calibration, &distortion) < 2e-3);
/// assert!((fitted.gyro_bias.unwrap() - bias).norm() < 1e-6);
/// # Ok::<(), magfit::Error>(())
/// ```
pub fn fit_gyro(motion: &Motion<'_>, start: &Calibration, options: &GyroOptions) -> Result<GyroFit, Error> {
    let n = motion.times.len().min(motion.readings.len()).min(motion.gyro.len());
    let finite = |i: usize| {
        motion.readings[i].iter().all(|v| v.is_finite())
            && motion.gyro[i].iter().all(|v| v.is_finite())
            && motion.times[i].is_finite()
    };
    if let Some(index) = (0..n).find(|&i| !finite(i)) {
        return Err(Error::NonFinite { index });
    }
    let still = still_rows(&motion.times[..n], &motion.gyro[..n]);
    let bias = bias_over(&motion.gyro[..n], &still);
    // A still stretch fits any field and so tells nothing; left in a segment that also
    // turns, a rest in a different field would pull it.
    let moving = |i: usize| !still[i] && (motion.keep)(i);
    let motion = &Motion { keep: &moving, ..*motion };
    let zero = Vector3::zeros();
    let rotations = integrate(&motion.times[..n], &motion.gyro[..n], bias.as_ref().unwrap_or(&zero));
    let rates: Vec<Vector3<f64>> = motion.gyro[..n].iter().map(|w| w - bias.unwrap_or(zero)).collect();
    let mut lag = options.lag.unwrap_or(0.0);
    let mut paired = pair(motion, &rotations, &rates, lag, options.segment);
    if paired.len() < 15 {
        return Err(Error::Unreferenced { paired: paired.len() });
    }
    // What the segments turned through, together: too little determines nothing.
    let turned: f64 = segment_runs(&paired)
        .map(|run| (run[0].rt * run[run.len() - 1].rt.transpose()).trace())
        .map(|trace| libm::acos(((trace - 1.0) / 2.0).clamp(-1.0, 1.0)))
        .sum();
    if !(turned >= MIN_TURNED) {
        return Err(Error::ReferenceUndetermined);
    }
    // Two starts, the better kept: the ALS can settle far from the truth when segments
    // turn little (the offset trades against each segment's field).
    let (mut b, mut m, mut rss) = (Vector3::zeros(), Matrix3::identity(), f64::INFINITY);
    for (mut b0, mut m0) in initial(&paired, start) {
        let r = alternate(&paired, &mut b0, &mut m0, options.iterations);
        if r < rss {
            (b, m, rss) = (b0, m0, r);
        }
    }
    if !rss.is_finite() {
        return Err(Error::ReferenceUndetermined);
    }
    if options.lag.is_none() {
        // The residual over the lags: a grid of 5 ms, then golden sections to 0.1 ms, each
        // lag's fit started from the best so far. (A Gauss–Newton step in the lag alone
        // crawls: a lag looks much like a rotation of M while the sensor turns one way.)
        let at = |lag: f64, b: &mut Vector3<f64>, m: &mut Matrix3<f64>| {
            let p = pair(motion, &rotations, &rates, lag, options.segment);
            let r = alternate(&p, b, m, LAG_ITERATIONS);
            if p.len() >= 15 {
                r / p.len() as f64
            } else {
                f64::INFINITY
            }
        };
        let (lo, hi) = oriented::LAG_RANGE;
        let mut best = (at(0.0, &mut b.clone(), &mut m.clone()), 0.0, b, m);
        let steps = libm::round((hi - lo) / LAG_GRID) as usize;
        for k in 0..=steps {
            let l = lo + k as f64 * LAG_GRID;
            let (mut bk, mut mk) = (best.2, best.3);
            let r = at(l, &mut bk, &mut mk);
            if r < best.0 {
                best = (r, l, bk, mk);
            }
        }
        let phi = 0.5 * (sqrt(5.0) - 1.0);
        let (mut a0, mut a1) = ((best.1 - LAG_GRID).max(lo), (best.1 + LAG_GRID).min(hi));
        while a1 - a0 > 1e-4 {
            let (x1, x2) = (a1 - phi * (a1 - a0), a0 + phi * (a1 - a0));
            let (mut b1, mut m1) = (best.2, best.3);
            let (mut b2, mut m2) = (best.2, best.3);
            let (r1, r2) = (at(x1, &mut b1, &mut m1), at(x2, &mut b2, &mut m2));
            if r1 < r2 {
                a1 = x2;
                if r1 < best.0 {
                    best = (r1, x1, b1, m1);
                }
            } else {
                a0 = x1;
                if r2 < best.0 {
                    best = (r2, x2, b2, m2);
                }
            }
        }
        (lag, b, m) = (best.1, best.2, best.3);
        paired = pair(motion, &rotations, &rates, lag, options.segment);
        rss = alternate(&paired, &mut b, &mut m, options.iterations);
    }
    if !rss.is_finite() {
        return Err(Error::ReferenceUndetermined);
    }
    rss = refine(&paired, &mut b, &mut m, rss);
    let (calibration, rotation) = calibration_of(&b, &m)?;
    let segments = paired.last().map_or(0, |p| p.segment + 1);
    let fields = segment_fields(&paired, &b, &m, segments);
    let mean = fields.iter().sum::<f64>() / fields.len().max(1) as f64;
    let spread = sqrt(
        fields.iter().map(|f| (f / mean - 1.0) * (f / mean - 1.0)).sum::<f64>() / fields.len().max(1) as f64,
    );
    let calibration = Calibration { field: calibration.field * mean, ..calibration };
    let predicted_error = if options.predict { predict(&paired, &b, &m, &calibration) } else { None };
    Ok(GyroFit {
        calibration,
        alignment: rotation_of(&rotation),
        residual_rms: sqrt(rss / paired.len() as f64),
        lag,
        gyro_bias: bias,
        segments,
        samples: paired.len(),
        predicted_error,
        field_spread: spread,
    })
}

/// Fresh readings (not a repeat of the row before) of the rows `keep` allows, with the
/// rotation at `t − lag`; segments numbered from 0 without gaps.
fn pair(
    motion: &Motion<'_>,
    rotations: &[UnitQuaternion<f64>],
    rates: &[Vector3<f64>],
    lag: f64,
    segment: f64,
) -> Vec<Paired> {
    let times = &motion.times[..rotations.len()];
    let mut out: Vec<Paired> = Vec::new();
    let (mut first, mut previous, mut number) = (f64::NAN, f64::NAN, 0usize);
    for i in 0..rotations.len() {
        let reading = motion.readings[i];
        if (i > 0 && reading == motion.readings[i - 1]) || !(motion.keep)(i) {
            continue;
        }
        let t = times[i] - lag;
        let k = times.partition_point(|&s| s <= t);
        if k == 0 || k >= times.len() {
            continue;
        }
        let span = times[k] - times[k - 1];
        let f = if span > 0.0 { (t - times[k - 1]) / span } else { 0.0 };
        let q = rotations[k - 1].try_slerp(&rotations[k], f, 1e-12).unwrap_or(rotations[k - 1]);
        if first.is_nan() {
            first = times[i];
        } else if times[i] - previous > MAX_STEP || times[i] - first >= segment {
            // A new segment: at the length asked for, or after a gap.
            if out.last().is_some_and(|p| p.segment == number) {
                number += 1;
            }
            first = times[i];
        }
        previous = times[i];
        let rt = q.to_rotation_matrix().into_inner().transpose();
        out.push(Paired { reading, rt, rate: rates[k - 1], segment: number });
    }
    out
}

/// Starts for `b, M`: the linear orientation-aided fit of the raw readings (good while
/// the drift is small), and the same of the readings `start` calibrates, anchored at its
/// offset (good when `start`, a blind fit, is; it finds the axes' rotation between the two
/// sensors either way).
fn initial(paired: &[Paired], start: &Calibration) -> Vec<(Vector3<f64>, Matrix3<f64>)> {
    let references: Vec<Reference> = paired
        .iter()
        .map(|p| Reference { rotation: rotation_of(&p.rt.transpose()), position: None })
        .collect();
    let raw: Vec<Vector3<f64>> = paired.iter().map(|p| p.reading).collect();
    let calibrated: Vec<Vector3<f64>> = raw.iter().map(|h| start.apply(h)).collect();
    let mut out = Vec::new();
    if let Ok((b, m, _)) = oriented::linear_start(&raw, &references) {
        out.push((b, m));
    }
    // c = A·(m − b) = Q·Rᵀ·h, so m = b + A⁻¹·Q·Rᵀ·h.
    if let (Ok((_, q, _)), Some(a_inv)) =
        (oriented::linear_start(&calibrated, &references), start.matrix.try_inverse())
    {
        out.push((start.offset, a_inv * q));
    }
    if out.is_empty() {
        out.push((start.offset, start.matrix.try_inverse().unwrap_or_else(Matrix3::identity) * start.field));
    }
    out
}

/// Each segment's field given `b, M`: `h_s = argmin Σ |mᵢ − b − M·Rᵢᵀ·h|²`.
fn segment_field(paired: &[Paired], b: &Vector3<f64>, m: &Matrix3<f64>) -> Option<Vector3<f64>> {
    let (mut a, mut rhs) = (Matrix3::zeros(), Vector3::zeros());
    for p in paired {
        let mr = m * p.rt;
        a += mr.transpose() * mr;
        rhs += mr.transpose() * (p.reading - b);
    }
    a.cholesky().map(|c| c.solve(&rhs))
}

/// The runs of `paired` that make one segment each.
fn segment_runs(paired: &[Paired]) -> impl Iterator<Item = &[Paired]> {
    paired.chunk_by(|a, b| a.segment == b.segment)
}

/// Each segment's field strength given `b, M` (in units of `M`'s scale).
fn segment_fields(paired: &[Paired], b: &Vector3<f64>, m: &Matrix3<f64>, segments: usize) -> Vec<f64> {
    let mut out = Vec::with_capacity(segments);
    for run in segment_runs(paired) {
        if let Some(h) = segment_field(run, b, m) {
            out.push(h.norm());
        }
    }
    out
}

/// Alternate between the segments' fields and `b, M`, from `b, m`; returns the residual
/// sum of squares.
fn alternate(paired: &[Paired], b: &mut Vector3<f64>, m: &mut Matrix3<f64>, iterations: usize) -> f64 {
    let mut previous = f64::INFINITY;
    let mut rss = f64::INFINITY;
    let mut seen: Vec<Vector3<f64>> = Vec::with_capacity(paired.len());
    for _ in 0..iterations.max(1) {
        // h_s per segment, then r = Rᵀ·h_s scaled to a mean length of one.
        seen.clear();
        for run in segment_runs(paired) {
            let h = segment_field(run, b, m);
            for p in run {
                seen.push(h.map_or(Vector3::zeros(), |h| p.rt * h));
            }
        }
        let used = seen.iter().filter(|r| r.norm_squared() > 0.0).count();
        if used < 15 {
            return f64::INFINITY;
        }
        let scale = sqrt(seen.iter().map(|r| r.norm_squared()).sum::<f64>() / used as f64);
        // m = b + M·r: one regression on [1, r].
        let mut xtx = SMatrix::<f64, 4, 4>::zeros();
        let mut xty = SMatrix::<f64, 4, 3>::zeros();
        for (p, r) in paired.iter().zip(&seen) {
            if r.norm_squared() == 0.0 {
                continue;
            }
            let r = r / scale;
            let x = nalgebra::Vector4::new(1.0, r.x, r.y, r.z);
            xtx += x * x.transpose();
            xty += x * p.reading.transpose();
        }
        let Some(solved) = xtx.cholesky().map(|c| c.solve(&xty)) else { return rss };
        *b = Vector3::new(solved[(0, 0)], solved[(0, 1)], solved[(0, 2)]);
        *m = Matrix3::from_fn(|a, j| solved[(1 + j, a)]);
        rss = paired
            .iter()
            .zip(&seen)
            .filter(|(_, r)| r.norm_squared() > 0.0)
            .map(|(p, r)| (p.reading - *b - *m * (r / scale)).norm_squared())
            .sum();
        if previous - rss <= 1e-11 * rss.max(f64::MIN_POSITIVE) {
            break;
        }
        previous = rss;
    }
    rss
}

/// The unit quaternion of a rotation matrix, in closed form (no iteration to run away on
/// a matrix that is not quite one).
fn rotation_of(r: &Matrix3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(*r))
}

/// `calibrated = P·(raw − b)` from `M⁻¹ = U·P`, and the rotation `U`.
fn calibration_of(b: &Vector3<f64>, m: &Matrix3<f64>) -> Result<(Calibration, Matrix3<f64>), Error> {
    let m_inv = m.try_inverse().ok_or(Error::ReferenceUndetermined)?;
    let (rotation, symmetric) = oriented::polar(&m_inv).ok_or(Error::ReferenceUndetermined)?;
    let det = symmetric.determinant();
    if !(det > 0.0) {
        return Err(Error::ReferenceUndetermined);
    }
    let k = cbrt(det);
    Ok((Calibration { offset: *b, matrix: symmetric / k, field: 1.0 / k }, rotation))
}

type M12 = SMatrix<f64, 12, 12>;
type V12 = SVector<f64, 12>;
/// With the lag as a thirteenth parameter (for the covariance only).
type M13 = SMatrix<f64, 13, 13>;
type V13 = SVector<f64, 13>;

/// The normal equations of `θ = (b, M row by row)` with every segment's field profiled
/// out (variable projection: each `h_s` re-solved for the `b, M` given):
/// `S = A − Σ_s B_s D_s⁻¹ B_sᵀ`, the gradient `g`, each segment's score `u_s` (its part of
/// `g`), and the residual sum of squares.
struct Profiled {
    s: M13,
    g: V13,
    scores: Vec<V13>,
    rss: f64,
}

impl Profiled {
    /// The normal equations of `b, M` alone (the lag held).
    fn fixed_lag(&self) -> (M12, V12) {
        (self.s.fixed_view::<12, 12>(0, 0).into_owned(), self.g.fixed_rows::<12>(0).into_owned())
    }
}

fn profiled(paired: &[Paired], b: &Vector3<f64>, m: &Matrix3<f64>) -> Option<Profiled> {
    let mut out = Profiled { s: M13::zeros(), g: V13::zeros(), scores: Vec::new(), rss: 0.0 };
    for run in segment_runs(paired) {
        let h = segment_field(run, b, m)?;
        let (mut a, mut bs, mut d) = (M13::zeros(), SMatrix::<f64, 13, 3>::zeros(), Matrix3::zeros());
        let (mut g, mut gh) = (V13::zeros(), Vector3::zeros());
        for p in run {
            let r = p.rt * h;
            let residual = p.reading - b - m * r;
            // ∂f/∂b = I, ∂f_a/∂M_aj = r_j, ∂f/∂lag = M·(ω × r), ∂f/∂h = M·Rᵀ.
            let mut j = SMatrix::<f64, 3, 13>::zeros();
            for a in 0..3 {
                j[(a, a)] = 1.0;
                for k in 0..3 {
                    j[(a, 3 + 3 * a + k)] = r[k];
                }
            }
            j.set_column(12, &(m * p.rate.cross(&r)));
            let jh = m * p.rt;
            a += j.transpose() * j;
            bs += j.transpose() * jh;
            d += jh.transpose() * jh;
            g += j.transpose() * residual;
            gh += jh.transpose() * residual;
            out.rss += residual.norm_squared();
        }
        let d_inv = d.try_inverse()?;
        out.s += a - bs * d_inv * bs.transpose();
        let u = g - bs * d_inv * gh;
        out.g += u;
        out.scores.push(u);
    }
    Some(out)
}

fn unpack(theta: &V12) -> (Vector3<f64>, Matrix3<f64>) {
    (Vector3::new(theta[0], theta[1], theta[2]), Matrix3::from_fn(|a, j| theta[3 + 3 * a + j]))
}

fn pack(b: &Vector3<f64>, m: &Matrix3<f64>) -> V12 {
    V12::from_fn(|k, _| if k < 3 { b[k] } else { m[((k - 3) / 3, (k - 3) % 3)] })
}

/// `S` made invertible along the one direction the data cannot see: `M` scaled (and every
/// `h_s` scaled back), which changes no calibration.
fn gauge_fixed<const N: usize>(s: &SMatrix<f64, N, N>, m: &Matrix3<f64>) -> SMatrix<f64, N, N> {
    let scale = pack(&Vector3::zeros(), m).normalize();
    let v = SVector::<f64, N>::from_fn(|k, _| if k < 12 { scale[k] } else { 0.0 });
    s + v * v.transpose() * (s.trace() / N as f64)
}

/// Levenberg–Marquardt on the profiled cost from `b, M` (the alternating fit's); returns
/// the residual sum of squares.
fn refine(paired: &[Paired], b: &mut Vector3<f64>, m: &mut Matrix3<f64>, mut rss: f64) -> f64 {
    let mut lambda = 1e-4;
    for _ in 0..REFINE_ITERATIONS {
        let Some(p) = profiled(paired, b, m) else { break };
        rss = rss.min(p.rss);
        let (s, g) = p.fixed_lag();
        let mut improved = false;
        for _ in 0..8 {
            let mut a = gauge_fixed(&s, m);
            for k in 0..12 {
                a[(k, k)] += lambda * s[(k, k)].max(1e-12);
            }
            let Some(step) = a.cholesky().map(|c| c.solve(&g)) else {
                lambda *= 10.0;
                continue;
            };
            let (nb, nm) = unpack(&(pack(b, m) + step));
            let cost = profiled(paired, &nb, &nm).map_or(f64::INFINITY, |q| q.rss);
            if cost < p.rss {
                let settled = p.rss - cost <= 1e-12 * p.rss;
                (*b, *m, rss) = (nb, nm, cost);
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
    rss
}

/// ε predicted from the covariance of `b, M` at the solution (the lag estimated with them:
/// a lag looks like a rotation of `M` while the sensor turns one way): the largest of three — the
/// independent-noise `σ̂²·S⁻¹`, and the sandwiches `S⁻¹(Σ u uᵀ)S⁻¹·G/(G − 1)` with each
/// segment, then each of [`GROUPS`] contiguous groups of segments, as a cluster (residuals
/// correlated within a segment, or over several: the gyroscope's drift, a field that changes
/// along the path). A covariance `Σ = Σ_k λ_k v_k v_kᵀ` maps to `E[ε²] = Σ_k ε(√λ_k·v_k)²`.
fn predict(paired: &[Paired], b: &Vector3<f64>, m: &Matrix3<f64>, base: &Calibration) -> Option<f64> {
    let p = profiled(paired, b, m)?;
    let segments = p.scores.len();
    if segments < MIN_PREDICT_SEGMENTS {
        return None;
    }
    let s_inv = gauge_fixed(&p.s, m).try_inverse()?;
    let dof = (3 * paired.len()).saturating_sub(13 + 3 * segments).max(1) as f64;
    let independent = s_inv * (p.rss / dof);
    let sandwich = |scores: &[V13]| {
        let k = scores.len() as f64;
        let meat = scores.iter().fold(M13::zeros(), |a, u| a + u * u.transpose());
        s_inv * meat * s_inv * (k / (k - 1.0).max(1.0))
    };
    let groups = GROUPS.min(segments);
    let mut grouped = alloc::vec![V13::zeros(); groups];
    for (k, u) in p.scores.iter().enumerate() {
        grouped[k * groups / segments] += u;
    }
    let truth = Distortion::undone_by(base);
    let theta = pack(b, m);
    // The lag is no part of the calibration: its block only widens that of b, M.
    let error = |cov: M13| -> Option<f64> {
        let block = cov.fixed_view::<12, 12>(0, 0).into_owned();
        if !block.iter().all(|v| v.is_finite()) {
            return None;
        }
        let eig = nalgebra::SymmetricEigen::try_new(block, f64::EPSILON, crate::math::MAX_ITERATIONS)?;
        let mut total = 0.0;
        for k in 0..12 {
            let lambda = eig.eigenvalues[k].max(0.0);
            let (db, dm) = unpack(&(theta + eig.eigenvectors.column(k) * sqrt(lambda)));
            let (c, _) = calibration_of(&db, &dm).ok()?;
            let e = crate::vector_error(&c, &truth);
            total += e * e;
        }
        Some(sqrt(total))
    };
    let parts = [error(independent), error(sandwich(&p.scores)), error(sandwich(&grouped))];
    let parts = parts.iter().copied().collect::<Option<Vec<f64>>>()?;
    parts.iter().all(|e| e.is_finite()).then(|| parts.into_iter().fold(0.0, f64::max))
}
