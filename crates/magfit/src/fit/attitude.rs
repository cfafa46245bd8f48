//! Calibration against the field the vehicle's own attitude says the compass should have
//! read: a flight log's attitude and position, and the World Magnetic Model (the log-based
//! fit of ArduPilot's MAGFit).
//!
//! The model, for reading `mᵢ` (the magnetometer's axes), attitude `Rᵢ` (body →
//! north-east-down), the site's field `h` (north-east-down, input units) and the motor
//! current or throttle `cᵢ` when logged:
//!
//! `mᵢ = b + M·eᵢ + k·cᵢ`,   `eᵢ = Rᵢᵀ·h`
//!
//! linear in the offset `b`, the matrix `M` and the motor term `k` (input units per ampere,
//! or per unit of throttle). Three models, each a weighted linear least-squares fit:
//!
//! * [`AttitudeModel::Offsets`]: `M = Qᵀ` for the standard rotation `Q` (the readings'
//!   axes to the body's), the scale taken as right;
//! * [`AttitudeModel::Scale`]: `M = D·Qᵀ`, `D` diagonal;
//! * [`AttitudeModel::SoftIron`]: `M` any matrix (soft iron and the mounting together).
//!
//! `Q` is found by fitting the scale model for every one of the firmwares' standard
//! rotations ([`distinct`]) and keeping the one with the least residual.
//!
//! Each sample weighs `1/nᵢ`, `nᵢ` the samples whose expected field points into the same
//! cell of an equal-area grid of [`WEIGHT_CELLS`] cells in the body frame: an hour of level
//! cruise counts as much as the one turn that saw the field from elsewhere. The standard
//! errors count each cell as one sample (`σ²(XᵀWX)⁻¹` with `ΣW` the cells occupied), which
//! is conservative: the attitude's own errors are correlated in time. A parameter whose
//! standard error is over [`DETERMINED`] (of the field for offsets and the motor term at the
//! logged range, of one for the matrix) is undetermined, and named. Of the models whose
//! every parameter is within [`USABLE`], the one with the least heading error predicted is
//! chosen: a poorer model leaves its misfit (which the motor term, when the current follows
//! the manoeuvres, would otherwise absorb), a richer one its uncertainty.
//!
//! The calibration: `calibrated = P·(m − b − k·c)`, with `M⁻¹ = U·P` split into its rotation
//! `U` (the readings' axes to the body's, the mounting) and its symmetric positive definite
//! part `P`. The field's strength is the site's, so `P` keeps its scale.

use crate::grid::EqualAreaGrid;
use crate::heading::rotation::{distinct, nearest, StandardRotation};
use crate::math::sqrt;
use crate::{Calibration, Error};
use alloc::string::String;
use alloc::vec::Vec;
use nalgebra::{DMatrix, DVector, Matrix3, UnitQuaternion, Vector3};

/// Cells of the body-frame grid the weights count samples in (about 6° across).
pub const WEIGHT_CELLS: usize = 1000;

/// Cells of the coarser grid the coverage is reported in (about 20° across).
pub const COVERAGE_CELLS: usize = 100;

/// A parameter is determined when its standard error is at most this: a share of the
/// field for an offset (and for the motor term over the logged range of current), of one
/// for an element of the matrix.
pub const DETERMINED: f64 = 0.01;

/// A parameter is loosely determined when its standard error is at most this (same
/// scales as [`DETERMINED`]).
pub const USABLE: f64 = 0.1;

/// The samples a fit needs at least.
pub const MIN_SAMPLES: usize = 20;

/// The fitted model.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum AttitudeModel {
    /// Offsets (and the motor term); the scale taken as right.
    Offsets,
    /// Offsets and a scale per axis.
    Scale,
    /// Offsets and the full matrix.
    SoftIron,
}

impl AttitudeModel {
    /// Its name on the command line and in JSON.
    pub fn name(self) -> &'static str {
        match self {
            AttitudeModel::Offsets => "offsets",
            AttitudeModel::Scale => "scale",
            AttitudeModel::SoftIron => "soft_iron",
        }
    }
}

/// How to fit.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AttitudeOptions {
    /// The model; `None`: the richest the log determines.
    pub model: Option<AttitudeModel>,
    /// The readings' axes are known to be the body's (`Q` the identity): no search.
    pub rotation: Option<StandardRotation>,
}

/// One candidate of the rotation search.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RotationCandidate {
    /// The standard rotation.
    pub rotation: StandardRotation,
    /// Weighted RMS of the vector residual of the scale model, a share of the field.
    pub residual: f64,
}

