//! Fitting a calibration to raw samples.
//!
//! One module per method, all fed by the same centred, scaled data and the same
//! moment accumulation (`moments.rs`):
//!
//! * [`Model::Sphere`] — offset and radius, 4 parameters (`sphere.rs`).
//! * [`Model::Axis`] — per-axis scale and offset, the paper's eq. 4 (`axis.rs`).
//! * [`Model::Ellipsoid`] — Li–Griffiths ellipsoid-specific fit, 9 parameters (`ellipsoid.rs`).
//! * [`Model::Auto`] — the model the data supports, by the Bayesian information criterion.
//!
//! Each closed-form result is refined by default by minimising the geometric residual
//! (the paper's eq. 5) with Levenberg–Marquardt (`refine.rs`), guarded against the
//! runaway that partial coverage invites.

mod als;
pub mod attitude;
mod axis;
pub mod balanced;
mod debias;
mod ellipsoid;
pub mod gyro;
pub mod information;
pub(crate) mod moments;
pub mod oriented;
pub mod planar;
pub mod quick;
pub(crate) mod refine;
pub mod robust;
mod sphere;

use crate::math::{cbrt, ln, sym_eigenvalues};
use crate::{Calibration, Error};
use alloc::vec::Vec;
use core::fmt;
use moments::{covariance, Ellipsoid, Frame};
use nalgebra::Vector3;

/// The calibration model to fit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum Model {
    /// Offset and radius (4 parameters).
    Sphere,
    /// Per-axis scale and offset, the paper's eq. 4 (6 parameters).
    Axis,
    /// Offset and a symmetric matrix (9 parameters).
    Ellipsoid,
    /// The model the data supports, chosen by the Bayesian information criterion.
    Auto,
}

impl Model {
    /// Every model, in order of their parameter counts (`Auto` last).
    pub const ALL: [Model; 4] = [Model::Sphere, Model::Axis, Model::Ellipsoid, Model::Auto];

    /// Samples the model needs at least.
    pub fn min_samples(self) -> usize {
        refine::parameter_count(self)
    }

    /// The model's name as used on the command line and in JSON.
    pub fn name(self) -> &'static str {
        match self {
            Model::Sphere => "sphere",
            Model::Axis => "axis",
            Model::Ellipsoid => "ellipsoid",
            Model::Auto => "auto",
        }
    }

    /// What the model is, for a person: its parameter count and where it comes from.
    pub fn description(self) -> &'static str {
        match self {
            Model::Sphere => "offset and radius, 4 parameters",
            Model::Axis => "per-axis scale and offset, 6 parameters (the paper's eq. 4)",
            Model::Ellipsoid => "offset and symmetric matrix, 9 parameters (Li–Griffiths)",
            Model::Auto => "the model the data support, by the Bayesian information criterion",
        }
    }
}

/// A model's [`Model::name`] read back.
///
/// ```
/// use magfit::Model;
/// assert_eq!("axis".parse::<Model>(), Ok(Model::Axis));
/// assert!("cube".parse::<Model>().unwrap_err().to_string().contains("sphere, axis, ellipsoid or auto"));
/// ```
impl core::str::FromStr for Model {
    type Err = UnknownModel;

    fn from_str(name: &str) -> Result<Self, Self::Err> {
        Model::ALL.into_iter().find(|m| m.name() == name).ok_or(UnknownModel)
    }
}

/// A name that is no [`Model`]'s.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UnknownModel;

impl fmt::Display for UnknownModel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("unknown model: sphere, axis, ellipsoid or auto")
    }
}

#[cfg(feature = "std")]
impl std::error::Error for UnknownModel {}

/// How to fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitOptions {
    /// The model (default [`Model::Ellipsoid`]).
    pub model: Model,
    /// Refine the closed-form result geometrically (default `true`).
    pub refine: bool,
    /// A known field strength in input units: scales `matrix` so that `|calibrated|`
    /// equals it. Without it `matrix` has determinant 1.
    pub field: Option<f64>,
    /// Remove the noise's bias (default `true`): the adjusted least squares closed form
    /// (`als.rs`) and the corrected geometric optimum (`debias.rs`). Without it, the
    /// Li–Griffiths closed form and the plain maximum-likelihood optimum, as other tools
    /// fit.
    pub noise_correction: bool,
}

impl Default for FitOptions {
    fn default() -> Self {
        FitOptions { model: Model::Ellipsoid, refine: true, field: None, noise_correction: true }
    }
}

/// Something the user should know about a fit that still succeeded.
#[derive(Debug, Clone, PartialEq)]
pub enum Warning {
    /// The refinement moved far from the closed-form start, the mark of partial
    /// coverage; the closed-form result is kept.
    RefinementRejected {
        /// What the refinement did.
        reason: RunawayReason,
    },
    /// The refinement did not converge in its iteration budget; the closed form is kept.
    RefinementNotConverged,
    /// The semi-axes differ by more than 2:1, so the Li–Griffiths constraint was
    /// relaxed (`k` > 4) to admit them.
    ConstraintRelaxed {
        /// The constraint constant used.
        k: f64,
    },
}

