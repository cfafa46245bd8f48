//! Robust fitting: find the samples that do not belong to the ellipsoid, and fit the rest.
//!
//! Three stages, each standard:
//!
//! 1. **Glitches** that need no fit are left out first ([`crate::faults::glitches`]).
//! 2. **A robust estimate**: a least-median-of-squares sphere (Rousseeuw 1984) from
//!    minimal four-sample subsets, a trimmed closed form of the chosen model on the
//!    samples near it, then the geometric refinement as an M-estimator: iteratively
//!    reweighted Levenberg–Marquardt on Tukey's biweight of the radial residual
//!    `rᵢ = |A(hᵢ − b)| − 1`, `w = (1 − (u/4.685)²)²` for `|u| < 4.685`, with
//!    `u = (rᵢ − median r)/s` and the robust scale `s = 1.4826 · MAD(r)`.
//! 3. **Rejection and re-estimation**: a sample departs when `|u| > cutoff` (default
//!    [`CUTOFF`]); departures are grouped in time into spikes and disturbed stretches
//!    ([`crate::faults`]), and the calibration is the plain (maximum-likelihood) fit of
//!    what remains, repeated until the inliers no longer change (at most ten rounds).
//!
//! Stage 3 is why nothing is lost on clean data: when no sample departs, the result is
//! exactly [`crate::fit()`] of every sample. The breakdown point is that of the start:
//! the median of the LMedS criterion tolerates up to half the samples being gross
//! outliers, provided one of the [`SUBSETS`] random subsets is clean (with 20 %
//! outliers, 0.8⁴ of them are; the chance that none of 200 is, is below 10⁻⁴⁵). Gross
//! means far from the ellipsoid in magnitude: a sample whose magnitude fits by chance
//! cannot be told from a good one by the magnitude alone, which is what the grouping of
//! stretches in time is for. Tested with 20 % outliers (tests/fit.rs).

use super::moments::{scatter, Ellipsoid, Frame};
use super::refine::{self, Budget};
use super::{fit, FitOptions, FitResult, Model};
use crate::faults::{self, Fault, FaultKind};
use crate::math::{cbrt, sqrt};
use crate::Error;
use alloc::vec::Vec;
use nalgebra::Vector3;

/// Default departure, in robust scales, beyond which a sample is rejected. A Gaussian
/// sample departs this far once in 1.7 million; real recordings have heavier tails
/// (the bundled sets lose at most a fraction of a per cent of their samples at 5).
pub const CUTOFF: f64 = 5.0;
/// Tukey's biweight constant: 95 % efficiency at the normal distribution.
const BIWEIGHT: f64 = 4.685;
/// Random four-sample subsets tried for the least-median start.
pub const SUBSETS: usize = 200;
/// Samples the least-median start and the M-estimation work on at most (evenly spread
/// through the recording); the rejection and the final fit use every sample.
const ESTIMATE_SAMPLES: usize = 20_000;
const LMEDS_SAMPLES: usize = 1000;
/// The robust scale never goes below this fraction of the field, so that exact
/// (noise-free) data do not reject samples for their rounding.
const SCALE_FLOOR: f64 = 1e-5;
/// A disturbed stretch at least this long, and at least [`CHANGE_SHARE`] of the
/// samples, that fits a sphere of the field's radius about another offset far better
/// than the calibration is a change of calibration. A shorter one that saw part of the
/// sphere cannot be told from a disturbance in the world: either fits it.
const CHANGE_SAMPLES: usize = 100;
const CHANGE_SHARE: f64 = 0.15;
/// Samples that may still change sides when the rejection has settled.
const SETTLED: usize = 2;
/// Samples of the running mean that finds small lasting disturbances.
const SMOOTH: usize = 16;

/// How to fit robustly.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobustOptions {
    /// Departure in robust scales beyond which a sample is rejected (default [`CUTOFF`]).
    pub cutoff: f64,
    /// Return each sample's biweight at the final calibration ([`RobustFit::weights`];
    /// default `false`: 8 bytes a sample nobody reads).
    pub weights: bool,
}

impl Default for RobustOptions {
    fn default() -> Self {
        RobustOptions { cutoff: CUTOFF, weights: false }
    }
}