/// One parameter with its standard error.
#[derive(Debug, Clone, PartialEq)]
pub struct Parameter {
    /// `offset x`, `matrix xy`, `scale z`, `motor y`, …
    pub name: String,
    /// Its value (input units, or unitless for the matrix; per unit of current for the
    /// motor term).
    pub value: f64,
    /// Its standard error, same units.
    pub standard_error: f64,
    /// Whether the log determines it ([`DETERMINED`]).
    pub determined: bool,
    /// Whether it is at least loosely determined ([`USABLE`]): a model is chosen only when
    /// all of its parameters are.
    pub usable: bool,
}

/// An attitude-aided calibration.
#[derive(Debug, Clone, PartialEq)]
pub struct AttitudeFit {
    /// The model fitted.
    pub model: AttitudeModel,
    /// `calibrated = matrix · (raw − offset − motor·c)`, in the readings' axes; `field` the
    /// site's.
    pub calibration: Calibration,
    /// The readings' (calibrated) axes to the body's: `U` of `M⁻¹ = U·P`.
    pub alignment: UnitQuaternion<f64>,
    /// The standard rotation nearest the alignment, and the angle between them, degrees.
    pub rotation: (StandardRotation, f64),
    /// The rotation search, best first (absent when the rotation was given).
    pub candidates: Vec<RotationCandidate>,
    /// The field per unit of current or throttle, input units, the readings' axes.
    pub motor: Option<Vector3<f64>>,
    /// Every parameter of the model fitted, with its standard error.
    pub parameters: Vec<Parameter>,
    /// The parameters of the richer models the log leaves undetermined (why a poorer model
    /// was chosen).
    pub undetermined: Vec<String>,
    /// Weighted RMS of the vector residual, a share of the field.
    pub residual: f64,
    /// The heading error predicted, degrees RMS: `√(uncertainty² + residual²)` of the two
    /// below.
    pub predicted_heading_error_deg: f64,
    /// The heading error the parameters' uncertainty makes, degrees RMS over level
    /// attitudes and every heading.
    pub heading_uncertainty_deg: f64,
    /// What the model leaves: the heading of the calibrated readings against the expected
    /// field's at the vehicle's own attitudes, averaged within each direction cell (so that
    /// the noise averages out where a cell holds many samples), RMS over the cells,
    /// degrees. A model too poor for the compass shows here, which no parameter's
    /// uncertainty shows.
    pub heading_residual_deg: f64,
    /// Share of [`COVERAGE_CELLS`] equal-area cells the expected field's direction reached
    /// in the body frame.
    pub coverage: f64,
    /// The angle the expected field's direction swept in the body frame: the largest angle
    /// of any sample from their mean direction, degrees.
    pub spread_deg: f64,
    /// Samples fitted.
    pub samples: usize,
}

/// The weighted normal equations of `y = x·θ`, accumulated row by row.
struct Normal {
    xtx: DMatrix<f64>,
    xty: DMatrix<f64>,
    yty: DVector<f64>,
    weight: f64,
}

impl Normal {
    fn new(k: usize, outputs: usize) -> Self {
        Normal {
            xtx: DMatrix::zeros(k, k),
            xty: DMatrix::zeros(k, outputs),
            yty: DVector::zeros(outputs),
            weight: 0.0,
        }
    }

    fn add(&mut self, x: &[f64], y: &[f64], w: f64) {
        let k = x.len();
        for a in 0..k {
            for b in 0..k {
                self.xtx[(a, b)] += w * x[a] * x[b];
            }
            for (o, yo) in y.iter().enumerate() {
                self.xty[(a, o)] += w * x[a] * yo;
            }
        }
        for (o, yo) in y.iter().enumerate() {
            self.yty[o] += w * yo * yo;
        }
        self.weight += w;
    }

    /// The coefficients (one column per output), each output's residual variance per unit
    /// weight, and `(XᵀWX)⁻¹`; `None` when singular.
    fn solve(&self) -> Option<(DMatrix<f64>, DVector<f64>, DMatrix<f64>)> {
        let k = self.xtx.nrows();
        // Scaled to a unit diagonal, so that a near-singular design shows in the inverse.
        let d: Vec<f64> = (0..k).map(|a| sqrt(self.xtx[(a, a)])).collect();
        if d.iter().any(|v| !(*v > 0.0)) {
            return None;
        }
        let scaled = DMatrix::from_fn(k, k, |a, b| self.xtx[(a, b)] / (d[a] * d[b]));
        let inverse = scaled.try_inverse()?;
        let inverse = DMatrix::from_fn(k, k, |a, b| inverse[(a, b)] / (d[a] * d[b]));
        if !inverse.iter().all(|v| v.is_finite()) {
            return None;
        }
        let theta = &inverse * &self.xty;
        let dof = (self.weight - k as f64).max(1.0);
        let variance = DVector::from_fn(self.yty.len(), |o, _| {
            let rss = self.yty[o] - (self.xty.column(o).transpose() * theta.column(o))[(0, 0)];
            rss.max(0.0) / dof
        });
        Some((theta, variance, inverse))
    }
}