/// How a refinement ran away from its start.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RunawayReason {
    /// The offset moved by this fraction of the field.
    OffsetMoved(f64),
    /// The field radius changed by this factor.
    RadiusChanged(f64),
    /// The ellipsoid's longest semi-axis is this many times its shortest.
    AxisRatio(f64),
}

impl fmt::Display for RunawayReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RunawayReason::OffsetMoved(x) => {
                write!(f, "it moved the offset by {:.0} % of the field", x * 100.0)
            }
            RunawayReason::RadiusChanged(x) => write!(f, "it changed the field radius by a factor {x:.2}"),
            RunawayReason::AxisRatio(x) => {
                write!(f, "it gave semi-axes {x:.1}:1, which soft iron does not produce")
            }
        }
    }
}

impl fmt::Display for Warning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Warning::RefinementRejected { reason } => write!(
                f,
                "geometric refinement rejected ({reason}), which means the data cover too little of the \
                 sphere; the closed-form fit is kept"
            ),
            Warning::RefinementNotConverged => {
                write!(f, "geometric refinement did not converge; the closed-form fit is kept")
            }
            Warning::ConstraintRelaxed { k } => write!(
                f,
                "semi-axes differ by more than 2:1; the Li-Griffiths constraint was relaxed to k = {k:.2}"
            ),
        }
    }
}

/// A fitted calibration and how it was obtained.
#[derive(Debug, Clone, PartialEq)]
pub struct FitResult {
    /// The calibration.
    pub calibration: Calibration,
    /// The model fitted (the one chosen, for [`Model::Auto`]).
    pub model: Model,
    /// Whether the geometric refinement's result was kept.
    pub refined: bool,
    /// RMS of `|calibrated| / field − 1` over the samples.
    pub residual_rms: f64,
    /// Number of samples fitted.
    pub samples: usize,
    /// What the user should know.
    pub warnings: Vec<Warning>,
    /// The field of the closed-form sphere fit (offset and radius only) of the same
    /// samples, which the judgement uses to make the paper's indices scale-free. Read off
    /// the moments this fit accumulated anyway, so it costs one pass, not a second fit.
    pub sphere_field: Option<f64>,
    /// The information matrix of the refinement's last pass, mapped to the calibration,
    /// when this fit has one (the nine-parameter model, refined on every sample): the
    /// judgement's error prediction then costs no pass of its own.
    pub information: Option<information::Information>,
    /// The sensor noise the fit estimated and the bias it removed (`None` without a
    /// geometric refinement, or when the correction could not be made).
    pub noise: Option<NoiseCorrection>,
}

/// The noise the fit estimated from its samples and the bias it removed for it
/// (`debias.rs`, `als.rs`).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct NoiseCorrection {
    /// The noise σ, input units, from the residual at the geometric optimum: the RMS of
    /// [`NoiseCorrection::sigma_axes`] (what one variance for every axis would be).
    pub sigma: f64,
    /// The noise σ of each axis (x, y, z), input units, from the residual at the geometric
    /// optimum (`debias.rs`: the axes of a sensor need not be equally noisy).
    pub sigma_axes: [f64; 3],
    /// The noise σ per axis, input units, that makes the closed form's corrected moment
    /// matrix singular (the adjusted least squares estimate), when that was the closed form.
    pub sigma_closed_form: Option<f64>,
    /// The full-sphere vector error ε between the geometric optimum and the corrected
    /// fit: the size of the bias removed, as a fraction of the field.
    pub correction: f64,
    /// The geometric optimum before the correction (the maximum-likelihood fit).
    pub optimum: Calibration,
}

/// Thinnest extent of the data, as a fraction of its RMS radius, below which the
/// samples count as lying on one plane (noise of common sensors is 0.5–2 % of the field).
const PLANAR_THICKNESS: f64 = 0.03;
/// Refinement guard: how far the refinement may move from the closed-form start.
const MAX_OFFSET_MOVE: f64 = 0.5;
const MAX_RADIUS_CHANGE: f64 = 1.5;
const MAX_AXIS_RATIO: f64 = 3.0;
/// Above this many samples the refinement first works on an angularly spread subset of
/// about this size (see `spread_subset`), then polishes on every sample; the closed
/// form, the field and the residual use every sample.
pub const REFINE_SAMPLES: usize = 50_000;
/// Cells of the equal-area grid that spreads the refinement's subset.
const SUBSET_CELLS: usize = 2000; // fits a u16 cell index

/// Fit a calibration to raw samples.
///
/// Errors name the problem with the data: too few samples, NaN or infinity, all
/// samples identical, samples on one plane, or no ellipsoid to be found.
///
/// ```
/// use magfit::{fit, FitOptions, Model};
/// use nalgebra::{Matrix3, Vector3};
///
/// // An ellipsoid: per-axis gains 1.2, 0.9, 1.0 and an offset.
/// let gains = Matrix3::from_diagonal(&Vector3::new(1.2, 0.9, 1.0));
/// let offset = Vector3::new(300.0, -120.0, 45.0);
/// let raw: Vec<_> = magfit::sphere_grid(500).iter().map(|u| gains * u * 1000.0 + offset).collect();
/// let result = fit(&raw, &FitOptions { model: Model::Axis, ..Default::default() })?;
/// assert!((result.calibration.offset - offset).norm() < 1e-6);
/// assert!(result.residual_rms < 1e-9);
/// # Ok::<(), magfit::Error>(())
/// ```
pub fn fit(samples: &[Vector3<f64>], options: &FitOptions) -> Result<FitResult, Error> {
    fit_from(samples, options, None)
}

