//! Detectors for what real recordings contain besides a rotating sensor's field: failed
//! reads, a stuck sensor or axis, clipping, isolated spikes, disturbed stretches, a change
//! of calibration part-way through, and drift.
//!
//! Each detector is a function over the samples (in time order) that returns what it
//! found as a [`Fault`]: its kind, how many samples it concerns and their ranges. Sample
//! numbers are 0-based indices into the samples given, ranges half-open `[start, end)`.
//!
//! The glitch detectors ([`glitches`]) need no calibration: they look at the raw numbers.
//! The others read the radial residual `rᵢ = |calibratedᵢ| / field − 1` of a robust fit
//! (see [`crate::fit::robust`]), in units of its robust scale `s` (1.4826 × the median
//! absolute deviation): a sample departs when `|rᵢ − median r| > cutoff · s`.

use alloc::vec::Vec;
use core::fmt;

/// What kind of fault.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum FaultKind {
    /// Readings exactly `0, 0, 0`: a failed read (I²C, SPI) reported as data.
    Zeros,
    /// The same reading repeated many times in a row: the sensor stopped updating.
    Stuck,
    /// One axis constant for many samples while the others change.
    StuckAxis,
    /// Readings at an axis's range limit (clipped), or the part's overflow code
    /// (−4096 on HMC5883L-type parts).
    Saturated,
    /// Isolated samples far off the fitted ellipsoid.
    Spike,
    /// A run of consecutive samples whose calibrated magnitude departs together: a magnet,
    /// a laptop or steel nearby for a while.
    Disturbance,
    /// A long run that fits an ellipsoid of its own, with another offset: the hard iron
    /// itself changed during the recording (a magnet or a ferrous part moved with the sensor).
    CalibrationChange,
    /// The offsets of the recording's first and last parts differ beyond their
    /// uncertainty (temperature, a sensor still warming up).
    Drift,
}

impl FaultKind {
    /// The name used in JSON and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            FaultKind::Zeros => "zeros",
            FaultKind::Stuck => "stuck",
            FaultKind::StuckAxis => "stuck_axis",
            FaultKind::Saturated => "saturated",
            FaultKind::Spike => "spike",
            FaultKind::Disturbance => "disturbance",
            FaultKind::CalibrationChange => "calibration_change",
            FaultKind::Drift => "drift",
        }
    }
}

/// One finding.
#[derive(Debug, Clone, PartialEq)]
pub struct Fault {
    /// What was found.
    pub kind: FaultKind,
    /// Samples it concerns (for [`FaultKind::Drift`], none: it drops nothing).
    pub count: usize,
    /// Where, as `[start, end)` sample ranges in time order.
    pub ranges: Vec<(usize, usize)>,
    /// How large, as a fraction of the field: for a disturbance the median departure of
    /// its samples' magnitude, for a calibration change and for drift the offset moved.
    pub size: Option<f64>,
    /// The axis (0 = x, 1 = y, 2 = z) for a stuck axis or saturation of one axis.
    pub axis: Option<usize>,
    /// For saturation of one axis, the readings it is pinned at (its low end, its high end
    /// or both), input units.
    pub limits: Vec<f64>,
    /// For saturation of one axis, how many of [`Fault::count`] are not at a limit but
    /// beside one: their neighbours in time read within the noise of it (see [`BESIDE_WINDOW`] and [`BESIDE_MARGIN`]).
    pub beside: usize,
}

/// At most this many ranges are listed in a description; the rest are counted.
const LISTED: usize = 4;