/// Each sample's weight, normalised so that they add up to the cells occupied; and the
/// coverage and spread of the expected field's directions.
fn weights(expected: &[Vector3<f64>]) -> (Vec<f64>, f64, f64) {
    let grid = EqualAreaGrid::new(WEIGHT_CELLS);
    let cells: Vec<usize> = expected.iter().map(|e| grid.cell(&e.normalize())).collect();
    let mut count = alloc::vec![0usize; grid.len()];
    for &c in &cells {
        count[c] += 1;
    }
    let weights = cells.iter().map(|&c| 1.0 / count[c] as f64).collect();
    let coarse = EqualAreaGrid::new(COVERAGE_CELLS);
    let mut hit = alloc::vec![false; coarse.len()];
    for e in expected {
        hit[coarse.cell(&e.normalize())] = true;
    }
    let coverage = hit.iter().filter(|&&h| h).count() as f64 / coarse.len() as f64;
    let mean = expected.iter().fold(Vector3::zeros(), |a, e| a + e.normalize());
    let spread = match mean.try_normalize(1e-12) {
        Some(m) => expected.iter().map(|e| e.angle(&m).to_degrees()).fold(0.0, f64::max),
        None => 180.0,
    };
    (weights, coverage, spread)
}

/// The design of one model: the regressors of sample `i` for output (axis) `a`, and the
/// target.
struct Design<'a> {
    readings: &'a [Vector3<f64>],
    expected: &'a [Vector3<f64>],
    current: Option<&'a [f64]>,
    weights: &'a [f64],
}

/// A fitted model before it is turned into a calibration.
struct Solved {
    offset: Vector3<f64>,
    m: Matrix3<f64>,
    motor: Option<Vector3<f64>>,
    parameters: Vec<Parameter>,
    residual: f64,
    /// Per axis: the coefficients and their covariance (what [`assemble`] reads).
    axes: [(Vec<f64>, DMatrix<f64>); 3],
}

/// A model fitted and judged: its place among the fits.
struct Judged {
    index: usize,
    model: AttitudeModel,
    /// Every parameter at least loosely determined.
    usable: bool,
    m_inv: Matrix3<f64>,
    uncertainty: f64,
    residual: f64,
}

impl Judged {
    fn predicted(&self) -> f64 {
        let p = sqrt(self.uncertainty * self.uncertainty + self.residual * self.residual);
        if p.is_nan() {
            f64::INFINITY
        } else {
            p
        }
    }
}

/// The offset, `M` and the motor term of `model` from each axis's coefficients: soft iron
/// `[b, M row, k]`, scale `[b, D, k]`, offsets `[b, k]` (`k` when `motor`).
fn assemble(
    model: AttitudeModel,
    q: &Matrix3<f64>,
    motor: bool,
    theta: &[&[f64]; 3],
) -> (Vector3<f64>, Matrix3<f64>, Vector3<f64>) {
    let (mut b, mut m, mut k) = (Vector3::zeros(), Matrix3::identity(), Vector3::zeros());
    for a in 0..3 {
        let t = theta[a];
        b[a] = t[0];
        let next = match model {
            AttitudeModel::SoftIron => {
                for j in 0..3 {
                    m[(a, j)] = t[1 + j];
                }
                4
            }
            AttitudeModel::Scale => {
                m[(a, a)] = t[1];
                2
            }
            AttitudeModel::Offsets => 1,
        };
        if motor {
            k[a] = t[next];
        }
    }
    if model != AttitudeModel::SoftIron {
        m *= q.transpose();
    }
    (b, m, k)
}

const AXES: [&str; 3] = ["x", "y", "z"];