/// [`fit`], with the refinement started from `warm` (a calibration of nearly the same
/// samples, as the robust fit has after leaving a few out) rather than from the closed
/// form: on a million samples that saves the subset's refinement. The closed form is
/// still made, for the runaway guard, and the result is the same optimum.
pub(crate) fn fit_from(
    samples: &[Vector3<f64>],
    options: &FitOptions,
    warm: Option<&Calibration>,
) -> Result<FitResult, Error> {
    fit_kept(samples, None, options, warm)
}

/// [`fit_from`] of the samples `keep` marks (every one without it), read in place: the
/// robust fit's inliers need no copy.
pub(crate) fn fit_kept(
    samples: &[Vector3<f64>],
    keep: Option<&[bool]>,
    options: &FitOptions,
    warm: Option<&Calibration>,
) -> Result<FitResult, Error> {
    fit_kept_again(samples, keep, options, warm, false, None).map(|(result, _)| result)
}

/// A fit's working frame and scatter matrix, and its plain optimum when it was asked to
/// prepare one, for another fit of the same samples.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Moments {
    centre: Vector3<f64>,
    scale: f64,
    scatter: nalgebra::SMatrix<f64, 10, 10>,
    found: Option<Found>,
}

/// [`fit_kept`], with the frame, scatter matrix and optimum of an earlier fit of the same
/// samples and `keep` when given (the robust fit corrects the inliers its last plain fit
/// took: on a million samples that saved five passes), and this fit's for the next;
/// `prepare` asks a plain fit to keep what a correction of its optimum starts from.
pub(crate) fn fit_kept_again(
    samples: &[Vector3<f64>],
    keep: Option<&[bool]>,
    options: &FitOptions,
    warm: Option<&Calibration>,
    prepare: bool,
    again: Option<&Moments>,
) -> Result<(FitResult, Moments), Error> {
    let needed = options.model.min_samples();
    let count = keep.map_or(samples.len(), |k| k.iter().filter(|&&k| k).count());
    if count < needed {
        return Err(Error::TooFewSamples { needed, got: count });
    }
    let (data, s) = match again {
        Some(m) => (Frame::kept(samples, keep, count, m.centre, m.scale), m.scatter),
        None => {
            let data = Frame::normalised_kept(samples, keep)?;
            let s = moments::scatter_frame(&data);
            (data, s)
        }
    };
    let mut moments = Moments { centre: data.centre, scale: data.scale, scatter: s, found: None };
    let thickness = crate::math::sqrt(sym_eigenvalues(&covariance(&s))[0].max(0.0));
    if thickness < PLANAR_THICKNESS {
        return Err(Error::Planar { thickness });
    }

    let fitted = match options.model {
        Model::Auto => {
            let n = data.len() as f64;
            let mut best: Option<(f64, Fitted)> = None;
            for model in [Model::Sphere, Model::Axis, Model::Ellipsoid] {
                let Ok(candidate) = fit_model(model, &data, &s, options, None, false, None) else {
                    continue;
                };
                let rss = refine::cost(&data, &candidate.ellipsoid).max(f64::MIN_POSITIVE);
                let k = refine::parameter_count(model) as f64;
                let bic = n * ln(rss / n) + k * ln(n);
                if best.as_ref().is_none_or(|(b, _)| bic < *b) {
                    best = Some((bic, candidate));
                }
            }
            best.map(|(_, f)| f).ok_or(Error::NotEllipsoid)?
        }
        model => {
            // The warm start in this fit's frame: |M·(h − b)|/F = 1 with h = m + s·x.
            let warm = warm.filter(|_| options.field.is_none()).map(|c| Ellipsoid {
                centre: (c.offset - data.centre) / data.scale,
                shape: c.matrix * (data.scale / c.field),
            });
            fit_model(model, &data, &s, options, warm, prepare, again.and_then(|m| m.found.as_ref()))?
        }
    };

    let spread_check =
        fitted.noise.as_ref().map(|b| (b.uncorrected, b.plain_closed, fitted.last_pass, fitted.model));
    moments.found = fitted.found;
    let result = finish(&data, &s, fitted, options)?;
    let result = spread_rule(samples, keep, options, &data, &s, result, spread_check)?;
    Ok((result, moments))
}

