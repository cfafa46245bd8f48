//! The calibration pipeline, top to bottom: fit (robustly unless told otherwise), judge
//! the fit and the spread of the data, and, when asked, judge windows of the recording
//! against the whole's calibration. The command line, the streaming calibrator and the
//! Python binding all calibrate through [`calibrate`].
//!
//! 1. **Fit** — [`crate::fit::robust::fit_robust`] leaves out glitches, spikes and
//!    disturbed stretches and fits the rest; with `robust: false`, [`crate::fit()`] of every
//!    sample with the model chosen.
//! 2. **Judge** — [`crate::judge`] of the samples fitted: the paper's indices and fuzzy
//!    judge, the error predicted from the fit's information, the coverage, the verdict.
//! 3. **Windows** — each window of `window` samples fitted on its own (the samples the
//!    whole's fit kept) and judged with the whole's calibration for its angles, on every
//!    core with the `parallel` feature; the results do not depend on the cores.

use crate::fit::gyro::{fit_gyro, GyroFit, GyroOptions, Motion};
use crate::fit::robust::{fit_robust, RobustOptions};
use crate::fit::{fit, FitOptions, FitResult, Model};
use crate::judge::{self, GyroCheck, JudgeOptions, Judgement, Outliers};
use crate::{Calibration, Error};
use alloc::vec::Vec;
use nalgebra::Vector3;

/// What to compute.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Options {
    /// The model of the whole's fit (default [`Model::Ellipsoid`]; windows are always
    /// judged with the ellipsoid).
    pub model: Model,
    /// Refine the closed-form fit geometrically (default `true`).
    pub refine: bool,
    /// The judgement's options; its `field` is the known field strength of every fit.
    pub judge: JudgeOptions,
    /// Leave out glitches, spikes and disturbed stretches (default `true`).
    pub robust: bool,
    /// Judge consecutive windows of this many samples as well (see [`window_ranges`]).
    pub window: Option<usize>,
    /// Return which samples the fit used ([`Calibrated::inliers`]); one byte a sample.
    pub inlier_flags: bool,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            model: Model::Ellipsoid,
            refine: true,
            judge: JudgeOptions::default(),
            robust: true,
            window: None,
            inlier_flags: false,
        }
    }
}

impl Options {
    /// The options of the whole's fit.
    pub fn fit_options(&self) -> FitOptions {
        FitOptions { model: self.model, refine: self.refine, field: self.judge.field }
    }
}

/// What [`calibrate`] found.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibrated {
    /// The judgement of the whole: its `fit` is the calibration (or why there is none),
    /// its `outliers` what a robust fit left out.
    pub judgement: Judgement,
    /// The judgements of the windows, in order (empty unless asked for).
    pub windows: Vec<Judgement>,
    /// Per sample, whether the fit used it (only with [`Options::inlier_flags`]).
    pub inliers: Option<Vec<bool>>,
}

impl Calibrated {
    /// The whole's fit, or why none could be made.
    pub fn fit(&self) -> Result<&FitResult, &Error> {
        self.judgement.fit.as_ref()
    }

    /// The whole's calibration, when one could be fitted.
    pub fn calibration(&self) -> Option<&Calibration> {
        self.fit().ok().map(|f| &f.calibration)
    }
}

/// Calibrate `samples` (in time order) and judge the result. The samples are taken so
/// that the judgement can gather the inliers in place (on a million samples a copy is
/// 24 MB).
///
/// ```
/// use magfit::pipeline::{calibrate, Options};
/// use magfit::judge::Verdict;
/// use nalgebra::Vector3;
///
/// let offset = Vector3::new(3.0, -1.0, 2.0);
/// let mut samples: Vec<_> = magfit::sphere_grid(600).iter().map(|u| u * 50.0 + offset).collect();
/// samples[100] = Vector3::new(400.0, 0.0, 0.0); // a spike
/// let out = calibrate(samples, &Options { window: Some(200), ..Options::default() });
/// assert_eq!(out.judgement.verdict, Verdict::Accept);
/// assert!((out.calibration().unwrap().offset - offset).norm() < 1e-6);
/// assert_eq!(out.judgement.outliers.as_ref().unwrap().dropped, 1);
/// assert_eq!(out.windows.len(), 3);
/// ```
pub fn calibrate(samples: Vec<Vector3<f64>>, options: &Options) -> Calibrated {
    let n = samples.len();
    let judge_options = &options.judge;
    if !options.robust {
        let fitted = fit(&samples, &options.fit_options());
        let reference = fitted.as_ref().ok().map(|f| f.calibration);
        let windows = windows_of(&samples, None, options.window, reference.as_ref(), judge_options);
        let judgement = judge::assess(&samples, (0, n), fitted, None, judge_options, None);
        let inliers = options.inlier_flags.then(|| alloc::vec![true; n]);
        return Calibrated { judgement, windows, inliers };
    }
    match fit_robust(&samples, &options.fit_options(), &RobustOptions::default()) {
        Err(e) => {
            let windows = windows_of(&samples, None, options.window, None, judge_options);
            let judgement = judge::assess(&samples, (0, n), Err(e), None, judge_options, None);
            Calibrated { judgement, windows, inliers: None }
        }
        Ok(robust) => {
            let windows = windows_of(
                &samples,
                Some(&robust.inliers),
                options.window,
                Some(&robust.fit.calibration),
                judge_options,
            );
            let outliers = Outliers { samples: n, dropped: robust.dropped(), faults: robust.faults };
            let mut inliers = robust.inliers;
            let mut samples = samples;
            let mut keep = inliers.iter();
            samples.retain(|_| keep.next().copied().unwrap_or(true));
            // The flags are not needed by the judgement: gone before its passes unless asked for.
            if !options.inlier_flags {
                inliers = Vec::new();
            }
            let mut judgement =
                judge::assess(&samples, (0, n), Ok(robust.fit), None, judge_options, Some(&outliers));
            judgement.outliers = Some(outliers);
            Calibrated { judgement, windows, inliers: options.inlier_flags.then_some(inliers) }
        }
    }
}

