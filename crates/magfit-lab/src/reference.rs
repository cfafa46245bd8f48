//! Scoring magfit's blind judgement against an independent truth: recordings with a
//! reference orientation (BROAD's optical motion capture), whose orientation-aided
//! calibration (`magfit::fit::oriented`) needs no sphere and sees neither the rests nor
//! the field's gradient the way a magnitude-only fit does.
//!
//! Per recording: the truth is the orientation-aided fit of the movement phase (with the
//! gradient when positions are known). Then the blind pipeline, as `magfit fit` runs it, on
//! the whole file as recorded, on the movement phase alone, and on consecutive windows of
//! the movement phase (thinned to every `thin`-th row, as a slower logger would record):
//! each scored by its full-sphere error ε against the recording's own truth, beside what it
//! predicted of itself and its verdict.

use magfit::fit::oriented::{fit_recording, OrientedOptions, OrientedRecording, Recording};
use magfit::judge::Verdict;
use magfit::nalgebra::Vector3;
use magfit::{Calibration, Distortion, Options};
use serde::Serialize;

/// One blind calibration scored against the truth.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Scored {
    /// First row (of the thinned rows for a window), 0-based.
    pub start: usize,
    /// Samples judged.
    pub samples: usize,
    /// ε against the truth (`None`: no calibration could be fitted).
    pub actual: Option<f64>,
    /// What the judgement predicted (`None`: undetermined).
    pub predicted: Option<f64>,
    /// The verdict.
    pub accepted: bool,
    /// ε against the truth of the same samples' fit with every direction counting once
    /// (`magfit::fit::balanced`, from the pipeline's calibration of its inliers).
    pub balanced: Option<f64>,
    /// The pipeline on the inliers thinned by direction (no cell fuller than the median):
    /// ε against the truth, the prediction, the verdict.
    pub thinned: Option<(f64, Option<f64>, bool)>,
    /// With the recording's gyroscope (`magfit::pipeline::calibrate_gyro`): ε against the
    /// truth, the prediction, the verdict, and the blind fit's difference from it.
    pub gyro: Option<(f64, Option<f64>, bool)>,
    /// ε of the blind calibration against the gyroscope-aided one.
    pub gyro_difference: Option<f64>,
    /// The lag the gyroscope-aided fit took, seconds.
    pub gyro_lag: Option<f64>,
    /// The factor the blind prediction was widened by for a field that is not uniform
    /// (`magfit::rests`: the recording's rests read a different field).
    pub site_margin: Option<f64>,
}

/// A recording scored.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Trial {
    /// Its name.
    pub name: String,
    /// The lag found, seconds.
    pub lag: f64,
    /// The truth's residual, input units RMS.
    pub residual: f64,
    /// The truth's field, input units.
    pub field: f64,
    /// The gradient's size (Frobenius), input units per metre, when fitted.
    pub gradient: Option<f64>,
    /// The truth's halves against the whole, ε.
    pub halves: [f64; 2],
    /// The whole file as recorded.
    pub whole: Scored,
    /// The movement phase alone.
    pub movement: Scored,
    /// Windows of each size asked for.
    pub windows: Vec<(usize, Vec<Scored>)>,
}

/// A recording's columns, one value per row.
pub struct Columns<'a> {
    /// Seconds.
    pub times: &'a [f64],
    /// Raw readings.
    pub readings: &'a [Vector3<f64>],
    /// Sensor → world.
    pub rotations: &'a [Option<magfit::nalgebra::UnitQuaternion<f64>>],
    /// Metres.
    pub positions: Option<&'a [Option<Vector3<f64>>]>,
    /// The movement phase.
    pub movement: &'a [bool],
    /// Angular rate, rad/s, when the recording has a gyroscope.
    pub gyro: Option<&'a [Vector3<f64>]>,
}

/// The rows' times and rates, and the lag to take (`None`: found).
type Motion<'a> = Option<(&'a [f64], &'a [Vector3<f64>], Option<f64>)>;