/// A correction smaller than the fit's own statistical spread is not made: it would add
/// the spread of its estimate for little gain (on clean data over a 60° band, 4 % to ε).
/// The optimum is kept, and the prediction counts the whole bias estimated.
fn spread_rule(
    samples: &[Vector3<f64>],
    keep: Option<&[bool]>,
    options: &FitOptions,
    data: &Frame<'_>,
    s: &nalgebra::SMatrix<f64, 10, 10>,
    result: FitResult,
    spread_check: Option<SpreadCheck>,
) -> Result<FitResult, Error> {
    let spread = result.information.and_then(|i| i.predict(None)).map(|p| p.independent);
    match (result.noise, spread) {
        (Some(n), Some(spread)) if n.correction < MIN_CORRECTION * spread => {
            let plain = FitOptions { noise_correction: false, ..*options };
            // The optimum was found already: the plain fit is its result, unless the plain
            // fit would have started elsewhere (Li–Griffiths' closed form instead of the
            // adjusted least squares) and guarded, or chosen its model, differently.
            let found = spread_check.and_then(|(optimum, plain_closed, last_pass, model)| {
                plain_optimum(plain_closed.as_ref(), &optimum, last_pass, model, options)
            });
            let mut optimum = match found {
                Some(fitted) => finish(data, s, fitted, &plain)?,
                None => fit_kept(samples, keep, &plain, Some(&n.optimum))?,
            };
            optimum.information = optimum.information.map(|i| i.with_bias_left(n.correction));
            Ok(optimum)
        }
        _ => Ok(result),
    }
}

/// What [`spread_rule`] needs of a corrected fit: the optimum it corrected, Li–Griffiths'
/// closed form of the same data (nine parameters), the refinement's last pass, the model.
type SpreadCheck = (Ellipsoid, Option<ellipsoid::LiGriffiths>, Option<refine::NormalEquations<9>>, Model);

/// The plain (uncorrected) fit whose optimum is `optimum`, found by a fit that corrected
/// it, when the plain fit would have kept it: same model, and Li–Griffiths' closed form
/// `lg` (its start without the correction) no runaway from it. `None` otherwise.
fn plain_optimum(
    lg: Option<&ellipsoid::LiGriffiths>,
    optimum: &Ellipsoid,
    last_pass: Option<refine::NormalEquations<9>>,
    model: Model,
    options: &FitOptions,
) -> Option<Fitted> {
    if options.model == Model::Auto {
        return None;
    }
    let mut warnings = Vec::new();
    if matches!(model, Model::Ellipsoid) {
        let lg = lg?;
        if runaway(&lg.ellipsoid, optimum).is_some() {
            return None;
        }
        if lg.k > 4.0 {
            warnings.push(Warning::ConstraintRelaxed { k: lg.k });
        }
    }
    Some(Fitted { model, ellipsoid: *optimum, refined: true, warnings, last_pass, noise: None, found: None })
}

/// A fit's result from its ellipsoid in the frame `data` (scatter `s`): the calibration
/// in raw units, the field, the residual, the noise correction made and the information
/// from the refinement's last pass.
fn finish(
    data: &Frame<'_>,
    s: &nalgebra::SMatrix<f64, 10, 10>,
    fitted: Fitted,
    options: &FitOptions,
) -> Result<FitResult, Error> {
    let offset = data.raw_point(&fitted.ellipsoid.centre);
    // |shape (x − centre)| ≈ 1 in normalised units, x = (h − mean) / scale. Fix the scale
    // by the determinant or the given field, working in normalised units so that extreme
    // inputs neither overflow nor underflow.
    let shape = fitted.ellipsoid.shape;
    let det = shape.determinant();
    let matrix = match options.field {
        Some(f) => shape * (f / data.scale),
        None => shape / cbrt(det),
    };
    let unit_field = options.field.unwrap_or_else(|| data.scale / cbrt(det));
    // One pass over the magnitudes, in normalised units so that extreme inputs do not
    // overflow: the fit's, as t = m − 1 (m ≈ 1, so sums of t and t² lose nothing to
    // cancellation), and the closed-form sphere's, whose mean is exactly the field that
    // fitting Model::Sphere without refinement would report.
    let e = fitted.ellipsoid;
    let sphere = sphere::fit(s).ok();
    let (sum_t, sum_t2, sum_sphere) = data
        .fold_chunks(
            |part| {
                let (mut sum_t, mut sum_t2, mut sum_sphere) = (0.0, 0.0, 0.0);
                for x in part.points() {
                    let t = (e.shape * (x - e.centre)).norm() - 1.0;
                    sum_t += t;
                    sum_t2 += t * t;
                    if let Some(sp) = &sphere {
                        sum_sphere += (sp.shape * (x - sp.centre)).norm();
                    }
                }
                (sum_t, sum_t2, sum_sphere)
            },
            |a, b| (a.0 + b.0, a.1 + b.1, a.2 + b.2),
        )
        .unwrap_or((0.0, 0.0, 0.0));
    let n = data.len() as f64;
    let mean = 1.0 + sum_t / n;
    // The mean magnitude is pulled up by the noise (by βᵢ, `debias.rs`); the field is
    // that of the true points.
    let beta = fitted.noise.as_ref().map_or(0.0, |b| b.geometric.magnitude_bias);
    let field = options.field.unwrap_or(unit_field * (mean - beta));
    let reference = if options.field.is_some() { 1.0 } else { mean };
    // Σ (m/ref − 1)² = Σ (t + 1 − ref)² / ref², expanded.
    let shift = 1.0 - reference;
    let squares = sum_t2 + 2.0 * shift * sum_t + n * shift * shift;
    let residual_rms = crate::math::sqrt((squares / (reference * reference) / n).max(0.0));
    let calibration = Calibration::new(offset, matrix, field).map_err(|_| Error::NotEllipsoid)?;
    let sphere_field = sphere.map(|sp| data.scale / cbrt(sp.shape.determinant()) * (sum_sphere / n));
    let sphere_field = sphere_field.filter(|f| f.is_finite() && *f > 0.0);
    let noise = fitted.noise.as_ref().and_then(|b| {
        let u = b.uncorrected;
        let det = u.shape.determinant();
        // The optimum's field as a fit reports it: its mean magnitude (from the last pass).
        let kappa = fitted.last_pass.as_ref().map_or(1.0, |p| 1.0 + p.sum / n);
        let before =
            Calibration::new(data.raw_point(&u.centre), u.shape / cbrt(det), data.scale / cbrt(det) * kappa)
                .ok()?;
        let correction = crate::vector_error(&before, &crate::Distortion::undone_by(&calibration));
        Some(NoiseCorrection {
            sigma: crate::math::sqrt(b.geometric.noise_variance.mean()) * data.scale,
            sigma_axes: b.geometric.noise_variance.map(|v| crate::math::sqrt(v) * data.scale).into(),
            sigma_closed_form: b.closed_form.map(|s2| crate::math::sqrt(s2) * data.scale),
            correction,
            optimum: before,
        })
        .filter(|c| c.correction.is_finite())
    });
    Ok(FitResult {
        calibration,
        model: fitted.model,
        refined: fitted.refined,
        residual_rms,
        samples: data.len(),
        warnings: fitted.warnings,
        sphere_field,
        information: fitted.last_pass.and_then(|pass| {
            // The pass was made at the geometric optimum: for a corrected fit, its shape
            // and mean magnitude are the optimum's, not the result's.
            let (shape, kappa) = match &fitted.noise {
                Some(b) if options.field.is_none() => (b.uncorrected.shape, 1.0 + pass.sum / n),
                Some(b) => (b.uncorrected.shape, reference),
                None => (e.shape, reference),
            };
            information::Information::from_refinement(&pass, &shape, kappa, data.len())
                .map(|i| i.with_correction(noise.map_or(0.0, |c| c.correction)))
        }),
        noise,
    })
}