impl Design<'_> {
    fn field(&self) -> f64 {
        self.expected.iter().map(|e| e.norm()).sum::<f64>() / self.expected.len() as f64
    }

    fn current_range(&self) -> f64 {
        self.current.map_or(0.0, |c| {
            let (lo, hi) =
                c.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| (l.min(v), h.max(v)));
            hi - lo
        })
    }

    /// Fits `model` for rotation `q` (ignored by the soft-iron model).
    fn fit(&self, model: AttitudeModel, q: &Matrix3<f64>) -> Option<Solved> {
        let field = self.field();
        let motor = self.current.is_some();
        let mut parameters = Vec::new();
        let mut offset = Vector3::zeros();
        let mut m = Matrix3::zeros();
        let mut k = Vector3::zeros();
        let mut rss = 0.0;
        let mut weight = 0.0;
        let mut axes: [(Vec<f64>, DMatrix<f64>); 3] = Default::default();
        let mut judge = |name: String, value: f64, se: f64, scale: f64| {
            parameters.push(Parameter {
                name,
                value,
                standard_error: se,
                determined: se <= DETERMINED * scale,
                usable: se <= USABLE * scale,
            });
        };
        let c = |i: usize| self.current.map_or(0.0, |c| c[i]);
        match model {
            AttitudeModel::SoftIron => {
                let width = if motor { 5 } else { 4 };
                let mut normal = Normal::new(width, 3);
                for i in 0..self.readings.len() {
                    let e = &self.expected[i];
                    let x = [1.0, e.x, e.y, e.z, c(i)];
                    normal.add(&x[..width], self.readings[i].as_slice(), self.weights[i]);
                }
                let (theta, variance, inverse) = normal.solve()?;
                for a in 0..3 {
                    axes[a] = (theta.column(a).iter().copied().collect(), &inverse * variance[a]);
                    let se = |j: usize| sqrt(variance[a] * inverse[(j, j)].max(0.0));
                    offset[a] = theta[(0, a)];
                    judge(alloc::format!("offset {}", AXES[a]), offset[a], se(0), field);
                    for j in 0..3 {
                        m[(a, j)] = theta[(1 + j, a)];
                        judge(alloc::format!("matrix {}{}", AXES[a], AXES[j]), m[(a, j)], se(1 + j), 1.0);
                    }
                    if motor {
                        k[a] = theta[(4, a)];
                        let range = self.current_range();
                        judge(alloc::format!("motor {}", AXES[a]), k[a], se(4), field / range.max(1e-12));
                    }
                    rss += variance[a] * (normal.weight - width as f64).max(1.0);
                }
                weight = normal.weight;
            }
            AttitudeModel::Scale | AttitudeModel::Offsets => {
                let scaled = model == AttitudeModel::Scale;
                let width = 1 + usize::from(scaled) + usize::from(motor);
                let qt = q.transpose();
                for a in 0..3 {
                    let mut normal = Normal::new(width, 1);
                    for i in 0..self.readings.len() {
                        let e = (qt * self.expected[i])[a];
                        let y = self.readings[i][a];
                        let (x, y) = match scaled {
                            true => ([1.0, e, c(i)], y),
                            false => ([1.0, c(i), 0.0], y - e),
                        };
                        normal.add(&x[..width], &[y], self.weights[i]);
                    }
                    let (theta, variance, inverse) = normal.solve()?;
                    axes[a] = (theta.column(0).iter().copied().collect(), &inverse * variance[0]);
                    let se = |j: usize| sqrt(variance[0] * inverse[(j, j)].max(0.0));
                    offset[a] = theta[(0, 0)];
                    judge(alloc::format!("offset {}", AXES[a]), offset[a], se(0), field);
                    let mut next = 1;
                    if scaled {
                        m[(a, a)] = theta[(1, 0)];
                        judge(alloc::format!("scale {}", AXES[a]), m[(a, a)], se(1), 1.0);
                        next = 2;
                    } else {
                        m[(a, a)] = 1.0;
                    }
                    if motor {
                        k[a] = theta[(next, 0)];
                        let range = self.current_range();
                        judge(alloc::format!("motor {}", AXES[a]), k[a], se(next), field / range.max(1e-12));
                    }
                    rss += variance[0] * (normal.weight - width as f64).max(1.0);
                    weight = normal.weight;
                }
                if !(0..3).all(|a| m[(a, a)] > 0.0) {
                    return None;
                }
                m *= qt;
            }
        }
        Some(Solved {
            offset,
            m,
            motor: motor.then_some(k),
            parameters,
            residual: sqrt(rss / weight.max(1e-300)) / field,
            axes,
        })
    }
}