/// A robust fit: the calibration of the inliers and what was left out, and why.
#[derive(Debug, Clone, PartialEq)]
pub struct RobustFit {
    /// The plain fit of the inliers (its `samples` counts them).
    pub fit: FitResult,
    /// Per sample, whether the fit used it.
    pub inliers: Vec<bool>,
    /// Per sample, Tukey's biweight at the final calibration (0 for samples left out),
    /// when [`RobustOptions::weights`] asked for it.
    pub weights: Option<Vec<f64>>,
    /// The robust scale `s` of the radial residual, as a fraction of the field.
    pub scale: f64,
    /// What was found, in the order of [`FaultKind`].
    pub faults: Vec<Fault>,
}

impl RobustFit {
    /// Samples left out of the fit.
    pub fn dropped(&self) -> usize {
        self.inliers.iter().filter(|&&k| !k).count()
    }

    /// The samples the fit used, in order.
    pub fn inlier_samples(&self, samples: &[Vector3<f64>]) -> Vec<Vector3<f64>> {
        let mut kept = Vec::with_capacity(samples.len() - self.dropped());
        kept.extend(samples.iter().zip(&self.inliers).filter(|(_, &k)| k).map(|(s, _)| *s));
        kept
    }
}

/// Fit `samples` (in time order), leaving out glitches, spikes and disturbed stretches.
///
/// ```
/// use magfit::fit::robust::{fit_robust, RobustOptions};
/// use magfit::faults::FaultKind;
/// use magfit::FitOptions;
/// use nalgebra::Vector3;
///
/// let offset = Vector3::new(12.0, -3.0, 4.0);
/// let mut samples: Vec<_> = magfit::sphere_grid(600).iter().map(|u| u * 50.0 + offset).collect();
/// for i in (0..600).step_by(40) {
///     samples[i] = Vector3::new(900.0, -700.0, 400.0) * (1.0 + i as f64 / 600.0); // spikes
/// }
/// let robust = fit_robust(&samples, &FitOptions::default(), &RobustOptions::default())?;
/// assert!((robust.fit.calibration.offset - offset).norm() < 1e-6);
/// assert_eq!(robust.faults[0].kind, FaultKind::Spike);
/// assert_eq!(robust.dropped(), 15);
/// # Ok::<(), magfit::Error>(())
/// ```
pub fn fit_robust(
    samples: &[Vector3<f64>],
    options: &FitOptions,
    robust: &RobustOptions,
) -> Result<RobustFit, Error> {
    let n = samples.len();
    if let Some(index) = samples.iter().position(|s| !s.iter().all(|v| v.is_finite())) {
        return Err(Error::NonFinite { index });
    }
    // The robust estimate of every sample is made beside the glitch detectors (both are
    // serial, and a large recording seldom has a glitch): it is the estimate wanted when
    // they leave every sample in, and is made again of the rest when they do not.
    let large = n > crate::par::CHUNK;
    let phase = crate::par::Phase::new("glitches and robust start");
    let ((mut found, excluded), estimate_of_all) = crate::par::join(
        || faults::glitches(samples),
        || large.then(|| robust_estimate(samples, options.model)),
    );
    let kept = Kept::new(&excluded);
    // No copy when the glitch detectors left everything in (the common case).
    let kept_samples: alloc::borrow::Cow<'_, [Vector3<f64>]> = if kept.len() == n {
        alloc::borrow::Cow::Borrowed(samples)
    } else {
        alloc::borrow::Cow::Owned(kept.iter().map(|i| samples[i]).collect())
    };
    if kept_samples.len() < options.model.min_samples() {
        // What is wrong with the data as given (all one point, say) says more than the count.
        fit(samples, options)?;
        return Err(Error::TooFewSamples { needed: options.model.min_samples(), got: kept_samples.len() });
    }

    // The robust estimate decides what is left out; the calibration is then the plain
    // fit of the rest, refined from the estimate (the same optimum as a fit from the
    // closed form, which the runaway guard still consults, at the cost of one fit).
    // Should the estimate fail (too few samples near one surface), the plain fit starts.
    let mut inliers: Vec<bool> = excluded.iter().map(|e| !e).collect();
    let estimate = match estimate_of_all {
        Some(e) if kept.len() == n => e,
        _ => robust_estimate(&kept_samples, options.model),
    };
    let mut guess = match estimate {
        Ok(e) => e,
        Err(_) => fit(&kept_samples, options)?,
    };
    phase.end();
    let mut fits_inliers = false;
    let mut c = {
        let _phase = crate::par::Phase::new("classification");
        classify(samples, &kept, &guess, robust.cutoff, Vec::new())
    };
    drop(kept_samples);
    // Reject, refit, until the inliers stay the same (ten rounds at most; most settle in two).
    // The rounds classify by the plain optimum, as the closed form's concentration steps
    // do: the noise correction is made once, of the inliers found. On partial coverage
    // it is large, and a residual taken about it would hide a disturbed stretch (on
    // hamagure_set2, a third of the sphere, 146 samples at +4.3 %).
    let plain = FitOptions { noise_correction: false, ..*options };
    let mut moments = None;
    for _ in 0..10 {
        let mut next: Vec<bool> = excluded.iter().map(|e| !e).collect();
        for &i in &c.left_out {
            next[i] = false;
        }
        // Settled when at most a handful of borderline samples (at the cutoff, where they
        // weigh least) would change sides: another round would move the fit by less than
        // its rounding.
        let changed = next.iter().zip(&inliers).filter(|(a, b)| a != b).count();
        if fits_inliers && changed <= SETTLED.max(n / 100_000) {
            break;
        }
        // Refitting: this classification's residuals are not needed again; their memory
        // is the next classification's.
        let scratch = core::mem::take(&mut c.scaled);
        // From the last estimate: the optimum of the inliers is near it. The inliers are
        // read in place (on a million samples a copy was 24 MB).
        let keep = (!next.iter().all(|&k| k)).then_some(next.as_slice());
        (guess, moments) = {
            let _phase = crate::par::Phase::new("refit");
            let (fitted, m) = super::fit_kept_again(
                samples,
                keep,
                &plain,
                Some(&guess.calibration),
                options.noise_correction,
                None,
            )?;
            (fitted, Some(m))
        };
        fits_inliers = true;
        inliers = next;
        c = {
            let _phase = crate::par::Phase::new("classification");
            classify(samples, &kept, &guess, robust.cutoff, scratch)
        };
    }
    let result = if options.noise_correction {
        let _phase = crate::par::Phase::new("refit");
        let keep = (!inliers.iter().all(|&k| k)).then_some(inliers.as_slice());
        // The frame, scatter and optimum of the inliers the last plain fit took.
        super::fit_kept_again(samples, keep, options, Some(&guess.calibration), false, moments.as_ref())?.0
    } else {
        guess
    };
    // The weights take the place of the residuals they are made of when both count every
    // sample (no glitch left out): on a million samples a second array was 8 MB.
    let scaled = core::mem::take(&mut c.scaled);
    let weights = robust.weights.then(|| match &kept.list {
        None => {
            let mut w = scaled;
            for (x, &keep) in w.iter_mut().zip(&inliers) {
                *x = if keep { biweight(*x / BIWEIGHT) } else { 0.0 };
            }
            w
        }
        Some(list) => {
            let mut w = alloc::vec![0.0; n];
            for (&i, &u) in list.iter().zip(&scaled) {
                if inliers[i] {
                    w[i] = biweight(u / BIWEIGHT);
                }
            }
            w
        }
    });
    // Findings from the grouping that chose the inliers.
    let _phase = crate::par::Phase::new("findings and drift");
    let final_c = classify_for_report(samples, &kept, &result, &c, &inliers);
    found.extend(final_c);
    found.extend(faults::drift(samples, &inliers, &result.calibration));
    found.sort_by_key(|f| f.kind);
    Ok(RobustFit { fit: result, inliers, weights, scale: c.scale, faults: found })
}

