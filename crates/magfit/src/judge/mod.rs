//! Judging calibration data: is it good enough to trust, and if not, why and where to
//! rotate next.
//!
//! * [`indices`] — the paper's X, Y, Z (eq. 6–8) and their normalisation;
//! * [`hull`] — the convex-hull volume behind Z;
//! * [`fuzzy`] — a small fuzzy inference engine (TSK and Mamdani);
//! * [`rules`] — the paper's 27-rule system, its output a prediction of ε;
//! * [`fisher`] — ε predicted from the fit's own information matrix;
//! * [`coverage`] — equal-area coverage and the missing directions;
//! * [`clip`] — what a clipped axis leaves to extrapolation;
//! * [`verdict`] — accept or reject, with reasons.

pub mod clip;
pub mod coverage;
pub mod fisher;
pub mod fuzzy;
pub mod hull;
pub mod indices;
mod quickhull;
pub mod rules;
pub mod verdict;

use crate::fit::{fit, FitOptions, FitResult, Model};
use crate::{Calibration, Error};
use alloc::string::String;
use alloc::vec::Vec;
use coverage::MissingDirection;
use indices::{Indices, Normalisation};
use nalgebra::Vector3;
pub use verdict::Verdict;

/// How to judge.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JudgeOptions {
    /// Known field strength, input units (the radius for normalising Y and Z).
    pub field: Option<f64>,
    /// The full-sphere vector error ε a user accepts (default 0.01).
    pub max_error: f64,
    /// Normalise with the paper's constants 648, 555, 3.28e6.
    pub paper_constants: bool,
}

impl Default for JudgeOptions {
    fn default() -> Self {
        JudgeOptions { field: None, max_error: 0.01, paper_constants: false }
    }
}

/// The judgement of one set of samples (a whole file or a window of it).
#[derive(Debug, Clone, PartialEq)]
pub struct Judgement {
    /// First sample, 0-based.
    pub start: usize,
    /// One past the last sample.
    pub end: usize,
    /// The paper's indices.
    pub indices: Indices,
    /// The paper's fuzzy system's prediction of ε.
    pub fuzzy_error: f64,
    /// Each of the 27 rules' firing strength.
    pub rule_firing: Vec<f64>,
    /// ε predicted from the fit's information matrix (`None`: undetermined), with what a
    /// model of fewer parameters cannot represent.
    pub predicted_error: Option<f64>,
    /// The statistical prediction's parts (see [`fisher`]).
    pub prediction: Option<fisher::Prediction>,
    /// Fraction of equal-area cells holding a calibrated direction.
    pub coverage: f64,
    /// The largest empty regions.
    pub missing_directions: Vec<MissingDirection>,
    /// Accept or reject.
    pub verdict: Verdict,
    /// Why, for a person.
    pub reasons: Vec<String>,
    /// The fit of these samples.
    pub fit: Result<FitResult, Error>,
    /// What a robust fit left out (`None`: every sample was fitted).
    pub outliers: Option<Outliers>,
    /// What the gyroscope showed, when one was given ([`crate::pipeline::calibrate_gyro`]).
    pub gyro: Option<GyroCheck>,
    /// What the rests showed, when the recording had times and rests
    /// ([`crate::pipeline::calibrate_timed`]); for a window, the whole recording's.
    pub rests: Option<crate::rests::RestCheck>,
    /// What a clipped axis leaves to extrapolation, added to `predicted_error`
    /// ([`clip`]; `None` without a clipped axis).
    pub clip: Option<clip::ClipExtrapolation>,
}

/// What else a judgement is made with, beside the samples and their fit.
#[derive(Debug, Clone, Default)]
pub(crate) struct Context<'a> {
    /// The whole recording's calibration (for a window): the angles and the normalisation.
    pub reference: Option<&'a Calibration>,
    /// What a robust fit left out of the recording.
    pub outliers: Option<&'a Outliers>,
    /// When the fit is a gyroscope-aided calibration: what it showed and the error it
    /// predicts of itself.
    pub gyro: Option<(GyroCheck, Option<f64>)>,
    /// What the recording's rests showed.
    pub rests: Option<&'a crate::rests::RestCheck>,
}

