//! Calibrating while the sensor turns: one sample at a time, a bounded set kept to cover
//! the sphere, a refit every few samples with the full judgement of what is kept.
//!
//! **What is kept.** The sphere is cut into the coverage grid's 100 equal-area cells
//! ([`crate::judge::coverage::COVERAGE_CELLS`]); each cell keeps at most
//! `capacity / 100` samples (rounded up), the newest replacing the oldest when it is
//! full. A board held still fills one cell and no more; every direction reached stays
//! represented; and a recording that goes on for hours holds at most `capacity`
//! samples (MotionCal keeps a fixed set too; ArduPilot refuses samples too close to one
//! it has). Directions are those of the latest calibration, or, before one, of the
//! samples about their running mean; after each refit the kept samples are placed in
//! the cells again, so that a better calibration spreads them better.
//!
//! **Memory**: the kept samples (`capacity` × 24 bytes, allocated once), one ring index
//! per cell, and the latest judgement — nothing grows with the stream's length.
//!
//! **Cost**: a push that does not refit is a cell lookup and a copy; a refit is
//! [`crate::calibrate`] of the kept samples (every one fitted), as the batch path would make it.

use crate::judge::coverage::{coverage_grid, COVERAGE_CELLS};
use crate::judge::{JudgeOptions, Judgement, Verdict};
use crate::Calibration;
use alloc::vec::Vec;
use nalgebra::Vector3;

/// How a stream keeps samples and when it refits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StreamOptions {
    /// At most this many samples are kept (default [`CAPACITY`]).
    pub capacity: usize,
    /// Refit after this many samples were kept since the last fit (default
    /// [`REFIT_EVERY`]; 0: only on demand).
    pub refit_every: usize,
    /// How the kept samples are judged.
    pub judge: JudgeOptions,
    /// When it is time to stop.
    pub settle: Settle,
}

impl Default for StreamOptions {
    fn default() -> Self {
        StreamOptions {
            capacity: CAPACITY,
            refit_every: REFIT_EVERY,
            judge: JudgeOptions::default(),
            settle: Settle::default(),
        }
    }
}

/// The stopping rule: `refits` consecutive refits accept, each with a prediction at most
/// `margin` × the limit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settle {
    /// Consecutive accepting refits (default [`SETTLE_REFITS`]).
    pub refits: usize,
    /// Share of the limit the prediction must be under (default [`SETTLE_MARGIN`]).
    pub margin: f64,
}

impl Default for Settle {
    fn default() -> Self {
        Settle { refits: SETTLE_REFITS, margin: SETTLE_MARGIN }
    }
}

/// What a push did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pushed {
    /// Kept in a cell that had room.
    Kept,
    /// Kept in place of the oldest sample of its cell.
    Replaced,
    /// Not a finite reading: ignored.
    Ignored,
    /// Kept, and the stream refitted.
    Refitted,
}

/// A streaming calibrator.
///
/// ```
/// use magfit::stream::{Stream, StreamOptions};
/// use magfit::judge::Verdict;
///
/// let mut stream = Stream::new(StreamOptions::default());
/// // A sensor turned through every direction, twice over.
/// for _ in 0..2 {
///     for u in magfit::sphere_grid(500) {
///         stream.push(u * 50.0 + nalgebra::Vector3::new(3.0, -1.0, 2.0));
///     }
/// }
/// assert!(stream.kept().len() <= 600);
/// let status = stream.refit().unwrap();
/// assert_eq!(status.verdict, Verdict::Accept);
/// assert!((stream.calibration().unwrap().offset.x - 3.0).abs() < 1e-6);
/// ```
#[derive(Debug, Clone)]
pub struct Stream {
    options: StreamOptions,
    per_cell: usize,
    /// Kept samples, and when each arrived.
    kept: Vec<Vector3<f64>>,
    arrived: Vec<u64>,
    /// Per cell, the indices into `kept` of its samples.
    members: Vec<Vec<u32>>,
    /// Samples pushed, kept since the last fit, and the running sum for the mean.
    pushed: u64,
    since_fit: usize,
    sum: Vector3<f64>,
    judgement: Option<Judgement>,
    /// Consecutive refits that accepted with the stopping margin.
    settling: usize,
}