/// The windows `[k·size, (k+1)·size)` of `len` samples; a shorter last window is dropped
/// when it has fewer than half `size` samples.
///
/// ```
/// assert_eq!(magfit::pipeline::window_ranges(500, 200), [(0, 200), (200, 400), (400, 500)]);
/// assert_eq!(magfit::pipeline::window_ranges(450, 200), [(0, 200), (200, 400)]);
/// ```
pub fn window_ranges(len: usize, size: usize) -> Vec<(usize, usize)> {
    let size = size.max(1);
    (0..len)
        .step_by(size)
        .map(|start| (start, (start + size).min(len)))
        .filter(|(s, e)| e - s >= size.div_ceil(2))
        .collect()
}

/// Each window of `size` samples judged on its own: fitted (the samples `inliers` keeps,
/// when given) and judged with `reference` for its angles and normalisation.
fn windows_of(
    samples: &[Vector3<f64>],
    inliers: Option<&[bool]>,
    size: Option<usize>,
    reference: Option<&Calibration>,
    options: &JudgeOptions,
) -> Vec<Judgement> {
    let Some(size) = size else { return Vec::new() };
    let one = |&(start, end): &(usize, usize)| {
        let window: alloc::borrow::Cow<'_, [Vector3<f64>]> = match inliers {
            Some(keep) => alloc::borrow::Cow::Owned(
                (start..end).filter(|&i| keep.get(i).copied().unwrap_or(true)).map(|i| samples[i]).collect(),
            ),
            None => alloc::borrow::Cow::Borrowed(&samples[start..end]),
        };
        let fitted = fit(&window, &FitOptions { field: options.field, ..FitOptions::default() });
        judge::assess(&window, (start, end), fitted, reference, options, None)
    };
    crate::par::map_each(&window_ranges(samples.len(), size), one)
}

/// A gyroscope beside the magnetometer: per sample given to [`calibrate_gyro`], its time
/// (seconds, ascending) and the angular rate (rad/s, the sensor's frame).
#[derive(Debug, Clone, Copy)]
pub struct Gyro<'a> {
    /// Seconds.
    pub times: &'a [f64],
    /// rad/s.
    pub rates: &'a [Vector3<f64>],
    /// How to fit.
    pub options: GyroOptions,
}