/// Tukey's biweight `(1 − t²)²` for `|t| < 1`, else 0, of a residual `t` in units of the
/// biweight's constant times the robust scale.
fn biweight(t: f64) -> f64 {
    if t.abs() < 1.0 {
        (1.0 - t * t) * (1.0 - t * t)
    } else {
        0.0
    }
}

/// The samples the glitch detectors left in, by index: every one (no list held, the
/// common case: on a million samples the list was 8 MB) or those listed.
struct Kept {
    n: usize,
    list: Option<Vec<usize>>,
}

impl Kept {
    fn new(excluded: &[bool]) -> Self {
        let n = excluded.len();
        let list = excluded.iter().any(|&e| e).then(|| (0..n).filter(|&i| !excluded[i]).collect());
        Kept { n, list }
    }

    fn len(&self) -> usize {
        self.list.as_ref().map_or(self.n, Vec::len)
    }

    /// The sample index of the `k`-th kept sample.
    fn index(&self, k: usize) -> usize {
        self.list.as_ref().map_or(k, |l| l[k])
    }

    fn iter(&self) -> impl Iterator<Item = usize> + '_ {
        (0..self.len()).map(|k| self.index(k))
    }
}

/// Where samples stand against a fit.
struct Classified {
    /// `(rᵢ − median r) / s` for each kept sample.
    scaled: Vec<f64>,
    scale: f64,
    /// Samples (indices into all samples) to leave out: spikes and stretches.
    left_out: Vec<usize>,
    stretches: Vec<(usize, usize)>,
}