/// Fits `readings[i]` to the field `Rᵢᵀ·h` the vehicle's attitude `attitudes[i]` (body →
/// north-east-down) says its axes held, `h` the site's field (north-east-down, input
/// units), with the motor current or throttle `current[i]` when logged.
///
/// ```
/// use magfit::fit::attitude::{fit_attitude, AttitudeModel, AttitudeOptions};
/// use magfit::nalgebra::{Matrix3, UnitQuaternion, Vector3};
///
/// // A compass mounted upside down (ROTATION_ROLL_180), with soft iron, an offset and a
/// // field of 0.002 gauss per ampere, on a vehicle that flew every attitude.
/// let h = Vector3::new(0.2, 0.01, 0.45); // gauss, north-east-down
/// let soft = Matrix3::new(1.05, 0.02, 0.0, 0.02, 0.97, 0.01, 0.0, 0.01, 1.0);
/// let q = Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, -1.0));
/// let (b, k) = (Vector3::new(0.1, -0.05, 0.2), Vector3::new(0.002, 0.0, -0.003));
/// let (mut readings, mut attitudes, mut current) = (Vec::new(), Vec::new(), Vec::new());
/// for i in 0..2000 {
///     let r = UnitQuaternion::from_euler_angles(i as f64 * 0.37, i as f64 * 0.011, i as f64 * 0.05);
///     let c = 5.0 + (i % 17) as f64;
///     readings.push(b + soft * q.transpose() * (r.inverse() * h) + k * c);
///     attitudes.push(r);
///     current.push(c);
/// }
/// let fit = fit_attitude(&readings, &attitudes, &h, Some(&current), &AttitudeOptions::default())?;
/// assert_eq!(fit.model, AttitudeModel::SoftIron);
/// assert_eq!(fit.rotation.0.name, "ROLL_180");
/// assert!((fit.calibration.offset - b).norm() < 1e-9);
/// assert!((fit.motor.unwrap() - k).norm() < 1e-9);
/// assert!(fit.predicted_heading_error_deg < 1e-6);
/// # Ok::<(), magfit::Error>(())
/// ```
pub fn fit_attitude(
    readings: &[Vector3<f64>],
    attitudes: &[UnitQuaternion<f64>],
    field: &Vector3<f64>,
    current: Option<&[f64]>,
    options: &AttitudeOptions,
) -> Result<AttitudeFit, Error> {
    let n = readings.len();
    if n != attitudes.len() || current.is_some_and(|c| c.len() != n) {
        return Err(Error::Unreferenced { paired: n.min(attitudes.len()) });
    }
    if n < MIN_SAMPLES {
        return Err(Error::Unreferenced { paired: n });
    }
    if let Some(index) = (0..n)
        .find(|&i| !(readings[i].iter().all(|v| v.is_finite()) && current.is_none_or(|c| c[i].is_finite())))
    {
        return Err(Error::NonFinite { index });
    }
    if !(field.norm() > 0.0 && field.iter().all(|v| v.is_finite())) {
        return Err(Error::ReferenceUndetermined);
    }
    let expected: Vec<Vector3<f64>> = attitudes.iter().map(|r| r.inverse() * field).collect();
    let expected = &expected[..];
    // A current that never changes is an offset: leave it out.
    let current = current.filter(|c| c.iter().any(|&v| v != c[0]));
    let (weights, coverage, spread_deg) = weights(expected);
    let design = Design { readings, expected, current, weights: &weights };
    let (rotation, candidates) = match options.rotation {
        Some(r) => (r, Vec::new()),
        None => {
            let mut candidates: Vec<RotationCandidate> = distinct()
                .filter_map(|s| {
                    let solved = design.fit(AttitudeModel::Scale, &s.matrix())?;
                    Some(RotationCandidate { rotation: *s, residual: solved.residual })
                })
                .collect();
            candidates.sort_by(|a, b| a.residual.total_cmp(&b.residual));
            let best = candidates.first().ok_or(Error::ReferenceUndetermined)?.rotation;
            (best, candidates)
        }
    };
    let q = rotation.matrix();
    let mut undetermined = Vec::new();
    let mean_current = current.map_or(0.0, |c| c.iter().sum::<f64>() / n as f64);
    // Each model's calibration and the heading error predicted for it.
    let models = [AttitudeModel::SoftIron, AttitudeModel::Scale, AttitudeModel::Offsets];
    let rank = |m: AttitudeModel| models.iter().position(|&x| x == m).unwrap_or(0);
    // Each model fitted once (the one asked for and the richer ones): the choice and the
    // list of what is undetermined read the same fits.
    let mut fits: Vec<(AttitudeModel, Option<Solved>)> = models
        .iter()
        .filter(|&&m| options.model.is_none_or(|asked| rank(m) <= rank(asked)))
        .map(|&m| (m, design.fit(m, &q)))
        .collect();
    let judged: Vec<Judged> = fits
        .iter()
        .enumerate()
        .filter_map(|(index, (model, solved))| {
            let solved = solved.as_ref()?;
            let m_inv = solved.m.try_inverse()?;
            let uncertainty = predicted_heading_error(*model, &q, solved, field, mean_current);
            let residual = heading_residual(readings, attitudes, expected, current, solved, &m_inv);
            let usable = *model == AttitudeModel::Offsets || solved.parameters.iter().all(|p| p.usable);
            Some(Judged { index, model: *model, usable, m_inv, uncertainty, residual })
        })
        .collect();
    let chosen = match options.model {
        Some(model) => judged.into_iter().find(|j| j.model == model),
        // The model with the least heading error predicted among those whose every
        // parameter is at least loosely determined (the offsets always are): a poorer
        // model leaves its misfit, a richer one its uncertainty.
        None => {
            judged.into_iter().filter(|j| j.usable).min_by(|a, b| a.predicted().total_cmp(&b.predicted()))
        }
    }
    .ok_or(Error::ReferenceUndetermined)?;
    // What the log leaves undetermined, in the chosen model and the richer ones.
    for (model, solved) in fits.iter().filter(|(m, _)| rank(*m) <= rank(chosen.model)) {
        match solved {
            None => undetermined
                .push(alloc::format!("{} (the attitudes do not determine it at all)", model.name())),
            Some(s) => undetermined.extend(
                s.parameters
                    .iter()
                    .filter(|p| !p.determined)
                    .map(|p| alloc::format!("{}: {}", model.name(), p.name)),
            ),
        }
    }
    let solved = fits.swap_remove(chosen.index).1.ok_or(Error::ReferenceUndetermined)?;
    let Judged { model, m_inv, uncertainty, residual: residual_deg, .. } = chosen;
    let predicted = sqrt(uncertainty * uncertainty + residual_deg * residual_deg);
    let (u, p) = super::oriented::polar(&m_inv).ok_or(Error::ReferenceUndetermined)?;
    let (standard, angle) = nearest(&u);
    Ok(AttitudeFit {
        model,
        // The calibrated field is the expected one: the site's strength, in input units.
        calibration: Calibration { offset: solved.offset, matrix: p, field: design.field() },
        alignment: UnitQuaternion::from_matrix(&u),
        rotation: (*standard, angle),
        candidates,
        motor: solved.motor,
        parameters: solved.parameters,
        undetermined,
        residual: solved.residual,
        predicted_heading_error_deg: predicted,
        heading_uncertainty_deg: uncertainty,
        heading_residual_deg: residual_deg,
        coverage,
        spread_deg,
        samples: n,
    })
}

