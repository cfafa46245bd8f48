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
    /// Remove the noise's bias (default `true`; [`FitOptions::noise_correction`]).
    pub noise_correction: bool,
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
            noise_correction: true,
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
        FitOptions {
            model: self.model,
            refine: self.refine,
            field: self.judge.field,
            noise_correction: self.noise_correction,
        }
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
    run(samples, None, None, options)
}

/// [`calibrate`] with each sample's time (seconds, ascending): the rests
/// ([`crate::rests`]) are found, each thinned to one sample per half second before the
/// fit, and the field they read compared with the turning's; a rest on a different field
/// widens the prediction ([`crate::rests::SITE_MARGIN`]) and says so. Without rests (or
/// with times that do not match the samples or do not increase) this is [`calibrate`].
///
/// ```
/// use magfit::pipeline::{calibrate, calibrate_timed, Options};
/// use nalgebra::Vector3;
///
/// // Turned through every direction for 10 s, then 30 s on a table.
/// let mut samples: Vec<_> = magfit::sphere_grid(1000).iter().map(|u| u * 50.0).collect();
/// let hash = |i: usize, k: usize| ((i * 2654435761 + k * 40503) % 1000) as f64 / 1000.0 - 0.5;
/// let noise = |i: usize| Vector3::new(hash(i, 1), hash(i, 2), hash(i, 3)) * 0.2;
/// samples.extend((0..3000).map(|i| Vector3::new(0.0, 20.0, -45.0) + noise(i)));
/// let times: Vec<f64> = (0..samples.len()).map(|i| i as f64 * 0.01).collect();
/// let out = calibrate_timed(samples.clone(), &times, &Options::default());
/// let rests = out.judgement.rests.as_ref().unwrap();
/// assert_eq!((rests.rests, rests.samples), (1, 3000));
/// assert_eq!(rests.left_out, 3000 - 60); // one sample per half second fitted
/// ```
pub fn calibrate_timed(samples: Vec<Vector3<f64>>, times: &[f64], options: &Options) -> Calibrated {
    let rests = crate::rests::find(times, &samples);
    if rests.is_empty() {
        return calibrate(samples, options);
    }
    run(samples, Some((times, &rests)), None, options)
}

/// [`calibrate`] of part of a recording (a stretch of its samples) whose rests, measured
/// with the whole ([`calibrate_timed`]), showed `site`: a field that is not uniform
/// widens this part's prediction as it did the whole's.
pub fn calibrate_within(
    samples: Vec<Vector3<f64>>,
    site: &crate::rests::RestCheck,
    options: &Options,
) -> Calibrated {
    run(samples, None, Some(site), options)
}

/// The whole's fit: the fit, per sample whether the robust fit kept it, and what it left
/// out (both `None` when every sample was fitted or the robust fit failed).
fn fit_whole(
    samples: &[Vector3<f64>],
    options: &Options,
) -> (Result<FitResult, Error>, Option<Vec<bool>>, Option<Outliers>) {
    if !options.robust {
        return (fit(samples, &options.fit_options()), None, None);
    }
    match fit_robust(samples, &options.fit_options(), &RobustOptions::default()) {
        Err(e) => (Err(e), None, None),
        Ok(robust) => {
            let outliers =
                Outliers { samples: samples.len(), dropped: robust.dropped(), faults: robust.faults };
            (Ok(robust.fit), Some(robust.inliers), Some(outliers))
        }
    }
}

fn run(
    samples: Vec<Vector3<f64>>,
    rests: Option<(&[f64], &[crate::rests::Rest])>,
    site: Option<&crate::rests::RestCheck>,
    options: &Options,
) -> Calibrated {
    let judge_options = &options.judge;
    if let Some((times, rests)) = rests {
        return with_rests(samples, times, rests, options);
    }
    let n = samples.len();
    let context = || judge::Context { rests: site, ..Default::default() };
    let (fitted, kept, outliers) = fit_whole(&samples, options);
    let reference = fitted.as_ref().ok().map(|f| f.calibration);
    let Some(mut inliers) = kept else {
        let windows = windows_of(&samples, None, options.window, reference.as_ref(), judge_options, site);
        let judgement = judge::assess(&samples, (0, n), fitted, judge_options, context());
        // Every sample was fitted, or none could be.
        let inliers = (options.inlier_flags && !options.robust).then(|| alloc::vec![true; n]);
        return Calibrated { judgement, windows, inliers };
    };
    let windows = {
        let _phase = crate::par::Phase::new("windows");
        windows_of(&samples, Some(&inliers), options.window, reference.as_ref(), judge_options, site)
    };
    let phase = crate::par::Phase::new("inliers gathered");
    let mut samples = samples;
    let mut keep = inliers.iter();
    samples.retain(|_| keep.next().copied().unwrap_or(true));
    phase.end();
    // The flags are not needed by the judgement: gone before its passes unless asked for.
    if !options.inlier_flags {
        inliers = Vec::new();
    }
    let phase = crate::par::Phase::new("judgement");
    let mut judgement = judge::assess(
        &samples,
        (0, n),
        fitted,
        judge_options,
        judge::Context { outliers: outliers.as_ref(), ..context() },
    );
    phase.end();
    judgement.outliers = outliers;
    Calibrated { judgement, windows, inliers: options.inlier_flags.then_some(inliers) }
}