fn radial(fit: &FitResult, h: &Vector3<f64>) -> f64 {
    fit.calibration.apply(h).norm() / fit.calibration.field - 1.0
}

/// Where the kept samples stand against `fit`. `scratch` (the last classification's
/// residuals, or empty) is filled again: fresh memory costs a page fault per 4 KiB, a
/// third of the residuals' pass on a million samples.
fn classify(
    samples: &[Vector3<f64>],
    kept: &Kept,
    fit: &FitResult,
    cutoff: f64,
    scratch: Vec<f64>,
) -> Classified {
    let mut scaled = scratch;
    match &kept.list {
        None => crate::par::map_into(samples, &mut scaled, |h| radial(fit, h)),
        Some(list) => crate::par::map_into(list, &mut scaled, |&i| radial(fit, &samples[i])),
    }
    let (med, scale) = centre_and_scale(&scaled);
    let scale = scale.max(SCALE_FLOOR);
    crate::par::update(&mut scaled, |x| *x = (*x - med) / scale);
    // In time order over every sample; glitches neither depart nor break a stretch's
    // residual run. Without glitches the series is the scaled residuals themselves.
    let mut departing = match &kept.list {
        None => crate::par::map(&scaled, |u| u.abs() > cutoff),
        Some(list) => {
            let mut departing = alloc::vec![false; samples.len()];
            for (&i, &u) in list.iter().zip(&scaled) {
                departing[i] = u.abs() > cutoff;
            }
            departing
        }
    };
    let series: alloc::borrow::Cow<'_, [f64]> = match &kept.list {
        None => alloc::borrow::Cow::Borrowed(&scaled),
        Some(list) => {
            let mut series = alloc::vec![0.0; samples.len()];
            for (&i, &u) in list.iter().zip(&scaled) {
                series[i] = u;
            }
            alloc::borrow::Cow::Owned(series)
        }
    };
    // A small disturbance that lasts: the running mean of the (clamped) departures, in its
    // own robust scale. Independent noise shrinks by √SMOOTH there and the disturbance does
    // not; the slowly varying residual of a real recording shrinks little, and its own
    // scale keeps it from counting. The means are made twice rather than held (8 MB of a
    // million samples): once for their scale, once to find the runs.
    if scaled.len() > 4 * SMOOTH {
        let count = scaled.len() - SMOOTH + 1;
        let stride = count.div_ceil(MEDIAN_SAMPLES).max(1);
        let mut picked = Vec::with_capacity(count.div_ceil(stride));
        running_means(&scaled, cutoff, |k, m| {
            if k % stride == 0 {
                picked.push(m);
            }
        });
        let (med, spread) = centre_and_scale_of(picked);
        // Never below what independent noise leaves of one scale after the mean (1/√SMOOTH),
        // so that exact data's spikes do not make their neighbours depart.
        let spread = spread.max(1.0 / crate::math::sqrt(SMOOTH as f64));
        let mut run = 0;
        running_means(&scaled, cutoff, |k, m| {
            run = if (m - med).abs() > cutoff * spread { run + 1 } else { 0 };
            if run >= SMOOTH {
                // The run's windows all depart: their common samples are the disturbance
                // (all of them when the run starts, then one more per window).
                let first = if run == SMOOTH { k + 1 - run + SMOOTH / 2 } else { k + SMOOTH / 2 };
                for i in (first..=k + SMOOTH / 2).map(|k| kept.index(k)) {
                    departing[i] = true;
                }
            }
        });
    }
    let (spikes, stretches) = faults::stretches(&departing, &series);
    let mut left_out = spikes;
    for &(a, b) in &stretches {
        left_out.extend(a..b);
    }
    left_out.sort_unstable();
    left_out.dedup();
    Classified { scaled, scale, left_out, stretches }
}