/// [`AttitudeFit::heading_residual_deg`].
fn heading_residual(
    readings: &[Vector3<f64>],
    attitudes: &[UnitQuaternion<f64>],
    expected: &[Vector3<f64>],
    current: Option<&[f64]>,
    solved: &Solved,
    m_inv: &Matrix3<f64>,
) -> f64 {
    let grid = EqualAreaGrid::new(WEIGHT_CELLS);
    let k = solved.motor.unwrap_or_else(Vector3::zeros);
    let mut cells = alloc::vec![(0.0, 0.0, 0usize); grid.len()];
    for i in 0..readings.len() {
        let down = attitudes[i].inverse() * Vector3::z();
        let c = m_inv * (readings[i] - solved.offset - k * current.map_or(0.0, |c| c[i]));
        let (Some(h), Some(t)) = (
            crate::heading::heading(&down, &c, &Vector3::x()),
            crate::heading::heading(&down, &expected[i], &Vector3::x()),
        ) else {
            continue;
        };
        let e = crate::heading::wrap_deg(h - t).to_radians();
        let cell = &mut cells[grid.cell(&expected[i].normalize())];
        cell.0 += libm::sin(e);
        cell.1 += libm::cos(e);
        cell.2 += 1;
    }
    let means: Vec<f64> =
        cells.iter().filter(|c| c.2 > 0).map(|c| libm::atan2(c.0, c.1).to_degrees()).collect();
    match means.is_empty() {
        true => f64::INFINITY,
        false => sqrt(means.iter().map(|m| m * m).sum::<f64>() / means.len() as f64),
    }
}