/// How the blind pipeline is given the samples: with their times (the rests found), or
/// as part of a recording whose rests showed a site.
#[derive(Clone, Copy)]
enum Blind<'a> {
    Timed(&'a [f64]),
    Within(Option<&'a magfit::rests::RestCheck>),
}

fn score(
    samples: Vec<Vector3<f64>>,
    motion: Motion<'_>,
    blind: Blind<'_>,
    start: usize,
    truth: &Distortion,
    options: &Options,
) -> (Scored, Option<magfit::rests::RestCheck>) {
    let n = samples.len();
    let aided = motion.map(|(times, rates, lag)| {
        let options_gyro = magfit::fit::gyro::GyroOptions { lag, ..Default::default() };
        let g = magfit::pipeline::Gyro { times, rates, options: options_gyro };
        magfit::pipeline::calibrate_gyro(samples.clone(), &g, options).judgement
    });
    let gyro = aided.as_ref().map(|j| {
        let e = j.fit.as_ref().map_or(f64::INFINITY, |f| magfit::vector_error(&f.calibration, truth));
        (e, j.predicted_error, j.verdict == Verdict::Accept)
    });
    let blind_options = Options { inlier_flags: true, ..*options };
    let out = match blind {
        Blind::Timed(times) => magfit::pipeline::calibrate_timed(samples.clone(), times, &blind_options),
        Blind::Within(Some(site)) => {
            magfit::pipeline::calibrate_within(samples.clone(), site, &blind_options)
        }
        Blind::Within(None) => magfit::calibrate(samples.clone(), &blind_options),
    };
    // Both candidates start from the pipeline's calibration of the samples it kept.
    let kept: Option<(&magfit::Calibration, Vec<Vector3<f64>>)> = out
        .calibration()
        .zip(out.inliers.as_ref())
        .map(|(c, keep)| (c, samples.iter().zip(keep).filter(|(_, &k)| k).map(|(h, _)| *h).collect()));
    let cells = magfit::fit::balanced::BALANCE_CELLS;
    let balanced =
        kept.as_ref().and_then(|(c, kept)| magfit::fit::balanced::fit_balanced(kept, c, cells).ok());
    let thinned = kept.as_ref().and_then(|(c, kept)| {
        let thin = magfit::fit::balanced::thin_by_direction(kept, c, cells);
        let few: Vec<Vector3<f64>> = kept.iter().zip(&thin).filter(|(_, &k)| k).map(|(h, _)| *h).collect();
        let j = magfit::calibrate(few, &Options { robust: false, ..*options }).judgement;
        let e = magfit::vector_error(&j.fit.as_ref().ok()?.calibration, truth);
        Some((e, j.predicted_error, j.verdict == Verdict::Accept))
    });
    let scored = Scored {
        start,
        samples: n,
        actual: out.calibration().map(|c| magfit::vector_error(c, truth)),
        predicted: out.judgement.predicted_error,
        accepted: out.judgement.verdict == Verdict::Accept,
        balanced: balanced.map(|c| magfit::vector_error(&c, truth)),
        thinned,
        gyro,
        gyro_lag: aided.as_ref().and_then(|j| j.gyro.as_ref()).map(|g| g.lag),
        gyro_difference: aided.as_ref().and_then(|j| {
            let a = &j.fit.as_ref().ok()?.calibration;
            Some(magfit::vector_error(out.calibration()?, &Distortion::undone_by(a)))
        }),
        site_margin: out.judgement.rests.as_ref().and_then(|r| r.margin),
    };
    (scored, out.judgement.rests)
}

/// The truth of the rows `keep` allows.
fn truth(c: &Columns<'_>, keep: &dyn Fn(usize) -> bool) -> Result<OrientedRecording, magfit::Error> {
    let recording = Recording {
        times: c.times,
        readings: c.readings,
        rotations: c.rotations,
        positions: c.positions,
        keep,
    };
    let options = OrientedOptions { gradient: c.positions.is_some(), ..OrientedOptions::default() };
    fit_recording(&recording, None, &options)
}

/// Rows picked out of a recording: readings, times, rates (when there is a gyroscope).
type Picked = (Vec<Vector3<f64>>, Vec<f64>, Option<Vec<Vector3<f64>>>);

/// Score one recording: its truth, then the blind pipeline on the whole, the movement
/// phase and windows of `sizes` samples of every `thin`-th movement row.
pub fn score_trial(
    name: &str,
    c: &Columns<'_>,
    sizes: &[usize],
    thin: usize,
    options: &Options,
) -> Result<Trial, magfit::Error> {
    let moving = |i: usize| c.movement.get(i).copied().unwrap_or(false);
    let t = truth(c, &moving)?;
    let cal: Calibration = t.fit.calibration;
    let distortion = Distortion::undone_by(&cal);
    // The halves in time of the movement phase, each against the whole.
    let middle = t.rows[t.rows.len() / 2];
    let first = truth(c, &|i| moving(i) && i < middle).map(|h| h.fit.calibration);
    let second = truth(c, &|i| moving(i) && i >= middle).map(|h| h.fit.calibration);
    let halves = [first, second].map(|h| h.map_or(f64::INFINITY, |h| magfit::vector_error(&h, &distortion)));
    let (whole, site) = score(
        c.readings.to_vec(),
        c.gyro.map(|g| (c.times, g, None)),
        Blind::Timed(c.times),
        0,
        &distortion,
        options,
    );
    let moving_rows: Vec<usize> = (0..c.readings.len()).filter(|&i| moving(i)).collect();
    let pick = |rows: &[usize]| -> Picked {
        (
            rows.iter().map(|&i| c.readings[i]).collect(),
            rows.iter().map(|&i| c.times[i]).collect(),
            c.gyro.map(|g| rows.iter().map(|&i| g[i]).collect()),
        )
    };
    let (readings, times, rates) = pick(&moving_rows);
    let movement = score(
        readings,
        rates.as_deref().map(|g| (&times[..], g, None)),
        Blind::Timed(&times),
        0,
        &distortion,
        options,
    )
    .0;
    // Windows take the movement phase's lag, as `judge --window --gyro` gives windows the whole's.
    let lag = movement.gyro_lag;
    let thin_rows: Vec<usize> = moving_rows.iter().step_by(thin.max(1)).copied().collect();
    let (thinned, thin_times, thin_rates) = pick(&thin_rows);
    let windows = sizes
        .iter()
        .map(|&n| {
            let scored = magfit::pipeline::window_ranges(thinned.len(), n)
                .into_iter()
                .filter(|(s, e)| e - s == n)
                .map(|(s, e)| {
                    let motion = thin_rates.as_deref().map(|g| (&thin_times[s..e], &g[s..e], lag));
                    // A window is judged with what the recording's rests showed of the site.
                    score(
                        thinned[s..e].to_vec(),
                        motion,
                        Blind::Within(site.as_ref()),
                        s,
                        &distortion,
                        options,
                    )
                    .0
                })
                .collect();
            (n, scored)
        })
        .collect();
    Ok(Trial {
        name: name.to_string(),
        lag: t.lag,
        residual: t.fit.residual_rms,
        field: cal.field,
        gradient: t.fit.gradient.map(|g| g.norm()),
        halves,
        whole,
        movement,
        windows,
    })
}

/// What a set of windows shows of the judgement, against the truth.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Summary {
    /// Windows with a calibration to score.
    pub windows: usize,
    /// Windows whose actual ε exceeds the limit.
    pub bad: usize,
    /// ROC AUC of the prediction for ε > limit.
    pub auc: f64,
    /// ROC AUC of the prediction for ε > 2 × limit.
    pub auc_double: f64,
    /// Balanced accuracy of the verdict for ε > limit.
    pub balanced_accuracy: f64,
    /// Windows accepted.
    pub accepted: usize,
    /// Accepted windows off by more than the limit, 1.2 × and 1.5 × the limit.
    pub accepted_over: [usize; 3],
    /// The worst accepted window's ε.
    pub worst_accepted: f64,
    /// Among accepted windows: the share whose actual ε exceeds the prediction, and the
    /// median of actual / predicted.
    pub underpredicted: f64,
    /// See `underpredicted`.
    pub median_ratio: f64,
}

