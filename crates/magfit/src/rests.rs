//! Rests: stretches in which the sensor lay still, found from the magnetometer's readings
//! and their times alone, and the field they read against the field where it was turned.
//!
//! Why: a recording that starts and ends on a table gives one direction, and whatever
//! field the table has, a third of the samples. A magnitude-only fit weighs them by
//! count and is pulled towards them (BROAD's trials: blind fits of whole files 1.4–16 %
//! off the optical truth, 0.4–3.9 % once each rest is thinned; docs/truth.md). So each
//! rest is thinned to one reading per [`BLOCK_SECONDS`] before the fit, and the field
//! each rest read is compared with the field of the turning: a rest on a field a few per
//! cent weaker (a desk, steel, a building's gradient) says that the field is not uniform
//! where the sensor was recorded, which a magnetometer alone cannot correct.
//!
//! Noise: σ per axis from the successive differences of fresh readings (a reading equal
//! to the one before is a repeat, not a new sample), σ = median |Δ| / (0.6745 · √2). A
//! window of [`BLOCK_SECONDS`] is still when every axis's RMS about its mean is below
//! [`STILL_SPREAD`] · σ, from at least [`MIN_BLOCK_READINGS`] fresh readings, and its
//! direction holds within [`MAX_WOBBLE`]: the RMS spread of its readings about their mean
//! over the field's size ([`radius`]: of the sphere fitted to every reading, or their median
//! length). A rest
//! is a run of rows in still windows lasting at least [`MIN_REST_SECONDS`].
//!
//! The second test is absolute because the first is not: with successive readings
//! uncorrelated (a shuffled or resampled file, readings gathered from many recordings with
//! a made-up clock) the successive differences grow with the motion, σ with them, and any
//! window spreads less than twice σ.

use crate::Calibration;
use alloc::vec::Vec;
use nalgebra::Vector3;

/// Length of the blocks a recording is cut into, seconds; one reading of each block of a
/// rest is fitted.
pub const BLOCK_SECONDS: f64 = 0.5;

/// A window is still when every axis's RMS about its mean is below this many σ of the
/// readings' noise.
pub const STILL_SPREAD: f64 = 2.0;

/// A window with fewer fresh readings than this is never still (at a low rate a turning
/// sensor's few readings can spread as little as noise).
pub const MIN_BLOCK_READINGS: usize = 10;

/// A still window's readings spread about their mean by at most this fraction of the
/// field's size ([`radius`]; RMS, a fraction of a radian: 0.06 is 3.4°). Real rests spread
/// by their noise: 0.028–0.045 in the 98 rests of BROAD's 13 trials (`magfit-lab`'s example
/// `rest_wobble`, docs/robust.md), each found with the bound as without it; the same
/// trials shuffled (their times kept) spread 0.12–1.0 and none is a rest with it. A sensor
/// noisier than about 3.5 % of the field per axis has no rest: every sample is fitted, as
/// without a time column.
pub const MAX_WOBBLE: f64 = 0.06;

/// A rest lasts at least this long, seconds.
pub const MIN_REST_SECONDS: f64 = 1.0;

/// A rest whose field differs from the turning's by more than this fraction (and by more
/// than twice what the calibration's own error moves a magnitude by, [`RADIAL_SHARE`])
/// shows a field that is not uniform.
pub const FIELD_STEP: f64 = 0.01;

/// The RMS over directions of the radial part of a calibration's vector error, as a share
/// of the vector error ε: a magnitude in one direction moves by the radial part only. An
/// offset error `δb` moves it by `u·δb` (RMS `|δb|/√3`, 0.58 of ε), a symmetric matrix
/// error `δS` by `uᵀδSu` (RMS `√(2/5)` of `|δS u|`'s, 0.63).
pub const RADIAL_SHARE: f64 = 0.63;

/// When the field is not uniform, the prediction is multiplied by this before the verdict.
/// Chosen on BROAD's nine rotation trials (docs/truth.md): with the rests thinned, their
/// whole files are 1.3–2.8 times the error predicted; with this margin none is accepted
/// above 1.2 % and every one more than 1 % off is rejected.
pub const SITE_MARGIN: f64 = 2.5;

/// Rows `[start, end)` in which the sensor lay still.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rest {
    /// First row.
    pub start: usize,
    /// One past the last row.
    pub end: usize,
}

/// The readings' noise per axis (input units), from the successive differences of fresh
/// readings; `None` with fewer than 10 of them.
pub fn noise(readings: &[Vector3<f64>]) -> Option<Vector3<f64>> {
    let steps: Vec<Vector3<f64>> =
        readings.windows(2).map(|w| w[1] - w[0]).filter(|d| *d != Vector3::zeros()).collect();
    if steps.len() < 10 {
        return None;
    }
    let mut sigma = Vector3::zeros();
    for axis in 0..3 {
        let mut a: Vec<f64> = steps.iter().map(|d| d[axis].abs()).collect();
        let mid = a.len() / 2;
        a.select_nth_unstable_by(mid, f64::total_cmp);
        sigma[axis] = a[mid] / (0.6745 * core::f64::consts::SQRT_2);
    }
    Some(sigma)
}