/// The heading error the parameters' covariance makes, degrees RMS over level attitudes
/// every 10° of heading at the mean current: each heading's gradient by finite differences
/// in each axis's coefficients, `√(mean Σₐ gₐᵀ Σₐ gₐ)`.
fn predicted_heading_error(
    model: AttitudeModel,
    q: &Matrix3<f64>,
    solved: &Solved,
    field: &Vector3<f64>,
    current: f64,
) -> f64 {
    let motor = solved.motor.is_some();
    let base: [&[f64]; 3] = [&solved.axes[0].0, &solved.axes[1].0, &solved.axes[2].0];
    let (b, m, k) = assemble(model, q, motor, &base);
    let headings: Vec<(f64, Vector3<f64>)> = (0..36)
        .map(|j| {
            let psi = (j * 10) as f64;
            // (libm's sine and cosine: the same digits on every target, the page's included.)
            let e = crate::math::euler_rotation(0.0, 0.0, -psi.to_radians()) * field;
            (psi, b + m * e + k * current)
        })
        .collect();
    let heading_of = |theta: &[&[f64]; 3], reading: &Vector3<f64>| -> Option<f64> {
        let (b, m, k) = assemble(model, q, motor, theta);
        let c = m.try_inverse()? * (reading - b - k * current);
        crate::heading::heading(&Vector3::z(), &c, &Vector3::x())
    };
    let mut total = 0.0;
    for (_, reading) in &headings {
        let Some(h0) = heading_of(&base, reading) else { return f64::INFINITY };
        for a in 0..3 {
            let (theta, cov) = &solved.axes[a];
            let g: Vec<f64> = (0..theta.len())
                .map(|j| {
                    let step = sqrt(cov[(j, j)].max(0.0)).max(1e-9 * theta[j].abs().max(1e-12));
                    let mut t = theta.clone();
                    t[j] += step;
                    let mut perturbed = base;
                    perturbed[a] = &t;
                    heading_of(&perturbed, reading)
                        .map_or(f64::INFINITY, |h| crate::heading::wrap_deg(h - h0) / step)
                })
                .collect();
            for i in 0..g.len() {
                for j in 0..g.len() {
                    total += g[i] * cov[(i, j)] * g[j];
                }
            }
        }
    }
    sqrt(total / headings.len() as f64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Rotation3;

    /// The site's field, µT north-east-down.
    const H: Vector3<f64> = Vector3::new(18.0, 1.5, 45.0);

    /// A small deterministic generator (xorshift), normal by the sum of twelve uniforms.
    struct Noise(u64);
    impl Noise {
        fn normal(&mut self) -> f64 {
            (0..12)
                .map(|_| {
                    self.0 ^= self.0 << 13;
                    self.0 ^= self.0 >> 7;
                    self.0 ^= self.0 << 17;
                    (self.0 >> 11) as f64 / (1u64 << 53) as f64
                })
                .sum::<f64>()
                - 6.0
        }
    }

    /// Readings of a compass mounted by `q` with soft iron `soft`, offset `b` and motor term
    /// `k`, along attitudes of roll and pitch within `tilt_deg`, every heading; noise of
    /// `noise` of the field per axis and an attitude error of `yaw_error_deg` (1σ).
    #[allow(clippy::type_complexity)]
    fn flight(
        tilt_deg: f64,
        q: &Matrix3<f64>,
        noise: f64,
        yaw_error_deg: f64,
    ) -> (Vec<Vector3<f64>>, Vec<UnitQuaternion<f64>>, Vec<f64>, Matrix3<f64>, Vector3<f64>, Vector3<f64>)
    {
        let h = H;
        let soft = Matrix3::new(1.06, 0.03, -0.02, 0.03, 0.95, 0.015, -0.02, 0.015, 1.02);
        let (b, k) = (Vector3::new(12.0, -7.0, 20.0), Vector3::new(0.08, -0.05, 0.12));
        let mut rng = Noise(0x9E37_79B9_7F4A_7C15);
        let (mut readings, mut expected, mut current) = (Vec::new(), Vec::new(), Vec::new());
        for i in 0..4000 {
            let t = i as f64 / 4000.0;
            let roll = tilt_deg * libm::sin(37.0 * t);
            let pitch = tilt_deg * libm::sin(23.0 * t + 1.0);
            let yaw = 360.0 * 3.0 * t;
            let r = Rotation3::from_euler_angles(roll.to_radians(), pitch.to_radians(), yaw.to_radians());
            let c = 10.0 + 25.0 * (0.5 + 0.5 * libm::sin(11.0 * t));
            let e = r.inverse() * h;
            let n = Vector3::new(rng.normal(), rng.normal(), rng.normal()) * noise * h.norm();
            readings.push(b + soft * q.transpose() * e + k * c + n);
            // The attitude as the vehicle knew it, off in yaw.
            let off =
                Rotation3::from_axis_angle(&Vector3::z_axis(), (yaw_error_deg * rng.normal()).to_radians());
            expected.push(UnitQuaternion::from_rotation_matrix(&(off * r)));
            current.push(c);
        }
        (readings, expected, current, soft, b, k)
    }

    #[test]
    fn a_tilting_flight_recovers_the_soft_iron_the_motor_term_and_the_mounting() {
        let q = crate::heading::rotation::STANDARD[10].matrix(); // ROLL_180_YAW_90
        let (m, e, c, soft, b, k) = flight(35.0, &q, 0.005, 1.0);
        let fit = fit_attitude(&m, &e, &H, Some(&c), &AttitudeOptions::default()).unwrap();
        assert_eq!(fit.model, AttitudeModel::SoftIron, "{:?}", fit.undetermined);
        assert_eq!(fit.rotation.0.number, 10);
        assert_eq!(fit.candidates[0].rotation.number, 10);
        assert!(fit.candidates[1].residual > 2.0 * fit.candidates[0].residual);
        // The calibration undoes the soft iron within 1 % of the field, the offset within
        // 0.5 µT, the motor term within 0.01 µT/A.
        let undone =
            fit.alignment.to_rotation_matrix().into_inner() * fit.calibration.matrix * soft * q.transpose();
        assert!((undone - Matrix3::identity()).norm() < 0.01, "{undone}");
        assert!((fit.calibration.offset - b).norm() < 0.5, "{}", fit.calibration.offset);
        assert!((fit.motor.unwrap() - k).norm() < 0.01, "{}", fit.motor.unwrap());
        assert!((fit.calibration.field - H.norm()).abs() < 1e-9);
        // The level heading error of the fit against the truth, and the prediction beside it.
        let calibrate = fit.alignment.to_rotation_matrix().into_inner() * fit.calibration.matrix;
        let actual = sqrt(
            (0..36)
                .map(|j| {
                    let psi = (j * 10) as f64;
                    let e = Rotation3::from_axis_angle(&Vector3::z_axis(), psi.to_radians()).inverse() * H;
                    let raw = b + soft * q.transpose() * e + k * 20.0;
                    let c = calibrate * (raw - fit.calibration.offset - fit.motor.unwrap() * 20.0);
                    let h = crate::heading::heading(&Vector3::z(), &c, &Vector3::x()).unwrap();
                    let t = crate::heading::heading(&Vector3::z(), &e, &Vector3::x()).unwrap();
                    crate::heading::wrap_deg(h - t).powi(2)
                })
                .sum::<f64>()
                / 36.0,
        );
        std::println!("actual {actual:.3}° predicted {:.3}°", fit.predicted_heading_error_deg);
        assert!(actual < 0.5 && fit.predicted_heading_error_deg < 1.0);
    }

    #[test]
    fn a_level_drive_leaves_the_vertical_soft_iron_undetermined_and_says_so() {
        let q = Matrix3::identity();
        let (m, e, c, _, b, _) = flight(2.0, &q, 0.005, 1.0);
        let fit = fit_attitude(&m, &e, &H, Some(&c), &AttitudeOptions::default()).unwrap();
        assert_ne!(fit.model, AttitudeModel::SoftIron);
        assert!(
            fit.undetermined.iter().any(|u| u.starts_with("soft_iron: matrix") && u.ends_with('z')),
            "{:?}",
            fit.undetermined
        );
        assert!(fit.spread_deg < 70.0 && fit.coverage < 0.3, "{} {}", fit.spread_deg, fit.coverage);
        // The horizontal offsets still come out (the vertical one rests on the scale being
        // right, which it is not quite).
        assert!((fit.calibration.offset.xy() - b.xy()).norm() < 1.5, "{}", fit.calibration.offset);
    }

    #[test]
    fn too_few_or_broken_samples_are_named_errors() {
        let q = Matrix3::identity();
        let (mut m, e, _, _, _, _) = flight(30.0, &q, 0.005, 0.0);
        assert_eq!(
            fit_attitude(&m[..10], &e[..10], &H, None, &AttitudeOptions::default()),
            Err(Error::Unreferenced { paired: 10 })
        );
        m[7].x = f64::NAN;
        assert_eq!(
            fit_attitude(&m, &e, &H, None, &AttitudeOptions::default()),
            Err(Error::NonFinite { index: 7 })
        );
    }
}