/// The running means of [`SMOOTH`] consecutive `scaled` values, each clamped to
/// `±cutoff`, handed to `each` with the index of the first: a sum kept up to date, one
/// value in and one out per step. Generic in `each`, so that the step is not a call.
#[inline]
fn running_means(scaled: &[f64], cutoff: f64, mut each: impl FnMut(usize, f64)) {
    let clamped = |k: usize| scaled[k].clamp(-cutoff, cutoff);
    let mut sum: f64 = (0..SMOOTH).map(clamped).sum();
    for k in 0..=scaled.len() - SMOOTH {
        if k > 0 {
            sum += clamped(k + SMOOTH - 1) - clamped(k - 1);
        }
        each(k, sum / SMOOTH as f64);
    }
}

/// The spikes, disturbances and calibration changes at the final calibration, restricted
/// to the samples the fit left out.
fn classify_for_report(
    samples: &[Vector3<f64>],
    kept: &Kept,
    fit: &FitResult,
    c: &Classified,
    inliers: &[bool],
) -> Vec<Fault> {
    let is_glitch = {
        let mut g = alloc::vec![true; samples.len()];
        for i in kept.iter() {
            g[i] = false;
        }
        g
    };
    let mut out = Vec::new();
    // Left out by the classification that chose the inliers but, at the final calibration,
    // within a stretch of none and departing alone: spikes too (borderline ones).
    let mut in_stretch = alloc::vec![false; samples.len()];
    for &(a, b) in &c.stretches {
        in_stretch[a..b].fill(true);
    }
    let spikes: Vec<usize> =
        (0..samples.len()).filter(|&i| !inliers[i] && !is_glitch[i] && !in_stretch[i]).collect();
    // A spike holding the overflow code is the part saying so.
    let (overflow, plain): (Vec<usize>, Vec<usize>) =
        spikes.into_iter().partition(|&i| samples[i].iter().any(|&v| v == faults::OVERFLOW_CODE));
    for (kind, list) in [(FaultKind::Saturated, overflow), (FaultKind::Spike, plain)] {
        if !list.is_empty() {
            out.push(Fault {
                kind,
                count: list.len(),
                ranges: faults::ranges_of(&list),
                size: None,
                axis: None,
                limits: Vec::new(),
                beside: 0,
            });
        }
    }
    let n = samples.len();
    let mut disturbances = Vec::new();
    for &(a, b) in &c.stretches {
        let members: Vec<Vector3<f64>> = (a..b).filter(|&i| !is_glitch[i]).map(|i| samples[i]).collect();
        let mut dep: Vec<f64> = members.iter().map(|h| radial(fit, h)).collect();
        let size = median(&mut dep);
        match calibration_change(&members, fit, n) {
            Some(moved) => out.push(Fault {
                kind: FaultKind::CalibrationChange,
                count: (a..b).filter(|&i| !inliers[i]).count(),
                ranges: alloc::vec![(a, b)],
                size: Some(moved),
                axis: None,
                limits: Vec::new(),
                beside: 0,
            }),
            None => disturbances.push(((a, b), size)),
        }
    }
    if !disturbances.is_empty() {
        let count = disturbances.iter().map(|((a, b), _)| (*a..*b).filter(|&i| !inliers[i]).count()).sum();
        // The largest stretch's size speaks for the kind; each range is reported.
        let size =
            disturbances.iter().map(|(_, s)| *s).fold(0.0f64, |m, s| if s.abs() > m.abs() { s } else { m });
        out.push(Fault {
            kind: FaultKind::Disturbance,
            count,
            ranges: disturbances.iter().map(|(r, _)| *r).collect(),
            size: Some(size),
            axis: None,
            limits: Vec::new(),
            beside: 0,
        });
    }
    out
}