/// The rests of a recording: `times` in seconds, ascending, one per reading. None when
/// the times do not match the readings or do not increase.
///
/// Every window of [`BLOCK_SECONDS`] (one starting at each row) that is still marks its
/// rows; a rest is a run of marked rows lasting at least [`MIN_REST_SECONDS`]. Running
/// sums make it one pass: the readings are taken about their mean first, so that the
/// sums of squares keep their precision.
pub fn find(times: &[f64], readings: &[Vector3<f64>]) -> Vec<Rest> {
    find_within(times, readings, MAX_WOBBLE)
}

/// The field's size a rest's wobble is measured against: the radius of the sphere fitted to
/// `readings` (Kåsa: least squares of `|h − c|² − R²`, about their mean), or their median
/// length when that is larger (readings that hardly turned fix no radius; the offset is
/// rarely as large as the field). `None` without readings.
pub fn radius(readings: &[Vector3<f64>]) -> Option<f64> {
    let mut lengths: Vec<f64> = readings.iter().map(|h| h.norm()).collect();
    let mid = lengths.len().checked_sub(1)? / 2;
    let median = *lengths.select_nth_unstable_by(mid, f64::total_cmp).1;
    let r = kasa_radius(readings).unwrap_or(0.0).max(median);
    (r.is_finite() && r > 0.0).then_some(r)
}

/// The radius of the sphere fitted to `readings` (Kåsa); `None` when they fix none.
fn kasa_radius(readings: &[Vector3<f64>]) -> Option<f64> {
    let n = readings.len() as f64;
    let mean = readings.iter().fold(Vector3::zeros(), |a, h| a + h) / n;
    // Unknowns (c, k) of 2 cᵀd + k = |d|², d = h − mean, k = R² − |c|².
    let (mut a, mut b) = (nalgebra::Matrix4::<f64>::zeros(), nalgebra::Vector4::<f64>::zeros());
    for h in readings {
        let d = h - mean;
        let row = nalgebra::Vector4::new(2.0 * d.x, 2.0 * d.y, 2.0 * d.z, 1.0);
        a += row * row.transpose();
        b += row * d.norm_squared();
    }
    let x = a.lu().solve(&b)?;
    let r2 = x[3] + x.fixed_rows::<3>(0).norm_squared();
    (r2.is_finite() && r2 > 0.0).then(|| crate::math::sqrt(r2))
}

/// [`find`] with the direction held within `max_wobble` of the radius
/// (`f64::INFINITY`: the noise test alone).
pub fn find_within(times: &[f64], readings: &[Vector3<f64>], max_wobble: f64) -> Vec<Rest> {
    let n = readings.len();
    let increasing = times.windows(2).all(|w| w[1] >= w[0]) && times.iter().all(|t| t.is_finite());
    if times.len() != n || !increasing || n < 2 {
        return Vec::new();
    }
    let Some(sigma) = noise(readings) else { return Vec::new() };
    let wobble2 = radius(readings).map_or(f64::INFINITY, |r| {
        let w = max_wobble * r;
        w * w
    });
    let mean = readings.iter().fold(Vector3::zeros(), |a, h| a + h) / n as f64;
    // Running sums: s[i] of readings 0..i (about the mean), q[i] of their squares, f[i] of
    // fresh readings.
    let mut s = Vec::with_capacity(n + 1);
    let mut q = Vec::with_capacity(n + 1);
    let mut f = Vec::with_capacity(n + 1);
    let (mut sa, mut qa, mut fa) = (Vector3::zeros(), Vector3::zeros(), 0usize);
    s.push(sa);
    q.push(qa);
    f.push(fa);
    for (i, h) in readings.iter().enumerate() {
        let d = h - mean;
        sa += d;
        qa += d.component_mul(&d);
        fa += usize::from(i == 0 || readings[i - 1] != *h);
        s.push(sa);
        q.push(qa);
        f.push(fa);
    }
    let mut marked = alloc::vec![false; n];
    let mut end = 0;
    // Rows before this are marked already.
    let mut marked_to = 0;
    for start in 0..n {
        while end < n && times[end] - times[start] < BLOCK_SECONDS {
            end += 1;
        }
        if f[end] - f[start] < MIN_BLOCK_READINGS {
            continue;
        }
        let k = (end - start) as f64;
        let m = (s[end] - s[start]) / k;
        let var = (q[end] - q[start]) / k - m.component_mul(&m);
        let still = (0..3).all(|i| crate::math::sqrt(var[i].max(0.0)) < STILL_SPREAD * sigma[i]);
        if still && var.iter().map(|v| v.max(0.0)).sum::<f64>() <= wobble2 {
            marked[start.max(marked_to)..end].iter_mut().for_each(|x| *x = true);
            marked_to = end;
        }
    }
    let mut rests = Vec::new();
    let mut i = 0;
    while i < n {
        if !marked[i] {
            i += 1;
            continue;
        }
        let start = i;
        while i < n && marked[i] {
            i += 1;
        }
        if times[i - 1] - times[start] >= MIN_REST_SECONDS {
            rests.push(Rest { start, end: i });
        }
    }
    rests
}

