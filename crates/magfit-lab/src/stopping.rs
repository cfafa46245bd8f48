//! When a live calibration stops, measured on simulated hand-held streams: magfit's
//! stopping rule ([`magfit::stream::Settle`]), stopping at its first accept, and MotionCal's
//! rule ([`crate::motioncal`]), fed the same samples.
//!
//! Each stream is 3000 samples of one coverage (a hand's walk, full turns, caps of 60°,
//! 90° and 120°, a 20° band, two and three circles, yaw only) under a random distortion
//! of a 500-count field with 3-count noise, the case of a common hobby sensor. A stop is
//! the first sample count at which a rule says "good enough", with the vector error ε of
//! the calibration it would hand over.

use crate::motioncal::MotionCal;
use crate::sim::{random_distortion, Coverage, Random, Simulation};
use alloc::vec::Vec;
use magfit::stream::{Pushed, Stream, StreamOptions};
use magfit::{vector_error, Calibration, Distortion};

/// The coverages of [`stream_cases`].
pub const STREAM_COVERAGES: [Coverage; 9] = [
    Coverage::Walk,
    Coverage::Full,
    Coverage::Cap(60.0),
    Coverage::Cap(90.0),
    Coverage::Cap(120.0),
    Coverage::Band(20.0),
    Coverage::Circles(2),
    Coverage::Circles(3),
    Coverage::Plane,
];

/// Samples per stream.
pub const STREAM_SAMPLES: usize = 3000;

/// Every coverage with `seeds` seeds from `first`.
pub fn stream_cases(first: u64, seeds: u64) -> Vec<(Coverage, u64)> {
    STREAM_COVERAGES.iter().flat_map(|&c| (first..first + seeds).map(move |s| (c, s))).collect()
}

/// Where a rule said "good enough".
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stop {
    /// Samples read when it said so.
    pub samples: u64,
    /// ε of the calibration it would hand over.
    pub error: f64,
}

/// One stream through the rules.
#[derive(Debug, Clone, PartialEq)]
pub struct StreamRun {
    /// What the stream covers.
    pub coverage: Coverage,
    /// Its seed.
    pub seed: u64,
    /// magfit's stopping rule.
    pub settled: Option<Stop>,
    /// magfit's first accepting refit (stopping there is what the rule guards against).
    pub first_accept: Option<Stop>,
    /// MotionCal's rule.
    pub motioncal: Option<Stop>,
    /// ε of magfit's calibration at the end of the stream.
    pub final_error: f64,
}

/// The simulated stream of a case and its truth.
pub fn stream_samples(coverage: Coverage, seed: u64) -> (Vec<nalgebra::Vector3<f64>>, Distortion) {
    stream_samples_at(coverage, seed, STREAM_NOISE)
}

/// The noise of [`stream_samples`], counts of a 500-count field (0.3 µT of 50 µT).
pub const STREAM_NOISE: f64 = 3.0;

/// [`stream_samples`] with noise `noise` counts (of the 500-count field: 10 counts is
/// 1 µT of a 50 µT field).
pub fn stream_samples_at(
    coverage: Coverage,
    seed: u64,
    noise: f64,
) -> (Vec<nalgebra::Vector3<f64>>, Distortion) {
    let mut s = Simulation::new(coverage, STREAM_SAMPLES, seed * 31 + 7);
    s.field = 500.0;
    s.noise = noise;
    s.parts = random_distortion(&mut Random::new(seed + 900), 500.0);
    let out = s.run();
    (out.samples, out.distortion)
}

/// Run one case through magfit's stream with `options` and through MotionCal's rule.
/// Both rules read the whole stream, so that magfit's final calibration is measured too.
pub fn run_stream(coverage: Coverage, seed: u64, options: StreamOptions) -> StreamRun {
    run_stream_at(coverage, seed, STREAM_NOISE, options)
}

/// [`run_stream`] at noise `noise` counts of the 500-count field ([`stream_samples_at`]).
pub fn run_stream_at(coverage: Coverage, seed: u64, noise: f64, options: StreamOptions) -> StreamRun {
    let (samples, truth) = stream_samples_at(coverage, seed, noise);
    let error = |c: Option<Calibration>| c.map_or(f64::INFINITY, |c| vector_error(&c, &truth));
    let mut stream = Stream::new(options);
    let mut motioncal = MotionCal::default();
    let (mut settled, mut first_accept, mut mc) = (None, None, None);
    for (k, h) in samples.iter().enumerate() {
        let n = k as u64 + 1;
        if stream.push(*h) == Pushed::Refitted {
            if first_accept.is_none() && stream.accepted() {
                first_accept = Some(Stop { samples: n, error: error(stream.calibration()) });
            }
            if settled.is_none() && stream.settled() {
                settled = Some(Stop { samples: n, error: error(stream.calibration()) });
            }
        }
        if mc.is_none() && motioncal.push(*h).is_some_and(|q| q.accepts()) {
            mc = Some(Stop { samples: n, error: error(motioncal.calibration()) });
        }
    }
    stream.refit();
    StreamRun {
        coverage,
        seed,
        settled,
        first_accept,
        motioncal: mc,
        final_error: error(stream.calibration()),
    }
}

/// A rule's record over many streams.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RuleSummary {
    /// Streams it stopped on.
    pub stopped: usize,
    /// Of them, stops with ε above the limit.
    pub over: usize,
    /// The worst ε at a stop (0 without stops).
    pub worst: f64,
    /// Median samples to the stop on walks and on full turns (`None`: no stop).
    pub median_walk: Option<u64>,
    /// See `median_walk`.
    pub median_full: Option<u64>,
}

/// Summarise the stops `pick` takes from each run.
pub fn summarise(
    runs: &[StreamRun],
    max_error: f64,
    pick: impl Fn(&StreamRun) -> Option<Stop>,
) -> RuleSummary {
    let stops: Vec<(Coverage, Stop)> = runs.iter().filter_map(|r| pick(r).map(|s| (r.coverage, s))).collect();
    let median = |c: Coverage| {
        let mut n: Vec<u64> = stops.iter().filter(|s| s.0 == c).map(|s| s.1.samples).collect();
        n.sort_unstable();
        (!n.is_empty()).then(|| n[n.len() / 2])
    };
    RuleSummary {
        stopped: stops.len(),
        over: stops.iter().filter(|s| s.1.error > max_error).count(),
        worst: stops.iter().map(|s| s.1.error).fold(0.0, f64::max),
        median_walk: median(Coverage::Walk),
        median_full: median(Coverage::Full),
    }
}

/// Over the streams both stopped on, the median of MotionCal's samples to its stop over
/// magfit's (how many times sooner magfit stops).
pub fn median_speedup(runs: &[StreamRun]) -> Option<f64> {
    let mut r: Vec<f64> =
        runs.iter().filter_map(|r| Some(r.motioncal?.samples as f64 / r.settled?.samples as f64)).collect();
    r.sort_by(f64::total_cmp);
    (!r.is_empty()).then(|| r[r.len() / 2])
}