impl fmt::Display for Fault {
    /// One line for a person: what, how many, where (samples 0-based, ranges half-open
    /// written `a–b` for samples a to b − 1).
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let axis = self.axis.map(|a| ["x", "y", "z"][a]);
        let samples = if self.count == 1 { "sample is" } else { "samples are" };
        let plural = if self.count == 1 { "sample" } else { "samples" };
        match self.kind {
            FaultKind::Zeros => write!(f, "{} {samples} exactly 0,0,0 (a failed read)", self.count)?,
            FaultKind::Stuck => write!(f, "{} {samples} repeats of the reading before them (the sensor stopped updating)", self.count)?,
            FaultKind::StuckAxis => {
                write!(f, "{} {} with the {} axis stuck at one value", self.count, plural, axis.unwrap_or("?"))?
            }
            FaultKind::Saturated => match axis {
                Some(a) if !self.limits.is_empty() => {
                    let at = self.count - self.beside;
                    write!(
                        f,
                        "{at} {} clipped at the {a} axis's range limit ({})",
                        if at == 1 { "sample is" } else { "samples are" },
                        self.limits.iter().map(|l| alloc::format!("{l:+}")).collect::<Vec<_>>().join(" and ")
                    )?;
                    if self.beside > 0 {
                        write!(f, ", {} beside it read while the axis was within the noise of it", self.beside)?;
                    }
                }
                Some(a) => write!(f, "{} {samples} clipped at the {a} axis's range limit", self.count)?,
                None => write!(f, "{} {plural} hold the sensor's overflow code", self.count)?,
            },
            FaultKind::Spike => write!(
                f,
                "{} isolated spike{} off the ellipsoid",
                self.count,
                if self.count == 1 { "" } else { "s" }
            )?,
            FaultKind::Disturbance => write!(
                f,
                "{} {samples} in {} disturbed stretch{} (|B| off by {:+.1} % of the field: a magnet, steel or electronics nearby)",
                self.count,
                self.ranges.len(),
                if self.ranges.len() == 1 { "" } else { "es" },
                self.size.unwrap_or(0.0) * 100.0
            )?,
            FaultKind::CalibrationChange => write!(
                f,
                "{} sample{} fit another calibration, its offset moved by {:.0} % of the field (a magnet or ferrous part moved with the sensor)",
                self.count,
                if self.count == 1 { "" } else { "s" },
                self.size.unwrap_or(0.0) * 100.0
            )?,
            FaultKind::Drift => {
                return write!(
                    f,
                    "the offset drifted by {:.2} % of the field between samples {} and {} (temperature: let the sensor warm up)",
                    self.size.unwrap_or(0.0) * 100.0,
                    range(self.ranges.first().copied().unwrap_or((0, 0))),
                    range(self.ranges.last().copied().unwrap_or((0, 0)))
                )
            }
        }
        f.write_str(" (samples ")?;
        for (k, r) in self.ranges.iter().take(LISTED).enumerate() {
            if k > 0 {
                f.write_str(", ")?;
            }
            f.write_str(&range(*r))?;
        }
        if self.ranges.len() > LISTED {
            write!(f, ", … {} more", self.ranges.len() - LISTED)?;
        }
        f.write_str("): left out")
    }
}

fn range((a, b): (usize, usize)) -> alloc::string::String {
    if b == a + 1 {
        alloc::format!("{a}")
    } else {
        alloc::format!("{a}–{}", b.saturating_sub(1))
    }
}

impl fmt::Display for FaultKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Consecutive identical readings that count as a stuck sensor. Loggers that poll faster
/// than the sensor updates repeat a reading a few times (the BROAD recordings at most 6
/// times, at 285 Hz); a sensor that stopped repeats it for as long as it is stuck.
pub const STUCK_RUN: usize = 25;
/// Consecutive samples with one axis constant (the others changing) that count as a
/// stuck axis.
pub const STUCK_AXIS_RUN: usize = 50;
/// Samples at an axis's extreme value that count as clipping, when at least as many
/// again of them sit exactly there as within the 2 % of the range just inside it.
pub const SATURATION_COUNT: usize = 5;
/// A limit held at least this many times as often as a reading just inside it, on
/// average, is a clip.
pub const PILE: f64 = 3.0;
/// Distinct readings at a limit that the [`PILE`] test needs: a natural extreme held by
/// a few readings can be three times its sparse neighbours (BROAD's trial 02 holds x's
/// least value 7 times, its neighbours 1–10 times).
pub const PILE_COUNT: usize = 10;
/// Samples either side of a reading whose mean tells whether it was read beside a clip.
pub const BESIDE_WINDOW: usize = 5;
/// How near a limit, in noise σ, the running mean puts a reading beside it.
pub const BESIDE_MARGIN: f64 = 2.0;
/// The overflow code of HMC5883L-type parts.
pub const OVERFLOW_CODE: f64 = -4096.0;