/// The noise correction is made when its size (ε) is at least this share of the fit's
/// statistical spread (the RMS ε from independent residuals).
const MIN_CORRECTION: f64 = 1.0;

struct Fitted {
    model: Model,
    ellipsoid: Ellipsoid,
    refined: bool,
    warnings: Vec<Warning>,
    /// The refinement's last pass of the nine-parameter model over every sample.
    last_pass: Option<refine::NormalEquations<9>>,
    /// The noise bias the geometric optimum was corrected for.
    noise: Option<Noise>,
    /// The plain optimum, for a correction by a later fit of the same samples.
    found: Option<Found>,
}

/// A plain fit's optimum and its refinement's last pass, with the sums a noise correction
/// starts from ([`refine::CorrectionStart`]).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Found {
    ellipsoid: Ellipsoid,
    last_pass: Option<refine::NormalEquations<9>>,
    correction_start: refine::CorrectionStart,
}

/// What [`refine::debias`] found, with the optimum it corrected.
struct Noise {
    geometric: refine::Debiased,
    closed_form: Option<f64>,
    /// Li–Griffiths' closed form, the plain fit's start (the nine-parameter model).
    plain_closed: Option<ellipsoid::LiGriffiths>,
    uncorrected: Ellipsoid,
}

/// The closed form of `model` from the scatter matrix (no refinement, no guard, no
/// noise correction): what the robust fit's concentration steps choose their samples by.
pub(crate) fn closed_form(model: Model, s: &nalgebra::SMatrix<f64, 10, 10>) -> Result<Ellipsoid, Error> {
    match model {
        Model::Sphere => sphere::fit(s),
        Model::Axis => axis::fit(s),
        Model::Ellipsoid | Model::Auto => Ok(ellipsoid::fit(s)?.ellipsoid),
    }
}

/// The nine-parameter closed form: the adjusted least squares ellipsoid (`als.rs`),
/// consistent under noise, when it is one and lies near the Li–Griffiths fit of the same
/// scatter (by the refinement's runaway guard: on too little of the sphere the
/// unconstrained quadric can wander); else the Li–Griffiths fit. With the ALS noise
/// variance when that was used, and the Li–Griffiths fit.
fn ellipsoid_closed_form(s: &nalgebra::SMatrix<f64, 10, 10>) -> Result<ClosedForm, Error> {
    let lg = ellipsoid::fit(s)?;
    match als::fit(s) {
        Some(a) if near(&lg.ellipsoid, &a.ellipsoid) => {
            Ok((ellipsoid::LiGriffiths { ellipsoid: a.ellipsoid, k: 4.0 }, Some(a.noise_variance), lg))
        }
        _ => Ok((lg, None, lg)),
    }
}