/// Per row, whether it is fitted: every row outside the rests, and the first of each
/// block of [`BLOCK_SECONDS`] inside them.
pub fn fitted_rows(rests: &[Rest], times: &[f64], n: usize) -> Vec<bool> {
    let mut keep = alloc::vec![true; n];
    for r in rests {
        let mut last = f64::NEG_INFINITY;
        for (i, k) in keep.iter_mut().enumerate().take(r.end.min(n)).skip(r.start) {
            let t = times.get(i).copied().unwrap_or(f64::NAN);
            if t - last >= BLOCK_SECONDS {
                last = t;
            } else {
                *k = false;
            }
        }
    }
    keep
}

/// The rest whose field differs most from the turning's.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct FieldStep {
    /// First row of the rest.
    pub start: usize,
    /// One past its last row.
    pub end: usize,
    /// How long it lasted, seconds.
    pub seconds: f64,
    /// Its mean calibrated field over the turning's, less 1 (−0.05: 5 % weaker).
    pub field_step: f64,
}

/// What the rests of a recording showed ([`crate::pipeline::calibrate_timed`]).
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct RestCheck {
    /// Rests found.
    pub rests: usize,
    /// Rows in them.
    pub samples: usize,
    /// Their rows left out of the fit (all but one per block).
    pub left_out: usize,
    /// Seconds in them.
    pub seconds: f64,
    /// The rest whose field differs most from the turning's (`None`: no rows were turned).
    pub largest: Option<FieldStep>,
    /// The factor the prediction was multiplied by because the field is not uniform
    /// (`None`: it was not).
    pub margin: Option<f64>,
}

impl RestCheck {
    /// Measure `rests` with `calibration`: each rest's mean calibrated field (over the rows
    /// `valid` allows) against the mean of the other valid rows.
    pub fn measure(
        readings: &[Vector3<f64>],
        times: &[f64],
        rests: &[Rest],
        fitted: &[bool],
        valid: &[bool],
        calibration: &Calibration,
    ) -> RestCheck {
        let n = readings.len();
        let ok = |i: usize| valid.get(i).copied().unwrap_or(true);
        let mut in_rest = alloc::vec![false; n];
        for r in rests {
            in_rest[r.start.min(n)..r.end.min(n)].iter_mut().for_each(|x| *x = true);
        }
        let field = |range: &mut dyn Iterator<Item = usize>| {
            let (sum, count) = range
                .filter(|&i| ok(i))
                .fold((0.0, 0usize), |(s, c), i| (s + calibration.apply(&readings[i]).norm(), c + 1));
            (count > 0).then(|| sum / count as f64)
        };
        let turning = field(&mut (0..n).filter(|&i| !in_rest[i]));
        let seconds_of = |r: &Rest| {
            let t = |i: usize| times.get(i).copied().unwrap_or(0.0);
            t(r.end.saturating_sub(1)) - t(r.start)
        };
        let largest = turning.and_then(|m0| {
            rests
                .iter()
                .filter_map(|r| {
                    let f = field(&mut (r.start..r.end.min(n)))?;
                    Some(FieldStep {
                        start: r.start,
                        end: r.end,
                        seconds: seconds_of(r),
                        field_step: f / m0 - 1.0,
                    })
                })
                .max_by(|a, b| a.field_step.abs().total_cmp(&b.field_step.abs()))
        });
        RestCheck {
            rests: rests.len(),
            samples: rests.iter().map(|r| r.end.min(n) - r.start.min(n)).sum(),
            left_out: rests.iter().map(|r| (r.start..r.end.min(n)).filter(|&i| !fitted[i]).count()).sum(),
            seconds: rests.iter().map(seconds_of).sum(),
            largest,
            margin: None,
        }
    }

    /// Whether a rest shows a field that is not uniform: its step above [`FIELD_STEP`]
    /// and above twice the magnitude error that `predicted` (ε) implies in a direction
    /// ([`RADIAL_SHARE`]): more than the calibration's own error could explain.
    pub fn uneven(&self, predicted: Option<f64>) -> bool {
        let explained = 2.0 * RADIAL_SHARE * predicted.unwrap_or(0.0);
        self.largest.is_some_and(|s| s.field_step.abs() > FIELD_STEP.max(explained))
    }
}