/// The glitches of raw samples, which need no fit: zeros, stuck runs (every sample of a
/// run but its first), a stuck axis, saturation and overflow codes. Returns the findings
/// and, per sample, whether it is to be left out of the fit.
///
/// ```
/// use magfit::faults::{glitches, FaultKind};
/// use nalgebra::Vector3;
///
/// let mut samples: Vec<_> = magfit::sphere_grid(300).iter().map(|u| u * 50.0 + Vector3::new(5.0, 1.0, 0.0)).collect();
/// samples[17] = Vector3::zeros();
/// let (found, excluded) = glitches(&samples);
/// assert_eq!(found[0].kind, FaultKind::Zeros);
/// assert_eq!(found[0].ranges, [(17, 18)]);
/// assert!(excluded[17] && !excluded[16]);
/// ```
pub fn glitches(samples: &[nalgebra::Vector3<f64>]) -> (Vec<Fault>, Vec<bool>) {
    let n = samples.len();
    let mut excluded = alloc::vec![false; n];
    let mut found = Vec::new();

    // One pass: zero rows, runs of identical readings, and per axis runs of one value
    // (with whether the reading as a whole changed during the run: a hold changes none).
    let mut zeros = Vec::new();
    let mut stuck = Vec::new();
    let mut axis_runs: [Vec<(usize, usize)>; 3] = Default::default();
    let mut start = 0;
    let mut axis_start = [0usize; 3];
    let mut axis_moving = [false; 3];
    let close = |i: usize,
                 start: &mut usize,
                 axis_start: &mut [usize; 3],
                 axis_moving: &mut [bool; 3],
                 stuck: &mut Vec<(usize, usize)>,
                 axis_runs: &mut [Vec<(usize, usize)>; 3],
                 same: [bool; 4]| {
        if !same[3] {
            if i - *start >= STUCK_RUN && samples[*start] != nalgebra::Vector3::zeros() {
                stuck.push((*start + 1, i));
            }
            *start = i;
        }
        for k in 0..3 {
            if same[k] {
                axis_moving[k] |= !same[3];
            } else {
                if i - axis_start[k] >= STUCK_AXIS_RUN && axis_moving[k] {
                    axis_runs[k].push((axis_start[k], i));
                }
                axis_start[k] = i;
                axis_moving[k] = false;
            }
        }
    };
    // In the same pass: overflow codes, and each axis's extremes and how often they are
    // attained (whether clipping needs a closer look).
    let mut overflow = Vec::new();
    let mut extremes = Extremes::new();
    let mut look = |i: usize, h: &nalgebra::Vector3<f64>, zeros: &mut Vec<usize>| {
        if h.x == 0.0 && h.y == 0.0 && h.z == 0.0 {
            zeros.push(i);
        }
        if h.iter().filter(|&&v| v == OVERFLOW_CODE).count() >= 2 {
            overflow.push(i);
        }
        extremes.add(h);
    };
    if let Some(h) = samples.first() {
        look(0, h, &mut zeros);
    }
    for (i, w) in samples.windows(2).enumerate() {
        let (prev, h) = (&w[0], &w[1]);
        look(i + 1, h, &mut zeros);
        let same = [h.x == prev.x, h.y == prev.y, h.z == prev.z, h == prev];
        // Most readings differ on every axis from the one before: nothing to track.
        if same.iter().any(|&s| s)
            || i + 1 - start >= STUCK_RUN.min(STUCK_AXIS_RUN)
            || axis_start.iter().any(|&a| i + 1 - a >= STUCK_AXIS_RUN)
        {
            close(i + 1, &mut start, &mut axis_start, &mut axis_moving, &mut stuck, &mut axis_runs, same);
        } else {
            start = i + 1;
            axis_start = [i + 1; 3];
            axis_moving = [false; 3];
        }
    }
    if n > 0 {
        close(n, &mut start, &mut axis_start, &mut axis_moving, &mut stuck, &mut axis_runs, [false; 4]);
    }
    push_indices(&mut found, &mut excluded, FaultKind::Zeros, None, &zeros);
    push_ranges(&mut found, &mut excluded, FaultKind::Stuck, None, stuck);
    for (axis, runs) in axis_runs.into_iter().enumerate() {
        // An axis held at its largest or smallest reading is at the sensor's range, not stuck:
        // the clipping check below names it, with every other sample at that limit.
        let held: Vec<(usize, usize)> = runs
            .into_iter()
            .filter(|&(a, _)| samples[a][axis] != extremes.lo[axis] && samples[a][axis] != extremes.hi[axis])
            .collect();
        push_ranges(&mut found, &mut excluded, FaultKind::StuckAxis, Some(axis), held);
    }

    // Overflow codes: two or more axes at −4096 at once (one alone may be a reading).
    let overflow: Vec<usize> = overflow.into_iter().filter(|&i| !excluded[i]).collect();
    push_indices(&mut found, &mut excluded, FaultKind::Saturated, None, &overflow);

    // Clipping needs a closer look only where a limit holds enough samples to be one, or
    // where samples were left out (the extremes of the rest may then lie elsewhere).
    if !found.is_empty() || extremes.piled_up() {
        for (axis, (clipped, limits)) in clipped(samples, &excluded).into_iter().enumerate() {
            if limits.is_empty() {
                continue;
            }
            let beside = beside_limits(samples, &excluded, axis, &limits);
            let mut all: Vec<usize> = clipped.iter().chain(&beside).copied().collect();
            all.sort_unstable();
            push_indices(&mut found, &mut excluded, FaultKind::Saturated, Some(axis), &all);
            if let Some(f) =
                found.last_mut().filter(|f| f.kind == FaultKind::Saturated && f.axis == Some(axis))
            {
                f.limits = limits;
                f.beside = beside.len();
            }
        }
    }
    (found, excluded)
}