/// The nine-parameter closed form chosen, its noise variance (ALS) and Li–Griffiths' fit.
type ClosedForm = (ellipsoid::LiGriffiths, Option<f64>, ellipsoid::LiGriffiths);

/// `prepare`: the refinement also sums what a noise correction of its optimum would start
/// from (for a later fit of the same samples, [`Found`]). `found`: the plain optimum of
/// an earlier fit of the same samples, which needs no refinement again.
fn fit_model(
    model: Model,
    data: &Frame<'_>,
    s: &nalgebra::SMatrix<f64, 10, 10>,
    options: &FitOptions,
    warm: Option<Ellipsoid>,
    prepare: bool,
    found: Option<&Found>,
) -> Result<Fitted, Error> {
    let (refine_it, correct) = (options.refine, options.noise_correction);
    let mut warnings = Vec::new();
    let mut closed_noise = None;
    let mut plain_closed = None;
    let start = match model {
        Model::Sphere => sphere::fit(s)?,
        Model::Axis => axis::fit(s)?,
        Model::Ellipsoid | Model::Auto => {
            let (lg, s2, plain) = if correct {
                ellipsoid_closed_form(s)?
            } else {
                let lg = ellipsoid::fit(s)?;
                (lg, None, lg)
            };
            plain_closed = Some(plain);
            if lg.k > 4.0 {
                warnings.push(Warning::ConstraintRelaxed { k: lg.k });
            }
            closed_noise = s2;
            lg.ellipsoid
        }
    };
    let fitted =
        |ellipsoid, refined, warnings, last_pass, noise: Option<(refine::Debiased, Ellipsoid)>| Fitted {
            model,
            ellipsoid,
            refined,
            warnings,
            last_pass,
            noise: noise.map(|(geometric, uncorrected)| Noise {
                geometric,
                closed_form: closed_noise,
                plain_closed,
                uncorrected,
            }),
            found: None,
        };
    if !refine_it {
        return Ok(fitted(start, false, warnings, None, None));
    }
    let give_up = |e: &Ellipsoid| runaway(&start, e).is_some();
    // The refinements that may end at the optimum on every sample also sum what the noise
    // correction's first pass would.
    let refine_all = |s: &Ellipsoid, budget| {
        refine::refine_weighted(model, data, s, budget, give_up, refine::Unweighted, correct || prepare)
    };
    let refined = if let Some(f) = found.filter(|f| runaway(&start, &f.ellipsoid).is_none()) {
        refine::Refined {
            ellipsoid: f.ellipsoid,
            converged: true,
            last_pass: f.last_pass,
            correction_start: Some(f.correction_start),
        }
    } else if let Some(w) = warm.filter(|w| runaway(&start, w).is_none()) {
        // A warm start is as near as a subset's optimum: on a large recording one pass
        // usually settles it (as after the subset); a small one refines to the end, so
        // that its information matrix comes from a pass at the optimum.
        let budget = if data.len() > REFINE_SAMPLES {
            refine::Budget::POLISH
        } else {
            refine::Budget::FROM_CLOSED_FORM
        };
        let fine = refine_all(&w, budget);
        if fine.converged || give_up(&fine.ellipsoid) {
            fine
        } else {
            refine_all(&fine.ellipsoid, refine::Budget::FROM_CLOSED_FORM)
        }
    } else if data.len() > REFINE_SAMPLES {
        // The subset finds the way (a partial coverage can need tens of iterations, each
        // a pass over the data); every sample then settles the optimum, usually in one
        // pass, whose normal equations also give the judgement its information matrix.
        // The subset alone would leave ε at its 50 000 samples' statistical error (README,
        // "Performance"). When one pass does not settle it, the subset misled: the full
        // refinement goes on from there, on every sample, so that the result is the full
        // data's (or the runaway it leads to), never a point between the two.
        let subset = spread_subset(data, &start);
        let coarse = refine::refine(
            model,
            &Frame::new(&subset, data.centre, data.scale),
            &start,
            refine::Budget::FROM_CLOSED_FORM,
            give_up,
        );
        if !coarse.converged || give_up(&coarse.ellipsoid) {
            refine::Refined { last_pass: None, correction_start: None, ..coarse }
        } else {
            let fine = refine_all(&coarse.ellipsoid, refine::Budget::POLISH);
            if fine.converged || give_up(&fine.ellipsoid) {
                fine
            } else {
                refine_all(&fine.ellipsoid, refine::Budget::FROM_CLOSED_FORM)
            }
        }
    } else {
        refine_all(&start, refine::Budget::FROM_CLOSED_FORM)
    };
    if let Some(reason) = runaway(&start, &refined.ellipsoid) {
        warnings.push(Warning::RefinementRejected { reason });
        return Ok(fitted(start, false, warnings, None, None));
    }
    if !refined.converged {
        warnings.push(Warning::RefinementNotConverged);
        return Ok(fitted(start, false, warnings, None, None));
    }
    // The optimum's noise bias removed (`debias.rs`), unless that correction is itself a
    // runaway. It is not bounded by the noise variance: on a cap, where `JᵀJ` is nearly
    // singular, the optimum's bias is amplified as much as the correction (a 90° cap at
    // σ = 2 % of the field: 4.9–9 % before, 0.2–1.9 % after; docs/noise.md).
    let debiased = correct
        .then(|| refine::debias(model, data, &refined.ellipsoid, refined.correction_start.as_ref()))
        .flatten();
    match debiased.filter(|d| runaway(&start, &d.ellipsoid).is_none()) {
        Some(d) => Ok(fitted(d.ellipsoid, true, warnings, refined.last_pass, Some((d, refined.ellipsoid)))),
        None => {
            let found = refined.correction_start.map(|correction_start| Found {
                ellipsoid: refined.ellipsoid,
                last_pass: refined.last_pass,
                correction_start,
            });
            Ok(Fitted { found, ..fitted(refined.ellipsoid, true, warnings, refined.last_pass, None) })
        }
    }
}