/// Whether a long stretch is a sphere of its own about another offset: the hard iron
/// changed. Returns how far the offset moved, as a fraction of the field.
fn calibration_change(members: &[Vector3<f64>], fit: &FitResult, total: usize) -> Option<f64> {
    if members.len() < CHANGE_SAMPLES || (members.len() as f64) < CHANGE_SHARE * total as f64 {
        return None;
    }
    let own =
        super::fit(members, &FitOptions { model: Model::Sphere, refine: false, ..FitOptions::default() })
            .ok()?;
    let field = fit.calibration.field;
    // In the calibrated frame, so that soft iron does not count as a change.
    let calibrated: Vec<Vector3<f64>> = members.iter().map(|h| fit.calibration.apply(h)).collect();
    let sphere =
        super::fit(&calibrated, &FitOptions { model: Model::Sphere, refine: false, ..FitOptions::default() })
            .ok()?;
    let radius_ratio = sphere.calibration.field / field;
    let moved = sphere.calibration.offset.norm() / field;
    let main_rms = sqrt(
        members
            .iter()
            .map(|h| {
                let r = radial(fit, h);
                r * r
            })
            .sum::<f64>()
            / members.len() as f64,
    );
    // A hard-iron change leaves the Earth's field as strong as it was; a disturbance in
    // the world changes it. And a short stretch that saw a cap can put any offset on it.
    let plausible = (0.9..1.11).contains(&radius_ratio);
    let mut spread = nalgebra::Matrix3::zeros();
    for c in &calibrated {
        let u = (c - sphere.calibration.offset).normalize();
        spread += u * u.transpose() / calibrated.len() as f64;
    }
    if crate::math::sym_eigenvalues(&spread)[0] < 0.1 {
        return None;
    }
    (plausible && own.residual_rms < 0.5 * main_rms && moved > 0.05).then_some(moved)
}

/// The robust estimate of stage 2, as a fit of `kept` (its calibration is what counts).
fn robust_estimate(kept: &[Vector3<f64>], model: Model) -> Result<FitResult, Error> {
    let stride = kept.len().div_ceil(ESTIMATE_SAMPLES).max(1);
    let work: Vec<Vector3<f64>> = kept.iter().step_by(stride).copied().collect();
    // A frame robust to outliers: about the median, in units of the median distance.
    let centre = Vector3::from_fn(|k, _| median(&mut work.iter().map(|h| h[k]).collect::<Vec<_>>()));
    let scale = median(&mut work.iter().map(|h| (h - centre).norm()).collect::<Vec<_>>());
    if !(scale > 0.0) {
        return Err(Error::Identical);
    }
    let frame = Frame::new(&work, centre, scale);
    let points: Vec<Vector3<f64>> = frame.points().collect();
    let (sphere, spread) = least_median_sphere(&points).ok_or(Error::NotEllipsoid)?;

    // Concentration steps (as in Rousseeuw's FAST-LTS): the closed form of the model on
    // the samples near the current surface, the band set by the robust scale, repeated;
    // each step can only tighten what is kept, and a strongly distorted sensor's ellipsoid
    // is reached from the sphere in a few of them.
    let mut start = sphere;
    let mut band = 3.0 * spread;
    for _ in 0..6 {
        let r: Vec<f64> = points.iter().map(|x| (start.shape * (x - start.centre)).norm() - 1.0).collect();
        let med = median(&mut r.clone());
        let near: Vec<Vector3<f64>> =
            points.iter().zip(&r).filter(|(_, ri)| (*ri - med).abs() < band).map(|(x, _)| *x).collect();
        if near.len() < model.min_samples() {
            break;
        }
        let Ok(next) = super::closed_form(model, &scatter(near.iter().copied())) else { break };
        let r: Vec<f64> = points.iter().map(|x| (next.shape * (x - next.centre)).norm() - 1.0).collect();
        let med = median(&mut r.clone());
        let s = 1.4826 * median(&mut r.iter().map(|x| (x - med).abs()).collect::<Vec<_>>());
        start = next;
        if !(s < band / 3.0 * 0.99) {
            break;
        }
        band = 3.0 * s.max(SCALE_FLOOR);
    }

    // The M-estimator: iteratively reweighted refinement on the biweight.
    let mut e = start;
    let mut weights = alloc::vec![1.0; points.len()];
    for _ in 0..12 {
        let r: Vec<f64> = frame.points().map(|x| (e.shape * (x - e.centre)).norm() - 1.0).collect();
        let med = median(&mut r.clone());
        let s =
            (1.4826 * median(&mut r.iter().map(|x| (x - med).abs()).collect::<Vec<_>>())).max(SCALE_FLOOR);
        for (w, x) in weights.iter_mut().zip(&r) {
            *w = biweight((x - med) / (BIWEIGHT * s));
        }
        let step = refine::refine_weighted(
            model,
            &frame,
            &e,
            Budget { iterations: 8, step_tolerance: 1e-7 },
            |_| false,
            weights.as_slice(),
            false,
        );
        let moved = (step.ellipsoid.centre - e.centre).amax().max((step.ellipsoid.shape - e.shape).amax());
        e = step.ellipsoid;
        if moved < 1e-7 {
            break;
        }
    }
    // As a fit result of the raw frame: offset, matrix of determinant 1, field.
    let offset = frame.raw_point(&e.centre);
    let det = e.shape.determinant();
    if !(det > 0.0) {
        return Err(Error::NotEllipsoid);
    }
    let matrix = e.shape / cbrt(det);
    let field = scale / cbrt(det);
    let calibration = crate::Calibration::new(offset, matrix, field).map_err(|_| Error::NotEllipsoid)?;
    Ok(FitResult {
        calibration,
        model,
        refined: true,
        residual_rms: 0.0,
        samples: kept.len(),
        warnings: Vec::new(),
        sphere_field: None,
        information: None,
        noise: None,
    })
}