/// Each axis's smallest and largest value so far, and how often each is attained.
struct Extremes {
    lo: [f64; 3],
    hi: [f64; 3],
    /// `[axis][low, high]`.
    at: [[usize; 2]; 3],
}

impl Extremes {
    fn new() -> Self {
        Extremes { lo: [f64::INFINITY; 3], hi: [f64::NEG_INFINITY; 3], at: [[0; 2]; 3] }
    }

    fn add(&mut self, h: &nalgebra::Vector3<f64>) {
        for k in 0..3 {
            let v = h[k];
            if v < self.lo[k] {
                self.lo[k] = v;
                self.at[k][0] = 0;
            }
            if v > self.hi[k] {
                self.hi[k] = v;
                self.at[k][1] = 0;
            }
            self.at[k][0] += usize::from(v == self.lo[k]);
            self.at[k][1] += usize::from(v == self.hi[k]);
        }
    }

    /// Whether some limit holds enough samples to be a clipping one.
    fn piled_up(&self) -> bool {
        self.at.iter().flatten().any(|&a| a >= SATURATION_COUNT)
    }
}

/// Per axis, the samples exactly at its largest or smallest value when those pile up
/// there: a clipped axis holds many readings at its limit and few just inside it, a
/// rotating sensor's tail thins out towards its extreme. Two passes for all axes.
fn clipped(samples: &[nalgebra::Vector3<f64>], excluded: &[bool]) -> [(Vec<usize>, Vec<f64>); 3] {
    let live = || samples.iter().zip(excluded).filter(|(_, &e)| !e).map(|(s, _)| s);
    // The band around a limit is only counted (a second pass) where it holds enough
    // samples to be one.
    let mut extremes = Extremes::new();
    for h in live() {
        extremes.add(h);
    }
    if !extremes.piled_up() {
        return Default::default();
    }
    let Extremes { lo, hi, .. } = extremes;
    // [axis][low, high]: readings at the limit and within the band inside it, each
    // counted once however often the logger repeated it (BROAD's logger repeats a reading
    // up to 6 times: 6 samples at a natural extreme are one reading).
    let band: [f64; 3] = core::array::from_fn(|k| 0.02 * (hi[k] - lo[k]));
    let mut at = [[0usize; 2]; 3];
    let mut inside = [[0usize; 2]; 3];
    // The values in each band, to count how many distinct readings share it.
    let mut values: [[Vec<f64>; 2]; 3] = Default::default();
    let mut previous: Option<&nalgebra::Vector3<f64>> = None;
    for s in live() {
        if previous.replace(s) == Some(s) {
            continue;
        }
        for k in 0..3 {
            for (j, limit) in [lo[k], hi[k]].into_iter().enumerate() {
                if s[k] == limit {
                    at[k][j] += 1;
                } else if (s[k] - limit).abs() <= band[k] {
                    inside[k][j] += 1;
                    values[k][j].push(s[k]);
                }
            }
        }
    }
    // A limit held far more often than a reading just inside it is on average is a clip
    // even when the band holds more in all (a clip at the 99th percentile holds 1 % of the
    // readings, the band 2 %); a natural extreme is held about as often as its
    // neighbours, or less.
    let per_value: [[f64; 2]; 3] = core::array::from_fn(|k| {
        core::array::from_fn(|j| {
            let v = &mut values[k][j];
            v.sort_unstable_by(f64::total_cmp);
            let distinct = v.chunk_by(|a, b| a == b).count();
            if distinct == 0 {
                1.0
            } else {
                v.len() as f64 / distinct as f64
            }
        })
    });
    core::array::from_fn(|k| {
        if !(band[k] > 0.0) {
            return Default::default();
        }
        let limits: Vec<f64> = (0..2)
            .filter(|&j| {
                at[k][j] >= SATURATION_COUNT
                    && (at[k][j] >= inside[k][j]
                        || (at[k][j] >= PILE_COUNT && at[k][j] as f64 >= PILE * per_value[k][j].max(1.0)))
            })
            .map(|j| [lo[k], hi[k]][j])
            .collect();
        if limits.is_empty() {
            return Default::default();
        }
        let at = (0..samples.len()).filter(|&i| !excluded[i] && limits.contains(&samples[i][k])).collect();
        (at, limits)
    })
}