/// Whether the ALS ellipsoid is near enough the Li–Griffiths one to replace it: ε
/// between them at most [`MAX_CLOSED_FORM_CHANGE`]. The noise bias they differ by is
/// amplified on partial coverage (9 % on a 90° cap at σ = 2 % of the field, the worst
/// of the issue's grids); a larger difference is the unconstrained quadric wandering (a
/// magnet fixed to the sensor, where the residual is no noise, moved the offset by 18 %).
fn near(lg: &Ellipsoid, als: &Ellipsoid) -> bool {
    let calibration = |e: &Ellipsoid| {
        let g = cbrt(e.shape.determinant());
        Calibration::new(e.centre, e.shape / g, 1.0 / g).ok()
    };
    let (Some(a), Some(b)) = (calibration(lg), calibration(als)) else { return false };
    let eps = crate::vector_error(&a, &crate::Distortion::undone_by(&b));
    runaway(lg, als).is_none() && eps <= MAX_CLOSED_FORM_CHANGE
}

/// See [`near`].
const MAX_CLOSED_FORM_CHANGE: f64 = 0.15;

/// At most about [`REFINE_SAMPLES`] raw samples, spread over the sphere: the calibrated
/// directions (by the closed-form fit) fall into equal-area cells, and each cell keeps an
/// even selection through the recording of at most its share: a sensor left lying still
/// for a minute weighs no more than a turn through every orientation while the
/// refinement finds its way.
fn spread_subset(data: &Frame<'_>, start: &Ellipsoid) -> Vec<Vector3<f64>> {
    let grid = crate::grid::EqualAreaGrid::new(SUBSET_CELLS);
    let share = REFINE_SAMPLES.div_ceil(SUBSET_CELLS);
    let cell = |x: Vector3<f64>| {
        let u = start.shape * (x - start.centre);
        grid.cell(&(u / u.norm().max(f64::MIN_POSITIVE)))
    };
    // One cell lookup per sample: it is the costly part.
    let cells: Vec<u16> = data
        .fold_chunks(
            |part| part.points().map(|x| cell(x) as u16).collect::<Vec<u16>>(),
            |mut a, b| {
                a.extend(b);
                a
            },
        )
        .unwrap_or_default();
    let mut count = alloc::vec![0usize; SUBSET_CELLS];
    for &c in &cells {
        count[usize::from(c)] += 1;
    }
    let stride: Vec<usize> = count.iter().map(|&c| c.div_ceil(share).max(1)).collect();
    let mut seen = alloc::vec![0usize; SUBSET_CELLS];
    let mut subset = Vec::with_capacity(REFINE_SAMPLES + SUBSET_CELLS);
    for (x, &c) in data.points().zip(&cells) {
        let c = usize::from(c);
        if seen[c] % stride[c] == 0 {
            subset.push(data.raw_point(&x));
        }
        seen[c] += 1;
    }
    subset
}