/// When to stop: this many consecutive refits accept, each with a prediction at most
/// [`SETTLE_MARGIN`] of the limit. Checking after every refit and stopping at the first
/// accept picks the lucky draws. Measured by `magfit evaluate --stream --seeds 40` (360
/// simulated hand-held streams, the lab's `magfit_lab::stopping`; docs/live.md has the rules
/// tried): stopping at the first accept hands over 21 of 200 calibrations above 1 %
/// (worst 2.5 %); this rule 0 of 162 (worst 0.86 %), 3.6× sooner than MotionCal's rule on
/// the streams both stop on. Two refits in a row add little over one (most kept samples
/// are shared): the margin does the work. (The prediction is the 80 % point of the error,
/// so the margin is over half the limit: 0.50 stops 146 streams, 0 above 1 %, 3.2× sooner.)
pub const SETTLE_REFITS: usize = 2;
/// See [`SETTLE_REFITS`].
pub const SETTLE_MARGIN: f64 = 0.55;
/// Samples kept by default: six per cell. Twice as many as three per cell lets a walk
/// stop a fifth sooner at the same safety (the prediction falls with the samples kept);
/// a refit of 600 costs 0.21 ms, still well under a millisecond.
pub const CAPACITY: usize = 600;
/// Samples a computer keeps (`magfit live`): every one of a calibration's few thousand,
/// so that each refit is the batch fit of the stream (300 a cell once more come). On
/// noisy sensors the 600 of [`CAPACITY`] are the limit: at σ 2 % of the field no stream
/// of 3000 samples stopped with them, while with every sample kept 8 of 10 full and walk
/// streams stopped, at 0.26–0.55 % (`magfit evaluate --stream --noise 20 --capacity
/// 30000`, docs/live.md).
pub const HOST_CAPACITY: usize = 30_000;
/// A refit every this many samples by default: at 600 kept samples one costs about
/// 0.21 ms (`cargo bench -p magfit --bench core -- stream`), and finer steps let a quick
/// full turn stop sooner: two accepting refits from the 50th sample on come at 50 and 60
/// samples, not 50 and 75 as with a refit every 25 (measured median: 60).
pub const REFIT_EVERY: usize = 10;

impl Stream {
    /// An empty stream.
    pub fn new(options: StreamOptions) -> Self {
        let capacity = options.capacity.max(COVERAGE_CELLS);
        let per_cell = capacity.div_ceil(COVERAGE_CELLS);
        let capacity = per_cell * COVERAGE_CELLS;
        Stream {
            options: StreamOptions { capacity, ..options },
            per_cell,
            kept: Vec::with_capacity(capacity),
            arrived: Vec::with_capacity(capacity),
            members: (0..COVERAGE_CELLS).map(|_| Vec::with_capacity(per_cell)).collect(),
            pushed: 0,
            since_fit: 0,
            sum: Vector3::zeros(),
            judgement: None,
            settling: 0,
        }
    }

    /// The options, with `capacity` as used (a multiple of the 100 cells).
    pub fn options(&self) -> &StreamOptions {
        &self.options
    }

    /// Take one raw sample.
    pub fn push(&mut self, sample: Vector3<f64>) -> Pushed {
        if !(sample.x.is_finite() && sample.y.is_finite() && sample.z.is_finite()) {
            return Pushed::Ignored;
        }
        self.pushed += 1;
        self.sum += sample;
        let cell = self.cell_of(&sample);
        let members = &mut self.members[cell as usize];
        let pushed = if members.len() < self.per_cell {
            members.push(self.kept.len() as u32);
            self.kept.push(sample);
            self.arrived.push(self.pushed);
            Pushed::Kept
        } else {
            // The cell's oldest sample gives way.
            let oldest = members.iter().copied().min_by_key(|&i| self.arrived[i as usize]).unwrap_or(0);
            self.kept[oldest as usize] = sample;
            self.arrived[oldest as usize] = self.pushed;
            Pushed::Replaced
        };
        self.since_fit += 1;
        if self.options.refit_every > 0 && self.since_fit >= self.options.refit_every {
            self.refit();
            return Pushed::Refitted;
        }
        pushed
    }

    /// Fit and judge the kept samples now, in the order they arrived. First they are
    /// placed in the cells of the latest calibration (which spreads them better than the
    /// one they were kept by; what no longer fits its cell is dropped, oldest first), so
    /// that the calibration is always exactly the batch fit of [`Stream::kept_in_order`].
    /// `None` while fewer than ten samples are kept.
    pub fn refit(&mut self) -> Option<&Judgement> {
        self.since_fit = 0;
        if self.calibration().is_some() {
            self.replace_in_cells();
        }
        if self.kept.len() < 10 {
            return None;
        }
        let options =
            crate::Options { judge: self.options.judge, robust: false, ..crate::Options::default() };
        let j = crate::calibrate(self.kept_in_order(), &options).judgement;
        let limit = self.options.settle.margin * self.options.judge.max_error;
        let good = j.verdict == Verdict::Accept && j.predicted_error.is_some_and(|p| p <= limit);
        self.settling = if good { self.settling + 1 } else { 0 };
        self.judgement = Some(j);
        self.judgement.as_ref()
    }