/// The gyroscope-aided calibration behind a judgement ([`crate::fit::gyro`]): the
/// judgement's `fit` is its calibration and its prediction the jackknife's.
#[derive(Debug, Clone, PartialEq)]
pub struct GyroCheck {
    /// Readings fitted.
    pub samples: usize,
    /// Segments, each with a field of its own.
    pub segments: usize,
    /// The readings' lag behind the gyroscope, seconds.
    pub lag: f64,
    /// RMS of the vector residual, input units.
    pub residual_rms: f64,
    /// The gyroscope's bias taken out, rad/s (`None`: never still, none taken out).
    pub gyro_bias: Option<Vector3<f64>>,
    /// The segments' field strengths' RMS spread about their mean, a fraction.
    pub field_spread: f64,
    /// The rotation from the magnetometer's calibrated axes to the gyroscope's.
    pub alignment: nalgebra::UnitQuaternion<f64>,
    /// ε of the magnitude-only fit of the same readings against this calibration (`None`:
    /// there was none).
    pub blind_difference: Option<f64>,
}

/// What a robust fit left out of the judged samples, and why.
#[derive(Debug, Clone, PartialEq)]
pub struct Outliers {
    /// Samples given.
    pub samples: usize,
    /// Samples left out of the fit.
    pub dropped: usize,
    /// What was found.
    pub faults: Vec<crate::faults::Fault>,
}

impl Outliers {
    /// The share of samples left out.
    pub fn fraction(&self) -> f64 {
        self.dropped as f64 / self.samples.max(1) as f64
    }
}

/// Judge `samples` with a fit already made of them (with whatever model and options the
/// caller chose); the pipeline (`magfit::calibrate`) fits and judges in one call.
///
/// ```
/// use magfit::judge::{judge, JudgeOptions, Verdict};
/// use magfit::{fit, FitOptions, Model};
/// use nalgebra::Vector3;
///
/// let samples: Vec<_> = magfit::sphere_grid(400).iter().map(|u| u * 30.0).collect();
/// let sphere = fit(&samples, &FitOptions { model: Model::Sphere, ..FitOptions::default() });
/// assert_eq!(judge(&samples, sphere, &JudgeOptions::default()).verdict, Verdict::Accept);
///
/// // A little deterministic noise, then only a cap of the sphere.
/// let full: Vec<_> = magfit::sphere_grid(600).iter().enumerate()
///     .map(|(i, u)| u * 50.0 + Vector3::new(3.0, 1.0, -2.0) + Vector3::repeat(0.2 * ((i * 7919 % 13) as f64 - 6.0) / 6.0))
///     .collect();
/// let cap: Vec<_> = full.iter().copied().filter(|h| h.z > 20.0).collect();
/// let j = judge(&cap, fit(&cap, &FitOptions::default()), &JudgeOptions::default());
/// assert_eq!(j.verdict, Verdict::Reject);
/// assert!(j.missing_directions[0].direction.z < -0.5);
/// ```
pub fn judge(
    samples: &[Vector3<f64>],
    fitted: Result<FitResult, Error>,
    options: &JudgeOptions,
) -> Judgement {
    assess(samples, (0, samples.len()), fitted, options, Context::default())
}