/// The sphere through four samples that minimises the median of `(|x − c| − R)²` over
/// the points, and that median's robust scale (as a fraction of R).
fn least_median_sphere(points: &[Vector3<f64>]) -> Option<(Ellipsoid, f64)> {
    let stride = points.len().div_ceil(LMEDS_SAMPLES).max(1);
    let sample: Vec<Vector3<f64>> = points.iter().step_by(stride).copied().collect();
    let m = sample.len();
    if m < 4 {
        return None;
    }
    let mut rng = SplitMix(0x6d61_6766_6974_2121);
    let mut best: Option<(f64, Ellipsoid)> = None;
    let mut r = alloc::vec![0.0; m];
    for _ in 0..SUBSETS {
        let mut pick = [0usize; 4];
        for k in 0..4 {
            pick[k] = loop {
                let i = (rng.next() % m as u64) as usize;
                if !pick[..k].contains(&i) {
                    break i;
                }
            };
        }
        let Ok(sphere) = super::sphere::fit(&scatter(pick.iter().map(|&i| sample[i]))) else { continue };
        for (ri, x) in r.iter_mut().zip(&sample) {
            let d = (sphere.shape * (x - sphere.centre)).norm() - 1.0;
            *ri = d * d;
        }
        let med = median(&mut r);
        if med.is_finite() && best.as_ref().is_none_or(|(b, _)| med < *b) {
            best = Some((med, sphere));
        }
    }
    // Rousseeuw's scale: 1.4826 (1 + 5/(m − 4)) √median.
    best.map(|(med, e)| (e, (1.4826 * (1.0 + 5.0 / (m as f64 - 4.0)) * sqrt(med)).max(SCALE_FLOOR)))
}

/// The median (the upper one of an even count); reorders `v`.
pub(crate) fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let k = v.len() / 2;
    *v.select_nth_unstable_by(k, f64::total_cmp).1
}

/// Above this many values, [`centre_and_scale`] takes an even selection of about this many.
const MEDIAN_SAMPLES: usize = 100_000;

/// The median and the robust scale `1.4826 · MAD` of a series: of an even selection of at
/// most about [`MEDIAN_SAMPLES`] values for a long one, whose median is within about
/// 0.3 % of a scale of the whole series' — far below what moves a cutoff of five scales.
fn centre_and_scale(v: &[f64]) -> (f64, f64) {
    let stride = v.len().div_ceil(MEDIAN_SAMPLES).max(1);
    centre_and_scale_of(v.iter().step_by(stride).copied().collect())
}

/// [`centre_and_scale`] of the values already picked.
fn centre_and_scale_of(mut picked: Vec<f64>) -> (f64, f64) {
    let med = median(&mut picked);
    for x in picked.iter_mut() {
        *x = (*x - med).abs();
    }
    (med, 1.4826 * median(&mut picked))
}

/// SplitMix64 (Steele, Lea & Flood 2014): the subsets must be the same on every run.
struct SplitMix(u64);

impl SplitMix {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
}