/// [`calibrate`] with a gyroscope (windows with the whole's lag): the blind pipeline first (its robust fit says which
/// samples to trust and starts the aided fit), then the gyroscope-aided calibration
/// ([`crate::fit::gyro`]) of the samples it kept, judged with the error the aided fit
/// predicts of itself and the blind fit's difference from it
/// ([`Judgement::gyro`]). Windows are fitted and judged alike. When the gyroscope cannot
/// be used (too few fresh readings, rotations that determine nothing), the blind
/// judgement stands, with the reason.
pub fn calibrate_gyro(samples: Vec<Vector3<f64>>, gyro: &Gyro<'_>, options: &Options) -> Calibrated {
    let n = samples.len();
    if gyro.times.len() != n || gyro.rates.len() != n {
        let mut blind = calibrate(samples, options);
        blind.judgement.reasons.insert(
            0,
            alloc::format!(
                "the gyroscope could not be used ({} times and {} rates for {n} samples): judged from the \
                 magnetometer alone",
                gyro.times.len(),
                gyro.rates.len()
            ),
        );
        return blind;
    }
    let blind = calibrate(samples.clone(), &Options { window: None, inlier_flags: true, ..*options });
    let keep = blind.inliers.clone().unwrap_or_else(|| alloc::vec![true; n]);
    let start = blind.calibration().copied();
    let judge_range = |range: (usize, usize),
                       segment: f64,
                       lag: Option<f64>,
                       outliers: Option<&Outliers>|
     -> Result<Judgement, Error> {
        let (a, b) = range;
        let keep_row = |i: usize| i >= a && i < b && keep.get(i).copied().unwrap_or(true);
        let motion = Motion { times: gyro.times, readings: &samples, gyro: gyro.rates, keep: &keep_row };
        let fallback = Calibration::new(Vector3::zeros(), nalgebra::Matrix3::identity(), 1.0)?;
        let aided = fit_gyro(
            &motion,
            start.as_ref().unwrap_or(&fallback),
            &GyroOptions { segment, lag: lag.or(gyro.options.lag), ..gyro.options },
        )?;
        let kept: Vec<Vector3<f64>> = (a..b).filter(|&i| keep_row(i)).map(|i| samples[i]).collect();
        let blind_difference = if range == (0, n) {
            start.map(|c| crate::vector_error(&c, &crate::Distortion::undone_by(&aided.calibration)))
        } else {
            None
        };
        Ok(judge_aided(&kept, range, aided, blind_difference, options, outliers))
    };
    let outliers = blind.judgement.outliers.clone();
    // A short recording is cut into shorter segments, so that the prediction has enough.
    let segment_of = |(a, b): (usize, usize)| {
        let seconds = gyro.times.get(b.saturating_sub(1)).zip(gyro.times.get(a)).map_or(0.0, |(e, s)| e - s);
        gyro.options.segment.min(seconds / MIN_SEGMENTS as f64)
    };
    let whole = judge_range((0, n), segment_of((0, n)), None, outliers.as_ref()).map(|mut j| {
        j.outliers = outliers.clone();
        j
    });
    // Windows take the whole's lag (when the whole could be fitted): a window's own would be
    // noisier, and it trades against the calibration (a lag looks like a rotation of M while
    // the sensor turns one way).
    let whole_lag = whole.as_ref().ok().and_then(|j| j.gyro.as_ref()).map(|g| g.lag);
    let windows = match options.window {
        None => Vec::new(),
        Some(size) => {
            let one = |&(a, b): &(usize, usize)| {
                judge_range((a, b), segment_of((a, b)), whole_lag, None).unwrap_or_else(|_| {
                    let window: Vec<Vector3<f64>> = (a..b).filter(|&i| keep[i]).map(|i| samples[i]).collect();
                    let fitted =
                        fit(&window, &FitOptions { field: options.judge.field, ..FitOptions::default() });
                    judge::assess(&window, (a, b), fitted, start.as_ref(), &options.judge, None)
                })
            };
            crate::par::map_each(&window_ranges(n, size), one)
        }
    };
    let judgement = match whole {
        Ok(j) => j,
        Err(e) => {
            let mut j = blind.judgement;
            let why = match e {
                Error::ReferenceUndetermined => alloc::string::String::from(
                    "its rotations do not determine the calibration: the sensor turned too little or about one \
                     axis only, or the rate is not in the units given, rad/s unless --gyro-units deg/s",
                ),
                Error::Unreferenced { paired } => alloc::format!("only {paired} fresh readings with a rate beside them"),
                other => alloc::format!("{other}"),
            };
            j.reasons.insert(
                0,
                alloc::format!("the gyroscope could not be used ({why}): judged from the magnetometer alone"),
            );
            j
        }
    };
    let inliers = options.inlier_flags.then_some(keep);
    Calibrated { judgement, windows, inliers }
}

/// Segments a recording (or a window) is cut into at least, each at most
/// [`GyroOptions::segment`] seconds.
pub const MIN_SEGMENTS: usize = 8;

/// The judgement of a gyroscope-aided calibration of `kept` (the samples it fitted).
fn judge_aided(
    kept: &[Vector3<f64>],
    range: (usize, usize),
    aided: GyroFit,
    blind_difference: Option<f64>,
    options: &Options,
    outliers: Option<&Outliers>,
) -> Judgement {
    let c = aided.calibration;
    let residual = crate::math::sqrt(
        kept.iter().map(|h| c.apply(h).norm() / c.field - 1.0).map(|r| r * r).sum::<f64>()
            / kept.len().max(1) as f64,
    );
    let fitted = FitResult {
        calibration: c,
        model: Model::Ellipsoid,
        refined: true,
        residual_rms: residual,
        samples: aided.samples,
        warnings: Vec::new(),
        sphere_field: None,
        information: None,
    };
    let check = GyroCheck {
        samples: aided.samples,
        segments: aided.segments,
        lag: aided.lag,
        residual_rms: aided.residual_rms,
        gyro_bias: aided.gyro_bias,
        field_spread: aided.field_spread,
        alignment: aided.alignment,
        blind_difference,
    };
    judge::assess_with(
        kept,
        range,
        Ok(fitted),
        None,
        &options.judge,
        outliers,
        Some((check, aided.predicted_error)),
    )
}