/// Summarise `scored` at the limit `max_error`.
pub fn summarise(scored: &[Scored], max_error: f64) -> Summary {
    let with: Vec<&Scored> = scored.iter().filter(|s| s.actual.is_some()).collect();
    let actual: Vec<f64> = with.iter().map(|s| s.actual.unwrap_or(f64::INFINITY)).collect();
    let predicted: Vec<f64> = with.iter().map(|s| s.predicted.unwrap_or(f64::INFINITY)).collect();
    let bad: Vec<bool> = actual.iter().map(|&a| a > max_error).collect();
    let bad_double: Vec<bool> = actual.iter().map(|&a| a > 2.0 * max_error).collect();
    let auc = |labels: &[bool]| {
        let n = labels.iter().filter(|&&b| b).count();
        if n == 0 || n == labels.len() {
            f64::NAN
        } else {
            crate::evaluate::roc_auc(&predicted, labels)
        }
    };
    let rate = |want: bool, accepted: bool| {
        let of: Vec<_> = with.iter().zip(&bad).filter(|(_, &b)| b == want).collect();
        let hit = of.iter().filter(|(s, _)| s.accepted == accepted).count();
        hit as f64 / of.len().max(1) as f64
    };
    // Good windows accepted, bad ones rejected.
    let balanced_accuracy = 0.5 * (rate(false, true) + rate(true, false));
    let accepted: Vec<(f64, f64)> = with
        .iter()
        .filter(|s| s.accepted)
        .map(|s| (s.actual.unwrap_or(0.0), s.predicted.unwrap_or(f64::INFINITY)))
        .collect();
    let over = |k: f64| accepted.iter().filter(|(a, _)| *a > k * max_error).count();
    let mut ratios: Vec<f64> = accepted.iter().map(|(a, p)| a / p).collect();
    ratios.sort_by(f64::total_cmp);
    Summary {
        windows: with.len(),
        bad: bad.iter().filter(|&&b| b).count(),
        auc: auc(&bad),
        auc_double: auc(&bad_double),
        balanced_accuracy,
        accepted: accepted.len(),
        accepted_over: [over(1.0), over(1.2), over(1.5)],
        worst_accepted: accepted.iter().map(|(a, _)| *a).fold(0.0, f64::max),
        underpredicted: accepted.iter().filter(|(a, p)| a > p).count() as f64 / accepted.len().max(1) as f64,
        median_ratio: ratios.get(ratios.len() / 2).copied().unwrap_or(f64::NAN),
    }
}