/// Whether a refinement ran off from its start (see [`RunawayReason`]).
fn runaway(start: &Ellipsoid, end: &Ellipsoid) -> Option<RunawayReason> {
    let radius = |e: &Ellipsoid| 1.0 / cbrt(e.shape.determinant());
    let (r0, r1) = (radius(start), radius(end));
    let moved = (end.centre - start.centre).norm() / r0;
    if moved > MAX_OFFSET_MOVE {
        return Some(RunawayReason::OffsetMoved(moved));
    }
    let change = (r1 / r0).max(r0 / r1);
    if change > MAX_RADIUS_CHANGE {
        return Some(RunawayReason::RadiusChanged(change));
    }
    let eig = sym_eigenvalues(&end.shape);
    let ratio = eig[2] / eig[0];
    let start_eig = sym_eigenvalues(&start.shape);
    if ratio > MAX_AXIS_RATIO && ratio > start_eig[2] / start_eig[0] * 1.2 {
        return Some(RunawayReason::AxisRatio(ratio));
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use magfit_lab::sim::{random_distortion, Coverage, Random, Simulation};

    /// A simulated recording at 1 % noise.
    fn recording(coverage: Coverage, n: usize, seed: u64) -> Vec<Vector3<f64>> {
        let mut s = Simulation::new(coverage, n, seed);
        // As `magfit simulate --random-distortion --seed SEED` draws it.
        s.parts = random_distortion(&mut Random::new(seed ^ 0x6d61_6766_6974), s.field);
        s.noise = 0.01 * s.field;
        s.run().samples
    }

    /// What refining on every sample straight from the closed form gives.
    fn every_sample(data: &Frame<'_>, s: &nalgebra::SMatrix<f64, 10, 10>) -> (Ellipsoid, refine::Refined) {
        let start = ellipsoid_closed_form(s).unwrap().0.ellipsoid;
        let direct = refine::refine(Model::Ellipsoid, data, &start, refine::Budget::FROM_CLOSED_FORM, |e| {
            runaway(&start, e).is_some()
        });
        (start, direct)
    }

    #[test]
    fn a_correction_from_an_earlier_plain_fit_is_the_fresh_correction() {
        // The robust fit corrects the inliers of its last plain fit from that fit's frame,
        // scatter matrix and optimum: the calibration a corrected fit made afresh has.
        // A 60° band at σ 6 % of the field: a correction the spread rule keeps.
        for n in [20_000, 3 * REFINE_SAMPLES] {
            let mut s = Simulation::new(Coverage::Band(60.0), n, 21);
            s.parts = random_distortion(&mut Random::new(21), s.field);
            s.noise = 0.06 * s.field;
            let samples = s.run().samples;
            let keep: Vec<bool> = (0..n).map(|i| i % 97 != 0).collect();
            let plain = FitOptions { noise_correction: false, ..FitOptions::default() };
            let (first, moments) = fit_kept_again(&samples, Some(&keep), &plain, None, true, None).unwrap();
            assert!(moments.found.is_some(), "{n}: the plain fit kept its optimum");
            let options = FitOptions::default();
            let warm = Some(&first.calibration);
            let (again, _) =
                fit_kept_again(&samples, Some(&keep), &options, warm, false, Some(&moments)).unwrap();
            let fresh = fit_kept(&samples, Some(&keep), &options, None).unwrap();
            assert!(fresh.noise.is_some() && again.noise.is_some(), "{n}: corrected");
            let (a, b) = (again.calibration, fresh.calibration);
            let offset = (a.offset - b.offset).amax() / b.field;
            let matrix = (a.matrix - b.matrix).amax();
            assert!(offset < 1e-8 && matrix < 1e-8, "{n}: {offset:e} {matrix:e}");
        }
    }

    #[test]
    fn a_large_recording_ends_at_the_optimum_of_every_sample() {
        let samples = recording(Coverage::Walk, 3 * REFINE_SAMPLES, 13);
        let data = Frame::normalised(&samples).unwrap();
        let s = moments::scatter(data.points());
        let (start, direct) = every_sample(&data, &s);
        assert!(direct.converged);
        let fitted =
            fit_model(Model::Ellipsoid, &data, &s, &FitOptions::default(), None, false, None).unwrap();
        assert!(fitted.refined && fitted.last_pass.is_some());
        // Normalised units: 1 is about the field. The fit removes the optimum's noise bias:
        // compare with the optimum of every sample so corrected.
        let target = refine::debias(Model::Ellipsoid, &data, &direct.ellipsoid, None).unwrap().ellipsoid;
        let gap = |e: &Ellipsoid| (e.centre - target.centre).amax().max((e.shape - target.shape).amax());
        assert!(gap(&fitted.ellipsoid) < 1e-6, "{:e}", gap(&fitted.ellipsoid));
        // The subset's own optimum is farther off, by about its statistical error: the
        // pass over every sample is what closes the gap.
        let subset = spread_subset(&data, &start);
        let coarse = refine::refine(
            Model::Ellipsoid,
            &Frame::new(&subset, data.centre, data.scale),
            &start,
            refine::Budget::FROM_CLOSED_FORM,
            |_| false,
        );
        let off = (coarse.ellipsoid.centre - direct.ellipsoid.centre)
            .amax()
            .max((coarse.ellipsoid.shape - direct.ellipsoid.shape).amax());
        assert!(off > 1e-5, "{off:e}");
    }

    #[test]
    fn a_misleading_subset_gives_way_to_every_sample() {
        // Two circles of a million samples: the subset's refinement settles on an
        // ellipsoid the full data do not support (from this recording as `magfit
        // simulate` writes it, the subset alone put the offset 11 % of the field from the
        // truth, ε = 9.9 %); on every sample it runs off, and the fit must say so rather
        // than keep the subset's answer.
        let samples = recording(Coverage::Circles(2), 1_000_000, 13);
        let data = Frame::normalised(&samples).unwrap();
        let s = moments::scatter(data.points());
        let (start, direct) = every_sample(&data, &s);
        assert!(runaway(&start, &direct.ellipsoid).is_some());
        let fitted =
            fit_model(Model::Ellipsoid, &data, &s, &FitOptions::default(), None, false, None).unwrap();
        assert!(!fitted.refined);
        assert!(
            fitted.warnings.iter().any(|w| matches!(w, Warning::RefinementRejected { .. })),
            "{:?}",
            fitted.warnings
        );
    }
}