/// The samples beside a clipped axis's `limits` that are left out with the clipped ones:
/// those whose running mean over ±[`BESIDE_WINDOW`] samples lies within
/// [`BESIDE_MARGIN`] noise σ of a limit. Leaving out only the readings at the limit keeps,
/// near it, the readings the noise pulled inward and drops those it pushed out: the kept
/// set is truncated on the noisy value itself, and the fit is pulled in on that side (a
/// QMC5883L set with y clipped at its 90th percentile, 2.2 % off the unclipped fit). The running
/// mean follows the motion with σ/√11, a third of the noise, so selecting on it is nearly
/// independent of each sample's own noise. The noise σ is the successive differences' of
/// the axis away from the limits (`1.4826 · median |Δ| / √2`); readings with no order in
/// time have a running mean far inside the limits, and lose nothing more.
fn beside_limits(
    samples: &[nalgebra::Vector3<f64>],
    excluded: &[bool],
    axis: usize,
    limits: &[f64],
) -> Vec<usize> {
    let n = samples.len();
    let value = |i: usize| samples[i][axis];
    let free = |i: usize| !excluded[i] && !limits.contains(&value(i));
    let mut steps: Vec<f64> =
        (1..n).filter(|&i| free(i) && free(i - 1)).map(|i| (value(i) - value(i - 1)).abs()).collect();
    if steps.is_empty() {
        return Vec::new();
    }
    let sigma = 1.4826 * crate::fit::robust::median(&mut steps) / core::f64::consts::SQRT_2;
    // Each limit is the least or the largest reading left in: high when one lies below it.
    let high: Vec<bool> = limits.iter().map(|&l| (0..n).any(|i| free(i) && value(i) < l)).collect();
    let near = |m: f64| {
        limits.iter().zip(&high).any(|(&l, &high)| {
            if high {
                m >= l - BESIDE_MARGIN * sigma
            } else {
                m <= l + BESIDE_MARGIN * sigma
            }
        })
    };
    // Running sums of the axis over the window (every sample counted, clipped ones at
    // their limit: the mean beside a clip reads low, towards keeping).
    let mut prefix = Vec::with_capacity(n + 1);
    prefix.push(0.0);
    let mut sum = 0.0;
    for i in 0..n {
        sum += value(i);
        prefix.push(sum);
    }
    (0..n)
        .filter(|&i| free(i))
        .filter(|&i| {
            let (a, b) = (i.saturating_sub(BESIDE_WINDOW), (i + BESIDE_WINDOW + 1).min(n));
            near((prefix[b] - prefix[a]) / (b - a) as f64)
        })
        .collect()
}

/// Sorted indices as ranges of consecutive ones.
pub(crate) fn ranges_of(indices: &[usize]) -> Vec<(usize, usize)> {
    let mut out: Vec<(usize, usize)> = Vec::new();
    for &i in indices {
        match out.last_mut() {
            Some((_, end)) if *end == i => *end = i + 1,
            _ => out.push((i, i + 1)),
        }
    }
    out
}

fn push_indices(
    found: &mut Vec<Fault>,
    excluded: &mut [bool],
    kind: FaultKind,
    axis: Option<usize>,
    indices: &[usize],
) {
    push_ranges(found, excluded, kind, axis, ranges_of(indices));
}

fn push_ranges(
    found: &mut Vec<Fault>,
    excluded: &mut [bool],
    kind: FaultKind,
    axis: Option<usize>,
    ranges: Vec<(usize, usize)>,
) {
    let count = ranges.iter().map(|(a, b)| b - a).sum();
    if count == 0 {
        return;
    }
    for &(a, b) in &ranges {
        excluded[a..b].fill(true);
    }
    found.push(Fault { kind, count, ranges, size: None, axis, limits: Vec::new(), beside: 0 });
}