/// The judgement of `samples`, the part `range` of a recording (the bounds are only
/// reported), fitted by `fitted`, with what `context` adds.
pub(crate) fn assess(
    samples: &[Vector3<f64>],
    (start, end): (usize, usize),
    fitted: Result<FitResult, Error>,
    options: &JudgeOptions,
    context: Context<'_>,
) -> Judgement {
    let Context { reference, outliers, gyro, rests } = context;
    let own = fitted.as_ref().ok().map(|f| f.calibration);
    // The best calibration known for angles and directions: the whole file's, else this one's.
    let calibration = reference.copied().or(own);
    // The plain mean is only a fallback, when nothing could be fitted: a pass spent on demand.
    let mean = || {
        let n = samples.len().max(1) as f64;
        samples.iter().fold(Vector3::zeros(), |a, h| a + h / n)
    };
    let centre = calibration.map_or_else(mean, |c| c.offset);
    let radius = options
        .field
        .or(reference.map(|c| c.field))
        .or(fitted.as_ref().ok().and_then(|f| f.sphere_field))
        .or_else(|| {
            fit(samples, &FitOptions { model: Model::Sphere, refine: false, ..FitOptions::default() })
                .ok()
                .map(|f| f.calibration.field)
        });
    let normalisation = match (options.paper_constants, radius) {
        (true, _) => Normalisation::Paper,
        (false, Some(radius)) => Normalisation::ScaleFree { radius },
        // No radius to be had (a plane, identical samples): the data's own RMS radius.
        (false, None) => {
            let m = mean();
            let rms = crate::math::sqrt(
                samples.iter().map(|h| (h - m).norm_squared()).sum::<f64>() / samples.len().max(1) as f64,
            );
            Normalisation::ScaleFree { radius: rms.max(f64::MIN_POSITIVE) }
        }
    };
    let indices = indices::indices(samples, &centre, normalisation);
    let system = rules::paper_system();
    let (fuzzy_error, rule_firing) =
        rules::fuzzy_error(&system, &rules::OUTPUTS, [indices.x_norm, indices.y_norm, indices.z_norm]);
    // Each sample's coverage cell straight from the sample (the directions themselves are
    // not kept), in the directional part's pass when there is one.
    let m = if calibration.is_none() { mean() } else { Vector3::zeros() };
    let direction = |h: &Vector3<f64>| match &calibration {
        Some(c) => c.apply(h),
        None => h - m,
    };
    let information = fitted.as_ref().ok().and_then(|f| f.information);
    let (statistical, occupied) = match (information, own) {
        // The aided fit predicts its own error: only the coverage is wanted here.
        _ if gyro.is_some() => (None, coverage::occupied_cells(samples, direction)),
        (Some(information), Some(c)) => {
            // The pass's own calibrated direction when the cells are this fit's.
            let own_cells = reference.is_none();
            // The directional scores at the geometric optimum, before its noise bias was
            // removed: at the corrected calibration the residual, binned by the noisy
            // direction, holds a pattern of order σ² (noise along a stretched axis moves
            // samples between cells with it) that the optimum absorbs and a misfit would not.
            let at = fitted.as_ref().ok().and_then(|f| f.noise).map_or(c, |n| n.optimum);
            let (directional, occupied) = fisher::ClusterScores::with_cells(samples, &at, |h, y| {
                coverage::cell_of(&if own_cells { *y } else { direction(h) })
            });
            (information.predict(directional.as_ref()), occupied)
        }
        (_, c) => {
            (c.and_then(|c| fisher::predict(samples, &c)), coverage::occupied_cells(samples, direction))
        }
    };
    let (coverage, missing_directions) = coverage::coverage_of_occupied(&occupied);
    // What a model with fewer parameters cannot represent: its calibration against the
    // nine-parameter fit of the same samples. The prediction adds it (in quadrature: the
    // two are independent), so that an offset-only calibration of a soft-iron sensor is
    // not accepted for its small statistical error.
    let lack_of_fit =
        fitted.as_ref().ok().filter(|f| matches!(f.model, Model::Sphere | Model::Axis)).and_then(|f| {
            let full = fit(samples, &FitOptions { field: options.field, ..FitOptions::default() }).ok()?;
            let e = crate::vector_error(&f.calibration, &crate::Distortion::undone_by(&full.calibration));
            e.is_finite().then_some((f.model, e))
        });
    let predicted_error = match (&gyro, statistical, lack_of_fit) {
        (Some((_, p)), _, _) => *p,
        (None, Some(p), Some((_, l))) => Some(crate::math::sqrt(p.error * p.error + l * l)),
        (None, p, _) => p.map(|p| p.error),
    };
    // The directions past a clipped axis: what the fit's move under a further clip
    // extrapolates to, added in quadrature as the lack of fit is.
    let clip = match (&gyro, outliers, fitted.as_ref()) {
        (None, Some(o), Ok(f)) if f.model == Model::Ellipsoid => {
            clip::extrapolation(samples, f, &o.faults, options.field)
        }
        _ => None,
    };
    let predicted_error =
        predicted_error.map(|p| clip.map_or(p, |c| crate::math::sqrt(p * p + c.error * c.error)));
    // A rest on a different field: the field is not uniform, and the prediction, which
    // knows only the noise, is widened (not for the gyroscope's fit, which the field's
    // differences do not pull).
    let rests = rests.cloned().map(|mut r| {
        if gyro.is_none() && r.margin.is_none() && r.uneven(predicted_error) {
            r.margin = Some(crate::rests::SITE_MARGIN);
        }
        r
    });
    let predicted_error = predicted_error.map(|p| p * rests.as_ref().and_then(|r| r.margin).unwrap_or(1.0));
    // Only for samples that make no shell: the pass is not spent on the common case.
    let no_shell = fitted.as_ref().map_or(true, |f| f.residual_rms > verdict::NOT_A_SHELL);
    let raw_spread_deg = no_shell.then(|| raw_spread_deg(samples)).flatten();
    // Only for a fit with almost no residual: a real sensor's noise keeps it far above.
    let normalised =
        fitted.as_ref().is_ok_and(|f| f.residual_rms < verdict::NORMALISED) && normalised(samples);
    let (verdict, reasons) = verdict::verdict(&verdict::Evidence {
        fit: &fitted,
        normalised,
        predicted_error,
        fuzzy_error,
        coverage,
        missing: &missing_directions,
        max_error: options.max_error,
        outliers,
        lack_of_fit,
        clip,
        prediction: statistical,
        raw_spread_deg,
        gyro: gyro.as_ref().map(|(g, _)| g),
        rests: rests.as_ref(),
    });
    Judgement {
        start,
        end,
        indices,
        fuzzy_error,
        rule_firing,
        predicted_error,
        prediction: statistical,
        coverage,
        missing_directions,
        verdict,
        reasons,
        fit: fitted,
        outliers: None,
        gyro: gyro.map(|(g, _)| g),
        rests,
        clip,
    }
}

/// Whether every raw reading has length 1 to within [`verdict::NORMALISED`]: readings
/// divided by their length before they were recorded.
fn normalised(samples: &[Vector3<f64>]) -> bool {
    !samples.is_empty() && samples.iter().all(|h| (h.norm() - 1.0).abs() < verdict::NORMALISED)
}

/// The RMS angle, degrees, of the raw readings' directions about their mean direction
/// (`None` without a mean direction).
fn raw_spread_deg(samples: &[Vector3<f64>]) -> Option<f64> {
    let unit = |h: &Vector3<f64>| {
        let n = h.norm();
        (n > 0.0).then(|| h / n)
    };
    let sum = samples.iter().filter_map(unit).fold(Vector3::zeros(), |a, u| a + u);
    let mean = unit(&sum)?;
    let (total, count) = samples
        .iter()
        .filter_map(unit)
        .map(|u| libm::acos(u.dot(&mean).clamp(-1.0, 1.0)))
        .fold((0.0, 0usize), |(t, c), a| (t + a * a, c + 1));
    (count > 0).then(|| crate::math::sqrt(total / count as f64).to_degrees())
}