/// [`run`] of a recording with rests: the fit of the rows [`crate::rests::fitted_rows`]
/// keeps (robust unless told otherwise), the rests measured with its calibration, the
/// whole judged with what they showed and then the windows (the rows fitted and kept)
/// with the whole's finding. When that fit describes the samples it kept far worse than
/// the fit of every sample does (a rest that was itself another calibration: a magnet
/// that moved with the sensor and then lay still), the recording is calibrated as if
/// it had no times.
fn with_rests(
    samples: Vec<Vector3<f64>>,
    times: &[f64],
    rests: &[crate::rests::Rest],
    options: &Options,
) -> Calibrated {
    let n = samples.len();
    let fitted_rows = crate::rests::fitted_rows(rests, times, n);
    let index: Vec<usize> = (0..n).filter(|&i| fitted_rows[i]).collect();
    let subset: Vec<Vector3<f64>> = index.iter().map(|&i| samples[i]).collect();
    let (fitted, kept, outliers) = fit_whole(&subset, options);
    let residual = |f: &Result<FitResult, Error>| f.as_ref().map_or(f64::INFINITY, |f| f.residual_rms);
    if residual(&fitted) > 2.0 * residual(&fit_whole(&samples, options).0) {
        return run(samples, None, None, options);
    }
    // Back to the recording's rows: a rest's rows that were not fitted are not outliers.
    let not_outlier: Option<Vec<bool>> = kept.as_ref().map(|kept| {
        let mut flags = alloc::vec![true; n];
        index.iter().zip(kept).for_each(|(&i, &k)| flags[i] = k);
        flags
    });
    let used: Vec<bool> = match &not_outlier {
        Some(flags) => flags.iter().zip(&fitted_rows).map(|(&a, &b)| a && b).collect(),
        None => fitted_rows.clone(),
    };
    let outliers = outliers.map(|mut o| {
        for f in &mut o.faults {
            for r in &mut f.ranges {
                *r = (
                    index.get(r.0).copied().unwrap_or(n),
                    index.get(r.1.wrapping_sub(1)).map_or(n, |&i| i + 1),
                );
            }
        }
        o
    });
    let reference = fitted.as_ref().ok().map(|f| f.calibration);
    let check = reference.map(|c| {
        let valid = not_outlier.as_deref().unwrap_or(&[]);
        crate::rests::RestCheck::measure(&samples, times, rests, &fitted_rows, valid, &c)
    });
    let judged: Vec<Vector3<f64>> = (0..n).filter(|&i| used[i]).map(|i| samples[i]).collect();
    let context = judge::Context { outliers: outliers.as_ref(), rests: check.as_ref(), ..Default::default() };
    let mut judgement = judge::assess(&judged, (0, n), fitted, &options.judge, context);
    judgement.outliers = outliers;
    let windows = windows_of(
        &samples,
        Some(&used),
        options.window,
        reference.as_ref(),
        &options.judge,
        judgement.rests.as_ref(),
    );
    let inliers = options.inlier_flags.then(|| not_outlier.unwrap_or_else(|| alloc::vec![true; n]));
    Calibrated { judgement, windows, inliers }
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
    site: Option<&crate::rests::RestCheck>,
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
        judge::assess(
            &window,
            (start, end),
            fitted,
            options,
            judge::Context { reference, rests: site, ..Default::default() },
        )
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
    let blind = calibrate_timed(
        samples.clone(),
        gyro.times,
        &Options { window: None, inlier_flags: true, ..*options },
    );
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
                    let context = judge::Context { reference: start.as_ref(), ..Default::default() };
                    judge::assess(&window, (a, b), fitted, &options.judge, context)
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
        noise: None,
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
    let context =
        judge::Context { outliers, gyro: Some((check, aided.predicted_error)), ..Default::default() };
    judge::assess(kept, range, Ok(fitted), &options.judge, context)
}