/// Outliers of at most this many samples, with no other within [`GAP`], are spikes;
/// more, close together, are a disturbed stretch.
pub const SPIKE_RUN: usize = 4;
/// Outliers closer than this (in samples) belong to the same stretch.
pub const GAP: usize = 3;
/// The least share of a stretch's samples that depart: random spikes close together are
/// still spikes, a disturbance moves most of the samples it lasts for.
pub const STRETCH_DENSITY: f64 = 0.6;
/// Departures beyond this many robust scales extend a disturbed stretch at its ends
/// (a magnet approaches gradually).
pub const EDGE_CUTOFF: f64 = 2.5;

/// Group the departing samples (`departing[i]`, time order; `residual` is
/// `(rᵢ − median r) / s`) into isolated spikes and disturbed stretches. A stretch is a
/// run of departures no more than [`GAP`] apart; it takes the samples between them too
/// (a sample crossing the sphere inside a disturbance fits by chance) and its ends are
/// extended while the departure stays beyond [`EDGE_CUTOFF`] on the same side.
pub(crate) fn stretches(departing: &[bool], residual: &[f64]) -> (Vec<usize>, Vec<(usize, usize)>) {
    let idx: Vec<usize> = (0..departing.len()).filter(|&i| departing[i]).collect();
    let mut spikes = Vec::new();
    let mut runs: Vec<(usize, usize)> = Vec::new();
    let mut k = 0;
    while k < idx.len() {
        let mut j = k;
        while j + 1 < idx.len() && idx[j + 1] - idx[j] <= GAP {
            j += 1;
        }
        let dense = (j - k + 1) as f64 >= STRETCH_DENSITY * (idx[j] + 1 - idx[k]) as f64;
        if j - k < SPIKE_RUN || !dense {
            spikes.extend_from_slice(&idx[k..=j]);
        } else {
            let (mut a, mut b) = (idx[k], idx[j] + 1);
            let sign_a = residual[a].signum();
            while a > 0 && residual[a - 1] * sign_a > EDGE_CUTOFF {
                a -= 1;
            }
            let sign_b = residual[b - 1].signum();
            while b < residual.len() && residual[b] * sign_b > EDGE_CUTOFF {
                b += 1;
            }
            match runs.last_mut() {
                Some((_, end)) if *end + GAP >= a => *end = (*end).max(b),
                _ => runs.push((a.max(runs.last().map_or(0, |r| r.1)), b)),
            }
        }
        k = j + 1;
    }
    // A disturbance that crosses the sphere now and then breaks into pieces: pieces
    // closer than the longer of the two are one stretch.
    let mut merged: Vec<(usize, usize)> = Vec::with_capacity(runs.len());
    for (a, b) in runs {
        match merged.last_mut() {
            Some((pa, pb)) if a - *pb <= (*pb - *pa).max(b - a) => *pb = b,
            _ => merged.push((a, b)),
        }
    }
    (spikes, merged)
}

/// Consecutive samples per cluster of the drift test's covariance, at least: residuals of
/// real recordings are correlated along the path (lag-1 autocorrelation 0.6–0.94), so a
/// cluster counts as one observation. Each third is cut into at most [`DRIFT_CLUSTERS`]
/// clusters, so that a slow rotation sampled fast is not taken for many observations.
const DRIFT_CLUSTER: usize = 20;
const DRIFT_CLUSTERS: usize = 50;
const DRIFT_SAMPLES: usize = 50_000;
/// The least spread of a third's directions (smallest eigenvalue of the mean `u uᵀ`;
/// a uniform sphere gives 1/3) for its offset to be compared: a third that saw a cap
/// only confuses what the model cannot represent with an offset.
const DRIFT_SPREAD: f64 = 0.05;
/// Drift smaller than this fraction of the field is not reported, however certain: a
/// real log's thirds cover different directions, and what the ellipsoid cannot represent
/// then moves their offsets apart by up to about this much.
pub const DRIFT_FLOOR: f64 = 0.03;
/// Standard errors the offsets of the first and last thirds must differ by.
pub const DRIFT_SIGMAS: f64 = 4.0;