    /// The judgement of everything pushed: the latest when no sample came since it, else
    /// a [`Stream::refit`] now. What a stream hands over when it ends.
    pub fn up_to_date(&mut self) -> Option<&Judgement> {
        if self.since_fit > 0 || self.judgement.is_none() {
            self.refit();
        }
        self.judgement.as_ref()
    }

    fn replace_in_cells(&mut self) {
        let mut order: Vec<usize> = (0..self.kept.len()).collect();
        // Newest first, so that a cell that overflows keeps its newest samples.
        order.sort_by_key(|&i| core::cmp::Reverse(self.arrived[i]));
        let samples: Vec<(Vector3<f64>, u64)> =
            order.iter().map(|&i| (self.kept[i], self.arrived[i])).collect();
        self.kept.clear();
        self.arrived.clear();
        for m in &mut self.members {
            m.clear();
        }
        for (h, t) in samples {
            let c = self.cell_of(&h) as usize;
            if self.members[c].len() < self.per_cell {
                self.members[c].push(self.kept.len() as u32);
                self.kept.push(h);
                self.arrived.push(t);
            }
        }
    }

    /// Bytes the stream holds for its samples: fixed at creation.
    pub fn memory(&self) -> usize {
        self.kept.capacity() * core::mem::size_of::<Vector3<f64>>()
            + self.arrived.capacity() * core::mem::size_of::<u64>()
            + self.members.iter().map(|m| m.capacity() * core::mem::size_of::<u32>()).sum::<usize>()
    }

    /// The latest judgement (`None` before the first refit).
    pub fn status(&self) -> Option<&Judgement> {
        self.judgement.as_ref()
    }

    /// The latest calibration, when the latest refit could fit one.
    pub fn calibration(&self) -> Option<Calibration> {
        self.judgement.as_ref().and_then(|j| j.fit.as_ref().ok()).map(|f| f.calibration)
    }

    /// Whether the latest judgement accepts.
    pub fn accepted(&self) -> bool {
        self.judgement.as_ref().is_some_and(|j| j.verdict == Verdict::Accept)
    }

    /// Whether it is time to stop: the last [`SETTLE_REFITS`] refits accepted with the
    /// margin of [`SETTLE_MARGIN`].
    pub fn settled(&self) -> bool {
        self.settling >= self.options.settle.refits.max(1)
    }

    /// How far towards stopping, 0–1: 1 once [`Stream::settled`], else the stopping
    /// margin's share of the predicted error, below 1 (0 before a first judgement or when
    /// nothing can be predicted).
    pub fn progress(&self) -> f64 {
        if self.settled() {
            return 1.0;
        }
        let target = self.options.settle.margin * self.options.judge.max_error;
        self.judgement.as_ref().and_then(|j| j.predicted_error).map_or(0.0, |p| (target / p).clamp(0.0, 0.99))
    }

    /// The kept samples (in no particular order).
    pub fn kept(&self) -> &[Vector3<f64>] {
        &self.kept
    }

    /// The kept samples in the order they arrived: what a refit fits.
    pub fn kept_in_order(&self) -> Vec<Vector3<f64>> {
        let mut order: Vec<usize> = (0..self.kept.len()).collect();
        order.sort_by_key(|&i| self.arrived[i]);
        order.into_iter().map(|i| self.kept[i]).collect()
    }

    /// Samples pushed so far (finite ones).
    pub fn pushed(&self) -> u64 {
        self.pushed
    }

    /// Forget everything (the options stay).
    pub fn reset(&mut self) {
        *self = Stream::new(self.options);
    }

    /// The coverage cell of a raw sample's direction: by the latest calibration, else
    /// about the running mean.
    fn cell_of(&self, h: &Vector3<f64>) -> u16 {
        let d = match self.calibration() {
            Some(c) => c.apply(h),
            None => h - self.sum / self.pushed.max(1) as f64,
        };
        let n = d.norm();
        if n > 0.0 {
            coverage_grid().cell(&(d / n)) as u16
        } else {
            0
        }
    }
}