/// Drift of the offset across the recording: the offset of the first third of the
/// inliers against that of the last third, each estimated with the calibration's matrix
/// held fixed (three offset components and a scale, linear least squares on the radial
/// residual `rᵢ ≈ uᵢ·δ + ρ` with `uᵢ` the calibrated direction), with a cluster-robust
/// ("sandwich") covariance over clusters of consecutive samples (at least 20, at most 50 a third).
/// Reported when the difference exceeds [`DRIFT_SIGMAS`] standard errors and
/// [`DRIFT_FLOOR`]; its size is in units of the field.
pub fn drift(
    samples: &[nalgebra::Vector3<f64>],
    inliers: &[bool],
    calibration: &crate::Calibration,
) -> Option<Fault> {
    use nalgebra::{Matrix4, Vector4};
    let count = inliers.iter().filter(|&&k| k).count();
    let third = count / 3;
    if third < 4 * DRIFT_CLUSTER {
        return None;
    }
    // One pass per third: each cluster's `Σ u uᵀ` and `Σ u r`, from which the estimate
    // and, since a cluster's score is `Σ u (r − u·β) = Σ u r − (Σ u uᵀ) β`, the sandwich.
    let part = |idx: &[usize]| -> Option<(nalgebra::Vector3<f64>, nalgebra::Matrix3<f64>)> {
        let size = DRIFT_CLUSTER.max(idx.len().div_ceil(DRIFT_CLUSTERS));
        let mut clusters: Vec<(Matrix4<f64>, Vector4<f64>)> = Vec::with_capacity(idx.len().div_ceil(size));
        for chunk in idx.chunks(size) {
            let mut a = Matrix4::zeros();
            let mut b = Vector4::zeros();
            for &i in chunk {
                let c = calibration.apply(&samples[i]) / calibration.field;
                let m = c.norm();
                let u = c / m.max(f64::MIN_POSITIVE);
                let row = Vector4::new(u.x, u.y, u.z, 1.0);
                a += row * row.transpose();
                b += row * (m - 1.0);
            }
            clusters.push((a, b));
        }
        let utu: Matrix4<f64> = clusters.iter().map(|(a, _)| a).sum();
        let utr: Vector4<f64> = clusters.iter().map(|(_, b)| b).sum();
        let spread =
            crate::math::sym_eigenvalues(&utu.fixed_view::<3, 3>(0, 0).into_owned())[0] / idx.len() as f64;
        if spread < DRIFT_SPREAD {
            return None;
        }
        let inv = utu.try_inverse()?;
        let beta = inv * utr;
        let mut meat = Matrix4::zeros();
        for (a, b) in &clusters {
            let g = b - a * beta;
            meat += g * g.transpose();
        }
        let cov = inv * meat * inv;
        Some((beta.fixed_rows::<3>(0).into_owned(), cov.fixed_view::<3, 3>(0, 0).into_owned()))
    };
    // At most DRIFT_SAMPLES of each third, evenly through it: the estimate's standard
    // error is then still far below the floor, at a fraction of the cost. Picked in one
    // scan, without a list of every inlier (8 MB of a million samples).
    let stride = third.div_ceil(DRIFT_SAMPLES).max(1);
    let last_start = count - third;
    let (mut first, mut last) = (Vec::new(), Vec::new());
    let mut ends = [0usize; 4];
    for (k, (i, _)) in inliers.iter().enumerate().filter(|(_, &keep)| keep).enumerate() {
        if k < third && k % stride == 0 {
            first.push(i);
        }
        if k >= last_start && (k - last_start) % stride == 0 {
            last.push(i);
        }
        for (end, at) in ends.iter_mut().zip([0, third - 1, last_start, count - 1]) {
            if k == at {
                *end = i;
            }
        }
    }
    let (b1, c1) = part(&first)?;
    let (b3, c3) = part(&last)?;
    let d = b3 - b1;
    let size = d.norm();
    // The standard error along the difference.
    let along = d / size.max(f64::MIN_POSITIVE);
    let se = crate::math::sqrt((along.transpose() * (c1 + c3) * along)[(0, 0)].max(0.0));
    (size > DRIFT_FLOOR && size > DRIFT_SIGMAS * se).then(|| Fault {
        kind: FaultKind::Drift,
        count: 0,
        ranges: alloc::vec![(ends[0], ends[1] + 1), (ends[2], ends[3] + 1)],
        size: Some(size),
        axis: None,
        limits: Vec::new(),
        beside: 0,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    fn turning(n: usize) -> Vec<Vector3<f64>> {
        crate::sphere_grid(n).iter().map(|u| u * 500.0 + Vector3::new(40.0, -10.0, 5.0)).collect()
    }

    #[test]
    fn a_stuck_sensor_keeps_the_first_reading_of_its_run() {
        let mut s = turning(400);
        for i in 101..140 {
            s[i] = s[100];
        }
        let (found, excluded) = glitches(&s);
        assert_eq!(found.len(), 1, "{found:?}");
        assert_eq!((found[0].kind, &found[0].ranges[..]), (FaultKind::Stuck, &[(101, 140)][..]));
        assert!(!excluded[100] && excluded[101] && excluded[139] && !excluded[140]);
    }

    #[test]
    fn short_holds_are_not_a_stuck_sensor() {
        // A logger polling at four times the sensor's rate.
        let s: Vec<_> = turning(400).into_iter().flat_map(|h| [h; 4]).collect();
        assert!(glitches(&s).0.is_empty());
    }

    #[test]
    fn a_stuck_axis_and_a_clipped_axis() {
        let mut s = turning(2000);
        for h in &mut s[300..400] {
            h.y = 17.0;
        }
        let (found, _) = glitches(&s);
        assert_eq!(found.len(), 1, "{found:?}");
        assert_eq!(
            (found[0].kind, found[0].axis, &found[0].ranges[..]),
            (FaultKind::StuckAxis, Some(1), &[(300, 400)][..])
        );

        let mut s = turning(2000);
        let limit = 400.0;
        let clipped: Vec<usize> = (0..s.len()).filter(|&i| s[i].x > limit).collect();
        for &i in &clipped {
            s[i].x = limit;
        }
        let (found, excluded) = glitches(&s);
        assert_eq!(found.len(), 1, "{found:?}");
        assert_eq!(
            (found[0].kind, found[0].axis, found[0].count - found[0].beside),
            (FaultKind::Saturated, Some(0), clipped.len())
        );
        assert!(clipped.iter().all(|&i| excluded[i]));
        // The unclipped sensor's extremes are a thinning tail, not a limit.
        assert!(glitches(&turning(2000)).0.is_empty());
    }

    /// A sensor turned slowly past its range: the clipped axis holds its limit for longer
    /// than a stuck axis's run, and it is the range (saturation, at that value), not a
    /// stuck axis; the judgement says the cause.
    #[test]
    fn an_axis_held_at_its_limit_is_saturation_not_a_stuck_axis() {
        let mut s = turning(20_000);
        let limit = 300.0;
        let clipped: Vec<usize> = (0..s.len()).filter(|&i| s[i].z > limit).collect();
        for &i in &clipped {
            s[i].z = limit;
        }
        // The longest run at the limit is longer than a stuck axis's.
        let longest = ranges_of(&clipped).iter().map(|(a, b)| b - a).max().unwrap();
        assert!(longest > STUCK_AXIS_RUN, "{longest}");
        let (found, excluded) = glitches(&s);
        assert_eq!(found.len(), 1, "{found:?}");
        assert_eq!(
            (found[0].kind, found[0].axis, found[0].count - found[0].beside),
            (FaultKind::Saturated, Some(2), clipped.len())
        );
        assert_eq!(found[0].limits, [limit]);
        assert!(clipped.iter().all(|&i| excluded[i]));
        assert!(alloc::format!("{}", found[0]).contains("clipped at the z axis's range limit (+300)"));
        let judged = crate::pipeline::calibrate(s, &crate::pipeline::Options::default()).judgement;
        let reasons = judged.reasons.join("\n");
        assert!(
            reasons.contains(&alloc::format!(
                "z saturates at +300 in {} samples: the field there is beyond the sensor's range",
                clipped.len()
            )) && reasons.contains("lower the gain (a wider range) or move the sensor away from the magnet")
                && !reasons.contains("wiring"),
            "{reasons}"
        );
    }

    #[test]
    fn overflow_codes() {
        let mut s = turning(300);
        s[5] = Vector3::repeat(OVERFLOW_CODE);
        s[6] = Vector3::new(OVERFLOW_CODE, 3.0, OVERFLOW_CODE);
        let (found, excluded) = glitches(&s);
        assert_eq!((found[0].kind, &found[0].ranges[..]), (FaultKind::Saturated, &[(5, 7)][..]));
        assert!(excluded[5] && excluded[6]);
    }

    #[test]
    fn departures_group_into_spikes_and_stretches() {
        let n = 200;
        let mut residual = alloc::vec![0.3; n];
        let mut departing = alloc::vec![false; n];
        for i in [10, 150] {
            departing[i] = true;
            residual[i] = 30.0;
        }
        // A stretch of 40 with holes (samples crossing the sphere), its edges at 3 s.
        for i in 60..100 {
            residual[i] = if i % 7 == 0 { 0.1 } else { 9.0 };
            departing[i] = residual[i] > 5.0;
        }
        residual[58] = 3.0;
        residual[59] = 3.0;
        residual[57] = -3.0;
        let (spikes, runs) = stretches(&departing, &residual);
        assert_eq!(spikes, [10, 150]);
        assert_eq!(runs, [(58, 100)]);
    }
}
